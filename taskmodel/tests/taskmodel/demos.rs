//! Table I as data: pair counts, the inaccurate Demo2 entry, ground-truth sets, scoring and
//! error messages naming the demonstration and row.

use taskmodel::{DemoError, DemoTable};

fn table() -> DemoTable {
    DemoTable::from_yaml(
        crate::common::DEMOS_YAML,
        "demos.yaml",
        &crate::common::recycling(),
    )
    .unwrap()
}

#[test]
fn pair_counts_and_states() {
    let task = crate::common::recycling();
    let t = table();
    assert_eq!(t.rows.len(), 15);
    let demo1 = t.pairs("Demo1").unwrap();
    let demo2 = t.pairs("Demo2").unwrap();
    assert_eq!(demo1.len(), 21);
    assert_eq!(demo2.len(), 14);
    let s = |n: &str| task.parse_state(n).unwrap();
    let a = |n: &str| task.action_index(n).unwrap();
    assert!(
        !demo2.iter().any(|&(x, _)| x == s("(E, Ball)")),
        "(E, Ball) is not demonstrated in Demo2"
    );
    assert!(demo2.contains(&(s("(Ball, Ball)"), a("GrR"))));
    // Every non-goal, valid state appears exactly once; (E, E) and INV never.
    let mut states: Vec<usize> = t.rows.iter().map(|r| r.state).collect();
    states.sort();
    assert_eq!(states, (1..16).collect::<Vec<_>>());
    // Row 13 carries the transcription fix.
    assert_eq!(t.rows[12].state_name, "(ball, Ball)");
    assert_eq!(t.rows[12].cells[0], [a("TpL"), a("TcR")]);
    // Pairs follow row order, one per listed action.
    assert_eq!(demo1[0], (s("(E, Ball)"), a("TcR")));
    assert_eq!(demo1[4], (s("(Ball, Ball)"), a("TcL")));
    assert_eq!(demo1[5], (s("(Ball, Ball)"), a("TcR")));
}

#[test]
fn ground_truth_sets_and_scoring() {
    let task = crate::common::recycling();
    let t = table();
    let truth = t.optimal_sets();
    assert_eq!(truth.sets.iter().filter(|s| s.is_some()).count(), 15);
    assert!(truth.sets[0].is_none() && truth.sets[16].is_none());
    let a = |n: &str| task.action_index(n).unwrap();
    let s = |n: &str| task.parse_state(n).unwrap();
    assert!(truth.contains(s("(Box, Box)"), a("GrL")) && truth.contains(s("(Box, Box)"), a("GrR")));
    assert!(!truth.contains(s("(Ball, Ball)"), a("GrR")));

    // The paper's learned columns are optimal everywhere (first action of each tie).
    for col in ["Learned1", "Learned2"] {
        let sets = t.action_sets(col).unwrap();
        let policy: Vec<usize> = (0..17)
            .map(|x| sets.sets[x].as_ref().map_or(0, |v| v[0]))
            .collect();
        let score = truth.score(&policy).unwrap();
        assert_eq!((score.correct, score.total), (15, 15), "{col}: {score:?}");
        assert_eq!(score.fraction_wrong(), 0.0);
    }
    // Demo2 read as a policy (TcL where it says nothing) is wrong at (E, Ball) (TcL touches
    // the empty left slot) and at (Ball, Ball) (GrR).
    let demo2 = t.action_sets("Demo2").unwrap();
    let policy: Vec<usize> = (0..17)
        .map(|x| demo2.sets[x].as_ref().map_or(0, |v| v[0]))
        .collect();
    let score = truth.score(&policy).unwrap();
    assert_eq!(score.correct, 13);
    assert_eq!(score.wrong_states, [s("(E, Ball)"), s("(Ball, Ball)")]);
    assert!((score.fraction_wrong() - 2.0 / 15.0).abs() < 1e-15);
    assert!(matches!(
        truth.score(&[0; 3]),
        Err(DemoError::PolicyLength {
            found: 3,
            expected: 17
        })
    ));
    assert!(matches!(
        t.pairs("Demo3"),
        Err(DemoError::UnknownColumn { .. })
    ));
}

fn variant(from: &str, to: &str) -> String {
    assert!(
        crate::common::DEMOS_YAML.contains(from),
        "fixture text `{from}` not found"
    );
    let text = crate::common::DEMOS_YAML.replacen(from, to, 1);
    DemoTable::from_yaml(&text, "demos.yaml", &crate::common::recycling())
        .unwrap_err()
        .to_string()
}

fn line_of(needle: &str) -> usize {
    crate::common::DEMOS_YAML
        .lines()
        .position(|l| l.contains(needle))
        .unwrap()
        + 1
}

#[test]
fn unknown_action_names_demo_and_row() {
    let e = variant(
        "Demo2: [GrR], Learned2: [TcL]",
        "Demo2: [GRR], Learned2: [TcL]",
    );
    let line = line_of("{state: \"(Ball, Ball)\"");
    assert!(
        e.starts_with(&format!("demos.yaml:{line}: column Demo2, row 5 (Ball, Ball): unknown action `GRR`; valid: TcL, TcR, TpL, TpR, GrL, GrR")),
        "{e}"
    );
}

#[test]
fn unknown_state_and_other_mistakes() {
    let e = variant("{state: \"(Box, ball)\"", "{state: \"(Box, Ball2)\"");
    assert!(e.contains("row 11: unknown state `(Box, Ball2)`"), "{e}");
    let e = variant("{state: \"(ball, Ball)\"", "{state: \"(ball, ball)\"");
    assert!(
        e.contains("row 15: state (ball, ball) already has row 13"),
        "{e}"
    );
    let e = variant("Learned2: [GrR]}", "Learned3: [GrR]}");
    assert!(
        e.contains("column Learned3, row 2 (E, Box): unknown column `Learned3`"),
        "{e}"
    );
    let e = variant("Demo2: [],", "");
    assert!(
        e.contains("column Demo2, row 1 (E, Ball): missing; write `[]`"),
        "{e}"
    );
    let e = variant("task: recycling", "task: kitchen");
    assert!(e.contains("the table is for task `kitchen`"), "{e}");
    let e = variant("ground_truth: Demo1", "ground_truth: Demo9");
    assert!(e.contains("`Demo9` is not a declared column"), "{e}");
    let e = variant("    of: Demo2", "    of: Learned1");
    assert!(e.contains("columns[3].of"), "{e}");
    let e = variant("ground_truth: Demo1", "ground_truth: Demo1\nextra: 1");
    assert!(e.contains("unknown field `extra`"), "{e}");
}

#[test]
fn from_path_reads_the_shipped_file() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../datasets/recycling/demos.yaml"
    );
    assert_eq!(
        DemoTable::from_path(path, &crate::common::recycling()).unwrap(),
        table()
    );
}
