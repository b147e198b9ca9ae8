//! Three gaps a review of issue 29's fixes left: `status` checks the local run cache against
//! the lock as `run` does (a poisoned entry for a key the lock records is not "up to date"
//! when the run will refuse it and compute); every run of a pipeline whose `env:` names look
//! like secrets says so (a run that warned is never replayed silently from a no-op record);
//! `exp promote` rewrites a value written inside a flow mapping (`params: {ms: 2500}`).

use crate::common::workspace;
use serde_json::Value;

/// A plain stage, a 3-instance matrix and a combiner over it.
const SMALL: &str = "version: 1\nseed: 7\nstages:\n  base:\n    uses: random_vector\n    params: {n: 4, scale: 1}\n  sweep:\n    uses: random_vector\n    matrix: {trial: {range: [1, 4]}}\n    params: {n: 4, scale: \"${matrix.trial}\"}\n  total:\n    uses: combine\n    params: {op: sum}\n    inputs: {parts: sweep.vector}\n";

/// The value of `name: value` in stage `stage`'s block of a lock.
fn locked(lock: &str, stage: &str, name: &str) -> String {
    let head = format!("  {stage}:");
    let prefix = format!("{name}: ");
    lock.lines()
        .skip_while(|l| *l != head)
        .skip(1)
        .take_while(|l| l.starts_with("    "))
        .find_map(|l| l.trim().strip_prefix(&prefix).map(str::to_string))
        .unwrap_or_else(|| panic!("no `{name}` in block `{stage}` of\n{lock}"))
}

#[test]
fn status_refuses_a_run_cache_entry_the_lock_contradicts_as_run_does() {
    let ws = workspace(SMALL);
    ws.ok(&["run", "-q"]);
    let lock = ws.read("pipeline.lock");
    let key = locked(&lock, "total", "key");
    // The entry of `total` now claims another true object as its output.
    let path = ws.file(&format!("artifacts/runs/{}/{}.json", &key[..2], &key[2..]));
    let mut entry: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    entry["outputs"]["combined"] = Value::String(locked(&lock, "base", "vector"));
    std::fs::write(&path, serde_json::to_vec(&entry).unwrap()).unwrap();

    let s = ws.ok(&["--json", "status"]).json();
    assert_eq!(s["up_to_date"], false, "{s}");
    let total = s["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|st| st["stage"] == "total")
        .unwrap();
    assert_eq!(total["action"], "run", "{total}");
    let why = total["reasons"][0]["text"].as_str().unwrap();
    assert!(
        why.contains(&key[..12]) && why.contains("the lock wins"),
        "{why}"
    );
    // What status said is what the run does: it computes `total`, and only that.
    let r = ws.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 1, "{r}");
    assert_eq!(ws.read("pipeline.lock"), lock);
    assert_eq!(ws.ok(&["--json", "status"]).json()["up_to_date"], true);
}

/// A command stage that lists a secret-looking variable under `env:`.
const SECRET: &str = "version: 1\nseed: 1\nstages:\n  peek:\n    uses: command\n    shell: true\n    run: \"echo hi > {outputs.o}\"\n    outputs: {o: o.txt}\n    params: {env: [API_TOKEN]}\n";

#[test]
fn every_run_of_a_pipeline_with_a_secret_looking_env_name_warns() {
    let ws = workspace(SECRET);
    for n in 1..=3 {
        let r = ws.ok(&["run"]);
        assert!(
            r.stderr.contains("API_TOKEN") && r.stderr.contains("unsalted digest"),
            "run {n}: {}",
            r.stderr
        );
    }
    assert!(
        !ws.file("artifacts/noop").exists(),
        "a run that warned left a no-op record to replay silently"
    );
}

/// A stage whose params are one flow mapping.
const FLOW: &str =
    "version: 1\nseed: 1\nstages:\n  nap:\n    uses: sleep\n    params: {ms: 25, tag: a} # short\n";

#[test]
fn promote_rewrites_a_value_inside_a_flow_mapping() {
    let ws = workspace(FLOW);
    ws.ok(&["run", "-q"]);
    let r = ws.ok(&["--json", "run", "-q", "--set", "nap.ms=40"]).json();
    let name = r["experiment"].as_str().unwrap().to_string();
    ws.ok(&["exp", "promote", &name]);
    assert!(
        ws.read("pipeline.yaml")
            .contains("    params: {ms: 40, tag: a} # short\n"),
        "{}",
        ws.read("pipeline.yaml")
    );
    ws.ok(&["verify"]);
    let again = ws.ok(&["--json", "run"]).json();
    assert_eq!(
        again["executed"], 0,
        "the promoted result is the baseline's"
    );
}
