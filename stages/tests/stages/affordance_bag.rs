//! ROS 2 bags into `import_demonstrations` and `import_trials` (issue 24): the reference
//! Python writer's bag in the archive corpus (`ros2_python.mcap`, zstd, written by
//! `archive/tests/corpus/make_python_files.py` with the steps listed there) gives exactly the
//! pairs written; trials written with `archive::ros2::Ros2McapWriter` give the table written,
//! continuous effects at the cluster centroids giving the centroids' states; and a wrong
//! mapping is an error naming the topic, the field and the message.

use crate::affordance_common::*;
use archive::ros2::{Ros2McapWriter, Value};
use engine::StageKind;
use engine::kind::testing::run_kind;
use serde_json::{Value as Json, json};
use stages::affordance::{demonstrations::ImportDemonstrations, import::ImportTrials};

fn corpus_bag() -> Vec<u8> {
    file("archive/tests/corpus/ros2_python.mcap")
}

fn err(kind: &dyn StageKind, params: Json, inputs: &[(&str, Vec<u8>)]) -> String {
    let inputs: Vec<(&str, Vec<Vec<u8>>)> =
        inputs.iter().map(|(n, b)| (*n, vec![b.clone()])).collect();
    match run_kind(kind, 0, &params, &inputs) {
        Ok(_) => panic!("{} accepted {params}", kind.name()),
        Err(e) => e.message().to_string(),
    }
}

fn demo_mapping() -> Json {
    json!({"ros2": {
        "state": {"topic": "/state"},
        "action": {"topic": "/action", "field": "data"},
        "effects": {"ObjVel": {"topic": "/effects", "field": "twist.linear.x"}},
    }})
}

#[test]
fn the_reference_writers_bag_gives_the_pairs_written() {
    let o = run(
        &ImportDemonstrations,
        0,
        demo_mapping(),
        &[
            ("bag", corpus_bag()),
            ("task", file("datasets/recycling/task.yaml")),
        ],
    );
    let p =
        stages::pairs::StateActionPairs::from_json(std::str::from_utf8(&out(&o, "pairs")).unwrap())
            .unwrap();
    let got: Vec<(&str, &str)> = p
        .pairs
        .iter()
        .map(|x| (x.state.as_str(), x.action.as_str()))
        .collect();
    // STEPS of make_python_files.py.
    assert_eq!(
        got,
        [
            ("(Box, ball)", "GrL"),
            ("(E, ball)", "TpR"),
            ("(E, E)", "TcL")
        ]
    );
    assert_eq!(o.metrics["pairs"], 3.0);
}

#[test]
fn a_wrong_mapping_names_the_topic_the_field_and_the_message() {
    let task = file("datasets/recycling/task.yaml");
    let with = |ros2: Json| {
        err(
            &ImportDemonstrations,
            json!({ "ros2": ros2 }),
            &[("bag", corpus_bag()), ("task", task.clone())],
        )
    };
    let e = with(json!({"state": {"topic": "/nowhere"}, "action": {"topic": "/action"}}));
    assert!(e.contains("'/nowhere'") && e.contains("/state"), "{e}");
    let e = with(
        json!({"state": {"topic": "/effects", "field": "twist.linear.x"},
                        "action": {"topic": "/action"}}),
    );
    assert!(
        e.contains("message 0 on '/effects'")
            && e.contains("twist.linear.x")
            && e.contains("a string was expected"),
        "{e}"
    );
    let e = with(json!({"state": {"topic": "/state", "field": "text"},
                        "action": {"topic": "/action"}}));
    assert!(e.contains("field 'text'") && e.contains("(data)"), "{e}");
    // /probe holds 2 messages, /state 3.
    let e =
        with(json!({"state": {"topic": "/state"}, "action": {"topic": "/probe", "field": "text"}}));
    assert!(e.contains("'/probe' 2") && e.contains("'/state' 3"), "{e}");
    // A bag needs its mapping, and one source only.
    let e = err(
        &ImportDemonstrations,
        json!({}),
        &[("bag", corpus_bag()), ("task", task.clone())],
    );
    assert!(e.contains("`ros2` param"), "{e}");
    let e = err(
        &ImportDemonstrations,
        demo_mapping(),
        &[
            ("bag", corpus_bag()),
            ("demonstrations", corpus_bag()),
            ("task", task.clone()),
        ],
    );
    assert!(e.contains("not both"), "{e}");
    let e = err(
        &ImportDemonstrations,
        json!({"ros2": {"state": {"topic": "/state"}, "action": {"topic": "/action"},
                        "effects": {"Speed": {"topic": "/effects"}}}}),
        &[("bag", corpus_bag()), ("task", task)],
    );
    assert!(e.contains("ros2.effects.Speed"), "{e}");
}

/// A bag of trials: action, colour, shape and size as `std_msgs/msg/String` topics, the four
/// effects as one `std_msgs/msg/Float64MultiArray`-like custom message.
fn trials_bag(rows: &[(&str, &str, &str, &str, [f64; 4])]) -> Vec<u8> {
    let mut w = Ros2McapWriter::new().unwrap();
    let mut strings: Vec<_> = [
        "/trial/action",
        "/trial/color",
        "/trial/shape",
        "/trial/size",
    ]
    .iter()
    .map(|t| {
        w.add_topic(t, "std_msgs/msg/String", "string data")
            .unwrap()
    })
    .collect();
    let mut effects = w
        .add_topic(
            "/trial/effects",
            "lab_msgs/msg/Effects",
            "float64 obj_vel\nfloat64 obj_hand_vel\nfloat32 hand_vel\nfloat64 contact",
        )
        .unwrap();
    for (k, (a, c, s, z, e)) in rows.iter().enumerate() {
        let t = 1_000_000_000 * k as u64;
        for (topic, text) in strings.iter_mut().zip([a, c, s, z]) {
            let v = Value::Message(vec![("data".into(), Value::String(text.to_string()))]);
            w.write(topic, t, &v).unwrap();
        }
        let names = ["obj_vel", "obj_hand_vel", "hand_vel", "contact"];
        let v = Value::Message(
            names
                .iter()
                .zip(e)
                .map(|(n, x)| (n.to_string(), Value::Float(*x)))
                .collect(),
        );
        w.write(&mut effects, t, &v).unwrap();
    }
    w.finish().unwrap()
}

fn trials_mapping() -> Json {
    let s = |t: &str| json!({"topic": t});
    let e = |f: &str| json!({"topic": "/trial/effects", "field": f});
    json!({"ros2": {
        "action": s("/trial/action"),
        "object": {"Color": s("/trial/color"), "Shape": s("/trial/shape"), "Size": s("/trial/size")},
        "effects": {"ObjVel": e("obj_vel"), "ObjHandVel": e("obj_hand_vel"),
                    "HandVel": e("hand_vel"), "Contact": e("contact")},
    }})
}

#[test]
fn trials_from_a_bag_are_the_table_written() {
    let c = Chain::new(3, json!({"structure": "S1"}));
    let model =
        robotworld::ClusterModel::from_json(std::str::from_utf8(&c.clusters).unwrap()).unwrap();
    // Effects at the centroids: trial k takes centroid k mod n of each perception.
    let pick = |k: usize| -> ([f64; 4], [String; 4]) {
        let v = &model.variables;
        let at = |i: usize| {
            let j = k % v[i].centroids.len();
            // f32 for HandVel: the centroid as the message carries it.
            let x = if i == 2 {
                v[i].centroids[j] as f32 as f64
            } else {
                v[i].centroids[j]
            };
            (x, v[i].states[j].clone())
        };
        let e = [at(0), at(1), at(2), at(3)];
        (e.clone().map(|p| p.0), e.map(|p| p.1))
    };
    let objects = [
        ("grasp", "green1", "circle", "small"),
        ("tap", "blue", "box", "big"),
        ("touch", "yellow", "circle", "medium"),
    ];
    let rows: Vec<_> = objects
        .iter()
        .enumerate()
        .map(|(k, (a, c, s, z))| (*a, *c, *s, *z, pick(k).0))
        .collect();
    let o = run(
        &ImportTrials,
        0,
        trials_mapping(),
        &[("bag", trials_bag(&rows)), ("clusters", c.clusters.clone())],
    );
    let mut want =
        String::from("Exp\tAction\tColor\tShape\tSize\tObjVel\tObjHandVel\tHandVel\tContact\n");
    for (k, (a, c, s, z)) in objects.iter().enumerate() {
        want.push_str(&format!(
            "{}\t{a}\t{c}\t{s}\t{z}\t{}\n",
            k + 1,
            pick(k).1.join("\t")
        ));
    }
    assert_eq!(std::str::from_utf8(&out(&o, "trials")).unwrap(), want);
    assert_eq!(o.metrics["trials"], 3.0);

    // Without the cluster model, numbers cannot be states; a state that is not one is named.
    let e = err(
        &ImportTrials,
        trials_mapping(),
        &[("bag", trials_bag(&rows))],
    );
    assert!(
        e.contains("message 0 on '/trial/effects'") && e.contains("`clusters` input"),
        "{e}"
    );
    let mut bad = rows.clone();
    bad[1].1 = "purple";
    let e = err(
        &ImportTrials,
        trials_mapping(),
        &[("bag", trials_bag(&bad)), ("clusters", c.clusters.clone())],
    );
    assert!(
        e.contains("message 1 on '/trial/color'") && e.contains("'purple' is not a state of Color"),
        "{e}"
    );
    // Every feature and effect must be mapped.
    let mut partial = trials_mapping();
    partial["ros2"]["effects"]
        .as_object_mut()
        .unwrap()
        .remove("Contact");
    let e = err(&ImportTrials, partial, &[("bag", trials_bag(&rows))]);
    assert!(e.contains("ros2.effects") && e.contains("Contact"), "{e}");
}
