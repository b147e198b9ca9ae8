//! Remotes and caches are proposals, the lock wins (issue 29): the real binary against a
//! hostile HTTP remote started on 127.0.0.1 ([`testsupport::hostile`], std only, so these
//! run everywhere): forged entries for keys the lock records, an instance's entry copied
//! over another's, a poisoned local run cache, names holding a newline, forged metrics on
//! `pull`, a server that drips a byte a second, one that sends an object over the size cap,
//! and credentials in URLs that must never be printed.

use crate::common::{Run, Ws, clone_of, workspace};
use serde_json::Value;
use std::time::{Duration, Instant};
use testsupport::hostile::{Hostile, Trick};

/// A plain stage, a 3-instance matrix and a combiner over it.
const SMALL: &str = "version: 1\nseed: 7\nstages:\n  base:\n    uses: random_vector\n    params: {n: 4, scale: 1}\n  sweep:\n    uses: random_vector\n    matrix: {trial: {range: [1, 4]}}\n    params: {n: 4, scale: \"${matrix.trial}\"}\n  total:\n    uses: combine\n    params: {op: sum}\n    inputs: {parts: sweep.vector}\n";

/// The lines of a lock's block for `stage`.
fn block<'a>(lock: &'a str, stage: &str) -> Vec<&'a str> {
    let head = format!("  {stage}:");
    lock.lines()
        .skip_while(|l| *l != head)
        .skip(1)
        .take_while(|l| l.starts_with("    "))
        .collect()
}

/// A `name: value` line of a stage's block in the lock (`key`, or an output's name).
fn locked(ws: &Ws, stage: &str, name: &str) -> String {
    let lock = ws.read("pipeline.lock");
    let prefix = format!("{name}: ");
    block(&lock, stage)
        .iter()
        .find_map(|l| l.trim().strip_prefix(&prefix).map(str::to_string))
        .unwrap_or_else(|| panic!("no `{name}` in block `{stage}` of\n{lock}"))
}

/// The cache keys of a matrix stage's instances, in order, from its items object.
fn instance_keys(ws: &Ws, stage: &str) -> Vec<String> {
    let items = locked(ws, stage, "items");
    let path = ws.file(&format!(
        "artifacts/objects/{}/{}",
        &items[..2],
        &items[2..]
    ));
    let v: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    v["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["key"].as_str().unwrap().to_string())
        .collect()
}

/// A workspace that computed SMALL and pushed everything to a fresh hostile remote.
fn pushed() -> (Hostile, Ws) {
    let server = Hostile::start();
    let a = workspace(SMALL);
    a.ok(&["run"]);
    let p = a.ok(&["--json", "push", "--remote", &server.url()]).json();
    assert_eq!(p["complete"], true, "{p}");
    (server, a)
}

/// Rewrites the remote's run-cache entry of `key` with `edit`.
fn forge(server: &Hostile, key: &str, edit: impl FnOnce(&mut Value)) {
    let path = server.data().join("ac").join(key);
    let mut v: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_vec(&v).unwrap()).unwrap();
}

/// The local run-cache file of `key`.
fn local_entry(ws: &Ws, key: &str) -> std::path::PathBuf {
    ws.file(&format!("artifacts/runs/{}/{}.json", &key[..2], &key[2..]))
}

/// The `--json` report, and everything the run said: its stderr and its notes.
trait Said {
    fn json_and_stderr(&self) -> (Value, String);
}

impl Said for Run {
    fn json_and_stderr(&self) -> (Value, String) {
        let v = self.json();
        let said = format!("{}\n{}", self.stderr, v["notes"]);
        (v, said)
    }
}

fn n(v: &Value) -> u64 {
    v.as_u64()
        .unwrap_or_else(|| panic!("expected a count, found {v}"))
}

/// Runs with `env`, killing the binary if it outlives `limit` (then the test fails).
fn run_within(ws: &Ws, args: &[&str], env: &[(&str, &str)], limit: Duration) -> (Run, Duration) {
    let mut cmd = ws.cmd(args);
    cmd.envs(env.iter().copied())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let t0 = Instant::now();
    let mut child = cmd.spawn().unwrap();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > limit {
            child.kill().unwrap();
            let out = child.wait_with_output().unwrap();
            panic!(
                "`pipeline {}` still running after {limit:?}\n{}",
                args.join(" "),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let run = Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    (run, t0.elapsed())
}

#[test]
fn a_forged_remote_entry_for_a_key_the_lock_records_is_refused_and_computed() {
    let (server, a) = pushed();
    let key = locked(&a, "total", "key");
    // The baseline's entry points at another true object on the remote (under its hash).
    let other = locked(&a, "base", "vector");
    forge(&server, &key, |v| {
        v["outputs"]["combined"] = Value::String(other)
    });
    let b = clone_of(&a);
    let r = b
        .ok(&["--json", "run", "--remote", &server.url()])
        .json_and_stderr();
    assert_eq!(n(&r.0["executed"]), 1, "{}", r.1);
    assert!(
        r.1.contains("total") && r.1.contains(&key[..12]),
        "the notice names stage and key: {}",
        r.1
    );
    assert_eq!(
        r.0["remote"]["refused"].as_array().map(Vec::len),
        Some(1),
        "{}",
        r.0["remote"]
    );
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
    assert_eq!(
        b.read("results/total/combined.json"),
        a.read("results/total/combined.json")
    );
    // Nothing forged was kept locally: a run without the remote restores the true result.
    b.ok(&["verify"]);
    let again = b.ok(&["--json", "run"]).json();
    assert_eq!(n(&again["executed"]), 0);
}

#[test]
fn an_instance_entry_copied_over_another_instance_is_refused() {
    let (server, a) = pushed();
    let keys = instance_keys(&a, "sweep");
    let copied = std::fs::read(server.data().join("ac").join(&keys[1])).unwrap();
    std::fs::write(server.data().join("ac").join(&keys[0]), copied).unwrap();
    let b = clone_of(&a);
    let (r, stderr) = b
        .ok(&["--json", "run", "--remote", &server.url()])
        .json_and_stderr();
    assert_eq!(n(&r["executed"]), 1, "{stderr}");
    assert!(
        stderr.contains("sweep[trial=1]") && stderr.contains(&keys[0][..12]),
        "{stderr}"
    );
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
}

#[test]
fn a_poisoned_local_entry_is_refused_after_a_checkout_of_the_lock() {
    let a = workspace(SMALL);
    a.ok(&["run"]);
    let lock = a.read("pipeline.lock");
    let results = a.read("results/total/combined.json");
    let key = locked(&a, "total", "key");
    let other = locked(&a, "base", "vector");
    let path = local_entry(&a, &key);
    let mut v: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    v["outputs"]["combined"] = Value::String(other);
    std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
    // As after `git checkout pipeline.lock results`: the committed lock, no results.
    std::fs::remove_dir_all(a.file("results")).unwrap();
    let (r, stderr) = a.ok(&["--json", "run"]).json_and_stderr();
    assert_eq!(n(&r["executed"]), 1, "{stderr}");
    assert!(
        stderr.contains("total") && stderr.contains(&key[..12]),
        "{stderr}"
    );
    assert_eq!(a.read("pipeline.lock"), lock);
    assert_eq!(a.read("results/total/combined.json"), results);
}

#[test]
fn a_name_holding_a_newline_never_reaches_the_lock() {
    let (server, a) = pushed();
    let key = locked(&a, "total", "key");
    let real = locked(&a, "total", "combined");
    forge(&server, &key, |v| {
        v["outputs"]["combined\n  report"] = Value::String(real.clone())
    });
    // A clone without a lock: the key is unknown, the names alone decide.
    let b = clone_of(&a);
    std::fs::remove_file(b.file("pipeline.lock")).unwrap();
    let (r, stderr) = b
        .ok(&["--json", "run", "--remote", &server.url()])
        .json_and_stderr();
    assert_eq!(n(&r["executed"]), 1, "{stderr}");
    assert!(stderr.contains("not an identifier"), "{stderr}");
    b.ok(&["verify"]);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));

    // The same entry in a local run cache is refused too.
    let c = workspace(SMALL);
    c.ok(&["run"]);
    std::fs::remove_file(c.file("pipeline.lock")).unwrap();
    let path = local_entry(&c, &key);
    let mut v: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    v["outputs"]["combined\n  report"] = Value::String(real);
    std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
    let (r, stderr) = c.ok(&["--json", "run"]).json_and_stderr();
    assert_eq!(n(&r["executed"]), 1, "{stderr}");
    c.ok(&["verify"]);
}

#[test]
fn forged_metrics_are_refused_on_pull_and_on_read_through() {
    let (server, a) = pushed();
    let key = locked(&a, "total", "key");
    forge(&server, &key, |v| v["metrics"]["items"] = 99.0.into());
    let b = clone_of(&a);
    let p = b.run(&["--json", "pull", "--remote", &server.url()]).json();
    assert_eq!(n(&p["entries"]["refused"]), 1, "{p}");
    let why = p["refused"].to_string();
    assert!(why.contains("total") && why.contains("metrics"), "{why}");
    // Run: the refused entry is computed, and the record has the true value.
    let r = b.ok(&["--json", "run", "--remote", &server.url()]).json();
    assert_eq!(n(&r["executed"]), 1);
    assert_eq!(r["metrics"]["total"]["items"], 3.0, "{}", r["metrics"]);
}

#[test]
fn a_remote_that_drips_a_byte_a_second_is_given_up_within_seconds() {
    let (server, a) = pushed();
    server.trick_all(Trick::Drip {
        interval: Duration::from_secs(1),
    });
    let b = clone_of(&a);
    // The read timeout (3 s) never fires at a byte a second; the minimum rate must.
    let env = [("PIPELINE_REMOTE_TIMEOUT", "3")];
    let limit = Duration::from_secs(60);
    let (r, took) = run_within(
        &b,
        &["--json", "run", "--remote", &server.url()],
        &env,
        limit,
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(took < Duration::from_secs(20), "took {took:?}");
    assert!(r.stderr.contains("minimum rate"), "{}", r.stderr);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
    let c = clone_of(&a);
    let (p, took) = run_within(&c, &["pull", "--remote", &server.url()], &env, limit);
    assert_ne!(p.code, 0, "an unfinished pull says so");
    assert!(took < Duration::from_secs(20), "took {took:?}");
}

#[test]
fn an_object_over_the_size_cap_is_refused_as_it_arrives() {
    let (server, a) = pushed();
    let combined = locked(&a, "total", "combined");
    server.trick(&format!("cas/{combined}"), Trick::Huge { len: 256 << 20 });
    let b = clone_of(&a);
    let env = [("PIPELINE_REMOTE_MAX_OBJECT", "1048576")];
    let (r, _) = run_within(
        &b,
        &["--json", "run", "--remote", &server.url()],
        &env,
        Duration::from_secs(60),
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let (v, said) = r.json_and_stderr();
    assert!(said.contains("over the cap of 1048576 bytes"), "{said}");
    assert_eq!(n(&v["executed"]), 1);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
    // Nothing of it stayed behind in the store's temp directory.
    let tmp = std::fs::read_dir(b.file("artifacts/tmp")).map_or(0, |d| d.count());
    assert_eq!(tmp, 0);
}

#[test]
fn a_password_holding_url_delimiters_is_never_printed() {
    for password in ["se/cret", "se#cret", "se?cret", "se@cret"] {
        let url = format!("http://bob:{password}@127.0.0.1:9/cache");
        let ws = workspace(&format!("{SMALL}remotes:\n  lab: \"{url}\"\n"));
        let r = ws.expect(&["status"], 2);
        assert!(
            r.stderr.contains("carries credentials"),
            "{url}: {}",
            r.stderr
        );
        assert!(!r.stderr.contains("cret"), "{url}: {}", r.stderr);
        let ws = workspace(SMALL);
        let r = ws.run(&["run", "--remote", &url]);
        assert!(!r.stderr.contains("cret"), "{url}: {}", r.stderr);
        assert!(!r.stdout.contains("cret"), "{url}: {}", r.stdout);
    }
}

#[test]
fn results_the_lock_did_not_record_are_named_with_their_remote() {
    let (server, a) = pushed();
    let b = clone_of(&a);
    std::fs::remove_file(b.file("pipeline.lock")).unwrap();
    let r = b.ok(&["--json", "run", "--remote", &server.url()]).json();
    assert_eq!(n(&r["executed"]), 0);
    let unlocked = r["remote"]["unlocked"].as_array().unwrap();
    assert_eq!(unlocked.len(), 5, "{}", r["remote"]);
    let s = b.ok(&["status"]);
    assert!(
        s.stdout.contains(&format!("from remote {}", server.url())) && s.stdout.contains("total"),
        "{}",
        s.stdout
    );
    // With the lock, what agrees with it is vouched for: nothing is listed.
    let c = clone_of(&a);
    let r = c.ok(&["--json", "run", "--remote", &server.url()]).json();
    assert_eq!(r["remote"]["unlocked"].as_array().map(Vec::len), Some(0));
}

/// A pipeline whose one stage is a command: it would read a file outside the workspace.
const COMMAND: &str = "version: 1\nseed: 1\nstages:\n  peek:\n    uses: command\n    shell: true\n    run: \"id > {outputs.o}\"\n    outputs: {o: o.txt}\n    params: {env: [API_TOKEN]}\n";

#[test]
fn an_env_name_that_looks_like_a_secret_is_warned_about() {
    let ws = workspace(COMMAND);
    let r = ws.ok(&["run"]);
    assert!(
        r.stderr.contains("API_TOKEN") && r.stderr.contains("unsalted digest"),
        "{}",
        r.stderr
    );
    let ws = workspace(&COMMAND.replace("API_TOKEN", "MPLBACKEND"));
    let r = ws.ok(&["run"]);
    assert!(!r.stderr.contains("unsalted"), "{}", r.stderr);
}

#[test]
fn an_archive_with_command_stages_is_data_until_allowed() {
    let ws = workspace(COMMAND);
    ws.ok(&["run", "-q"]);
    ws.ok(&["archive", "-q", "-o", "run.mcap"]);
    let i = ws.ok(&["inspect", "run.mcap"]);
    assert!(i.stdout.contains("peek: command"), "{}", i.stdout);
    assert!(
        i.stdout.contains("runs: sh -c \"id > {outputs.o}\""),
        "{}",
        i.stdout
    );
    assert!(i.stdout.contains("env: API_TOKEN"), "{}", i.stdout);
    let other = workspace("");
    let archive = ws.file("run.mcap");
    let archive = archive.to_str().unwrap();
    let r = other.expect(&["run", "--from-archive", archive], 2);
    assert!(
        r.stderr.contains("peek") && r.stderr.contains("--allow-commands"),
        "{}",
        r.stderr
    );
    let r = other.ok(&["run", "--from-archive", archive, "--allow-commands"]);
    assert!(r.stderr.contains("peek runs: sh -c"), "{}", r.stderr);
}
