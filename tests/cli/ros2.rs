//! ROS 2 bags in and out through the real binary (issue 24): a bag imports into
//! `import_demonstrations` and gives exactly the pairs written; `inspect` summarises the
//! project's recordings and any bag; bad bags (a truncated chunk, a wrong CDR length) fail
//! the stage (`run` exits 1, `inspect` 2) naming the file, topic and message, with nothing
//! written; `export --ros2` writes a bag.
//! The ignored tests (they need Python's `mcap` and `mcap-ros2-support`; `.ci/run` installs
//! them) write bags with the reference writer through `examples/ros2/make_bag.py` in zstd,
//! lz4 and without compression, run `examples/ros2/pipeline.yaml` to Table I and the
//! end-to-end imitation, and decode the export with `mcap_ros2`'s decoder.

use crate::common::*;
use archive::ros2::{Ros2McapWriter, Value};
use std::path::PathBuf;
use testsupport::prerequisite::python3_with;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The committed recording of the simulated demonstrator: its (state, action) per step.
fn demonstrated() -> Vec<(String, String)> {
    let bytes = std::fs::read(repo().join("results/demonstrations/demonstrations.mcap")).unwrap();
    archive::read_demonstrations(&bytes)
        .unwrap()
        .steps
        .into_iter()
        .map(|s| (s.state, s.action))
        .collect()
}

/// A workspace importing `bag` (its files, relative; `data/` exists) with the state and
/// action mapping.
fn importing(bag: &[&str]) -> Ws {
    let task = repo().join("datasets/recycling/task.yaml");
    let yaml = format!(
        "version: 1\nseed: 1\nallow_paths: [{dir}]\nstages:\n  imported:\n    uses: import_demonstrations\n    inputs:\n      bag: [{files}]\n      task: {task}\n    params:\n      ros2:\n        state: {{topic: /demo/state}}\n        action: {{topic: /demo/action}}\n",
        dir = task.parent().unwrap().display(),
        files = bag.join(", "),
        task = task.display(),
    );
    let ws = Ws::new(&pipeline(), &yaml);
    std::fs::create_dir_all(ws.file("data")).unwrap();
    ws
}

fn pairs(ws: &Ws) -> Vec<(String, String)> {
    let v = ws.ok(&["show", "imported.pairs"]).json();
    v["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["state"].as_str().unwrap().to_string(),
                p["action"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// A bag written by our own writer: state and action topics, `bad` CDR for message 1 of
/// the action topic when given.
fn own_bag(steps: &[(String, String)], bad: Option<&[u8]>) -> Vec<u8> {
    let mut w = Ros2McapWriter::new().unwrap();
    let mut st = w
        .add_topic("/demo/state", "std_msgs/msg/String", "string data")
        .unwrap();
    let mut ac = w
        .add_topic("/demo/action", "std_msgs/msg/String", "string data")
        .unwrap();
    let s = |x: &str| Value::Message(vec![("data".into(), Value::String(x.into()))]);
    for (i, (state, action)) in steps.iter().enumerate() {
        let t = i as u64 * 1_000_000_000;
        w.write(&mut st, t, &s(state)).unwrap();
        match bad {
            Some(cdr) if i == 1 => w.write_cdr(&mut ac, t, cdr).unwrap(),
            _ => w.write(&mut ac, t, &s(action)).unwrap(),
        }
    }
    w.finish().unwrap()
}

#[test]
fn a_bag_imports_to_the_pairs_written_and_bad_bags_fail_naming_the_message() {
    let steps = demonstrated();
    let ws = importing(&["data/demo.mcap"]);
    std::fs::write(ws.file("data/demo.mcap"), own_bag(&steps, None)).unwrap();
    ws.ok(&["run"]);
    assert_eq!(pairs(&ws), steps);

    // A string whose CDR length runs past the message: the topic and message are named.
    let ws = importing(&["data/demo.mcap"]);
    let cdr = [0u8, 1, 0, 0, 200, 0, 0, 0, b'T', b'c', b'L', 0];
    std::fs::write(ws.file("data/demo.mcap"), own_bag(&steps, Some(&cdr))).unwrap();
    // `run` exits 1 for a failed stage (the pipeline's code), `inspect` 2 for a bad file.
    let r = ws.expect(&["run"], 1);
    assert!(
        r.stderr.contains("message 1 on '/demo/action'") && r.stderr.contains("demo.mcap"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["inspect", "--detail", "data/demo.mcap"], 2);
    assert!(r.stderr.contains("on '/demo/action'"), "{}", r.stderr);
    assert!(
        !ws.file("results").exists(),
        "a failed import wrote results/"
    );

    // Cut inside its chunk.
    let ws = importing(&["data/demo.mcap"]);
    let whole = own_bag(&steps, None);
    std::fs::write(ws.file("data/demo.mcap"), &whole[..whole.len() / 2]).unwrap();
    let r = ws.expect(&["run"], 1);
    assert!(
        r.stderr.contains("demo.mcap") && r.stderr.contains("Chunk record"),
        "{}",
        r.stderr
    );
    assert!(
        !ws.file("results").exists(),
        "a failed import wrote results/"
    );
}

#[test]
fn inspect_summarises_recordings_and_export_writes_a_bag() {
    let ws = Ws::new(&pipeline(), "version: 1\nstages: {}\n");
    let demo = repo().join("results/demonstrations/demonstrations.mcap");
    let demo = demo.to_str().unwrap();
    let v = ws.ok(&["--json", "inspect", demo]).json();
    assert_eq!(v["kind"], "demonstrations");
    let state = v["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == "/demo/state")
        .unwrap();
    assert_eq!(state["messages"], 21);

    ws.ok(&["export", "--ros2", "out.mcap", demo]);
    let v = ws.ok(&["--json", "inspect", "--detail", "out.mcap"]).json();
    assert_eq!(
        (v["kind"].as_str(), v["profile"].as_str()),
        (Some("ros2"), Some("ros2"))
    );
    let exported: Vec<(String, String)> = {
        let detail = v["detail"].as_array().unwrap();
        let on = |topic: &str| -> Vec<String> {
            detail
                .iter()
                .filter(|m| m["topic"] == topic)
                .map(|m| m["value"]["data"].as_str().unwrap().to_string())
                .collect()
        };
        on("/demonstrations/state")
            .into_iter()
            .zip(on("/demonstrations/action"))
            .collect()
    };
    assert_eq!(exported, demonstrated());
    // The 21 steps span 20 s.
    assert_eq!(v["log_times"], serde_json::json!([0, 20_000_000_000u64]));
    // The output exists: refused, nothing changed.
    let before = std::fs::read(ws.file("out.mcap")).unwrap();
    let r = ws.expect(&["export", "--ros2", "out.mcap", demo], 2);
    assert!(r.stderr.contains("--force"), "{}", r.stderr);
    assert_eq!(std::fs::read(ws.file("out.mcap")).unwrap(), before);
}

#[test]
#[ignore = "needs python3 with mcap and mcap-ros2-support (pip); run with --ignored"]
fn reference_writer_bags_import_in_every_compression() {
    let Some(py) = python3_with(&["mcap.writer", "mcap_ros2.writer"]) else {
        return;
    };
    for compression in ["zstd", "lz4", "none"] {
        let ws = importing(&["bag/metadata.yaml", "bag/bag_0.mcap"]);
        let script = repo().join("examples/ros2/make_bag.py");
        let out = std::process::Command::new(py)
            .arg(&script)
            .args(["--compression", compression])
            .arg(ws.file("bag"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v = ws.ok(&["--json", "inspect", "bag"]).json();
        let want = if compression == "none" {
            ""
        } else {
            compression
        };
        assert_eq!(v["compression"], serde_json::json!([want]), "{compression}");
        ws.ok(&["run"]);
        assert_eq!(pairs(&ws), demonstrated(), "{compression}");
    }
}

#[test]
#[ignore = "needs python3 with mcap and mcap-ros2-support (pip); run with --ignored"]
fn the_example_runs_from_the_bag_to_table_i_and_the_export_decodes_in_python() {
    let Some(py) = python3_with(&["mcap.reader", "mcap_ros2.decoder"]) else {
        return;
    };
    // The example in a copy of the repository's layout.
    let dir = tempfile::tempdir().unwrap();
    for rel in [
        "examples/ros2/pipeline.yaml",
        "examples/ros2/bag/metadata.yaml",
        "examples/ros2/bag/bag_0.mcap",
        "datasets/world.yaml",
        "datasets/recycling/task.yaml",
        "datasets/recycling/demos.yaml",
        "datasets/paper/results.yaml",
    ] {
        let to = dir.path().join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(repo().join(rel), &to).unwrap();
    }
    let bin = pipeline();
    bin.expect(dir.path(), &["run", "-f", "examples/ros2/pipeline.yaml"], 0);
    let m = bin
        .expect(
            dir.path(),
            &["--json", "metrics", "-f", "examples/ros2/pipeline.yaml"],
            0,
        )
        .json();
    let f = &m["flat"];
    assert_eq!(f["imported.pairs"], 21.0, "{m}");
    assert_eq!(f["table1.exp1_seeds_passing"], 20.0, "{m}");
    assert_eq!(f["imitate.seeds_all_correct"], 20.0, "{m}");

    // mcap_ros2's decoder reads the export to the recorded values.
    let out = dir.path().join("out.mcap");
    let demo = repo().join("results/demonstrations/demonstrations.mcap");
    bin.expect(
        dir.path(),
        &[
            "export",
            "--ros2",
            out.to_str().unwrap(),
            demo.to_str().unwrap(),
        ],
        0,
    );
    let script = "import sys, json\nfrom mcap.reader import make_reader\nfrom mcap_ros2.decoder import DecoderFactory\nr = make_reader(open(sys.argv[1], 'rb'), decoder_factories=[DecoderFactory()])\nout = {}\nfor _, c, m, d in r.iter_decoded_messages(log_time_order=True):\n    v = d.data if hasattr(d, 'data') else [d.action, list(d.actions), list(d.probabilities)]\n    out.setdefault(c.topic, []).append(v)\nprint(json.dumps(out))\n";
    let o = std::process::Command::new(py)
        .args(["-c", script])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let d = archive::read_demonstrations(&std::fs::read(&demo).unwrap()).unwrap();
    for (i, s) in d.steps.iter().enumerate() {
        assert_eq!(v["/demonstrations/state"][i], s.state.as_str());
        assert_eq!(v["/demonstrations/action"][i], s.action.as_str());
        let r = s.recognition.as_ref().unwrap();
        assert_eq!(v["/demonstrations/recognition"][i][0], r.action.as_str());
        for (k, (a, p)) in r.posterior.iter().enumerate() {
            assert_eq!(v["/demonstrations/recognition"][i][1][k], a.as_str());
            assert_eq!(v["/demonstrations/recognition"][i][2][k].as_f64(), Some(*p));
        }
    }
}
