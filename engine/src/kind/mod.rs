//! The stage-author API: the contract between the engine and the code that does the work.
//!
//! A kind declares its name, version, inputs and outputs, checks its params and runs. Most
//! kinds implement the typed [`Stage`] trait; a blanket impl turns every `Stage` into a
//! [`StageKind`], the object-safe form the engine stores in its [`registry::Registry`]. A
//! running instance sees its [`context::StageContext`]; work that instances share goes
//! through [`memo`]; [`testing`] runs a kind without a pipeline.

pub mod context;
pub mod memo;
pub mod params_schema;
pub mod planning;
pub mod program;
pub mod registry;
pub mod testing;

use crate::base::canonical::Digest;
use context::{StageContext, StageError};
use planning::PlanHook;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;

/// One named input of a stage kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputSpec {
    pub name: &'static str,
    /// The input is a list: all instances of a matrix stage, in matrix order (a non-matrix
    /// stage or a file gives a list of one). Wiring a matrix stage to a non-`many` input is a
    /// pipeline-file error.
    pub many: bool,
    /// The pipeline file may leave this input unconnected.
    pub optional: bool,
    /// The input is the program a kind runs, not data it reads: hashed into the cache key
    /// like data (a new interpreter reruns the stage) but never listed among the stage's
    /// data files nor confined like them. A run checks it against its digest (through the
    /// stat cache) and hands the kind an empty item: the kind runs it by its path
    /// ([`crate::kind::context::StageContext::input_source`]) and never reads its bytes.
    pub program: bool,
    pub doc: &'static str,
}

impl InputSpec {
    /// A required input of one item.
    pub const fn one(name: &'static str, doc: &'static str) -> Self {
        InputSpec {
            name,
            many: false,
            optional: false,
            program: false,
            doc,
        }
    }
    /// An input of one item that the pipeline file may leave unconnected.
    pub const fn optional(name: &'static str, doc: &'static str) -> Self {
        InputSpec {
            optional: true,
            ..InputSpec::one(name, doc)
        }
    }
    /// A required list input (see [`InputSpec::many`]).
    pub const fn many(name: &'static str, doc: &'static str) -> Self {
        InputSpec {
            many: true,
            ..InputSpec::one(name, doc)
        }
    }
    /// A list input that the pipeline file may leave unconnected (an empty list then).
    pub const fn optional_many(name: &'static str, doc: &'static str) -> Self {
        InputSpec {
            many: true,
            optional: true,
            ..InputSpec::one(name, doc)
        }
    }
    /// The same input, marked as the program the kind runs.
    pub const fn as_program(self) -> Self {
        InputSpec {
            program: true,
            ..self
        }
    }
}

/// One named output of a stage kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputSpec {
    pub name: &'static str,
    /// File name with extension (e.g. "table1.md"), used for `results/` and `show`. A plain
    /// file name: no `/`, no `..`.
    pub file: &'static str,
    /// Copied to `results/<stage>/<file>` after a run (never for matrix instances).
    pub publish: bool,
    pub doc: &'static str,
}

impl OutputSpec {
    /// An output copied to `results/<stage>/<file>` after a run.
    pub const fn published(name: &'static str, file: &'static str, doc: &'static str) -> Self {
        OutputSpec {
            name,
            file,
            publish: true,
            doc,
        }
    }
    /// An output kept in the store only (wired to other stages, shown by `show`).
    pub const fn unpublished(name: &'static str, file: &'static str, doc: &'static str) -> Self {
        OutputSpec {
            publish: false,
            ..OutputSpec::published(name, file, doc)
        }
    }
}

/// The output every registered kind gets from the engine: the instance's metrics (name →
/// number) as canonical JSON. A kind records metrics with [`StageContext::metric`] and never
/// writes this output itself; the registry appends it to every kind's declared outputs, so
/// metrics are content-hashed, cached, locked and compared by `verify --rerun` like any
/// artifact, and `STAGE.metrics` can be wired into another stage.
///
/// [`StageContext::metric`]: crate::kind::context::StageContext::metric
pub const METRICS_OUTPUT: OutputSpec = OutputSpec {
    name: "metrics",
    file: "metrics.json",
    publish: true,
    doc: "the instance's metrics (name → number) as canonical JSON, written by the engine",
};

/// The canonical JSON of an empty metrics map (`{}` and a newline): a stage that records no
/// metrics publishes no `metrics.json`.
pub const EMPTY_METRICS: &[u8] = b"{}\n";

/// The outputs of one instance that are copied to `results/<stage>/`: those declared
/// `publish`, present in `outputs`, except an empty metrics object.
pub fn published<'a>(
    specs: &'a [OutputSpec],
    outputs: &'a BTreeMap<String, Digest>,
) -> impl Iterator<Item = (&'a OutputSpec, Digest)> + 'a {
    let empty = Digest::of(EMPTY_METRICS);
    specs.iter().filter(|o| o.publish).filter_map(move |o| {
        let d = *outputs.get(o.name)?;
        (o.name != METRICS_OUTPUT.name || d != empty).then_some((o, d))
    })
}

/// A param block that does not fit the kind's typed params.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{message}", if path.is_empty() || path == "." { String::new() } else { format!("param `{path}`: ") })]
pub struct ParamError {
    /// Dotted path of the offending param (`eta`, `weights[2]`); empty for the whole block.
    pub path: String,
    /// What is wrong and what was expected, e.g. "invalid type: string \"x\", expected f64".
    pub message: String,
    /// The value is valid but over a size limit (see [`crate::base::limits`]): `--allow-large`
    /// accepts it.
    pub over_limit: bool,
}

impl ParamError {
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        ParamError {
            path: path.into(),
            message: message.into(),
            over_limit: false,
        }
    }

    /// A size over a limit: `param `PATH` = VALUE is over the limit of LIMIT (COST)`. `cost`
    /// estimates what the value would take (memory, time), e.g. "about 93 TiB of trials".
    pub fn over_limit(path: &str, value: impl std::fmt::Display, limit: u64, cost: &str) -> Self {
        ParamError {
            path: path.to_string(),
            message: format!(
                "{value} is over the limit of {} ({cost}); {}",
                crate::base::limits::grouped(limit),
                crate::base::limits::LIFT_HINT
            ),
            over_limit: true,
        }
    }
}

/// Checks a size `value` of `path` against `limit`: an [`ParamError::over_limit`] with the
/// cost `cost(value)` when over it. Limits are lifted by `--allow-large` in the plan, not here.
pub fn check_size(
    errors: &mut Vec<ParamError>,
    path: &str,
    value: u64,
    limit: u64,
    cost: impl FnOnce(f64) -> String,
) {
    if value > limit {
        errors.push(ParamError::over_limit(
            path,
            crate::base::limits::grouped(value),
            limit,
            &cost(value as f64),
        ));
    }
}

/// Deserializes a resolved param block into `T`, naming the param path on failure.
pub fn decode_params<T: DeserializeOwned>(params: &serde_json::Value) -> Result<T, ParamError> {
    serde_path_to_error::deserialize(params).map_err(|e| {
        let path = e.path().to_string();
        ParamError {
            path,
            message: e.inner().to_string(),
            over_limit: false,
        }
    })
}

/// The object-safe stage-kind interface the engine runs.
pub trait StageKind: Send + Sync + 'static {
    /// Kind name used in `uses:`, e.g. "learn_affordances".
    fn name(&self) -> &'static str;
    /// Bumped when the kind's semantics change; part of the cache key.
    fn version(&self) -> u32;
    /// One line, shown by `pipeline kinds`.
    fn doc(&self) -> &'static str;
    fn inputs(&self) -> &'static [InputSpec];
    fn outputs(&self) -> &'static [OutputSpec];
    /// The code this kind runs, as (component, BLAKE3 hex of its source) pairs: part of
    /// every cache key, so that a change of that code reruns the stages that run it (and
    /// `status --why` names the component). Empty for a kind that declares none.
    fn code(&self) -> &'static [(&'static str, &'static str)] {
        &[]
    }
    /// Typed check of the fully resolved params (shared params and matrix values substituted).
    fn check_params(&self, params: &serde_json::Value) -> Result<(), ParamError>;
    /// Range and size checks of params that [`StageKind::check_params`] accepted, run at plan
    /// time before anything runs: every problem found (empty if none). Sizes over a limit are
    /// [`ParamError::over_limit`] (see [`crate::base::limits`]).
    fn validate_params(&self, _params: &serde_json::Value) -> Vec<ParamError> {
        Vec::new()
    }
    /// How this kind takes part in planning beyond its params (see [`planning`]): None, the
    /// default, for a kind the planner uses as registered.
    fn planning(&self) -> Option<&dyn PlanHook> {
        None
    }
    /// The JSON Schema of the params (see [`params_schema`]), for `pipeline schema`: None,
    /// the default, for a kind whose params no type describes.
    fn params_schema(&self) -> Option<serde_json::Value> {
        None
    }
    fn run(&self, ctx: &mut StageContext<'_>) -> Result<(), StageError>;
}

/// The typed form most kinds implement; the blanket impl below makes it a [`StageKind`].
///
/// `Params` should be a serde struct with `#[serde(deny_unknown_fields)]`.
pub trait Stage: Send + Sync + 'static {
    type Params: DeserializeOwned;
    const NAME: &'static str;
    const VERSION: u32;
    const DOC: &'static str;
    const INPUTS: &'static [InputSpec];
    const OUTPUTS: &'static [OutputSpec];
    /// See [`StageKind::code`].
    const CODE: &'static [(&'static str, &'static str)] = &[];
    /// Range and size checks of decoded params at plan time (see
    /// [`StageKind::validate_params`]): every problem, empty if none.
    fn validate(&self, _params: &Self::Params) -> Vec<ParamError> {
        Vec::new()
    }
    fn run(&self, params: Self::Params, ctx: &mut StageContext<'_>) -> Result<(), StageError>;
}

impl<S: Stage> StageKind for S {
    fn name(&self) -> &'static str {
        S::NAME
    }
    fn version(&self) -> u32 {
        S::VERSION
    }
    fn doc(&self) -> &'static str {
        S::DOC
    }
    fn inputs(&self) -> &'static [InputSpec] {
        S::INPUTS
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        S::OUTPUTS
    }
    fn code(&self) -> &'static [(&'static str, &'static str)] {
        S::CODE
    }
    fn check_params(&self, params: &serde_json::Value) -> Result<(), ParamError> {
        decode_params::<S::Params>(params).map(|_| ())
    }
    fn validate_params(&self, params: &serde_json::Value) -> Vec<ParamError> {
        match decode_params::<S::Params>(params) {
            Ok(p) => Stage::validate(self, &p),
            Err(e) => vec![e],
        }
    }
    fn params_schema(&self) -> Option<serde_json::Value> {
        Some(params_schema::params_schema::<S::Params>())
    }
    fn run(&self, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let params = decode_params::<S::Params>(ctx.params())
            .map_err(|e| StageError::new(format!("bad params: {e}")))?;
        Stage::run(self, params, ctx)
    }
}
