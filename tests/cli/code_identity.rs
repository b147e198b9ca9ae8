//! Code identity, end to end: a copy of this workspace is built, runs the paper (and must lock
//! exactly the committed bytes, so the code digests do not depend on where the sources live),
//! then gets an edit to the BIRL crate (`irl/src`) and is rebuilt. `status --why` must then
//! name exactly the stages whose kinds run BIRL, each for "code of `irl` changed", and a run
//! must re-execute those and change nothing but their keys and code digests in the lock.
//!
//! It builds the workspace twice in `target/tmp/code-identity` (minutes the first time,
//! incremental after), so it is ignored in the README's test command and run by `.ci/run`
//! with `--ignored`. The registry crates are not what it tests: their builds are taken from
//! this build's target directory (hard links of their compiled files, copies of their
//! fingerprints and build-script outputs; cargo names them alike wherever the workspace
//! lives), so the copy compiles only the workspace's own crates, all of them, from its own
//! sources, and without debug info (line tables change no code digest and no result).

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

/// The workspace's own packages: those of `Cargo.lock` (the copy's, equal to this one's)
/// without a source.
fn own_packages(ws: &Path) -> BTreeSet<String> {
    let lock = std::fs::read_to_string(ws.join("Cargo.lock")).unwrap();
    lock.split("[[package]]")
        .skip(1)
        .filter(|block| !block.contains("\nsource = "))
        .map(|block| {
            let name = block.lines().find_map(|l| l.strip_prefix("name = \""));
            name.and_then(|l| l.strip_suffix('"'))
                .expect("a package has a name")
                .to_string()
        })
        .collect()
}

/// The crate an entry of `deps/`, `build/` or `.fingerprint/` belongs to: its name up to the
/// `-<hash>` cargo appends, `lib` dropped for library files (`libserde-1a2b.rlib` → `serde`,
/// `serde-1a2b.d` → `serde`), both spellings returned.
fn entry_crate(file: &str) -> [String; 2] {
    let stem = file.split('.').next().unwrap_or(file);
    let name = stem
        .rsplit_once('-')
        .map_or(stem, |(n, _)| n)
        .replace('-', "_");
    let bare = name.strip_prefix("lib").unwrap_or(&name).to_string();
    [name, bare]
}

/// `from` into `to` with the modification times kept (cargo's freshness checks compare them).
fn copy_keeping_mtimes(from: &Path, to: &Path) {
    if from.is_dir() {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap().flatten() {
            copy_keeping_mtimes(&e.path(), &to.join(e.file_name()));
        }
    } else {
        std::fs::copy(from, to).unwrap();
        let mtime = std::fs::metadata(from).unwrap().modified().unwrap();
        let f = std::fs::File::options().write(true).open(to).unwrap();
        f.set_modified(mtime).unwrap();
    }
}

/// Seeds the copy's `release/` with this build's dependencies (`ours`: this test binary's
/// `target/release`): every entry of `deps/`, `build/` and `.fingerprint/` but those of the
/// workspace's own crates and those already there. Files in `deps/` are hard-linked (rustc
/// replaces an output by renaming a new file over it, so neither side can change the
/// other's); fingerprints and build-script directories are copied (cargo writes those in
/// place). The names cargo gives the dependencies' files do not depend on where the
/// workspace lives, so the copy's cargo finds them fresh; a library named otherwise than its
/// package (rustls-webpki's `webpki`) is why entries are chosen by what they are not.
fn seed_dependency_builds(ours: &Path, ws: &Path, release: &Path) {
    let own: BTreeSet<String> = own_packages(ws)
        .into_iter()
        .map(|n| n.replace('-', "_"))
        .collect();
    for dir in ["deps", "build", ".fingerprint"] {
        std::fs::create_dir_all(release.join(dir)).unwrap();
        for e in std::fs::read_dir(ours.join(dir))
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            let to = release.join(dir).join(&name);
            if entry_crate(&name).iter().any(|n| own.contains(n)) || to.symlink_metadata().is_ok() {
                continue;
            }
            if dir != "deps" || std::fs::hard_link(e.path(), &to).is_err() {
                copy_keeping_mtimes(&e.path(), &to);
            }
        }
    }
}

/// Whether `name` is one of the variables cargo sets for this test process (`OUT_DIR`,
/// `CARGO_MANIFEST_DIR`, `CARGO_PKG_*`, ...) that no shell running `cargo build` has. Build
/// scripts may rebuild when one of them changes (ring's names `OUT_DIR` and
/// `CARGO_MANIFEST_DIR` in `rerun-if-env-changed`), and cargo compares the values in its own
/// environment, so the copy's cargo runs without them.
fn is_test_env(name: &std::ffi::OsStr) -> bool {
    let name = name.to_string_lossy();
    name == "OUT_DIR"
        || name == "CARGO_PRIMARY_PACKAGE"
        || name == "CARGO_TARGET_TMPDIR"
        || [
            "CARGO_PKG_",
            "CARGO_MANIFEST_",
            "CARGO_CRATE_",
            "CARGO_BIN_",
        ]
        .iter()
        .any(|p| name.starts_with(p))
}

/// Builds the copy's binary in `target` (its own crates without debug info), returning it.
/// With the default features, as `cargo build --release` and the test build resolve them
/// (`build_once.rs`), so every registry crate resolves as in the seeded builds; without them,
/// serde, clap, nalgebra and what uses them resolve other features and compile again.
fn build(ws: &Path, target: &Path) -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let own = own_packages(ws);
    let no_debug = own.iter().flat_map(|p| {
        [
            "--config".to_string(),
            format!("profile.release.package.{p}.debug=false"),
        ]
    });
    let mut cmd = Command::new(cargo);
    for (name, _) in std::env::vars_os().filter(|(k, _)| is_test_env(k)) {
        cmd.env_remove(name);
    }
    let st = cmd
        .args(["build", "--release", "--locked", "--bin", "pipeline"])
        .args(no_debug)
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
    let ours = Path::new(env!("CARGO_BIN_EXE_pipeline")).parent().unwrap();
    seed_dependency_builds(ours, &ws, &target.join("release"));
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
