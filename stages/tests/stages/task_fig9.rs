//! `fig9_trial`, `fig9` and `fig9_models` through the stage API: a trial's bookkeeping, the
//! confusion error model (the recognition table lifted to task actions, errors only where
//! the recogniser errs), the per-rate statistics against hand-computed values, the target
//! check, both curves side by side, and (release) the Fig. 9 target on a reduced matrix
//! over the model of S1 fitted to the Baltazar counts.

use crate::task_common::*;
use engine::kind::testing::run_kind;
use serde_json::json;
use stages::task::confusion::RecognitionConfusion;
use stages::task::fig9::{ErrorModelKind, Fig9, Fig9Summary, Fig9Trial, TrialResult, summarize};
use stages::task::fig9_models::{Fig9Models, Fig9ModelsSummary};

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
        error_model: Default::default(),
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
                let seed = engine::base::seed::derive(2007, &format!("fig9 {rate} {t}"));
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

/// A confusion table in the recognition stage's CSV form: external view, effects and object:
/// grasp and tap are never mistaken, touch is taken for tap 40 times and never for grasp.
const CONFUSION_CSV: &str = "condition,evidence,true_action,recognised_grasp,recognised_tap,recognised_touch,n,error\n\
own_view_loo,effects_and_object,grasp,9,1,0,10,0.1\n\
own_view_loo,effects_and_object,tap,0,10,0,10,0\n\
own_view_loo,effects_and_object,touch,0,0,10,10,0\n\
external_view,effects_and_object,grasp,100,0,0,100,0\n\
external_view,effects_and_object,tap,0,100,0,100,0\n\
external_view,effects_and_object,touch,0,40,60,100,0.4\n";

#[test]
fn the_confusion_table_becomes_same_slot_replacement_weights() {
    let task = task();
    let c = RecognitionConfusion::from_csv(CONFUSION_CSV, "external_view", "effects_and_object")
        .unwrap();
    assert_eq!(c.actions, ["grasp", "tap", "touch"]);
    let w = c.task_weights(&task).unwrap();
    let a = |n: &str| task.action_index(n).unwrap();
    // TcL is mistaken for TpL (40) only; nothing else is ever replaced.
    for (x, row) in w.iter().enumerate() {
        for (y, &weight) in row.iter().enumerate() {
            let want = if (x, y) == (a("TcL"), a("TpL")) || (x, y) == (a("TcR"), a("TpR")) {
                40.0
            } else {
                0.0
            };
            assert_eq!(weight, want, "{x} -> {y}");
        }
    }
    let e = RecognitionConfusion::from_csv(CONFUSION_CSV, "external_view", "effects").unwrap_err();
    assert!(
        e.contains("no row for condition `external_view`, evidence `effects`"),
        "{e}"
    );
}

#[test]
fn confusion_errors_only_hit_primitives_the_recogniser_confuses() {
    let tensor = s1_tensor_json();
    let mut inputs = learning_inputs(&tensor);
    inputs.push(("confusion", vec![CONFUSION_CSV.as_bytes().to_vec()]));
    let demos = demos();
    let task = task();
    let sets = demos.optimal_sets();
    // States where every optimal action is a touch, and states where some are.
    let touch = |a: &usize| task.primitives()[task.actions()[*a].primitive].name == "Touch";
    let (mut only, mut some) = (0, 0);
    for set in sets.sets.iter().flatten() {
        if set.iter().all(touch) {
            only += 1;
        } else if set.iter().any(touch) {
            some += 1;
        }
    }
    for seed in 0..5 {
        let out = run_kind(
            &Fig9Trial,
            seed,
            &json!({"error_rate": 1.0, "trial": 0, "steps": 300, "error_model": "confusion"}),
            &inputs,
        )
        .unwrap();
        let t: TrialResult = serde_json::from_slice(&out.outputs["result"]).unwrap();
        assert_eq!(t.error_model, ErrorModelKind::Confusion);
        // Three passes: every touch is replaced, nothing else is.
        assert!(
            (3 * only..=3 * (only + some)).contains(&t.recognition_errors),
            "seed {seed}: {} errors, {only} touch-only and {some} mixed states",
            t.recognition_errors
        );
        let json = std::str::from_utf8(&out.outputs["result"]).unwrap();
        assert!(json.contains("\"error_model\":\"confusion\""), "{json}");
    }
    // The uniform model's files do not mention the model (unchanged by its introduction).
    let out = run_kind(
        &Fig9Trial,
        1,
        &json!({"error_rate": 0.1, "trial": 0, "steps": 300}),
        &learning_inputs(&tensor),
    )
    .unwrap();
    assert!(
        !std::str::from_utf8(&out.outputs["result"])
            .unwrap()
            .contains("error_model")
    );
    // Mismatched wiring is named both ways.
    let e = run_kind(
        &Fig9Trial,
        1,
        &json!({"error_rate": 0.1, "trial": 0, "error_model": "confusion"}),
        &learning_inputs(&tensor),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("input `confusion` (recognition.confusion) is not connected"),
        "{e}"
    );
    let e = run_kind(
        &Fig9Trial,
        1,
        &json!({"error_rate": 0.1, "trial": 0}),
        &inputs,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("param `error_model` is uniform"), "{e}");
}

#[test]
fn fig9_models_puts_both_curves_side_by_side() {
    let uniform: Vec<Vec<u8>> = [result(0.1, 0), result(0.1, 3)]
        .iter()
        .map(|t| serde_json::to_vec(t).unwrap())
        .collect();
    let confusion: Vec<Vec<u8>> = [result(0.1, 3), result(0.1, 6)]
        .iter()
        .map(|t| {
            let mut t = t.clone();
            t.error_model = ErrorModelKind::Confusion;
            serde_json::to_vec(&t).unwrap()
        })
        .collect();
    let run = |u: Vec<Vec<u8>>, c: Vec<Vec<u8>>| {
        run_kind(
            &Fig9Models,
            1,
            &json!({}),
            &[
                ("uniform", u),
                ("confusion", c),
                ("paper", vec![PAPER_YAML.as_bytes().to_vec()]),
            ],
        )
    };
    let out = run(uniform.clone(), confusion.clone()).unwrap();
    let s: Fig9ModelsSummary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    let u = s.model(ErrorModelKind::Uniform).unwrap();
    let c = s.model(ErrorModelKind::Confusion).unwrap();
    // 0 and 20 % -> mean 10; 20 and 40 % -> mean 30; sd sqrt(200) both, s.e. 10.
    assert!((u.rates[0].mean - 10.0).abs() < 1e-12 && (c.rates[0].mean - 30.0).abs() < 1e-12);
    assert!((u.worst_mean_within - 10.0).abs() < 1e-12);
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(
        md.contains("10.00 ± 10.00") && md.contains("30.00 ± 10.00"),
        "{md}"
    );
    let svg = std::str::from_utf8(&out.outputs["svg"]).unwrap();
    assert!(svg.contains("uniform: any other action") && svg.contains("confusion:"));
    // Trials of the wrong model in an input are refused.
    let e = run(confusion, uniform).unwrap_err().to_string();
    assert!(
        e.contains("used error model `confusion`, expected `uniform`"),
        "{e}"
    );
}
