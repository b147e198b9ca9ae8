//! End to end: kill -9 at any moment, then rerun; two concurrent runs in one workspace.

mod common;
use common::Ws;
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

#[test]
fn kill_9_at_any_moment_then_rerun_gives_the_same_lock() {
    let clean = Ws::new(&chain());
    clean.ok(&["run", "-j", "1"]);
    let expected = clean.read("pipeline.lock");
    for kill_after_ms in [5, 90, 250, 420] {
        let ws = Ws::new(&chain());
        let mut child = ws.cmd(&["-q", "run", "-j", "1"]).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(kill_after_ms));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let r = ws.ok(&["--json", "run", "-j", "1"]).json();
        assert_eq!(
            ws.read("pipeline.lock"),
            expected,
            "killed after {kill_after_ms} ms"
        );
        ws.ok(&["verify"]);
        if kill_after_ms >= 250 {
            assert!(
                r["cached"].as_u64().unwrap() > 0,
                "finished stages are kept: {r}"
            );
        }
        // No stray temp files survive the next run.
        let tmp: Vec<_> = std::fs::read_dir(ws.file("artifacts/tmp"))
            .map(|d| d.flatten().collect())
            .unwrap_or_default();
        assert!(tmp.is_empty(), "{tmp:?}");
    }
}

#[test]
fn two_concurrent_runs_corrupt_nothing_and_the_second_says_who_it_waits_for() {
    let clean = Ws::new(&chain());
    clean.ok(&["run"]);
    let expected = clean.read("pipeline.lock");
    let ws = Ws::new(&chain());
    let a = ws
        .cmd(&["--json", "run"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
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
