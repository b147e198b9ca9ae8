//! Demonstrations: MCAP round trip and determinism, and the user-facing YAML and CSV forms
//! with their line-numbered errors.

use crate::common::*;
use archive::{
    ArchiveError, DemoStep, Demonstrations, load_demonstrations, parse_demonstrations_csv,
    parse_demonstrations_yaml, read_demonstrations, write_demonstrations,
};

#[test]
fn mcap_round_trip_and_determinism() {
    let d = sample_demonstrations();
    let bytes = write_demonstrations(&d).unwrap();
    assert_eq!(bytes, write_demonstrations(&d.clone()).unwrap());
    let back = read_demonstrations(&bytes).unwrap();
    assert!(same_demos(&d, &back), "{d:#?}\n!=\n{back:#?}");
    assert_eq!(load_demonstrations(&bytes, "any.name").unwrap(), back);
}

#[test]
fn the_mcap_crate_sees_five_channels_sharing_each_steps_log_time() {
    let bytes = write_demonstrations(&sample_demonstrations()).unwrap();
    let mut by_time = std::collections::BTreeMap::<u64, Vec<String>>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.schema.as_ref().unwrap().encoding, "jsonschema");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(v["index"].as_u64(), Some(m.log_time));
        by_time
            .entry(m.log_time)
            .or_default()
            .push(m.channel.topic.clone());
    }
    assert_eq!(by_time.len(), 4);
    assert_eq!(by_time[&0].len(), 5);
    assert_eq!(by_time[&2], vec!["/demo/state", "/demo/true_action"]);
}

#[test]
fn empty_set_round_trips() {
    let d = Demonstrations::default();
    assert_eq!(
        read_demonstrations(&write_demonstrations(&d).unwrap()).unwrap(),
        d
    );
}

const YAML: &str = r#"# my own demonstrations of the recycling task
info:
  task: recycling
  demonstrator: alice
steps:
  - state: "(Box, ball)"
    action: GrL
    effects:
      object: {Shape: box, Size: medium}
      continuous: {ObjVel: 0.031, Contact: 1.2}
      discrete: {ObjVel: slow, Contact: long}
    next_state: "(E, ball)"
    outcome: removed
  - state: "(E, ball)"
    action: TpR
  - state: "(Ball, E)"
    action: TcL
    episode: 1
"#;

#[test]
fn yaml_form_parses() {
    let d = parse_demonstrations_yaml(YAML, "demo.yaml").unwrap();
    assert_eq!(d.info["demonstrator"], "alice");
    assert_eq!(d.steps.len(), 3);
    let s = &d.steps[0];
    assert_eq!(
        (s.state.as_str(), s.action.as_str(), s.episode, s.step),
        ("(Box, ball)", "GrL", 0, 0)
    );
    let e = s.effects.as_ref().unwrap();
    assert_eq!(e.continuous["ObjVel"], 0.031);
    assert_eq!(e.discrete["Contact"], "long");
    assert_eq!(e.object["Shape"], "box");
    assert_eq!(
        s.transition.as_ref().unwrap().outcome.as_deref(),
        Some("removed")
    );
    // Step numbers count within each episode.
    assert_eq!((d.steps[1].episode, d.steps[1].step), (0, 1));
    assert_eq!((d.steps[2].episode, d.steps[2].step), (1, 0));
    assert!(d.steps[1].effects.is_none() && d.steps[1].transition.is_none());
    // And it goes through MCAP unchanged.
    let back = read_demonstrations(&write_demonstrations(&d).unwrap()).unwrap();
    assert_eq!(back, d);
    assert_eq!(
        load_demonstrations(YAML.as_bytes(), "demo.yaml").unwrap(),
        d
    );
}

fn text_error(r: Result<Demonstrations, ArchiveError>) -> (u64, String) {
    match r {
        Err(ArchiveError::DemoText {
            line,
            message,
            source_name,
            ..
        }) => {
            assert!(!source_name.is_empty());
            (line, message)
        }
        other => panic!("expected a text error, got {other:?}"),
    }
}

#[test]
fn yaml_errors_name_the_line() {
    let unknown = YAML.replace("    outcome: removed", "    outcome: removed\n    speed: 3");
    let (line, msg) = text_error(parse_demonstrations_yaml(&unknown, "demo.yaml"));
    assert_eq!(line, 14, "{msg}");
    assert!(msg.contains("speed"), "{msg}");

    let empty_action = YAML.replace("action: TpR", "action: \"\"");
    let (line, msg) = text_error(parse_demonstrations_yaml(&empty_action, "demo.yaml"));
    assert_eq!(line, 15, "{msg}");
    assert!(msg.contains("'action' must not be empty"));

    let bad_number = YAML.replace("ObjVel: 0.031", "ObjVel: fast");
    let (line, _) = text_error(parse_demonstrations_yaml(&bad_number, "demo.yaml"));
    assert_eq!(line, 10);

    let missing_state = YAML.replace(
        "  - state: \"(Ball, E)\"\n    action: TcL",
        "  - action: TcL",
    );
    let (line, msg) = text_error(parse_demonstrations_yaml(&missing_state, "demo.yaml"));
    assert!(msg.contains("state"), "{msg}");
    assert!((16..=18).contains(&line), "line {line}: {msg}");

    let outcome_alone = "steps:\n  - state: a\n    action: b\n    outcome: removed\n";
    let (line, msg) = text_error(parse_demonstrations_yaml(outcome_alone, "x.yaml"));
    assert_eq!(line, 4);
    assert!(msg.contains("needs 'next_state'"));

    let e = parse_demonstrations_yaml(&unknown, "my/demo.yaml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("my/demo.yaml:14:"), "{e}");
}

const CSV: &str = "# state, action and what the robot saw\r\n\
episode,state,action,object.Shape,continuous.ObjVel,discrete.ObjVel,next_state\r\n\
0,\"(Box, ball)\",GrL,box,0.031,slow,\"(E, ball)\"\r\n\
0,\"(E, ball)\",TpR,,,,\r\n\
\r\n\
1,\"(Ball, \"\"big\"\")\",TcL,circle,,,\r\n";

#[test]
fn csv_form_parses() {
    let d = parse_demonstrations_csv(CSV, "demo.csv").unwrap();
    assert_eq!(d.steps.len(), 3);
    let s = &d.steps[0];
    assert_eq!(s.state, "(Box, ball)");
    let e = s.effects.as_ref().unwrap();
    assert_eq!(e.continuous["ObjVel"], 0.031);
    assert_eq!(e.discrete["ObjVel"], "slow");
    assert_eq!(s.transition.as_ref().unwrap().next_state, "(E, ball)");
    assert_eq!(
        d.steps[1],
        DemoStep {
            episode: 0,
            step: 1,
            state: "(E, ball)".into(),
            action: "TpR".into(),
            ..DemoStep::default()
        }
    );
    assert_eq!(d.steps[2].state, "(Ball, \"big\")");
    assert_eq!(d.steps[2].step, 0);
    assert_eq!(
        d.steps[2].effects.as_ref().unwrap().object["Shape"],
        "circle"
    );
    assert_eq!(load_demonstrations(CSV.as_bytes(), "DEMO.CSV").unwrap(), d);
}

#[test]
fn csv_errors_name_the_line() {
    let cases: Vec<(String, u64, &str)> = vec![
        (
            CSV.replace("0.031", "quick"),
            3,
            "'quick' is not a finite number",
        ),
        (
            CSV.replace("TpR,,,,", "TpR,,,"),
            4,
            "6 fields, but the header (line 2) has 7 columns",
        ),
        (
            CSV.replace("discrete.ObjVel", "speed"),
            2,
            "unknown column 'speed'",
        ),
        (
            CSV.replace(",state,action,", ",state,"),
            2,
            "lacks the required column 'action'",
        ),
        (
            CSV.replace("1,\"(Ball", "x,\"(Ball"),
            6,
            "column 'episode': 'x' is not a whole number",
        ),
        (
            CSV.replace("\"(E, ball)\",TpR", "\"(E, ball),TpR"),
            4,
            "not closed on its line",
        ),
        (
            CSV.replace("GrL", "G\"rL"),
            3,
            "a quote inside an unquoted field",
        ),
        (
            CSV.replace("(E, ball)\",TpR", ",TpR")
                .replace("0,\",TpR", "0,,TpR"),
            4,
            "column 'state' must not be empty",
        ),
        ("# only a comment\n".to_string(), 1, "no header line"),
    ];
    for (text, line, needle) in cases {
        let (l, msg) = text_error(parse_demonstrations_csv(&text, "demo.csv"));
        assert_eq!(l, line, "{msg}");
        assert!(msg.contains(needle), "{msg} does not contain {needle}");
    }
}

#[test]
fn non_utf8_text_names_the_line() {
    let mut b = b"steps:\n  - state: a\n".to_vec();
    b.push(0xFF);
    let (line, msg) = text_error(load_demonstrations(&b, "x.yaml"));
    assert_eq!(line, 3);
    assert!(msg.contains("not UTF-8"));
}
