//! Resolving the stages of a parsed pipeline file (overrides applied) into instances, as
//! passes over a [`Resolver`]: the shared params; which stages to resolve (all, or a
//! closure); a draft per stage (name, kind, declaration, matrix, resources); the kinds that
//! a planning hook makes per stage; then per instance its params, seed and inputs. Range and
//! size problems the kinds find are gathered over all instances and reported together.
//! Sweep sources (`experiments.NAME.STAGE.OUTPUT`) are left as placeholders
//! ([`SweepRef`]), which the build fills once the sweep's members are in the plan.

use super::matrix::{Axes, expand_matrix, instance_label, matrix_values};
use super::published::Unpublished;
use super::reading::{Present, Reading, reading};
use super::substitute::{Scope, substitute};
use super::sweep::{self, SweepValues};
use super::{Instance, PlanInput, PlanOptions, Source, StageBuild, SweepRef};
use crate::base::limits::{self, BYTES_PER_INSTANCE, LIFT_HINT, MAX_STAGE_INSTANCES, grouped};
use crate::base::names::{did_you_mean, is_identifier};
use crate::base::pos::{Pos, find_after};
use crate::base::seed;
use crate::file::resources::{self, Resources};
use crate::file::{Entry, InputValue, OrderedMap, PipelineError, RawPipeline, RawStage};
use crate::kind::planning::{DeclEntry, DeclError, PlanHooks, StageDecl};
use crate::kind::registry::Registry;
use crate::kind::{InputSpec, ParamError, StageKind};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Names a stage cannot take: `--set params.x=..` and `--set seed=..` mean something else,
/// `experiments.NAME...` is a sweep source and `baseline` names the pipeline in `pipeline exp`.
const RESERVED_STAGE_NAMES: &[&str] = &["params", "seed", "matrix", "experiments", "baseline"];

/// Marks a source still to be filled by a sweep (never left in a finished plan).
pub(super) const UNRESOLVED: usize = usize::MAX;

/// One resolution of a parsed pipeline file: what every pass reads.
pub(super) struct Resolver<'r, 'a> {
    pub raw: &'a RawPipeline,
    pub file: &'a str,
    /// The pipeline file's text, to point inside a value ([`DeclError::point_at`]).
    pub text: &'a str,
    /// The directory relative file inputs are resolved against.
    pub base: &'a Path,
    pub registry: &'r Registry,
    /// The (stage, param) pairs `--set` wrote, so that a problem with one says so (a shared
    /// param as (`params`, NAME)).
    pub added: &'a [(String, String)],
    /// The pipeline seed (after overrides).
    pub seed: u64,
    /// `${experiments.NAME.FIELD}` values.
    pub values: &'a SweepValues,
    pub options: PlanOptions,
    /// File inputs already checked against the published places (shared by the plan).
    pub unpublished: &'a Unpublished,
    /// Which input texts name an existing file (shared by the plan).
    pub present: &'a Present,
    /// The kinds' planning hooks for this plan (shared by the plan).
    pub hooks: &'a PlanHooks,
}

/// One stage after the first pass: its kind, declaration, matrix and resources.
struct Draft<'r, 'a> {
    raw: &'a RawStage,
    decl: StageDecl<'a>,
    kind: &'r dyn StageKind,
    matrix: Option<Axes>,
    points: Vec<Vec<(String, Value)>>,
    resources: Resources,
}

/// What the first passes found, read by the per-instance passes.
struct Stages<'r, 'a> {
    shared: BTreeMap<&'a str, &'a Value>,
    /// Every stage's name, in declaration order.
    names: Vec<&'a str>,
    /// The stages being resolved (None: outside the closure), by declaration index.
    drafts: Vec<Option<Draft<'r, 'a>>>,
    /// Each stage's position in the list being built (by declaration index).
    build_index: Vec<usize>,
}

/// A range or size problem a kind found, once per stage, param path and message, with how
/// many of the stage's instances share it.
struct Problem {
    pos: Pos,
    key: (String, String, String),
    which: String,
    kind: &'static str,
    text: String,
    instances: usize,
    of: usize,
}

/// What the per-instance passes gather beside the instances.
#[derive(Default)]
struct Found {
    problems: Vec<Problem>,
    refs: Vec<SweepRef>,
}

/// Where in the list being built an instance's inputs are, for the sweep placeholders.
#[derive(Clone, Copy)]
struct At {
    /// The stage's declaration index and position in the list being built.
    stage: usize,
    build: usize,
    /// The instance's position within its stage.
    instance: usize,
}

impl<'r, 'a> Resolver<'r, 'a> {
    fn err(&self, pos: Pos, message: String) -> PipelineError {
        PipelineError::new(self.file, Some(pos), message)
    }

    fn decl_err(&self, e: DeclError) -> PipelineError {
        let pos = e
            .point_at
            .and_then(|t| find_after(self.text, e.pos, &t))
            .unwrap_or(e.pos);
        PipelineError::new(self.file, Some(pos), e.message)
    }

    /// Resolves the stages of the file (all, or the closure of `keep`), in declaration
    /// order; sweep sources are returned as placeholders beside the stages.
    pub fn resolve(
        &self,
        keep: Option<&[String]>,
    ) -> Result<(Vec<StageBuild<'r>>, Vec<SweepRef>), PipelineError> {
        let shared = self.shared_params()?;
        let names: Vec<&'a str> = self.raw.stages.keys().collect();
        if names.is_empty() {
            return Err(PipelineError::new(
                self.file,
                None,
                "no stages declared under `stages:`",
            ));
        }
        let wanted = self.wanted(keep, &names, &shared);
        let mut drafts = Vec::with_capacity(names.len());
        for (entry, &want) in self.raw.stages.0.iter().zip(&wanted) {
            drafts.push(self.draft(entry, want, &shared)?);
        }
        let mut stages = Stages {
            build_index: build_indices(&wanted),
            shared,
            names,
            drafts,
        };
        self.stage_kinds(&mut stages);
        let mut found = Found::default();
        let mut builds = Vec::new();
        for (si, d) in stages.drafts.iter().enumerate() {
            if let Some(d) = d {
                builds.push(self.stage(&stages, si, d, &mut found)?);
            }
        }
        self.report(&found.problems)?;
        // Placeholders within one input are spliced from the last to the first, so that the
        // earlier source positions stay valid.
        found.refs.sort_by(|a, b| {
            (a.build, a.instance, a.input)
                .cmp(&(b.build, b.instance, b.input))
                .then(b.source.cmp(&a.source))
        });
        Ok((builds, found.refs))
    }

    /// The shared params by name (their names checked).
    fn shared_params(&self) -> Result<BTreeMap<&'a str, &'a Value>, PipelineError> {
        for e in &self.raw.params.0 {
            if !is_identifier(&e.key) {
                return Err(self.err(
                    e.key_pos,
                    format!("shared param name `{}` must match [a-z][a-z0-9_]*", e.key),
                ));
            }
        }
        Ok(self
            .raw
            .params
            .0
            .iter()
            .map(|e| (e.key.as_str(), &e.value))
            .collect())
    }

    /// Which stages to resolve: all, or the closure of `keep` by the inputs as written.
    fn wanted(
        &self,
        keep: Option<&[String]>,
        names: &[&str],
        shared: &BTreeMap<&str, &Value>,
    ) -> Vec<bool> {
        let Some(keep) = keep else {
            return vec![true; names.len()];
        };
        let mut want = vec![false; names.len()];
        let mut stack: Vec<String> = keep.to_vec();
        while let Some(n) = stack.pop() {
            let Some(i) = names.iter().position(|x| *x == n) else {
                continue;
            };
            if !want[i] {
                want[i] = true;
                stack.extend(raw_deps(&self.raw.stages.0[i].value, shared, self.values));
            }
        }
        want
    }

    /// The first pass over one stage: its name, kind and declaration are checked whether
    /// or not it is `wanted`; a wanted stage gets its matrix points and resources.
    fn draft(
        &self,
        entry: &'a Entry<RawStage>,
        wanted: bool,
        shared: &BTreeMap<&str, &Value>,
    ) -> Result<Option<Draft<'r, 'a>>, PipelineError> {
        let name = &entry.key;
        if !is_identifier(name) {
            return Err(self.err(
                entry.key_pos,
                format!("stage name `{name}` must match [a-z][a-z0-9_]*"),
            ));
        }
        if RESERVED_STAGE_NAMES.contains(&name.as_str()) {
            return Err(self.err(
                entry.key_pos,
                format!("stage name `{name}` is reserved (it would clash with `--set {name}...`)"),
            ));
        }
        let st = &entry.value;
        let kind = self.registry.get(&st.uses.value).ok_or_else(|| {
            let hint = self
                .registry
                .nearest(&st.uses.value)
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            self.err(
                Pos::of(&st.uses),
                format!(
                    "stage `{name}`: unknown stage kind `{}`{hint}; `pipeline kinds` lists them",
                    st.uses.value
                ),
            )
        })?;
        let decl = declaration(name, entry.key_pos, st);
        self.check_declaration(&decl, &st.uses.value, kind)?;
        if !wanted {
            return Ok(None);
        }
        let matrix = self.matrix(name, st, shared)?;
        let points = match &matrix {
            None => vec![Vec::new()],
            Some(axes) => expand_matrix(axes),
        };
        let resources = self.resources(name, st, shared)?;
        Ok(Some(Draft {
            raw: st,
            decl,
            kind,
            matrix,
            points,
            resources,
        }))
    }

    /// The stage fields beside `uses:` (`run:`, `shell:`, `outputs:`) belong to the kinds
    /// whose planning hook reads them; such a hook checks the rest of the declaration.
    fn check_declaration(
        &self,
        decl: &StageDecl,
        uses: &str,
        kind: &dyn StageKind,
    ) -> Result<(), PipelineError> {
        let hook = kind.planning();
        let takes = hook.map_or(&[][..], |h| h.fields());
        if let Some((field, pos)) = decl.fields().into_iter().find(|(f, _)| !takes.contains(f)) {
            let owner = self
                .registry
                .kinds()
                .find(|k| k.planning().is_some_and(|h| h.fields().contains(&field)))
                .map_or_else(
                    || "no kind this pipeline knows".to_string(),
                    |k| format!("`uses: {}` stages", k.name()),
                );
            return Err(self.err(
                pos,
                format!(
                    "stage `{}`: `{field}:` is for {owner}; kind `{uses}` declares its own outputs and takes its settings under `params:`",
                    decl.name
                ),
            ));
        }
        match hook {
            Some(h) => h.check(decl).map_err(|e| self.decl_err(e)),
            None => Ok(()),
        }
    }

    /// A stage's matrix axes (None for a plain stage), within the limit of instances per
    /// stage unless large work is allowed.
    fn matrix(
        &self,
        name: &str,
        st: &RawStage,
        shared: &BTreeMap<&str, &Value>,
    ) -> Result<Option<Axes>, PipelineError> {
        if st.matrix.0.is_empty() {
            return Ok(None);
        }
        let scope = Scope {
            shared,
            point: None,
            stage: name,
            sweeps: self.values,
        };
        let mut axes = Vec::new();
        for m in &st.matrix.0 {
            if !is_identifier(&m.key) {
                return Err(self.err(
                    m.key_pos,
                    format!(
                        "stage `{name}`: matrix key `{}` must match [a-z][a-z0-9_]*",
                        m.key
                    ),
                ));
            }
            let at = |e: String| self.err(m.pos, format!("stage `{name}` matrix `{}`: {e}", m.key));
            let v = substitute(&m.value, &scope).map_err(at)?;
            axes.push((m.key.clone(), matrix_values(&v).map_err(at)?));
        }
        let n = axes
            .iter()
            .fold(1u64, |n, (_, v)| n.saturating_mul(v.len() as u64));
        if n > MAX_STAGE_INSTANCES && !self.options.allow_large {
            let sizes: Vec<String> = axes
                .iter()
                .map(|(k, v)| format!("{k} {}", grouped(v.len() as u64)))
                .collect();
            return Err(self.err(
                st.matrix.0[0].key_pos,
                format!(
                    "stage `{name}` matrix: {} instances ({}) are over the limit of {} per stage (planning them alone takes about {}); {LIFT_HINT}",
                    grouped(n),
                    sizes.join(" x "),
                    grouped(MAX_STAGE_INSTANCES),
                    limits::bytes(n as f64 * BYTES_PER_INSTANCE as f64),
                ),
            ));
        }
        Ok(Some(axes))
    }

    /// A stage's `resources:` (cluster executors only; part of no key).
    fn resources(
        &self,
        name: &str,
        st: &RawStage,
        shared: &BTreeMap<&str, &Value>,
    ) -> Result<Resources, PipelineError> {
        let scope = Scope {
            shared,
            point: None,
            stage: name,
            sweeps: self.values,
        };
        let mut out = Resources::default();
        for r in &st.resources.0 {
            // An unknown key is reported at the key, a bad value at the value.
            let pos = if resources::KEYS.contains(&r.key.as_str()) {
                r.pos
            } else {
                r.key_pos
            };
            substitute(&r.value, &scope)
                .and_then(|v| out.set(&r.key, &v))
                .map_err(|e| self.err(pos, format!("stage `{name}` resources: {e}")))?;
        }
        Ok(out)
    }

    /// A kind with a planning hook may make a kind for each stage (one that declares its own
    /// inputs and outputs), once every stage's matrix is known (an input fed by a matrix
    /// stage is a list).
    fn stage_kinds(&self, stages: &mut Stages<'r, 'a>) {
        for di in 0..stages.drafts.len() {
            let Some(d) = &stages.drafts[di] else {
                continue;
            };
            let Some(hook) = self.hooks.of(d.kind) else {
                continue;
            };
            let many: Vec<(String, bool)> = d
                .raw
                .inputs
                .0
                .iter()
                .map(|i| (i.key.clone(), self.receives_list(stages, &i.value)))
                .collect();
            let kind = hook.kind_for_stage(&d.decl, &many);
            if let Some(d) = &mut stages.drafts[di] {
                d.kind = kind;
            }
        }
    }

    /// Whether an input as written receives a list: several sources, a sweep, or a matrix
    /// stage's output (as far as it can be read without a matrix point).
    fn receives_list(&self, stages: &Stages, value: &InputValue) -> bool {
        let texts = value.texts();
        let scope = Scope {
            shared: &stages.shared,
            point: None,
            stage: "",
            sweeps: self.values,
        };
        texts.len() != 1
            || texts.iter().any(
                |t| match substitute(&Value::String(t.to_string()), &scope) {
                    Ok(Value::String(text))
                        if reading(&text, self.base, self.present, |s, o| {
                            stage_output(stages, s, o)
                        }) != Ok(Reading::File) =>
                    {
                        text.starts_with("experiments.")
                            || text.split_once('.').is_some_and(|(from, _)| {
                                stages
                                    .names
                                    .iter()
                                    .position(|n| *n == from)
                                    .is_some_and(|fi| {
                                        stages.drafts[fi]
                                            .as_ref()
                                            .is_some_and(|f| f.matrix.is_some())
                                    })
                            })
                    }
                    _ => false,
                },
            )
    }

    /// Every instance of stage `si` (declaration index), in matrix order.
    fn stage(
        &self,
        stages: &Stages<'r, 'a>,
        si: usize,
        d: &Draft<'r, 'a>,
        found: &mut Found,
    ) -> Result<StageBuild<'r>, PipelineError> {
        let name = stages.names[si];
        let mut deps: Vec<usize> = Vec::new();
        let mut instances = Vec::with_capacity(d.points.len());
        for point in &d.points {
            let at = At {
                stage: si,
                build: stages.build_index[si],
                instance: instances.len(),
            };
            instances.push(self.instance(stages, at, d, point, found, &mut deps)?);
        }
        Ok(StageBuild {
            name: name.to_string(),
            kind: d.kind,
            matrix: d.matrix.clone(),
            deps,
            inputs_written: d
                .raw
                .inputs
                .0
                .iter()
                .map(|e| (e.key.clone(), e.value.display()))
                .collect(),
            resources: d.resources.clone(),
            pos: self.raw.stages.0[si].key_pos,
            group: None,
            prefix: String::new(),
            instances,
        })
    }

    /// One instance: its params (type-checked, range problems gathered), seed and inputs.
    fn instance(
        &self,
        stages: &Stages<'r, 'a>,
        at: At,
        d: &Draft<'r, 'a>,
        point: &Vec<(String, Value)>,
        found: &mut Found,
        deps: &mut Vec<usize>,
    ) -> Result<Instance, PipelineError> {
        let name = stages.names[at.stage];
        let label = instance_label(name, point);
        let scope = Scope {
            shared: &stages.shared,
            point: Some(point).filter(|p| !p.is_empty()),
            stage: name,
            sweeps: self.values,
        };
        let params = self.params(name, d, point, &label, &scope)?;
        self.validate(name, d, &label, &params, &mut found.problems);
        let seed = self.seed_of(name, d.raw, &label, &scope)?;
        let inputs = self.inputs(stages, at, d, &scope, &params, found, deps)?;
        Ok(Instance {
            stage: at.build,
            label,
            point: point.clone(),
            params,
            seed,
            inputs,
        })
    }

    /// An instance's params: as written, substituted, with what the kind's planning hook
    /// adds, type-checked by the kind.
    fn params(
        &self,
        name: &str,
        d: &Draft,
        point: &[(String, Value)],
        label: &str,
        scope: &Scope,
    ) -> Result<Value, PipelineError> {
        let st = d.raw;
        let mut params = serde_json::Map::new();
        for p in &st.params.0 {
            let v = substitute(&p.value, scope)
                .map_err(|e| self.err(p.pos, format!("stage `{name}` param `{}`: {e}", p.key)))?;
            params.insert(p.key.clone(), v);
        }
        if let Some(hook) = self.hooks.of(d.kind) {
            hook.instance_params(&d.decl, &|v| substitute(v, scope), &mut params)
                .map_err(|e| self.decl_err(e))?;
            hook.params_from_files(&d.decl, &mut params, self.base)
                .map_err(|e| self.decl_err(e))?;
        }
        let params = Value::Object(params);
        d.kind.check_params(&params).map_err(|e| {
            let which = if point.is_empty() {
                format!("stage `{name}`")
            } else {
                format!("stage `{name}` instance `{label}`")
            };
            let (pos, hint) = self.param_pos(name, st, &e);
            self.err(
                pos,
                format!("{which} (kind `{}`): {e}{hint}", d.kind.name()),
            )
        })?;
        Ok(params)
    }

    /// Where a param problem points (the param as written, else the stage; a param written
    /// as just `${params.NAME}` points at where the shared param is set) and a hint saying
    /// where the value came from (`--set`, or the shared param).
    fn param_pos(&self, name: &str, st: &RawStage, e: &ParamError) -> (Pos, String) {
        let written = if e.path.is_empty() || e.path == "." {
            None
        } else {
            st.params.get(e.path.split(['.', '[']).next().unwrap_or(""))
        };
        let via_set =
            written.is_some_and(|p| self.added.contains(&(name.to_string(), p.key.clone())));
        if via_set {
            let pos = written.map_or(entry_pos(&self.raw.stages, name), |p| p.pos);
            return (pos, " (set by --set)".into());
        }
        let shared = written.and_then(|p| {
            let reference = p.value.as_str()?.trim();
            let shared = reference.strip_prefix("${params.")?.strip_suffix('}')?;
            self.raw.params.get(shared).map(|s| (s, reference))
        });
        let set_shared = |key: &str| {
            self.added
                .contains(&("params".to_string(), key.to_string()))
        };
        match (shared, written) {
            (Some((s, reference)), Some(p)) if set_shared(&s.key) => (
                p.pos,
                format!(
                    " (the value of shared param `{}` set by --set, which the stage reads as `{reference}`)",
                    s.key
                ),
            ),
            (Some((s, reference)), _) => (
                s.pos,
                format!(
                    " (the value of shared param `{}`, set here, which the stage reads as `{reference}`)",
                    s.key
                ),
            ),
            (None, Some(p)) => (p.pos, String::new()),
            (None, None) => (entry_pos(&self.raw.stages, name), String::new()),
        }
    }

    /// The kind's range and size checks of an instance's params, gathered into `problems`
    /// (sizes over a limit are accepted when large work is allowed).
    fn validate(
        &self,
        name: &str,
        d: &Draft,
        label: &str,
        params: &Value,
        problems: &mut Vec<Problem>,
    ) {
        for e in d.kind.validate_params(params) {
            if e.over_limit && self.options.allow_large {
                continue;
            }
            let key = (name.to_string(), e.path.clone(), e.message.clone());
            if let Some(p) = problems.iter_mut().find(|p| p.key == key) {
                p.instances += 1;
                continue;
            }
            let (pos, hint) = self.param_pos(name, d.raw, &e);
            problems.push(Problem {
                pos,
                key,
                which: label.to_string(),
                kind: d.kind.name(),
                text: format!("{e}{hint}"),
                instances: 1,
                of: d.points.len(),
            });
        }
    }

    /// An instance's seed: derived from the pipeline seed and its label, or the stage's
    /// `seed:`.
    fn seed_of(
        &self,
        name: &str,
        st: &RawStage,
        label: &str,
        scope: &Scope,
    ) -> Result<u64, PipelineError> {
        let Some(s) = &st.seed else {
            return Ok(seed::derive(self.seed, label));
        };
        let v = substitute(&s.value, scope)
            .map_err(|e| self.err(Pos::of(s), format!("stage `{name}` seed: {e}")))?;
        v.as_u64().ok_or_else(|| {
            self.err(
                Pos::of(s),
                format!("stage `{name}` seed: expected a non-negative integer, found {v}"),
            )
        })
    }

    /// An instance's inputs, in the kind's declaration order: those connected (each checked
    /// against the kind), every required one connected, and the kind's implicit inputs.
    #[allow(clippy::too_many_arguments)]
    fn inputs(
        &self,
        stages: &Stages<'r, 'a>,
        at: At,
        d: &Draft<'r, 'a>,
        scope: &Scope,
        params: &Value,
        found: &mut Found,
        deps: &mut Vec<usize>,
    ) -> Result<Vec<PlanInput>, PipelineError> {
        let name = stages.names[at.stage];
        let st = d.raw;
        let mut inputs = Vec::new();
        for i in &st.inputs.0 {
            let spec = self.input_spec(name, d.kind, i)?;
            let texts = i.value.texts();
            if texts.is_empty() {
                return Err(self.err(
                    i.pos,
                    format!("stage `{name}` input `{}`: empty list of sources", i.key),
                ));
            }
            let mut sources = Vec::with_capacity(texts.len());
            for raw_text in &texts {
                let wire = Wire {
                    at,
                    input: inputs.len(),
                    source: sources.len(),
                    entry: i,
                    spec,
                    many_sources: texts.len() != 1,
                };
                sources.push(self.source(stages, d, &wire, raw_text, scope, found, deps)?);
            }
            inputs.push(PlanInput {
                name: i.key.clone(),
                sources,
            });
        }
        for spec in d.kind.inputs() {
            if !spec.optional && !st.inputs.0.iter().any(|i| i.key == spec.name) {
                return Err(self.err(
                    entry_pos(&self.raw.stages, name),
                    format!(
                        "stage `{name}`: required input `{}` of kind `{}` is not connected ({})",
                        spec.name,
                        d.kind.name(),
                        spec.doc
                    ),
                ));
            }
        }
        if let Some(hook) = self.hooks.of(d.kind) {
            let implicit = hook
                .implicit_inputs(&d.decl, params, self.base)
                .map_err(|e| self.decl_err(e))?;
            for (name, path) in implicit {
                inputs.push(PlanInput {
                    name,
                    sources: vec![Source::File {
                        text: path.display().to_string(),
                        path,
                    }],
                });
            }
        }
        Ok(in_declaration_order(d.kind, inputs, &mut found.refs, at))
    }

    /// The kind's declaration of a connected input; the error lists its inputs.
    fn input_spec(
        &self,
        name: &str,
        kind: &dyn StageKind,
        i: &Entry<InputValue>,
    ) -> Result<&'static InputSpec, PipelineError> {
        kind.inputs()
            .iter()
            .find(|s| s.name == i.key)
            .ok_or_else(|| {
                let valid: Vec<_> = kind
                    .inputs()
                    .iter()
                    .map(|s| format!("`{}`", s.name))
                    .collect();
                self.err(
                    i.key_pos,
                    format!(
                        "stage `{name}`: kind `{}` has no input `{}` (its inputs: {})",
                        kind.name(),
                        i.key,
                        if valid.is_empty() {
                            "none".into()
                        } else {
                            valid.join(", ")
                        }
                    ),
                )
            })
    }

    /// One source of an input: a file (its text contains `/`), a sweep's output (a
    /// placeholder, recorded in `found.refs`), or another stage's output (recorded in
    /// `deps`).
    #[allow(clippy::too_many_arguments)]
    fn source(
        &self,
        stages: &Stages<'r, 'a>,
        d: &Draft<'r, 'a>,
        wire: &Wire,
        raw_text: &str,
        scope: &Scope,
        found: &mut Found,
        deps: &mut Vec<usize>,
    ) -> Result<Source, PipelineError> {
        let (name, i) = (stages.names[wire.at.stage], wire.entry);
        let v = substitute(&Value::String(raw_text.to_string()), scope)
            .map_err(|e| self.err(i.pos, format!("stage `{name}` input `{}`: {e}", i.key)))?;
        let Value::String(text) = v else {
            return Err(self.err(
                i.pos,
                format!(
                    "stage `{name}` input `{}`: expected STAGE.OUTPUT or a file path, found {v}",
                    i.key
                ),
            ));
        };
        let read = reading(&text, self.base, self.present, |stage, output| {
            stage_output(stages, stage, output)
        })
        .map_err(|m| self.err(i.pos, format!("stage `{name}` input `{}`: {m}", i.key)))?;
        let source = if read == Reading::File {
            self.unpublished
                .check(self.base, &text, self.raw, self.registry)
                .map_err(|e| self.err(i.pos, format!("stage `{name}` input `{}`: {e}", i.key)))?;
            Source::File {
                path: self.base.join(&text),
                text,
            }
        } else if let Some(rest) = text.strip_prefix("experiments.") {
            self.sweep_source(name, d, wire, &text, rest, &mut found.refs)?
        } else {
            self.stage_source(stages, d, wire, &text, deps)?
        };
        if wire.many_sources && !wire.spec.many {
            return Err(self.err(
                i.pos,
                format!(
                    "stage `{name}` input `{}`: a list of sources needs a `many` input, and input `{}` of kind `{}` takes one artifact",
                    i.key,
                    i.key,
                    d.kind.name()
                ),
            ));
        }
        Ok(source)
    }

    /// A sweep source `experiments.SWEEP.STAGE.OUTPUT`: checked, recorded as a placeholder.
    fn sweep_source(
        &self,
        name: &str,
        d: &Draft,
        wire: &Wire,
        text: &str,
        rest: &str,
        refs: &mut Vec<SweepRef>,
    ) -> Result<Source, PipelineError> {
        let i = wire.entry;
        let (sweep, stage, output) =
            sweep::parse_source(rest, self.raw, self.registry, self.values)
                .map_err(|e| self.err(i.pos, format!("stage `{name}` input `{}`: {e}", i.key)))?;
        if !wire.spec.many {
            return Err(self.err(
                i.pos,
                format!(
                    "stage `{name}` input `{}`: `{text}` gives one artifact per member of sweep `{sweep}`, but input `{}` of kind `{}` takes one artifact; wire it to a `many` input",
                    i.key,
                    i.key,
                    d.kind.name()
                ),
            ));
        }
        refs.push(SweepRef {
            build: wire.at.build,
            instance: wire.at.instance,
            input: wire.input,
            source: wire.source,
            sweep,
            stage,
            output,
            pos: i.pos,
        });
        Ok(Source::Stage {
            stage: UNRESOLVED,
            output: String::new(),
        })
    }

    /// A source `STAGE.OUTPUT`: the stage and its output exist, and a matrix stage (or a list
    /// of sources) feeds a `many` input.
    fn stage_source(
        &self,
        stages: &Stages<'r, 'a>,
        d: &Draft,
        wire: &Wire,
        text: &str,
        deps: &mut Vec<usize>,
    ) -> Result<Source, PipelineError> {
        let (si, name, i) = (wire.at.stage, stages.names[wire.at.stage], wire.entry);
        let err = |m: String| self.err(i.pos, format!("stage `{name}` input `{}`{m}", i.key));
        let Some((from, output)) = text.split_once('.') else {
            return Err(err(format!(
                ": `{text}` is neither STAGE.OUTPUT nor a file path (file paths contain `/`, e.g. ./{text})"
            )));
        };
        let Some(fi) = stages.names.iter().position(|n| *n == from) else {
            let hint = did_you_mean(from, stages.names.iter().copied());
            return Err(err(format!(": no stage `{from}`{hint}")));
        };
        if fi == si {
            return Err(err(format!(
                " reads its own output: cycle {name} -> {name}"
            )));
        }
        let Some(from_draft) = &stages.drafts[fi] else {
            // Outside the closure being resolved: cannot happen, since the closure follows
            // these very inputs.
            return Err(err(format!(": stage `{from}` could not be resolved here")));
        };
        let from_kind = from_draft.kind;
        if !from_kind.outputs().iter().any(|o| o.name == output) {
            let valid: Vec<_> = from_kind
                .outputs()
                .iter()
                .map(|o| format!("`{}`", o.name))
                .collect();
            return Err(err(format!(
                ": stage `{from}` (kind `{}`) has no output `{output}` (its outputs: {})",
                from_kind.name(),
                valid.join(", ")
            )));
        }
        if (from_draft.matrix.is_some() || wire.many_sources) && !wire.spec.many {
            let what = if wire.many_sources {
                "a list of sources".to_string()
            } else {
                format!(
                    "`{from}` is a matrix stage ({} instances)",
                    from_draft.points.len()
                )
            };
            return Err(err(format!(
                ": {what} but input `{}` of kind `{}` takes one artifact; wire it to a `many` input",
                i.key,
                d.kind.name()
            )));
        }
        let fb = stages.build_index[fi];
        if !deps.contains(&fb) {
            deps.push(fb);
        }
        Ok(Source::Stage {
            stage: fb,
            output: output.to_string(),
        })
    }

    /// Reports the range and size problems the kinds found, all of them, first at its place.
    fn report(&self, problems: &[Problem]) -> Result<(), PipelineError> {
        if problems.is_empty() {
            return Ok(());
        }
        let lines: Vec<PipelineError> = problems
            .iter()
            .map(|p| {
                let stage = &p.key.0;
                let which = if p.of <= 1 {
                    format!("stage `{stage}`")
                } else if p.instances == 1 {
                    format!("stage `{stage}` instance `{}`", p.which)
                } else if p.instances == p.of {
                    format!(
                        "stage `{stage}` (all {} instances)",
                        grouped(p.instances as u64)
                    )
                } else {
                    format!(
                        "stage `{stage}` ({} of {} instances, e.g. `{}`)",
                        grouped(p.instances as u64),
                        grouped(p.of as u64),
                        p.which
                    )
                };
                self.err(p.pos, format!("{which} (kind `{}`): {}", p.kind, p.text))
            })
            .collect();
        let mut message = lines[0].message.clone();
        for l in &lines[1..] {
            message.push_str("\nerror: ");
            message.push_str(&l.to_string());
        }
        Err(PipelineError::new(self.file, lines[0].pos, message))
    }
}

/// One source being wired: where it goes and what it feeds.
struct Wire<'e> {
    at: At,
    /// The input's and the source's positions (in the order written).
    input: usize,
    source: usize,
    entry: &'e Entry<InputValue>,
    spec: &'static InputSpec,
    /// The input lists several sources.
    many_sources: bool,
}

/// The inputs in the kind's declaration order, so that the cache key does not depend on
/// YAML order; the sweep placeholders of this instance (which recorded their input's
/// position as written) follow their input.
fn in_declaration_order(
    kind: &dyn StageKind,
    inputs: Vec<PlanInput>,
    refs: &mut [SweepRef],
    at: At,
) -> Vec<PlanInput> {
    let mut order: Vec<usize> = (0..inputs.len()).collect();
    order.sort_by_key(|&k| kind.inputs().iter().position(|s| s.name == inputs[k].name));
    for r in refs
        .iter_mut()
        .filter(|r| r.build == at.build && r.instance == at.instance)
    {
        r.input = order.iter().position(|&k| k == r.input).unwrap_or(r.input);
    }
    let mut slots: Vec<Option<PlanInput>> = inputs.into_iter().map(Some).collect();
    order.iter().filter_map(|&k| slots[k].take()).collect()
}

/// Each wanted stage's position in the list being built (by declaration index);
/// [`UNRESOLVED`] for the others.
fn build_indices(wanted: &[bool]) -> Vec<usize> {
    let mut out = vec![UNRESOLVED; wanted.len()];
    let mut next = 0;
    for (i, w) in wanted.iter().enumerate() {
        if *w {
            out[i] = next;
            next += 1;
        }
    }
    out
}

/// The names of the stages `stage` reads from directly, as far as its inputs can be read
/// without a matrix point (inputs that need one count as files here; the full resolution
/// checks them).
fn raw_deps(st: &RawStage, shared: &BTreeMap<&str, &Value>, values: &SweepValues) -> Vec<String> {
    let scope = Scope {
        shared,
        point: None,
        stage: "",
        sweeps: values,
    };
    let mut out = Vec::new();
    for i in &st.inputs.0 {
        for t in i.value.texts() {
            let Ok(Value::String(text)) = substitute(&Value::String(t.to_string()), &scope) else {
                continue;
            };
            if text.contains('/') {
                continue;
            }
            if let Some((from, _)) = text.split_once('.')
                && from != "experiments"
            {
                out.push(from.to_string());
            }
        }
    }
    out
}

/// Whether a stage named `stage` exists (`Some`) and declares `output` (`Some(true)`), for
/// [`reading`] an input's text.
fn stage_output(stages: &Stages, stage: &str, output: &str) -> Option<bool> {
    let i = stages.names.iter().position(|n| *n == stage)?;
    Some(
        stages.drafts[i]
            .as_ref()
            .is_some_and(|d| d.kind.outputs().iter().any(|o| o.name == output)),
    )
}

/// A stage's declaration as its kind's planning hook sees it.
fn declaration<'a>(name: &'a str, pos: Pos, st: &'a RawStage) -> StageDecl<'a> {
    fn entries<'a, V, W>(
        map: &'a OrderedMap<V>,
        value: impl Fn(&'a V) -> W,
    ) -> Vec<DeclEntry<'a, W>> {
        map.0
            .iter()
            .map(|e| DeclEntry {
                key: e.key.as_str(),
                key_pos: e.key_pos,
                value: value(&e.value),
                pos: e.pos,
            })
            .collect()
    }
    StageDecl {
        name,
        pos,
        uses_pos: Pos::of(&st.uses),
        run: st.run.as_ref().map(|r| (r.value.as_str(), Pos::of(r))),
        shell: st.shell.as_ref().map(|s| (s.value, Pos::of(s))),
        outputs: entries(&st.outputs, String::as_str),
        inputs: entries(&st.inputs, |_| ()),
        params: entries(&st.params, |v| v),
    }
}

fn entry_pos<V>(map: &OrderedMap<V>, key: &str) -> Pos {
    map.get(key).map(|e| e.key_pos).unwrap_or_default()
}
