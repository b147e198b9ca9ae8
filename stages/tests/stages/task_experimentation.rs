//! `experimentation_run` and `experimentation` through the stage API on the model of S1
//! fitted to the Baltazar counts: the run's first scores are those of BIRL's policy on the
//! perturbed model, recomputed here with value iteration and iterative policy evaluation
//! (not the stage's LU solves); the averages per level are checked by hand; runs with other
//! settings are refused.

use crate::task_common::*;
use engine::kind::testing::run_kind;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use stages::task::common::{BirlSettings, learn, mdp_of};
use stages::task::experimentation::{
    Experimentation, ExperimentationRun, ExperimentationSummary, RunResult,
};
use taskmodel::{TransitionTensor, perturb_model, true_world};

/// V^π by iterating the fixed policy's Bellman operator.
fn evaluate(world: &TransitionTensor, policy: &[usize], r: &[f64], gamma: f64) -> Vec<f64> {
    let mut v = vec![0.0; r.len()];
    for _ in 0..2000 {
        v = (0..r.len())
            .map(|x| {
                r[x] + gamma
                    * world.p[policy[x]][x]
                        .iter()
                        .zip(&v)
                        .map(|(p, v)| p * v)
                        .sum::<f64>()
            })
            .collect();
    }
    v
}

#[test]
fn a_run_starts_from_birl_on_the_perturbed_model_and_scores_it_in_the_true_world() {
    let tensor = s1_tensor_json();
    let seed = 77;
    let params = json!({"level": 0.5, "repetition": 0, "episodes": 30, "steps": 600, "eta": 3});
    let out = run_kind(
        &ExperimentationRun,
        seed,
        &params,
        &learning_inputs(&tensor),
    )
    .unwrap();
    let r: RunResult = serde_json::from_slice(&out.outputs["result"]).unwrap();
    assert_eq!(
        (r.correct.len(), r.value_loss.len(), r.actions.len()),
        (31, 31, 30)
    );
    assert!(r.actions.iter().all(|&a| a <= 10));

    // Recompute episode 0 independently of the stage's scoring.
    let task = task();
    let demos = demos();
    let model = TransitionTensor::from_json(std::str::from_utf8(&tensor).unwrap()).unwrap();
    let stream = |n: &str| ChaCha8Rng::seed_from_u64(engine::base::seed::derive(seed, n));
    let robot = perturb_model(&task, &model, 0.5, &mut stream("perturbation")).unwrap();
    let settings = BirlSettings {
        eta: 3.0,
        steps: 600,
        ..BirlSettings::default()
    };
    let pairs = demos.pairs("Demo1").unwrap();
    let l = learn(
        &mdp_of(&robot, 0.9).unwrap(),
        &pairs,
        &settings,
        0.0,
        &mut stream("birl"),
    )
    .unwrap();
    let truth = demos.optimal_sets();
    let scored: Vec<usize> = (0..17).filter(|&x| truth.sets[x].is_some()).collect();
    let correct = scored
        .iter()
        .filter(|&&x| truth.contains(x, l.policy[x]))
        .count();
    assert_eq!(r.correct[0], correct);
    let world = true_world(&task, &model).unwrap();
    let best = mdp_of(&world, 0.9)
        .unwrap()
        .value_iteration(&l.reward, 1e-12, 100_000)
        .unwrap();
    let mine = evaluate(&world, &l.policy, &l.reward, 0.9);
    let loss: f64 = scored
        .iter()
        .map(|&x| (best.values[x] - mine[x]).max(0.0))
        .sum::<f64>()
        / 15.0;
    assert!(
        (r.value_loss[0] - loss).abs() < 1e-8,
        "{} vs {loss}",
        r.value_loss[0]
    );
    assert!(r.model_error > 0.0);

    let again = run_kind(
        &ExperimentationRun,
        seed,
        &params,
        &learning_inputs(&tensor),
    )
    .unwrap();
    assert_eq!(again.outputs, out.outputs);
    let e = run_kind(
        &ExperimentationRun,
        1,
        &json!({"level": 2.0, "repetition": 0}),
        &learning_inputs(&tensor),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("param `level`") && e.contains("[0, 1]"), "{e}");
}

fn run(level: f64, rep: usize, correct: Vec<usize>, loss: Vec<f64>) -> Vec<u8> {
    serde_json::to_vec(&RunResult {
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
    })
    .unwrap()
}

#[test]
fn the_curves_are_means_over_the_runs_of_each_level() {
    let runs = vec![
        run(0.5, 0, vec![13, 15], vec![0.4, 0.0]),
        run(0.0, 0, vec![15, 15], vec![0.0, 0.0]),
        run(0.5, 1, vec![15, 14], vec![0.0, 0.2]),
    ];
    let out = run_kind(
        &Experimentation,
        1,
        &json!({"table_episodes": [0, 1]}),
        &[("runs", runs)],
    )
    .unwrap();
    let s: ExperimentationSummary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    assert_eq!(s.episodes, 1);
    assert_eq!(s.levels.len(), 2);
    let half = &s.levels[1];
    assert_eq!((half.level, half.runs), (0.5, 2));
    assert_eq!(half.mean_correct, vec![14.0, 14.5]);
    assert_eq!(half.all_correct, vec![0.5, 0.5]);
    assert!((half.mean_value_loss[0] - 0.2).abs() < 1e-15);
    assert!((half.mean_value_loss[1] - 0.1).abs() < 1e-15);
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(md.contains("Beyond what the paper reports"), "{md}");
    assert!(out.outputs["correct_png"].starts_with(b"\x89PNG"));

    let mut other: RunResult =
        serde_json::from_slice(&run(0.0, 1, vec![15, 15], vec![0.0, 0.0])).unwrap();
    other.epsilon = 0.3;
    let runs = vec![
        run(0.0, 0, vec![15, 15], vec![0.0, 0.0]),
        serde_json::to_vec(&other).unwrap(),
    ];
    let e = run_kind(&Experimentation, 1, &json!({}), &[("runs", runs)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("other settings than the first run"), "{e}");
}
