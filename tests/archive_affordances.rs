//! The affordance example (`examples/affordances.yaml`, whose inputs live outside its
//! workspace in `../datasets/`) archived, then restored and verified in another directory
//! after the original copy is gone.

use serde_json::Value;
use std::path::Path;
use std::process::Command;

const REPO: &str = env!("CARGO_MANIFEST_DIR");

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

fn pipeline(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_pipeline"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn the_affordance_example_archives_and_re_executes_elsewhere() {
    let root = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(root.path().join("examples")).unwrap();
    std::fs::copy(
        Path::new(REPO).join("examples/affordances.yaml"),
        root.path().join("examples/affordances.yaml"),
    )
    .unwrap();
    copy_dir(
        &Path::new(REPO).join("datasets"),
        &root.path().join("datasets"),
    );
    let f = ["-f", "examples/affordances.yaml"];
    let (code, _, err) = pipeline(root.path(), &[&f[..], &["run", "-q"]].concat());
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = pipeline(root.path(), &[&f[..], &["archive", "-q"]].concat());
    assert_eq!(code, 0, "{err}");
    let lock = std::fs::read_to_string(root.path().join("examples/affordances.lock")).unwrap();

    let (code, stdout, err) = pipeline(
        root.path(),
        &["inspect", "--json", "examples/affordances.mcap"],
    );
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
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
        assert_eq!(
            i["blake3"],
            blake3::hash(&bytes).to_hex().as_str(),
            "{path}"
        );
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
    let (code, _, err) = pipeline(
        other.path(),
        &[
            "run",
            "--from-archive",
            "affordances.mcap",
            "--keep",
            "kept",
        ],
    );
    assert_eq!(code, 0, "{err}");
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
