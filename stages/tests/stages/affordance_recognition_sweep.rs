//! `recognition_point` and `recognition_sensitivity` through the stage API on a robot learned
//! from simulated trials: at scale 1 a point is exactly the `recognition` stage's external
//! view (same seed, same demonstrations); no noise gives fewer errors than twice the noise;
//! the aggregate copies the points, checks the band and refuses points of the wrong axis.

use crate::affordance_common::*;
use engine::kind::testing::run_kind;
use serde_json::json;
use stages::affordance::recognition_sweep::{
    RecognitionPoint, RecognitionPointStage, RecognitionSensitivity, SensitivitySummary,
};

fn point(chain: &Chain, seed: u64, params: serde_json::Value) -> RecognitionPoint {
    let o = run(
        &RecognitionPointStage,
        seed,
        params,
        &[
            ("network", chain.network()),
            ("clusters", chain.clusters.clone()),
            ("world", chain.world.clone()),
        ],
    );
    serde_json::from_slice(&out(&o, "point")).unwrap()
}

#[test]
fn the_default_point_is_the_recognition_stage_and_noise_raises_the_error() {
    let chain = Chain::new(2007, json!({"mcmc": {"steps": 3000, "burn_in": 300}}));
    let seed = engine::base::seed::derive(2007, "recognition");
    let p = point(&chain, seed, json!({"demonstrations_per_action": 300}));
    let rec = chain.recognition(
        2007,
        json!({"demonstrations_per_action": 300, "leave_one_out": false}),
    );
    let reference = errors(&rec);
    for e in &p.by_evidence {
        for (a, err) in e.actions.iter().zip(&e.errors) {
            let want = reference
                .iter()
                .find(|r| r.0 == "external_view" && r.1 == e.evidence && &r.2 == a)
                .unwrap()
                .3;
            assert_eq!(*err, want, "{} {a}", e.evidence);
        }
    }
    let mean = |q: &RecognitionPoint| {
        let e = &q.by_evidence[1].errors;
        e.iter().sum::<f64>() / e.len() as f64
    };
    let quiet = point(
        &chain,
        3,
        json!({"noise_scale": 0.0, "demonstrations_per_action": 300}),
    );
    let loud = point(
        &chain,
        3,
        json!({"noise_scale": 2.0, "demonstrations_per_action": 300}),
    );
    assert!(
        mean(&quiet) < mean(&p) && mean(&p) < mean(&loud),
        "{} {} {}",
        mean(&quiet),
        mean(&p),
        mean(&loud)
    );
    let e = run_kind(
        &RecognitionPointStage,
        1,
        &json!({"speed_scale": 0.0}),
        &[
            ("network", vec![chain.network()]),
            ("clusters", vec![chain.clusters.clone()]),
            ("world", vec![chain.world.clone()]),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("param `speed_scale` = 0"), "{e}");
}

fn synthetic(noise: f64, speed: f64, errors: [f64; 2]) -> Vec<u8> {
    serde_json::to_vec(&json!({
        "noise_scale": noise,
        "speed_scale": speed,
        "demonstrations_per_action": 100,
        "by_evidence": [{
            "evidence": "effects_and_object",
            "actions": ["grasp", "tap"],
            "errors": errors,
            "n": [100, 100],
            "confusion": [[90, 10], [5, 95]]
        }]
    }))
    .unwrap()
}

#[test]
fn the_sensitivity_table_marks_the_band_and_refuses_mixed_axes() {
    let noise = vec![
        synthetic(2.0, 1.0, [0.3, 0.2]),
        synthetic(1.0, 1.0, [0.12, 0.11]),
        synthetic(0.5, 1.0, [0.05, 0.12]),
    ];
    let speed = vec![
        synthetic(1.0, 1.0, [0.12, 0.11]),
        synthetic(1.0, 0.5, [0.9, 0.13]),
    ];
    let o = run_kind(
        &RecognitionSensitivity,
        1,
        &json!({}),
        &[("noise", noise.clone()), ("speed", speed.clone())],
    )
    .unwrap();
    let s: SensitivitySummary = serde_json::from_slice(&o.outputs["summary"]).unwrap();
    assert_eq!(
        (s.noise_in_band.clone(), s.speed_in_band.clone()),
        (vec![1.0], vec![1.0])
    );
    let scales: Vec<f64> = s
        .rows
        .iter()
        .filter(|r| r.axis == "noise")
        .map(|r| r.scale)
        .collect();
    assert_eq!(scales, [0.5, 1.0, 2.0], "sorted by scale");
    let md = std::str::from_utf8(&o.outputs["markdown"]).unwrap();
    assert!(
        md.contains("**calibrated**") && md.contains("**1 (default)**"),
        "{md}"
    );
    let svg = std::str::from_utf8(&o.outputs["noise_svg"]).unwrap();
    assert!(svg.contains("calibrated default") && svg.contains("paper: 10–15 %"));
    let mut wrong = noise;
    wrong.push(synthetic(1.5, 1.25, [0.2, 0.2]));
    let e = run_kind(
        &RecognitionSensitivity,
        1,
        &json!({}),
        &[("noise", wrong), ("speed", speed)],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("input `noise`") && e.contains("speed_scale 1.25"),
        "{e}"
    );
}
