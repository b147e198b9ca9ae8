//! What the pages show of a workspace: the plan and `status --why` of its stages, the rows of
//! every experiment and the diffs of two (each kept between requests while nothing it read
//! changed, [`crate::snapshot`]), and what the newest run's event log says (live while it
//! goes).

use crate::snapshot::{FileId, Kept, Snapshot, StampedCache, StampedMap, file_id, plan_inputs};
use engine::Registry;
use engine::ops::exp::diff::DiffReport;
use engine::ops::exp::rows::Rows;
use engine::plan::PlanOptions;
use engine::record::event_log::{LogLine, RunLiveness, list_logs, liveness, read_log};
use engine::store::workspace::Workspace;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// What every page is rendered from: the workspace (the baseline's view), the kinds, the
/// plan options of the command line, and what is kept between requests (the plan and status,
/// the experiments' rows per metric columns asked and their diffs per pair, while nothing
/// they read changed; the newest run's summary while its log did not grow).
pub struct Ctx<'r> {
    pub ws: Workspace,
    pub reg: &'r Registry,
    pub options: PlanOptions,
    snapshots: StampedCache<Snapshot<'r>>,
    rows: StampedMap<Vec<String>, Rows>,
    diffs: StampedMap<(String, String), DiffReport>,
    newest_run: Mutex<Option<ReadLog>>,
}

/// A run event log as last read: its path, its stat identity then, and its summary.
type ReadLog = (PathBuf, Option<FileId>, Arc<RunSummary>);

/// Why a page could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum UiError {
    #[error(transparent)]
    Engine(#[from] engine::EngineError),
    #[error(transparent)]
    Pipeline(#[from] engine::file::PipelineError),
    #[error("{0}")]
    Io(String),
}

impl<'r> Ctx<'r> {
    pub fn new(ws: Workspace, reg: &'r Registry, options: PlanOptions) -> Ctx<'r> {
        Ctx {
            ws,
            reg,
            options,
            snapshots: StampedCache::default(),
            rows: StampedMap::default(),
            diffs: StampedMap::default(),
            newest_run: Mutex::new(None),
        }
    }

    /// The baseline's plan and what a run would do with each stage, and why: planned again
    /// only when something they read changed (see [`crate::snapshot`]).
    pub fn snapshot(&self) -> Result<Arc<Kept<Snapshot<'r>>>, UiError> {
        let own = [
            self.ws.pipeline_file.clone(),
            self.ws.lock_file.clone(),
            self.ws.record_file.clone(),
        ];
        self.snapshots.get(&own, self.newest_run_state(), || {
            let plan = engine::plan::load(&self.ws.pipeline_file, self.reg, &[], self.options)?;
            let status = engine::ops::status::status(&self.ws, &plan, &[], &[])?;
            let snapshot = Snapshot { plan, status };
            let inputs = snapshot.inputs();
            Ok((snapshot, inputs))
        })
    }

    /// The rows of the experiments with the metric columns `asked` (made by `make`): made
    /// again only when something the experiments' commands read changed (see
    /// [`Self::experiment_files`]).
    pub fn experiment_rows(
        &self,
        asked: &[String],
        make: impl FnOnce() -> Result<Rows, UiError>,
    ) -> Result<Arc<Kept<Rows>>, UiError> {
        let own = self.experiment_files();
        self.rows
            .get(asked.to_vec(), &own, self.newest_run_state(), || {
                let rows = make()?;
                Ok((rows, self.baseline_inputs()))
            })
    }

    /// `exp diff A B`, kept as [`Self::experiment_rows`] is.
    pub fn experiment_diff(&self, a: &str, b: &str) -> Result<Arc<Kept<DiffReport>>, UiError> {
        let own = self.experiment_files();
        let key = (a.to_string(), b.to_string());
        self.diffs.get(key, &own, self.newest_run_state(), || {
            let d = engine::ops::exp::diff::diff(&self.ws, self.reg, a, b, false, self.options)
                .map_err(engine::EngineError::from)?;
            Ok((d, self.baseline_inputs()))
        })
    }

    /// What the experiments' rows and diffs read besides the plan's file inputs: the
    /// pipeline file, the baseline's lock and published results, the experiments' directory
    /// (walked: each one's record, lock, metrics and results, a new one's entry) and the
    /// run records (`last-run/`, the baseline's and every experiment's). The store's objects
    /// are not watched: what a digest names never changes, and a run that adds objects
    /// rewrites a lock.
    fn experiment_files(&self) -> Vec<PathBuf> {
        vec![
            self.ws.pipeline_file.clone(),
            self.ws.lock_file.clone(),
            self.ws.results_dir.clone(),
            self.ws.experiments_dir(),
            self.ws.store_dir.join("last-run"),
        ]
    }

    /// The file inputs of the baseline's plan (none when it cannot be planned: then the
    /// pipeline file is what will change). An experiment's overrides that name other files
    /// are not followed.
    fn baseline_inputs(&self) -> Vec<PathBuf> {
        engine::plan::load(&self.ws.pipeline_file, self.reg, &[], self.options)
            .map(|plan| plan_inputs(&plan))
            .unwrap_or_default()
    }

    /// The newest run's log and whether it still goes (part of every stamp).
    fn newest_run_state(&self) -> Option<(PathBuf, bool)> {
        self.latest_run_with_log()
            .map(|(log, run)| (log, run.liveness == RunLiveness::Running))
    }

    /// The folder of the run event logs.
    pub fn events_dir(&self) -> PathBuf {
        self.ws
            .store_dir
            .join(engine::record::event_log::EVENTS_DIR)
    }

    /// The newest run's log, summarised.
    pub fn latest_run(&self) -> Option<Arc<RunSummary>> {
        self.latest_run_with_log().map(|(_, run)| run)
    }

    /// The newest run's log and its summary, read again only when the log changed.
    fn latest_run_with_log(&self) -> Option<(PathBuf, Arc<RunSummary>)> {
        let path = list_logs(&self.events_dir()).pop()?;
        let id = file_id(&path);
        let mut kept = self.newest_run.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((p, i, run)) = kept.as_ref()
            && *p == path
            && *i == id
            && run.liveness != RunLiveness::Running
        {
            return Some((path, Arc::clone(run)));
        }
        // A log that goes on is read again each time (its run's process may have died).
        let run = Arc::new(RunSummary::of(&read_log(&path)));
        *kept = Some((path.clone(), id, Arc::clone(&run)));
        Some((path, run))
    }
}

/// One stage in one run, counted from its events.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StageCounts {
    pub planned: usize,
    pub started: usize,
    pub finished: usize,
    pub cached: usize,
    pub failed: usize,
    pub skipped: usize,
}

impl StageCounts {
    fn done(&self) -> usize {
        self.finished + self.cached + self.failed + self.skipped
    }

    /// The stage's state in that run: failed, running, ran, cached, queued, or stopped
    /// (the run ended or died before it finished).
    pub fn state(&self, run: RunLiveness) -> &'static str {
        let live = run == RunLiveness::Running;
        if self.failed > 0 {
            "failed"
        } else if self.done() >= self.planned && self.finished > 0 {
            "ran"
        } else if self.done() >= self.planned {
            "cached"
        } else if live && self.started > self.finished + self.failed {
            "running"
        } else if live {
            "queued"
        } else {
            "stopped"
        }
    }
}

/// The newest run, from its event log.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub run: String,
    pub command: String,
    pub experiment: Option<String>,
    pub liveness: RunLiveness,
    pub stages: BTreeMap<String, StageCounts>,
}

impl RunSummary {
    /// Counts `lines` per stage.
    pub fn of(lines: &[LogLine]) -> RunSummary {
        let mut stages: BTreeMap<String, StageCounts> = BTreeMap::new();
        for l in lines {
            let Some(stage) = &l.stage else { continue };
            let c = stages.entry(stage.clone()).or_default();
            match l.kind.as_str() {
                "planned" => c.planned += 1,
                "started" => c.started += 1,
                "finished" => c.finished += 1,
                "cached" => c.cached += 1,
                "failed" => c.failed += 1,
                "skipped" => c.skipped += 1,
                _ => {}
            }
        }
        let first = lines.first();
        RunSummary {
            run: first.map(|l| l.run.clone()).unwrap_or_default(),
            command: first.and_then(|l| l.command.clone()).unwrap_or_default(),
            experiment: first.and_then(|l| l.experiment.clone()),
            liveness: liveness(lines),
            stages,
        }
    }

    /// Instances done and planned in the whole run.
    pub fn progress(&self) -> (usize, usize) {
        self.stages
            .values()
            .fold((0, 0), |(d, p), c| (d + c.done(), p + c.planned))
    }
}

/// A liveness in words.
pub fn liveness_text(l: RunLiveness) -> &'static str {
    match l {
        RunLiveness::Running => "running",
        RunLiveness::Succeeded => "finished",
        RunLiveness::Failed => "finished with failures",
        RunLiveness::Interrupted => "stopped (interrupted)",
        RunLiveness::Crashed => "stopped (its process is gone)",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stage_runs_then_is_done() {
        let mut c = StageCounts {
            planned: 2,
            started: 1,
            ..Default::default()
        };
        assert_eq!(c.state(RunLiveness::Running), "running");
        assert_eq!(c.state(RunLiveness::Crashed), "stopped");
        c.finished = 1;
        c.cached = 1;
        assert_eq!(c.state(RunLiveness::Succeeded), "ran");
        c.failed = 1;
        assert_eq!(c.state(RunLiveness::Failed), "failed");
    }
}
