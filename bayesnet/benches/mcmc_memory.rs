//! Where structure MCMC's memory goes: runs one chain on a CSV data set and prints the
//! number of distinct graphs sampled (32 bytes each in the frequency table), the number of
//! family scores cached (one boxed key and a score each) and the process's peak RSS
//! (`VmHWM` of `/proc/self/status`).
//!
//! Run: `cargo bench -p bayesnet --bench mcmc_memory -- DATA.csv STEPS [SEED]`
//! (BDeu ESS 1, no burn-in, thin 1, uniform prior, from the empty graph).

use bayesnet::{Dataset, FamilyScoreCache, McmcConfig, ReadOptions, Score, mcmc_with_cache};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The `VmHWM` line of `/proc/self/status` (peak resident set size), if there is one.
fn peak_rss() -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM"))
                .map(str::to_string)
        })
        .unwrap_or_else(|| "VmHWM: unknown".into())
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let [data, steps, rest @ ..] = args.as_slice() else {
        panic!("usage: mcmc_memory DATA.csv STEPS [SEED]");
    };
    let steps: usize = steps.parse().expect("STEPS is a number");
    let seed: u64 = rest
        .first()
        .map_or(1, |s| s.parse().expect("SEED is a number"));
    let data = Dataset::from_path(data, &ReadOptions::default()).expect("read the data");
    let config = McmcConfig {
        steps,
        burn_in: 0,
        top_dags: 1,
        ..McmcConfig::default()
    };
    let mut cache = FamilyScoreCache::new(&data, Score::Bdeu { ess: 1.0 }).expect("cache");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let r = mcmc_with_cache(&mut cache, &config, &mut rng).expect("mcmc");
    let (_, families) = cache.stats();
    println!(
        "{steps} steps: {} distinct graphs, {families} family scores cached, acceptance {:.3}; {}",
        r.distinct_dags,
        r.acceptance_rate,
        peak_rss()
    );
}
