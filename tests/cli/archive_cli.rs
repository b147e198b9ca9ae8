//! `pipeline archive`, `pipeline inspect` and `pipeline run --from-archive` end to end, with
//! the real binary in temp workspaces and the engine's built-in test kinds: what an archive
//! holds (checked against the run's own report, the store and the files), byte determinism,
//! restoring and verifying elsewhere, damaged archives, hash-only archives, nondeterminism,
//! refusals, and the Python `mcap` reader.

use crate::common::{BASIC, Run, Ws, basic, pipeline, workspace};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use testsupport::blake3_hex;
use testsupport::prerequisite::{answers, python3_with, require};

/// The run report's artifacts: (instance label, output) -> digest.
fn run_artifacts(report: &Value) -> BTreeMap<(String, String), String> {
    let mut out = BTreeMap::new();
    for i in report["instances"].as_array().unwrap() {
        for (name, o) in i["outputs"].as_object().unwrap() {
            out.insert(
                (i["instance"].as_str().unwrap().to_string(), name.clone()),
                o["digest"].as_str().unwrap().to_string(),
            );
        }
    }
    out
}

/// The instance label of an archived artifact or metric (`stage` or `stage[point]`).
fn label(v: &Value) -> String {
    match v["instance"].as_str() {
        Some(i) => format!("{}[{i}]", v["stage"].as_str().unwrap()),
        None => v["stage"].as_str().unwrap().to_string(),
    }
}

#[test]
fn an_archive_holds_every_stage_artifact_input_and_override_of_the_run() {
    let ws = basic();
    let report = ws
        .ok(&["run", "--json", "-j", "2", "--set", "seed=11"])
        .json();
    let expected = run_artifacts(&report);
    // 12 instances, each with its output and its metrics.
    assert_eq!(expected.len(), 24);
    let r = ws.ok(&["archive", "--set", "seed=11"]);
    assert!(r.stderr.contains("wrote "), "{}", r.stderr);
    let mcap = "experiments/seed=11/pipeline.mcap";
    assert!(
        ws.file(mcap).is_file(),
        "default output: beside the experiment's lock"
    );

    let v = ws.ok(&["inspect", mcap, "--json"]).json();
    // Stages in plan order, as the run report lists its instances.
    let mut plan_stages: Vec<String> = Vec::new();
    for i in report["instances"].as_array().unwrap() {
        let s = i["stage"].as_str().unwrap().to_string();
        if !plan_stages.contains(&s) {
            plan_stages.push(s);
        }
    }
    let stages: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(stages, plan_stages);
    let sweep = &v["stages"][stages.iter().position(|s| *s == "sweep").unwrap()];
    assert_eq!(sweep["instances"], 8);
    assert_eq!(sweep["finished"], 8);
    // A fresh run: every instance planned, started and finished.
    assert_eq!(v["events"], 3 * 12);

    // Every artifact, with the run's digest, verified; the digest is the stored object's.
    let artifacts = v["artifacts"].as_array().unwrap();
    assert_eq!(artifacts.len(), expected.len());
    for a in artifacts {
        let key = (label(a), a["output"].as_str().unwrap().to_string());
        let digest = a["blake3"].as_str().unwrap();
        assert_eq!(
            expected.get(&key).map(String::as_str),
            Some(digest),
            "{key:?}"
        );
        assert_eq!(a["check"]["status"], "verified", "{key:?}");
        let object = ws.file(&format!(
            "artifacts/objects/{}/{}",
            &digest[..2],
            &digest[2..]
        ));
        assert_eq!(blake3_hex(&std::fs::read(&object).unwrap()), digest);
    }
    // The run files and the input file are the workspace's bytes.
    let files: BTreeMap<&str, &str> = v["run_files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f["name"].as_str().unwrap(), f["blake3"].as_str().unwrap()))
        .collect();
    assert_eq!(
        files["run/pipeline.yaml"],
        blake3_hex(ws.read("pipeline.yaml").as_bytes())
    );
    assert_eq!(
        files["run/pipeline.lock"],
        blake3_hex(ws.read("experiments/seed=11/pipeline.lock").as_bytes())
    );
    let inputs = v["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), 1);
    assert_eq!(inputs[0]["path"], "data/offset.json");
    assert_eq!(
        inputs[0]["blake3"],
        blake3_hex(ws.read("data/offset.json").as_bytes())
    );
    assert_eq!(inputs[0]["check"]["status"], "verified");
    assert_eq!(v["overrides"], serde_json::json!([["seed", "11"]]));

    // The environment.
    let env = &v["environment"];
    assert_eq!(env["os"], std::env::consts::OS);
    assert_eq!(env["arch"], std::env::consts::ARCH);
    assert_eq!(
        env["tool_version"],
        format!("pipeline {}", env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(env["git_commit"], "none", "a temp dir is no repository");
    assert_eq!(env["jobs"], "2");
    assert!(env["threads"].as_str().unwrap().parse::<usize>().unwrap() >= 1);

    // Metrics: what each instance reported in the run.
    let mut want_metrics = Vec::new();
    for i in report["instances"].as_array().unwrap() {
        for (name, value) in i["metrics"].as_object().unwrap() {
            want_metrics.push((
                i["instance"].as_str().unwrap().to_string(),
                name.clone(),
                value.as_f64(),
            ));
        }
    }
    let got_metrics: Vec<_> = v["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                label(m),
                m["name"].as_str().unwrap().to_string(),
                m["value"].as_f64(),
            )
        })
        .collect();
    assert_eq!(got_metrics, want_metrics);

    let text = ws.ok(&["inspect", "--full", mcap]).stdout;
    for needle in [
        "stages (5; 36 events):",
        "sweep: 8 instance(s), 8 finished",
        "--set seed=11",
        "inputs (1):",
        "data/offset.json",
        "all attachments match their recorded hashes",
    ] {
        assert!(text.contains(needle), "{needle:?} missing in:\n{text}");
    }
}

#[test]
fn the_git_commit_of_the_workspace_is_recorded() {
    if require(answers(Command::new("git").arg("--version"))).is_none() {
        return;
    }
    let ws = basic();
    let git = |args: &[&str]| {
        let o = Command::new("git")
            .current_dir(ws.path())
            .args(["-c", "user.name=t", "-c", "user.email=t@example.org"])
            .args(args)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "git {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    };
    git(&["init", "-q"]);
    git(&["add", "pipeline.yaml", "data/offset.json"]);
    git(&["commit", "-q", "-m", "pipeline"]);
    let head = git(&["rev-parse", "HEAD"]);
    ws.ok(&["run", "-q"]);
    ws.ok(&["archive", "-q"]);
    let v = ws.ok(&["inspect", "pipeline.mcap", "--json"]).json();
    assert_eq!(v["environment"]["git_commit"], head.as_str());
    assert_eq!(v["environment"]["git_dirty"], "no");
}

/// BASIC plus two sleeps that finish in the opposite order of their start under -j2.
fn scheduled() -> Ws {
    let ws = workspace(&format!(
        "{BASIC}  slow:\n    uses: sleep\n    params: {{ms: 300, tag: slow}}\n  quick:\n    uses: sleep\n    params: {{ms: 1, tag: quick}}\n"
    ));
    ws.write("data/offset.json", "[1, 2, 3]\n");
    ws
}

/// The archive with the fields that may differ between workspaces blanked out: the
/// environment, the durations and the run's start (the time base of the Foxglove timeline).
fn without_environment_and_durations(bytes: &[u8]) -> Vec<u8> {
    let mut a = archive::read_run_archive(bytes).unwrap();
    a.environment.clear();
    a.started_unix_ms = 0;
    for e in &mut a.events {
        e.duration_ms = None;
    }
    archive::write_run_archive(&a).unwrap()
}

#[test]
fn identical_runs_give_identical_archive_bytes() {
    let a = scheduled();
    a.ok(&["run", "-q", "-j", "1"]);
    a.ok(&["archive", "-q", "-o", "one.mcap"]);
    a.ok(&["archive", "-q", "-o", "two.mcap"]);
    let one = std::fs::read(a.file("one.mcap")).unwrap();
    assert_eq!(
        one,
        std::fs::read(a.file("two.mcap")).unwrap(),
        "same run, same bytes"
    );

    // Another workspace, another thread count: events happen in another order, durations
    // and the `jobs` entry differ, and nothing else.
    let b = scheduled();
    b.ok(&["run", "-q", "-j", "2"]);
    b.ok(&["archive", "-q", "-o", "b.mcap"]);
    let other = std::fs::read(b.file("b.mcap")).unwrap();
    assert_ne!(one, other, "the environment records the thread count");
    assert_eq!(
        without_environment_and_durations(&one),
        without_environment_and_durations(&other)
    );
    let (ea, eb) = (
        archive::read_run_archive(&one).unwrap().environment,
        archive::read_run_archive(&other).unwrap().environment,
    );
    let differing: Vec<&String> = ea.keys().filter(|k| ea[*k] != eb[*k]).collect();
    assert_eq!(differing, ["jobs"]);
    // ...although the runs themselves saw their events in different orders (`quick` ran
    // while `slow` slept under -j2), which the archive's canonical order hides.
    let raw = |ws: &Ws| -> Vec<(String, String)> {
        let record: Value =
            serde_json::from_str(&ws.read("artifacts/last-run/pipeline.json")).unwrap();
        record["events"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| {
                (
                    e["instance"].as_str().unwrap().to_string(),
                    e["kind"].as_str().unwrap().to_string(),
                )
            })
            .collect()
    };
    assert_ne!(raw(&a), raw(&b));
}

#[test]
fn an_archive_restores_and_verifies_in_another_directory() {
    // The input lives outside the workspace, named through an override.
    let root = tempfile::tempdir().unwrap();
    let ws_dir = root.path().join("ws");
    std::fs::create_dir_all(&ws_dir).unwrap();
    std::fs::create_dir_all(root.path().join("outside")).unwrap();
    std::fs::write(ws_dir.join("pipeline.yaml"), BASIC).unwrap();
    std::fs::write(root.path().join("outside/offset.json"), "[1, 2, 3]\n").unwrap();
    let bin = pipeline();
    let pipeline = |dir: &Path, args: &[&str]| {
        let r = bin.run(dir, args);
        (r.code, r.stdout, r.stderr)
    };
    let set = "params.offset_file=../outside/offset.json";
    let (code, _, err) = pipeline(&ws_dir, &["run", "-q", "--set", set, "--allow-outside"]);
    assert_eq!(code, 0, "{err}");
    let out = root.path().join("out/run.mcap");
    let (code, _, err) = pipeline(
        &ws_dir,
        &[
            "archive",
            "-q",
            "--set",
            set,
            "-o",
            out.to_str().unwrap(),
            "--allow-outside",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let exp_lock = "experiments/offset_file=.._outside_offset.json/pipeline.lock";
    let lock = std::fs::read_to_string(ws_dir.join(exp_lock)).unwrap();

    // Elsewhere, with the original workspace and its input gone.
    let other = tempfile::tempdir().unwrap();
    std::fs::copy(&out, other.path().join("run.mcap")).unwrap();
    std::fs::remove_dir_all(root.path()).unwrap();
    let (code, stdout, err) = pipeline(other.path(), &["inspect", "--full", "run.mcap"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("../outside/offset.json"), "{stdout}");
    assert!(stdout.contains(&format!("--set {set}")), "{stdout}");

    let (code, _, err) = pipeline(
        other.path(),
        &[
            "run",
            "--from-archive",
            "run.mcap",
            "--keep",
            "kept",
            "-j",
            "2",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("all 24 archived artifacts reproduced bit for bit"),
        "{err}"
    );
    let kept = other.path().join("kept");
    assert_eq!(
        std::fs::read_to_string(kept.join("up/outside/offset.json")).unwrap(),
        "[1, 2, 3]\n"
    );
    assert_eq!(
        std::fs::read_to_string(kept.join("up/workspace/pipeline.yaml")).unwrap(),
        BASIC
    );
    assert_eq!(
        std::fs::read_to_string(kept.join("up/workspace").join(exp_lock)).unwrap(),
        lock,
        "the re-run's lock is the original's (an experiment's, as the run was)"
    );
    // The kept workspace is an ordinary one (used with the archived overrides).
    assert!(err.contains(&format!("used --set {set}")), "{err}");
    // Its input lies outside it, as the original's did: the same consent is needed.
    let (code, _, err) = pipeline(
        &kept.join("up/workspace"),
        &["verify", "--set", set, "--allow-outside"],
    );
    assert_eq!(code, 0, "{err}");

    // Without --keep: a temporary directory, removed afterwards; nothing else is written.
    let tmp = tempfile::tempdir().unwrap();
    Run::of(
        bin.command(other.path(), &["run", "--from-archive", "run.mcap", "-q"])
            .env("TMPDIR", tmp.path()),
    )
    .expect_code(0, "run --from-archive with TMPDIR");
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);
    let mut names: Vec<String> = std::fs::read_dir(other.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["kept", "run.mcap"]);
}

/// CRC-32 (IEEE, as MCAP uses it), bit by bit: the test's own, independent of the crate's.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Flips one byte of the named attachment's data and, when `fix_crcs`, recomputes the
/// attachment's CRC and the data section's, so only the recorded hash can notice.
fn tamper(bytes: &[u8], attachment: &str, fix_crcs: bool) -> Vec<u8> {
    let s = archive::scan::scan(bytes).unwrap();
    let a = s
        .attachments
        .iter()
        .find(|a| a.name == attachment)
        .unwrap_or_else(|| panic!("no attachment {attachment}"));
    let data_at = a.data_offset as usize;
    let (offset, len) = (a.offset as usize, a.length as usize);
    let data_end = s.summary.start as usize - 13; // the DataEnd record
    let mut b = bytes.to_vec();
    b[data_at] ^= 0x04;
    if fix_crcs {
        let crc = crc32(&b[offset + 9..offset + len - 4]);
        b[offset + len - 4..offset + len].copy_from_slice(&crc.to_le_bytes());
        let crc = crc32(&b[..data_end]);
        b[data_end + 9..data_end + 13].copy_from_slice(&crc.to_le_bytes());
    }
    b
}

#[test]
fn damaged_archives_are_reported_with_the_right_exit_code() {
    let ws = basic();
    ws.ok(&["run", "-q"]);
    ws.ok(&["archive", "-q", "-o", "good.mcap"]);
    let good = std::fs::read(ws.file("good.mcap")).unwrap();

    // A replaced artifact: inspect names it and exits 1; the re-run refuses the archive.
    let name = "artifacts/base/vector/vector.json";
    std::fs::write(ws.file("bad.mcap"), tamper(&good, name, true)).unwrap();
    let r = ws.expect(&["inspect", "bad.mcap"], 1);
    assert!(r.stdout.contains("MISMATCH"), "{}", r.stdout);
    assert!(
        r.stderr
            .contains("1 attachment does not match its recorded hash")
            && r.stderr.contains(name),
        "{}",
        r.stderr
    );
    let v = ws.expect(&["inspect", "bad.mcap", "--json"], 1).json();
    let bad: Vec<&Value> = v["artifacts"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["check"]["status"] == "mismatch")
        .collect();
    assert_eq!(bad.len(), 1);
    assert_eq!(bad[0]["stage"], "base");
    let r = ws.expect(&["run", "--from-archive", "bad.mcap"], 1);
    assert!(
        r.stderr.contains(&format!("attachment '{name}'"))
            && r.stderr.contains("does not match its recorded hash"),
        "{}",
        r.stderr
    );

    // A replaced input file is named too.
    std::fs::write(
        ws.file("bad_input.mcap"),
        tamper(&good, "inputs/data/offset.json", true),
    )
    .unwrap();
    let r = ws.expect(&["inspect", "bad_input.mcap"], 1);
    assert!(r.stderr.contains("inputs/data/offset.json"), "{}", r.stderr);

    // Without the CRCs fixed, the file itself is corrupt: exit 2, record and offset named.
    std::fs::write(ws.file("crc.mcap"), tamper(&good, name, false)).unwrap();
    let r = ws.expect(&["inspect", "crc.mcap"], 2);
    assert!(
        r.stderr
            .contains("Attachment record (opcode 0x09) at byte offset")
            && r.stderr.contains("CRC-32"),
        "{}",
        r.stderr
    );

    // Truncated: exit 2 with a clear error, for inspect and for the re-run.
    std::fs::write(ws.file("cut.mcap"), &good[..good.len() / 2]).unwrap();
    for args in [
        &["inspect", "cut.mcap"][..],
        &["run", "--from-archive", "cut.mcap"][..],
    ] {
        let r = ws.expect(args, 2);
        assert!(
            r.stderr.contains("cut.mcap: truncated MCAP file:") && r.stderr.contains("byte offset"),
            "{args:?}: {}",
            r.stderr
        );
    }
    // Not an archive at all.
    let r = ws.expect(&["inspect", "pipeline.yaml"], 2);
    assert!(r.stderr.contains("not an MCAP file"), "{}", r.stderr);
    let r = ws.expect(&["inspect", "missing.mcap"], 2);
    assert!(
        r.stderr.contains("cannot read missing.mcap"),
        "{}",
        r.stderr
    );
}

#[test]
fn hash_only_archives_inspect_and_re_execute() {
    let ws = basic();
    ws.ok(&["run", "-q"]);
    ws.ok(&["archive", "-q", "-o", "full.mcap"]);
    let r = ws.ok(&["archive", "--no-artifacts", "-o", "hashes.mcap"]);
    assert!(r.stderr.contains("hashes only"), "{}", r.stderr);
    let full = ws.ok(&["inspect", "full.mcap", "--json"]).json();
    let hashes = ws.ok(&["inspect", "hashes.mcap", "--json"]).json();
    assert!(hashes["counts"]["file_size"].as_u64() < full["counts"]["file_size"].as_u64());
    let (fa, ha) = (
        full["artifacts"].as_array().unwrap(),
        hashes["artifacts"].as_array().unwrap(),
    );
    assert_eq!(fa.len(), ha.len());
    for (f, h) in fa.iter().zip(ha) {
        assert_eq!(f["blake3"], h["blake3"]);
        assert_eq!(h["check"]["status"], "hash_only");
    }
    // The input file is kept with its bytes all the same.
    assert_eq!(hashes["inputs"][0]["check"]["status"], "verified");
    let text = ws.ok(&["inspect", "--full", "hashes.mcap"]).stdout;
    assert!(text.contains("hash only"), "{text}");

    let other = tempfile::tempdir().unwrap();
    std::fs::copy(ws.file("hashes.mcap"), other.path().join("h.mcap")).unwrap();
    let err = pipeline()
        .expect(other.path(), &["run", "--from-archive", "h.mcap"], 0)
        .stderr;
    assert!(
        err.contains("all 24 archived artifacts reproduced"),
        "{err}"
    );
}

const NONDETERMINISTIC: &str = "version: 1\nseed: 1\nstages:\n  v:\n    uses: random_vector\n    params: {n: 2}\n  jitter:\n    uses: test_nondeterministic\n    matrix: {k: [1, 2]}\n    inputs: {after: v.vector}\n";

#[test]
fn from_archive_names_the_first_differing_item_of_a_nondeterministic_stage() {
    let ws = workspace(NONDETERMINISTIC);
    ws.ok(&["run", "-q"]);
    ws.ok(&["archive", "-q"]);
    let r = ws.expect(&["run", "--from-archive", "pipeline.mcap"], 1);
    let lines: Vec<&str> = r.stderr.lines().collect();
    let first = lines
        .iter()
        .position(|l| l.starts_with("first difference: "))
        .unwrap_or_else(|| panic!("{}", r.stderr));
    assert!(
        lines[first]
            .starts_with("first difference: jitter[k=1].noise (noise.json): archived blake3 "),
        "{}",
        r.stderr
    );
    assert!(
        lines[first + 1].starts_with("difference: jitter[k=2].noise (noise.json)"),
        "{}",
        r.stderr
    );
    assert!(
        !r.stderr.contains("v.vector"),
        "the deterministic stage matches: {}",
        r.stderr
    );
    assert!(
        r.stderr.contains("error: the re-run does not reproduce"),
        "{}",
        r.stderr
    );

    let v = ws
        .expect(&["run", "--from-archive", "pipeline.mcap", "--json"], 1)
        .json();
    assert_eq!(v["ok"], false);
    assert_eq!(v["differences"][0]["difference"], "hash_differs");
    assert_eq!(v["differences"][0]["key"], "jitter[k=1].noise (noise.json)");
    assert_eq!(v["differences"].as_array().unwrap().len(), 2);
}

#[test]
fn archive_refuses_what_it_cannot_record_faithfully() {
    let ws = basic();
    let r = ws.expect(&["archive"], 1);
    assert!(
        r.stderr.contains("run `pipeline run` first"),
        "{}",
        r.stderr
    );
    assert!(
        !ws.file("artifacts").exists(),
        "nothing written without a run"
    );

    // With --set, archive packs that experiment's latest run: one that never ran is refused.
    ws.ok(&["run", "-q", "--set", "seed=11"]);
    let r = ws.expect(&["archive", "--set", "seed=12"], 1);
    assert!(
        r.stderr.contains("seed=12") && r.stderr.contains("run `pipeline run"),
        "{}",
        r.stderr
    );
    ws.ok(&["run", "-q"]);

    // An input edited after the run: the archive would not be the run's.
    ws.write("data/offset.json", "[3, 2, 1]\n");
    let r = ws.expect(&["archive"], 1);
    assert!(
        r.stderr
            .contains("input file `data/offset.json` changed since the last run"),
        "{}",
        r.stderr
    );
    assert!(!ws.file("pipeline.mcap").exists(), "nothing written");

    ws.write("data/offset.json", "[1, 2, 3]\n");
    ws.ok(&["archive", "-q"]);
    for (args, needle) in [
        (
            &["run", "--from-archive", "pipeline.mcap", "--set", "seed=3"][..],
            "--set cannot be combined",
        ),
        (
            &[
                "run",
                "--from-archive",
                "pipeline.mcap",
                "-f",
                "pipeline.yaml",
            ][..],
            "-f cannot be combined",
        ),
        (
            &["run", "--from-archive", "pipeline.mcap", "base"][..],
            "cannot be used with",
        ),
        (&["run", "--keep", "k"][..], "--from-archive"),
    ] {
        let r = ws.expect(args, 2);
        assert!(r.stderr.contains(needle), "{args:?}: {}", r.stderr);
    }
    std::fs::create_dir_all(ws.file("full")).unwrap();
    ws.write("full/x", "");
    let r = ws.expect(
        &["run", "--from-archive", "pipeline.mcap", "--keep", "full"],
        2,
    );
    assert!(r.stderr.contains("not empty"), "{}", r.stderr);
}

#[test]
fn a_failed_run_is_archived_and_its_re_run_reports_the_failure() {
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  v:\n    uses: random_vector\n    params: {n: 2}\n  broken:\n    uses: fail\n    params: {message: deliberately broken}\n    inputs: {after: v.vector}\n  after:\n    uses: combine\n    params: {op: concat}\n    inputs: {parts: broken.never}\n",
    );
    ws.expect(&["run", "-q"], 1);
    let r = ws.ok(&["archive"]);
    assert!(
        r.stderr.contains("the archived run did not complete"),
        "{}",
        r.stderr
    );
    let text = ws.ok(&["inspect", "--full", "pipeline.mcap"]).stdout;
    assert!(
        text.contains("broken: 1 instance(s), 0 finished, 0 cached, 1 failed"),
        "{text}"
    );
    assert!(text.contains("failed: deliberately broken"), "{text}");
    assert!(
        text.contains("after: 1 instance(s), 0 finished, 0 cached, 0 failed, 1 skipped"),
        "{text}"
    );
    let r = ws.expect(&["run", "--from-archive", "pipeline.mcap"], 1);
    assert!(
        r.stderr
            .contains("error: re-run: stage broken failed: deliberately broken"),
        "{}",
        r.stderr
    );
}

const PY_READ: &str = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    r = make_reader(f, validate_crcs=True)
    topics = {}
    for schema, channel, message in r.iter_messages():
        assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
        json.loads(message.data)
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
    atts = {a.name: len(a.data) for a in r.iter_attachments()}
    meta = {m.name: m.metadata for m in r.iter_metadata()}
    st = r.get_summary().statistics
    library = r.get_header().library
print(json.dumps({"library": library, "topics": topics, "attachments": atts,
                  "metadata": meta, "messages": st.message_count}))
"#;

#[test]
#[ignore = "needs python3 with the mcap package (pip); run with --ignored"]
fn the_python_mcap_reader_opens_an_archive_made_by_the_cli() {
    let Some(py) = python3_with(&["mcap.reader"]) else {
        return;
    };
    let ws = basic();
    ws.ok(&["run", "-q", "--set", "seed=11"]);
    ws.ok(&["archive", "-q", "--set", "seed=11"]);
    let o = Command::new(py)
        .args(["-c", PY_READ])
        .arg(ws.file("experiments/seed=11/pipeline.mcap"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["library"], "pipeline-archive/1");
    assert_eq!(v["topics"]["/run/events"], 36);
    assert_eq!(v["topics"]["/run/artifacts"], 24);
    // Every event is also a `foxglove.Log` line on /run/log, for Foxglove's Log panel.
    assert_eq!(v["topics"]["/run/log"], 36);
    assert_eq!(
        v["messages"],
        36 + 36 + 24 + v["topics"]["/run/metrics"].as_u64().unwrap()
    );
    assert_eq!(
        v["attachments"]["inputs/data/offset.json"],
        ws.read("data/offset.json").len()
    );
    assert_eq!(
        v["attachments"]["run/pipeline.yaml"],
        ws.read("pipeline.yaml").len()
    );
    assert_eq!(v["attachments"].as_object().unwrap().len(), 2 + 24 + 1);
    assert_eq!(v["metadata"]["pipeline.overrides"]["000000.key"], "seed");
    assert_eq!(
        v["metadata"]["pipeline.format"]["format"],
        "pipeline-run-archive"
    );
    assert_eq!(
        v["metadata"]["pipeline.environment"]["os"],
        std::env::consts::OS
    );
}

#[test]
fn a_run_of_some_targets_is_re_run_with_the_same_targets() {
    let ws = basic();
    let report = ws.ok(&["run", "count", "--json"]).json();
    assert_eq!(
        run_artifacts(&report).len(),
        4,
        "base and count, and their metrics"
    );
    ws.ok(&["archive", "-q"]);
    let v = ws.ok(&["inspect", "pipeline.mcap", "--json"]).json();
    let stages: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(stages, ["base", "count"]);
    let r = ws.ok(&["run", "--from-archive", "pipeline.mcap", "--json"]);
    let v = r.json();
    assert_eq!(v["ok"], true);
    assert_eq!(v["instances"], 2, "only the archived run's stages re-run");
    assert_eq!(v["artifacts_compared"], 4);
    assert_eq!(v["lock_matches"], true);
}

#[test]
fn absolute_input_paths_are_restored_below_absolute_and_read_from_there() {
    let data = tempfile::tempdir().unwrap();
    let offset = data.path().join("offset.json");
    std::fs::write(&offset, "[4, 5, 6]\n").unwrap();
    let ws = basic();
    let set = format!("params.offset_file={}", offset.display());
    ws.ok(&[
        "run",
        "-q",
        "--exp",
        "abs",
        "--set",
        &set,
        "--allow-outside",
    ]);
    ws.ok(&[
        "archive",
        "-q",
        "--exp",
        "abs",
        "-o",
        "pipeline.mcap",
        "--allow-outside",
    ]);
    let v = ws.ok(&["inspect", "pipeline.mcap", "--json"]).json();
    assert_eq!(v["inputs"][0]["path"], offset.display().to_string());
    drop(data); // the original is gone: only the restored copy can be read

    let other = tempfile::tempdir().unwrap();
    let archive = ws.file("pipeline.mcap");
    let args = [
        "run",
        "--from-archive",
        archive.to_str().unwrap(),
        "--keep",
        "kept",
    ];
    let err = pipeline().expect(other.path(), &args, 0).stderr;
    assert!(err.contains("names absolute input paths"), "{err}");
    let restored = other
        .path()
        .join("kept/absolute")
        .join(offset.strip_prefix("/").unwrap());
    assert_eq!(std::fs::read_to_string(restored).unwrap(), "[4, 5, 6]\n");
    assert!(!offset.exists());
}
