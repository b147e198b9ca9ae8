//! Discrete Bayesian networks for the affordance model of Lopes, Melo &
//! Montesano (IROS 2007), with BNT semantics where the paper is silent:
//!
//! - [`Dataset`]: categorical data, column-major `u8`, read from TSV/CSV;
//! - [`Score`]: BDeu / K2 / BIC family scores and DAG log marginal likelihood;
//! - [`mcmc()`]: structure MCMC with the neighbourhood correction and
//!   constraints; [`hill_climb()`]: greedy search with tabu;
//! - [`Network`]: CPTs by Dirichlet posterior mean, online update, JSON, BIF, DOT;
//! - [`JunctionTree`]: exact inference reused across queries;
//! - [`PrunedInference`]: exact inference per query on the relevant
//!   sub-network only (barren nodes and d-separated parts dropped, variable
//!   elimination on factored CPTs), for networks too large to compile whole;
//! - [`query_report`]: the `pipeline query` command's answer.
//!
//! No part of this crate depends on the pipeline engine.

pub mod affordance;
pub mod bif;
mod bits;
pub mod dag;
pub mod dataset;
pub mod dot;
pub mod error;
mod experience;
pub mod hillclimb;
pub mod jtree;
pub mod mcmc;
pub mod network;
pub mod query;
pub mod score;
pub mod search;
pub mod ve;

pub use dag::{Cpdag, Dag, EdgeMark};
pub use dataset::{Dataset, Delimiter, ReadOptions, Variable, parse_state_declarations};
pub use dot::edge_posterior_to_dot;
pub use error::{Error, Result};
pub use hillclimb::{HillClimbConfig, HillClimbResult, hill_climb};
pub use jtree::{Evidence, JunctionTree, Triangulation, VarRef};
pub use mcmc::{McmcConfig, McmcResult, mcmc, mcmc_with_cache};
pub use network::{Cpt, Network, Prior};
pub use query::{
    BatchQuery, QueryReport, parse_batch, query_report, query_report_from_text, query_report_with,
    report_pruned,
};
pub use score::{FamilyScoreCache, Score, family_counts};
pub use search::{Constraints, StructurePrior};
pub use ve::{Answer, MAX_FACTOR_CELLS, PrunedInference, Relevance};
