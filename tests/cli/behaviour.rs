//! End to end: caching, early cutoff, restore, -j invariance, status --why, show, gc,
//! corrupt objects, verify and verify --rerun.

use crate::common::{Ws, basic, pipeline, workspace};

#[test]
fn a_second_run_is_a_no_op_and_leaves_the_lock_untouched() {
    let ws = basic();
    let r = ws.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 12);
    let lock = ws.read("pipeline.lock");
    let mtime = std::fs::metadata(ws.file("pipeline.lock"))
        .unwrap()
        .modified()
        .unwrap();
    let r = ws.ok(&["--json", "run"]).json();
    assert_eq!(
        (r["executed"].as_u64(), r["cached"].as_u64()),
        (Some(0), Some(12))
    );
    assert_eq!(r["lock_changed"], false);
    assert_eq!(ws.read("pipeline.lock"), lock);
    assert_eq!(
        std::fs::metadata(ws.file("pipeline.lock"))
            .unwrap()
            .modified()
            .unwrap(),
        mtime
    );
    assert_eq!(
        r["published"].as_array().unwrap().len(),
        0,
        "unchanged results are not rewritten"
    );
}

#[test]
fn outputs_are_bit_identical_across_job_counts() {
    let mut locks = Vec::new();
    let mut totals = Vec::new();
    for j in ["1", "2", "8"] {
        let ws = basic();
        ws.ok(&["run", "-j", j]);
        locks.push(ws.read("pipeline.lock"));
        totals.push(ws.read("results/total/combined.json"));
    }
    assert_eq!(locks[0], locks[1]);
    assert_eq!(locks[0], locks[2]);
    assert_eq!(totals[0], totals[2]);
    // The summed vector is the elementwise sum of the 8 sweep vectors, in matrix order.
    let ws = basic();
    ws.ok(&["run"]);
    let mut sum = vec![0.0f64; 3];
    for t in 0..4 {
        for s in [1, 10] {
            let r = ws.ok(&["show", &format!("sweep[trial={t},scale={s}].vector")]);
            let v: Vec<f64> = serde_json::from_str(&r.stdout).unwrap();
            sum.iter_mut().zip(&v).for_each(|(a, b)| *a += b);
        }
    }
    let total: Vec<f64> = serde_json::from_str(&ws.read("results/total/combined.json")).unwrap();
    assert_eq!(total, sum);
}

#[test]
fn identical_output_stops_re_execution_downstream() {
    let ws = basic();
    ws.ok(&["run"]);
    // `count` only counts elements: a new scale changes `base` but not `count`'s output.
    let r = ws.ok(&["--json", "--set", "base.scale=5", "run"]).json();
    let status = |label: &str| {
        r["instances"]
            .as_array()
            .unwrap()
            .iter()
            .find(|i| i["instance"] == label)
            .unwrap()["status"]
            .clone()
    };
    assert_eq!(status("base"), "executed");
    assert_eq!(status("count"), "executed");
    assert_eq!(status("report"), "cached", "early cutoff");
    assert_eq!(r["executed"], 2);
}

#[test]
fn reverting_a_param_is_a_restore_not_a_recompute() {
    let ws = basic();
    ws.ok(&["run"]);
    let lock1 = ws.read("pipeline.lock");
    let original = ws.read("pipeline.yaml");
    ws.write(
        "pipeline.yaml",
        &original.replace(
            "params: {n: \"${params.n}\", scale: \"${matrix.scale}\"}",
            "params: {n: 5, scale: \"${matrix.scale}\"}",
        ),
    );
    let r = ws.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 9);
    ws.write("pipeline.yaml", &original);
    let st = ws.ok(&["--json", "status"]).json();
    assert_eq!(st["up_to_date"], false);
    let r = ws.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 0);
    assert_eq!(ws.read("pipeline.lock"), lock1);
    // The same variant as an experiment: computed once more nowhere, the baseline untouched.
    let r = ws.ok(&["--json", "--set", "sweep.n=5", "run"]).json();
    assert_eq!(
        r["executed"], 0,
        "the variant's results are in the store already"
    );
    assert!(
        ws.read("experiments/sweep.n=5/pipeline.lock")
            .contains("sweep.n=5"),
        "overrides are recorded in the experiment's lock"
    );
    assert_eq!(ws.read("pipeline.lock"), lock1);
}

#[test]
fn status_why_names_the_exact_reason() {
    let ws = basic();
    ws.ok(&["run"]);
    let r = ws.ok(&["status", "--why"]);
    assert!(
        r.stdout.contains("up to date") && !r.stdout.contains(" run"),
        "{}",
        r.stdout
    );
    let r = ws.ok(&["--set", "params.n=4", "status", "--why"]);
    assert!(r.stdout.contains("param `n` changed 3 → 4"), "{}", r.stdout);
    assert!(
        r.stdout.contains("8 of 8: param `n` changed 3 → 4"),
        "{}",
        r.stdout
    );
    ws.write("data/offset.json", "[1, 2, 4]\n");
    let r = ws.ok(&["status", "--why"]);
    assert!(
        r.stdout.contains("input `data/offset.json` changed"),
        "{}",
        r.stdout
    );
    assert!(
        r.stdout.contains("count") && r.stdout.contains("pending"),
        "{}",
        r.stdout
    );
    let r = ws.ok(&["status", "--why", "--force", "total"]);
    assert!(r.stdout.contains("forced"), "{}", r.stdout);
    let fresh = basic();
    let r = fresh.ok(&["status", "--why"]);
    assert!(r.stdout.contains("no entry in the lock"), "{}", r.stdout);
}

#[test]
fn force_reruns_a_cached_stage_with_the_same_result() {
    let ws = basic();
    ws.ok(&["run"]);
    let lock = ws.read("pipeline.lock");
    let r = ws.ok(&["--json", "run", "--force", "total"]).json();
    assert_eq!(r["executed"], 1);
    assert_eq!(ws.read("pipeline.lock"), lock);
}

#[test]
fn targets_run_only_what_they_need() {
    let ws = basic();
    let r = ws.ok(&["--json", "run", "count"]).json();
    assert_eq!(r["executed"], 2);
    let lock = ws.read("pipeline.lock");
    assert!(
        lock.contains("  base:") && lock.contains("  count:") && !lock.contains("  sweep:"),
        "{lock}"
    );
}

#[test]
fn show_prints_artifacts_and_paths() {
    let ws = basic();
    ws.ok(&["run"]);
    let r = ws.ok(&["show", "total"]);
    assert_eq!(r.stdout, ws.read("results/total/combined.json"));
    let r = ws.ok(&["show", "--path", "base.vector"]);
    assert!(
        r.stdout.trim().contains("artifacts/objects/"),
        "{}",
        r.stdout
    );
    let r = ws.expect(&["show", "sweep"], 2);
    assert!(
        r.stderr.contains("matrix stage with 8 instances")
            && r.stderr.contains("sweep[trial=0,scale=1].vector"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["show", "base.nope"], 2);
    assert!(r.stderr.contains("no output `nope`"), "{}", r.stderr);
}

#[test]
fn dag_formats() {
    let ws = basic();
    let r = ws.ok(&["dag"]);
    assert!(
        r.stdout.contains("sweep (random_vector) ×8") && r.stdout.contains("parts <- sweep.vector"),
        "{}",
        r.stdout
    );
    let r = ws.ok(&["dag", "--format", "dot"]);
    assert!(
        r.stdout.starts_with("digraph pipeline {") && r.stdout.contains("\"sweep\" -> \"total\""),
        "{}",
        r.stdout
    );
    let j = ws.ok(&["dag", "--format", "json"]).json();
    assert_eq!(j["stages"].as_array().unwrap().len(), 5);
    assert_eq!(j["stages"][1]["instances"], 8);
}

/// Where the store keeps `artifact` (`pipeline show --path`).
fn stored_path(ws: &Ws, artifact: &str) -> String {
    ws.ok(&["show", "--path", artifact])
        .stdout
        .trim()
        .to_string()
}

#[test]
fn a_corrupt_object_is_detected_reported_and_recomputed() {
    let ws = basic();
    ws.ok(&["run"]);
    let lock = ws.read("pipeline.lock");
    let target = stored_path(&ws, "base.vector");
    std::fs::write(&target, b"[0,0,0]\n").unwrap();
    let v = ws.expect(&["verify"], 1);
    assert!(
        v.stderr.contains("base.vector") && v.stderr.contains("corrupt"),
        "{}",
        v.stderr
    );
    let r = ws.ok(&["run"]);
    assert!(
        r.stderr.contains("missing") || r.stderr.contains("corrupt"),
        "{}",
        r.stderr
    );
    assert_eq!(ws.read("pipeline.lock"), lock);
    assert_ne!(std::fs::read(&target).unwrap(), b"[0,0,0]\n");
    ws.ok(&["verify"]);
}

#[test]
fn a_corrupt_object_read_as_input_is_never_used() {
    let ws = basic();
    ws.ok(&["run"]);
    let before = ws.read("results/total/combined.json");
    // Corrupt one sweep item while keeping size and mtime, so only a re-hash can tell.
    let path = stored_path(&ws, "sweep[trial=2,scale=10].vector");
    let meta = std::fs::metadata(&path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[1] = if bytes[1] == b'1' { b'2' } else { b'1' };
    std::fs::write(&path, &bytes).unwrap();
    std::fs::File::options()
        .write(true)
        .open(&path)
        .unwrap()
        .set_modified(meta.modified().unwrap())
        .unwrap();
    // The forced stage reads the corrupt item: it is reported, quarantined and recomputed
    // within the same run, and the result is the same as before.
    let r = ws.ok(&["run", "--force", "total"]);
    assert!(r.stderr.contains("corrupt"), "{}", r.stderr);
    assert_eq!(
        ws.read("results/total/combined.json"),
        before,
        "a corrupt input must never be used"
    );
    assert_ne!(std::fs::read(&path).unwrap(), bytes);
    ws.ok(&["verify"]);
}

#[test]
fn verify_finds_a_lock_that_no_longer_matches() {
    let ws = basic();
    ws.ok(&["run"]);
    ws.ok(&["verify"]);
    let original = ws.read("pipeline.yaml");
    ws.write("pipeline.yaml", &original.replace("  n: 3\n", "  n: 4\n"));
    let v = ws.expect(&["verify"], 1);
    assert!(
        v.stderr.contains("lock no longer matches") && v.stderr.contains("param `n` changed 3 → 4"),
        "{}",
        v.stderr
    );
    ws.write("pipeline.yaml", &original);
    std::fs::remove_file(ws.file("results/total/combined.json")).unwrap();
    let v = ws.expect(&["--json", "verify"], 1).json();
    assert!(
        v["problems"]
            .to_string()
            .contains("results/total/combined.json is missing"),
        "{v}"
    );
    ws.ok(&["run"]);
    ws.ok(&["verify"]);
    ws.ok(&["verify", "--rerun"]);
}

const NONDET: &str = "version: 1\nseed: 1\nstages:\n  fine:\n    uses: random_vector\n    params: {n: 2}\n  noisy:\n    uses: test_nondeterministic\n  sweep:\n    uses: test_nondeterministic\n    matrix: {t: [1, 2, 3]}\n";

#[test]
fn verify_rerun_catches_a_nondeterministic_stage() {
    let ws = workspace(NONDET);
    ws.ok(&["run"]);
    ws.ok(&["verify"]);
    let v = ws.expect(&["--json", "verify", "--rerun"], 1).json();
    let problems = v["problems"].as_array().unwrap();
    assert_eq!(problems[0]["stage"], "noisy", "{v}");
    assert_eq!(problems[0]["output"], "noise");
    assert_eq!(
        problems[1]["instance"], "sweep[t=1]",
        "the first differing matrix item is named: {v}"
    );
    assert!(
        !v.to_string().contains("\"fine\""),
        "the deterministic stage matches: {v}"
    );
    let r = ws.expect(&["verify", "--rerun"], 1);
    assert!(
        r.stderr.contains("first difference: noisy.noise"),
        "{}",
        r.stderr
    );
}

#[test]
fn test_kinds_are_hidden_without_the_environment_variable() {
    let ws = workspace(NONDET);
    let out = ws
        .cmd(&["run"])
        .env_remove("PIPELINE_TEST_KINDS")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let k = ws
        .cmd(&["kinds"])
        .env_remove("PIPELINE_TEST_KINDS")
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&k.stdout).contains("test_nondeterministic"));
}

#[test]
fn gc_removes_only_what_no_lock_refers_to() {
    let ws = basic();
    ws.ok(&["run"]);
    let lock = ws.read("pipeline.lock");
    ws.ok(&["--set", "sweep.n=4", "run"]);
    // What an experiment's lock names is kept; once it is removed, gc may take it.
    let kept = ws.ok(&["--json", "gc", "--dry-run"]).json();
    assert_eq!(kept["objects_removed"], 0, "{kept}");
    ws.ok(&["exp", "rm", "sweep.n=4"]);
    ws.ok(&["run"]);
    let before = ws.objects().len();
    let dry = ws.ok(&["--json", "gc", "--dry-run"]).json();
    assert!(dry["objects_removed"].as_u64().unwrap() > 0);
    assert_eq!(ws.objects().len(), before, "--dry-run removes nothing");
    let r = ws.ok(&["--json", "gc"]).json();
    assert_eq!(r["objects_removed"], dry["objects_removed"]);
    assert_eq!(
        ws.objects().len(),
        before - r["objects_removed"].as_u64().unwrap() as usize
    );
    ws.ok(&["verify"]);
    let again = ws.ok(&["--json", "run"]).json();
    assert_eq!(again["executed"], 0);
    assert_eq!(ws.read("pipeline.lock"), lock);
}

#[test]
fn another_pipeline_file_has_its_own_lock() {
    let ws = basic();
    ws.write(
        "other.yaml",
        &crate::common::BASIC.replace("seed: 2007", "seed: 1"),
    );
    ws.ok(&["-f", "other.yaml", "run"]);
    assert!(ws.file("other.lock").exists() && !ws.file("pipeline.lock").exists());
    ws.ok(&["-f", "other.yaml", "verify"]);
}

#[test]
fn json_outputs_are_machine_readable() {
    let ws = basic();
    let r = ws.ok(&["--json", "run"]).json();
    assert_eq!(r["ok"], true);
    let events = r["events"].as_array().unwrap();
    assert_eq!(events.iter().filter(|e| e["kind"] == "planned").count(), 12);
    assert_eq!(
        events.iter().filter(|e| e["kind"] == "finished").count(),
        12
    );
    assert!(r["instances"][0]["metrics"]["sum"].is_number());
    let s = ws.ok(&["--json", "status"]).json();
    assert_eq!(s["up_to_date"], true);
    let v = ws.ok(&["--json", "verify"]).json();
    assert_eq!(v["ok"], true);
    let k = ws.ok(&["--json", "kinds"]).json();
    assert!(k.as_array().unwrap().iter().any(|k| k["name"] == "combine"));
}

#[test]
fn inputs_may_be_read_from_outside_the_workspace_when_allowed() {
    let outer = tempfile::tempdir().unwrap();
    std::fs::write(outer.path().join("shared.json"), "[5, 5, 5]").unwrap();
    let ws = workspace(&crate::common::BASIC.replace(
        "data/offset.json",
        &format!("{}/shared.json", outer.path().display()),
    ));
    let r = ws.expect(&["run"], 2);
    assert!(
        r.stderr.contains("is outside the workspace"),
        "{}",
        r.stderr
    );
    ws.ok(&["run", "--allow-outside"]);
    assert!(!outer.path().join("results").exists() && !outer.path().join("artifacts").exists());
}

/// A fresh clone: the pipeline file, its inputs and the committed lock, but no store.
fn fresh_clone(ws: &Ws) -> Ws {
    let clone = workspace(&ws.read("pipeline.yaml"));
    if ws.file("data/offset.json").exists() {
        clone.write("data/offset.json", &ws.read("data/offset.json"));
    }
    clone.write("pipeline.lock", &ws.read("pipeline.lock"));
    clone
}

#[test]
fn verify_rerun_works_on_a_fresh_clone_without_a_store() {
    let ws = basic();
    ws.ok(&["run"]);
    let clone = fresh_clone(&ws);
    let r = clone.ok(&["verify", "--rerun"]);
    assert!(r.stderr.contains("bit-identical"), "{}", r.stderr);
    // Without rerunning, the empty store is reported.
    let v = clone.expect(&["verify"], 1);
    assert!(v.stderr.contains("missing"), "{}", v.stderr);
    // A lock that does not match the file is caught before recomputing.
    clone.write(
        "pipeline.yaml",
        &clone
            .read("pipeline.yaml")
            .replace("scale: 2}", "scale: 9}"),
    );
    let v = clone.expect(&["verify", "--rerun"], 1);
    assert!(
        v.stderr.contains("param `scale` changed 2 → 9"),
        "{}",
        v.stderr
    );
}

#[test]
fn verify_rerun_on_a_fresh_clone_names_the_differing_matrix_output() {
    let ws = workspace(NONDET);
    ws.ok(&["run"]);
    let clone = fresh_clone(&ws);
    let v = clone.expect(&["--json", "verify", "--rerun"], 1).json();
    let problems = v["problems"].as_array().unwrap();
    assert_eq!(problems[0]["stage"], "noisy", "{v}");
    assert_eq!(problems[1]["stage"], "sweep", "{v}");
    assert_eq!(problems[1]["output"], "noise", "{v}");
}

#[test]
fn a_many_input_takes_a_list_of_sources_in_order() {
    let p = "version: 1\nseed: 5\nstages:\n  a:\n    uses: random_vector\n    params: {n: 2}\n  b:\n    uses: random_vector\n    matrix: {t: [1, 2]}\n    params: {n: 1}\n  both:\n    uses: combine\n    params: {op: concat}\n    inputs:\n      parts: [a.vector, b.vector, data/extra.json]\n";
    let ws = workspace(p);
    ws.write("data/extra.json", "[100]");
    ws.ok(&["run"]);
    let get =
        |sel: &str| -> Vec<f64> { serde_json::from_str(&ws.ok(&["show", sel]).stdout).unwrap() };
    let mut expected = get("a.vector");
    expected.extend(get("b[t=1].vector"));
    expected.extend(get("b[t=2].vector"));
    expected.push(100.0);
    assert_eq!(get("both"), expected);
    ws.write("data/extra.json", "[200]");
    let r = ws.ok(&["status", "--why"]);
    assert!(
        r.stdout
            .contains("input `parts` (a.vector, b.vector, data/extra.json) changed"),
        "{}",
        r.stdout
    );
    let bad = workspace(
        &p.replace(
            "uses: combine\n    params: {op: concat}",
            "uses: random_vector\n    params: {n: 2}",
        )
        .replace("parts:", "offset:"),
    );
    let r = bad.expect(&["run"], 2);
    assert!(r.stderr.contains("`many` input"), "{}", r.stderr);
}

#[test]
fn the_pipeline_file_is_found_from_a_subdirectory() {
    let ws = basic();
    std::fs::create_dir_all(ws.file("data/deeper")).unwrap();
    pipeline().expect(&ws.file("data/deeper"), &["-q", "run"], 0);
    assert!(ws.file("pipeline.lock").exists() && !ws.file("data/deeper/pipeline.lock").exists());
}
