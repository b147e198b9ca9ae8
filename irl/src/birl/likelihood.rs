//! The demonstration as counts per (state, action) and its Boltzmann log-likelihood under
//! Q-values or a reward (the paper's Sec. III model).

use super::settings::BirlError;
use crate::mdp::{Mdp, QValues};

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
