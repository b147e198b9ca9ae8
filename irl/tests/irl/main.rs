//! The `irl` crate against independent truth: the MDP solvers, the PolicyWalk sampler
//! against the reference sampler and exact likelihoods (property tests; their regressions in
//! `sampler.proptest-regressions` beside the module), the file interface, the Table I
//! demonstrations, and learning by exploration. One test binary for the crate, one module
//! per area: `cargo test --release -p irl --test irl sampler::`.

mod common;

mod explore;
mod io_files;
mod mdp_solvers;
mod reference;
mod sampler;
mod table1;
