//! From a parsed pipeline file to a plan: overrides applied, references substituted, matrix
//! stages expanded into instances, inputs wired, params type-checked, seeds derived, and the
//! stages put in a stable topological order (declaration order among ready stages).

mod build;
pub mod inputs;
pub mod matrix;
pub mod order;
pub mod origin;
pub mod overrides;
mod published;
mod reading;
mod resolve;
pub mod substitute;
pub mod sweep;

use crate::base::names::nearest;
use crate::base::pos::Pos;
use crate::file::PipelineError;
use crate::file::remotes::Remotes;
use crate::file::resources::Resources;
use crate::kind::StageKind;
use crate::kind::planning::PlanHooks;
use crate::kind::registry::Registry;
use serde_json::Value;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use sweep::Sweep;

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
    /// The kinds' planning hooks for this plan ([`PlanHooks`]): what they found (a program
    /// on `PATH`) is what the plan rests on, and the no-op record asks them again.
    pub hooks: Arc<PlanHooks>,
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
    builder(&text, &file, base, registry, overrides, options).build(&mode)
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
/// the plan (see [`sweep`]).
pub fn plan_from_text<'r>(
    text: &str,
    file: &str,
    base: &Path,
    registry: &'r Registry,
    overrides: &[String],
    options: PlanOptions,
) -> Result<Plan<'r>, PipelineError> {
    builder(text, file, base, registry, overrides, options).build(&PlanScope::All)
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
    builder(text, file, base, registry, overrides, options)
        .build(&PlanScope::Sweep(sweep.to_string()))
}

fn builder<'r, 'a>(
    text: &'a str,
    file: &'a str,
    base: &'a Path,
    registry: &'r Registry,
    overrides: &'a [String],
    options: PlanOptions,
) -> build::Builder<'r, 'a> {
    build::Builder {
        text,
        file,
        base,
        registry,
        overrides,
        options,
        unpublished: Default::default(),
        present: Default::default(),
        hooks: Arc::new(registry.begin_plan()),
    }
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

#[cfg(test)]
mod plan_tests {
    use super::*;

    fn registry() -> Registry {
        let mut r = Registry::new();
        crate::kinds::register(&mut r);
        r
    }

    /// The plan of `text` in `/ws` with `overrides`, or its error.
    pub(super) fn planned(text: &str, overrides: &[&str]) -> Result<Plan<'static>, PipelineError> {
        let reg: &'static Registry = Box::leak(Box::new(registry()));
        let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
        plan_from_text(
            text,
            "p.yaml",
            Path::new("/ws"),
            reg,
            &overrides,
            PlanOptions::default(),
        )
    }

    const TEXT: &str = "version: 1\nseed: 2007\nparams:\n  n: 3\nstages:\n  sum:\n    uses: combine\n    params: {op: sum}\n    inputs: {parts: sweep.vector}\n  sweep:\n    uses: random_vector\n    matrix:\n      s: [1, 2]\n      t: {range: [0, 3]}\n    params: {n: \"${params.n}\", scale: \"${matrix.s}\"}\n  fixed:\n    uses: random_vector\n    seed: 42\n    params: {n: 1}\n";

    #[test]
    fn instances_seeds_and_order() {
        let plan = planned(TEXT, &[]).unwrap();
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
        let plan = planned(TEXT, &["params.n=5", "fixed.n=2", "seed=1"]).unwrap();
        assert!(plan.instances[..6].iter().all(|i| i.params["n"] == 5));
        assert_eq!(plan.instances[7].params["n"], 2);
        assert_eq!(
            plan.instances[0].seed,
            crate::base::seed::derive(1, "sweep[s=1,t=0]")
        );
    }

    #[test]
    fn closure_follows_dependencies() {
        let plan = planned(TEXT, &[]).unwrap();
        assert_eq!(plan.closure(&[1]), vec![0, 1]);
        assert_eq!(plan.closure(&[2]), vec![2]);
        assert_eq!(plan.closure(&[]), vec![0, 1, 2]);
    }
}

#[cfg(test)]
mod override_tests {
    use super::plan_tests::planned;

    #[test]
    fn nested_overrides_reach_inside_mappings() {
        let text = "version: 1\nseed: 1\nparams:\n  opts: {a: {b: 1}}\nstages:\n  s:\n    uses: sleep\n    params: {ms: 0, tag: {x: 1, y: [1, 2]}}\n  t:\n    uses: sleep\n    params: {ms: 0, tag: \"${params.opts}\"}\n";
        let plan = planned(text, &["s.tag.x=5", "params.opts.a.b=2"]).unwrap();
        assert_eq!(
            plan.instances[0].params["tag"],
            serde_json::json!({"x": 5, "y": [1, 2]})
        );
        assert_eq!(
            plan.instances[1].params["tag"],
            serde_json::json!({"a": {"b": 2}})
        );
        let e = planned(text, &["s.tag.z.w=5"]).err().unwrap();
        assert!(
            e.message.contains("no key `z` here (keys: `x`, `y`)"),
            "{e}"
        );
        let e = planned(text, &["t.tag.a=5"]).err().unwrap();
        assert!(e.message.contains("reference"), "{e}");
        let e = planned(text, &["s.ms.x=5"]).err().unwrap();
        assert!(e.message.contains("not a mapping"), "{e}");
    }
}

#[cfg(test)]
mod hook_tests {
    use super::*;

    /// Plans of one process (as `pipeline ui` makes them) each look for the program again: a
    /// hook remembers what it found for its own plan only.
    #[test]
    fn each_plan_of_a_process_looks_for_its_programs_again() {
        let mut registry = Registry::new();
        crate::kinds::register(&mut registry);
        let ws = tempfile::tempdir().unwrap();
        let text = "version: 1\nseed: 1\nstages:\n  s:\n    uses: command\n    run: ./tool.sh {params.i} {outputs.o}\n    params: {i: \"${matrix.i}\"}\n    matrix: {i: {range: [0, 3]}}\n    outputs: {o: o.txt}\n";
        let plan = || {
            plan_from_text(
                text,
                "p.yaml",
                ws.path(),
                &registry,
                &[],
                PlanOptions::default(),
            )
        };
        let e = plan().err().unwrap();
        assert!(e.message.contains("program `./tool.sh` not found"), "{e}");
        std::fs::write(ws.path().join("tool.sh"), "").unwrap();
        let p = plan().unwrap();
        assert_eq!(p.instances.len(), 3);
        for inst in &p.instances {
            let program = inst.inputs.iter().find(|i| i.name == "program").unwrap();
            assert!(
                matches!(&program.sources[..], [Source::File { path, .. }] if *path == ws.path().join("./tool.sh"))
            );
        }
    }
}
