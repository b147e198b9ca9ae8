//! `pipeline init`: the paper's pipeline and datasets written from the copies embedded in the
//! binary, so `pipeline run` reproduces the paper outside a checkout; and the hint a run gives
//! where there is no pipeline file.

use crate::common::pipeline;

const FILES: &[&str] = &[
    "pipeline.yaml",
    "pipeline.lock",
    "datasets/world.yaml",
    "datasets/recycling/task.yaml",
    "datasets/recycling/demos.yaml",
    "datasets/paper/results.yaml",
];

#[test]
fn a_run_without_a_pipeline_file_says_how_to_get_one() {
    let dir = tempfile::tempdir().unwrap();
    let r = pipeline().run(dir.path(), &["run"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("pipeline init"), "{}", r.stderr);
}

#[test]
fn init_writes_the_repository_copies_and_never_clobbers() {
    let dir = tempfile::tempdir().unwrap();
    let r = pipeline().run(dir.path(), &["init", "paper"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for rel in FILES {
        assert_eq!(
            std::fs::read(dir.path().join("paper").join(rel)).unwrap(),
            std::fs::read(repo.join(rel)).unwrap(),
            "{rel}"
        );
    }
    // Again: nothing differs, nothing to do.
    assert_eq!(pipeline().run(dir.path(), &["init", "paper"]).code, 0);
    // A file edited by the user is not overwritten without --force.
    let world = dir.path().join("paper/datasets/world.yaml");
    std::fs::write(&world, "# mine\n").unwrap();
    let r = pipeline().run(dir.path(), &["init", "paper"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("datasets/world.yaml"), "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(&world).unwrap(), "# mine\n");
    assert_eq!(
        pipeline()
            .run(dir.path(), &["init", "paper", "--force"])
            .code,
        0
    );
    assert_ne!(std::fs::read_to_string(&world).unwrap(), "# mine\n");
}

/// The whole paper from the embedded copies reproduces the committed lock bit for bit
/// (release only: the debug build would take minutes).
#[test]
#[cfg_attr(debug_assertions, ignore = "runs the whole paper; run with --release")]
fn the_embedded_paper_runs_elsewhere_and_matches_the_committed_lock() {
    let dir = tempfile::tempdir().unwrap();
    assert_eq!(pipeline().run(dir.path(), &["init", "-q"]).code, 0);
    let lock = std::fs::read_to_string(dir.path().join("pipeline.lock")).unwrap();
    let r = pipeline().run(dir.path(), &["run", "-q", "-j", "2"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let after = std::fs::read_to_string(dir.path().join("pipeline.lock")).unwrap();
    if let Some((n, (a, b))) = lock
        .lines()
        .zip(after.lines())
        .enumerate()
        .find(|(_, (a, b))| a != b)
    {
        panic!(
            "the run changed the committed lock at line {}: `{a}` became `{b}`; regenerate it with `pipeline run` and commit",
            n + 1
        );
    }
    assert_eq!(
        lock.len(),
        after.len(),
        "the run changed the committed lock's length"
    );
    let report = std::fs::read_to_string(dir.path().join("results/report/report.md")).unwrap();
    assert!(report.contains("Table I"), "{report}");
}
