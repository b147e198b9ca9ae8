//! `fig9_trial` and `fig9` through the stage API: a trial's bookkeeping, the per-rate
//! statistics against hand-computed values, the target check, and (release) the Fig. 9
//! target on a reduced matrix over the model of domain.md §3.3.

mod task_common;

use engine::testing::run_kind;
use serde_json::json;
use stages::task::fig9::{Fig9, Fig9Summary, Fig9Trial, TrialResult, summarize};
use task_common::*;

fn trial(tensor: &[u8], params: serde_json::Value, seed: u64) -> TrialResult {
    let out = run_kind(&Fig9Trial, seed, &params, &learning_inputs(tensor)).unwrap();
    serde_json::from_slice(&out.outputs["result"]).unwrap()
}

#[test]
fn a_trial_reports_45_pairs_its_injected_errors_and_its_wrong_states() {
    let tensor = s1_tensor_json();
    let clean = trial(
        &tensor,
        json!({"error_rate": 0.0, "trial": 3, "steps": 400}),
        9,
    );
    assert_eq!(
        (clean.pairs, clean.recognition_errors, clean.states),
        (45, 0, 15)
    );
    assert_eq!(clean.trial, 3);
    let all = trial(
        &tensor,
        json!({"error_rate": 1.0, "trial": 0, "steps": 400}),
        9,
    );
    assert_eq!(
        all.recognition_errors, 45,
        "every action replaced at rate 1"
    );
    for t in [&clean, &all] {
        assert_eq!(t.wrong, t.wrong_states.len());
        assert!((t.wrong_fraction - t.wrong as f64 / 15.0).abs() < 1e-15);
    }
    let again = trial(
        &tensor,
        json!({"error_rate": 1.0, "trial": 0, "steps": 400}),
        9,
    );
    assert_eq!(all, again);
}

fn result(rate: f64, wrong: usize) -> TrialResult {
    TrialResult {
        error_rate: rate,
        trial: 0,
        pairs: 45,
        recognition_errors: (rate * 45.0) as usize,
        states: 15,
        wrong,
        wrong_fraction: wrong as f64 / 15.0,
        wrong_states: vec![],
    }
}

#[test]
fn per_rate_statistics_match_hand_computed_values() {
    // Rate 0.1: wrong 0, 0, 3, 3 of 15 -> 0, 0, 20, 20 %. Mean 10, sample sd sqrt(400/3),
    // quartiles (type 7) 0, 10, 20. Rate 0.0: one trial, 0 %.
    let trials = vec![
        result(0.1, 0),
        result(0.0, 0),
        result(0.1, 3),
        result(0.1, 0),
        result(0.1, 3),
    ];
    let s = summarize(&trials);
    assert_eq!(s.len(), 2);
    assert_eq!(
        (s[0].error_rate, s[0].trials, s[0].mean, s[0].sd),
        (0.0, 1, 0.0, 0.0)
    );
    let r = &s[1];
    assert_eq!(r.trials, 4);
    assert!((r.mean - 10.0).abs() < 1e-12);
    assert!((r.sd - (400.0f64 / 3.0).sqrt()).abs() < 1e-12);
    assert!((r.q1 - 0.0).abs() < 1e-12 && (r.median - 10.0).abs() < 1e-12);
    assert!((r.q3 - 20.0).abs() < 1e-12 && (r.max - 20.0).abs() < 1e-12);
    assert!((r.perfect_fraction - 0.5).abs() < 1e-12);
}

fn fig9(trials: &[TrialResult]) -> (Fig9Summary, engine::StageOutputs) {
    let items = trials
        .iter()
        .map(|t| serde_json::to_vec(t).unwrap())
        .collect();
    let out = run_kind(
        &Fig9,
        1,
        &json!({}),
        &[
            ("trials", items),
            ("paper", vec![PAPER_YAML.as_bytes().to_vec()]),
        ],
    )
    .unwrap();
    (
        serde_json::from_slice(&out.outputs["summary"]).unwrap(),
        out,
    )
}

#[test]
fn the_target_is_checked_at_every_rate_up_to_15_percent() {
    // 1 wrong state in 1 of 4 trials = 1.67 % mean: within the 2 % target.
    let ok: Vec<TrialResult> = [0.0, 0.05, 0.15, 0.5]
        .iter()
        .flat_map(|&r| [result(r, 1), result(r, 0), result(r, 0), result(r, 0)])
        .collect();
    let (s, out) = fig9(&ok);
    assert!(s.target_met, "{s:?}");
    assert!((s.worst_mean_within - 100.0 / 60.0).abs() < 1e-12);
    // One more wrong state at 15 % (3.3 %) breaks it; at 50 % it would not matter.
    let mut bad = ok.clone();
    bad[8] = result(0.15, 2);
    assert!(!fig9(&bad).0.target_met);
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(md.contains("only 1%") && md.contains("**met**"), "{md}");
    assert!(out.outputs["png"].starts_with(b"\x89PNG"));
    let svg = std::str::from_utf8(&out.outputs["svg"]).unwrap();
    assert!(
        svg.contains("paper: ≈ 1 % wrong"),
        "the paper's statement is marked"
    );
}

/// Fig. 9's target on a reduced matrix (error rates 0-15 %, 40 trials each): mean wrong
/// actions <= 2 % at every rate, at the pipeline's settings and at eta 5.
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn fig9_target_holds_on_a_reduced_matrix() {
    let tensor = s1_tensor_json();
    for eta in [3.0, 5.0] {
        let mut trials = Vec::new();
        for rate in [0.0, 0.05, 0.10, 0.15] {
            for t in 0..40 {
                let seed = engine::seed::derive(2007, &format!("fig9 {rate} {t}"));
                trials.push(trial(
                    &tensor,
                    json!({"error_rate": rate, "trial": t, "eta": eta, "refine_map": true}),
                    seed,
                ));
            }
        }
        let (s, _) = fig9(&trials);
        for r in &s.rates {
            println!(
                "eta {eta}: error rate {}: mean {:.2} % wrong",
                r.error_rate, r.mean
            );
        }
        assert!(
            s.target_met,
            "eta {eta}: worst mean {:.2} %",
            s.worst_mean_within
        );
    }
}
