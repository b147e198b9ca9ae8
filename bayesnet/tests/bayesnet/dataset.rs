//! Reading, writing and combining categorical data sets, and their error messages.

use bayesnet::{Dataset, Delimiter, Error, ReadOptions, Variable, parse_state_declarations};
use proptest::prelude::*;

fn opts() -> ReadOptions {
    ReadOptions::default()
}

#[test]
fn reads_tsv_and_csv_with_auto_delimiter() {
    let tsv = "A\tB\nx\tp\ny\tq\nx\tq\n";
    let csv = "A, B\r\nx, p\r\ny ,q\r\n\r\nx,\"q\"\r\n";
    let a = Dataset::from_delimited(tsv, &opts()).unwrap();
    let b = Dataset::from_delimited(csv, &opts()).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.n_rows(), 3);
    assert_eq!(a.variable_names(), ["A", "B"]);
    // Undeclared states are sorted by byte order.
    assert_eq!(a.variables()[1].states, ["p", "q"]);
    assert_eq!(a.column(0), &[0, 1, 0]);
    assert_eq!(a.column(1), &[0, 1, 1]);
}

#[test]
fn declared_states_fix_the_order_and_reject_unknown_values() {
    let decl = parse_state_declarations("B\tq\tp\tr\nA\ty\tx\nUnused\tu\n", "vars.tsv").unwrap();
    let o = ReadOptions {
        states: Some(decl),
        ..opts()
    };
    let d = Dataset::from_delimited("A,B\nx,p\ny,q\n", &o).unwrap();
    assert_eq!(d.variables()[0].states, ["y", "x"]);
    assert_eq!(d.variables()[1].states, ["q", "p", "r"]);
    assert_eq!(d.column(0), &[1, 0]);
    assert_eq!(d.column(1), &[1, 0]);
    let err = Dataset::from_delimited("A,B\nx,p\nx,s\n", &o).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("line 3") && msg.contains("'s'") && msg.contains("q, p, r"),
        "{msg}"
    );
}

#[test]
fn skips_columns_on_request() {
    let o = ReadOptions {
        skip_columns: vec!["Exp".into()],
        delimiter: Delimiter::Tab,
        ..opts()
    };
    let d = Dataset::from_delimited("Exp\tA\n1\tx\n2\ty\n", &o).unwrap();
    assert_eq!(d.variable_names(), ["A"]);
    let bad = ReadOptions {
        skip_columns: vec!["Id".into()],
        ..opts()
    };
    let msg = Dataset::from_delimited("Exp\tA\n1\tx\n", &bad)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("Id") && msg.contains("Exp, A"), "{msg}");
}

#[test]
fn bad_inputs_name_the_line() {
    let cases: &[(&str, &str)] = &[
        ("", "line 1"),
        ("\n  \n", "empty"),
        ("A\tB\nx\ty\nx\n", "line 3"),
        ("A\tB\nx\ty\nx\ty\tz\n", "3 fields"),
        ("A\tA\nx\ty\n", "duplicate column 'A'"),
        ("A\t\nx\ty\n", "empty name"),
        ("A\tB\nx\t\n", "line 2"),
    ];
    for (text, needle) in cases {
        let err = Dataset::from_delimited(text, &opts()).unwrap_err();
        assert!(matches!(err, Error::Parse { .. }), "{text:?}: {err}");
        let msg = err.to_string();
        assert!(msg.contains(needle), "{text:?}: {msg}");
    }
    // A header-only file is a data set with no rows only if every state is declared.
    assert!(Dataset::from_delimited("A\n", &opts()).is_err());
    let o = ReadOptions {
        states: Some(vec![Variable::new("A", ["a"])]),
        ..opts()
    };
    assert_eq!(Dataset::from_delimited("A\n", &o).unwrap().n_rows(), 0);
}

#[test]
fn state_declarations_are_checked() {
    assert!(
        parse_state_declarations("A\n", "d")
            .unwrap_err()
            .to_string()
            .contains("line 1")
    );
    let msg = parse_state_declarations("A\tx\ty\n\nA\tz\n", "d")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("line 3") && msg.contains("first on line 1"),
        "{msg}"
    );
    assert!(parse_state_declarations("A\tx\tx\n", "d").is_err());
    let v = parse_state_declarations("# comment\nA x y\n", "d").unwrap();
    assert_eq!(v, vec![Variable::new("A", ["x", "y"])]);
}

#[test]
fn append_matches_by_name_and_rejects_unknown_states() {
    let mut a = Dataset::from_delimited("A\tB\nx\tp\ny\tq\n", &opts()).unwrap();
    let b = Dataset::from_delimited("B\tA\nq\tx\n", &opts()).unwrap();
    a.append(&b).unwrap();
    assert_eq!(a.n_rows(), 3);
    assert_eq!(a.to_delimited(Delimiter::Tab), "A\tB\nx\tp\ny\tq\nx\tq\n");
    let c = Dataset::from_delimited("A\tB\nz\tp\n", &opts()).unwrap();
    let before = a.clone();
    let msg = a.append(&c).unwrap_err().to_string();
    assert!(msg.contains("'z'") && msg.contains("x, y"), "{msg}");
    assert_eq!(a, before, "a failed append changes nothing");
    let d = Dataset::from_delimited("A\nx\n", &opts()).unwrap();
    assert!(a.append(&d).is_err());
}

#[test]
fn from_columns_validates() {
    let v = vec![Variable::new("A", ["a", "b"])];
    assert!(Dataset::from_columns(v.clone(), vec![vec![0, 2]]).is_err());
    assert!(Dataset::from_columns(v.clone(), vec![]).is_err());
    assert!(Dataset::from_columns(vec![Variable::new("A", ["a", "a"])], vec![vec![0]]).is_err());
    let d = Dataset::from_columns(v, vec![vec![0, 1, 1]]).unwrap();
    assert_eq!(d.state_counts(0), vec![1, 2]);
    let json = serde_json::to_string(&d).unwrap();
    assert_eq!(serde_json::from_str::<Dataset>(&json).unwrap(), d);
    assert!(
        serde_json::from_str::<Dataset>(
            r#"{"variables":[{"name":"A","states":["a"]}],"columns":[[3]]}"#
        )
        .is_err()
    );
}

proptest! {
    #[test]
    fn delimited_round_trip(rows in proptest::collection::vec((0u8..3, 0u8..2), 1..40), comma in any::<bool>()) {
        let vars = vec![Variable::new("A", ["a0", "a1", "a2"]), Variable::new("B", ["b0", "b1"])];
        let cols = vec![rows.iter().map(|r| r.0).collect(), rows.iter().map(|r| r.1).collect()];
        let d = Dataset::from_columns(vars.clone(), cols).unwrap();
        let delim = if comma { Delimiter::Comma } else { Delimiter::Tab };
        let text = d.to_delimited(delim);
        let back = Dataset::from_delimited(&text, &ReadOptions { states: Some(vars), ..ReadOptions::default() }).unwrap();
        prop_assert_eq!(back, d);
    }
}
