//! Resources and job-file safety on the real binary: `cpus` counted against `-j` (and refused
//! above it), `extra:` sbatch options checked, an edited job file refused by the worker; on
//! the single-node cluster (`ci/slurm-up.sh`, `#[ignore]`d like `slurm.rs`): `sacct` shows
//! the CPUs a stage asked for, a job killed OUT_OF_MEMORY is resubmitted with more memory,
//! a job file edited while it is held in the queue is refused, a local run cancels the
//! jobs of a killed SLURM coordinator and cleans its ledger, and one-GPU jobs each get a GPU
//! of their own (the cluster's two stand-in GPUs) while more GPUs than the node has is a
//! clear submission error.

use crate::common::{pipeline, workspace};
use crate::slurm::{cluster, job_ids, queued, slurm_text};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Two sleeps of a matrix; `cpus` per instance.
fn naps(cpus: usize) -> String {
    format!(
        "version: 1\nseed: 1\nstages:\n  nap:\n    uses: sleep\n    matrix: {{i: [0, 1]}}\n    params: {{ms: 300, tag: \"${{matrix.i}}\"}}\n    resources: {{cpus: {cpus}}}\n"
    )
}

/// The run's events of `stage` as "started"/"finished" in the order they happened.
fn event_order(report: &serde_json::Value, stage: &str) -> Vec<String> {
    report["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["stage"] == stage)
        .filter_map(|e| e["kind"].as_str())
        .filter(|k| *k == "started" || *k == "finished")
        .map(String::from)
        .collect()
}

#[test]
fn a_two_cpu_stage_takes_two_slots_of_j_and_more_than_j_is_refused() {
    // With one slot each, -j 2 runs both naps at once; with two each, one after the other.
    let ws = workspace(&naps(1));
    let r = ws.ok(&["--json", "run", "-j", "2"]).json();
    assert_eq!(event_order(&r, "nap")[..2], ["started", "started"], "{r}");
    let ws = workspace(&naps(2));
    let r = ws.ok(&["--json", "run", "-j", "2"]).json();
    assert_eq!(
        event_order(&r, "nap"),
        ["started", "finished", "started", "finished"],
        "{r}"
    );
    let ws = workspace(&naps(3));
    let r = ws.expect(&["run", "-j", "2"], 2);
    assert!(
        r.stderr
            .contains("stage `nap` asks for 3 CPUs (`resources: {cpus: 3}`), more than -j 2"),
        "{}",
        r.stderr
    );
    assert!(!ws.file("pipeline.lock").exists(), "nothing written");
    assert!(!ws.file("results").exists(), "nothing published");
    ws.ok(&["-q", "run", "-j", "3"]);
}

#[test]
fn extra_sbatch_options_are_checked_when_the_plan_is_built() {
    let with = |extra: &str| {
        naps(1).replace(
            "resources: {cpus: 1}",
            &format!("resources: {{cpus: 1, extra: {extra}}}"),
        )
    };
    let ws = workspace(&with("[\"--frobnicate=3\"]"));
    let r = ws.expect(&["status"], 2);
    assert!(
        r.stderr
            .contains("stage `nap` resources: extra: unknown sbatch option `--frobnicate`"),
        "{}",
        r.stderr
    );
    ws.write("pipeline.yaml", &with("[\"--output=/tmp/x\"]"));
    let r = ws.expect(&["run"], 2);
    assert!(r.stderr.contains("set by the executor"), "{}", r.stderr);
    ws.write("pipeline.yaml", &with("[\"--exclusive\", \"--nice=5\"]"));
    ws.ok(&["status"]);
}

#[test]
fn a_worker_refuses_a_job_file_whose_spec_does_not_give_its_key() {
    // A job file as the coordinator writes it, whose params were edited afterwards: the key
    // still names the original computation.
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("artifacts");
    let job_dir = store.join("slurm/j");
    std::fs::create_dir_all(&job_dir).unwrap();
    let key = "ab".repeat(32);
    let job = serde_json::json!({
        "format": 2,
        "stage": "v",
        "instances": [{
            "kind": "random_vector", "version": 1, "label": "v", "seed": 1,
            "params": {"n": 3}, "key": key, "inputs": []
        }]
    });
    let file = job_dir.join("jobs.json");
    std::fs::write(&file, serde_json::to_vec(&job).unwrap()).unwrap();
    let args = [
        "worker",
        "--store",
        store.to_str().unwrap(),
        file.to_str().unwrap(),
    ];
    let r = pipeline().expect(dir.path(), &args, 1);
    assert!(
        r.stderr.contains("was changed after it was submitted"),
        "{}",
        r.stderr
    );
    assert!(
        !store.join("runs").join(&key[..2]).exists(),
        "no run-cache entry under the key"
    );
    let failure = std::fs::read_to_string(job_dir.join(format!("failed/{key}.json"))).unwrap();
    assert!(failure.contains("names key abababababab"), "{failure}");
}

// --- on the cluster -------------------------------------------------------------------------

/// `sacct`'s `JobID|FIELD` lines for `ids`, once every job has a value for FIELD: the
/// accounting daemon records a finished job's allocation a moment after the job ends, so a
/// query right after the run may still see it empty (waits at most 30 s).
fn accounted(ids: &[String], field: &str) -> String {
    let format = format!("JobID,{field}");
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let text = slurm_text(
            "sacct",
            &["-n", "-P", "-X", "-j", &ids.join(","), "-o", &format],
        );
        let filled = ids.iter().all(|id| {
            text.lines().any(|l| {
                l.strip_prefix(&format!("{id}|"))
                    .is_some_and(|v| !matches!(v.trim(), "" | "0"))
            })
        });
        if filled || Instant::now() > deadline {
            return text;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
}

/// A fast-polling SLURM run (the default back-off starts at 2 s).
fn slurm_args<'a>(rest: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["--json", "run", "--executor", "slurm"];
    v.extend_from_slice(rest);
    v
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn sacct_shows_the_cpus_a_stage_asked_for() {
    if !cluster() {
        return;
    }
    let ws = workspace(&naps(2).replace("[0, 1]", "[0]"));
    let r = ws
        .cmd(&slurm_args(&[]))
        .env("PIPELINE_SLURM_POLL", "0.2,1")
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let ids = job_ids(&report, "nap");
    assert_eq!(ids.len(), 1, "{report}");
    let cpus = accounted(&ids, "AllocCPUS");
    assert_eq!(
        cpus.trim(),
        format!("{}|2", ids[0]),
        "sacct of job {}",
        ids[0]
    );
}

#[test]
#[ignore = "needs a SLURM cluster and python3 (bash ci/slurm-up.sh); run with --ignored"]
fn a_job_over_its_memory_is_resubmitted_with_more() {
    if !cluster() {
        return;
    }
    // Holds 300 MB for 4 s (the cluster samples memory every second and kills over --mem).
    let text = "version: 1\nseed: 1\nstages:\n  big:\n    uses: command\n    run: python3 -c \"import time; b = bytearray(300 << 20); b[::4096] = b'x' * len(b[::4096]); time.sleep(4); open('outputs/o.txt', 'w').write('ok')\"\n    outputs: {o: o.txt}\n    resources: {mem: 100M, retries: {count: 2, mem_factor: 4}}\n";
    let ws = workspace(text);
    let r = ws
        .cmd(&slurm_args(&[]))
        .env("PIPELINE_SLURM_POLL", "0.2,1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    // What this test checks is the resubmission with more memory; that command stages then
    // complete on SLURM workers is lab::directory_inputs_and_outputs_go_through_slurm's
    // check (the worker rebuilds a command stage's kind from its spec).
    assert!(err.contains("was killed at its memory limit; resubmitted its 1 unfinished instance(s) of `big` with --mem=400M (retry 1 of 2)"), "{err}");
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let ids = job_ids(&report, "big");
    assert_eq!(ids.len(), 2, "two jobs ran it: {report}");
    let acct = slurm_text(
        "sacct",
        &[
            "-n",
            "-P",
            "-X",
            "-j",
            &ids.join(","),
            "-o",
            "JobID,State,ReqMem",
        ],
    );
    // Killed by slurmstepd's memory polling: FAILED (or OUT_OF_MEMORY under cgroups).
    assert!(
        acct.lines()
            .any(|l| l.ends_with("|100M") && !l.contains("COMPLETED")),
        "{acct}"
    );
    assert!(acct.lines().any(|l| l.ends_with("|400M")), "{acct}");
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn a_job_file_edited_while_held_in_the_queue_is_refused() {
    if !cluster() {
        return;
    }
    let text = "version: 1\nseed: 1\nstages:\n  held:\n    uses: random_vector\n    params: {n: 2}\n    resources: {extra: [\"--hold\"]}\n";
    let ws = workspace(text);
    let child = ws
        .cmd(&slurm_args(&[]))
        .env("PIPELINE_SLURM_POLL", "0.2,1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let job_file = loop {
        let found = std::fs::read_dir(ws.file("artifacts/slurm"))
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path().join("jobs.json"))
            .find(|p| p.is_file());
        if let Some(f) = found
            && !queued("held").is_empty()
        {
            break f;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no held job");
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = std::fs::read_to_string(&job_file).unwrap();
    assert!(text.contains("\"n\":2"), "{text}");
    std::fs::write(&job_file, text.replace("\"n\":2", "\"n\":3")).unwrap();
    let id = queued("held")[0].split('|').next().unwrap().to_string();
    slurm_text("scontrol", &["release", &id]);
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("was changed after it was submitted"), "{err}");
    assert!(!ws.file("pipeline.lock").exists() || !ws.read("pipeline.lock").contains("held"));
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn a_local_run_cancels_the_jobs_of_a_killed_coordinator_and_cleans_its_ledger() {
    if !cluster() {
        return;
    }
    let text = "version: 1\nseed: 1\nstages:\n  quick:\n    uses: random_vector\n    params: {n: 2}\n  orphan:\n    uses: sleep\n    params: {ms: 120000}\n";
    let ws = workspace(text);
    let mut child = ws
        .cmd(&["-q", "run", "--executor", "slurm", "orphan"])
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while queued("orphan").is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(60), "no job queued");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap(); // SIGKILL: the coordinator cancels nothing
    child.wait().unwrap();
    assert!(
        ws.file("artifacts/slurm/jobs").is_file(),
        "the ledger stays"
    );
    assert!(!queued("orphan").is_empty(), "the job outlives it");
    // A local run of another stage: it cancels the orphan all the same.
    let r = ws.ok(&["run", "-j", "2", "quick"]);
    assert!(
        r.stderr
            .contains("left running by an earlier run that stopped abruptly"),
        "{}",
        r.stderr
    );
    assert_eq!(queued("orphan"), Vec::<String>::new());
    assert!(
        !ws.file("artifacts/slurm/jobs").exists(),
        "the ledger is cleaned"
    );
}

/// Whether the cluster offers GPUs (`ci/slurm-up.sh` gives its node two stand-in GPUs where
/// the container allows `mknod`).
fn gpus_on_the_cluster() -> bool {
    let gres = slurm_text("sinfo", &["-h", "-o", "%G"]);
    gres.contains("gpu:")
        || testsupport::prerequisite::missing::<()>(format!(
            "the SLURM node offers no GPUs (sinfo %G: {:?}; ci/slurm-up.sh gives it two \
             stand-in GPUs where mknod is allowed)",
            gres.trim()
        ))
        .is_some()
}

#[test]
#[ignore = "needs a SLURM cluster with GPUs (bash ci/slurm-up.sh); run with --ignored"]
fn a_gpu_stage_gets_its_own_gpu_and_more_than_the_node_has_is_a_clear_error() {
    if !cluster() || !gpus_on_the_cluster() {
        return;
    }
    // Two instances, one GPU each, at once: each job sees one device, and not the same one.
    // The jobs meet in a shared directory before they answer (each waits up to 120 s for the
    // other), so that they are known to have held their GPUs at the same time: on a loaded
    // machine SLURM may otherwise start the second only after the first released GPU 0.
    let meet = tempfile::tempdir().unwrap();
    let meet_dir = meet.path().display().to_string();
    let text = format!(
        "version: 1\nseed: 1\nstages:\n  train:\n    uses: command\n    matrix: {{i: [0, 1]}}\n    run: sh -c 'touch {meet_dir}/{{params.tag}}; n=0; while [ $(ls {meet_dir} | wc -l) -lt 2 ] && [ $n -lt 1200 ]; do sleep 0.1; n=$((n+1)); done; echo \"$CUDA_VISIBLE_DEVICES $(ls {meet_dir} | wc -l)\" > {{outputs.gpu}}'\n    outputs: {{gpu: gpu.txt}}\n    params: {{tag: \"${{matrix.i}}\", pass_env: [CUDA_VISIBLE_DEVICES]}}\n    resources: {{cpus: 1, gpus: 1}}\n"
    );
    let text = text.as_str();
    let ws = workspace(text);
    let r = ws
        .cmd(&slurm_args(&["-j", "2"]))
        .env("PIPELINE_SLURM_POLL", "0.2,1")
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let ids = job_ids(&report, "train");
    assert!(!ids.is_empty(), "{report}");
    let acct = accounted(&ids, "AllocTRES");
    for id in &ids {
        let line = acct.lines().find(|l| l.starts_with(&format!("{id}|")));
        assert!(
            line.is_some_and(|l| l.contains("gres/gpu=")),
            "sacct of job {id} shows no GPU: {acct}"
        );
    }
    let answers: Vec<String> = (0..2)
        .map(|i| {
            ws.ok(&["show", &format!("train[i={i}].gpu")])
                .stdout
                .trim()
                .to_string()
        })
        .collect();
    // Each answer is "DEVICE JOBS-MET"; both jobs must have met (2), else they did not overlap.
    let mut seen: Vec<&str> = Vec::new();
    for a in &answers {
        let (device, met) = a.split_once(' ').unwrap_or((a, ""));
        assert_eq!(
            met, "2",
            "the two GPU jobs did not run at once: {answers:?}"
        );
        assert!(
            device == "0" || device == "1",
            "CUDA_VISIBLE_DEVICES was {device:?}: {answers:?}"
        );
        seen.push(device);
    }
    assert_ne!(
        seen[0], seen[1],
        "two jobs at once shared a GPU: {answers:?}"
    );

    // Three GPUs on a node that has two: refused at submission, with SLURM's reason.
    let ws = workspace(&text.replace("gpus: 1", "gpus: 3"));
    let r = ws
        .cmd(&slurm_args(&[]))
        .env("PIPELINE_SLURM_POLL", "0.2,1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("--gres=gpu:3"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
