//! End to end on a real SLURM cluster (`ci/slurm-up.sh` starts one on this machine): the
//! paper through `--executor slurm` locks the same bytes as a local `-j 2` run and ran as a few
//! chunked jobs (sacct); a failing stage, a job killed at its time limit, a run interrupted by
//! SIGINT (its jobs cancelled, a rerun completes) and `verify --rerun --executor slurm`.
//!
//! The tests that need a cluster are `#[ignore]`d: `cargo test --release --test cli slurm::
//! -- --ignored` runs them; where no cluster answers `sinfo` they fail under `CI=true`
//! (`.ci/run` starts one), saying how to start one, and are reported and skipped elsewhere.
//! The first tests of this module need no cluster (flags, the worker's refusal).

use crate::common::{Ws, pipeline, workspace};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use testsupport::prerequisite::{missing, on_ci};

/// Runs a command with a time limit; None if it cannot start or does not finish.
fn run_for(cmd: &mut Command, limit: Duration) -> Option<std::process::Output> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .ok()?;
    let t0 = Instant::now();
    while child.try_wait().ok()?.is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().ok()
}

/// Whether a SLURM cluster answers `sinfo`. The tests that call this are `#[ignore]`d
/// (`cargo test --release --test cli slurm:: -- --ignored` runs them); without a cluster
/// they fail under `CI=true`, saying how to start one, and are reported and skipped
/// elsewhere (`testsupport::prerequisite`).
pub(crate) fn cluster() -> bool {
    let answered = run_for(Command::new("sinfo").arg("-h"), Duration::from_secs(20))
        .is_some_and(|o| o.status.success() && !o.stdout.is_empty());
    answered
        || missing::<()>(
            "no SLURM cluster answers `sinfo` (start one on this machine with `bash ci/slurm-up.sh` as root)",
        )
        .is_some()
}

fn slurm_text(program: &str, args: &[&str]) -> String {
    let o = run_for(Command::new(program).args(args), Duration::from_secs(30))
        .unwrap_or_else(|| panic!("{program} {args:?} did not answer"));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Our jobs of `stage` that SLURM still lists as queued or running.
fn queued(stage: &str) -> Vec<String> {
    slurm_text("squeue", &["-h", "-o", "%i|%j|%T"])
        .lines()
        .filter(|l| l.contains(&format!("|pipeline:{stage}:")))
        .map(str::to_string)
        .collect()
}

/// Every object re-hashes to its name and every run-cache entry parses and names objects
/// that exist: what "the store is consistent" means.
fn assert_store_consistent(ws: &Ws) {
    let objects = ws.objects();
    for o in &objects {
        let name: String = o
            .iter()
            .rev()
            .take(2)
            .map(|c| c.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        let bytes = std::fs::read(o).unwrap();
        assert_eq!(blake3::hash(&bytes).to_hex().to_string(), name, "{o:?}");
    }
    for sub in std::fs::read_dir(ws.file("artifacts/runs"))
        .into_iter()
        .flatten()
        .flatten()
    {
        for f in std::fs::read_dir(sub.path()).unwrap().flatten() {
            let entry: serde_json::Value =
                serde_json::from_slice(&std::fs::read(f.path()).unwrap()).unwrap();
            for d in entry["outputs"].as_object().unwrap().values() {
                let d = d.as_str().unwrap();
                assert!(
                    ws.file(&format!("artifacts/objects/{}/{}", &d[..2], &d[2..]))
                        .exists(),
                    "run entry {:?} names a missing object",
                    f.path()
                );
            }
        }
    }
}

/// How many run-cache entries the store holds (one per finished instance).
fn run_entries(ws: &Ws) -> usize {
    std::fs::read_dir(ws.file("artifacts/runs"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|d| std::fs::read_dir(d.path()).map(|r| r.count()).unwrap_or(0))
        .sum()
}

/// The distinct SLURM job ids that ran instances of `stage`, from a run's `--json` events.
fn job_ids(report: &serde_json::Value, stage: &str) -> Vec<String> {
    let mut ids: Vec<String> = report["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["stage"] == stage && e["kind"] == "started")
        .filter_map(|e| e["message"].as_str())
        .filter_map(|m| m.strip_prefix("SLURM job "))
        .map(|m| m.split_whitespace().next().unwrap().to_string())
        .collect();
    ids.sort();
    ids.dedup();
    ids
}

// --- without a cluster ----------------------------------------------------------------------

#[test]
fn slurm_flags_need_the_slurm_executor_and_bad_values_are_refused() {
    let ws = crate::common::basic();
    let r = ws.expect(&["run", "--partition", "debug"], 2);
    assert!(
        r.stderr
            .contains("--partition applies to SLURM jobs; add --executor slurm"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["run", "--executor", "slurm", "--time", "1h"], 2);
    assert!(r.stderr.contains("HH:MM:SS"), "{}", r.stderr);
    let r = ws.expect(&["run", "--executor", "slurm", "--mem", "4GB"], 2);
    assert!(r.stderr.contains("500M"), "{}", r.stderr);
    let r = ws.expect(&["run", "--executor", "slurm", "--chunk", "0"], 2);
    assert!(r.stderr.contains("--chunk"), "{}", r.stderr);
    let r = ws.expect(&["verify", "--executor", "slurm"], 2);
    assert!(r.stderr.contains("verify --rerun"), "{}", r.stderr);
}

#[test]
fn resources_are_checked_with_their_position_and_never_change_the_lock() {
    let plain = crate::common::basic();
    plain.ok(&["run", "-j", "2"]);
    let with = crate::common::basic();
    with.write(
        "pipeline.yaml",
        &crate::common::BASIC.replace(
            "    params: {n: \"${params.n}\", scale: \"${matrix.scale}\"}\n",
            "    params: {n: \"${params.n}\", scale: \"${matrix.scale}\"}\n    resources: {partition: debug, time: \"1:00:00\", mem: 1G, chunk: 3}\n",
        ),
    );
    with.ok(&["run", "-j", "2"]);
    assert_eq!(with.read("pipeline.lock"), plain.read("pipeline.lock"));
    with.ok(&["verify"]);
    for (bad, expect) in [
        (
            "resources: {time: 1h}",
            ":18:23: stage `sweep` resources: time: `1h`",
        ),
        (
            "resources: {chunk: 0}",
            ":18:24: stage `sweep` resources: chunk: expected a positive integer",
        ),
        (
            "resources: {cpus: 2}",
            ":18:17: stage `sweep` resources: unknown resource `cpus` (valid: partition, account, time, mem, chunk)",
        ),
    ] {
        with.write(
            "pipeline.yaml",
            &crate::common::BASIC.replace(
                "    params: {n: \"${params.n}\", scale: \"${matrix.scale}\"}\n",
                &format!("    params: {{n: \"${{params.n}}\", scale: \"${{matrix.scale}}\"}}\n    {bad}\n"),
            ),
        );
        let r = with.expect(&["status"], 2);
        assert!(r.stderr.contains(expect), "{bad}: {}", r.stderr);
    }
}

#[test]
fn a_worker_that_cannot_see_the_store_says_so_and_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("not-shared/artifacts");
    let jobs = store.join("slurm/x/jobs.json");
    let args = [
        "worker",
        "--store",
        store.to_str().unwrap(),
        jobs.to_str().unwrap(),
    ];
    let err = pipeline().expect(dir.path(), &args, 2).stderr;
    assert!(
        err.contains(&format!("{} does not exist here", store.display())),
        "{err}"
    );
    assert!(err.contains("filesystem shared by all nodes"), "{err}");
}

#[test]
fn a_matrix_failing_with_one_message_is_reported_once_and_counted() {
    // What a chunk killed at its time limit looks like; shown here with the local executor.
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  f:\n    uses: fail\n    matrix: {i: [1, 2, 3, 4, 5, 6]}\n    params: {message: same}\n",
    );
    let r = ws.expect(&["run", "-j", "2"], 1);
    assert!(r.stderr.contains("error: stage f[i=1] failed: same\nerror: and 5 more instance(s) of stage f failed with the same message"), "{}", r.stderr);
    assert_eq!(r.stderr.matches("FAILED   f[").count(), 3, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("done     f ×6: 0 ran, 0 cached, 6 failed or skipped"),
        "{}",
        r.stderr
    );
}

// --- on the cluster -------------------------------------------------------------------------

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn the_paper_through_slurm_locks_the_same_bytes_as_a_local_run_in_chunked_jobs() {
    if !cluster() {
        return;
    }
    let local = tempfile::tempdir().unwrap();
    let remote = tempfile::tempdir().unwrap();
    let bin = pipeline();
    let pipeline = |dir: &Path, args: &[&str]| bin.expect(dir, args, 0).stdout;
    for d in [local.path(), remote.path()] {
        pipeline(d, &["init"]);
        std::fs::remove_file(d.join("pipeline.lock")).unwrap();
    }
    let local_report: serde_json::Value =
        serde_json::from_str(&pipeline(local.path(), &["--json", "run", "-j", "2"])).unwrap();
    let t0 = Instant::now();
    let report: serde_json::Value = serde_json::from_str(&pipeline(
        remote.path(),
        &["--json", "run", "--executor", "slurm", "--chunk", "250"],
    ))
    .unwrap();
    eprintln!(
        "the paper through SLURM: {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(
        report["executed"], local_report["executed"],
        "{}",
        report["failures"]
    );
    assert_eq!(
        std::fs::read(remote.path().join("pipeline.lock")).unwrap(),
        std::fs::read(local.path().join("pipeline.lock")).unwrap(),
        "a SLURM run locks the bytes a local -j 2 run does"
    );
    // 1,100 trials in chunks of 250: five jobs, which accounting shows completed.
    let ids = job_ids(&report, "fig9_trial");
    assert_eq!(ids.len(), 5, "{ids:?}");
    let acct = slurm_text(
        "sacct",
        &[
            "-n",
            "-P",
            "-X",
            "-j",
            &ids.join(","),
            "-o",
            "JobID,JobName,State",
        ],
    );
    if acct.trim().is_empty() && !on_ci() {
        eprintln!(
            "note: sacct knows no jobs (accounting is not configured); job names not checked"
        );
        return;
    }
    let mut names: Vec<&str> = acct
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split('|').collect();
            assert_eq!(f[2], "COMPLETED", "{l}");
            // A job may also carry other stages' small chunks (`...:1000-1099+3`).
            f[1].split('+').next().unwrap()
        })
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "pipeline:fig9_trial:0-249",
            "pipeline:fig9_trial:1000-1099",
            "pipeline:fig9_trial:250-499",
            "pipeline:fig9_trial:500-749",
            "pipeline:fig9_trial:750-999",
        ],
        "sacct:\n{acct}"
    );
    // Nothing is left behind: job directories of successful jobs are removed.
    let left: Vec<_> = std::fs::read_dir(remote.path().join("artifacts/slurm"))
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn a_failing_stage_reports_its_message_and_the_rest_is_kept() {
    if !cluster() {
        return;
    }
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  good:\n    uses: random_vector\n    matrix: {t: [1, 2, 3]}\n    params: {n: 2}\n  broken:\n    uses: fail\n    params: {message: the model diverged}\n    inputs: {after: good.vector}\n  after:\n    uses: sleep\n    params: {ms: 0}\n    inputs: {after: broken.never}\n",
    );
    let r = ws.expect(&["run", "--executor", "slurm"], 1);
    assert!(
        r.stderr
            .contains("error: stage broken failed: the model diverged"),
        "{}",
        r.stderr
    );
    assert!(
        r.stderr.contains("skipped  after: `broken` failed"),
        "{}",
        r.stderr
    );
    let lock = ws.read("pipeline.lock");
    assert!(
        lock.contains("  good:") && !lock.contains("broken"),
        "{lock}"
    );
    // The failure record stays beside the job file for inspection; no artifact of its own.
    let dirs: Vec<_> = std::fs::read_dir(ws.file("artifacts/slurm"))
        .unwrap()
        .flatten()
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    assert!(
        dirs[0]
            .file_name()
            .to_string_lossy()
            .starts_with("broken.0-0.")
    );
    assert_eq!(
        std::fs::read_dir(dirs[0].path().join("failed"))
            .unwrap()
            .count(),
        1
    );
    assert_store_consistent(&ws);
    // Failing again is not served from any cache; what succeeded is.
    let r = ws
        .expect(&["--json", "run", "--executor", "slurm"], 1)
        .json();
    assert_eq!(r["cached"], 3, "{r}");
    assert_eq!(r["failures"][0]["message"], "the model diverged", "{r}");
    // A partition the cluster does not have is named with the ones it has.
    let r = ws.expect(
        &[
            "run",
            "--executor",
            "slurm",
            "--partition",
            "nope",
            "--force",
            "good",
        ],
        1,
    );
    assert!(
        r.stderr.contains("no partition `nope` (its partitions: "),
        "{}",
        r.stderr
    );
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn a_job_killed_at_its_time_limit_says_timeout() {
    if !cluster() {
        return;
    }
    // SLURM's shortest limit is a minute, checked every 30 s: this test takes 1-2 minutes.
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  slow:\n    uses: sleep\n    params: {ms: 600000}\n    resources: {time: 1}\n",
    );
    let t0 = Instant::now();
    let r = ws.expect(&["run", "--executor", "slurm"], 1);
    eprintln!("time-limit kill after {:.0} s", t0.elapsed().as_secs_f64());
    assert!(
        r.stderr.contains("error: stage slow failed: SLURM job "),
        "{}",
        r.stderr
    );
    assert!(r.stderr.contains("(TIMEOUT on "), "{}", r.stderr);
    assert!(
        r.stderr.contains("was killed at its time limit (--time=1)"),
        "{}",
        r.stderr
    );
    assert!(r.stderr.contains("raise `time:`"), "{}", r.stderr);
    assert!(
        r.stderr.contains("DUE TO TIME LIMIT"),
        "the stderr tail is shown: {}",
        r.stderr
    );
    assert!(!ws.read("pipeline.lock").contains("slow"));
    assert_store_consistent(&ws);
}

const NAPS: &str = "version: 1\nseed: 5\nstages:\n  first:\n    uses: random_vector\n    params: {n: 2}\n  naps:\n    uses: sleep\n    matrix: {i: [0, 1, 2, 3]}\n    params: {ms: 4000, tag: \"${matrix.i}\"}\n    inputs: {after: first.vector}\n    resources: {chunk: 2}\n  last:\n    uses: sleep\n    params: {ms: 0}\n    inputs: {after: naps.done}\n";

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn sigint_cancels_the_jobs_and_a_rerun_completes_from_what_finished() {
    if !cluster() {
        return;
    }
    let reference = std::thread::spawn(|| {
        let ws = workspace(NAPS);
        ws.ok(&["-q", "run", "-j", "4"]);
        ws.read("pipeline.lock")
    });
    let ws = workspace(NAPS);
    let child = ws
        .cmd(&["run", "--executor", "slurm"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the first nap finished (its run-cache entry is there) while the others run.
    let t0 = Instant::now();
    while run_entries(&ws) < 2 {
        assert!(t0.elapsed() < Duration::from_secs(180), "no nap finished");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!queued("naps").is_empty(), "jobs are still running");
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted: cancelling this run's SLURM jobs"),
        "{err}"
    );
    assert!(err.contains("note: interrupted: cancelled "), "{err}");
    assert!(err.contains("`pipeline run` resumes"), "{err}");
    assert_eq!(
        queued("naps"),
        Vec::<String>::new(),
        "no job of ours is left in squeue"
    );
    assert_store_consistent(&ws);
    let r = ws.ok(&["--json", "run", "--executor", "slurm"]).json();
    assert!(
        r["cached"].as_u64().unwrap() >= 2,
        "what finished is reused: {r}"
    );
    assert_eq!(ws.read("pipeline.lock"), reference.join().unwrap());
    let tmp: Vec<_> = std::fs::read_dir(ws.file("artifacts/tmp"))
        .map(|d| d.flatten().collect())
        .unwrap_or_default();
    assert!(tmp.is_empty(), "{tmp:?}");
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn after_kill_9_of_the_coordinator_a_rerun_cancels_its_jobs_and_reuses_their_results() {
    if !cluster() {
        return;
    }
    // The same shape as the SIGINT test, under other names (the two run at once).
    let text = NAPS.replace("naps", "dozes");
    let reference = {
        let text = text.clone();
        std::thread::spawn(move || {
            let ws = workspace(&text);
            ws.ok(&["-q", "run", "-j", "4"]);
            ws.read("pipeline.lock")
        })
    };
    let ws = workspace(&text);
    let mut child = ws
        .cmd(&["-q", "run", "--executor", "slurm"])
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while run_entries(&ws) < 2 {
        assert!(t0.elapsed() < Duration::from_secs(180), "no nap finished");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap(); // SIGKILL: no chance to cancel anything
    child.wait().unwrap();
    assert!(
        !queued("dozes").is_empty(),
        "its jobs outlive the coordinator"
    );
    let r = ws.ok(&["--json", "run", "--executor", "slurm"]);
    assert!(
        r.stderr
            .contains("left running by an earlier run that stopped abruptly"),
        "{}",
        r.stderr
    );
    assert!(r.json()["cached"].as_u64().unwrap() >= 2, "{}", r.stdout);
    assert_eq!(queued("dozes"), Vec::<String>::new());
    assert_eq!(ws.read("pipeline.lock"), reference.join().unwrap());
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn verify_rerun_through_slurm_recomputes_and_compares() {
    if !cluster() {
        return;
    }
    let ws = crate::common::basic();
    ws.ok(&["run", "-j", "2"]);
    let r = ws.ok(&["verify", "--rerun", "--executor", "slurm"]);
    assert!(
        r.stderr.contains("recomputed and bit-identical"),
        "{}",
        r.stderr
    );
    let left: Vec<_> = std::fs::read_dir(ws.file("artifacts"))
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("pipeline-verify-")
        })
        .collect();
    assert!(left.is_empty(), "the scratch store is removed: {left:?}");
    // It really recomputes on the cluster: a nondeterministic stage differs.
    let noisy =
        workspace("version: 1\nseed: 1\nstages:\n  noisy:\n    uses: test_nondeterministic\n");
    noisy.ok(&["run"]);
    let r = noisy.expect(&["verify", "--rerun", "--executor", "slurm"], 1);
    assert!(
        r.stderr.contains("first difference: noisy.noise"),
        "{}",
        r.stderr
    );
}
