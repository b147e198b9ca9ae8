//! The paper's Table I (Exp. 1 and Exp. 2) and a smoke version of Fig. 9, reproduced with
//! this crate alone on the recycling MDP of domain.md §3 with the §4.4 defaults.

mod common;

use common::*;
use irl::{BirlConfig, policy_walk};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SEEDS: u64 = 20;

fn learn(demos: &[(usize, usize)], seed: u64) -> Vec<usize> {
    let mdp = recycling_mdp(0.9);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    policy_walk(&mdp, demos, &BirlConfig::default(), &mut rng)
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

#[test]
fn exp1_error_free_demo_learns_an_optimal_policy() {
    let demos = demo1();
    assert_eq!(demos.len(), 21);
    let sets = demo1_sets();
    let mut correct = 0;
    for seed in 0..SEEDS {
        let policy = learn(&demos, seed);
        let wrong: Vec<usize> = sets
            .iter()
            .filter(|(x, set)| !set.contains(&policy[*x]))
            .map(|(x, _)| *x)
            .collect();
        if wrong.is_empty() {
            correct += 1;
        } else {
            println!(
                "seed {seed}: outside the Demo1 set: {}",
                describe(&policy, &wrong)
            );
        }
    }
    println!(
        "Exp. 1: learned policy in the Demo1 sets in all 15 states for {correct}/{SEEDS} seeds"
    );
    assert!(
        correct >= 19,
        "Exp. 1 correct for only {correct}/{SEEDS} seeds"
    );
}

#[test]
fn exp2_incomplete_inaccurate_demo_matches_learned2() {
    let demos = demo2();
    assert_eq!(demos.len(), 14);
    let expected = learned2();
    let mut matching = 0;
    for seed in 0..SEEDS {
        let policy = learn(&demos, seed);
        let differing: Vec<usize> = expected
            .iter()
            .filter(|(x, a)| policy[*x] != *a)
            .map(|(x, _)| *x)
            .collect();
        if differing.is_empty() {
            matching += 1;
        } else {
            println!(
                "seed {seed}: differs from Learned2 at {}",
                describe(&policy, &differing)
            );
        }
    }
    println!(
        "Exp. 2: learned policy equals the paper's Learned2 in all 15 states for {matching}/{SEEDS} seeds"
    );
    assert!(
        matching >= 19,
        "Exp. 2 matches for only {matching}/{SEEDS} seeds"
    );
}

/// domain.md §5.2: a trial is 45 pairs (3 random optimal deterministic policies over the 15
/// states), each action replaced with probability eps by a uniform other action; the score
/// is the fraction of the 15 states whose learned action is outside the Demo1 set.
fn fig9_wrong_fraction(eps: f64, trial: u64) -> f64 {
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
    let policy = policy_walk(&mdp, &demos, &BirlConfig::default(), &mut rng)
        .expect("valid input")
        .map_policy;
    let wrong = sets
        .iter()
        .filter(|(x, set)| !set.contains(&policy[*x]))
        .count();
    wrong as f64 / sets.len() as f64
}

#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn fig9_smoke_few_wrong_actions_at_low_error_rates() {
    const TRIALS: u64 = 40;
    for eps in [0.0, 0.05, 0.10, 0.15] {
        let mean = (0..TRIALS)
            .map(|t| fig9_wrong_fraction(eps, t))
            .sum::<f64>()
            / TRIALS as f64;
        println!(
            "Fig. 9 smoke: error rate {eps:.2}: {:.2} % wrong actions ({TRIALS} trials)",
            100.0 * mean
        );
        assert!(
            mean <= 0.02,
            "error rate {eps}: {:.2} % wrong actions",
            100.0 * mean
        );
    }
}
