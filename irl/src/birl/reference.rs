//! The plain PolicyWalk: every in-box proposal runs warm-started policy iteration and
//! recomputes the likelihood from the optimal Q-values. It draws random numbers exactly
//! like the fast sampler, so for the same RNG the two visit the same rewards; tests use it
//! to check the fast sampler's caches, and the benchmark to show what the caches buy.

use super::likelihood::{DemoCounts, log_likelihood_of_q};
use super::result::{BirlResult, ChainStats};
use super::settings::{BirlConfig, BirlError, Grid};
use super::steps::{MAP_TIE, Recorder, accept, finish, propose, random_start};
use crate::mdp::Mdp;
use rand::Rng;

/// Same contract and same output as [`super::policy_walk`] (up to rounding in the
/// tracked log-likelihood), roughly 50-100 times slower.
pub fn reference_policy_walk<R: Rng + ?Sized>(
    mdp: &Mdp,
    demos: &[(usize, usize)],
    config: &BirlConfig,
    rng: &mut R,
) -> Result<BirlResult, BirlError> {
    let grid = config.validate()?;
    let counts = DemoCounts::new(mdp, demos)?;
    let n = mdp.n_states();
    let mut k = random_start(n, grid, rng);
    let mut r: Vec<f64> = k.iter().map(|&k| grid.value(k)).collect();
    let start = mdp.policy_iteration(&r, None)?;
    let mut policy = start.policy;
    let mut ll = log_likelihood_of_q(&start.q, &counts, config.eta);
    let mut stats = ChainStats::default();
    let mut recorder = Recorder::new(config, grid, &k, ll);
    for step in 0..config.steps {
        stats.proposals += 1;
        let (i, dir) = propose(n, rng);
        let k_new = k[i] + dir;
        let mut moved = false;
        if k_new.abs() > grid.k_max {
            stats.out_of_box += 1;
        } else {
            let mut r_new = r.clone();
            r_new[i] = grid.value(k_new);
            let sol = mdp.policy_iteration(&r_new, Some(&policy))?;
            if sol.iterations > 1 {
                stats.policy_solves += 1;
            }
            let ll_new = log_likelihood_of_q(&sol.q, &counts, config.eta);
            if accept(ll_new - ll, rng) {
                moved = true;
                stats.accepted += 1;
                if sol.policy != policy {
                    stats.policy_changes += 1;
                }
                k[i] = k_new;
                r = r_new;
                policy = sol.policy;
                ll = ll_new;
            }
        }
        recorder.record(step, &k, ll, moved);
    }
    let mut outcome = recorder.finish(stats);
    if config.refine_map {
        outcome.map_k = climb(mdp, &counts, config.eta, grid, outcome.map_k)?;
    }
    finish(mdp, &counts, config, outcome)
}

/// The plain coordinate ascent: same sweep order and improvement threshold as the fast one.
fn climb(
    mdp: &Mdp,
    counts: &DemoCounts,
    eta: f64,
    grid: Grid,
    mut k: Vec<i32>,
) -> Result<Vec<i32>, BirlError> {
    let likelihood = |k: &[i32]| -> Result<f64, BirlError> {
        let r: Vec<f64> = k.iter().map(|&k| grid.value(k)).collect();
        Ok(log_likelihood_of_q(&mdp.q_values(&r)?, counts, eta))
    };
    let mut ll = likelihood(&k)?;
    loop {
        let mut improved = false;
        for i in 0..k.len() {
            for dir in [1, -1] {
                while (k[i] + dir).abs() <= grid.k_max {
                    k[i] += dir;
                    let ll_new = likelihood(&k)?;
                    if ll_new - ll > MAP_TIE * (1.0 + ll.abs()) {
                        ll = ll_new;
                        improved = true;
                    } else {
                        k[i] -= dir;
                        break;
                    }
                }
            }
        }
        if !improved {
            return Ok(k);
        }
    }
}
