//! Prints PolicyWalk throughput (proposals per CPU-second of one thread) for the fast sampler and
//! the plain reference sampler. Run: `cargo bench -p irl --bench policy_walk_speed [-- WORD
//! [fast-only]]` (WORD selects the scenarios whose name holds it).
//!
//! Scenarios: a random 17-state, 6-action MDP with dense rows (the benchmark), with a
//! demonstration of 45 pairs taken from the optimal policy of a random reward, and with 45
//! uniformly random pairs; and the paper's recycling MDP with Demo1.

#[path = "../tests/irl/common.rs"]
mod common;

use irl::{BirlConfig, BirlResult, Mdp, policy_walk, reference_policy_walk};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

type Sampler =
    fn(&Mdp, &[(usize, usize)], &BirlConfig, &mut ChaCha8Rng) -> Result<BirlResult, irl::BirlError>;

/// CPU time of this thread in seconds (Linux `/proc/thread-self/schedstat`), so the figure
/// means "per core" even when other processes share the machine; wall time elsewhere.
fn cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let nanos: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(nanos * 1e-9)
}

/// Runs `chains` chains of `steps` proposals; returns (proposals per CPU-second, last result).
fn measure(
    sampler: Sampler,
    mdp: &Mdp,
    demos: &[(usize, usize)],
    steps: usize,
    chains: u64,
) -> (f64, BirlResult) {
    let config = BirlConfig {
        steps,
        ..BirlConfig::default()
    };
    let (wall, cpu) = (Instant::now(), cpu_seconds());
    let mut last = None;
    for seed in 0..chains {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        last = Some(sampler(mdp, demos, &config, &mut rng).expect("valid input"));
    }
    let seconds = match (cpu, cpu_seconds()) {
        (Some(start), Some(end)) => end - start,
        _ => wall.elapsed().as_secs_f64(),
    };
    (
        (steps as u64 * chains) as f64 / seconds,
        last.expect("at least one chain"),
    )
}

fn report(name: &str, mdp: &Mdp, demos: &[(usize, usize)]) {
    // An optional argument selects scenarios by a word in their name (e.g. for profiling).
    if let Some(filter) = args().first()
        && !name.contains(filter.as_str())
    {
        return;
    }
    let (long, result) = measure(policy_walk, mdp, demos, 1_000_000, 3);
    if args().get(1).is_some_and(|a| a == "fast-only") {
        println!("{name}: fast {:.2} M steps/s", long / 1e6);
        return;
    }
    let (short, _) = measure(policy_walk, mdp, demos, 3000, 300);
    let (slow, _) = measure(reference_policy_walk, mdp, demos, 3000, 3);
    let s = result.stats;
    println!("{name}");
    println!(
        "  fast:      {:>6.2} M steps/s (1M-step chains), {:>6.2} M steps/s (3k-step chains incl. start)",
        long / 1e6,
        short / 1e6
    );
    println!(
        "  reference: {:>6.3} M steps/s   speed-up {:.0}x",
        slow / 1e6,
        long / slow
    );
    println!(
        "  1M-step chain: acceptance {:.3}, policy solves {:.4} per step, policy changes {:.4} per step",
        result.acceptance_rate,
        s.policy_solves as f64 / s.proposals as f64,
        s.policy_changes as f64 / s.proposals as f64
    );
}

/// CPU milliseconds per 3,000-step chain on the recycling MDP, with and without
/// `refine_map` (the paper's setting; the refinement's cost is the difference).
fn chain_millis(refine_map: bool) -> f64 {
    let mdp = common::recycling_mdp(0.9);
    let demos = common::demo2();
    let config = BirlConfig {
        refine_map,
        ..BirlConfig::default()
    };
    let chains = 200;
    let start = Instant::now();
    for seed in 0..chains {
        policy_walk(&mdp, &demos, &config, &mut ChaCha8Rng::seed_from_u64(seed))
            .expect("valid input");
    }
    start.elapsed().as_secs_f64() * 1e3 / chains as f64
}

/// The command-line arguments without the program and the `--bench` that `cargo bench`
/// appends.
fn args() -> Vec<String> {
    std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect()
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(2007);
    let mdp = common::random_mdp(17, 6, 0.9, &mut rng);
    let reward: Vec<f64> = (0..17)
        .map(|_| f64::from(rng.random_range(-10i32..=10)) * 0.1)
        .collect();
    let optimal = mdp.q_values(&reward).expect("valid reward").greedy_policy();
    let optimal_demos: Vec<(usize, usize)> = (0..45).map(|i| (i % 17, optimal[i % 17])).collect();
    let random_demos = common::random_demos(17, 6, 45, &mut rng);
    report(
        "random 17x6 MDP, 45 pairs from an optimal policy",
        &mdp,
        &optimal_demos,
    );
    report("random 17x6 MDP, 45 random pairs", &mdp, &random_demos);
    report(
        "recycling MDP, Demo1 (21 pairs)",
        &common::recycling_mdp(0.9),
        &common::demo1(),
    );
    if args().is_empty() {
        println!(
            "recycling MDP, Demo2, one 3,000-step chain: {:.2} ms, {:.2} ms with refine_map (CPU time)",
            chain_millis(false),
            chain_millis(true)
        );
    }
}
