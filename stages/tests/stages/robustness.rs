//! `robustness` through the stage API: members merged from two stages' metrics, counted
//! against band and threshold criteria with the Wilson interval, the members missing named;
//! a metric recorded twice and a wrong item count are refused.

use engine::kind::testing::run_kind;
use serde_json::json;
use stages::interval::wilson;
use stages::robustness::{Robustness, RobustnessSummary};

fn item(v: serde_json::Value) -> Vec<u8> {
    serde_json::to_vec(&v).unwrap()
}

fn params() -> serde_json::Value {
    json!({
        "sweep": "robots",
        "points": [{"seed": 1}, {"seed": 2}, {"seed": 3}],
        "key": "seed",
        "criteria": [
            {"label": "band", "metrics": ["a", "b"], "at_least": 0.1, "at_most": 0.15},
            {"label": "fig9", "metrics": ["w"], "at_most": 2},
        ],
    })
}

#[test]
fn members_meeting_each_criterion_with_intervals() {
    let metrics = vec![
        item(json!({"a": 0.12, "b": 0.15})),
        item(json!({"a": 0.09, "b": 0.12})),
        item(json!({"a": 0.10, "b": 0.11})),
        item(json!({"w": 2.0})),
        item(json!({"w": 2.5})),
        item(json!({"w": 0.4})),
    ];
    let out = run_kind(&Robustness, 1, &params(), &[("metrics", metrics)]).unwrap();
    let s: RobustnessSummary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    let band = &s.counts[0];
    assert_eq!((band.passing, band.members), (2, 3));
    assert_eq!(band.missing, ["2"]);
    let i = wilson(2, 3).unwrap();
    assert_eq!((band.lo, band.hi), (i.lo, i.hi));
    let fig9 = &s.counts[1];
    assert_eq!(
        (fig9.passing, fig9.missing.clone()),
        (2, vec!["2".to_string()])
    );
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(md.contains("| band") && md.contains("2/3 (95 % CI"), "{md}");
}

#[test]
fn malformed_inputs_are_refused() {
    let twice = vec![
        item(json!({"w": 1.0})),
        item(json!({"w": 1.0})),
        item(json!({"w": 1.0})),
        item(json!({"w": 1.0})),
        item(json!({"w": 1.0})),
        item(json!({"w": 1.0})),
    ];
    let e = run_kind(&Robustness, 1, &params(), &[("metrics", twice)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("metric `w` is recorded by two"), "{e}");
    let short = vec![item(json!({"w": 1.0})), item(json!({"w": 1.0}))];
    let e = run_kind(&Robustness, 1, &params(), &[("metrics", short)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a multiple"), "{e}");
}
