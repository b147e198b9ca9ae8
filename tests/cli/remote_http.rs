//! End to end against a real nginx with WebDAV on 127.0.0.1 (`ci/remote-servers.sh`): the
//! paper pushed from one clone and pulled into another, read-through and write-through runs,
//! a corrupted object on the server, the server stopped in the middle of a push and of a run,
//! a stalled server, a read-only server, credentials, and where the remote is declared.
//! `#[ignore]`d, as they need nginx: `bash ci/remote-servers.sh install`, then `cargo test
//! --release --test cli remote_http:: -- --ignored` (`.ci/run` does both).

use crate::common::{clone_of, paper, workspace};
use std::path::Path;
use std::time::{Duration, Instant};
use testsupport::blake3_hex;
use testsupport::files::files_below;
use testsupport::servers::{self, Kind};

/// Checks a WebDAV remote's files: every `cas/<hex>` hashes to `<hex>`, and every `ac/<hex>`
/// is a run-cache entry whose outputs are all in `cas/`. Returns (objects, entries).
fn check_remote_consistent(data: &Path) -> (usize, usize) {
    let objects = files_below(&data.join("cas"));
    for f in &objects {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(f).unwrap();
        assert_eq!(
            blake3_hex(&bytes),
            name,
            "remote object {} does not hash to its name",
            f.display()
        );
    }
    let entries = files_below(&data.join("ac"));
    for f in &entries {
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(f).unwrap())
            .unwrap_or_else(|e| panic!("{}: not JSON: {e}", f.display()));
        for d in v["outputs"].as_object().unwrap().values() {
            let d = d.as_str().unwrap();
            assert!(
                data.join("cas").join(d).is_file(),
                "remote entry {} names {d}, which the remote lacks",
                f.display()
            );
        }
    }
    (objects.len(), entries.len())
}

/// A plain stage, an N-item matrix and a combiner over it: N + 2 instances.
fn sweep(n: usize) -> String {
    format!(
        "version: 1\nseed: 11\nstages:\n  base:\n    uses: random_vector\n    params: {{n: 4, scale: 1}}\n  sweep:\n    uses: random_vector\n    matrix: {{trial: {{range: [0, {n}]}}}}\n    params: {{n: 8, scale: \"${{matrix.trial}}\"}}\n  total:\n    uses: combine\n    params: {{op: sum}}\n    inputs: {{parts: sweep.vector}}\n"
    )
}

fn n(v: &serde_json::Value) -> u64 {
    v.as_u64()
        .unwrap_or_else(|| panic!("expected a count, found {v}"))
}

/// Waits until `f` holds (polling), at most `limit`.
fn wait_for(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}

/// How many run-cache entries the workspace's store holds.
pub(crate) fn run_entries(ws: &testsupport::Ws) -> u64 {
    fn count(dir: &std::path::Path) -> u64 {
        std::fs::read_dir(dir).map_or(0, |d| {
            d.flatten()
                .map(|e| {
                    if e.path().is_dir() {
                        count(&e.path())
                    } else {
                        1
                    }
                })
                .sum()
        })
    }
    count(&ws.file("artifacts/runs"))
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn the_paper_pushed_from_one_clone_is_pulled_into_another_and_nothing_executes() {
    let Some(server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    let a = paper();
    let run = a.ok(&["--json", "run", "-j", "2"]).json();
    let instances = n(&run["executed"]) + n(&run["cached"]);
    assert!(
        instances > 1114,
        "the paper's pipeline, with its sweep's members: {instances}"
    );

    // Instances whose keys are equal (a sweep member's stage that is the baseline's) share
    // one run-cache entry: the entries are the store's, fewer than the instances.
    let entries = run_entries(&a);
    assert!(
        entries > 1114 && entries <= instances,
        "{entries} of {instances}"
    );
    let p = server
        .expect(&a, &["--json", "push", "--remote", &url], 0)
        .json();
    assert_eq!(p["complete"], true, "{p}");
    assert_eq!(n(&p["entries"]["total"]), entries);
    assert_eq!(p["entries"]["transferred"], p["entries"]["total"]);
    assert_eq!(p["objects"]["transferred"], p["objects"]["total"]);
    assert!(p["refused"].as_array().unwrap().is_empty());
    let (objects, remote_entries) = check_remote_consistent(&server.data());
    assert_eq!(objects as u64, n(&p["objects"]["total"]));
    assert_eq!(remote_entries as u64, entries);
    eprintln!(
        "push of the paper: {} objects, {} entries, {} bytes, {:.2} s",
        p["objects"]["total"], p["entries"]["total"], p["bytes"], p["seconds"]
    );

    // A second push asks first and sends nothing.
    let again = server
        .expect(&a, &["--json", "push", "--remote", &url], 0)
        .json();
    assert_eq!(n(&again["objects"]["transferred"]), 0, "{again}");
    assert_eq!(n(&again["entries"]["transferred"]), 0, "{again}");
    assert_eq!(again["objects"]["present"], p["objects"]["total"]);

    // Clone B: the same files, an empty store.
    let b = clone_of(&a);
    assert!(!b.file("artifacts").exists());
    let pulled = server
        .expect(&b, &["--json", "pull", "--remote", &url], 0)
        .json();
    assert_eq!(pulled["complete"], true, "{pulled}");
    assert_eq!(pulled["objects"]["transferred"], p["objects"]["total"]);
    assert_eq!(n(&pulled["entries"]["transferred"]), entries);
    assert_eq!(pulled["bytes"], p["bytes"]);
    eprintln!(
        "pull of the paper: {} objects, {} entries, {} bytes, {:.2} s",
        pulled["objects"]["total"], pulled["entries"]["total"], pulled["bytes"], pulled["seconds"]
    );
    let rerun = b.ok(&["--json", "run", "-j", "2"]).json();
    assert_eq!(n(&rerun["executed"]), 0, "{}", rerun["instances"]);
    assert_eq!(n(&rerun["cached"]), instances);
    b.ok(&["verify"]);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
    assert_eq!(
        b.read("results/report/report.md"),
        a.read("results/report/report.md")
    );
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn a_read_through_run_restores_what_another_clone_pushed_and_write_through_uploads() {
    let Some(server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    // Clone A computes and uploads as it goes (write-through).
    let a = workspace(&sweep(300));
    let r = server
        .expect(&a, &["--json", "run", "--remote", &url, "--push"], 0)
        .json();
    assert_eq!(n(&r["executed"]), 302);
    assert_eq!(n(&r["remote"]["looked_up"]), 302, "{}", r["remote"]);
    assert_eq!(n(&r["remote"]["hits"]), 0);
    let pushed = &r["remote"]["pushed"];
    assert_eq!(pushed["complete"], true, "{pushed}");
    assert_eq!(n(&pushed["entries"]["transferred"]), 302);
    check_remote_consistent(&server.data());

    // Clone B reads through: every instance comes from the remote, verified.
    let b = clone_of(&a);
    let r = server
        .expect(&b, &["--json", "run", "--remote", &url], 0)
        .json();
    assert_eq!(n(&r["executed"]), 0, "{}", r["remote"]);
    assert_eq!(n(&r["cached"]), 302);
    assert_eq!(n(&r["remote"]["hits"]), 302);
    assert!(n(&r["remote"]["objects_fetched"]) >= 302);
    b.ok(&["verify"]);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
    // Now local: a second run asks the remote nothing.
    let r = server
        .expect(&b, &["--json", "run", "--remote", &url], 0)
        .json();
    assert_eq!(n(&r["remote"]["looked_up"]), 0, "{}", r["remote"]);
    // Everything the lock names is already there: a push uploads nothing.
    let p = server
        .expect(&a, &["--json", "push", "--remote", &url], 0)
        .json();
    assert_eq!(n(&p["objects"]["transferred"]), 0, "{p}");
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn a_corrupted_object_on_the_server_is_refused_on_pull_and_recomputed_on_run() {
    let Some(server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    let a = workspace(&sweep(20));
    a.ok(&["run"]);
    server.expect(&a, &["-q", "push", "--remote", &url], 0);
    // The object of one matrix item, damaged on the server.
    let path = a.ok(&["show", "sweep[trial=3].vector", "--path"]).stdout;
    let hex: String = std::path::Path::new(path.trim())
        .components()
        .rev()
        .take(2)
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    assert_eq!(hex.len(), 64, "{path}");
    let on_server = server.data().join("cas").join(&hex);
    let good = std::fs::read(&on_server).unwrap();
    let mut bad = good.clone();
    bad[1] ^= 0x01;
    std::fs::write(&on_server, &bad).unwrap();

    let b = clone_of(&a);
    let r = server
        .expect(&b, &["--json", "pull", "--remote", &url], 1)
        .json();
    assert_eq!(n(&r["objects"]["refused"]), 1, "{r}");
    let refused = r["refused"][0].as_str().unwrap();
    assert!(
        refused.contains("sweep[trial=3].vector") && refused.contains(&hex[..12]),
        "{refused}"
    );
    assert_eq!(r["complete"], false);
    // Never stored: not under its name, and its bytes nowhere in the store.
    assert!(
        !b.file(&format!("artifacts/objects/{}/{}", &hex[..2], &hex[2..]))
            .exists()
    );
    for f in files_below(&b.file("artifacts")) {
        assert_ne!(std::fs::read(&f).unwrap(), bad, "{}", f.display());
    }
    // Everything else arrived; the damaged instance is recomputed (refused again on the way).
    let r = server
        .expect(&b, &["--json", "run", "--remote", &url], 0)
        .json();
    assert_eq!(n(&r["executed"]), 1, "{}", r["remote"]);
    assert_eq!(r["remote"]["refused"].as_array().unwrap().len(), 1);
    b.ok(&["verify"]);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));

    // A clone that never pulled reads through the same way.
    let c = clone_of(&a);
    let r = server
        .expect(&c, &["--json", "run", "--remote", &url], 0)
        .json();
    assert_eq!(n(&r["executed"]), 1, "{}", r["remote"]);
    assert_eq!(n(&r["remote"]["hits"]), 21);
    assert_eq!(c.read("pipeline.lock"), a.read("pipeline.lock"));
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn a_server_stopped_during_a_push_leaves_both_stores_consistent_and_a_second_push_finishes() {
    let Some(mut server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    let a = workspace(&sweep(1500));
    a.ok(&["-q", "run"]);
    let child = a
        .cmd(&["--json", "push", "--remote", &url])
        .env("PIPELINE_REMOTE_JOBS", "1")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let cas = server.data().join("cas");
    assert!(
        wait_for(Duration::from_secs(60), || files_below(&cas).len() >= 50),
        "the push did not start"
    );
    server.stop();
    let stopped = Instant::now();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stopped.elapsed() < Duration::from_secs(30),
        "the push took {:?} to notice",
        stopped.elapsed()
    );
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("run `pipeline push` again"), "{stderr}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report["unavailable"].is_string(), "{report}");
    let total_objects = n(&report["objects"]["total"]);
    let (on_remote, _) = check_remote_consistent(&server.data());
    assert!(
        (on_remote as u64) < total_objects,
        "the push finished before the stop"
    );
    a.ok(&["verify"]);

    server.restart_as(Kind::WebDav);
    let r = server
        .expect(&a, &["--json", "push", "--remote", &url], 0)
        .json();
    assert_eq!(r["complete"], true, "{r}");
    assert!(n(&r["objects"]["present"]) >= on_remote as u64, "{r}");
    assert_eq!(
        n(&r["objects"]["present"]) + n(&r["objects"]["transferred"]),
        total_objects
    );
    let (objects, entries) = check_remote_consistent(&server.data());
    assert_eq!(objects as u64, total_objects);
    assert_eq!(entries, 1502);
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn a_server_stopped_during_a_read_through_run_degrades_to_local_computation() {
    let Some(mut server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    let a = workspace(&sweep(1500));
    a.ok(&["-q", "run"]);
    server.expect(&a, &["-q", "push", "--remote", &url], 0);

    let b = clone_of(&a);
    let child = b
        .cmd(&["--json", "run", "--remote", &url])
        .env("PIPELINE_REMOTE_JOBS", "1")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let runs = b.file("artifacts/runs");
    assert!(
        wait_for(Duration::from_secs(60), || files_below(&runs).len() >= 30),
        "the run did not read through"
    );
    server.stop();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(n(&r["remote"]["hits"]) >= 30, "{}", r["remote"]);
    assert!(
        n(&r["executed"]) > 0,
        "the run read everything before the stop"
    );
    assert!(r["remote"]["unavailable"].is_string());
    assert_eq!(
        stderr.matches("is not usable").count(),
        1,
        "one notice, not one per request:\n{stderr}"
    );
    b.ok(&["verify"]);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
    // The rerun finds everything local.
    server.restart_as(Kind::WebDav);
    let r = server
        .expect(&b, &["--json", "run", "--remote", &url], 0)
        .json();
    assert_eq!(n(&r["executed"]), 0);
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn an_unreachable_or_stalled_remote_costs_one_timeout_and_a_later_push_finishes() {
    let Some(mut server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    server.stop();
    // Nothing listens: the run computes everything, says so once, and --push says what to do.
    let a = workspace(&sweep(50));
    let t0 = Instant::now();
    let r = a.ok(&["--json", "run", "--remote", &url, "--push"]);
    assert!(t0.elapsed() < Duration::from_secs(30), "{:?}", t0.elapsed());
    let j = r.json();
    assert_eq!(n(&j["executed"]), 52);
    assert_eq!(r.stderr.matches("is not usable").count(), 1, "{}", r.stderr);
    assert!(r.stderr.contains("cannot connect"), "{}", r.stderr);
    assert!(
        r.stderr.contains("`pipeline push` uploads the rest"),
        "{}",
        r.stderr
    );
    // Back up: a push uploads what the run computed.
    server.restart_as(Kind::WebDav);
    let p = server
        .expect(&a, &["--json", "push", "--remote", &url], 0)
        .json();
    assert_eq!(n(&p["entries"]["transferred"]), 52, "{p}");

    // A server that accepts connections and never answers: the read timeout ends it.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let held = std::thread::spawn(move || {
        let mut open = Vec::new();
        listener.set_nonblocking(true).unwrap();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(40) {
            if let Ok((s, _)) = listener.accept() {
                open.push(s);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    let b = workspace(&sweep(50));
    let t0 = Instant::now();
    let r = b
        .cmd(&[
            "--json",
            "run",
            "--remote",
            &format!("http://127.0.0.1:{port}/c"),
        ])
        .env("PIPELINE_REMOTE_TIMEOUT", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(0), "{stderr}");
    assert!(t0.elapsed() < Duration::from_secs(20), "{:?}", t0.elapsed());
    assert!(stderr.contains("no answer within 1s"), "{stderr}");
    assert_eq!(stderr.matches("is not usable").count(), 1, "{stderr}");
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));
    drop(held);
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn a_read_only_remote_serves_pulls_and_refuses_uploads_clearly() {
    let Some(mut server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    let a = workspace(&sweep(10));
    a.ok(&["-q", "run"]);
    server.expect(&a, &["-q", "push", "--remote", &url], 0);
    server.restart_as(Kind::ReadOnly);

    let b = clone_of(&a);
    server.expect(&b, &["-q", "pull", "--remote", &url], 0);
    assert_eq!(n(&b.ok(&["--json", "run"]).json()["executed"]), 0);

    // New results cannot be uploaded: one clear error, exit 1.
    let c = workspace(&sweep(12));
    c.ok(&["-q", "run"]);
    let r = server.expect(&c, &["push", "--remote", &url], 1);
    assert!(r.stderr.contains("405 Method Not Allowed"), "{}", r.stderr);
    assert!(r.stderr.contains("read-only"), "{}", r.stderr);
    assert!(r.stderr.lines().count() < 10, "{}", r.stderr);
    // Write-through to it: the run succeeds, and says why nothing was uploaded.
    let d = workspace(&sweep(13));
    let r = server.expect(&d, &["--json", "run", "--remote", &url, "--push"], 0);
    assert!(r.stderr.contains("read-only"), "{}", r.stderr);
    assert_eq!(r.json()["remote"]["pushed"]["complete"], false);
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn credentials_are_never_printed_or_stored_and_files_refuse_them() {
    let Some(server) = servers::start(Kind::WebDav) else {
        return;
    };
    let secret = "s3cr3t-pw";
    let url = format!("http://alice:{secret}@127.0.0.1:{}/cache", server.port);
    let a = workspace(&sweep(5));
    let r = server.expect(&a, &["--json", "run", "--remote", &url, "--push"], 0);
    assert!(!r.stdout.contains(secret) && !r.stderr.contains(secret));
    assert!(r.stdout.contains("http://***@127.0.0.1"), "{}", r.stdout);
    let r = server.expect(&a, &["--json", "push", "--remote", &url], 0);
    assert!(!r.stdout.contains(secret) && !r.stderr.contains(secret));
    a.ok(&["-q", "archive", "-o", "run.mcap"]);
    for f in files_below(a.path()) {
        let bytes = std::fs::read(&f).unwrap();
        assert!(
            !bytes.windows(secret.len()).any(|w| w == secret.as_bytes()),
            "{} holds the password",
            f.display()
        );
    }
    // From the environment, against a closed port: the error names the remote, redacted.
    let b = workspace(&sweep(5));
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let closed = listener.local_addr().unwrap().port();
    drop(listener);
    let push = || {
        b.cmd(&["push"])
            .env(
                "PIPELINE_REMOTE",
                format!("http://bob:{secret}@127.0.0.1:{closed}/c"),
            )
            .output()
            .unwrap()
    };
    let r = push();
    let text = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "no lock yet: {text}");
    b.ok(&["-q", "run"]);
    let r = push();
    let text = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{text}");
    assert!(text.contains("http://***@127.0.0.1"), "{text}");
    assert!(!text.contains(secret), "{text}");
    // A pipeline file may not carry them at all.
    let c = workspace(&format!(
        "{}remotes:\n  lab: http://alice:{secret}@example.org/c\n",
        sweep(2)
    ));
    let r = c.expect(&["status"], 2);
    assert!(r.stderr.contains("pipeline.yaml:"), "{}", r.stderr);
    assert!(r.stderr.contains("environment"), "{}", r.stderr);
    assert!(!r.stderr.contains(secret), "{}", r.stderr);
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn declared_remotes_choose_the_remote_and_never_change_the_lock() {
    let Some(server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    let a = workspace(&sweep(5));
    a.ok(&["-q", "run"]);
    let lock = a.read("pipeline.lock");
    // The pipeline file declares the lab's remote as its default.
    a.write(
        "pipeline.yaml",
        &format!("{}remotes:\n  default: lab\n  lab: {url}\n", sweep(5)),
    );
    let r = a.ok(&["--json", "run"]).json();
    assert_eq!(n(&r["executed"]), 0);
    assert_eq!(
        a.read("pipeline.lock"),
        lock,
        "remotes are not part of any key"
    );
    assert_eq!(r["remote"]["url"], url.as_str());
    server.expect(&a, &["-q", "push"], 0);

    let b = clone_of(&a);
    let p = server.expect(&b, &["--json", "pull"], 0).json();
    assert_eq!(p["remote"], url.as_str());
    assert_eq!(n(&b.ok(&["--json", "run"]).json()["executed"]), 0);
    // PIPELINE_REMOTE and the workspace's config file come before the pipeline file's default;
    // --no-remote uses none.
    let c = clone_of(&a);
    c.write(
        ".pipeline/config.yaml",
        "remotes:\n  default: mine\n  mine: http://127.0.0.1:9/nowhere\n",
    );
    let r = c.expect(&["pull"], 1);
    assert!(r.stderr.contains("127.0.0.1:9/nowhere"), "{}", r.stderr);
    let r = c
        .cmd(&["--json", "pull"])
        .env("PIPELINE_REMOTE", "lab")
        .output()
        .unwrap();
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let r = c.ok(&["--json", "run", "--no-remote"]).json();
    assert!(r.get("remote").is_none(), "{r}");
    let r = c.expect(&["push", "--remote", "elsewhere"], 2);
    assert!(
        r.stderr.contains("`mine`") && r.stderr.contains("`lab`"),
        "{}",
        r.stderr
    );
}

#[test]
#[ignore = "needs nginx with WebDAV (bash ci/remote-servers.sh install); run with --ignored"]
fn push_all_exp_and_lock_select_which_locks_move() {
    let Some(server) = servers::start(Kind::WebDav) else {
        return;
    };
    let url = server.url();
    let a = workspace(&sweep(3));
    a.write("other.yaml", &sweep(4).replace("seed: 11", "seed: 12"));
    a.ok(&["-q", "run"]);
    a.ok(&["-q", "-f", "other.yaml", "run"]);
    let r = server
        .expect(
            &a,
            &["--json", "push", "--remote", &url, "--lock", "other.lock"],
            0,
        )
        .json();
    assert_eq!(r["locks"], serde_json::json!(["other.lock"]));
    assert_eq!(n(&r["entries"]["total"]), 6);
    let r = server
        .expect(&a, &["--json", "push", "--remote", &url, "--all"], 0)
        .json();
    assert_eq!(
        r["locks"],
        serde_json::json!(["other.lock", "pipeline.lock"])
    );
    assert_eq!(n(&r["entries"]["total"]), 11);
    assert_eq!(
        n(&r["entries"]["transferred"]),
        5,
        "other.lock's were there already"
    );
    let r = server.expect(&a, &["push", "--remote", &url, "--exp", "x"], 2);
    assert!(r.stderr.contains("no experiment `x`"), "{}", r.stderr);
    // An experiment: the base stage's scale changed, the sweep shared with the baseline.
    a.ok(&["-q", "run", "--exp", "x", "--set", "base.scale=2"]);
    let r = server
        .expect(&a, &["--json", "push", "--remote", &url, "--exp", "x"], 0)
        .json();
    assert_eq!(
        r["locks"],
        serde_json::json!(["experiments/x/pipeline.lock"])
    );
    assert_eq!(
        n(&r["entries"]["present"]),
        4,
        "the sweep and its total are there"
    );
    assert_eq!(
        n(&r["entries"]["transferred"]),
        1,
        "the experiment's own base"
    );
    let r = server
        .expect(&a, &["--json", "push", "--remote", &url, "--all"], 0)
        .json();
    assert_eq!(
        r["locks"],
        serde_json::json!(["experiments/x/pipeline.lock", "other.lock", "pipeline.lock"])
    );
}
