//! The no-op fast path of `run` and `status`: when the record of the last identical no-op
//! request still holds (see `record::noop`), replay it instead of planning. A library user
//! gets the same shortcut as the CLI.

use crate::base::events::EventSink;
use crate::exec::Status;
use crate::ops::run::RunReport;
use crate::ops::status::StatusReport;
use crate::record::noop::{Replayed, Request, replay_run};
use crate::store::error::EngineError;
use crate::store::workspace::Workspace;

/// Replays the recorded no-op run of the baseline of `ws` if every fact it rested on still
/// holds: emits its events, writes the run record and returns the report. None: there is no
/// record for this request, or something changed; the caller runs the ordinary way.
pub fn replay(
    ws: &Workspace,
    req: Request,
    jobs: usize,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Option<Result<RunReport, EngineError>> {
    Some(replay_run(ws, req, jobs, sink, notice)?.map(report))
}

/// The report of a replayed no-op run: everything cached, nothing written.
fn report(replayed: Replayed) -> RunReport {
    let Replayed {
        record,
        report_file,
    } = replayed;
    let cached = record
        .instances
        .iter()
        .filter(|i| i.status == Status::Cached.as_str())
        .count();
    RunReport {
        ok: true,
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
        metrics: record.stage_metrics,
        instances: record.instances,
        events: record.events,
        duration_ms: record.duration_ms,
        remote: None,
        report_file,
    }
}

/// The recorded up-to-date status of the baseline of `ws`, if every fact it rested on
/// still holds. None: there is none for this request, or something changed.
pub fn replay_status(ws: &Workspace, req: Request) -> Option<StatusReport> {
    crate::record::noop::replay_status(ws, req)
}
