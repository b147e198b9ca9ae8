//! BIF reading and writing on the bnlearn repository networks, plus DOT export.

use bayesnet::{Evidence, JunctionTree, Network, Triangulation};

const FIXTURES: &[(&str, usize)] = &[
    ("asia", 8),
    ("cancer", 5),
    ("earthquake", 5),
    ("survey", 6),
    ("sachs", 11),
    ("child", 20),
    ("insurance", 27),
    ("alarm", 37),
];

fn read(name: &str) -> (String, Network) {
    let path = crate::common::fixture(&format!("{name}.bif"));
    let text = std::fs::read_to_string(&path).unwrap();
    (text, Network::from_path(&path).unwrap())
}

/// (child, parents, parent states or none for a table, values).
type RawRow = (String, Vec<String>, Option<Vec<String>>, Vec<f64>);

/// An independent line-based reading of labelled rows and tables.
fn raw_rows(text: &str) -> Vec<RawRow> {
    let mut out = Vec::new();
    let mut current: Option<(String, Vec<String>)> = None;
    for line in text.lines() {
        let l = line.trim();
        if let Some(rest) = l.strip_prefix("probability (") {
            let inner = rest.split(')').next().unwrap();
            let (child, parents) = match inner.split_once('|') {
                Some((c, p)) => (
                    c.trim().to_string(),
                    p.split(',').map(|s| s.trim().to_string()).collect(),
                ),
                None => (inner.trim().to_string(), vec![]),
            };
            current = Some((child, parents));
        } else if let Some((child, parents)) = &current {
            let nums = |s: &str| -> Vec<f64> {
                s.trim_end_matches(';')
                    .split(',')
                    .map(|v| v.trim().parse().unwrap())
                    .collect()
            };
            if let Some(rest) = l.strip_prefix("table") {
                out.push((child.clone(), parents.clone(), None, nums(rest)));
            } else if let Some(rest) = l.strip_prefix('(') {
                let (label, values) = rest.split_once(')').unwrap();
                let states = label.split(',').map(|s| s.trim().to_string()).collect();
                out.push((child.clone(), parents.clone(), Some(states), nums(values)));
            } else if l == "}" {
                current = None;
            }
        }
    }
    out
}

#[test]
fn fixtures_read_with_the_printed_values() {
    for &(name, n) in FIXTURES {
        let (text, net) = read(name);
        assert_eq!(net.n_vars(), n, "{name}");
        let rows = raw_rows(&text);
        assert_eq!(
            rows.len(),
            net.variables()
                .iter()
                .enumerate()
                .map(|(j, v)| net.cpt(j).values().len() / v.cardinality())
                .sum::<usize>(),
            "{name}: every row read"
        );
        for (child, parents, label, values) in rows {
            let j = net.var_index(&child).unwrap();
            let cpt = net.cpt(j);
            let table_parents: Vec<String> = cpt
                .parents()
                .iter()
                .map(|&p| net.variables()[p].name.clone())
                .collect();
            assert_eq!(table_parents, parents, "{name}: parent order kept");
            let cfg = match label {
                None => 0,
                Some(states) => {
                    let mut cfg = 0;
                    for (&p, s) in cpt.parents().iter().zip(&states) {
                        let var = &net.variables()[p];
                        cfg = cfg * var.cardinality() + var.state_index(s).unwrap();
                    }
                    cfg
                }
            };
            // Printed numbers are parsed exactly (same f64 as the text).
            assert_eq!(
                net.cpt_row(j, cfg).unwrap(),
                values.as_slice(),
                "{name}: {child}"
            );
        }
    }
}

#[test]
fn write_then_read_is_exact() {
    for &(name, _) in FIXTURES {
        let (_, net) = read(name);
        let written = net.to_bif().unwrap();
        let back = Network::from_bif(&written).unwrap();
        assert_eq!(back, net, "{name}");
        assert_eq!(back.to_bif().unwrap(), written, "{name}: writing is stable");
        // JSON carries the same network.
        assert_eq!(Network::from_json(&net.to_json()).unwrap(), net);
    }
}

#[test]
fn learned_networks_round_trip_through_bif() {
    let (_, asia) = read("asia");
    let data = crate::common::sample(&asia, 500, 1);
    let learned = Network::fit(asia.dag(), &data, bayesnet::Prior::Bdeu { ess: 1.0 }).unwrap();
    let back = Network::from_bif(&learned.to_bif().unwrap()).unwrap();
    // BIF has no counts, so compare the tables.
    assert_eq!(back, learned.clone().without_counts());
}

#[test]
fn asia_inference_matches_brute_force() {
    let (_, net) = read("asia");
    let joint = crate::common::brute_force_joint(&net);
    let tree = JunctionTree::compile(&net).unwrap();
    let cases = [
        "",
        "xray=yes",
        "xray=yes,smoke=yes",
        "dysp=yes,asia=yes,bronc=no",
        "either=no,tub=yes",
    ];
    for text in cases {
        let e = Evidence::parse(net.variables(), text).unwrap();
        let pairs = e.items().to_vec();
        let (pe, _) = crate::common::brute_force_query(&net, &joint, &pairs, &[]);
        if pe == 0.0 {
            assert!(tree.posterior(&e, "lung").is_err(), "{text}");
            continue;
        }
        for v in 0..net.n_vars() {
            let (_, expected) = crate::common::brute_force_query(&net, &joint, &pairs, &[v]);
            let got = tree.posterior(&e, v).unwrap();
            for (a, b) in got.iter().zip(&expected) {
                assert!((a - b).abs() < 1e-12, "{text}: {got:?} vs {expected:?}");
            }
        }
        assert!((tree.log_evidence(&e).unwrap() - pe.ln()).abs() < 1e-12);
    }
}

#[test]
fn alarm_heuristics_and_full_propagation_agree() {
    let (_, net) = read("alarm");
    let fill = JunctionTree::compile_with(&net, Triangulation::MinFill).unwrap();
    let weight = JunctionTree::compile_with(&net, Triangulation::MinWeight).unwrap();
    let e = Evidence::parse(net.variables(), "HRBP=HIGH,BP=LOW,SAO2=LOW").unwrap();
    let all = fill.posteriors(&e).unwrap();
    for (v, from_all) in all.iter().enumerate() {
        let a = fill.posterior(&e, v).unwrap();
        let b = weight.posterior(&e, v).unwrap();
        for k in 0..a.len() {
            assert!((a[k] - b[k]).abs() < 1e-12);
            assert!((a[k] - from_all[k]).abs() < 1e-12);
        }
    }
    assert!((fill.log_evidence(&e).unwrap() - weight.log_evidence(&e).unwrap()).abs() < 1e-10);
}

#[test]
fn hand_written_dialect_features() {
    let text = "// a comment\nnetwork test { property author x ; }\n\
        variable A { type discrete [ 2 ] { a0, a1 }; property note ; }\n\
        variable B { type discrete [ 3 ] { b0 b1 b2 }; }\n\
        /* block\n comment */\n\
        probability ( A ) { table 0.25, 0.75; }\n\
        probability ( B | A ) { table 0.1, 0.2, 0.3, 0.4, 0.6, 0.4; }\n";
    let net = Network::from_bif(text).unwrap();
    // pgmpy `table` layout: child state slowest, parent configuration fastest.
    assert_eq!(net.cpt(1).values(), &[0.1, 0.3, 0.6, 0.2, 0.4, 0.4]);
    let text = "variable A { type discrete [ 2 ] { x, y }; }\n\
        variable B { type discrete [ 2 ] { x, y }; }\n\
        probability ( A ) { table 0.5 0.5 ; }\n\
        probability ( B | A ) { default 0.9, 0.1; (y) 0.2, 0.8; }\n";
    let net = Network::from_bif(text).unwrap();
    assert_eq!(net.cpt(1).values(), &[0.9, 0.1, 0.2, 0.8]);
}

#[test]
fn labelled_rows_in_any_order_give_the_same_table() {
    // The reader tries the configuration after the previous row's first; rows out of that
    // order, skipped or repeated must still land where their states say.
    let head = "variable A { type discrete [ 2 ] { a0, a1 }; }\n\
        variable B { type discrete [ 3 ] { b0, b1, b2 }; }\n\
        variable C { type discrete [ 2 ] { c0, c1 }; }\n\
        probability ( A ) { table 0.5, 0.5; }\n\
        probability ( B ) { table 0.2, 0.3, 0.5; }\n";
    let rows = [
        ("a0, b0", "0.1, 0.9"),
        ("a0, b1", "0.2, 0.8"),
        ("a0, b2", "0.3, 0.7"),
        ("a1, b0", "0.4, 0.6"),
        ("a1, b1", "0.5, 0.5"),
        ("a1, b2", "0.6, 0.4"),
    ];
    let block = |order: &[usize]| {
        let body: String = order
            .iter()
            .map(|&i| format!("({}) {};", rows[i].0, rows[i].1))
            .collect();
        format!("{head}probability ( C | A, B ) {{ {body} }}\n")
    };
    let expected = [0.1, 0.9, 0.2, 0.8, 0.3, 0.7, 0.4, 0.6, 0.5, 0.5, 0.6, 0.4];
    for order in [
        [0, 1, 2, 3, 4, 5],
        [5, 4, 3, 2, 1, 0],
        [1, 0, 3, 2, 5, 4],
        [0, 2, 4, 1, 3, 5],
    ] {
        let net = Network::from_bif(&block(&order)).unwrap();
        assert_eq!(net.cpt(2).values(), &expected, "rows in order {order:?}");
    }
    let err = Network::from_bif(&block(&[0, 1, 1, 2, 3, 4, 5]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("is given twice"), "{err}");
    let err = Network::from_bif(&block(&[0, 1, 3, 4, 5]))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no values for the parent configuration") && err.contains("B=b2"),
        "{err}"
    );
}

#[test]
fn bif_errors_name_the_line() {
    let head = "variable A { type discrete [ 2 ] { x, y }; }\nvariable B { type discrete [ 2 ] { x, y }; }\nprobability ( A ) { table 0.5, 0.5; }\n";
    let cases: &[(&str, &str)] = &[
        ("probability ( B | C ) {\n (x) 0.5, 0.5;\n}\n", "line 4"),
        (
            "probability ( B | A ) {\n (x) 0.5, 0.5;\n}\n",
            "no values for the parent configuration (A=y)",
        ),
        (
            "probability ( B | A ) {\n (x) 0.5, 0.5;\n (z) 0.5, 0.5;\n}\n",
            "line 6",
        ),
        (
            "probability ( B | A ) {\n (x) 0.5, 0.5;\n (y) 0.5;\n}\n",
            "line 6",
        ),
        (
            "probability ( B | A ) {\n (x) 0.5, 0.5;\n (x) 0.5, 0.5;\n}\n",
            "given twice",
        ),
        (
            "probability ( B | A ) {\n (x) 0.5, 0.5;\n (y) 0.5, abc;\n}\n",
            "line 6, column 11: 'abc' is not a number",
        ),
        (
            "probability ( B | A ) {\n (x) 0.5, 0.5;\n (y) 0.7, 0.5;\n}\n",
            "line 6: 'B' given (A=y): the probabilities sum to 1.2",
        ),
        (
            "probability ( B ) {\n table 0.5, 0.5;\n}\nprobability ( B ) {\n table 0.5, 0.5;\n}\n",
            "second probability block",
        ),
        ("", "'B' has no probability block"),
        (
            "variable C { type discrete [ 3 ] { x, y }; }\n",
            "declares [ 3 ]",
        ),
        ("probability ( B | A ) {\n (x) 0.5, 0.5;\n", "line 5"),
        ("/* open", "line 4, column 1: unterminated"),
        (
            "// a comment\n/* and\n another */ cheese",
            "line 6, column 13: unexpected 'cheese'",
        ),
        ("cheese", "unexpected 'cheese'"),
    ];
    for (tail, needle) in cases {
        let err = Network::from_bif(&format!("{head}{tail}")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains(needle), "{tail:?}: {msg}");
    }
    // Cycles are rejected.
    let cyc = "variable A { type discrete [ 2 ] { x, y }; }\nvariable B { type discrete [ 2 ] { x, y }; }\n\
        probability ( A | B ) { (x) 0.5, 0.5; (y) 0.5, 0.5; }\nprobability ( B | A ) { (x) 0.5, 0.5; (y) 0.5, 0.5; }\n";
    assert!(
        Network::from_bif(cyc)
            .unwrap_err()
            .to_string()
            .contains("cycle")
    );
}

/// Names may hold any non-ASCII character but Unicode whitespace, which separates tokens as
/// ASCII whitespace does; columns count characters, not bytes; '/' inside a name is no comment.
#[test]
fn non_ascii_names_whitespace_and_columns() {
    let text = "variable Größe {\u{a0}type discrete [ 2 ] { klein, groß };\u{2003}}\n\
        variable Asy/Patch { type discrete [ 2 ] { a/b, c//d }; }\n\
        probability ( Größe ) { table 0.25, 0.75; }\n\
        probability ( Asy/Patch | Größe ) { (groß) 0.5, 0.5; (klein) 0.1, 0.9; }\n";
    let net = Network::from_bif(text).unwrap();
    let size = net.var_index("Größe").unwrap();
    assert_eq!(net.variables()[size].states, ["klein", "groß"]);
    let patch = net.var_index("Asy/Patch").unwrap();
    assert_eq!(net.variables()[patch].states, ["a/b", "c//d"]);
    assert_eq!(net.cpt_row(patch, 1).unwrap(), &[0.5, 0.5]);
    assert_eq!(net.cpt_row(patch, 0).unwrap(), &[0.1, 0.9]);
    let bad = text.replace("(groß) 0.5", "(groß) x0.5");
    let msg = Network::from_bif(&bad).unwrap_err().to_string();
    assert!(
        msg.contains("line 4, column 44: 'x0.5' is not a number"),
        "{msg}"
    );
}

#[test]
fn names_that_bif_cannot_hold_are_refused_on_write() {
    let vars = vec![bayesnet::Variable::new("has space", ["a", "b"])];
    let net = Network::new(vars, vec![bayesnet::Cpt::new(vec![], vec![0.5, 0.5])]).unwrap();
    assert!(net.to_bif().unwrap_err().to_string().contains("has space"));
}

#[test]
fn dot_lists_every_arc() {
    let (_, net) = read("asia");
    let dot = net.to_dot();
    assert!(dot.starts_with("digraph"));
    assert_eq!(dot.matches(" -> ").count(), net.dag().n_arcs());
    assert!(dot.contains("\"either\" -> \"xray\";"));
    let names: Vec<&str> = net.variables().iter().map(|v| v.name.as_str()).collect();
    let post = vec![vec![0.0, 0.9], vec![0.2, 0.0]];
    let d = bayesnet::edge_posterior_to_dot(&names[..2], &post, 0.5);
    assert_eq!(d.matches(" -> ").count(), 1);
    assert!(d.contains("label=\"0.90\""));
}
