//! `engine`: a generic, declarative, content-addressed and seeded pipeline runner.
//!
//! It knows nothing of robots. Stage kinds (the [`StageKind`] / [`Stage`] traits) plug in
//! through a [`Registry`]; a pipeline file (`pipeline.yaml`) wires stage instances into a
//! DAG; the runner executes what is out of date, caches every result by content in the
//! store, and records what it did in `pipeline.lock`.

pub mod base;
pub mod dag;
pub mod exec;
pub mod file;
pub mod gc;
pub mod kind;
pub mod kinds;
pub mod ops;
pub mod plan;
pub mod promote;
pub mod record;
pub mod remote;
pub mod run;
pub mod show;
pub mod status;
pub mod store;
pub mod transfer;
pub mod verify;

pub use base::canonical::{Digest, canonical_json};
pub use kind::context::{InputData, StageContext, StageError, StageOutputs};
pub use kind::memo::DecodeCache;
pub use kind::registry::Registry;
pub use kind::{
    InputSpec, METRICS_OUTPUT, OutputSpec, ParamError, Stage, StageKind, decode_params,
};
pub use store::error::EngineError;
pub use store::workspace::Workspace;
