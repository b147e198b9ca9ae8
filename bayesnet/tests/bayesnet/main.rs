//! The `bayesnet` crate against independent truth: brute-force enumeration, hand-computed
//! scores, BIF fixtures with their printed values, and the real Baltazar trials (ignored:
//! they need `BALTAZAR_DATA`). One test binary for the crate, one module per area: run one
//! with `cargo test --release -p bayesnet --test bayesnet mcmc::`.

mod common;

mod baltazar;
mod bif;
mod dag;
mod dataset;
mod experience;
mod hillclimb;
mod inference;
mod mcmc;
mod parameters;
mod pruned;
mod query;
mod scores;
