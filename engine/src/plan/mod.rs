//! From a parsed pipeline file to a plan: overrides applied, references substituted, matrix
//! stages expanded into instances, inputs wired, params type-checked, seeds derived, and the
//! stages put in a stable topological order (declaration order among ready stages).

pub mod inputs;
pub mod matrix;
pub mod order;
pub mod overrides;
pub mod substitute;
pub mod sweep;

use crate::base::names::is_identifier;
use crate::base::names::nearest;
use crate::base::pos::Pos;
use crate::file::remotes::Remotes;
use crate::file::resources::Resources;
use crate::file::{OrderedMap, PipelineError, RawPipeline, RawStage, parse_yaml};
use crate::kind::StageKind;
use crate::kind::planning::{DeclEntry, DeclError, StageDecl};
use crate::kind::registry::Registry;
use matrix::{expand_matrix, instance_label, matrix_values};
use order::topo_order;
use overrides::apply_overrides;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::path::{Path, PathBuf};
use substitute::{Scope, substitute};
use sweep::{Sweep, SweepValues};

/// A fully resolved pipeline.
pub struct Plan<'r> {
    /// The pipeline file name, for messages.
    pub file: String,
    /// The pipeline file's text as read (for run records and archives).
    pub text: String,
    pub seed: u64,
    /// `--set` overrides as given, in order.
    pub overrides: Vec<String>,
    /// Stages in topological order.
    pub stages: Vec<PlanStage<'r>>,
    /// All instances, grouped by stage in stage order, each group in matrix order.
    pub instances: Vec<Instance>,
    /// The sweeps declared under `experiments:`, in declaration order. A sweep that this
    /// plan runs has, for each member, the plan index of every stage the member needs.
    pub sweeps: Vec<Sweep>,
    /// The `remotes:` section (where to share results; it decides nothing about them).
    pub remotes: Remotes,
    /// The directory relative file inputs are resolved against (the workspace).
    pub base: PathBuf,
    /// The `allow_paths:` entries, resolved: where file inputs outside `base` may be read.
    pub allow_paths: Vec<PathBuf>,
    /// What the caller allowed the plan to accept (`--allow-large`, `--allow-outside`).
    pub options: PlanOptions,
}

/// What the person running a command allows a plan to accept beyond what the pipeline file
/// asks for: passed in by the caller (the CLI's flags), never read from the environment or a
/// global. Part of no cache key: it decides what is accepted, never what is computed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlanOptions {
    /// Accept sizes over the limits (`--allow-large`): matrix instances and sweep members
    /// over the engine's limits, and params a kind marked as over a limit (range errors are
    /// never lifted).
    pub allow_large: bool,
    /// Accept file inputs outside the workspace and its `allow_paths:` (`--allow-outside`;
    /// see [`inputs::check_confined`]).
    pub allow_outside: bool,
}

/// One stage of the plan.
pub struct PlanStage<'r> {
    pub name: String,
    pub kind: &'r dyn StageKind,
    /// Matrix keys and their values in declaration order; None for a plain stage.
    pub matrix: Option<Vec<(String, Vec<Value>)>>,
    /// Indices into [`Plan::instances`].
    pub instances: Range<usize>,
    /// Indices of the stages this one reads from, sorted.
    pub deps: Vec<usize>,
    /// Inputs as written (before substitution), for `dag`.
    pub inputs_written: Vec<(String, String)>,
    /// The stage's `resources:` (cluster executors only; not part of any key).
    pub resources: Resources,
    pub pos: Pos,
    /// For a stage a sweep member brought in: the sweep, as `experiments.NAME` (the lock
    /// groups such stages under it). None for the pipeline's own stages.
    pub group: Option<String>,
    /// For such a stage, the prefix of its name and instance labels (`NAME/MEMBER/`); empty
    /// for the pipeline's own stages. The name without it is the stage's name in the file.
    pub prefix: String,
}

impl PlanStage<'_> {
    pub fn is_matrix(&self) -> bool {
        self.matrix.is_some()
    }
    /// The stage's name in the pipeline file (without a sweep member's prefix).
    pub fn local_name(&self) -> &str {
        &self.name[self.prefix.len()..]
    }
}

/// One executable instance of a stage.
#[derive(Debug, Clone)]
pub struct Instance {
    pub stage: usize,
    /// "learn", or "fig9_trial[error_rate=0.1,trial=7]".
    pub label: String,
    /// The matrix point (empty for a plain stage).
    pub point: Vec<(String, Value)>,
    /// Fully resolved params.
    pub params: Value,
    pub seed: u64,
    /// Connected inputs, in the kind's declaration order.
    pub inputs: Vec<PlanInput>,
}

#[derive(Debug, Clone)]
pub struct PlanInput {
    pub name: String,
    /// One source, or several for a `many` input (items concatenated in this order).
    pub sources: Vec<Source>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A file, as written and as resolved against the pipeline file's directory.
    File { text: String, path: PathBuf },
    /// An output of another stage (all its instances, in matrix order).
    Stage { stage: usize, output: String },
}

impl Plan<'_> {
    pub fn stage_index(&self, name: &str) -> Option<usize> {
        self.stages.iter().position(|s| s.name == name)
    }

    /// The sources of an input as text ("a.x" or "a.x, b.y"), for messages.
    pub fn sources_text(&self, sources: &[Source]) -> String {
        sources
            .iter()
            .map(|s| self.source_text(s))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// "discretize.trials" or the file path, for messages.
    pub fn source_text(&self, source: &Source) -> String {
        match source {
            Source::File { text, .. } => text.clone(),
            Source::Stage { stage, output } => format!("{}.{output}", self.stages[*stage].name),
        }
    }

    /// The stage indices needed to build `targets` (all stages when empty), sorted.
    pub fn closure(&self, targets: &[usize]) -> Vec<usize> {
        if targets.is_empty() {
            return (0..self.stages.len()).collect();
        }
        let mut need = vec![false; self.stages.len()];
        let mut stack: Vec<usize> = targets.to_vec();
        while let Some(s) = stack.pop() {
            if !need[s] {
                need[s] = true;
                stack.extend(&self.stages[s].deps);
            }
        }
        (0..self.stages.len()).filter(|&s| need[s]).collect()
    }

    /// A file name for each item of an input: the producing output's declared file name (one
    /// per instance of its stage), or an input file's base name.
    pub fn item_names(&self, sources: &[Source]) -> Vec<String> {
        let mut out = Vec::new();
        for src in sources {
            match src {
                Source::File { path, text } => out.push(
                    path.file_name()
                        .map(|f| f.to_string_lossy().into_owned())
                        .unwrap_or_else(|| text.clone()),
                ),
                Source::Stage { stage, output } => {
                    let st = &self.stages[*stage];
                    let file = st
                        .kind
                        .outputs()
                        .iter()
                        .find(|o| o.name == output)
                        .map(|o| o.file)
                        .unwrap_or("item");
                    out.extend(st.instances.clone().map(|_| file.to_string()));
                }
            }
        }
        out
    }

    /// Resolves stage names given on the command line, suggesting the nearest on a typo.
    pub fn resolve_targets(&self, names: &[String]) -> Result<Vec<usize>, String> {
        names
            .iter()
            .map(|n| {
                self.stage_index(n).ok_or_else(|| {
                    let hint = nearest(n, self.stages.iter().map(|s| s.name.as_str()))
                        .map(|c| format!(" (did you mean `{c}`?)"))
                        .unwrap_or_default();
                    format!("no stage `{n}` in {}{hint}", self.file)
                })
            })
            .collect()
    }
}

/// Names a stage cannot take: `--set params.x=..` and `--set seed=..` mean something else,
/// `experiments.NAME...` is a sweep source and `baseline` names the pipeline in `pipeline exp`.
const RESERVED_STAGE_NAMES: &[&str] = &["params", "seed", "matrix", "experiments", "baseline"];

/// Reads, parses and resolves a pipeline file with `overrides` (`key=value` strings).
pub fn load<'r>(
    path: &Path,
    registry: &'r Registry,
    overrides: &[String],
    options: PlanOptions,
) -> Result<Plan<'r>, PipelineError> {
    load_scope(path, registry, overrides, PlanScope::All, options)
}

/// [`load`] of a part of the pipeline (see [`PlanScope`]).
pub fn load_scope<'r>(
    path: &Path,
    registry: &'r Registry,
    overrides: &[String],
    mode: PlanScope,
    options: PlanOptions,
) -> Result<Plan<'r>, PipelineError> {
    let file = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    let text = std::fs::read_to_string(path).map_err(|e| {
        PipelineError::new(
            &path.display().to_string(),
            None,
            format!("cannot read pipeline file: {e}"),
        )
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    build(&text, &file, base, registry, overrides, &mode, options)
}

/// What part of a pipeline file a plan holds.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum PlanScope {
    /// Every stage (and the sweep members that stages reading sweeps need).
    #[default]
    All,
    /// Only these stages and what they need (an experiment run for some targets).
    Targets(Vec<String>),
    /// Every member of this sweep (the stages each needs), without the pipeline's own.
    Sweep(String),
}

/// Resolves pipeline-file text; relative file inputs are resolved against `base`. Stages
/// that read a sweep (`experiments.NAME.STAGE.OUTPUT`) bring the sweep's member stages into
/// the plan (see [`crate::plan::sweep`]).
pub fn plan_from_text<'r>(
    text: &str,
    file: &str,
    base: &Path,
    registry: &'r Registry,
    overrides: &[String],
    options: PlanOptions,
) -> Result<Plan<'r>, PipelineError> {
    build(
        text,
        file,
        base,
        registry,
        overrides,
        &PlanScope::All,
        options,
    )
}

/// The plan of every member of sweep `sweep` (the stages each member needs, shared where
/// members compute the same thing), without the baseline's own stages.
pub fn sweep_plan<'r>(
    text: &str,
    file: &str,
    base: &Path,
    registry: &'r Registry,
    overrides: &[String],
    sweep: &str,
    options: PlanOptions,
) -> Result<Plan<'r>, PipelineError> {
    build(
        text,
        file,
        base,
        registry,
        overrides,
        &PlanScope::Sweep(sweep.to_string()),
        options,
    )
}

/// A stage being built: like [`PlanStage`] with its own instances, stage indices referring
/// to positions in the list being built.
pub(crate) struct StageBuild<'r> {
    pub name: String,
    pub kind: &'r dyn StageKind,
    pub matrix: Option<Vec<(String, Vec<Value>)>>,
    pub deps: Vec<usize>,
    pub inputs_written: Vec<(String, String)>,
    pub resources: Resources,
    pub pos: Pos,
    pub group: Option<String>,
    pub prefix: String,
    pub instances: Vec<Instance>,
}

/// A placeholder for a sweep source (`experiments.NAME.STAGE.OUTPUT`) inside a stage being
/// built: which instance, input and source position it fills.
pub(crate) struct SweepRef {
    pub build: usize,
    pub instance: usize,
    pub input: usize,
    pub source: usize,
    pub sweep: String,
    pub stage: String,
    pub output: String,
    pub pos: Pos,
}

/// Marks a source still to be filled by a sweep (never left in a finished plan).
const UNRESOLVED: usize = usize::MAX;

fn build<'r>(
    text: &str,
    file: &str,
    base: &Path,
    registry: &'r Registry,
    overrides: &[String],
    mode: &PlanScope,
    options: PlanOptions,
) -> Result<Plan<'r>, PipelineError> {
    let mut phases = crate::base::timing::Phases::start();
    let mut raw = parse_checked(text, file)?;
    phases.mark("plan: parse");
    // Sweep members start from the file as written (parsed once: a sweep of 132 members
    // would otherwise parse the pipeline file 133 times on every run and status).
    let pristine = (!raw.experiments.0.is_empty()).then(|| raw.clone());
    let remotes = Remotes::from_section(&raw.remotes, file)?;
    let allow_paths = crate::file::allow_paths::allow_paths(&raw, file, base)?;
    let sweeps = sweep::declared(&raw, file, options)?;
    let added = apply_overrides(&mut raw, overrides, file)?;
    let pipeline_seed = read_seed(&raw, file)?;
    let values = sweep::reference_values(&sweeps);
    // The baseline is always resolved in full, so that a mistake anywhere in the file is
    // reported whatever is run.
    let (mut builds, mut refs) = resolve(
        &raw,
        file,
        base,
        registry,
        &added,
        pipeline_seed,
        &values,
        None,
        options,
    )?;
    phases.mark("plan: resolve");
    let mut needed: Vec<(usize, BTreeSet<String>)> = Vec::new();
    if let PlanScope::Targets(targets) = mode {
        // Only the targets' closure: resolve again with those stages kept (the full
        // resolution above has checked the whole file).
        let names: Vec<&str> = raw.stages.keys().collect();
        for t in targets {
            if !names.contains(&t.as_str()) {
                let hint = nearest(t, names.iter().copied())
                    .map(|c| format!(" (did you mean `{c}`?)"))
                    .unwrap_or_default();
                return Err(PipelineError::new(
                    file,
                    None,
                    format!("no stage `{t}`{hint}"),
                ));
            }
        }
        (builds, refs) = resolve(
            &raw,
            file,
            base,
            registry,
            &added,
            pipeline_seed,
            &values,
            Some(targets),
            options,
        )?;
    }
    let only_sweep = match mode {
        PlanScope::Sweep(s) => Some(s.as_str()),
        _ => None,
    };
    match only_sweep {
        None => {
            for r in &refs {
                let si = sweeps
                    .iter()
                    .position(|s| s.name == r.sweep)
                    .ok_or_else(|| {
                        PipelineError::new(file, Some(r.pos), format!("no sweep `{}`", r.sweep))
                    })?;
                match needed.iter_mut().find(|(i, _)| *i == si) {
                    Some((_, set)) => {
                        set.insert(r.stage.clone());
                    }
                    None => needed.push((si, [r.stage.clone()].into())),
                }
            }
        }
        Some(name) => {
            let si = sweeps.iter().position(|s| s.name == name).ok_or_else(|| {
                let hint = nearest(name, sweeps.iter().map(|s| s.name.as_str()))
                    .map(|c| format!(" (did you mean `{c}`?)"))
                    .unwrap_or_default();
                let valid: Vec<_> = sweeps.iter().map(|s| format!("`{}`", s.name)).collect();
                PipelineError::new(
                    file,
                    None,
                    format!(
                        "no sweep `{name}` under `experiments:`{hint} (declared: {})",
                        if valid.is_empty() {
                            "none".into()
                        } else {
                            valid.join(", ")
                        }
                    ),
                )
            })?;
            let targets = sweeps[si].targets(raw.stages.keys());
            builds.clear();
            refs.clear();
            needed.push((si, targets.into_iter().collect()));
        }
    }
    let mut sweeps = sweeps;
    let mut sigs = sweep::Signatures::default();
    for i in 0..builds.len() {
        if !refs.iter().any(|r| r.build == i) {
            sigs.insert_existing(&builds, i);
        }
    }
    for (si, stages) in &needed {
        let sweep = &sweeps[*si];
        let keep: Vec<String> = stages.iter().cloned().collect();
        let mut member_maps = Vec::with_capacity(sweep.members.len());
        let ctx = |m: &sweep::Member, e: PipelineError| {
            PipelineError::new(
                file,
                e.pos.or(Some(sweep.pos)),
                format!("experiment `{}`: {}", sweep.experiment_name(m), e.message),
            )
        };
        // Each member is resolved on its own (the members are independent, so this runs
        // on all cores); merging them into the plan stays sequential, in member order,
        // so the plan and the first error reported are those of a sequential build.
        let resolve_member = |m: &sweep::Member| {
            let mut member_overrides = overrides.to_vec();
            member_overrides.extend(m.overrides.iter().cloned());
            let mut raw_m = match &pristine {
                Some(p) => p.clone(),
                None => parse_checked(text, file).map_err(|e| ctx(m, e))?,
            };
            let added_m =
                apply_overrides(&mut raw_m, &member_overrides, file).map_err(|e| ctx(m, e))?;
            let seed_m = read_seed(&raw_m, file).map_err(|e| ctx(m, e))?;
            resolve(
                &raw_m,
                file,
                base,
                registry,
                &added_m,
                seed_m,
                &values,
                Some(&keep),
                options,
            )
            .map_err(|e| ctx(m, e))
        };
        let threads = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(sweep.members.len() / 8);
        for (m, resolved) in sweep.members.iter().zip(crate::base::par::ordered_map(
            &sweep.members,
            threads,
            resolve_member,
        )) {
            // A resolution lost to a panic (a bug) is reported, not propagated.
            let (member_builds, member_refs) = resolved.unwrap_or_else(|| {
                Err(ctx(
                    m,
                    PipelineError::new(file, None, "internal error while resolving this member (a bug in pipeline, not in the file: please report it with this pipeline file)"),
                ))
            })?;
            if let Some(r) = member_refs.first() {
                return Err(PipelineError::new(
                    file,
                    Some(r.pos),
                    format!(
                        "sweep `{}` needs stage `{}`, which reads sweep `{}`: sweeps cannot nest",
                        sweep.name, member_builds[r.build].name, r.sweep
                    ),
                ));
            }
            let prefix = format!("{}/", sweep.experiment_name(m));
            let group = format!("experiments.{}", sweep.name);
            let map = sigs.merge(&mut builds, member_builds, &prefix, &group);
            member_maps.push(map);
        }
        let sweep = &mut sweeps[*si];
        for (m, map) in sweep.members.iter_mut().zip(member_maps) {
            m.stages = map;
        }
    }
    phases.mark("plan: sweep members");
    // Fill each sweep source with the referenced stage of every member, in grid order.
    for r in &refs {
        let sweep = sweeps
            .iter()
            .find(|s| s.name == r.sweep)
            .expect("checked above");
        let sources: Vec<Source> = sweep
            .members
            .iter()
            .map(|m| Source::Stage {
                stage: m.stages[&r.stage],
                output: r.output.clone(),
            })
            .collect();
        let deps: Vec<usize> = sources
            .iter()
            .filter_map(|s| match s {
                Source::Stage { stage, .. } => Some(*stage),
                Source::File { .. } => None,
            })
            .collect();
        let b = &mut builds[r.build];
        let list = &mut b.instances[r.instance].inputs[r.input].sources;
        list.splice(r.source..=r.source, sources);
        for d in deps {
            if !b.deps.contains(&d) {
                b.deps.push(d);
            }
        }
    }
    debug_assert!(
        builds
            .iter()
            .all(|b| b.instances.iter().all(|i| i.inputs.iter().all(|inp| inp
                .sources
                .iter()
                .all(|s| !matches!(
                    s,
                    Source::Stage { stage, .. } if *stage == UNRESOLVED
                )))))
    );
    let names: Vec<&str> = builds.iter().map(|b| b.name.as_str()).collect();
    let deps: Vec<Vec<usize>> = builds.iter().map(|b| b.deps.clone()).collect();
    let order = topo_order(&deps, &names).map_err(|cycle| {
        let pos = builds
            .iter()
            .find(|b| b.name == cycle[0])
            .map(|b| b.pos)
            .unwrap_or_default();
        PipelineError::new(file, Some(pos), format!("cycle: {}", cycle.join(" -> ")))
    })?;
    let (stages, instances) = assemble(builds, &order);
    // Member stage indices now refer to the assembled order.
    let mut new_index = vec![0; order.len()];
    for (ni, &oi) in order.iter().enumerate() {
        new_index[oi] = ni;
    }
    for s in &mut sweeps {
        for m in &mut s.members {
            for v in m.stages.values_mut() {
                *v = new_index[*v];
            }
        }
    }
    phases.mark("plan: assemble");
    Ok(Plan {
        file: file.to_string(),
        text: text.to_string(),
        seed: pipeline_seed,
        overrides: overrides.to_vec(),
        stages,
        instances,
        sweeps,
        remotes,
        base: base.to_path_buf(),
        allow_paths,
        options,
    })
}

fn parse_checked(text: &str, file: &str) -> Result<RawPipeline, PipelineError> {
    let raw: RawPipeline = parse_yaml(text, file)?;
    if raw.version.value != 1 {
        return Err(PipelineError::new(
            file,
            Some(pos_of(&raw.version)),
            format!(
                "unsupported version {}; this pipeline understands version 1",
                raw.version.value
            ),
        ));
    }
    Ok(raw)
}

fn read_seed(raw: &RawPipeline, file: &str) -> Result<u64, PipelineError> {
    raw.seed.value.as_u64().ok_or_else(|| {
        PipelineError::new(
            file,
            Some(pos_of(&raw.seed)),
            format!(
                "seed: expected a non-negative integer below 2^64, found {}",
                raw.seed.value
            ),
        )
    })
}

/// Puts built stages in `order`, renumbering stage indices, and lays their instances out
/// one stage after another.
fn assemble<'r>(
    builds: Vec<StageBuild<'r>>,
    order: &[usize],
) -> (Vec<PlanStage<'r>>, Vec<Instance>) {
    let mut new_index = vec![0; order.len()];
    for (ni, &oi) in order.iter().enumerate() {
        new_index[oi] = ni;
    }
    let mut builds: Vec<Option<StageBuild<'r>>> = builds.into_iter().map(Some).collect();
    let mut stages = Vec::with_capacity(order.len());
    let mut all = Vec::new();
    for &oi in order {
        let Some(b) = builds[oi].take() else { continue };
        let start = all.len();
        for mut inst in b.instances {
            inst.stage = new_index[oi];
            for i in &mut inst.inputs {
                for src in &mut i.sources {
                    if let Source::Stage { stage, .. } = src {
                        *stage = new_index[*stage];
                    }
                }
            }
            all.push(inst);
        }
        let mut deps: Vec<usize> = b.deps.iter().map(|&s| new_index[s]).collect();
        deps.sort_unstable();
        stages.push(PlanStage {
            name: b.name,
            kind: b.kind,
            matrix: b.matrix,
            instances: start..all.len(),
            deps,
            inputs_written: b.inputs_written,
            resources: b.resources,
            pos: b.pos,
            group: b.group,
            prefix: b.prefix,
        });
    }
    (stages, all)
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

/// Resolves the stages of `raw` (all, or the closure of `keep`), in declaration order:
/// instances with params, seeds and inputs. Sweep sources are left as placeholders,
/// returned beside the stages.
#[allow(clippy::too_many_arguments)]
fn resolve<'r>(
    raw: &RawPipeline,
    file: &str,
    base: &Path,
    registry: &'r Registry,
    added: &[(String, String)],
    pipeline_seed: u64,
    values: &SweepValues,
    keep: Option<&[String]>,
    options: PlanOptions,
) -> Result<(Vec<StageBuild<'r>>, Vec<SweepRef>), PipelineError> {
    let err = |pos: Pos, msg: String| PipelineError::new(file, Some(pos), msg);
    for e in &raw.params.0 {
        if !is_identifier(&e.key) {
            return Err(err(
                e.key_pos,
                format!("shared param name `{}` must match [a-z][a-z0-9_]*", e.key),
            ));
        }
    }
    let shared: BTreeMap<&str, &Value> = raw
        .params
        .0
        .iter()
        .map(|e| (e.key.as_str(), &e.value))
        .collect();
    let names: Vec<&str> = raw.stages.keys().collect();
    if names.is_empty() {
        return Err(PipelineError::new(
            file,
            None,
            "no stages declared under `stages:`",
        ));
    }
    // Which stages to resolve: all, or the closure of `keep` by the inputs as written.
    let wanted: Vec<bool> = match keep {
        None => vec![true; names.len()],
        Some(keep) => {
            let mut want = vec![false; names.len()];
            let mut stack: Vec<String> = keep.to_vec();
            while let Some(n) = stack.pop() {
                let Some(i) = names.iter().position(|x| *x == n) else {
                    continue;
                };
                if !want[i] {
                    want[i] = true;
                    stack.extend(raw_deps(&raw.stages.0[i].value, &shared, values));
                }
            }
            want
        }
    };
    // Position of each wanted stage (by declaration index) in the list being built.
    let mut build_index = vec![UNRESOLVED; names.len()];
    let mut next = 0;
    for (i, w) in wanted.iter().enumerate() {
        if *w {
            build_index[i] = next;
            next += 1;
        }
    }

    // First pass: names, kinds, matrices.
    struct Draft<'r, 'a> {
        raw: &'a RawStage,
        decl: StageDecl<'a>,
        kind: &'r dyn StageKind,
        matrix: Option<Vec<(String, Vec<Value>)>>,
        points: Vec<Vec<(String, Value)>>,
        resources: Resources,
    }
    let mut drafts: Vec<Option<Draft>> = Vec::new();
    for (di, entry) in raw.stages.0.iter().enumerate() {
        let name = &entry.key;
        if !is_identifier(name) {
            return Err(err(
                entry.key_pos,
                format!("stage name `{name}` must match [a-z][a-z0-9_]*"),
            ));
        }
        if RESERVED_STAGE_NAMES.contains(&name.as_str()) {
            return Err(err(
                entry.key_pos,
                format!("stage name `{name}` is reserved (it would clash with `--set {name}...`)"),
            ));
        }
        let st = &entry.value;
        let kind = registry.get(&st.uses.value).ok_or_else(|| {
            let hint = registry
                .nearest(&st.uses.value)
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            err(
                pos_of(&st.uses),
                format!(
                    "stage `{name}`: unknown stage kind `{}`{hint}; `pipeline kinds` lists them",
                    st.uses.value
                ),
            )
        })?;
        let decl = declaration(name, entry.key_pos, st);
        check_declaration(&decl, &st.uses.value, kind, registry, file)?;
        if !wanted[di] {
            drafts.push(None);
            continue;
        }
        let matrix = if st.matrix.0.is_empty() {
            None
        } else {
            let mut axes = Vec::new();
            for m in &st.matrix.0 {
                if !is_identifier(&m.key) {
                    return Err(err(
                        m.key_pos,
                        format!(
                            "stage `{name}`: matrix key `{}` must match [a-z][a-z0-9_]*",
                            m.key
                        ),
                    ));
                }
                let scope = Scope {
                    shared: &shared,
                    point: None,
                    stage: name,
                    sweeps: values,
                };
                let v = substitute(&m.value, &scope)
                    .map_err(|e| err(m.pos, format!("stage `{name}` matrix `{}`: {e}", m.key)))?;
                let values = matrix_values(&v)
                    .map_err(|e| err(m.pos, format!("stage `{name}` matrix `{}`: {e}", m.key)))?;
                axes.push((m.key.clone(), values));
            }
            Some(axes)
        };
        if let Some(axes) = &matrix {
            let n = axes
                .iter()
                .fold(1u64, |n, (_, v)| n.saturating_mul(v.len() as u64));
            if n > crate::base::limits::MAX_STAGE_INSTANCES && !options.allow_large {
                let sizes: Vec<String> = axes
                    .iter()
                    .map(|(k, v)| format!("{k} {}", crate::base::limits::grouped(v.len() as u64)))
                    .collect();
                return Err(err(
                    st.matrix.0[0].key_pos,
                    format!(
                        "stage `{name}` matrix: {} instances ({}) are over the limit of {} per stage (planning them alone takes about {}); {}",
                        crate::base::limits::grouped(n),
                        sizes.join(" x "),
                        crate::base::limits::grouped(crate::base::limits::MAX_STAGE_INSTANCES),
                        crate::base::limits::bytes(
                            n as f64 * crate::base::limits::BYTES_PER_INSTANCE as f64
                        ),
                        crate::base::limits::LIFT_HINT
                    ),
                ));
            }
        }
        let points = match &matrix {
            None => vec![Vec::new()],
            Some(axes) => expand_matrix(axes),
        };
        let mut resources = Resources::default();
        for r in &st.resources.0 {
            let scope = Scope {
                shared: &shared,
                point: None,
                stage: name,
                sweeps: values,
            };
            // An unknown key is reported at the key, a bad value at the value.
            let pos = if crate::file::resources::KEYS.contains(&r.key.as_str()) {
                r.pos
            } else {
                r.key_pos
            };
            substitute(&r.value, &scope)
                .and_then(|v| resources.set(&r.key, &v))
                .map_err(|e| err(pos, format!("stage `{name}` resources: {e}")))?;
        }
        drafts.push(Some(Draft {
            raw: st,
            decl,
            kind,
            matrix,
            points,
            resources,
        }));
    }
    // A kind with a planning hook may make a kind for each stage (one that declares its own
    // inputs and outputs), once every stage's matrix is known (an input fed by a matrix stage
    // is a list).
    for di in 0..drafts.len() {
        let Some(d) = &drafts[di] else { continue };
        let Some(hook) = d.kind.planning() else {
            continue;
        };
        let mut ins = Vec::new();
        for i in &d.raw.inputs.0 {
            let texts = i.value.texts();
            let many = texts.len() != 1
                || texts.iter().any(|t| {
                    let scope = Scope {
                        shared: &shared,
                        point: None,
                        stage: "",
                        sweeps: values,
                    };
                    match substitute(&Value::String(t.to_string()), &scope) {
                        Ok(Value::String(text)) if !text.contains('/') => {
                            text.starts_with("experiments.")
                                || text.split_once('.').is_some_and(|(from, _)| {
                                    names.iter().position(|n| *n == from).is_some_and(|fi| {
                                        drafts[fi].as_ref().is_some_and(|f| f.matrix.is_some())
                                    })
                                })
                        }
                        _ => false,
                    }
                });
            ins.push((i.key.clone(), many));
        }
        let kind = hook.kind_for_stage(&d.decl, &ins);
        if let Some(d) = &mut drafts[di] {
            d.kind = kind;
        }
    }

    // Second pass: per-instance params, seeds and inputs. Range and size problems found by
    // the kinds' `validate_params` are collected (once per stage, path and message, however
    // many matrix instances share it) and reported together after the pass.
    struct Problem {
        pos: Pos,
        key: (String, String, String),
        which: String,
        kind: &'static str,
        text: String,
        instances: usize,
        of: usize,
    }
    let mut problems: Vec<Problem> = Vec::new();
    let mut builds: Vec<StageBuild<'r>> = Vec::new();
    let mut refs: Vec<SweepRef> = Vec::new();
    for (si, d) in drafts.iter().enumerate() {
        let Some(d) = d else { continue };
        let name = names[si];
        let bi = build_index[si];
        let st = d.raw;
        let mut deps: Vec<usize> = Vec::new();
        let mut instances = Vec::with_capacity(d.points.len());
        for point in &d.points {
            let label = instance_label(name, point);
            let scope = Scope {
                shared: &shared,
                point: Some(point).filter(|p| !p.is_empty()),
                stage: name,
                sweeps: values,
            };
            let mut params = serde_json::Map::new();
            for p in &st.params.0 {
                let v = substitute(&p.value, &scope)
                    .map_err(|e| err(p.pos, format!("stage `{name}` param `{}`: {e}", p.key)))?;
                params.insert(p.key.clone(), v);
            }
            if let Some(hook) = d.kind.planning() {
                hook.instance_params(&d.decl, &|v| substitute(v, &scope), &mut params)
                    .map_err(|e| decl_error(file, e))?;
            }
            let params = Value::Object(params);
            d.kind.check_params(&params).map_err(|e| {
                let which = if point.is_empty() {
                    format!("stage `{name}`")
                } else {
                    format!("stage `{name}` instance `{label}`")
                };
                let pos = if e.path.is_empty() || e.path == "." {
                    None
                } else {
                    st.params.get(e.path.split(['.', '[']).next().unwrap_or(""))
                };
                let via_set =
                    pos.is_some_and(|p| added.contains(&(name.to_string(), p.key.clone())));
                let hint = if via_set { " (set by --set)" } else { "" };
                err(
                    pos.map(|p| p.pos).unwrap_or(entry_pos(&raw.stages, name)),
                    format!("{which} (kind `{}`): {e}{hint}", d.kind.name()),
                )
            })?;
            for e in d.kind.validate_params(&params) {
                if e.over_limit && options.allow_large {
                    continue;
                }
                let key = (name.to_string(), e.path.clone(), e.message.clone());
                if let Some(p) = problems.iter_mut().find(|p| p.key == key) {
                    p.instances += 1;
                    continue;
                }
                let pos = if e.path.is_empty() || e.path == "." {
                    None
                } else {
                    st.params.get(e.path.split(['.', '[']).next().unwrap_or(""))
                };
                let via_set =
                    pos.is_some_and(|p| added.contains(&(name.to_string(), p.key.clone())));
                let hint = if via_set { " (set by --set)" } else { "" };
                problems.push(Problem {
                    pos: pos.map(|p| p.pos).unwrap_or(entry_pos(&raw.stages, name)),
                    key,
                    which: label.clone(),
                    kind: d.kind.name(),
                    text: format!("{e}{hint}"),
                    instances: 1,
                    of: d.points.len(),
                });
            }
            let seed = match &st.seed {
                None => crate::base::seed::derive(pipeline_seed, &label),
                Some(s) => {
                    let v = substitute(&s.value, &scope)
                        .map_err(|e| err(pos_of(s), format!("stage `{name}` seed: {e}")))?;
                    v.as_u64().ok_or_else(|| {
                        err(
                            pos_of(s),
                            format!(
                                "stage `{name}` seed: expected a non-negative integer, found {v}"
                            ),
                        )
                    })?
                }
            };
            let mut inputs = Vec::new();
            for i in &st.inputs.0 {
                let Some(spec) = d.kind.inputs().iter().find(|s| s.name == i.key) else {
                    let valid: Vec<_> = d
                        .kind
                        .inputs()
                        .iter()
                        .map(|s| format!("`{}`", s.name))
                        .collect();
                    return Err(err(
                        i.key_pos,
                        format!(
                            "stage `{name}`: kind `{}` has no input `{}` (its inputs: {})",
                            d.kind.name(),
                            i.key,
                            if valid.is_empty() {
                                "none".into()
                            } else {
                                valid.join(", ")
                            }
                        ),
                    ));
                };
                let texts = i.value.texts();
                let many_sources = texts.len() != 1;
                if texts.is_empty() {
                    return Err(err(
                        i.pos,
                        format!("stage `{name}` input `{}`: empty list of sources", i.key),
                    ));
                }
                let mut sources = Vec::with_capacity(texts.len());
                for raw_text in texts {
                    let v =
                        substitute(&Value::String(raw_text.to_string()), &scope).map_err(|e| {
                            err(i.pos, format!("stage `{name}` input `{}`: {e}", i.key))
                        })?;
                    let Value::String(text) = v else {
                        return Err(err(
                            i.pos,
                            format!(
                                "stage `{name}` input `{}`: expected STAGE.OUTPUT or a file path, found {v}",
                                i.key
                            ),
                        ));
                    };
                    let source = if text.contains('/') {
                        Source::File {
                            path: base.join(&text),
                            text,
                        }
                    } else if let Some(rest) = text.strip_prefix("experiments.") {
                        let sref =
                            sweep::parse_source(rest, raw, registry, values).map_err(|e| {
                                err(i.pos, format!("stage `{name}` input `{}`: {e}", i.key))
                            })?;
                        if !spec.many {
                            return Err(err(
                                i.pos,
                                format!(
                                    "stage `{name}` input `{}`: `{text}` gives one artifact per member of sweep `{}`, but input `{}` of kind `{}` takes one artifact; wire it to a `many` input",
                                    i.key,
                                    sref.0,
                                    i.key,
                                    d.kind.name()
                                ),
                            ));
                        }
                        refs.push(SweepRef {
                            build: bi,
                            instance: instances.len(),
                            input: inputs.len(),
                            source: sources.len(),
                            sweep: sref.0,
                            stage: sref.1,
                            output: sref.2,
                            pos: i.pos,
                        });
                        Source::Stage {
                            stage: UNRESOLVED,
                            output: String::new(),
                        }
                    } else {
                        let Some((from, output)) = text.split_once('.') else {
                            return Err(err(
                                i.pos,
                                format!(
                                    "stage `{name}` input `{}`: `{text}` is neither STAGE.OUTPUT nor a file path (file paths contain `/`, e.g. ./{text})",
                                    i.key
                                ),
                            ));
                        };
                        let Some(fi) = names.iter().position(|n| *n == from) else {
                            let hint = nearest(from, names.iter().copied())
                                .map(|c| format!(" (did you mean `{c}`?)"))
                                .unwrap_or_default();
                            return Err(err(
                                i.pos,
                                format!(
                                    "stage `{name}` input `{}`: no stage `{from}`{hint}",
                                    i.key
                                ),
                            ));
                        };
                        if fi == si {
                            return Err(err(
                                i.pos,
                                format!(
                                    "stage `{name}` input `{}` reads its own output: cycle {name} -> {name}",
                                    i.key
                                ),
                            ));
                        }
                        let Some(from_draft) = &drafts[fi] else {
                            // Outside the closure being resolved: cannot happen, since the
                            // closure follows these very inputs.
                            return Err(err(
                                i.pos,
                                format!(
                                    "stage `{name}` input `{}`: stage `{from}` could not be resolved here",
                                    i.key
                                ),
                            ));
                        };
                        let from_kind = from_draft.kind;
                        if !from_kind.outputs().iter().any(|o| o.name == output) {
                            let valid: Vec<_> = from_kind
                                .outputs()
                                .iter()
                                .map(|o| format!("`{}`", o.name))
                                .collect();
                            return Err(err(
                                i.pos,
                                format!(
                                    "stage `{name}` input `{}`: stage `{from}` (kind `{}`) has no output `{output}` (its outputs: {})",
                                    i.key,
                                    from_kind.name(),
                                    valid.join(", ")
                                ),
                            ));
                        }
                        if (from_draft.matrix.is_some() || many_sources) && !spec.many {
                            return Err(err(
                                i.pos,
                                format!(
                                    "stage `{name}` input `{}`: {} but input `{}` of kind `{}` takes one artifact; wire it to a `many` input",
                                    i.key,
                                    if many_sources {
                                        "a list of sources".to_string()
                                    } else {
                                        format!(
                                            "`{from}` is a matrix stage ({} instances)",
                                            from_draft.points.len()
                                        )
                                    },
                                    i.key,
                                    d.kind.name()
                                ),
                            ));
                        }
                        let fb = build_index[fi];
                        if !deps.contains(&fb) {
                            deps.push(fb);
                        }
                        Source::Stage {
                            stage: fb,
                            output: output.to_string(),
                        }
                    };
                    if many_sources && !spec.many {
                        return Err(err(
                            i.pos,
                            format!(
                                "stage `{name}` input `{}`: a list of sources needs a `many` input, and input `{}` of kind `{}` takes one artifact",
                                i.key,
                                i.key,
                                d.kind.name()
                            ),
                        ));
                    }
                    sources.push(source);
                }
                inputs.push(PlanInput {
                    name: i.key.clone(),
                    sources,
                });
            }
            for spec in d.kind.inputs() {
                if !spec.optional && !st.inputs.0.iter().any(|i| i.key == spec.name) {
                    return Err(err(
                        entry_pos(&raw.stages, name),
                        format!(
                            "stage `{name}`: required input `{}` of kind `{}` is not connected ({})",
                            spec.name,
                            d.kind.name(),
                            spec.doc
                        ),
                    ));
                }
            }
            if let Some(hook) = d.kind.planning() {
                let implicit = hook
                    .implicit_inputs(&d.decl, &params, base)
                    .map_err(|e| decl_error(file, e))?;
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
            // Kind declaration order, so that the cache key does not depend on YAML order.
            // (Sweep placeholders recorded their input position before this sort.)
            let order: Vec<usize> = {
                let mut idx: Vec<usize> = (0..inputs.len()).collect();
                idx.sort_by_key(|&k| {
                    d.kind
                        .inputs()
                        .iter()
                        .position(|s| s.name == inputs[k].name)
                });
                idx
            };
            let n_inst = instances.len();
            for r in refs
                .iter_mut()
                .filter(|r| r.build == bi && r.instance == n_inst)
            {
                r.input = order.iter().position(|&k| k == r.input).unwrap_or(r.input);
            }
            let mut slots: Vec<Option<PlanInput>> = inputs.into_iter().map(Some).collect();
            let inputs: Vec<PlanInput> = order.iter().filter_map(|&k| slots[k].take()).collect();
            instances.push(Instance {
                stage: bi,
                label,
                point: point.clone(),
                params,
                seed,
                inputs,
            });
        }
        builds.push(StageBuild {
            name: name.to_string(),
            kind: d.kind,
            matrix: d.matrix.clone(),
            deps,
            inputs_written: st
                .inputs
                .0
                .iter()
                .map(|e| (e.key.clone(), e.value.display()))
                .collect(),
            resources: d.resources.clone(),
            pos: raw.stages.0[si].key_pos,
            group: None,
            prefix: String::new(),
            instances,
        });
    }
    if !problems.is_empty() {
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
                        crate::base::limits::grouped(p.instances as u64)
                    )
                } else {
                    format!(
                        "stage `{stage}` ({} of {} instances, e.g. `{}`)",
                        crate::base::limits::grouped(p.instances as u64),
                        crate::base::limits::grouped(p.of as u64),
                        p.which
                    )
                };
                err(p.pos, format!("{which} (kind `{}`): {}", p.kind, p.text))
            })
            .collect();
        let mut message = lines[0].message.clone();
        for l in &lines[1..] {
            message.push_str("\nerror: ");
            message.push_str(&l.to_string());
        }
        return Err(PipelineError::new(file, lines[0].pos, message));
    }
    // Placeholders within one input are spliced from the last to the first, so that the
    // earlier source positions stay valid.
    refs.sort_by(|a, b| {
        (a.build, a.instance, a.input)
            .cmp(&(b.build, b.instance, b.input))
            .then(b.source.cmp(&a.source))
    });
    Ok((builds, refs))
}

/// A stage's declaration as its kind's planning hook sees it.
fn declaration<'a>(name: &'a str, pos: Pos, st: &'a RawStage) -> StageDecl<'a> {
    StageDecl {
        name,
        pos,
        uses_pos: pos_of(&st.uses),
        run: st.run.as_ref().map(|r| (r.value.as_str(), pos_of(r))),
        shell: st.shell.as_ref().map(|s| (s.value, pos_of(s))),
        outputs: st
            .outputs
            .0
            .iter()
            .map(|e| DeclEntry {
                key: e.key.as_str(),
                key_pos: e.key_pos,
                value: e.value.as_str(),
                pos: e.pos,
            })
            .collect(),
        inputs: st
            .inputs
            .0
            .iter()
            .map(|e| DeclEntry {
                key: e.key.as_str(),
                key_pos: e.key_pos,
                value: (),
                pos: e.pos,
            })
            .collect(),
        params: st
            .params
            .0
            .iter()
            .map(|e| DeclEntry {
                key: e.key.as_str(),
                key_pos: e.key_pos,
                value: &e.value,
                pos: e.pos,
            })
            .collect(),
    }
}

/// The stage fields beside `uses:` (`run:`, `shell:`, `outputs:`) belong to the kinds whose
/// planning hook reads them; such a hook checks the rest of the declaration.
fn check_declaration(
    decl: &StageDecl,
    uses: &str,
    kind: &dyn StageKind,
    registry: &Registry,
    file: &str,
) -> Result<(), PipelineError> {
    let hook = kind.planning();
    let takes = hook.map_or(&[][..], |h| h.fields());
    if let Some((field, pos)) = decl.fields().into_iter().find(|(f, _)| !takes.contains(f)) {
        let owner = registry
            .kinds()
            .find(|k| k.planning().is_some_and(|h| h.fields().contains(&field)))
            .map_or_else(
                || "no kind this pipeline knows".to_string(),
                |k| format!("`uses: {}` stages", k.name()),
            );
        return Err(PipelineError::new(
            file,
            Some(pos),
            format!(
                "stage `{}`: `{field}:` is for {owner}; kind `{uses}` declares its own outputs and takes its settings under `params:`",
                decl.name
            ),
        ));
    }
    match hook {
        Some(h) => h.check(decl).map_err(|e| decl_error(file, e)),
        None => Ok(()),
    }
}

fn decl_error(file: &str, e: DeclError) -> PipelineError {
    PipelineError::new(file, Some(e.pos), e.message)
}

fn pos_of<T>(s: &serde_saphyr::Spanned<T>) -> Pos {
    Pos {
        line: s.referenced.line() as u32,
        col: s.referenced.column() as u32,
    }
}

fn entry_pos<V>(map: &OrderedMap<V>, key: &str) -> Pos {
    map.get(key).map(|e| e.key_pos).unwrap_or_default()
}

#[cfg(test)]
mod plan_tests {
    use super::*;

    fn registry() -> Registry {
        let mut r = Registry::new();
        crate::kinds::register(&mut r);
        r
    }

    const TEXT: &str = "version: 1\nseed: 2007\nparams:\n  n: 3\nstages:\n  sum:\n    uses: combine\n    params: {op: sum}\n    inputs: {parts: sweep.vector}\n  sweep:\n    uses: random_vector\n    matrix:\n      s: [1, 2]\n      t: {range: [0, 3]}\n    params: {n: \"${params.n}\", scale: \"${matrix.s}\"}\n  fixed:\n    uses: random_vector\n    seed: 42\n    params: {n: 1}\n";

    #[test]
    fn instances_seeds_and_order() {
        let reg = registry();
        let plan = plan_from_text(
            TEXT,
            "p.yaml",
            Path::new("/ws"),
            &reg,
            &[],
            PlanOptions::default(),
        )
        .unwrap();
        // sweep comes before sum although declared after it; fixed keeps its declaration slot.
        let names: Vec<&str> = plan.stages.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["sweep", "sum", "fixed"]);
        assert_eq!(plan.stages[0].instances, 0..6);
        let i = &plan.instances[4];
        assert_eq!(i.label, "sweep[s=2,t=1]");
        assert_eq!(i.params, serde_json::json!({"n": 3, "scale": 2}));
        assert_eq!(i.seed, crate::base::seed::derive(2007, "sweep[s=2,t=1]"));
        assert_eq!(plan.instances[7].seed, 42, "explicit seed");
        assert_eq!(plan.stages[1].deps, vec![0]);
        assert_eq!(
            plan.instances[6].inputs[0].sources[0],
            Source::Stage {
                stage: 0,
                output: "vector".into()
            }
        );
    }

    #[test]
    fn overrides_reach_every_reference() {
        let reg = registry();
        let plan = plan_from_text(
            TEXT,
            "p.yaml",
            Path::new("/ws"),
            &reg,
            &["params.n=5".into(), "fixed.n=2".into(), "seed=1".into()],
            PlanOptions::default(),
        )
        .unwrap();
        assert!(plan.instances[..6].iter().all(|i| i.params["n"] == 5));
        assert_eq!(plan.instances[7].params["n"], 2);
        assert_eq!(
            plan.instances[0].seed,
            crate::base::seed::derive(1, "sweep[s=1,t=0]")
        );
    }

    #[test]
    fn closure_follows_dependencies() {
        let reg = registry();
        let plan = plan_from_text(
            TEXT,
            "p.yaml",
            Path::new("/ws"),
            &reg,
            &[],
            PlanOptions::default(),
        )
        .unwrap();
        assert_eq!(plan.closure(&[1]), vec![0, 1]);
        assert_eq!(plan.closure(&[2]), vec![2]);
        assert_eq!(plan.closure(&[]), vec![0, 1, 2]);
    }
}

#[cfg(test)]
mod override_tests {
    use super::*;

    #[test]
    fn nested_overrides_reach_inside_mappings() {
        let mut reg = Registry::new();
        crate::kinds::register(&mut reg);
        let text = "version: 1\nseed: 1\nparams:\n  opts: {a: {b: 1}}\nstages:\n  s:\n    uses: sleep\n    params: {ms: 0, tag: {x: 1, y: [1, 2]}}\n  t:\n    uses: sleep\n    params: {ms: 0, tag: \"${params.opts}\"}\n";
        let plan = plan_from_text(
            text,
            "p.yaml",
            Path::new("/"),
            &reg,
            &["s.tag.x=5".into(), "params.opts.a.b=2".into()],
            PlanOptions::default(),
        )
        .unwrap();
        assert_eq!(
            plan.instances[0].params["tag"],
            serde_json::json!({"x": 5, "y": [1, 2]})
        );
        assert_eq!(
            plan.instances[1].params["tag"],
            serde_json::json!({"a": {"b": 2}})
        );
        let e = plan_from_text(
            text,
            "p.yaml",
            Path::new("/"),
            &reg,
            &["s.tag.z.w=5".into()],
            PlanOptions::default(),
        )
        .err()
        .unwrap();
        assert!(
            e.message.contains("no key `z` here (keys: `x`, `y`)"),
            "{e}"
        );
        let e = plan_from_text(
            text,
            "p.yaml",
            Path::new("/"),
            &reg,
            &["t.tag.a=5".into()],
            PlanOptions::default(),
        )
        .err()
        .unwrap();
        assert!(e.message.contains("reference"), "{e}");
        let e = plan_from_text(
            text,
            "p.yaml",
            Path::new("/"),
            &reg,
            &["s.ms.x=5".into()],
            PlanOptions::default(),
        )
        .err()
        .unwrap();
        assert!(e.message.contains("not a mapping"), "{e}");
    }
}
