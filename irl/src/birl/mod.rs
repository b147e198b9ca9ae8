//! Bayesian inverse reinforcement learning as used by the paper: Boltzmann likelihood of
//! demonstrated (state, action) pairs, uniform prior on a reward grid, PolicyWalk MCMC
//! (Ramachandran & Amir 2007) and the MAP reward.
//!
//! The public entry point is [`policy_walk`]. Its sampler (module `chain`) caches, for the
//! current policy, how every Q-value responds to each reward coordinate, so a step that
//! keeps the policy costs O(|S||A|) multiply-adds and no transcendental function except one
//! logarithm. [`reference::reference_policy_walk`] is the plain algorithm (a full
//! policy iteration per step) that the fast sampler is checked against.
//!
//! The module's files: `settings` (the configuration, its validation, the errors),
//! `likelihood` (demonstration counts, the Boltzmann likelihood), `result` (what a walk
//! returns), `steps` (start, proposal, acceptance and recording, shared by both samplers),
//! `chain` (the fast sampler) and `reference` (the plain one).

mod chain;
mod likelihood;
pub mod reference;
mod result;
mod settings;
mod steps;

pub use likelihood::{DemoCounts, log_likelihood, log_likelihood_of_q};
pub use reference::reference_policy_walk;
pub use result::{BirlResult, ChainStats, Samples};
pub use settings::{BirlConfig, BirlError};

use rand::Rng;
use std::sync::{Mutex, PoisonError};
use steps::{ChainOutcome, finish};

use crate::mdp::Mdp;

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
    let (outcome, layout) = chain::run_chain(mdp, &counts, config, grid, rng)?;
    Ok(Walk {
        config: config.clone(),
        outcome,
        layout: Mutex::new(Some(layout)),
    })
}

/// A finished PolicyWalk chain (see [`walk`]): what it visited, without the MDP and the
/// demonstration it ran on (the caller passes those again).
#[derive(Debug)]
pub struct Walk {
    config: BirlConfig,
    outcome: ChainOutcome,
    /// The chain's demonstration table and reachability pattern, which the first MAP
    /// refinement's climb takes over (they depend on the MDP and the demonstration alone;
    /// a later climb derives them again, to the same values). Taken rather than kept, so
    /// that a walk held for the rest of a run does not hold them too.
    layout: Mutex<Option<chain::Layout>>,
}

impl Clone for Walk {
    fn clone(&self) -> Self {
        Walk {
            config: self.config.clone(),
            outcome: self.outcome.clone(),
            layout: Mutex::new(
                self.layout
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .clone(),
            ),
        }
    }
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
        let layout = if refine_map {
            self.layout
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .take()
        } else {
            None
        };
        Walk {
            config: self.config.clone(),
            outcome: self.outcome.clone(),
            layout: Mutex::new(layout),
        }
        .into_result(mdp, demos, refine_map)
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
            layout,
        } = self;
        let counts = DemoCounts::new(mdp, demos)?;
        if refine_map {
            let layout = layout
                .into_inner()
                .unwrap_or_else(PoisonError::into_inner)
                .unwrap_or_else(|| chain::Layout::new(mdp, &counts));
            outcome.map_k =
                chain::climb_from(mdp, layout, config.eta, outcome.grid, outcome.map_k)?;
        }
        finish(mdp, &counts, &config, outcome)
    }
}
