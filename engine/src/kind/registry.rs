//! The registry of stage kinds the binary knows, looked up by the `uses:` name.

use crate::base::names::{is_identifier, is_plain_file_name, nearest};
use crate::kind::context::{StageContext, StageError};
use crate::kind::planning::{PlanHook, PlanHooks};
use crate::kind::{InputSpec, METRICS_OUTPUT, OutputSpec, ParamError, Stage, StageKind};
use std::collections::BTreeMap;

/// Stage kinds by name.
#[derive(Default)]
pub struct Registry {
    kinds: BTreeMap<&'static str, WithMetrics>,
}

impl Registry {
    /// An empty registry (see [`crate::kinds::register`] for the engine's own kinds).
    pub fn new() -> Self {
        Registry::default()
    }

    /// Adds a kind, with the engine's `metrics` output appended to its outputs (see
    /// [`METRICS_OUTPUT`]). Registering two kinds under one name, a kind that declares an
    /// output named `metrics` itself, or one whose output file names could escape
    /// `results/<stage>/`, is a programming error and panics with the name.
    pub fn register(&mut self, kind: Box<dyn StageKind>) {
        let name = kind.name();
        assert!(
            is_identifier(name),
            "stage kind name `{name}` must match [a-z][a-z0-9_]*"
        );
        for o in kind.outputs() {
            assert!(
                is_plain_file_name(o.file),
                "kind `{name}` output `{}` has file name `{}`: it must be a plain file name (no `/`, `\\`, `..`)",
                o.name,
                o.file
            );
        }
        assert!(
            !kind
                .outputs()
                .iter()
                .any(|o| o.name == METRICS_OUTPUT.name || o.file == METRICS_OUTPUT.file),
            "kind `{name}` declares an output named `metrics` (or file `metrics.json`): the engine writes that one"
        );
        let mut outputs = Vec::with_capacity(kind.outputs().len() + 1);
        outputs.extend_from_slice(kind.outputs());
        outputs.push(METRICS_OUTPUT);
        // Leaked once per registered kind (a registry lives as long as the process).
        let outputs: &'static [OutputSpec] = Box::leak(outputs.into_boxed_slice());
        let code = kind.code();
        let kind = WithMetrics {
            inner: kind,
            outputs,
            code,
        };
        let previous = self.kinds.insert(name, kind);
        assert!(previous.is_none(), "stage kind `{name}` registered twice");
    }

    /// Adds a typed [`Stage`].
    pub fn register_stage<S: Stage>(&mut self, stage: S) {
        self.register(Box::new(stage));
    }

    pub fn get(&self, name: &str) -> Option<&dyn StageKind> {
        self.kinds.get(name).map(|k| k as &dyn StageKind)
    }

    /// Sets the code identity of a registered kind (see [`StageKind::code`]): the crate that
    /// registers kinds knows what code they run (the `stages` crate digests it at build
    /// time). Unknown names are ignored.
    pub fn set_code(&mut self, name: &str, code: &'static [(&'static str, &'static str)]) {
        if let Some(k) = self.kinds.get_mut(name) {
            k.code = code;
        }
    }

    /// All kind names, sorted.
    pub fn names(&self) -> Vec<&'static str> {
        self.kinds.keys().copied().collect()
    }

    /// All kinds, sorted by name.
    pub fn kinds(&self) -> impl Iterator<Item = &dyn StageKind> {
        self.kinds.values().map(|k| k as &dyn StageKind)
    }

    /// The planning hooks of a plan that starts now ([`PlanHook::begin_plan`]), for the
    /// planner to use and drop with the plan.
    pub fn begin_plan(&self) -> PlanHooks {
        let mut hooks = PlanHooks::default();
        for (name, kind) in &self.kinds {
            if let Some(hook) = kind.planning().and_then(|h| h.begin_plan()) {
                hooks.insert(name, hook);
            }
        }
        hooks
    }

    /// The registered name closest to `name`, if it is close enough to be a likely typo.
    pub fn nearest(&self, name: &str) -> Option<&'static str> {
        nearest(name, self.kinds.keys().copied())
    }
}

/// A registered kind: the kind itself, with the engine's `metrics` output declared after its
/// own (the context writes it when the kind finishes) and its code identity.
struct WithMetrics {
    inner: Box<dyn StageKind>,
    outputs: &'static [OutputSpec],
    code: &'static [(&'static str, &'static str)],
}

impl StageKind for WithMetrics {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn version(&self) -> u32 {
        self.inner.version()
    }
    fn doc(&self) -> &'static str {
        self.inner.doc()
    }
    fn inputs(&self) -> &'static [InputSpec] {
        self.inner.inputs()
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        self.outputs
    }
    fn code(&self) -> &'static [(&'static str, &'static str)] {
        self.code
    }
    fn check_params(&self, params: &serde_json::Value) -> Result<(), ParamError> {
        self.inner.check_params(params)
    }
    fn validate_params(&self, params: &serde_json::Value) -> Vec<ParamError> {
        self.inner.validate_params(params)
    }
    fn planning(&self) -> Option<&dyn PlanHook> {
        self.inner.planning()
    }
    fn params_schema(&self) -> Option<serde_json::Value> {
        self.inner.params_schema()
    }
    fn run(&self, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        self.inner.run(ctx)
    }
}
