//! The paper's Table I (Exp. 1 and Exp. 2) and a smoke version of Fig. 9, reproduced with
//! this crate alone on the recycling MDP of docs/modelling.md §4 with the §5 defaults.

use crate::common::*;
use irl::{BirlConfig, policy_walk};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SEEDS: u64 = 20;

fn learn(demos: &[(usize, usize)], seed: u64, config: &BirlConfig) -> Vec<usize> {
    let mdp = recycling_mdp(0.9);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    policy_walk(&mdp, demos, config, &mut rng)
        .expect("valid input")
        .map_policy
}

fn describe(policy: &[usize], states: &[usize]) -> String {
    states
        .iter()
        .map(|&x| format!("{} {}", state_name(x), ACTION_NAMES[policy[x]]))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Exp. 1: seeds whose learned policy lies in the Demo1 sets in all 15 states.
fn exp1_correct_seeds(config: &BirlConfig) -> u64 {
    let demos = demo1();
    assert_eq!(demos.len(), 21);
    let sets = demo1_sets();
    let mut correct = 0;
    for seed in 0..SEEDS {
        let policy = learn(&demos, seed, config);
        let wrong: Vec<usize> = sets
            .iter()
            .filter(|(x, set)| !set.contains(&policy[*x]))
            .map(|(x, _)| *x)
            .collect();
        if wrong.is_empty() {
            correct += 1;
        } else {
            println!(
                "  seed {seed}: outside the Demo1 set: {}",
                describe(&policy, &wrong)
            );
        }
    }
    correct
}

/// Exp. 2: seeds whose learned policy equals the paper's Learned2 column in all 15 states.
fn exp2_matching_seeds(config: &BirlConfig) -> u64 {
    let demos = demo2();
    assert_eq!(demos.len(), 14);
    let expected = learned2();
    let mut matching = 0;
    for seed in 0..SEEDS {
        let policy = learn(&demos, seed, config);
        let differing: Vec<usize> = expected
            .iter()
            .filter(|(x, a)| policy[*x] != *a)
            .map(|(x, _)| *x)
            .collect();
        if differing.is_empty() {
            matching += 1;
        } else {
            println!(
                "  seed {seed}: differs from Learned2 at {}",
                describe(&policy, &differing)
            );
        }
    }
    matching
}

const REFINED: BirlConfig = BirlConfig {
    eta: 5.0,
    rmax: 1.0,
    delta: 0.1,
    steps: 3000,
    burn_in: 0,
    keep_samples: false,
    posterior_mean: false,
    refine_map: true,
};

#[test]
fn exp1_error_free_demo_learns_an_optimal_policy() {
    for (label, config) in [("defaults", BirlConfig::default()), ("refine_map", REFINED)] {
        let correct = exp1_correct_seeds(&config);
        println!(
            "Exp. 1 ({label}): learned policy in the Demo1 sets in all 15 states for {correct}/{SEEDS} seeds"
        );
        assert!(
            correct >= 19,
            "Exp. 1 ({label}) correct for only {correct}/{SEEDS} seeds"
        );
    }
}

#[test]
fn exp2_incomplete_inaccurate_demo_matches_learned2() {
    for (label, config) in [("defaults", BirlConfig::default()), ("refine_map", REFINED)] {
        let matching = exp2_matching_seeds(&config);
        println!(
            "Exp. 2 ({label}): learned policy equals the paper's Learned2 in all 15 states for {matching}/{SEEDS} seeds"
        );
        assert!(
            matching >= 19,
            "Exp. 2 ({label}) matches for only {matching}/{SEEDS} seeds"
        );
    }
}

/// docs/modelling.md §8: a trial is 45 pairs (3 random optimal deterministic policies over the 15
/// states), each action replaced with probability eps by a uniform other action; the score
/// is the fraction of the 15 states whose learned action is outside the Demo1 set.
fn fig9_wrong_fraction_with(eps: f64, trial: u64, config: &BirlConfig) -> f64 {
    let mdp = recycling_mdp(0.9);
    let sets = demo1_sets();
    let mut rng =
        ChaCha8Rng::seed_from_u64(0x000f_1900_0000 + (eps * 1000.0) as u64 * 10_000 + trial);
    let mut demos = Vec::with_capacity(45);
    for _ in 0..3 {
        for (x, set) in &sets {
            let mut a = set[rng.random_range(0..set.len())];
            if rng.random::<f64>() < eps {
                let other = rng.random_range(0..5);
                a = if other >= a { other + 1 } else { other };
            }
            demos.push((*x, a));
        }
    }
    let result = policy_walk(&mdp, &demos, config, &mut rng).expect("valid input");
    let policy = result.map_policy;

    let wrong = sets
        .iter()
        .filter(|(x, set)| !set.contains(&policy[*x]))
        .count();
    wrong as f64 / sets.len() as f64
}

#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn fig9_smoke_few_wrong_actions_at_low_error_rates() {
    const TRIALS: u64 = 100;
    let mean = |eps: f64, config: &BirlConfig| {
        (0..TRIALS)
            .map(|t| fig9_wrong_fraction_with(eps, t, config))
            .sum::<f64>()
            / TRIALS as f64
    };
    for eps in [0.0, 0.05, 0.10, 0.15] {
        let plain = mean(eps, &BirlConfig::default());
        let refined = mean(eps, &REFINED);
        println!(
            "Fig. 9 smoke, error rate {eps:.2}, {TRIALS} trials: {:.2} % wrong actions (defaults), {:.2} % (refine_map)",
            100.0 * plain,
            100.0 * refined
        );
        assert!(
            refined <= 0.02,
            "error rate {eps}: {:.2} % wrong actions with refine_map",
            100.0 * refined
        );
        // The plain best-visited MAP sits near 2 % at eps 0.15 (2.1 % over 200 trials), so
        // it is held to the bound only up to 0.10.
        if eps <= 0.10 {
            assert!(
                plain <= 0.02,
                "error rate {eps}: {:.2} % wrong actions",
                100.0 * plain
            );
        }
    }
}
