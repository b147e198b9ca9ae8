//! `--events FILE` of `run` and `exp run`: the live event stream of the run (see
//! [`engine::record::event_log`]), teed beside the progress display. Every run also writes
//! it under `artifacts/events/`, where `pipeline ui` follows it.

use crate::Global;
use crate::error::CliError;
use engine::base::events::{EventSink, Tee};
use engine::record::event_log::EventLog;
use engine::store::workspace::Workspace;

#[derive(clap::Args, Clone, Debug, Default)]
pub struct EventsArgs {
    /// Also append the run's events (planned, started, cached, finished, failed, skipped,
    /// then its end) to FILE as JSON lines while it runs, as every run does to
    /// artifacts/events/ (FILE is created or truncated).
    #[arg(long, value_name = "FILE")]
    pub events: Option<std::path::PathBuf>,
}

impl EventsArgs {
    /// Opens the run's logs (`command` as the log names it, `ws`'s experiment).
    pub fn open(&self, ws: &Workspace, command: &str) -> Result<EventLog, CliError> {
        EventLog::open(
            &ws.store_dir,
            self.events.as_deref(),
            command,
            ws.experiment.as_deref(),
        )
        .map_err(CliError::Usage)
    }
}

/// Runs `body` with the progress sink and the event log teed; writes the log's end line
/// with what `ended` says of the result (ok, interrupted), noting a write that failed.
pub fn with_log<T, E>(
    g: &Global,
    log: EventLog,
    progress: &mut dyn EventSink,
    body: impl FnOnce(&mut dyn EventSink) -> Result<T, E>,
    ended: impl Fn(&T) -> (bool, bool),
) -> Result<T, E> {
    let mut log = log;
    let result = body(&mut Tee(progress, &mut log));
    let (ok, interrupted) = result.as_ref().map(&ended).unwrap_or((false, false));
    if let Some(e) = log.finish(ok, interrupted) {
        super::note_sink(g)(&format!("the run's event log was not fully written: {e}"));
    }
    result
}
