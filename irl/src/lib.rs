//! Finite MDPs and Bayesian inverse reinforcement learning for the `pipeline` project
//! (Lopes, Melo, Montesano, IROS 2007, Sec. III): value and policy iteration, Q-values and
//! optimal action sets, the Boltzmann demonstration likelihood, PolicyWalk MCMC with a MAP
//! reward, experimentation (improving a policy by acting and re-estimating the model), and
//! the `pipeline birl` file formats. Depends on no other project crate.

pub mod birl;
pub mod explore;
mod fastexp;
pub mod io;
mod lu;
pub mod mdp;

pub use birl::reference::{self, reference_policy_walk};
pub use birl::{
    BirlConfig, BirlError, BirlResult, ChainStats, DemoCounts, Samples, Walk, log_likelihood,
    log_likelihood_of_q, policy_walk, walk,
};
pub use explore::{
    CountModel, ExperimentConfig, ExperimentLog, ExploreError, ModelLearner, experiment,
    experiment_with, value_loss,
};
pub use mdp::{
    GREEDY_TIE_TOL, Mdp, MdpError, PolicySolution, PolicyWorkspace, QValues, ValueSolution,
    check_gamma,
};
