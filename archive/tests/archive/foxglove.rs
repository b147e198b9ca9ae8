//! The Foxglove views: a recording's time base (a 21-step recording spans 20 s at the default
//! step), its scene (slots as frames, objects as cubes and spheres of their size, the action
//! as text), its log lines and strip image, and the embedded schemas against the npm package
//! they come from (ignored: it needs `npm` and `node`). That every Foxglove message validates
//! against its schema is `python_interop`'s check, with Python's `jsonschema`.

use std::process::Command;

use crate::common::*;
use archive::foxglove::{SCHEMAS, SCHEMAS_PACKAGE};
use archive::scan::scan;
use archive::{DemoStep, Demonstrations, RecordingView, read_demonstrations, write_recording};

/// The messages of `topic` as JSON, with their log times.
fn messages(bytes: &[u8], topic: &str) -> Vec<(u64, serde_json::Value)> {
    let s = scan(bytes).unwrap();
    s.messages
        .iter()
        .filter(|m| s.channels[&m.channel_id].topic == topic)
        .map(|m| (m.log_time, serde_json::from_slice(&m.data).unwrap()))
        .collect()
}

#[test]
fn a_21_step_recording_spans_20_seconds_at_the_default_step() {
    let steps = (0..21)
        .map(|i| DemoStep {
            step: i,
            state: "(E, E)".into(),
            action: "TcL".into(),
            ..DemoStep::default()
        })
        .collect();
    let d = Demonstrations {
        steps,
        ..Demonstrations::default()
    };
    let bytes = write_recording(&d, &RecordingView::default()).unwrap();
    let st = scan(&bytes).unwrap().summary.statistics.unwrap();
    assert_eq!(
        (st.message_start_time, st.message_end_time),
        (0, 20_000_000_000)
    );
    assert_eq!(read_demonstrations(&bytes).unwrap(), d);
    // A declared step of 250 ms: 5 s.
    let quarter = RecordingView {
        step_ns: 250_000_000,
        ..RecordingView::default()
    };
    let bytes = write_recording(&d, &quarter).unwrap();
    let st = scan(&bytes).unwrap().summary.statistics.unwrap();
    assert_eq!(st.message_end_time, 5_000_000_000);
    assert_eq!(read_demonstrations(&bytes).unwrap(), d);
}

#[test]
fn the_scene_shows_each_slot_its_object_and_the_action() {
    let d = sample_demonstrations();
    let view = RecordingView {
        scene: Some(sample_scene_layout()),
        strip_png: Some(vec![1, 2, 3]),
        ..RecordingView::default()
    };
    let bytes = write_recording(&d, &view).unwrap();
    assert_eq!(
        read_demonstrations(&bytes).unwrap(),
        read_demonstrations(&archive::write_demonstrations(&d).unwrap()).unwrap()
    );

    let tf = messages(&bytes, "/demo/tf");
    let frames: Vec<(&str, f64)> = tf
        .iter()
        .map(|(_, m)| {
            (
                m["child_frame_id"].as_str().unwrap(),
                m["translation"]["x"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(frames, [("slot/Left", 0.0), ("slot/Right", 0.4)]);

    let scenes = messages(&bytes, "/demo/scene");
    assert_eq!(scenes.len(), d.steps.len());
    // Step 0, (Box, ball): a large cube on the left, a small sphere on the right.
    let (t0, first) = &scenes[0];
    assert_eq!(*t0, 0);
    let left = &first["entities"][0];
    assert_eq!(left["frame_id"], "slot/Left");
    assert_eq!(left["cubes"][0]["size"]["x"], 0.2);
    assert_eq!(left["cubes"][0]["pose"]["position"]["z"], 0.1);
    assert_eq!(left["spheres"].as_array().unwrap().len(), 0);
    let right = &first["entities"][1];
    assert_eq!(right["spheres"][0]["size"]["z"], 0.08);
    assert_eq!(right["texts"][0]["text"], "Right: ball");
    // The sample's recogniser names network actions, never the task's: always a note.
    assert_eq!(
        first["entities"][2]["texts"][0]["text"],
        "episode 0 step 0: GrL (recognised as grasp)"
    );
    // Step 1 is logged at 1 s.
    let (t1, second) = &scenes[1];
    assert_eq!(*t1, 1_000_000_000);
    assert_eq!(second["entities"][0]["texts"][0]["text"], "Left");
    assert_eq!(second["entities"][0]["timestamp"]["sec"], 1);

    let log = messages(&bytes, "/demo/log");
    assert_eq!(
        log[0].1["message"],
        "(Box, ball) --GrL--> (E, ball) (removed); recognised as grasp"
    );
    assert_eq!(log[0].1["level"], 3);
    // Step 2 has neither transition nor recognition.
    assert_eq!(log[2].1["message"], "(Ball, E) --TcL-->");
    assert_eq!(log[2].1["level"], 2);

    let strip = messages(&bytes, "/demo/strip");
    assert_eq!(strip.len(), 1);
    assert_eq!(
        (strip[0].1["data"].as_str(), strip[0].1["format"].as_str()),
        (Some("AQID"), Some("png"))
    );

    // A state the layout does not know is the writer's error, naming the step.
    let mut unknown = d.clone();
    unknown.steps[1].state = "(Q, Q)".into();
    let e = write_recording(&unknown, &view).unwrap_err().to_string();
    assert!(
        e.contains("step 1: state '(Q, Q)' is not one of the scene layout's states"),
        "{e}"
    );
}

#[test]
#[ignore = "needs npm and node (the npm registry): run with --ignored"]
fn embedded_schemas_equal_the_npm_package() {
    use testsupport::prerequisite::{answers, require};
    for tool in ["npm", "node", "tar"] {
        let found = answers(Command::new(tool).arg("--version"))
            .map_err(|why| format!("needs {tool} (Debian's nodejs and npm): {why}"));
        if require(found).is_none() {
            return;
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new("npm")
        .args(["pack", "--silent", SCHEMAS_PACKAGE, "--pack-destination"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "npm pack {SCHEMAS_PACKAGE}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tarball = String::from_utf8(out.stdout).unwrap().trim().to_string();
    let status = Command::new("tar")
        .args(["xzf", &tarball])
        .current_dir(dir.path())
        .status()
        .unwrap();
    assert!(status.success());
    for (name, embedded) in SCHEMAS {
        let short = name.trim_start_matches("foxglove.");
        let script = format!(
            "const s = require('./package/jsonschema.js'); process.stdout.write(JSON.stringify(s['{short}'], null, 2) + '\\n')"
        );
        let out = Command::new("node")
            .args(["-e", &script])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let published = String::from_utf8(out.stdout).unwrap();
        assert_eq!(embedded, published, "{name} differs from {SCHEMAS_PACKAGE}");
    }
}
