//! End to end: the no-op record (engine::record::noop). A rerun of the baseline with nothing to do
//! is replayed from it without planning, with the report and run record the ordinary path
//! gives; every fact it rests on, changed, sends the run back to the ordinary path, which
//! then does what it always did.

use crate::common::{Run, Ws, basic, pipeline, workspace};
use std::time::{Duration, SystemTime};

/// Sets the mtime of every file under the workspace's `data/` and `results/` a minute back,
/// so that none is too fresh for its stat identity to be trusted (a file modified within the
/// last two seconds never is, and then no record is written).
fn backdate(ws: &Ws) {
    fn walk(dir: &std::path::Path) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p);
            } else {
                let f = std::fs::File::options().write(true).open(&p).unwrap();
                f.set_modified(SystemTime::now() - Duration::from_secs(60))
                    .unwrap();
            }
        }
    }
    walk(&ws.file("data"));
    walk(&ws.file("results"));
}

/// Runs `args` with phase timings on; returns the run and whether it was replayed from the
/// no-op record (the replay's last phase is printed only when every fact held).
fn timed(ws: &Ws, args: &[&str], code: i32) -> (Run, bool) {
    let r = Run::of(ws.cmd(args).env("PIPELINE_TIMINGS", "1"))
        .expect_code(code, format_args!("pipeline {args:?}"));
    let replayed = r.stderr.contains("timing: no-op: check facts");
    assert_eq!(
        replayed,
        !r.stderr.contains("timing: plan "),
        "a run is either replayed or planned:\n{}",
        r.stderr
    );
    (r, replayed)
}

/// A workspace whose baseline has run and then rerun as a no-op, which wrote the record.
fn recorded() -> Ws {
    let ws = basic();
    ws.ok(&["run"]);
    backdate(&ws);
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(!replayed, "the first no-op rerun plans in full");
    assert!(ws.file("artifacts/noop/pipeline.run.json").is_file());
    ws
}

fn without(mut v: serde_json::Value, keys: &[&str]) -> serde_json::Value {
    for k in keys {
        v.as_object_mut().unwrap().remove(*k);
    }
    v
}

#[test]
fn a_replayed_rerun_reports_and_records_what_the_planned_one_did() {
    let ws = basic();
    ws.ok(&["run"]);
    backdate(&ws);
    let (planned, replayed) = timed(&ws, &["--json", "run", "-j", "2"], 0);
    assert!(!replayed);
    let planned_record: serde_json::Value =
        serde_json::from_str(&ws.read("artifacts/last-run/pipeline.json")).unwrap();
    assert_eq!(
        planned_record,
        last_run(&ws),
        "a full record reads as itself"
    );
    let (again, replayed) = timed(&ws, &["--json", "run", "-j", "1"], 0);
    assert!(replayed, "{}", again.stderr);
    // Written as this run's fields and the no-op record it replayed, read back in full.
    let written = ws.read("artifacts/last-run/pipeline.json");
    assert!(
        written.starts_with(r#"{"replay_of":"#) && written.len() < 200,
        "{written}"
    );
    let replayed_record = last_run(&ws);
    assert_eq!(
        without(again.json(), &["duration_ms"]),
        without(planned.json(), &["duration_ms"]),
        "the same report, events and instances"
    );
    assert_eq!(again.json()["cached"], 12);
    assert_eq!(
        replayed_record["jobs"], 1,
        "the record says how this run was asked"
    );
    assert_eq!(
        without(replayed_record, &["duration_ms", "started_unix_ms", "jobs"]),
        without(planned_record, &["duration_ms", "started_unix_ms", "jobs"]),
    );
    // The summary line for people is the same too.
    let (a, _) = timed(&ws, &["run"], 0);
    let line = |s: &str| {
        s.lines()
            .find(|l| l.starts_with("12 instances"))
            .map(|l| l.split(" in ").next().unwrap().to_string())
    };
    assert_eq!(line(&a.stderr), line(&planned_stderr(&ws)));
}

/// The event lines of the newest event log (and of `--events FILE`, which must be the
/// same), without the fields that differ from run to run (`run`, `pid`, `unix_ms`).
fn newest_log_events(ws: &Ws, extra: &str) -> Vec<serde_json::Value> {
    let logs = engine::record::event_log::list_logs(&ws.file("artifacts/events"));
    let newest = logs.last().expect("an event log");
    let text = std::fs::read_to_string(newest).unwrap();
    assert_eq!(text, ws.read(extra), "--events FILE is the store's log");
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            without(v, &["run", "pid", "unix_ms"])
        })
        .collect()
}

#[test]
fn a_quiet_replay_logs_every_event_and_records_the_run_without_decoding_the_record() {
    // Quiet, without --json, nothing but the event log takes the events: the replay writes
    // them from the lines its record keeps and reads no run record.
    let ws = basic();
    ws.ok(&["run"]);
    backdate(&ws);
    let (_, replayed) = timed(&ws, &["-q", "run", "--events", "planned.jsonl"], 0);
    assert!(!replayed);
    let planned = newest_log_events(&ws, "planned.jsonl");
    let planned_record = last_run(&ws);
    let (r, replayed) = timed(
        &ws,
        &["-q", "run", "-j", "1", "--events", "replayed.jsonl"],
        0,
    );
    assert!(replayed, "{}", r.stderr);
    let events = newest_log_events(&ws, "replayed.jsonl");
    assert_eq!(events, planned, "the same lines, run_started to run_ended");
    assert_eq!(
        events.len(),
        2 + 2 * 12,
        "planned and cached, for 12 instances"
    );
    let record = last_run(&ws);
    assert_eq!(record["jobs"], 1);
    assert_eq!(
        without(record, &["duration_ms", "started_unix_ms", "jobs"]),
        without(planned_record, &["duration_ms", "started_unix_ms", "jobs"]),
    );
    // Not quiet: the summary line counts the cached instances as before.
    let (text, replayed) = timed(&ws, &["run"], 0);
    assert!(replayed);
    assert!(
        text.stderr.contains("12 instances: 0 executed, 12 cached"),
        "{}",
        text.stderr
    );
}

/// The latest run record of the baseline, as the engine reads it (a replayed run's is
/// expanded from the no-op record it replayed).
fn last_run(ws: &Ws) -> serde_json::Value {
    let w = engine::store::workspace::Workspace::for_pipeline_file(&ws.file("pipeline.yaml"));
    let record = engine::record::run_record::read_record(&w).unwrap();
    serde_json::to_value(&record).unwrap()
}

#[test]
fn a_replayed_runs_record_names_what_is_missing_once_its_no_op_record_is_rewritten() {
    let ws = recorded();
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(replayed);
    let w = engine::store::workspace::Workspace::for_pipeline_file(&ws.file("pipeline.yaml"));
    assert!(engine::record::run_record::read_record(&w).is_ok());
    // The no-op record rewritten (as a later planned no-op would): a new file.
    let noop = ws.file("artifacts/noop/pipeline.run.json");
    let bytes = std::fs::read(&noop).unwrap();
    std::fs::remove_file(&noop).unwrap();
    std::fs::write(&noop, &bytes).unwrap();
    let e = engine::record::run_record::read_record(&w).unwrap_err();
    assert!(e.to_string().contains("is gone or was rewritten"), "{e}");
    // The next run replays the rewritten record (its facts still hold) and writes a record
    // of its own, which reads.
    ws.ok(&["run"]);
    assert!(engine::record::run_record::read_record(&w).is_ok());
}

/// The summary of a planned no-op rerun (the record removed first).
fn planned_stderr(ws: &Ws) -> String {
    std::fs::remove_dir_all(ws.file("artifacts/noop")).unwrap();
    let (r, replayed) = timed(ws, &["run"], 0);
    assert!(!replayed);
    r.stderr
}

#[test]
fn an_edited_input_file_is_planned_and_recomputed() {
    let ws = recorded();
    ws.write("data/offset.json", "[5, 5, 5]\n");
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert!(r.json()["executed"].as_u64().unwrap() > 0, "{}", r.stdout);
}

#[test]
fn a_touched_input_file_is_planned_and_nothing_runs() {
    let ws = recorded();
    let f = std::fs::File::options()
        .write(true)
        .open(ws.file("data/offset.json"))
        .unwrap();
    f.set_modified(SystemTime::now() - Duration::from_secs(30))
        .unwrap();
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert_eq!(r.json()["executed"], 0);
    // ... and that run wrote a record for the new identity of the file.
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(replayed);
}

#[test]
fn an_edited_pipeline_file_is_planned() {
    let ws = recorded();
    let text = ws.read("pipeline.yaml").replace("scale: 2", "scale: 5");
    ws.write("pipeline.yaml", &text);
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert!(r.json()["executed"].as_u64().unwrap() > 0);
}

#[test]
fn a_missing_object_is_recomputed_by_the_planned_run() {
    let ws = recorded();
    // Remove every object: whichever the record lists, one is gone.
    for p in ws.objects() {
        std::fs::remove_file(p).unwrap();
    }
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert!(r.json()["executed"].as_u64().unwrap() > 0, "{}", r.stdout);
    let (r, _) = timed(&ws, &["--json", "verify"], 0);
    assert_eq!(
        r.json()["ok"],
        true,
        "everything the lock names is back: {}",
        r.stdout
    );
}

#[test]
fn a_rewritten_object_is_left_to_the_planned_run_to_judge() {
    let ws = recorded();
    let obj = ws.objects().into_iter().next().unwrap();
    let bytes = std::fs::read(&obj).unwrap();
    let mut bad = bytes.clone();
    bad[0] ^= 1;
    std::fs::write(&obj, &bad).unwrap();
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    let r = r.json();
    assert!(
        r["executed"].as_u64().unwrap() > 0
            || r["notes"]
                .as_array()
                .unwrap()
                .iter()
                .any(|n| n.as_str().unwrap().contains("corrupt")),
        "the corrupt object is found and recomputed: {r}"
    );
    assert!(ws.file("artifacts/corrupt").is_dir(), "and quarantined");
}

#[test]
fn a_changed_run_cache_entry_is_planned() {
    let ws = recorded();
    let runs = ws.file("artifacts/runs");
    let sub = std::fs::read_dir(&runs).unwrap().next().unwrap().unwrap();
    let entry = std::fs::read_dir(sub.path())
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let text = std::fs::read_to_string(entry.path()).unwrap();
    std::fs::remove_file(entry.path()).unwrap();
    std::fs::write(entry.path(), text).unwrap();
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert_eq!(
        r.json()["executed"],
        0,
        "the same entry again: still a no-op"
    );
}

#[test]
fn a_removed_or_edited_result_is_republished_by_the_planned_run() {
    let ws = recorded();
    std::fs::remove_file(ws.file("results/report/combined.json")).unwrap();
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert_eq!(r.json()["published"][0], "results/report/combined.json");
    backdate(&ws);
    timed(&ws, &["run"], 0);
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(replayed);
    ws.write("results/report/combined.json", "edited\n");
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert_eq!(r.json()["published"][0], "results/report/combined.json");
}

#[test]
fn an_edited_lock_is_planned_and_rewritten() {
    let ws = recorded();
    let lock = ws.read("pipeline.lock");
    ws.write("pipeline.lock", &format!("{lock}# edited\n"));
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert_eq!(r.json()["lock_changed"], true);
    assert_eq!(ws.read("pipeline.lock"), lock);
}

#[test]
fn targets_experiments_and_forced_stages_are_not_replayed_from_the_baseline() {
    let ws = recorded();
    let (r, replayed) = timed(&ws, &["--json", "--set", "base.scale=3", "run"], 0);
    assert!(!replayed);
    assert!(r.json()["executed"].as_u64().unwrap() > 0);
    let (_, replayed) = timed(&ws, &["--set", "base.scale=3", "run"], 0);
    assert!(!replayed, "experiments are always planned");
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(
        replayed,
        "an experiment leaves the baseline's record holding"
    );

    // One record per pipeline file and command: the last no-op request's.
    let (_, replayed) = timed(&ws, &["run", "count"], 0);
    assert!(!replayed, "another request is planned");
    let (_, replayed) = timed(&ws, &["run", "count"], 0);
    assert!(replayed, "and recorded");
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(!replayed);

    let (r, replayed) = timed(&ws, &["--json", "run", "--force", "base"], 0);
    assert!(!replayed);
    assert_eq!(r.json()["executed"], 1);
    // The forced execution reproduced the stage's result, so it left the stage's run-cache
    // entry (a fact of the record) as it was: the record still holds, and says the same.
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(replayed);
    assert_eq!(r.json()["executed"], 0);
}

#[test]
fn a_missing_or_unreadable_record_only_costs_the_plan() {
    let ws = recorded();
    let path = ws.file("artifacts/noop/pipeline.run.json");
    std::fs::write(&path, "{not json").unwrap();
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed);
    assert_eq!(r.json()["executed"], 0);
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(replayed, "the planned no-op wrote it again");
}

#[test]
fn status_is_replayed_only_while_everything_is_up_to_date() {
    let ws = recorded();
    let (first, replayed) = timed(&ws, &["--json", "status"], 0);
    assert!(!replayed);
    assert_eq!(first.json()["up_to_date"], true);
    let (again, replayed) = timed(&ws, &["--json", "status"], 0);
    assert!(replayed, "{}", again.stderr);
    assert_eq!(again.json(), first.json());
    let (text, replayed) = timed(&ws, &["status"], 0);
    assert!(replayed);
    assert!(
        text.stdout
            .lines()
            .any(|l| l.starts_with("total ") && l.ends_with("up to date")),
        "{}",
        text.stdout
    );
    ws.write("data/offset.json", "[7, 7, 7]\n");
    let (r, replayed) = timed(&ws, &["--json", "status"], 0);
    assert!(!replayed);
    assert_eq!(r.json()["up_to_date"], false);
}

#[test]
fn a_command_stage_is_replayed_until_a_variable_it_reads_changes() {
    // Its program is resolved on PATH at plan time and the variables under `env:` enter its
    // key: the record holds both as facts (the program file's stat identity, the earlier
    // PATH directories still without it, the variables' values).
    let ws = workspace(
        r#"version: 1
seed: 1
stages:
  copy:
    uses: command
    run: cp {inputs.src} {outputs.out}
    inputs: {src: data/in.txt}
    outputs: {out: out.txt}
    params: {env: [NOOP_TEST_VAR]}
"#,
    );
    ws.write("data/in.txt", "hello\n");
    let with_var = |args: &[&str], value: &str| {
        let r = Run::of(
            ws.cmd(args)
                .env("PIPELINE_TIMINGS", "1")
                .env("NOOP_TEST_VAR", value),
        )
        .expect_code(0, format_args!("pipeline {args:?}"));
        (r.stderr.contains("timing: no-op: check facts"), r)
    };
    with_var(&["run"], "a");
    backdate(&ws);
    let (replayed, _) = with_var(&["run"], "a");
    assert!(!replayed, "the first no-op rerun plans in full");
    assert!(ws.file("artifacts/noop/pipeline.run.json").is_file());
    let (replayed, r) = with_var(&["--json", "run"], "a");
    assert!(replayed, "{}", r.stderr);
    assert_eq!(r.json()["executed"], 0);
    // Another value of the variable: planned, and the stage runs again.
    let (replayed, r) = with_var(&["--json", "run"], "b");
    assert!(!replayed, "{}", r.stderr);
    assert_eq!(r.json()["executed"], 1);
}

#[test]
fn a_missing_item_list_of_the_lock_is_stored_again_by_the_planned_run() {
    let ws = recorded();
    let lock = ws.read("pipeline.lock");
    let items = lock
        .lines()
        .find_map(|l| l.trim().strip_prefix("items: "))
        .expect("the matrix stage's item list")
        .to_string();
    let path = ws.file(&format!(
        "artifacts/objects/{}/{}",
        &items[..2],
        &items[2..]
    ));
    std::fs::remove_file(&path).unwrap();
    let (r, replayed) = timed(&ws, &["--json", "run"], 0);
    assert!(!replayed, "the item list is a fact of the record");
    assert_eq!(r.json()["executed"], 0);
    assert!(path.is_file(), "the planned no-op stored it again");
    let (_, replayed) = timed(&ws, &["run"], 0);
    assert!(replayed);
}

#[test]
fn a_missing_pipeline_file_is_reported_once() {
    // Looking for a record must not speak: the ordinary path says what is wrong.
    let dir = tempfile::tempdir().unwrap();
    for cmd in ["run", "status"] {
        let stderr = pipeline().expect(dir.path(), &[cmd], 2).stderr;
        assert_eq!(
            stderr.matches("error: no pipeline.yaml").count(),
            1,
            "{cmd}: {stderr}"
        );
    }
}
