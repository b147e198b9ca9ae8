//! What both samplers (the fast one in `chain` and the reference one) do alike, so that for
//! the same RNG they draw the same numbers and visit the same rewards: the random start, the
//! proposal, the acceptance, the [`Recorder`] of what a chain keeps (MAP visit, samples,
//! sums), the [`ChainOutcome`] it hands over, and [`finish`], which turns that into a result.

use super::likelihood::{DemoCounts, log_likelihood_of_q};
use super::result::{BirlResult, ChainStats, Samples};
use super::settings::{BirlConfig, BirlError, Grid};
use crate::mdp::Mdp;
use rand::Rng;

/// What a sampler hands over at the end: everything else is recomputed from scratch.
#[derive(Debug, Clone)]
pub(crate) struct ChainOutcome {
    pub map_k: Vec<i32>,
    pub grid: Grid,
    pub stats: ChainStats,
    pub k_sums: Option<Vec<i64>>,
    pub n_summed: usize,
    pub samples: Option<Samples>,
}

pub(crate) fn finish(
    mdp: &Mdp,
    counts: &DemoCounts,
    config: &BirlConfig,
    outcome: ChainOutcome,
) -> Result<BirlResult, BirlError> {
    let grid = outcome.grid;
    let map_reward: Vec<f64> = outcome.map_k.iter().map(|&k| grid.value(k)).collect();
    let map_q = mdp.q_values(&map_reward)?;
    let map_log_likelihood = log_likelihood_of_q(&map_q, counts, config.eta);
    if !map_log_likelihood.is_finite() {
        return Err(BirlError::NonFinite {
            what: "map_log_likelihood",
            value: map_log_likelihood,
            eta: config.eta,
        });
    }
    let map_policy = map_q.greedy_policy();
    let step = grid.value(1);
    let posterior_mean = outcome.k_sums.map(|sums| {
        sums.iter()
            .map(|&s| s as f64 / outcome.n_summed as f64 * step)
            .collect()
    });
    let stats = outcome.stats;
    let acceptance_rate = if stats.proposals == 0 {
        0.0
    } else {
        stats.accepted as f64 / stats.proposals as f64
    };
    Ok(BirlResult {
        map_reward,
        map_policy,
        map_q,
        map_log_likelihood,
        acceptance_rate,
        posterior_mean,
        samples: outcome.samples,
        stats,
    })
}

/// Proposals whose log-likelihood change is above `-LL_TIE` are accepted without drawing a
/// uniform: a change that is exactly 0 in exact arithmetic (a reward coordinate the
/// demonstration cannot see) then cannot consume a random number or not depending on
/// rounding, so the fast and the reference sampler follow the same RNG stream.
pub(crate) const LL_TIE: f64 = 1e-12;

/// Metropolis-Hastings acceptance for a log-likelihood change `delta_ll`.
pub(crate) fn accept<R: Rng + ?Sized>(delta_ll: f64, rng: &mut R) -> bool {
    use rand::RngExt;
    if delta_ll >= -LL_TIE {
        return true;
    }
    let u: f64 = rng.random();
    u < libm::exp(delta_ll)
}

/// Draws a proposal: coordinate and direction from one uniform draw over `2 * n_states`.
pub(crate) fn propose<R: Rng + ?Sized>(n_states: usize, rng: &mut R) -> (usize, i32) {
    use rand::RngExt;
    let j = rng.random_range(0..2 * n_states);
    (j / 2, if j % 2 == 0 { 1 } else { -1 })
}

/// The random start: every coordinate uniform on the grid, in state order.
pub(crate) fn random_start<R: Rng + ?Sized>(n_states: usize, grid: Grid, rng: &mut R) -> Vec<i32> {
    use rand::RngExt;
    (0..n_states)
        .map(|_| rng.random_range(-grid.k_max..=grid.k_max))
        .collect()
}

/// Relative margin by which a visit's log-likelihood must exceed the best so far to become
/// the new MAP (see [`Recorder::record`]).
pub(crate) const MAP_TIE: f64 = 1e-9;

/// Tracks what the caller asked to keep while a sampler runs: the MAP visit, the samples
/// and their sums (as grid integers, so the mean has no rounding drift).
pub(crate) struct Recorder {
    grid: Grid,
    burn_in: usize,
    best_ll: f64,
    map_k: Vec<i32>,
    k_sums: Option<Vec<i64>>,
    n_summed: usize,
    samples: Option<Samples>,
}

impl Recorder {
    pub fn new(config: &BirlConfig, grid: Grid, k_start: &[i32], ll_start: f64) -> Self {
        let n = k_start.len();
        let kept = config.steps.saturating_sub(config.burn_in);
        Self {
            grid,
            burn_in: config.burn_in,
            best_ll: ll_start,
            map_k: k_start.to_vec(),
            k_sums: config.posterior_mean.then(|| vec![0; n]),
            n_summed: 0,
            samples: config.keep_samples.then(|| Samples::new(n, kept)),
        }
    }

    /// Called after proposal `step` with the chain's (possibly unchanged) position.
    #[inline(always)]
    pub fn record(&mut self, step: usize, k: &[i32], ll: f64, moved: bool) {
        // Rewards that differ by a constant have exactly the same likelihood, so near-ties are
        // common: a later visit must beat the best by more than rounding error to replace it.
        if moved && ll > self.best_ll + MAP_TIE * (1.0 + self.best_ll.abs()) {
            self.best_ll = ll;
            self.map_k.copy_from_slice(k);
        }
        if step < self.burn_in {
            return;
        }
        if let Some(sums) = &mut self.k_sums {
            for (s, &k) in sums.iter_mut().zip(k) {
                *s += i64::from(k);
            }
            self.n_summed += 1;
        }
        if let Some(samples) = &mut self.samples {
            let grid = self.grid;
            samples.push(k.iter().map(|&k| grid.value(k)));
        }
    }

    pub fn finish(self, stats: ChainStats) -> ChainOutcome {
        ChainOutcome {
            map_k: self.map_k,
            grid: self.grid,
            stats,
            k_sums: self.k_sums,
            n_summed: self.n_summed,
            samples: self.samples,
        }
    }
}
