//! What the pages show of a workspace: the plan and `status --why` of its stages, and what
//! the newest run's event log says (live while it goes).

use engine::Registry;
use engine::ops::status::StatusReport;
use engine::plan::{Plan, PlanOptions};
use engine::record::event_log::{LogLine, RunLiveness, list_logs, liveness, read_log};
use engine::store::workspace::Workspace;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// What every page is rendered from: the workspace (the baseline's view), the kinds, and
/// the plan options of the command line.
pub struct Ctx<'r> {
    pub ws: Workspace,
    pub reg: &'r Registry,
    pub options: PlanOptions,
}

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
    /// The baseline's plan.
    pub fn plan(&self) -> Result<Plan<'r>, UiError> {
        Ok(engine::plan::load(
            &self.ws.pipeline_file,
            self.reg,
            &[],
            self.options,
        )?)
    }

    /// The plan and what a run would do with each stage, and why.
    pub fn status(&self) -> Result<(Plan<'r>, StatusReport), UiError> {
        let plan = self.plan()?;
        let report = engine::ops::status::status(&self.ws, &plan, &[], &[])?;
        Ok((plan, report))
    }

    /// The folder of the run event logs.
    pub fn events_dir(&self) -> PathBuf {
        self.ws
            .store_dir
            .join(engine::record::event_log::EVENTS_DIR)
    }

    /// The newest run's log, summarised.
    pub fn latest_run(&self) -> Option<RunSummary> {
        let path = list_logs(&self.events_dir()).pop()?;
        Some(RunSummary::of(&read_log(&path)))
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
