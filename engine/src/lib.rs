//! `engine`: a generic, declarative, content-addressed and seeded pipeline runner.
//!
//! It knows nothing of robots. Stage kinds (the [`StageKind`] / [`Stage`] traits) plug in
//! through a [`Registry`]; a pipeline file (`pipeline.yaml`) wires stage instances into a
//! DAG; the runner executes what is out of date, caches every result by content in the
//! store, and records what it did in `pipeline.lock`.
//!
//! The phase map: the folders below, in the order data flows through a run. A module imports
//! only from its own folder and the folders declared before it (`tests/layering.rs` reads
//! this list and checks every `crate::` path against it).

/// Foundations: digests, canonical JSON, seeds, parallel maps, timing, limits, events, names.
pub mod base;

/// The stage-author API: StageKind, StageContext, memo, registry, testing helpers.
pub mod kind;

/// The engine's own kinds: command, random_vector, combine, sleep, fail.
pub mod kinds;

/// The pipeline file's syntax: raw structs with positions, and its checked sections.
pub mod file;

/// What a workspace keeps: objects, run cache, stat cache, locks, workspace and its lock.
pub mod store;

/// From a pipeline file to a plan: overrides, substitution, matrices, sweeps, inputs, order.
pub mod plan;

/// Remote caches: the cache trait, read-through, which remote a command uses.
pub mod remote;

/// Execution: the runner (input digests, keys, cache probes, scheduling) and the executors.
pub mod exec;

/// What a run leaves: the lock, results/, the run record, metrics, experiments, no-op record.
pub mod record;

/// Operations: one module per command, each returning a typed report.
pub mod ops;

pub use base::canonical::{Digest, canonical_json};
pub use kind::context::{InputData, StageContext, StageError, StageOutputs};
pub use kind::memo::DecodeCache;
pub use kind::registry::Registry;
pub use kind::{
    InputSpec, METRICS_OUTPUT, OutputSpec, ParamError, Stage, StageKind, decode_params,
};
pub use store::error::EngineError;
pub use store::workspace::Workspace;
