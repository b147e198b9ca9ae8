//! The developer's and the cluster's subcommands (`bench-engine`, `worker`) stay available
//! but are not listed in `--help`, which lists every command meant for people.

use crate::common::pipeline;

/// The subcommand names `pipeline --help` lists (the first word of each line under
/// `Commands:`).
fn listed() -> Vec<String> {
    let dir = tempfile::tempdir().unwrap();
    let out = pipeline().expect(dir.path(), &["--help"], 0).stdout;
    out.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn help_lists_the_commands_for_people_but_not_bench_engine_or_worker() {
    let names = listed();
    for shown in [
        "run", "status", "verify", "exp", "archive", "inspect", "metrics",
    ] {
        assert!(names.iter().any(|n| n == shown), "{shown} in {names:?}");
    }
    for hidden in ["bench-engine", "worker"] {
        assert!(!names.iter().any(|n| n == hidden), "{hidden} in {names:?}");
    }
}

#[test]
fn the_hidden_commands_still_run() {
    let dir = tempfile::tempdir().unwrap();
    let help = pipeline()
        .expect(dir.path(), &["bench-engine", "--help"], 0)
        .stdout;
    assert!(help.contains("--peer-runs"), "{help}");
    let store = dir.path().join("missing/artifacts");
    let jobs = store.join("slurm/x/jobs.json");
    let err = pipeline()
        .expect(
            dir.path(),
            &[
                "worker",
                "--store",
                store.to_str().unwrap(),
                jobs.to_str().unwrap(),
            ],
            2,
        )
        .stderr;
    assert!(err.contains("does not exist here"), "{err}");
}
