//! PolicyWalk checks: the cached sampler follows the plain algorithm step by step, its visit
//! frequencies match a posterior enumerated exactly over the whole reward grid, and its
//! inputs are validated.

use crate::common::*;
use irl::{BirlConfig, BirlError, Mdp, log_likelihood, policy_walk, reference_policy_walk, walk};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn config(steps: usize) -> BirlConfig {
    BirlConfig {
        steps,
        keep_samples: true,
        posterior_mean: true,
        ..BirlConfig::default()
    }
}

/// Runs both samplers from the same seed and asserts they visited the same rewards.
fn assert_same_walk(mdp: &Mdp, demos: &[(usize, usize)], cfg: &BirlConfig, seed: u64) {
    let fast = policy_walk(mdp, demos, cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let slow =
        reference_policy_walk(mdp, demos, cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let (fs, ss) = (
        fast.samples.as_ref().unwrap(),
        slow.samples.as_ref().unwrap(),
    );
    assert_eq!(fs.len(), cfg.steps);
    for step in 0..fs.len() {
        if fs.get(step) != ss.get(step) {
            for s in step.saturating_sub(3)..=step {
                eprintln!("{s}: {:?} {:?}", fs.get(s), ss.get(s));
            }
        }
        assert_eq!(
            fs.get(step),
            ss.get(step),
            "samplers diverge at step {step}"
        );
    }
    assert_eq!(fast.map_reward, slow.map_reward);
    assert_eq!(fast.map_policy, slow.map_policy);
    assert_eq!(fast.map_log_likelihood, slow.map_log_likelihood);
    assert_eq!(fast.stats.accepted, slow.stats.accepted);
    assert_eq!(fast.stats.out_of_box, slow.stats.out_of_box);
    assert_eq!(fast.posterior_mean, slow.posterior_mean);
    // The MAP's likelihood is the best of the visited ones.
    let visited_best = fs
        .iter()
        .map(|r| log_likelihood(mdp, r, demos, cfg.eta).unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(fast.map_log_likelihood >= visited_best - 1e-9);
}

#[test]
fn fast_sampler_follows_reference_on_recycling_demos() {
    let steps = if cfg!(debug_assertions) { 800 } else { 3000 };
    let mdp = recycling_mdp(0.9);
    assert_same_walk(&mdp, &demo1(), &config(steps), 1);
    assert_same_walk(&mdp, &demo2(), &config(steps), 2);
    let refined = BirlConfig {
        refine_map: true,
        ..config(steps)
    };
    assert_same_walk(&mdp, &demo2(), &refined, 3);
}

/// The fixture of the speed bench (recycling MDP, Demo1 and Demo2): the fast sampler's chain
/// is the reference sampler's, state by state, on several seeds.
#[test]
fn fast_sampler_follows_reference_on_several_seeds() {
    let steps = if cfg!(debug_assertions) { 500 } else { 3000 };
    let mdp = recycling_mdp(0.9);
    for seed in [4, 5, 13, 21, 2007] {
        assert_same_walk(&mdp, &demo1(), &config(steps), seed);
        assert_same_walk(&mdp, &demo2(), &config(steps), seed + 1);
    }
}

/// A long chain on the benchmark shape (dense random 17 x 6 MDP): policy changes in
/// about a quarter of the steps, so this exercises hundreds of low-rank cache updates and
/// periodic rebuilds; the fast sampler must still follow the reference exactly.
#[test]
fn fast_sampler_follows_reference_through_many_policy_changes() {
    let steps = if cfg!(debug_assertions) { 3000 } else { 30_000 };
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mdp = random_mdp(17, 6, 0.9, &mut rng);
    let demos = random_demos(17, 6, 45, &mut rng);
    let result = policy_walk(
        &mdp,
        &demos,
        &config(steps),
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    assert!(
        result.stats.policy_changes > steps / 10,
        "{:?}",
        result.stats
    );
    assert_same_walk(&mdp, &demos, &config(steps), 1);
}

/// With `refine_map` the MAP is a local maximum over grid neighbours and at least as likely
/// as the best visited reward.
#[test]
fn refined_map_is_a_local_maximum() {
    let mdp = recycling_mdp(0.9);
    let demos = demo2();
    let seeds = if cfg!(debug_assertions) { 1 } else { 3 };
    for seed in 0..seeds {
        let plain = policy_walk(
            &mdp,
            &demos,
            &config(3000),
            &mut ChaCha8Rng::seed_from_u64(seed),
        )
        .unwrap();
        let cfg = BirlConfig {
            refine_map: true,
            ..config(3000)
        };
        let refined =
            policy_walk(&mdp, &demos, &cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        assert!(refined.map_log_likelihood >= plain.map_log_likelihood);
        for x in 0..mdp.n_states() {
            for d in [0.1, -0.1] {
                let mut r = refined.map_reward.clone();
                r[x] += d;
                if r[x].abs() > 1.0 + 1e-9 {
                    continue;
                }
                let ll = log_likelihood(&mdp, &r, &demos, 5.0).unwrap();
                assert!(
                    ll <= refined.map_log_likelihood + 1e-8,
                    "seed {seed}: moving r[{x}] by {d} improves {} to {ll}",
                    refined.map_log_likelihood
                );
            }
        }
    }
}

/// One walk gives `policy_walk`'s result under both `refine_map` settings, whichever the
/// walk was started with, and leaves the random stream where `policy_walk` leaves it.
#[test]
fn one_walk_serves_both_refine_settings() {
    let mdp = recycling_mdp(0.9);
    let mut moved = false;
    for (demos, seed) in [(demo1(), 0), (demo2(), 1), (demo2(), 2)] {
        for start_refined in [false, true] {
            let cfg = BirlConfig {
                refine_map: start_refined,
                ..config(3000)
            };
            let mut stream = ChaCha8Rng::seed_from_u64(seed);
            let w = walk(&mdp, &demos, &cfg, &mut stream).unwrap();
            for refine_map in [false, true] {
                let direct_cfg = BirlConfig {
                    refine_map,
                    ..cfg.clone()
                };
                let mut direct_stream = ChaCha8Rng::seed_from_u64(seed);
                let direct = policy_walk(&mdp, &demos, &direct_cfg, &mut direct_stream).unwrap();
                assert_eq!(w.result(&mdp, &demos, refine_map).unwrap(), direct);
                assert_eq!(
                    stream.clone().random::<u64>(),
                    direct_stream.random::<u64>(),
                    "the stream continues where policy_walk leaves it"
                );
            }
        }
        let plain = w_result(&mdp, &demos, seed, false);
        let refined = w_result(&mdp, &demos, seed, true);
        assert!(refined.map_log_likelihood >= plain.map_log_likelihood);
        moved |= refined.map_reward != plain.map_reward;
    }
    // Otherwise the test would not show that the refinement is applied after the walk.
    assert!(moved, "the climb moves the MAP for some seed");
}

fn w_result(mdp: &Mdp, demos: &[(usize, usize)], seed: u64, refine_map: bool) -> irl::BirlResult {
    walk(
        mdp,
        demos,
        &config(3000),
        &mut ChaCha8Rng::seed_from_u64(seed),
    )
    .unwrap()
    .into_result(mdp, demos, refine_map)
    .unwrap()
}

proptest! {
    #![proptest_config(proptest_cases(48, 256))]
    #[test]
    fn fast_sampler_follows_reference_on_random_mdps(
        n_states in 1usize..7,
        n_actions in 1usize..5,
        gamma in 0.0f64..0.95,
        n_pairs in 0usize..20,
        eta in 0.5f64..20.0,
        refine_map in any::<bool>(),
        seed in 0u64..1_000_000,
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mdp = random_mdp(n_states, n_actions, gamma, &mut rng);
        let demos = random_demos(n_states, n_actions, n_pairs, &mut rng);
        let cfg = BirlConfig { eta, delta: 0.25, refine_map, ..config(400) };
        assert_same_walk(&mdp, &demos, &cfg, seed);
    }
}

#[test]
fn same_seed_same_result_and_mean_matches_samples() {
    let mdp = recycling_mdp(0.9);
    let cfg = BirlConfig {
        burn_in: 500,
        ..config(2000)
    };
    let a = policy_walk(&mdp, &demo1(), &cfg, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let b = policy_walk(&mdp, &demo1(), &cfg, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    assert_eq!(a, b);
    let samples = a.samples.as_ref().unwrap();
    assert_eq!(samples.len(), 1500);
    let mean = a.posterior_mean.as_ref().unwrap();
    for x in 0..mdp.n_states() {
        let direct = samples.iter().map(|r| r[x]).sum::<f64>() / samples.len() as f64;
        assert!((direct - mean[x]).abs() < 1e-12);
    }
    assert!(a.acceptance_rate > 0.0 && a.acceptance_rate < 1.0);
    assert_eq!(a.stats.proposals, 2000);
    // Rewards stay on the grid inside the box.
    for r in samples.iter() {
        for &v in r {
            assert!(v.abs() <= 1.0 + 1e-12);
            assert!((v / 0.1 - (v / 0.1).round()).abs() < 1e-9);
        }
    }
}

/// A 3-state, 2-action MDP; rewards on {-1, -0.5, 0, 0.5, 1}^3 (125 points).
pub(crate) fn tiny_mdp() -> Mdp {
    Mdp::new(
        0.8,
        vec![
            vec![
                vec![0.7, 0.2, 0.1],
                vec![0.1, 0.6, 0.3],
                vec![0.0, 0.1, 0.9],
            ],
            vec![
                vec![0.1, 0.8, 0.1],
                vec![0.5, 0.0, 0.5],
                vec![0.3, 0.3, 0.4],
            ],
        ],
    )
    .unwrap()
}

/// The exact posterior over the grid: Q* by value iteration (not the sampler's policy
/// iteration), softmax likelihood written out here, normalised over every grid point.
pub(crate) fn exact_posterior(
    mdp: &Mdp,
    demos: &[(usize, usize)],
    eta: f64,
    values: &[f64],
) -> Vec<f64> {
    let n = mdp.n_states();
    let points = values.len().pow(n as u32);
    let mut log_post = Vec::with_capacity(points);
    for index in 0..points {
        let r: Vec<f64> = (0..n)
            .map(|x| values[index / values.len().pow(x as u32) % values.len()])
            .collect();
        let q = mdp.value_iteration(&r, 1e-12, 100_000).unwrap().q;
        let mut ll = 0.0;
        for &(x, a) in demos {
            let z: f64 = q.row(x).iter().map(|v| (eta * v).exp()).sum();
            ll += eta * q.get(x, a) - z.ln();
        }
        log_post.push(ll);
    }
    let top = log_post.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let weights: Vec<f64> = log_post.iter().map(|l| (l - top).exp()).collect();
    let total: f64 = weights.iter().sum();
    weights.into_iter().map(|w| w / total).collect()
}

/// Index of a grid reward in the enumeration order of [`exact_posterior`].
pub(crate) fn grid_index(r: &[f64], values: &[f64]) -> usize {
    r.iter()
        .enumerate()
        .map(|(x, v)| {
            let k = values
                .iter()
                .position(|w| (w - v).abs() < 1e-9)
                .expect("reward on the grid");
            k * values.len().pow(x as u32)
        })
        .sum()
}

fn visit_frequencies(result: &irl::BirlResult, values: &[f64]) -> Vec<f64> {
    let samples = result.samples.as_ref().unwrap();
    let mut counts = vec![0usize; values.len().pow(samples.n_states() as u32)];
    for r in samples.iter() {
        counts[grid_index(r, values)] += 1;
    }
    counts
        .into_iter()
        .map(|c| c as f64 / samples.len() as f64)
        .collect()
}

pub(crate) fn total_variation(p: &[f64], q: &[f64]) -> f64 {
    0.5 * p.iter().zip(q).map(|(a, b)| (a - b).abs()).sum::<f64>()
}

fn check_against_exact(delta: f64, steps: usize, seed: u64) -> f64 {
    let mdp = tiny_mdp();
    let demos = [(0, 1), (0, 1), (1, 0), (2, 1), (1, 1)];
    let eta = 3.0;
    let k_max = (1.0 / delta).round() as i32;
    let values: Vec<f64> = (-k_max..=k_max).map(|k| f64::from(k) * delta).collect();
    let exact = exact_posterior(&mdp, &demos, eta, &values);
    let cfg = BirlConfig {
        eta,
        delta,
        steps,
        burn_in: 1000,
        keep_samples: true,
        ..BirlConfig::default()
    };
    let result = policy_walk(&mdp, &demos, &cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let tv = total_variation(&visit_frequencies(&result, &values), &exact);
    // Under the flat prior the MAP is the most likely grid point, which a long chain visits.
    let best = exact.iter().copied().fold(0.0, f64::max);
    let map = exact[grid_index(&result.map_reward, &values)];
    assert!(
        (map - best).abs() <= 1e-9 * best,
        "MAP posterior {map}, best {best}"
    );
    println!(
        "delta {delta}: {} grid points, {steps} steps, TV = {tv:.4}",
        values.len().pow(3)
    );
    tv
}

#[test]
fn visit_frequencies_match_exact_posterior_coarse_grid() {
    // 27 grid points.
    let tv = check_against_exact(1.0, 200_000, 3);
    assert!(tv < 0.03, "total variation {tv}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn visit_frequencies_match_exact_posterior_finer_grid() {
    // 125 grid points.
    let tv = check_against_exact(0.5, 2_000_000, 4);
    assert!(tv < 0.03, "total variation {tv}");
}

#[test]
fn demonstration_and_config_errors_are_clear() {
    let mdp = tiny_mdp();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let err = policy_walk(
        &mdp,
        &[(0, 0), (1, 1), (2, 0), (1, 7)],
        &BirlConfig::default(),
        &mut rng,
    )
    .unwrap_err();
    assert_eq!(
        err,
        BirlError::DemoAction {
            pair: 3,
            action: 7,
            n_actions: 2
        }
    );
    assert_eq!(err.to_string(), "pair 3: action 7 out of range 0..2");
    let err = policy_walk(&mdp, &[(3, 0)], &BirlConfig::default(), &mut rng).unwrap_err();
    assert_eq!(err.to_string(), "pair 0: state 3 out of range 0..3");
    for (cfg, field) in [
        (
            BirlConfig {
                eta: f64::NAN,
                ..BirlConfig::default()
            },
            "eta",
        ),
        (
            BirlConfig {
                rmax: 0.0,
                ..BirlConfig::default()
            },
            "rmax",
        ),
        (
            BirlConfig {
                delta: -0.1,
                ..BirlConfig::default()
            },
            "delta",
        ),
        (
            BirlConfig {
                delta: 2.0,
                ..BirlConfig::default()
            },
            "delta",
        ),
        (
            BirlConfig {
                burn_in: 3000,
                posterior_mean: true,
                ..BirlConfig::default()
            },
            "burn_in",
        ),
    ] {
        match policy_walk(&mdp, &[], &cfg, &mut rng) {
            Err(BirlError::Config { field: f, .. }) => assert_eq!(f, field),
            other => panic!("expected a config error for {field}, got {other:?}"),
        }
    }
}

#[test]
fn empty_demonstration_keeps_the_start_as_map() {
    let mdp = tiny_mdp();
    let result = policy_walk(&mdp, &[], &config(500), &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
    // Every reward is equally likely, so every in-box proposal is accepted.
    assert_eq!(result.stats.accepted + result.stats.out_of_box, 500);
    assert_eq!(result.map_log_likelihood, 0.0);
}
