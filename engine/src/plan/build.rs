//! Building a plan from pipeline-file text, as passes over a [`Builder`]: read the file
//! (version, sections, sweeps, overrides, seed); resolve the baseline in full, so that a
//! mistake anywhere in the file is reported whatever is run; narrow it to the scope asked
//! for; resolve the sweep members the plan needs and merge them in (sharing what they have
//! in common); fill the sweep sources; and put the stages in order.

use super::order::topo_order;
use super::overrides::apply_overrides;
use super::published::Unpublished;
use super::reading::Present;
use super::resolve::{Resolver, UNRESOLVED};
use super::sweep::{self, Member, Signatures, Sweep, SweepValues};
use super::{Instance, Plan, PlanOptions, PlanScope, PlanStage, Source, StageBuild, SweepRef};
use crate::base::names::did_you_mean;
use crate::base::pos::Pos;
use crate::base::timing::Phases;
use crate::file::allow_paths::allow_paths;
use crate::file::remotes::Remotes;
use crate::file::{PipelineError, RawPipeline, parse_yaml};
use crate::kind::planning::PlanHooks;
use crate::kind::registry::Registry;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One build: the request every pass reads.
pub(super) struct Builder<'r, 'a> {
    pub text: &'a str,
    pub file: &'a str,
    /// The directory relative file inputs are resolved against.
    pub base: &'a Path,
    pub registry: &'r Registry,
    /// `--set` overrides, in order.
    pub overrides: &'a [String],
    pub options: PlanOptions,
    /// File inputs found to name no published copy, shared by every resolver of the build.
    pub unpublished: Unpublished,
    /// Which input texts name an existing file, shared likewise.
    pub present: Present,
    /// The kinds' planning hooks for this plan, shared likewise and kept by the plan.
    pub hooks: Arc<PlanHooks>,
}

/// The pipeline file as read, with the overrides applied.
struct Read {
    raw: RawPipeline,
    /// The file as written, for sweep members (parsed once: a sweep of 132 members would
    /// otherwise parse the pipeline file 133 times on every run and status); None when it
    /// declares no sweeps.
    pristine: Option<RawPipeline>,
    remotes: Remotes,
    allow_paths: Vec<PathBuf>,
    sweeps: Vec<Sweep>,
    /// The (stage, param) pairs the overrides wrote.
    added: Vec<(String, String)>,
    seed: u64,
    values: SweepValues,
}

/// Stages being built, and the sweep sources they still lack.
struct Built<'r> {
    builds: Vec<StageBuild<'r>>,
    refs: Vec<SweepRef>,
}

/// The stages of one sweep the plan needs each member to run (by sweep index).
type Needed = Vec<(usize, BTreeSet<String>)>;

impl<'r> Builder<'r, '_> {
    /// The plan of `mode`'s part of the pipeline.
    pub fn build(&self, mode: &PlanScope) -> Result<Plan<'r>, PipelineError> {
        let mut phases = Phases::start();
        let raw = parse_checked(self.text, self.file)?;
        phases.mark("plan: parse");
        let mut read = self.read(raw)?;
        let built = self.resolver(&read.raw, &read.added, read.seed, &read.values);
        let built = Built::from(built.resolve(None)?);
        phases.mark("plan: resolve");
        let (mut built, needed) = self.narrow(&read, mode, built)?;
        let mut sweeps = std::mem::take(&mut read.sweeps);
        self.add_members(&read, &mut built, &mut sweeps, &needed)?;
        phases.mark("plan: sweep members");
        fill_sweep_sources(&mut built, &sweeps);
        let (stages, instances) = self.order(built, &mut sweeps)?;
        phases.mark("plan: assemble");
        Ok(Plan {
            file: self.file.to_string(),
            text: self.text.to_string(),
            seed: read.seed,
            overrides: self.overrides.to_vec(),
            stages,
            instances,
            sweeps,
            remotes: read.remotes,
            base: self.base.to_path_buf(),
            allow_paths: read.allow_paths,
            options: self.options,
            hooks: Arc::clone(&self.hooks),
        })
    }

    /// The sections checked on their own, the sweeps (declared before any override), the
    /// overrides and the pipeline seed.
    fn read(&self, mut raw: RawPipeline) -> Result<Read, PipelineError> {
        let file = self.file;
        let pristine = (!raw.experiments.0.is_empty()).then(|| raw.clone());
        let remotes = Remotes::from_section(&raw.remotes, file)?;
        let allow_paths = allow_paths(&raw, file, self.base)?;
        let sweeps = sweep::declared(&raw, file, self.options)?;
        let added = apply_overrides(&mut raw, self.overrides, file)?;
        let seed = read_seed(&raw, file)?;
        let values = sweep::reference_values(&sweeps);
        Ok(Read {
            raw,
            pristine,
            remotes,
            allow_paths,
            sweeps,
            added,
            seed,
            values,
        })
    }

    fn resolver<'a>(
        &'a self,
        raw: &'a RawPipeline,
        added: &'a [(String, String)],
        seed: u64,
        values: &'a SweepValues,
    ) -> Resolver<'r, 'a> {
        Resolver {
            raw,
            file: self.file,
            text: self.text,
            base: self.base,
            registry: self.registry,
            added,
            seed,
            values,
            options: self.options,
            unpublished: &self.unpublished,
            present: &self.present,
            hooks: &self.hooks,
        }
    }

    /// The stages of `mode` (all, the targets' closure, or none but a sweep's members) and
    /// the stages of each sweep whose members the plan needs.
    fn narrow(
        &self,
        read: &Read,
        mode: &PlanScope,
        mut built: Built<'r>,
    ) -> Result<(Built<'r>, Needed), PipelineError> {
        let sweeps = &read.sweeps;
        match mode {
            PlanScope::All => {}
            PlanScope::Targets(targets) => {
                // Only the targets' closure: resolve again with those stages kept (the full
                // resolution has checked the whole file).
                let names: Vec<&str> = read.raw.stages.keys().collect();
                if let Some(t) = targets.iter().find(|t| !names.contains(&t.as_str())) {
                    let hint = did_you_mean(t, names.iter().copied());
                    return Err(PipelineError::new(
                        self.file,
                        None,
                        format!("no stage `{t}`{hint}"),
                    ));
                }
                let resolver = self.resolver(&read.raw, &read.added, read.seed, &read.values);
                built = Built::from(resolver.resolve(Some(targets))?);
            }
            PlanScope::Sweep(name) => {
                let si = sweeps
                    .iter()
                    .position(|s| s.name == *name)
                    .ok_or_else(|| self.no_sweep(name, sweeps))?;
                let targets = sweeps[si].targets(read.raw.stages.keys());
                let none = Built {
                    builds: Vec::new(),
                    refs: Vec::new(),
                };
                return Ok((none, vec![(si, targets.into_iter().collect())]));
            }
        }
        let mut needed: Needed = Vec::new();
        for r in &built.refs {
            let si = sweeps
                .iter()
                .position(|s| s.name == r.sweep)
                .ok_or_else(|| {
                    PipelineError::new(self.file, Some(r.pos), format!("no sweep `{}`", r.sweep))
                })?;
            match needed.iter_mut().find(|(i, _)| *i == si) {
                Some((_, set)) => {
                    set.insert(r.stage.clone());
                }
                None => needed.push((si, [r.stage.clone()].into())),
            }
        }
        Ok((built, needed))
    }

    fn no_sweep(&self, name: &str, sweeps: &[Sweep]) -> PipelineError {
        let hint = did_you_mean(name, sweeps.iter().map(|s| s.name.as_str()));
        let valid: Vec<_> = sweeps.iter().map(|s| format!("`{}`", s.name)).collect();
        PipelineError::new(
            self.file,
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
    }

    /// Resolves the members of every needed sweep and merges their stages into `built`: a
    /// member stage that computes what a stage already there computes is that stage.
    fn add_members(
        &self,
        read: &Read,
        built: &mut Built<'r>,
        sweeps: &mut [Sweep],
        needed: &Needed,
    ) -> Result<(), PipelineError> {
        if needed.is_empty() {
            // No member to merge: the signatures would only be compared with each other.
            return Ok(());
        }
        let mut sigs = Signatures::default();
        for i in 0..built.builds.len() {
            if !built.refs.iter().any(|r| r.build == i) {
                sigs.insert_existing(&built.builds, i);
            }
        }
        for (si, stages) in needed {
            let keep: Vec<String> = stages.iter().cloned().collect();
            let maps = self.merge_members(read, &sweeps[*si], &keep, &mut sigs, built)?;
            for (m, map) in sweeps[*si].members.iter_mut().zip(maps) {
                m.stages = map;
            }
        }
        Ok(())
    }

    /// The members of `sweep`, each resolved for `keep` on its own (the members are
    /// independent, so this runs on all cores) and merged into the plan sequentially, in
    /// member order, so that the plan and the first error reported are those of a
    /// sequential build. Returns each member's stages (name in the file → plan index).
    fn merge_members(
        &self,
        read: &Read,
        sweep: &Sweep,
        keep: &[String],
        sigs: &mut Signatures,
        built: &mut Built<'r>,
    ) -> Result<Vec<std::collections::BTreeMap<String, usize>>, PipelineError> {
        let in_member = |m: &Member, e: PipelineError| {
            PipelineError::new(
                self.file,
                e.pos.or(Some(sweep.pos)),
                format!("experiment `{}`: {}", sweep.experiment_name(m), e.message),
            )
        };
        let resolve_member = |m: &Member| self.member(read, m, keep).map_err(|e| in_member(m, e));
        let threads = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(sweep.members.len() / 8);
        let resolved = crate::base::par::ordered_map(&sweep.members, threads, resolve_member);
        let mut maps = Vec::with_capacity(sweep.members.len());
        for (m, resolved) in sweep.members.iter().zip(resolved) {
            // A resolution lost to a panic (a bug) is reported, not propagated.
            let (member_builds, member_refs) = resolved.unwrap_or_else(|| {
                Err(in_member(
                    m,
                    PipelineError::new(self.file, None, "internal error while resolving this member (a bug in pipeline, not in the file: please report it with this pipeline file)"),
                ))
            })?;
            if let Some(r) = member_refs.first() {
                return Err(PipelineError::new(
                    self.file,
                    Some(r.pos),
                    format!(
                        "sweep `{}` needs stage `{}`, which reads sweep `{}`: sweeps cannot nest",
                        sweep.name, member_builds[r.build].name, r.sweep
                    ),
                ));
            }
            let prefix = format!("{}/", sweep.experiment_name(m));
            let group = format!("experiments.{}", sweep.name);
            maps.push(sigs.merge(&mut built.builds, member_builds, &prefix, &group));
        }
        Ok(maps)
    }

    /// One member's stages: the file as written with the member's overrides after the
    /// command's, resolved for `keep`.
    fn member(
        &self,
        read: &Read,
        m: &Member,
        keep: &[String],
    ) -> Result<(Vec<StageBuild<'r>>, Vec<SweepRef>), PipelineError> {
        let mut overrides = self.overrides.to_vec();
        overrides.extend(m.overrides.iter().cloned());
        let mut raw = match &read.pristine {
            Some(p) => p.clone(),
            None => parse_checked(self.text, self.file)?,
        };
        let added = apply_overrides(&mut raw, &overrides, self.file)?;
        let seed = read_seed(&raw, self.file)?;
        self.resolver(&raw, &added, seed, &read.values)
            .resolve(Some(keep))
    }

    /// The stages in a stable topological order (a cycle named), laid out with their
    /// instances; the sweep members' stage indices follow.
    fn order(
        &self,
        built: Built<'r>,
        sweeps: &mut [Sweep],
    ) -> Result<(Vec<PlanStage<'r>>, Vec<Instance>), PipelineError> {
        let builds = built.builds;
        let names: Vec<&str> = builds.iter().map(|b| b.name.as_str()).collect();
        let deps: Vec<Vec<usize>> = builds.iter().map(|b| b.deps.clone()).collect();
        let order = topo_order(&deps, &names).map_err(|cycle| {
            let pos = builds
                .iter()
                .find(|b| b.name == cycle[0])
                .map(|b| b.pos)
                .unwrap_or_default();
            PipelineError::new(
                self.file,
                Some(pos),
                format!("cycle: {}", cycle.join(" -> ")),
            )
        })?;
        let (stages, instances) = assemble(builds, &order);
        // Member stage indices now refer to the assembled order.
        let mut new_index = vec![0; order.len()];
        for (ni, &oi) in order.iter().enumerate() {
            new_index[oi] = ni;
        }
        for s in sweeps {
            for m in &mut s.members {
                for v in m.stages.values_mut() {
                    *v = new_index[*v];
                }
            }
        }
        Ok((stages, instances))
    }
}

impl<'r> From<(Vec<StageBuild<'r>>, Vec<SweepRef>)> for Built<'r> {
    fn from((builds, refs): (Vec<StageBuild<'r>>, Vec<SweepRef>)) -> Self {
        Built { builds, refs }
    }
}

/// Fills each sweep source with the referenced stage of every member, in grid order.
fn fill_sweep_sources(built: &mut Built, sweeps: &[Sweep]) {
    for r in &built.refs {
        let Some(sweep) = sweeps.iter().find(|s| s.name == r.sweep) else {
            continue; // cannot happen: every placeholder's sweep was found when narrowing
        };
        let sources: Vec<Source> = sweep
            .members
            .iter()
            .map(|m| Source::Stage {
                stage: m.stages[&r.stage],
                output: r.output.clone(),
            })
            .collect();
        let deps: Vec<usize> = sweep.members.iter().map(|m| m.stages[&r.stage]).collect();
        let b = &mut built.builds[r.build];
        let list = &mut b.instances[r.instance].inputs[r.input].sources;
        list.splice(r.source..=r.source, sources);
        for d in deps {
            if !b.deps.contains(&d) {
                b.deps.push(d);
            }
        }
    }
    debug_assert!(built.builds.iter().all(|b| {
        b.instances.iter().all(|i| {
            i.inputs.iter().all(|inp| {
                inp.sources
                    .iter()
                    .all(|s| !matches!(s, Source::Stage { stage, .. } if *stage == UNRESOLVED))
            })
        })
    }));
}

fn parse_checked(text: &str, file: &str) -> Result<RawPipeline, PipelineError> {
    let raw: RawPipeline = parse_yaml(text, file)?;
    if raw.version.value != 1 {
        return Err(PipelineError::new(
            file,
            Some(Pos::of(&raw.version)),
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
            Some(Pos::of(&raw.seed)),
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
