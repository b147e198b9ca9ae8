//! Build once: the libraries `cargo run --release -- run` builds (the `pipeline` package's
//! normal and build dependencies) resolve with exactly the features that `cargo test
//! --workspace --release` resolves them with (every member, dev-dependencies included), so
//! the test command reuses the first command's build and only compiles the tests and the
//! crates only tests use. A dev-dependency or a member that asks a shared crate for another
//! feature makes this fail, naming the crate; the fix is to drop that request or to ask for
//! the same feature from the root package's `[dependencies]` (with a comment saying why).

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// Package ("name vX.Y.Z", with its path for a member) → the feature sets it resolves with
/// (two when host and target builds differ), from `cargo tree`.
fn features(args: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(&cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tree", "--frozen", "--prefix", "none", "--no-dedupe"])
        .args(["-f", "{p}|{f}"])
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("running {cargo} tree: {e}"));
    assert!(
        o.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut map: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8(o.stdout).unwrap().lines() {
        if let Some((p, f)) = line.split_once('|') {
            let p = p.trim_end_matches(" (proc-macro)").trim().to_string();
            map.entry(p).or_default().insert(f.trim().to_string());
        }
    }
    map
}

#[test]
fn the_test_build_resolves_the_binary_s_libraries_with_the_same_features() {
    let run = features(&["-p", "pipeline", "-e", "normal,build"]);
    let test = features(&["--workspace", "-e", "normal,build,dev"]);
    assert!(run.len() > 100, "{run:?}");
    assert!(
        test.keys().any(|k| k.starts_with("proptest "))
            && !run.keys().any(|k| k.starts_with("proptest ")),
        "the test graph has the dev-dependencies, the run graph not"
    );
    let mut differ = Vec::new();
    for (p, f) in &run {
        match test.get(p) {
            Some(t) if t == f => {}
            t => differ.push(format!("{p}: run {f:?}, test {t:?}")),
        }
    }
    assert!(
        differ.is_empty(),
        "these crates would compile twice (and everything above them):\n{}",
        differ.join("\n")
    );
    // The test build adds crates (proptest, testsupport and theirs), never removes one.
    assert!(test.len() > run.len());
}
