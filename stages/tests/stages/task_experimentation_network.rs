//! `experimentation_network_run` and `experimentation_compare` through the stage API on S1
//! fitted to the Baltazar counts: at level 0 the robot's network is the learned one, so its
//! first policy is BIRL's on the tensor `extract_transitions` gives (recomputed here) and its
//! model error is the true world's quirk; acting adds trials; the comparison's averages are
//! checked by hand.

use crate::task_common::*;
use engine::kind::testing::run_kind;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use stages::task::common::{BirlSettings, learn, mdp_of};
use stages::task::experimentation::RunResult;
use stages::task::experimentation_compare::{CompareSummary, ExperimentationCompare};
use stages::task::experimentation_network::{ExperimentationNetworkRun, NetworkRunResult};
use taskmodel::{TransitionTensor, true_world};

/// The Baltazar table of the synthetic trials (`Exp` numbered from 1).
fn trials_tsv() -> Vec<u8> {
    let data = synthetic_trials();
    let mut out = String::from("Exp");
    for v in data.variables() {
        out.push('\t');
        out.push_str(&v.name);
    }
    out.push('\n');
    for r in 0..data.n_rows() {
        out.push_str(&(r + 1).to_string());
        for (j, v) in data.variables().iter().enumerate() {
            out.push('\t');
            out.push_str(&v.states[data.value(r, j)]);
        }
        out.push('\n');
    }
    out.into_bytes()
}

fn inputs(tensor: &[u8]) -> Vec<(&'static str, Vec<Vec<u8>>)> {
    let mut i = learning_inputs(tensor);
    i.push(("network", vec![s1_network_json()]));
    i.push(("trials", vec![trials_tsv()]));
    i
}

#[test]
fn at_level_0_the_network_run_starts_from_birl_on_the_extracted_model_and_learns_by_acting() {
    let tensor = s1_tensor_json();
    let seed = 77;
    let params = json!({"level": 0.0, "repetition": 0, "episodes": 15, "steps": 600, "eta": 3});
    let out = run_kind(&ExperimentationNetworkRun, seed, &params, &inputs(&tensor)).unwrap();
    let r: NetworkRunResult = serde_json::from_slice(&out.outputs["result"]).unwrap();
    assert_eq!((r.run.correct.len(), r.run.actions.len()), (16, 15));
    assert_eq!(r.network_trials, 254);
    assert!(r.trials_added > 0 && r.trials_added <= r.run.actions.iter().sum::<usize>());
    assert!(r.extractions >= 1 && r.extractions <= 15);

    // Episode 0 by hand: BIRL on the tensor extracted from the learned network.
    let task = task();
    let model = TransitionTensor::from_json(std::str::from_utf8(&tensor).unwrap()).unwrap();
    let stream = |n: &str| ChaCha8Rng::seed_from_u64(engine::base::seed::derive(seed, n));
    let settings = BirlSettings {
        eta: 3.0,
        steps: 600,
        ..BirlSettings::default()
    };
    let pairs = demos().pairs("Demo1").unwrap();
    let l = learn(
        &mdp_of(&model, 0.9).unwrap(),
        &pairs,
        &settings,
        0.0,
        &mut stream("birl"),
    )
    .unwrap();
    let truth = demos().optimal_sets();
    let correct = (0..17)
        .filter(|&x| truth.sets[x].is_some() && truth.contains(x, l.policy[x]))
        .count();
    assert_eq!(r.run.correct[0], correct);
    // The model error at level 0 is the quirk: the largest |P - P_true| of the tensor.
    let world = true_world(&task, &model).unwrap();
    let quirk = model
        .p
        .iter()
        .flatten()
        .flatten()
        .zip(world.p.iter().flatten().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        (r.run.model_error - quirk).abs() < 1e-12,
        "{} vs {quirk}",
        r.run.model_error
    );

    let again = run_kind(&ExperimentationNetworkRun, seed, &params, &inputs(&tensor)).unwrap();
    assert_eq!(again.outputs, out.outputs);
    let e = run_kind(
        &ExperimentationNetworkRun,
        1,
        &json!({"level": 2.0, "repetition": 0}),
        &inputs(&tensor),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("level"), "{e}");
}

fn run(level: f64, rep: usize, correct: Vec<usize>, loss: Vec<f64>) -> RunResult {
    RunResult {
        level,
        repetition: rep,
        scored: 15,
        actions: vec![2; correct.len() - 1],
        correct,
        value_loss: loss,
        model_error: 0.5,
        demonstration: "Demo1".into(),
        max_steps: 10,
        epsilon: 0.1,
        prior_strength: 5.0,
    }
}

#[test]
fn the_comparison_averages_each_variant_per_level() {
    let counts = [
        run(1.0, 0, vec![13, 15], vec![0.4, 0.0]),
        run(1.0, 1, vec![15, 14], vec![0.0, 0.2]),
    ];
    let network = [
        (run(1.0, 0, vec![14, 15], vec![0.3, 0.1]), 7),
        (run(1.0, 1, vec![14, 15], vec![0.5, 0.1]), 9),
    ];
    let counts: Vec<Vec<u8>> = counts
        .iter()
        .map(|r| serde_json::to_vec(r).unwrap())
        .collect();
    let network: Vec<Vec<u8>> = network
        .iter()
        .map(|(r, trials)| {
            serde_json::to_vec(&NetworkRunResult {
                run: r.clone(),
                network_trials: 254,
                trials_added: *trials,
                unperceived: 0,
                extractions: 1,
                extract_every: 1,
            })
            .unwrap()
        })
        .collect();
    let out = run_kind(
        &ExperimentationCompare,
        1,
        &json!({}),
        &[("counts", counts), ("network", network)],
    )
    .unwrap();
    let s: CompareSummary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    let (c, n) = (&s.variants[0], &s.variants[1]);
    assert_eq!(
        (c.name.as_str(), n.name.as_str()),
        ("count model", "affordance network")
    );
    assert_eq!(c.levels[0].mean_correct, vec![14.0, 14.5]);
    assert!((n.levels[0].mean_value_loss[0] - 0.4).abs() < 1e-15);
    assert!((n.levels[0].mean_loss_change + 0.3).abs() < 1e-15);
    assert_eq!(n.trials_added, vec![8.0]);
    assert_eq!(n.levels[0].all_correct, vec![0.0, 1.0]);
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(
        md.contains("affordance network, level 1 (8 trials added per run)"),
        "{md}"
    );
    assert!(md.contains("| count model"), "{md}");
    assert!(out.outputs["loss_png"].starts_with(b"\x89PNG"));
}
