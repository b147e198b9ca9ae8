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

#[test]
fn bench_engine_writes_its_shapes_for_timing_by_hand_and_both_projects_make_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    let shapes = dir.path().join("shapes");
    pipeline().expect(
        dir.path(),
        &["bench-engine", "--write-shapes", shapes.to_str().unwrap()],
        0,
    );
    for (n, stages) in [("6", 6), ("200", 2)] {
        let ws = shapes.join(n).join("pipeline");
        pipeline().expect(&ws, &["run", "-q", "-j", "2"], 0);
        let make = shapes.join(n).join("make");
        let made = std::process::Command::new("make")
            .args(["-r", "-s", "-j", "2"])
            .current_dir(&make)
            .status();
        let Ok(made) = made else {
            // make is CI's and most machines'; without it only the pipeline side is checked.
            assert!(!testsupport::prerequisite::on_ci(), "make is not installed");
            continue;
        };
        assert!(made.success());
        let mut done = 0;
        for e in std::fs::read_dir(&make).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(stage) = name.strip_suffix(".done") else {
                continue;
            };
            // The fan-out's members are one matrix stage, `sweep`, whose outputs stay in the
            // store (a matrix stage is not published).
            if stage.starts_with("sweep_") {
                continue;
            }
            let published = ws.join(format!("results/{stage}/{name}"));
            let ours = std::fs::read(&published)
                .unwrap_or_else(|e| panic!("{}: {e}", published.display()));
            assert_eq!(ours, std::fs::read(e.path()).unwrap(), "{name}");
            done += 1;
        }
        assert_eq!(done, stages, "shape {n}");
    }
}
