//! ROS 2 bags: CDR written by the reference Python writer (`mcap-ros2-support`, the corpus's
//! `ros2_python.mcap`) decodes to the values its script wrote (restated here), our encoder
//! gives the reference encoder's bytes, rosbag2 directories are read through their
//! `metadata.yaml`, and bad bags are refused naming the topic, the message and the field.

use crate::common::corpus_dir;
use archive::ros2::{MsgDefs, Ros2McapWriter, Value, decode, encode};
use archive::scan::scan;
use archive::{BagFile, read_bag, summarize_bag};

fn corpus(name: &str) -> Vec<u8> {
    std::fs::read(corpus_dir().join(name)).unwrap()
}

fn one(name: &str, bytes: &[u8]) -> Vec<BagFile<'static>> {
    let name: &'static str = Box::leak(name.to_string().into_boxed_str());
    let bytes: &'static [u8] = Box::leak(bytes.to_vec().into_boxed_slice());
    vec![BagFile { name, bytes }]
}

fn strings(bag: &[archive::BagMessage], topic: &str) -> Vec<String> {
    bag.iter()
        .filter(|m| m.topic == topic)
        .map(|m| match m.value.at_path("data") {
            Some(Value::String(s)) => s.clone(),
            other => panic!("{topic}: {other:?}"),
        })
        .collect()
}

#[test]
fn reference_cdr_decodes_to_what_the_script_wrote() {
    let bytes = corpus("ros2_python.mcap");
    let files = one("ros2_python.mcap", &bytes);
    let bag = read_bag(&files, &["/state", "/action", "/effects", "/probe"]).unwrap();
    assert_eq!(
        strings(&bag, "/state"),
        ["(Box, ball)", "(E, ball)", "(E, E)"]
    );
    assert_eq!(strings(&bag, "/action"), ["GrL", "TpR", "TcL"]);
    // The bag's order: log time first (state at t, action t + 1, effects t + 2).
    let order: Vec<(&str, usize)> = bag.iter().map(|m| (m.topic.as_str(), m.index)).collect();
    assert_eq!(
        &order[..4],
        [
            ("/state", 0),
            ("/action", 0),
            ("/effects", 0),
            ("/state", 1)
        ]
    );
    let effects: Vec<&archive::BagMessage> = bag.iter().filter(|m| m.topic == "/effects").collect();
    let vel = effects[1]
        .value
        .at_path("twist.linear.x")
        .and_then(Value::as_f64);
    assert_eq!(vel, Some(0.031));
    assert_eq!(
        effects[1]
            .value
            .at_path("twist.linear.z")
            .and_then(Value::as_f64),
        Some(-0.031)
    );
    assert_eq!(
        effects[2].value.at_path("header.frame_id"),
        Some(&Value::String("table".into()))
    );
    assert_eq!(
        effects[2].value.at_path("header.stamp.sec"),
        Some(&Value::Int(1_700_000_002))
    );

    let probe = &bag.iter().find(|m| m.topic == "/probe").unwrap().value;
    let expected = serde_json::json!({
        "flag": true, "raw": 200, "letter": 65, "i8": -5, "u8": 250, "i16": -300, "u16": 60000,
        "i32": -70000, "u32": 4000000000u64, "i64": -5000000000i64, "u64": 9000000000000000000u64,
        "f32": 1.5, "f64": -0.1, "text": "héllo", "short_text": "ok", "fixed": [1.0, 2.5, -3.0],
        "dynamic": [1, -2, 3], "bounded": [9, 8], "names": ["a", "", "ccc"],
        "inner": {"key": "k", "value": 2.0},
        "pairs": [{"key": "x", "value": 0.25}, {"key": "yy", "value": -1.0}],
        "stamp": {"sec": 12, "nanosec": 345}
    });
    assert_eq!(probe.to_json(), expected);
}

#[test]
fn our_encoder_gives_the_reference_encoders_bytes() {
    let bytes = corpus("ros2_python.mcap");
    let s = scan(&bytes).unwrap();
    assert_eq!(s.messages.len(), 11);
    for m in &s.messages {
        let schema = &s.schemas[&s.channels[&m.channel_id].schema_id];
        let defs =
            MsgDefs::parse(&schema.name, std::str::from_utf8(&schema.data).unwrap()).unwrap();
        let value = decode(&defs, &m.data).unwrap();
        assert_eq!(
            encode(&defs, &value).unwrap(),
            m.data.as_ref(),
            "{}",
            schema.name
        );
    }
}

const METADATA: &str = "rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 10000000001
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 11
  topics_with_message_count:
    - topic_metadata:
        name: /state
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles: \"\"
      message_count: 3
    - topic_metadata:
        name: /probe
        type: pipeline_msgs/msg/Probe
        serialization_format: cdr
        offered_qos_profiles: \"\"
      message_count: 2
  compression_format: \"\"
  compression_mode: \"\"
  relative_file_paths:
    - demo_0.mcap
  files:
    - path: demo_0.mcap
      message_count: 11
";

#[test]
fn a_rosbag2_directory_is_read_through_its_metadata() {
    let bytes = corpus("ros2_python.mcap");
    let files = [
        BagFile {
            name: "bag/metadata.yaml",
            bytes: METADATA.as_bytes(),
        },
        BagFile {
            name: "bag/demo_0.mcap",
            bytes: &bytes,
        },
    ];
    let bag = read_bag(&files, &["/state"]).unwrap();
    assert_eq!(
        strings(&bag, "/state"),
        ["(Box, ball)", "(E, ball)", "(E, E)"]
    );
    assert!(bag.iter().all(|m| m.file == "bag/demo_0.mcap"));
    let topics = summarize_bag(&files).unwrap();
    let listed: Vec<(&str, &str, u64)> = topics
        .iter()
        .map(|t| (t.topic.as_str(), t.type_name.as_str(), t.messages))
        .collect();
    assert_eq!(
        listed,
        [
            ("/action", "std_msgs/msg/String", 3),
            ("/effects", "geometry_msgs/msg/TwistStamped", 3),
            ("/probe", "pipeline_msgs/msg/Probe", 2),
            ("/state", "std_msgs/msg/String", 3)
        ]
    );

    let wrong_count = METADATA.replace("      message_count: 2", "      message_count: 5");
    let e = read_bag(
        &[
            BagFile {
                name: "metadata.yaml",
                bytes: wrong_count.as_bytes(),
            },
            files[1],
        ],
        &["/state"],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("declares 5 messages on '/probe'"), "{e}");
    let e = read_bag(&files[..1], &["/state"]).unwrap_err().to_string();
    assert!(
        e.contains("it lists 'demo_0.mcap', which was not given"),
        "{e}"
    );
    let sqlite = METADATA.replace("storage_identifier: mcap", "storage_identifier: sqlite3");
    let e = read_bag(
        &[
            BagFile {
                name: "metadata.yaml",
                bytes: sqlite.as_bytes(),
            },
            files[1],
        ],
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("only MCAP bags are read here"), "{e}");
    let e = read_bag(&[files[1], files[1]], &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("but no metadata.yaml"), "{e}");
}

/// A bag from our writer with one good and one bad message on `/state`.
fn bag_with(type_name: &str, msgdef: &str, bad: &[u8]) -> Vec<u8> {
    let mut w = Ros2McapWriter::new().unwrap();
    let mut state = w
        .add_topic("/state", "std_msgs/msg/String", "string data")
        .unwrap();
    let mut other = match MsgDefs::parse(type_name, msgdef) {
        Ok(_) => Some(w.add_topic("/other", type_name, msgdef).unwrap()),
        Err(_) => None,
    };
    let good = Value::Message(vec![("data".into(), Value::String("(E, E)".into()))]);
    w.write(&mut state, 10, &good).unwrap();
    w.write_cdr(&mut state, 20, bad).unwrap();
    if let Some(o) = other.as_mut() {
        w.write_cdr(o, 30, &[0, 1, 0, 0, 0]).unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn bad_bags_name_the_topic_the_message_and_the_field() {
    // A CDR length that runs past the buffer: string of 9 bytes with only 3 there.
    let bag = bag_with(
        "std_msgs/msg/Empty",
        "",
        &[0, 1, 0, 0, 9, 0, 0, 0, b'a', b'b', 0],
    );
    let files = one("bad.mcap", &bag);
    let e = read_bag(&files, &["/state"]).unwrap_err().to_string();
    assert!(
        e.contains("message 1 on '/state' (log time 20) in bad.mcap")
            && e.contains("field 'data' at byte 8")
            && e.contains("needs 9 bytes but only 3 remain"),
        "{e}"
    );
    let e = read_bag(&files, &["/missing"]).unwrap_err().to_string();
    assert!(
        e.contains("topic '/missing': not in the bag, whose topics are /other, /state"),
        "{e}"
    );

    // A schema naming a type it does not define: refused when its first message is read.
    let mut w = Ros2McapWriter::new().unwrap();
    let e = w
        .add_topic("/x", "my_msgs/msg/Thing", "my_msgs/Unknown part")
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("field 'part' has type 'my_msgs/Unknown'"), "{e}");
    let mut raw = mcap::WriteOptions::new()
        .compression(None)
        .create(std::io::Cursor::new(Vec::new()))
        .unwrap();
    let schema = raw
        .add_schema("my_msgs/msg/Thing", "ros2msg", b"my_msgs/Unknown part")
        .unwrap();
    let ch = raw
        .add_channel(schema, "/x", "cdr", &Default::default())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: ch,
        sequence: 0,
        log_time: 5,
        publish_time: 5,
    };
    raw.write_to_known_channel(&header, &[0, 1, 0, 0]).unwrap();
    raw.finish().unwrap();
    let bytes = raw.into_inner().into_inner();
    let e = read_bag(&one("thing.mcap", &bytes), &["/x"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("message 0 on '/x' (log time 5) in thing.mcap")
            && e.contains("line 1 (my_msgs/Thing): field 'part' has type 'my_msgs/Unknown'"),
        "{e}"
    );
}
