//! The example pipelines through the real `pipeline` binary, in temporary copies of the
//! repository layout: `examples/affordances.yaml` runs, is deterministic (two workspaces at
//! -j1 and -j2 give the same lock and results), reruns from the cache, and
//! `examples/baltazar.yaml` runs on the real data (an ignored test: it needs `BALTAZAR_DATA`).

use std::path::{Path, PathBuf};
use testsupport::Binary;
use testsupport::prerequisite::baltazar_dir;

/// The repository root.
fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A temporary copy of the parts of the repository the example reads.
fn layout() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let root = repo();
    for rel in [
        "examples/affordances.yaml",
        "examples/baltazar.yaml",
        "datasets/world.yaml",
        "datasets/recycling/task.yaml",
        "datasets/recycling/demos.yaml",
    ] {
        let to = dir.path().join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(root.join(rel), &to).unwrap();
    }
    dir
}

/// `pipeline run -f FILE ARGS` from the repository root; its stdout and stderr together.
fn pipeline(bin: &Binary, file: &Path, args: &[&str]) -> String {
    let file = file.to_str().unwrap();
    let r = bin.expect(&repo(), &[&["run", "-f", file], args].concat(), 0);
    format!("{}{}", r.stdout, r.stderr)
}

fn read(dir: &Path, rel: &str) -> Vec<u8> {
    std::fs::read(dir.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

#[test]
fn the_example_pipeline_runs_and_is_deterministic() {
    let bin = crate::common::pipeline();
    let a = layout();
    let b = layout();
    let fa = a.path().join("examples/affordances.yaml");
    let fb = b.path().join("examples/affordances.yaml");
    pipeline(&bin, &fa, &["-j", "1"]);
    pipeline(&bin, &fb, &["-j", "2"]);
    let ex_a = a.path().join("examples");
    let ex_b = b.path().join("examples");
    assert_eq!(
        read(&ex_a, "affordances.lock"),
        read(&ex_b, "affordances.lock")
    );
    for rel in [
        "affordances.results/trials/trials.csv",
        "affordances.results/discretize/trials.tsv",
        "affordances.results/affordances/network.json",
        "affordances.results/affordances/network.svg",
        "affordances.results/affordances/uses.md",
        "affordances.results/recognition/errors.csv",
        "affordances.results/recognition/errors.png",
        "affordances.results/demonstrations/demonstrations.mcap",
        "affordances.results/demonstrations/pairs.json",
        "affordances.results/imported/pairs.json",
        "affordances.results/updated/network.json",
    ] {
        assert_eq!(
            read(&ex_a, rel),
            read(&ex_b, rel),
            "{rel} differs between runs"
        );
    }
    // Imported pairs equal the recorded ones (the MCAP round trip inside the pipeline).
    assert_eq!(
        read(&ex_a, "affordances.results/imported/pairs.json"),
        read(&ex_a, "affordances.results/demonstrations/pairs.json")
    );
    // A second run executes nothing.
    let again = pipeline(&bin, &fa, &[]);
    assert!(again.contains("0 executed"), "{again}");
    // The default run's external-view errors are in the paper's band.
    let errors =
        String::from_utf8(read(&ex_a, "affordances.results/recognition/errors.csv")).unwrap();
    for line in errors.lines().filter(|l| l.starts_with("external_view,")) {
        let f: Vec<&str> = line.split(',').collect();
        let e: f64 = f[5].parse().unwrap();
        assert!((0.10..=0.15).contains(&e), "{line}");
    }
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn the_baltazar_example_runs_on_the_real_data() {
    let bin = crate::common::pipeline();
    let Some(data) = baltazar_dir() else {
        return;
    };
    let a = layout();
    let file = a.path().join("examples/baltazar.yaml");
    let set = format!("params.trials_file={}", data.join("affdata.tsv").display());
    // Pointing the pipeline at other data with --set is an experiment: its results are kept
    // beside the example's own, under examples/baltazar.experiments/real/.
    pipeline(
        &bin,
        &file,
        &["--exp", "real", "--set", &set, "--allow-outside"],
    );
    let ex = a.path().join("examples/baltazar.experiments/real");
    let s1 = String::from_utf8(read(&ex, "results/s1/summary.md")).unwrap();
    assert!(s1.contains("| this network | -1322.1"), "{s1}");
    // The GPL table itself is never published.
    assert!(!ex.join("results/trials/trials.tsv").exists());
    assert!(ex.join("results/trials/summary.md").exists());
}
