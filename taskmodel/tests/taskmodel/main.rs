//! The `taskmodel` crate against independent truth: the recycling task and its
//! demonstrations, the error messages of malformed task files, simplex projection, the
//! transition model, its perturbation and rollouts. One test binary for the crate, one
//! module per area: `cargo test --release -p taskmodel --test taskmodel projection::`.

mod common;

mod ablation;
mod coherence;
mod demos;
mod noisy_demos;
mod perturb;
mod projection;
mod recycling;
mod relearn;
mod rollout;
mod task_errors;
mod three_slots;
