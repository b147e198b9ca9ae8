//! How a kind takes part in planning beyond its params: the planning hook.
//!
//! Most kinds are used as registered: the planner type-checks their params and wires their
//! declared inputs. A kind whose stages declare their own inputs and outputs (the engine's
//! `command` kind) implements [`PlanHook`] and returns it from
//! [`StageKind::planning`](super::StageKind::planning): the planner hands it the stage's
//! declaration ([`StageDecl`]) and asks it for the stage's kind, its params and the files
//! it reads beyond its declared inputs, without knowing which kind it is talking to.

use super::StageKind;
use crate::base::pos::Pos;
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A fact about the environment that planning an instance rested on
/// ([`PlanHook::environment_facts`]).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub enum EnvFact {
    /// No file at this path: a directory searched for a program before the one it was
    /// found in (a file appearing there would be run instead).
    NoFile(PathBuf),
    /// A variable whose value (its digest; None: unset) entered the plan.
    Var {
        name: String,
        value: Option<crate::base::canonical::Digest>,
    },
}

impl EnvFact {
    /// The variable `name` as it is now.
    pub fn var(name: &str) -> EnvFact {
        use std::os::unix::ffi::OsStrExt;
        EnvFact::Var {
            name: name.to_string(),
            value: std::env::var_os(name).map(|v| crate::base::canonical::Digest::of(v.as_bytes())),
        }
    }

    /// Whether the fact holds now.
    pub fn holds(&self) -> bool {
        match self {
            EnvFact::NoFile(p) => !p.is_file(),
            EnvFact::Var { name, .. } => EnvFact::var(name) == *self,
        }
    }
}

/// One `key: value` entry of a stage's declaration, with where key and value were written.
#[derive(Debug, Clone, Copy)]
pub struct DeclEntry<'a, V> {
    pub key: &'a str,
    pub key_pos: Pos,
    pub value: V,
    pub pos: Pos,
}

/// A stage's declaration as the planner hands it to the stage's kind: what was written
/// beside `uses:`, before any `${...}` substitution, with positions.
#[derive(Debug, Clone)]
pub struct StageDecl<'a> {
    /// The stage's name in the pipeline file.
    pub name: &'a str,
    /// Where the stage's name is (for problems with the stage as a whole).
    pub pos: Pos,
    /// Where the `uses:` value is.
    pub uses_pos: Pos,
    /// `run:` (the command line), if written.
    pub run: Option<(&'a str, Pos)>,
    /// `shell:`, if written.
    pub shell: Option<(bool, Pos)>,
    /// `outputs:` (output name → file name), in declaration order.
    pub outputs: Vec<DeclEntry<'a, &'a str>>,
    /// `inputs:` (the sources are the planner's business: only the names are here).
    pub inputs: Vec<DeclEntry<'a, ()>>,
    /// `params:` as written.
    pub params: Vec<DeclEntry<'a, &'a Value>>,
}

impl StageDecl<'_> {
    /// The stage fields beside `uses:` that are written, with their positions: `run`,
    /// `shell`, `outputs` (the first entry), in that order.
    pub fn fields(&self) -> Vec<(&'static str, Pos)> {
        let mut out = Vec::new();
        if let Some((_, pos)) = self.run {
            out.push(("run", pos));
        }
        if let Some((_, pos)) = self.shell {
            out.push(("shell", pos));
        }
        if let Some(e) = self.outputs.first() {
            out.push(("outputs", e.key_pos));
        }
        out
    }

    /// The param written under `key`, if any.
    pub fn param(&self, key: &str) -> Option<&DeclEntry<'_, &Value>> {
        self.params.iter().find(|p| p.key == key)
    }
}

/// A problem with a stage's declaration, at a position in the pipeline file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeclError {
    pub pos: Pos,
    pub message: String,
    /// Text inside the value at `pos` to point at instead (the planner, which has the file,
    /// finds it): the parser positions a scalar only as a whole.
    pub point_at: Option<String>,
}

impl DeclError {
    pub fn new(pos: Pos, message: impl Into<String>) -> Self {
        DeclError {
            pos,
            message: message.into(),
            point_at: None,
        }
    }

    /// The error at the first `text` inside the value at `pos` (e.g. one placeholder of a
    /// command line), or at `pos` if it cannot be found there.
    pub fn inside(pos: Pos, text: impl Into<String>, message: impl Into<String>) -> Self {
        DeclError {
            point_at: Some(text.into()),
            ..DeclError::new(pos, message)
        }
    }
}

/// Substitutes the pipeline file's `${...}` references in a value, as the planner resolves
/// them for the instance being planned; the error says what is wrong with the reference.
pub type Substitute<'s> = dyn Fn(&Value) -> Result<Value, String> + 's;

/// The planning needs of a kind whose stages declare more than params (see the module doc).
/// The planner calls, per stage: [`PlanHook::check`]; once every stage's matrix is known,
/// [`PlanHook::kind_for_stage`]; and per instance [`PlanHook::instance_params`] and, after
/// the declared inputs are wired, [`PlanHook::implicit_inputs`]. It calls them on the hook
/// [`PlanHook::begin_plan`] made for the plan, if the kind made one.
pub trait PlanHook: Send + Sync {
    /// A hook for one plan, which may remember what it looked up (a program found on
    /// `PATH`) for the rest of that plan: the planner asks for it when a plan starts
    /// ([`PlanHooks`]) and drops it with the plan, so that the next plan of the same process
    /// (`pipeline ui`, a sweep) looks again. None, the default: this hook, which remembers
    /// nothing.
    fn begin_plan(&self) -> Option<Box<dyn PlanHook>> {
        None
    }
    /// The stage fields beside `uses:` this kind reads (of `run`, `shell`, `outputs`); a
    /// stage of another kind that writes one of them is an error naming this kind.
    fn fields(&self) -> &'static [&'static str];
    /// Checks the declaration of one stage (required fields, names).
    fn check(&self, decl: &StageDecl) -> Result<(), DeclError>;
    /// The kind that runs this stage, built from its declaration; `many` says, for each
    /// input in declaration order, whether it receives a list (several sources, a matrix
    /// stage or a sweep).
    fn kind_for_stage(&self, decl: &StageDecl, many: &[(String, bool)]) -> &'static dyn StageKind;
    /// Adds to `params` (the instance's params as written, substituted) what the declaration
    /// contributes, so that it is part of the cache key and the lock.
    fn instance_params(
        &self,
        decl: &StageDecl,
        substitute: &Substitute,
        params: &mut Map<String, Value>,
    ) -> Result<(), DeclError>;
    /// Adds to `params`, after [`PlanHook::instance_params`], what the declaration
    /// contributes from the files beside the pipeline (relative paths resolved against
    /// `base`), e.g. the digest of a Python environment's installed packages.
    fn params_from_files(
        &self,
        _decl: &StageDecl,
        _params: &mut Map<String, Value>,
        _base: &Path,
    ) -> Result<(), DeclError> {
        Ok(())
    }
    /// Files an instance reads beyond its declared inputs, as (input name, path): hashed into
    /// its key like any input. `params` are the instance's resolved params; relative paths
    /// are resolved against `base`.
    fn implicit_inputs(
        &self,
        decl: &StageDecl,
        params: &Value,
        base: &Path,
    ) -> Result<Vec<(String, PathBuf)>, DeclError>;
    /// Whether planning a stage of this kind reads the environment (the `PATH`, variables),
    /// so that no no-op record may stand for a plan that has one, unless the kind says
    /// what it read ([`PlanHook::environment_facts`]).
    fn reads_environment(&self) -> bool {
        false
    }
    /// What planning an instance with `params` read from the environment, as facts a no-op
    /// record re-checks before it replays ([`EnvFact`]); None when that cannot be said in
    /// such facts, and then no record stands for the plan. The files it found are implicit
    /// inputs ([`PlanHook::implicit_inputs`]), whose stat identities the record checks
    /// anyway. The default: nothing, unless the kind [reads the
    /// environment](PlanHook::reads_environment).
    fn environment_facts(&self, params: &Value, base: &Path) -> Option<Vec<EnvFact>> {
        let _ = (params, base);
        (!self.reads_environment()).then(Vec::new)
    }
    /// The kind that runs one instance away from its pipeline file (a cluster worker reads
    /// only the job file): rebuilt from the instance's params and its inputs as (name, number
    /// of items), as [`PlanHook::kind_for_stage`] built it from the declaration.
    fn kind_for_instance(
        &self,
        params: &Value,
        inputs: &[(String, usize)],
    ) -> &'static dyn StageKind;
}

/// The hooks of one plan ([`PlanHook::begin_plan`]) by kind name, made when the plan starts
/// ([`Registry::begin_plan`](super::registry::Registry::begin_plan)) and kept by it: what
/// they remember holds for that plan only.
#[derive(Default)]
pub struct PlanHooks {
    by_kind: BTreeMap<&'static str, Box<dyn PlanHook>>,
}

impl PlanHooks {
    /// Uses `hook` for the kinds named `kind` (the registered kind and the kinds its hook
    /// makes per stage, which share its name and its planning).
    pub fn insert(&mut self, kind: &'static str, hook: Box<dyn PlanHook>) {
        self.by_kind.insert(kind, hook);
    }

    /// The planning hook of `kind` for this plan: the one made at its start, else the
    /// kind's own ([`StageKind::planning`]); None for a kind without one.
    pub fn of<'a>(&'a self, kind: &'a dyn StageKind) -> Option<&'a dyn PlanHook> {
        let own = kind.planning()?;
        Some(self.by_kind.get(kind.name()).map_or(own, |h| &**h))
    }
}
