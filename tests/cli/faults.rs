//! End to end: kill -9 at any moment, then rerun; two concurrent runs in one workspace.

use crate::common::{Ws, workspace};
use std::time::Duration;

/// Ten chained 60 ms sleeps plus a 4-item matrix: long enough to be killed mid-run.
fn chain() -> String {
    let mut p = String::from("version: 1\nseed: 3\nstages:\n");
    for i in 0..10 {
        p += &format!("  s{i}:\n    uses: sleep\n    params: {{ms: 60, tag: {i}}}\n");
        if i > 0 {
            p += &format!("    inputs: {{after: s{}.done}}\n", i - 1);
        }
    }
    p += "  m:\n    uses: random_vector\n    matrix: {t: [1, 2, 3, 4]}\n    params: {n: 2}\n";
    p += "  sum:\n    uses: combine\n    params: {op: sum}\n    inputs: {parts: m.vector}\n";
    p
}

/// Number of run-cache entries written so far (one per finished instance).
fn finished(ws: &Ws) -> usize {
    let mut n = 0;
    for sub in std::fs::read_dir(ws.file("artifacts/runs"))
        .into_iter()
        .flatten()
        .flatten()
    {
        n += std::fs::read_dir(sub.path())
            .map(|d| d.count())
            .unwrap_or(0);
    }
    n
}

#[test]
fn kill_9_at_any_moment_then_rerun_gives_the_same_lock() {
    let clean = workspace(&chain());
    clean.ok(&["run", "-j", "1"]);
    let expected = clean.read("pipeline.lock");
    // Kill right away, then once 1, 3 and 6 instances have finished (polling the store, so
    // a slow machine moves the moments rather than failing the test).
    for after in [0usize, 1, 3, 6] {
        let ws = workspace(&chain());
        let mut child = ws.cmd(&["-q", "run", "-j", "1"]).spawn().unwrap();
        let t0 = std::time::Instant::now();
        while finished(&ws) < after && t0.elapsed() < Duration::from_secs(30) {
            std::thread::sleep(Duration::from_millis(2));
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let r = ws.ok(&["--json", "run", "-j", "1"]).json();
        assert_eq!(
            ws.read("pipeline.lock"),
            expected,
            "killed after {after} finished instances"
        );
        ws.ok(&["verify"]);
        assert!(
            r["cached"].as_u64().unwrap() >= after as u64,
            "finished stages are kept: {r}"
        );
        // No stray temp files survive the next run.
        let tmp: Vec<_> = std::fs::read_dir(ws.file("artifacts/tmp"))
            .map(|d| d.flatten().collect())
            .unwrap_or_default();
        assert!(tmp.is_empty(), "{tmp:?}");
    }
}

#[test]
fn two_concurrent_runs_corrupt_nothing_and_the_second_says_who_it_waits_for() {
    let clean = workspace(&chain());
    clean.ok(&["run"]);
    let expected = clean.read("pipeline.lock");
    let ws = workspace(&chain());
    let a = ws
        .cmd(&["--json", "run"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Start the second run once the first holds the workspace lock (it writes its PID there,
    // over the text of the last holder, which the file keeps).
    let me = format!("pid {} (", a.id());
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(ws.file("artifacts/lock"))
        .unwrap_or_default()
        .starts_with(&me)
        && t0.elapsed() < Duration::from_secs(30)
    {
        std::thread::sleep(Duration::from_millis(2));
    }
    let b = ws
        .cmd(&["--json", "run"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(
        a.status.success() && b.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr)
    );
    let b_err = String::from_utf8_lossy(&b.stderr);
    assert!(
        b_err.contains("is locked by pid") && b_err.contains("waiting"),
        "{b_err}"
    );
    let b_json: serde_json::Value = serde_json::from_slice(&b.stdout).unwrap();
    assert_eq!(
        b_json["executed"], 0,
        "the second run finds everything done"
    );
    assert_eq!(ws.read("pipeline.lock"), expected);
    ws.ok(&["verify"]);
}
