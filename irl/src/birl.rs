//! Bayesian inverse reinforcement learning as used by the paper: Boltzmann likelihood of
//! demonstrated (state, action) pairs, uniform prior on a reward grid, PolicyWalk MCMC
//! (Ramachandran & Amir 2007) and the MAP reward.
//!
//! The public entry point is [`policy_walk`]. Its sampler (module `chain`) caches, for the
//! current policy, how every Q-value responds to each reward coordinate, so a step that
//! keeps the policy costs O(|S||A|) multiply-adds and no transcendental function except one
//! logarithm. [`crate::reference::reference_policy_walk`] is the plain algorithm (a full
//! policy iteration per step) that the fast sampler is checked against.

use crate::chain::Chain;
use crate::mdp::{Mdp, MdpError, QValues};
use rand::Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Settings of the sampler. Defaults are docs/modelling.md §5: eta 5, Rmax 1, delta 0.1,
/// 3,000 steps, no burn-in (the MAP needs none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BirlConfig {
    /// Confidence in the demonstrator: the softmax inverse temperature on Q.
    pub eta: f64,
    /// Rewards live in `[-rmax, rmax]^|S|`.
    pub rmax: f64,
    /// Grid step; the grid is `{k * delta : |k * delta| <= rmax}` per coordinate.
    pub delta: f64,
    /// Number of proposals (the chain's length, not counting the random start).
    pub steps: usize,
    /// Proposals to skip before samples count towards `posterior_mean` and `samples`.
    /// The MAP is always taken over every visited reward.
    pub burn_in: usize,
    /// Return the chain's reward after every proposal past burn-in.
    pub keep_samples: bool,
    /// Return the mean of those rewards.
    pub posterior_mean: bool,
    /// After the chain, climb from the best visited reward to a local maximum of the
    /// likelihood over grid neighbours (coordinate ascent) and report that as the MAP.
    /// Off by default: the paper-style MAP is the best visited sample (docs/modelling.md §5).
    pub refine_map: bool,
}

impl Default for BirlConfig {
    fn default() -> Self {
        Self {
            eta: 5.0,
            rmax: 1.0,
            delta: 0.1,
            steps: 3000,
            burn_in: 0,
            keep_samples: false,
            posterior_mean: false,
            refine_map: false,
        }
    }
}

/// Chain rewards after each proposal (past burn-in), flat, one row of `n_states` per step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    n_states: usize,
    rewards: Vec<f64>,
}

impl Samples {
    pub(crate) fn new(n_states: usize, capacity: usize) -> Self {
        Self {
            n_states,
            rewards: Vec::with_capacity(n_states * capacity),
        }
    }

    pub(crate) fn push(&mut self, reward: impl Iterator<Item = f64>) {
        self.rewards.extend(reward);
    }

    pub fn n_states(&self) -> usize {
        self.n_states
    }

    pub fn len(&self) -> usize {
        self.rewards.len() / self.n_states.max(1)
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The reward after proposal `burn_in + index`.
    pub fn get(&self, index: usize) -> &[f64] {
        &self.rewards[index * self.n_states..(index + 1) * self.n_states]
    }

    pub fn iter(&self) -> impl Iterator<Item = &[f64]> {
        self.rewards.chunks_exact(self.n_states.max(1))
    }
}

/// Counters describing how the chain moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ChainStats {
    pub proposals: usize,
    pub accepted: usize,
    /// Proposals that left the reward box (prior 0, rejected without solving anything).
    pub out_of_box: usize,
    /// Proposals under which the current policy stopped being optimal, so policy iteration ran.
    pub policy_solves: usize,
    /// Accepted moves that changed the policy.
    pub policy_changes: usize,
}

/// What [`policy_walk`] found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BirlResult {
    /// The visited reward with the highest posterior (= highest likelihood under the flat
    /// prior); ties (within a relative 1e-9) go to the earliest visit. With
    /// `refine_map`, the local likelihood maximum reached from it by coordinate ascent.
    pub map_reward: Vec<f64>,
    /// Greedy optimal policy for `map_reward` (first-index tie-break).
    pub map_policy: Vec<usize>,
    /// Optimal Q-values for `map_reward`.
    pub map_q: QValues,
    /// Log-likelihood of the demonstration under `map_reward`, recomputed from scratch.
    pub map_log_likelihood: f64,
    /// Accepted proposals / proposals (0 when `steps` is 0).
    pub acceptance_rate: f64,
    pub posterior_mean: Option<Vec<f64>>,
    pub samples: Option<Samples>,
    pub stats: ChainStats,
}

/// Invalid sampler input. Demonstration errors name the pair's index (0-based).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BirlError {
    #[error("BIRL setting `{field}` = {value}: {expected}")]
    Config {
        field: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("pair {pair}: state {state} out of range 0..{n_states}")]
    DemoState {
        pair: usize,
        state: usize,
        n_states: usize,
    },
    #[error("pair {pair}: action {action} out of range 0..{n_actions}")]
    DemoAction {
        pair: usize,
        action: usize,
        n_actions: usize,
    },
    #[error(transparent)]
    Mdp(#[from] MdpError),
    /// A result that is not a finite number (an overflow of the likelihood, e.g. by a huge
    /// `eta`): never reported as a result.
    #[error("BIRL result `{what}` is {value}, not a finite number (eta = {}); a smaller eta keeps the Boltzmann likelihood in range", short_number(*eta))]
    NonFinite {
        what: &'static str,
        value: f64,
        eta: f64,
    },
}

/// A number for messages: as written for ordinary sizes, in exponent form (`1e308`) beyond.
fn short_number(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

/// A demonstration aggregated into counts per (state, action): the likelihood depends on
/// nothing else, and the sampler's cost then scales with the number of distinct states.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoCounts {
    pub(crate) n_actions: usize,
    /// `[state][action]` counts, row-major.
    pub(crate) counts: Vec<u32>,
}

impl DemoCounts {
    /// Validates and aggregates `(state, action)` pairs.
    pub fn new(mdp: &Mdp, demos: &[(usize, usize)]) -> Result<Self, BirlError> {
        let (n_states, n_actions) = (mdp.n_states(), mdp.n_actions());
        let mut counts = vec![0u32; n_states * n_actions];
        for (pair, &(state, action)) in demos.iter().enumerate() {
            if state >= n_states {
                return Err(BirlError::DemoState {
                    pair,
                    state,
                    n_states,
                });
            }
            if action >= n_actions {
                return Err(BirlError::DemoAction {
                    pair,
                    action,
                    n_actions,
                });
            }
            counts[state * n_actions + action] += 1;
        }
        Ok(Self { n_actions, counts })
    }

    pub fn count(&self, state: usize, action: usize) -> u32 {
        self.counts[state * self.n_actions + action]
    }

    /// Number of pairs in `state`.
    pub fn state_count(&self, state: usize) -> u32 {
        self.counts[state * self.n_actions..(state + 1) * self.n_actions]
            .iter()
            .sum()
    }

    /// States with at least one pair, ascending.
    pub fn demonstrated_states(&self) -> Vec<usize> {
        (0..self.counts.len() / self.n_actions.max(1))
            .filter(|&x| self.state_count(x) > 0)
            .collect()
    }
}

/// `sum_i ln softmax(eta * Q(x_i, .))[a_i]`, each state's log-sum-exp shifted by its maximum.
pub fn log_likelihood_of_q(q: &QValues, demos: &DemoCounts, eta: f64) -> f64 {
    let mut total = 0.0;
    for x in 0..q.n_states() {
        let n = demos.state_count(x);
        if n == 0 {
            continue;
        }
        let row = q.row(x);
        let best = q.max(x);
        let z: f64 = row.iter().map(|&v| libm::exp(eta * (v - best))).sum();
        let log_z = eta * best + libm::log(z);
        for (a, &v) in row.iter().enumerate() {
            let c = demos.count(x, a);
            if c > 0 {
                total += f64::from(c) * (eta * v - log_z);
            }
        }
    }
    total
}

/// Log-likelihood of a demonstration under reward `r`: optimal Q by policy iteration,
/// then the Boltzmann model of the paper (Sec. III).
pub fn log_likelihood(
    mdp: &Mdp,
    r: &[f64],
    demos: &[(usize, usize)],
    eta: f64,
) -> Result<f64, BirlError> {
    let counts = DemoCounts::new(mdp, demos)?;
    let q = mdp.q_values(r)?;
    Ok(log_likelihood_of_q(&q, &counts, eta))
}

/// The reward grid implied by a configuration: coordinates `k * delta`, `|k| <= k_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Grid {
    pub delta: f64,
    pub k_max: i32,
    /// `Some(rmax)` when rmax is a whole number of steps: values are then computed as
    /// `k * rmax / k_max`, which rounds to the nearest double of the decimal grid point
    /// (0.3, not 0.30000000000000004, for rmax 1 and delta 0.1).
    pub rmax_on_grid: Option<f64>,
}

impl Grid {
    pub fn value(&self, k: i32) -> f64 {
        match self.rmax_on_grid {
            Some(rmax) => f64::from(k) * rmax / f64::from(self.k_max),
            None => f64::from(k) * self.delta,
        }
    }
}

impl BirlConfig {
    /// Every problem of the settings, each as [`BirlError::Config`] (empty when they are
    /// valid): what `policy_walk` would refuse, found before it runs.
    pub fn problems(&self) -> Vec<BirlError> {
        let mut out = Vec::new();
        let fields = [
            (
                self.eta,
                "eta",
                self.eta >= 0.0,
                "expected a finite number >= 0",
            ),
            (
                self.rmax,
                "rmax",
                self.rmax > 0.0,
                "expected a finite number > 0",
            ),
            (
                self.delta,
                "delta",
                self.delta > 0.0,
                "expected a finite number > 0",
            ),
        ];
        for (value, field, ok, expected) in fields {
            if !(value.is_finite() && ok) {
                out.push(BirlError::Config {
                    field,
                    value: value.to_string(),
                    expected,
                });
            }
        }
        if out.is_empty()
            && let Err(e) = self.validate()
        {
            out.push(e);
        }
        out
    }

    pub(crate) fn validate(&self) -> Result<Grid, BirlError> {
        let bad = |field, value: f64, expected| {
            Err(BirlError::Config {
                field,
                value: value.to_string(),
                expected,
            })
        };
        if !(self.eta.is_finite() && self.eta >= 0.0) {
            return bad("eta", self.eta, "expected a finite number >= 0");
        }
        if !(self.rmax.is_finite() && self.rmax > 0.0) {
            return bad("rmax", self.rmax, "expected a finite number > 0");
        }
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return bad("delta", self.delta, "expected a finite number > 0");
        }
        // The small slack keeps e.g. rmax 1, delta 0.1 at 10 steps despite 1/0.1 rounding.
        let steps_per_side = (self.rmax / self.delta + 1e-9).floor();
        if steps_per_side < 1.0 {
            return bad("delta", self.delta, "expected delta <= rmax");
        }
        if steps_per_side > 1e6 {
            return bad(
                "delta",
                self.delta,
                "expected at most 1e6 grid steps per side (rmax / delta)",
            );
        }
        if (self.keep_samples || self.posterior_mean) && self.burn_in >= self.steps {
            return Err(BirlError::Config {
                field: "burn_in",
                value: self.burn_in.to_string(),
                expected: "expected burn_in < steps when samples or the posterior mean are requested",
            });
        }
        let on_grid = (steps_per_side * self.delta - self.rmax).abs() <= 1e-9 * self.rmax;
        Ok(Grid {
            delta: self.delta,
            k_max: steps_per_side as i32,
            rmax_on_grid: on_grid.then_some(self.rmax),
        })
    }
}

/// PolicyWalk (docs/modelling.md §5): start at a uniformly random grid reward, propose a uniformly
/// chosen grid neighbour (one coordinate +/- delta), re-solve the policy (warm-started
/// policy iteration) only when the current one stops being optimal, and accept by
/// Metropolis-Hastings on the likelihood (flat prior; leaving the box is rejected).
/// Returns the MAP visited reward and, on request, the posterior mean and samples.
/// The result depends only on the inputs and the RNG stream.
///
/// The same as `walk(mdp, demos, config, rng)?.into_result(mdp, demos, config.refine_map)`.
pub fn policy_walk<R: Rng + ?Sized>(
    mdp: &Mdp,
    demos: &[(usize, usize)],
    config: &BirlConfig,
    rng: &mut R,
) -> Result<BirlResult, BirlError> {
    walk(mdp, demos, config, rng)?.into_result(mdp, demos, config.refine_map)
}

/// The PolicyWalk chain of [`policy_walk`] run to its end, before the MAP is refined and the
/// result assembled. `config.refine_map` is not used here: the refinement is a deterministic
/// climb that draws no random number, so one walk serves both settings (a sweep over
/// `refine_map` runs each chain once; see [`Walk::result`]).
pub fn walk<R: Rng + ?Sized>(
    mdp: &Mdp,
    demos: &[(usize, usize)],
    config: &BirlConfig,
    rng: &mut R,
) -> Result<Walk, BirlError> {
    let grid = config.validate()?;
    let counts = DemoCounts::new(mdp, demos)?;
    let mut chain = Chain::start(mdp, &counts, config.eta, grid, rng)?;
    let outcome = chain.run(config, rng)?;
    Ok(Walk {
        config: config.clone(),
        outcome,
    })
}

/// A finished PolicyWalk chain (see [`walk`]): what it visited, without the MDP and the
/// demonstration it ran on (the caller passes those again).
#[derive(Debug, Clone)]
pub struct Walk {
    config: BirlConfig,
    outcome: ChainOutcome,
}

impl Walk {
    /// The [`BirlResult`] of this walk, its MAP refined by coordinate ascent if `refine_map`:
    /// equal to `policy_walk` with the walk's config, that `refine_map` and the same RNG
    /// stream. `mdp` and `demos` must be the ones the walk ran on.
    pub fn result(
        &self,
        mdp: &Mdp,
        demos: &[(usize, usize)],
        refine_map: bool,
    ) -> Result<BirlResult, BirlError> {
        self.clone().into_result(mdp, demos, refine_map)
    }

    /// [`Self::result`] without copying the walk (its samples can be large).
    pub fn into_result(
        self,
        mdp: &Mdp,
        demos: &[(usize, usize)],
        refine_map: bool,
    ) -> Result<BirlResult, BirlError> {
        let Walk {
            config,
            mut outcome,
        } = self;
        let counts = DemoCounts::new(mdp, demos)?;
        if refine_map {
            let mut climber = Chain::at(mdp, &counts, config.eta, outcome.grid, outcome.map_k)?;
            climber.climb()?;
            outcome.map_k = climber.position().to_vec();
        }
        finish(mdp, &counts, &config, outcome)
    }
}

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
