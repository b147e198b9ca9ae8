//! Speed figures on the ALARM network (37 variables), as asked in the crate's
//! issue: exact inference with 1-3 evidence variables on a reused junction
//! tree, structure-MCMC proposals per second on 5,000 sampled rows, and greedy
//! hill climbing on the same rows with the CPDAG SHD to the true network.
//!
//! Run: `cargo bench -p bayesnet --bench bench [-- --repeats 5]`.
//! Each figure is measured `repeats` times; the range (min-max) is printed,
//! because the machine is shared.

use std::time::Instant;

use bayesnet::{
    Evidence, HillClimbConfig, JunctionTree, McmcConfig, Network, Score, hill_climb, mcmc,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn range(values: &[f64]) -> (f64, f64) {
    let min = values.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (min, max)
}

fn main() {
    let repeats: usize = std::env::args()
        .skip_while(|a| a != "--repeats")
        .nth(1)
        .map_or(3, |s| s.parse().expect("--repeats takes a number"));
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/alarm.bif");
    let net = Network::from_path(path).expect("read alarm.bif");
    let n = net.n_vars();
    println!("ALARM: {n} variables, {} arcs", net.dag().n_arcs());

    // --- Exact inference -------------------------------------------------
    let t = Instant::now();
    let tree = JunctionTree::compile(&net).expect("compile");
    let compile_ms = t.elapsed().as_secs_f64() * 1e3;
    let cliques = tree.cliques();
    println!(
        "junction tree: {} cliques, largest {} variables, {} cells, compiled in {compile_ms:.2} ms",
        cliques.len(),
        cliques.iter().map(Vec::len).max().unwrap_or(0),
        tree.total_cells()
    );
    // Queries: a random target and 1-3 evidence variables whose states come
    // from forward samples, so every evidence set is possible.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let rows = net.sample(2_000, &mut rng);
    let queries: Vec<(Evidence, usize)> = (0..20_000)
        .map(|q| {
            let row = q % rows.n_rows();
            let k = rng.random_range(1..=3);
            let mut e = Evidence::none();
            while e.len() < k {
                let v = rng.random_range(0..n);
                if e.get(v).is_none() {
                    e.insert(v, rows.value(row, v)).expect("new variable");
                }
            }
            let target = loop {
                let v = rng.random_range(0..n);
                if e.get(v).is_none() {
                    break v;
                }
            };
            (e, target)
        })
        .collect();
    let mut rates = Vec::new();
    let mut checksum = 0.0;
    for _ in 0..repeats {
        let t = Instant::now();
        for (e, target) in &queries {
            checksum += tree.posterior(e, *target).expect("possible evidence")[0];
        }
        rates.push(queries.len() as f64 / t.elapsed().as_secs_f64());
    }
    let (lo, hi) = range(&rates);
    println!(
        "inference: {:.0}-{:.0} queries/s (posterior of one variable, 1-3 evidence variables; checksum {checksum:.3})",
        lo, hi
    );
    let mut rates = Vec::new();
    for _ in 0..repeats {
        let t = Instant::now();
        for (e, _) in queries.iter().take(2_000) {
            checksum += tree.posteriors(e).expect("possible evidence")[0][0];
        }
        rates.push(2_000.0 / t.elapsed().as_secs_f64());
    }
    let (lo, hi) = range(&rates);
    println!(
        "inference: {lo:.0}-{hi:.0} all-marginal propagations/s (all 37 posteriors at once; checksum {checksum:.3})"
    );

    // --- Structure MCMC ----------------------------------------------------
    let data = net.sample(5_000, &mut ChaCha8Rng::seed_from_u64(2));
    let steps = 1_000_000;
    let mut rates = Vec::new();
    let mut last = None;
    for r in 0..repeats {
        let config = McmcConfig {
            steps,
            burn_in: 0,
            thin: 10,
            score: Score::Bdeu { ess: 1.0 },
            ..McmcConfig::default()
        };
        let t = Instant::now();
        let result =
            mcmc(&data, &config, &mut ChaCha8Rng::seed_from_u64(3 + r as u64)).expect("mcmc");
        rates.push(result.proposals as f64 / t.elapsed().as_secs_f64());
        last = Some(result);
    }
    let (lo, hi) = range(&rates);
    let result = last.expect("at least one run");
    println!(
        "structure MCMC: {lo:.0}-{hi:.0} proposals/s ({steps} proposals from the empty graph on 5,000 rows, BDeu ESS 1; \
         acceptance {:.3}, MAP score {:.1}, MAP CPDAG SHD {})",
        result.acceptance_rate,
        result.map_score,
        result.map_dag.cpdag_shd(net.dag()).expect("same size")
    );

    // --- Hill climbing -----------------------------------------------------
    for (label, score) in [
        ("BDeu ESS 1", Score::Bdeu { ess: 1.0 }),
        ("BIC", Score::Bic),
        ("K2", Score::K2),
    ] {
        for kick_rounds in [0, HillClimbConfig::default().kick_rounds] {
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..repeats {
                let t = Instant::now();
                let r = hill_climb(
                    &data,
                    &HillClimbConfig {
                        score,
                        kick_rounds,
                        ..HillClimbConfig::default()
                    },
                )
                .expect("hill climb");
                times.push(t.elapsed().as_secs_f64());
                last = Some(r);
            }
            let (lo, hi) = range(&times);
            let r = last.expect("at least one run");
            let true_score = score
                .log_marginal_likelihood(net.dag(), &data)
                .expect("score");
            println!(
                "hill climbing ({label}, tabu 10/10, kick rounds {kick_rounds}): {lo:.3}-{hi:.3} s, {} climbs, \
                 {} moves, {} arcs, CPDAG SHD {} (score {:.1}; true network {:.1})",
                r.climbs,
                r.iterations,
                r.dag.n_arcs(),
                r.dag.cpdag_shd(net.dag()).expect("same size"),
                r.score,
                true_score
            );
        }
    }
}
