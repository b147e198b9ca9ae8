//! Python interop: the reference Python `mcap` reader opens our run archives and
//! demonstrations files, validates every CRC, and sees the channels, messages, attachments,
//! metadata and summary we wrote. `#[ignore]`d, as they need Python's `mcap` and `jsonschema`
//! packages: `cargo test --release -p archive --test archive python_interop:: -- --ignored`
//! runs them (without them they fail under `CI=true`, saying what to install, and are
//! reported and skipped elsewhere); `.ci/run` pip-installs both and runs them.

use std::process::Command;

use crate::common::*;
use archive::{write_demonstrations, write_run_archive};
use testsupport::prerequisite::python3_with;

/// Reads the file with the seeking reader (summary-driven) and the stream reader (every
/// record, CRCs validated), and prints a JSON summary of what Python saw.
const PY: &str = r#"
import json, sys
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
path = sys.argv[1]
with open(path, "rb") as f:
    r = make_reader(f, validate_crcs=True)
    header = r.get_header()
    msgs = []
    for schema, channel, message in r.iter_messages(log_time_order=False):
        assert schema.encoding == "jsonschema", schema.encoding
        assert channel.message_encoding == "json", channel.message_encoding
        json.loads(schema.data)
        msgs.append({"topic": channel.topic, "schema": schema.name, "log_time": message.log_time,
                     "sequence": message.sequence, "data": json.loads(message.data)})
    atts = [{"name": a.name, "media_type": a.media_type, "size": len(a.data)} for a in r.iter_attachments()]
    meta = {m.name: m.metadata for m in r.iter_metadata()}
    st = r.get_summary().statistics
with open(path, "rb") as f:
    kinds = {}
    for rec in StreamReader(f, validate_crcs=True).records:
        kinds[type(rec).__name__] = kinds.get(type(rec).__name__, 0) + 1
print(json.dumps({"library": header.library, "profile": header.profile, "messages": msgs,
                  "attachments": atts, "metadata": meta, "records": kinds,
                  "stats": {"messages": st.message_count, "attachments": st.attachment_count,
                            "metadata": st.metadata_count, "chunks": st.chunk_count,
                            "channels": st.channel_count}}))
"#;

/// Runs the Python `script` on `bytes` written to a file; returns its stdout, failing the
/// test with its stderr when it fails.
fn python_on(python: &str, script: &str, bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("file.mcap");
    std::fs::write(&path, bytes).unwrap();
    let out = Command::new(python)
        .args(["-c", script])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn python_read(python: &str, bytes: &[u8]) -> serde_json::Value {
    serde_json::from_str(&python_on(python, PY, bytes)).unwrap()
}

#[test]
#[ignore = "needs python3 with the mcap and jsonschema packages (pip); run with --ignored"]
fn python_mcap_reads_a_run_archive() {
    let Some(py) = python3_with(&["mcap.reader"]) else {
        return;
    };
    let a = sample_archive();
    let v = python_read(py, &write_run_archive(&a).unwrap());
    assert_eq!(v["library"], archive::LIBRARY);
    let msgs = v["messages"].as_array().unwrap();
    let events: Vec<_> = msgs
        .iter()
        .filter(|m| m["topic"] == "/run/events")
        .collect();
    assert_eq!(events.len(), a.events.len());
    let times = archive::event_times(a.started_unix_ms * 1_000_000, &a.events);
    for ((m, e), t) in events.iter().zip(&a.events).zip(&times) {
        assert_eq!(m["log_time"].as_u64(), Some(*t));
        assert_eq!(m["data"]["stage"], e.stage.as_str());
        assert_eq!(m["schema"], "pipeline.RunEvent");
    }
    // The same events as Foxglove log lines, at the same times, the failure as an error.
    let log: Vec<_> = msgs.iter().filter(|m| m["topic"] == "/run/log").collect();
    assert_eq!(log.len(), a.events.len());
    for ((m, e), t) in log.iter().zip(&a.events).zip(&times) {
        assert_eq!(m["log_time"].as_u64(), Some(*t));
        assert_eq!(m["schema"], "foxglove.Log");
        use archive::EventKind::*;
        // foxglove.LogLevel: DEBUG 1, INFO 2, WARNING 3, ERROR 4.
        let level = match e.kind {
            Planned | Started => 1,
            Cached | Finished => 2,
            Skipped => 3,
            Failed => 4,
        };
        assert_eq!(m["data"]["level"].as_u64(), Some(level), "{e:?}");
        assert_eq!(
            m["data"]["timestamp"]["sec"].as_u64(),
            Some(t / 1_000_000_000)
        );
    }
    let metrics: Vec<_> = msgs
        .iter()
        .filter(|m| m["topic"] == "/run/metrics")
        .collect();
    assert_eq!(metrics[0]["data"]["value"].as_f64(), Some(-1322.1));
    assert_eq!(metrics[2]["data"]["value"], "NaN");
    let manifest: Vec<_> = msgs
        .iter()
        .filter(|m| m["topic"] == "/run/artifacts")
        .collect();
    assert_eq!(manifest.len(), 4);
    assert_eq!(manifest[3]["data"]["attachment"], serde_json::Value::Null);
    assert_eq!(
        manifest[0]["data"]["blake3"],
        a.artifacts[0].blake3.as_str()
    );
    let atts = v["attachments"].as_array().unwrap();
    assert_eq!(atts.len(), 7);
    assert_eq!(atts[0]["name"], "run/pipeline.yaml");
    assert_eq!(atts[2]["media_type"], "application/json");
    assert_eq!(atts[3]["media_type"], "image/svg+xml");
    assert_eq!(atts[5]["name"], "inputs/datasets/world.yaml");
    assert_eq!(atts[5]["media_type"], "application/yaml");
    assert_eq!(atts[6]["media_type"], "text/tab-separated-values");
    assert_eq!(v["metadata"]["pipeline.environment"]["os"], "linux");
    assert_eq!(v["metadata"]["pipeline.overrides"]["000002.value"], "2");
    assert_eq!(
        v["metadata"]["pipeline.format"]["format"],
        "pipeline-run-archive"
    );
    let messages = 2 * a.events.len() + a.metrics.len() + a.artifacts.len();
    assert_eq!(v["stats"]["messages"].as_u64(), Some(messages as u64));
    assert_eq!(v["stats"]["attachments"].as_u64(), Some(7));
    assert_eq!(v["stats"]["metadata"].as_u64(), Some(5));
    for kind in [
        "Header",
        "Schema",
        "Channel",
        "Message",
        "MessageIndex",
        "Attachment",
        "Metadata",
        "DataEnd",
        "Statistics",
        "ChunkIndex",
        "AttachmentIndex",
        "MetadataIndex",
        "SummaryOffset",
        "Footer",
    ] {
        assert!(
            v["records"][kind].as_u64().unwrap_or(0) > 0,
            "no {kind} record: {}",
            v["records"]
        );
    }
}

#[test]
#[ignore = "needs python3 with the mcap and jsonschema packages (pip); run with --ignored"]
fn python_mcap_reads_a_demonstrations_file() {
    let Some(py) = python3_with(&["mcap.reader"]) else {
        return;
    };
    let d = sample_demonstrations();
    let v = python_read(py, &write_demonstrations(&d).unwrap());
    let msgs = v["messages"].as_array().unwrap();
    let states: Vec<_> = msgs
        .iter()
        .filter(|m| m["topic"] == "/demo/state")
        .collect();
    assert_eq!(states.len(), d.steps.len());
    assert_eq!(states[2]["data"]["state"], "(Ball, E)");
    let rec: Vec<_> = msgs
        .iter()
        .filter(|m| m["topic"] == "/demo/recognition")
        .collect();
    assert_eq!(rec.len(), 3); // step 2 has no recognition
    assert_eq!(
        rec[0]["data"]["posterior"][0]["probability"].as_f64(),
        Some(0.97)
    );
    assert_eq!(rec[2]["log_time"].as_u64(), Some(3_000_000_000));
    let tr: Vec<_> = msgs
        .iter()
        .filter(|m| m["topic"] == "/demo/transition")
        .collect();
    assert_eq!(tr[1]["data"]["next_state"], "(E, E)");
    assert_eq!(
        v["metadata"]["pipeline.demonstrations"]["task"],
        "recycling"
    );
    assert_eq!(v["stats"]["channels"].as_u64(), Some(6));
}

/// Every message validates against its channel's JSON Schema (checked with Python's
/// `jsonschema` package, an independent validator).
const PY_VALIDATE: &str = r#"
import json, sys
from mcap.reader import make_reader
from jsonschema import Draft202012Validator
n = 0
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        s = json.loads(schema.data)
        Draft202012Validator.check_schema(s)
        Draft202012Validator(s).validate(json.loads(message.data))
        n += 1
print(n)
"#;

#[test]
#[ignore = "needs python3 with the mcap and jsonschema packages (pip); run with --ignored"]
fn every_message_validates_against_its_json_schema() {
    let Some(py) = python3_with(&["mcap.reader", "jsonschema"]) else {
        return;
    };
    let mut a = sample_archive();
    a.metrics[0].value = f64::NEG_INFINITY;
    let d = sample_demonstrations();
    let view = archive::RecordingView {
        scene: Some(sample_scene_layout()),
        strip_png: Some(b"\x89PNG not really".to_vec()),
        ..Default::default()
    };
    let files = [
        (
            write_run_archive(&a).unwrap(),
            2 * a.events.len() + a.metrics.len() + a.artifacts.len(),
        ),
        (write_demonstrations(&d).unwrap(), 3 * 5 + 2 + d.steps.len()),
        // Every Foxglove channel: log, scene and one transform per slot, the strip.
        (
            archive::write_recording(&d, &view).unwrap(),
            3 * 5 + 2 + 2 * d.steps.len() + 2 + 1,
        ),
    ];
    for (bytes, expected) in files {
        let out = python_on(py, PY_VALIDATE, &bytes);
        assert_eq!(out.trim(), expected.to_string());
    }
}
