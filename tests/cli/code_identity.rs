//! Code identity, end to end: a copy of this workspace is built, runs the paper (and must lock
//! exactly the committed bytes, so the code digests do not depend on where the sources live),
//! then gets an edit to the BIRL crate (`irl/src`) and is rebuilt. `status --why` must then
//! name exactly the stages whose kinds run BIRL, each for "code of `irl` changed", and a run
//! must re-execute those and change nothing but their keys and code digests in the lock.
//!
//! It builds the workspace twice in `target/tmp/code-identity` (minutes the first time,
//! incremental after), so it is ignored in the README's test command and run by `.ci/run`
//! with `--ignored`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use testsupport::Binary;

/// The kinds that call BIRL, written down from the code (stages/src/task): Table I, a Fig. 9
/// trial, imitation, the undemonstrated-states study, the several-states-left-out study and one
/// experimentation run of either kind (count model or through the network).
const BIRL_KINDS: &[&str] = &[
    "table1",
    "fig9_trial",
    "imitate",
    "undemonstrated",
    "experimentation_run",
    "experimentation_network_run",
    "held_out",
];

fn git_files(root: &Path) -> Vec<String> {
    let out = Command::new("git")
        .args(["ls-files", "-z"])
        .current_dir(root)
        .output()
        .expect("git runs");
    assert!(out.status.success(), "git ls-files failed");
    String::from_utf8(out.stdout)
        .unwrap()
        .split('\0')
        .filter(|f| !f.is_empty())
        .map(str::to_string)
        .collect()
}

/// Writes `files` of `from` into `to`, leaving files whose bytes are already there untouched
/// (their mtimes are what lets cargo rebuild incrementally on the next run).
fn sync(from: &Path, to: &Path, files: &[String]) {
    for f in files {
        let src = from.join(f);
        let Ok(bytes) = std::fs::read(&src) else {
            continue; // deleted in the work tree, not yet committed
        };
        let dst = to.join(f);
        if std::fs::read(&dst).ok().as_deref() == Some(bytes.as_slice()) {
            continue;
        }
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        std::fs::write(&dst, &bytes).unwrap();
    }
}

fn build(ws: &Path, target: &Path) -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let st = Command::new(cargo)
        .args([
            "build",
            "--release",
            "--locked",
            "--no-default-features",
            "--bin",
            "pipeline",
        ])
        .current_dir(ws)
        .env("CARGO_TARGET_DIR", target)
        .status()
        .expect("cargo runs");
    assert!(st.success(), "building the copy failed");
    target.join("release/pipeline")
}

/// The copy's binary with `args` in `ws`, which must succeed; its stdout.
fn pipeline(bin: &Path, ws: &Path, args: &[&str]) -> String {
    Binary::new(bin).expect(ws, args, 0).stdout
}

#[test]
#[ignore = "copies and rebuilds the workspace (minutes); .ci/run runs it with --ignored"]
fn an_edit_of_irl_reruns_exactly_the_stages_that_run_birl() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("code-identity");
    let ws = base.join("ws");
    let target = base.join("target");
    let files = git_files(root);
    sync(root, &ws, &files);
    let _ = std::fs::remove_dir_all(ws.join("artifacts"));
    let _ = std::fs::remove_dir_all(ws.join(".pipeline"));
    let _ = std::fs::remove_dir_all(ws.join("experiments"));
    let committed = std::fs::read_to_string(root.join("pipeline.lock")).unwrap();

    // The copy, built elsewhere, reproduces the committed lock: code digests included.
    let bin = build(&ws, &target);
    pipeline(&bin, &ws, &["run", "-j", "2", "-q"]);
    let before = std::fs::read_to_string(ws.join("pipeline.lock")).unwrap();
    assert!(
        before == committed,
        "a build of the copy locked other bytes than the committed pipeline.lock"
    );
    assert!(
        before.contains("\"irl\":"),
        "no stage records the irl crate"
    );

    // An edit that changes no result, only the code of the BIRL crate.
    let lib = ws.join("irl/src/lib.rs");
    let original = std::fs::read_to_string(&lib).unwrap();
    std::fs::write(
        &lib,
        format!("{original}\n// An edit for the code-identity test.\n"),
    )
    .unwrap();
    let bin = build(&ws, &target);
    let status = pipeline(&bin, &ws, &["status", "--why", "--json"]);
    std::fs::write(&lib, &original).unwrap();
    let status: serde_json::Value = serde_json::from_str(&status).unwrap();

    // Stage → kind from the plan itself (sweep members included); which kinds run BIRL is
    // the hand-written list above.
    let stages = status["stages"].as_array().unwrap();
    let expected: BTreeSet<String> = stages
        .iter()
        .filter(|st| BIRL_KINDS.contains(&st["kind"].as_str().unwrap()))
        .map(|st| st["stage"].as_str().unwrap().to_string())
        .collect();
    assert!(expected.contains("table1") && expected.contains("fig9_trial"));
    assert!(expected.iter().any(|s| s.starts_with("eta_sensitivity/")));
    let mut to_run = BTreeSet::new();
    for st in stages {
        let name = st["stage"].as_str().unwrap().to_string();
        match st["action"].as_str().unwrap() {
            "up_to_date" => {}
            "pending" => assert!(
                !expected.contains(&name),
                "{name} waits although its own code changed"
            ),
            action => {
                assert_eq!(action, "run", "{name}: {st}");
                for r in st["reasons"].as_array().unwrap() {
                    let text = r["text"].as_str().unwrap();
                    assert!(text.contains("code of `irl` changed"), "{name}: {text}");
                }
                to_run.insert(name);
            }
        }
    }
    assert_eq!(to_run, expected);

    // Re-executed (the binary holds the edited digest), they give the same bytes: only their keys and code digests move.
    pipeline(&bin, &ws, &["run", "-j", "2", "-q"]);
    let after = std::fs::read_to_string(ws.join("pipeline.lock")).unwrap();
    let (b, a): (Vec<&str>, Vec<&str>) = (before.lines().collect(), after.lines().collect());
    assert_eq!(b.len(), a.len());
    let mut moved = BTreeSet::new();
    let mut stage = String::new();
    for (x, y) in b.iter().zip(&a) {
        if let Some(name) = x.strip_prefix("  ").and_then(|l| l.strip_suffix(':'))
            && !name.starts_with(' ')
        {
            stage = name.trim_matches('"').to_string();
        }
        if x != y {
            let t = x.trim_start();
            // A matrix stage's or a sweep's items digest covers its instances' keys; their
            // outputs stay under `outputs:`, which must not move.
            assert!(
                ["key:", "code:", "items:"].iter().any(|p| t.starts_with(p)),
                "{stage}: `{x}` became `{y}`"
            );
            moved.insert(stage.clone());
        }
    }
    // The baseline's BIRL stages, and every sweep with a BIRL member (its items digest covers
    // its members' keys): `eta_sensitivity/…/table1` moves `experiments.eta_sensitivity`.
    let top: BTreeSet<String> = expected
        .iter()
        .map(|s| match s.split_once('/') {
            Some((sweep, _)) => format!("experiments.{sweep}"),
            None => s.clone(),
        })
        .collect();
    assert_eq!(moved, top);
    for f in files.iter().filter(|f| f.starts_with("results/")) {
        assert!(
            std::fs::read(ws.join(f)).ok() == std::fs::read(root.join(f)).ok(),
            "{f} changed"
        );
    }
}
