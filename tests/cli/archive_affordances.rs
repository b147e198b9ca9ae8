//! The affordance example (`examples/affordances.yaml`, whose inputs live outside its
//! workspace in `../datasets/`) archived, then restored and verified in another directory
//! after the original copy is gone.

use crate::common::pipeline;
use serde_json::Value;
use std::path::Path;
use testsupport::blake3_hex;
use testsupport::files::copy_tree;

const REPO: &str = env!("CARGO_MANIFEST_DIR");

#[test]
fn the_affordance_example_archives_and_re_executes_elsewhere() {
    let root = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(root.path().join("examples")).unwrap();
    std::fs::copy(
        Path::new(REPO).join("examples/affordances.yaml"),
        root.path().join("examples/affordances.yaml"),
    )
    .unwrap();
    copy_tree(
        &Path::new(REPO).join("datasets"),
        &root.path().join("datasets"),
        &[],
    );
    let f = ["-f", "examples/affordances.yaml"];
    let pipeline = pipeline();
    pipeline.expect(root.path(), &[&f[..], &["run", "-q"]].concat(), 0);
    pipeline.expect(root.path(), &[&f[..], &["archive", "-q"]].concat(), 0);
    let lock = std::fs::read_to_string(root.path().join("examples/affordances.lock")).unwrap();

    let v: Value = pipeline
        .expect(
            root.path(),
            &["inspect", "--json", "examples/affordances.mcap"],
            0,
        )
        .json();
    // Every stage the example declares (from the lock, which lists them all).
    let locked: Vec<&str> = lock
        .lines()
        .filter(|l| l.starts_with("  ") && !l.starts_with("   ") && l.ends_with(':'))
        .map(|l| l.trim().trim_end_matches(':'))
        .collect();
    let stages: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(stages, locked);
    // Its inputs are the datasets above the workspace, byte for byte.
    let inputs = v["inputs"].as_array().unwrap();
    assert!(!inputs.is_empty());
    for i in inputs {
        let path = i["path"].as_str().unwrap();
        assert!(path.starts_with("../datasets/"), "{path}");
        let bytes = std::fs::read(root.path().join("examples").join(path)).unwrap();
        assert_eq!(i["blake3"], blake3_hex(&bytes), "{path}");
        assert_eq!(i["check"]["status"], "verified");
    }
    assert!(
        v["artifacts"]
            .as_array()
            .unwrap()
            .iter()
            .all(|a| a["check"]["status"] == "verified")
    );

    // Elsewhere, with the original tree gone.
    let other = tempfile::tempdir().unwrap();
    std::fs::copy(
        root.path().join("examples/affordances.mcap"),
        other.path().join("affordances.mcap"),
    )
    .unwrap();
    drop(root);
    let err = pipeline
        .expect(
            other.path(),
            &[
                "run",
                "--from-archive",
                "affordances.mcap",
                "--keep",
                "kept",
            ],
            0,
        )
        .stderr;
    assert!(
        err.contains("archived artifacts reproduced bit for bit"),
        "{err}"
    );
    let kept = other.path().join("kept");
    assert_eq!(
        std::fs::read(kept.join("up/datasets/world.yaml")).unwrap(),
        std::fs::read(Path::new(REPO).join("datasets/world.yaml")).unwrap()
    );
    assert_eq!(
        std::fs::read_to_string(kept.join("up/workspace/affordances.lock")).unwrap(),
        lock
    );
}
