//! Prints a digest of every chain's whole result (MAP, samples, posterior mean, statistics)
//! for the sampler's bit-identity checks: `cargo run --release -p irl --example
//! chain_digests`. 200,000-step chains, three seeds, with and without the MAP refinement, on
//! the recycling MDP with Demo1 and Demo2, the two dense random 17x6 scenarios of the
//! PolicyWalk bench and a 9x4 MDP (the generic build), at the default eta; and the recycling
//! MDP with both demonstrations at the paper sweep's eta 1, 3 and 10.

#[path = "../tests/irl/common.rs"]
mod common;

use irl::{BirlConfig, Mdp, policy_walk};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A scenario: its name, the MDP and the demonstration's (state, action) pairs.
type Scenario<'a> = (&'a str, &'a Mdp, Vec<(usize, usize)>);

/// FNV-1a over the result's `Debug` text (floats print with round-trip precision).
fn digest(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(2007);
    let dense = common::random_mdp(17, 6, 0.9, &mut rng);
    let reward: Vec<f64> = (0..17)
        .map(|_| f64::from(rng.random_range(-10i32..=10)) * 0.1)
        .collect();
    let optimal = dense
        .q_values(&reward)
        .expect("valid reward")
        .greedy_policy();
    let optimal_demos: Vec<(usize, usize)> = (0..45).map(|i| (i % 17, optimal[i % 17])).collect();
    let random_demos = common::random_demos(17, 6, 45, &mut rng);
    let small = common::random_mdp(9, 4, 0.9, &mut rng);
    let small_demos = common::random_demos(9, 4, 20, &mut rng);
    let recycling = common::recycling_mdp(0.9);
    let scenarios: Vec<Scenario> = vec![
        ("recycling demo1", &recycling, common::demo1()),
        ("recycling demo2", &recycling, common::demo2()),
        ("dense optimal", &dense, optimal_demos),
        ("dense random", &dense, random_demos),
        ("generic 9x4", &small, small_demos),
    ];
    let default_eta = BirlConfig::default().eta;
    let runs = scenarios.iter().map(|s| (s, default_eta)).chain(
        [1.0, 3.0, 10.0]
            .into_iter()
            .flat_map(|eta| scenarios[..2].iter().map(move |s| (s, eta))),
    );
    for ((name, mdp, demos), eta) in runs {
        for refine_map in [false, true] {
            for seed in 0..3 {
                let config = BirlConfig {
                    steps: 200_000,
                    burn_in: 1000,
                    keep_samples: true,
                    posterior_mean: true,
                    refine_map,
                    eta,
                    ..BirlConfig::default()
                };
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let result = policy_walk(mdp, demos, &config, &mut rng).expect("valid input");
                println!(
                    "{name} eta={eta} refine={refine_map} seed={seed}: {:016x} accepted {}",
                    digest(&format!("{result:?}")),
                    result.stats.accepted
                );
            }
        }
    }
}
