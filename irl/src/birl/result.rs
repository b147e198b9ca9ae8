//! What a walk returns: [`BirlResult`] with the MAP reward, its policy and Q-values, the
//! optional samples ([`Samples`]) and the chain's counters ([`ChainStats`]).

use crate::mdp::QValues;
use serde::{Deserialize, Serialize};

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

/// What [`policy_walk`](super::policy_walk) found.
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
