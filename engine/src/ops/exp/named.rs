//! What a name given to `exp diff` is, loaded for comparison: the baseline, an experiment
//! run (its own record under `experiments/`), or a member of a declared sweep that only the
//! baseline's run computed (the rows `exp show` marks `in baseline`): its overrides are its
//! grid point, its lock blocks and metrics are read through the baseline's lock, under the
//! names the member's stages have in the pipeline file (as `exp run SWEEP` records a
//! member). The operation, not the name's shape, decides what a name is; a name it is not
//! is a typed [`ExpError`].

use crate::kind::registry::Registry;
use crate::plan::sweep::{Member, Sweep};
use crate::plan::{Plan, PlanOptions};
use crate::record::metrics::StageMetrics;
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::Lock;
use crate::store::workspace::Workspace;

/// Why a name cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum ExpError {
    /// Neither the baseline, an experiment run, nor a member of a declared sweep.
    #[error(
        "no experiment `{name}`{hint}: not the baseline, an experiment in {dir} or a member of a sweep the pipeline file declares; `pipeline exp show` lists them"
    )]
    Unknown {
        name: String,
        /// The experiments' directory, for the message.
        dir: String,
        /// ` (did you mean `X`?)` or empty.
        hint: String,
    },
    /// A member of a declared sweep that neither the baseline's run nor `exp run` computed.
    #[error("sweep member `{name}` is not computed yet: {}", how_to_compute(.sweep, *.read_by_baseline))]
    NotComputed {
        name: String,
        sweep: String,
        /// A stage of the pipeline reads the sweep, so the baseline's run computes its
        /// members.
        read_by_baseline: bool,
    },
    /// Reading what the name names failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
}

impl From<ExpError> for EngineError {
    /// A name the workspace does not have (or has not computed) is a usage error (exit 2;
    /// the browser view answers 404 with the reason).
    fn from(e: ExpError) -> EngineError {
        match e {
            ExpError::Engine(e) => e,
            other => EngineError::Usage(other.to_string()),
        }
    }
}

impl From<crate::file::PipelineError> for ExpError {
    fn from(e: crate::file::PipelineError) -> ExpError {
        ExpError::Engine(e.into())
    }
}

/// The command that computes a member of `sweep`.
fn how_to_compute(sweep: &str, read_by_baseline: bool) -> String {
    if read_by_baseline {
        format!(
            "a stage of the pipeline reads sweep `{sweep}`, so `pipeline run` computes it; \
             `pipeline exp run {sweep}` runs every member as an experiment of its own"
        )
    } else {
        format!(
            "no stage of the pipeline reads sweep `{sweep}`, so `pipeline run` does not compute \
             its members; `pipeline exp run {sweep}` does"
        )
    }
}

/// One side of a comparison: what it overrides, its lock, its stages' metrics and the
/// stages it was run for (empty: all).
pub struct Side {
    pub name: String,
    pub overrides: Vec<String>,
    pub lock: Lock,
    pub metrics: StageMetrics,
    pub targets: Vec<String>,
}

/// Loads the sides of a comparison, planning the baseline at most once (only when a name is
/// neither the baseline nor an experiment run).
pub struct Sides<'a, 'r> {
    ws: &'a Workspace,
    reg: &'r Registry,
    options: PlanOptions,
    store: Store,
    baseline_plan: Option<Plan<'r>>,
}

impl<'a, 'r> Sides<'a, 'r> {
    pub fn new(ws: &'a Workspace, reg: &'r Registry, options: PlanOptions) -> Self {
        Sides {
            ws,
            reg,
            options,
            store: Store::open(&ws.store_dir),
            baseline_plan: None,
        }
    }

    /// The side `name` names: `baseline`, an experiment run (a recorded sweep member is
    /// one), or a sweep member the baseline's run computed.
    pub fn side(&mut self, name: &str) -> Result<Side, ExpError> {
        if name == "baseline" {
            return Ok(self.baseline()?);
        }
        let dir = self.ws.experiment_dir(name);
        let recorded = dir
            .as_ref()
            .is_some_and(|d| d.join(crate::record::experiment::META_FILE).is_file());
        // An invalid name is explained by the record's reader.
        if recorded || dir.is_none() {
            return Ok(self.recorded(name)?);
        }
        let plan = self.take_plan()?;
        let side = match find_member(&plan.sweeps, name) {
            Some((sweep, member)) => member_side(self.ws, &self.store, &plan, sweep, member),
            None => Err(unknown(self.ws, &plan, name)?),
        };
        self.baseline_plan = Some(plan);
        side
    }

    /// The experiment names of the members of the declared sweep `name`, in the sweep's
    /// order; None when no sweep of the pipeline file has that name.
    pub fn sweep_members(&mut self, name: &str) -> Result<Option<Vec<String>>, EngineError> {
        let plan = self.take_plan()?;
        let members = plan.sweeps.iter().find(|s| s.name == name).map(|s| {
            s.members
                .iter()
                .map(|m| s.experiment_name(m))
                .collect::<Vec<_>>()
        });
        self.baseline_plan = Some(plan);
        Ok(members)
    }

    /// The baseline's plan (every stage, and the sweep members that stages reading sweeps
    /// need), planned once; the caller puts it back.
    fn take_plan(&mut self) -> Result<Plan<'r>, EngineError> {
        match self.baseline_plan.take() {
            Some(plan) => Ok(plan),
            None => Ok(crate::plan::load(
                &self.ws.pipeline_file,
                self.reg,
                &[],
                self.options,
            )?),
        }
    }

    /// The baseline: its lock and the metrics it records.
    fn baseline(&self) -> Result<Side, EngineError> {
        let ws = self.ws;
        let lock = crate::store::locks::read_lock(ws, &mut |_| {}).ok_or_else(|| {
            EngineError::Failed(format!(
                "no {}; run `pipeline run` first",
                ws.lock_file.display()
            ))
        })?;
        let (metrics, _) = crate::record::metrics::from_lock(&lock, &self.store, &ws.results_dir);
        Ok(Side {
            name: "baseline".into(),
            overrides: Vec::new(),
            lock,
            metrics,
            targets: Vec::new(),
        })
    }

    /// An experiment run: its record, lock and metrics under `experiments/NAME/`.
    fn recorded(&self, name: &str) -> Result<Side, EngineError> {
        let e = crate::record::experiment::read(self.ws, name)?;
        let ews = self
            .ws
            .for_experiment(name)
            .ok_or_else(|| EngineError::Usage(format!("`{name}` is not an experiment name")))?;
        let lock = crate::store::locks::read_lock(&ews, &mut |_| {}).ok_or_else(|| {
            EngineError::Failed(format!(
                "experiment `{name}` has no lock ({}); run it again",
                ews.lock_file.display()
            ))
        })?;
        Ok(Side {
            name: name.into(),
            overrides: e.meta.overrides,
            lock,
            metrics: e.metrics,
            targets: e.meta.targets,
        })
    }
}

/// The declared sweep and member whose experiment name is `name`.
fn find_member<'p>(sweeps: &'p [Sweep], name: &str) -> Option<(&'p Sweep, &'p Member)> {
    sweeps.iter().find_map(|s| {
        s.members
            .iter()
            .find(|m| s.experiment_name(m) == name)
            .map(|m| (s, m))
    })
}

/// A member without a record: each of its stages' block in the baseline's lock (its own,
/// `SWEEP/MEMBER/STAGE` in the sweep's group, or the baseline's stage it shares), renamed to
/// the stage's name in the file, with its metrics (read as `exp show` reads them, see
/// [`super::members`]); not computed when a block is missing.
fn member_side(
    ws: &Workspace,
    store: &Store,
    plan: &Plan,
    sweep: &Sweep,
    member: &Member,
) -> Result<Side, ExpError> {
    let located = super::members::blocks_of(plan, sweep, member);
    let not_computed = || ExpError::NotComputed {
        name: located.name.clone(),
        sweep: sweep.name.clone(),
        read_by_baseline: !located.blocks.is_empty(),
    };
    if located.blocks.is_empty() {
        return Err(not_computed());
    }
    let baseline = crate::store::locks::read_lock(ws, &mut |_| {}).ok_or_else(not_computed)?;
    let (expanded, _) = baseline.expand(store);
    let found =
        super::members::find_blocks(&located, |n| expanded.stage(n)).ok_or_else(not_computed)?;
    let metrics = super::members::metrics_of(ws, store, &found);
    let stages = found
        .iter()
        .map(|&(local, _, block)| (local.to_string(), block.clone()))
        .collect();
    let overrides = member.overrides.clone();
    Ok(Side {
        lock: Lock {
            file: baseline.file.clone(),
            seed: crate::ops::sweep::member_seed(baseline.seed, &overrides),
            overrides: overrides.clone(),
            stages,
        },
        name: located.name,
        overrides,
        metrics,
        targets: member.stages.keys().cloned().collect(),
    })
}

/// The error for a name that is nothing the workspace has, with the closest name that is.
fn unknown(ws: &Workspace, plan: &Plan, name: &str) -> Result<ExpError, EngineError> {
    let mut names: Vec<String> = crate::record::experiment::list(ws)?
        .into_iter()
        .map(|e| e.meta.name)
        .collect();
    names.push("baseline".into());
    for s in &plan.sweeps {
        names.extend(s.members.iter().map(|m| s.experiment_name(m)));
    }
    Ok(ExpError::Unknown {
        name: name.into(),
        dir: ws.experiments_dir().display().to_string(),
        hint: crate::base::names::did_you_mean(name, names.iter().map(String::as_str)),
    })
}
