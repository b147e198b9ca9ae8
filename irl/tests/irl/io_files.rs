//! The example input files under `examples/birl/` for `pipeline birl`: they must stay equal
//! to the test fixtures (regenerate with `IRL_WRITE_EXAMPLES=1 cargo test -p irl --test
//! io_files`), parse, and give Table I's results through the file interface.

use crate::common::*;
use irl::io::{BirlReport, run_files};
use std::path::PathBuf;

fn example(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/birl")).join(name)
}

fn mdp_json() -> String {
    let mdp = recycling_mdp(0.9);
    let rows: Vec<String> = mdp
        .to_nested()
        .iter()
        .map(|rows| {
            let inner: Vec<String> = rows
                .iter()
                .map(|row| serde_json::to_string(row).unwrap())
                .collect();
            format!("    [\n      {}\n    ]", inner.join(",\n      "))
        })
        .collect();
    let states: Vec<String> = (0..N_STATES).map(state_name).collect();
    format!(
        "{{\n  \"gamma\": 0.9,\n  \"eta\": 5.0,\n  \"rmax\": 1.0,\n  \"delta\": 0.1,\n  \"steps\": 3000,\n  \"seed\": 1,\n  \"states\": {},\n  \"actions\": {},\n  \"p\": [\n{}\n  ]\n}}\n",
        serde_json::to_string(&states).unwrap(),
        serde_json::to_string(&ACTION_NAMES).unwrap(),
        rows.join(",\n")
    )
}

fn demos_json(demos: &[(usize, usize)]) -> String {
    let pairs: Vec<String> = demos.iter().map(|(x, a)| format!("[{x}, {a}]")).collect();
    format!("[\n  {}\n]\n", pairs.join(",\n  "))
}

#[test]
fn example_files_match_fixtures() {
    let files = [
        ("recycling_mdp.json", mdp_json()),
        ("recycling_demo1.json", demos_json(&demo1())),
        ("recycling_demo2.json", demos_json(&demo2())),
    ];
    for (name, expected) in files {
        let path = example(name);
        if std::env::var_os("IRL_WRITE_EXAMPLES").is_some() {
            std::fs::write(&path, &expected).unwrap();
        }
        let actual = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(
            actual, expected,
            "{name} is stale: run IRL_WRITE_EXAMPLES=1 cargo test -p irl --test io_files"
        );
    }
}

#[test]
fn table1_through_the_file_interface() {
    let report = run_files(
        &example("recycling_mdp.json"),
        &example("recycling_demo1.json"),
    )
    .unwrap();
    assert_eq!(report.n_pairs, 21);
    for (x, set) in demo1_sets() {
        assert!(
            set.contains(&report.policy[x]),
            "state {}: {}",
            state_name(x),
            report.to_text()
        );
    }
    let report = run_files(
        &example("recycling_mdp.json"),
        &example("recycling_demo2.json"),
    )
    .unwrap();
    for (x, a) in learned2() {
        assert_eq!(
            report.policy[x],
            a,
            "state {}: {}",
            state_name(x),
            report.to_text()
        );
    }
    let text = report.to_text();
    assert!(
        text.contains("(Ball, Ball)") && text.contains("TcL"),
        "{text}"
    );
    let back: BirlReport = serde_json::from_str(&report.to_json()).unwrap();
    assert_eq!(back, report);
    println!("{text}");
}
