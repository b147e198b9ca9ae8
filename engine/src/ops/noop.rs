//! The no-op fast path of `run` and `status`, decided here and nowhere else: which requests
//! may be answered from a no-op record ([`run_request`], [`status_request`]), and the
//! replay itself when the record of the last identical request still holds (see
//! `record::noop`). [`crate::ops::run::run_pipeline`] and
//! [`crate::ops::status::status_pipeline`] use it, so a library user gets the same shortcut
//! as the CLI.

use crate::base::events::EventSink;
use crate::exec::executor::ExecutorChoice;
use crate::kind::registry::Registry;
use crate::ops::run::{RunReport, RunRequest};
use crate::ops::status::{StatusReport, StatusRequest};
use crate::record::noop::{Command, Replayed, Request, replay_run};
use crate::remote::config::RemoteRequest;
use crate::store::error::EngineError;
use crate::store::workspace::Workspace;

/// The no-op request of a run, when its record may stand for it: the baseline as written
/// (no overrides, an existing pipeline file), nothing forced, nothing pushed, no remote named
/// on the command line or in the environment, executed here, and no SLURM ledger left by a
/// killed coordinator (the ordinary path cancels its jobs). None: the run takes the
/// ordinary path and writes no record.
pub fn run_request(reg: &Registry, ws: &Workspace, req: &RunRequest) -> Option<Request> {
    let o = &req.options;
    let eligible = o.force.is_empty()
        && !o.push
        && req.remote.none_named()
        && matches!(o.executor, ExecutorChoice::Local)
        && baseline_as_written(ws, &req.overrides)
        && !ws.store_dir.join("slurm").join("jobs").exists();
    if !eligible {
        return None;
    }
    let no_remote = req.remote == RemoteRequest::Off;
    crate::record::noop::request(reg, ws, Command::Run, &o.targets, no_remote, req.plan)
}

/// The no-op request of a status, when its record may stand for it: the baseline as
/// written, nothing considered forced.
pub fn status_request(reg: &Registry, ws: &Workspace, req: &StatusRequest) -> Option<Request> {
    if !req.force.is_empty() || !baseline_as_written(ws, &req.overrides) {
        return None;
    }
    crate::record::noop::request(reg, ws, Command::Status, &req.targets, false, req.plan)
}

/// The baseline without overrides, whose pipeline file exists (else planning says what is
/// wrong).
fn baseline_as_written(ws: &Workspace, overrides: &[String]) -> bool {
    ws.experiment.is_none() && overrides.is_empty() && ws.pipeline_file.is_file()
}

/// Replays the recorded no-op run of the baseline of `ws` if every fact it rested on still
/// holds: emits its events, writes the run record and returns the report (with its
/// instances, events and metrics unless `summary_only`). None: there is no record for this
/// request, or something changed; the caller runs the ordinary way.
pub fn replay(
    ws: &Workspace,
    req: Request,
    jobs: usize,
    summary_only: bool,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Option<Result<RunReport, EngineError>> {
    Some(replay_run(ws, req, jobs, !summary_only, sink, notice)?.map(report))
}

/// The report of a replayed no-op run: everything cached, nothing written.
fn report(replayed: Replayed) -> RunReport {
    let Replayed {
        record,
        ok,
        cached,
        duration_ms,
        report_file,
    } = replayed;
    let (metrics, instances, events) = record
        .map(|r| (r.stage_metrics, r.instances, r.events))
        .unwrap_or_default();
    RunReport {
        ok,
        experiment: None,
        executed: 0,
        cached,
        failed: 0,
        skipped: 0,
        failures: Vec::new(),
        notes: Vec::new(),
        lock_changed: false,
        interrupted: false,
        published: Vec::new(),
        metrics,
        instances,
        events,
        duration_ms,
        remote: None,
        report_file,
    }
}

/// The recorded up-to-date status of the baseline of `ws`, if every fact it rested on
/// still holds. None: there is none for this request, or something changed.
pub fn replay_status(ws: &Workspace, req: Request) -> Option<StatusReport> {
    crate::record::noop::replay_status(ws, req)
}
