//! Run events: one stream that feeds the progress display, `--json` output and the
//! persisted run record alike.

use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The instance is part of this run (emitted for every instance before anything starts).
    Planned,
    /// Its result came from the run cache (no execution).
    Cached,
    Started,
    Finished,
    Failed,
    /// Not run because something it needs failed.
    Skipped,
}

impl EventKind {
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Planned => "planned",
            EventKind::Cached => "cached",
            EventKind::Started => "started",
            EventKind::Finished => "finished",
            EventKind::Failed => "failed",
            EventKind::Skipped => "skipped",
        }
    }

    pub const ALL: [EventKind; 6] = [
        EventKind::Planned,
        EventKind::Cached,
        EventKind::Started,
        EventKind::Finished,
        EventKind::Failed,
        EventKind::Skipped,
    ];

    /// The kind [`EventKind::as_str`] names.
    pub fn parse(name: &str) -> Option<EventKind> {
        EventKind::ALL.into_iter().find(|k| k.as_str() == name)
    }
}

/// One event of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunEvent {
    /// Sequence number within the run, from 0 (a logical clock: no wall time).
    pub seq: u64,
    pub stage: String,
    /// Instance label ("fig9_trial[error_rate=0.1,trial=7]", or the stage name).
    pub instance: String,
    pub kind: EventKind,
    /// Wall-clock duration of the execution (Finished and Failed only). Never in artifacts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub metrics: BTreeMap<String, f64>,
}

/// Receives the events of a run, in order, on the thread that coordinates the run.
pub trait EventSink: Send {
    fn event(&mut self, e: &RunEvent);
    /// Several events at once (a replayed no-op run's, all known before the first is
    /// emitted); a sink that writes may write them together. By default, one by one.
    fn events(&mut self, es: &[RunEvent]) {
        for e in es {
            self.event(e);
        }
    }
}

/// Discards events (`--quiet`).
pub struct NullSink;
impl EventSink for NullSink {
    fn event(&mut self, _: &RunEvent) {}
}

/// Collects events in memory.
#[derive(Default)]
pub struct CollectSink(pub Vec<RunEvent>);
impl EventSink for CollectSink {
    fn event(&mut self, e: &RunEvent) {
        self.0.push(e.clone());
    }
}

/// Forwards to two sinks.
pub struct Tee<'a, 'b>(pub &'a mut dyn EventSink, pub &'b mut dyn EventSink);
impl EventSink for Tee<'_, '_> {
    fn event(&mut self, e: &RunEvent) {
        self.0.event(e);
        self.1.event(e);
    }
    fn events(&mut self, es: &[RunEvent]) {
        self.0.events(es);
        self.1.events(es);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_parses_from_its_name() {
        for k in EventKind::ALL {
            assert_eq!(EventKind::parse(k.as_str()), Some(k));
            assert_eq!(
                serde_json::to_string(&k).unwrap(),
                format!("\"{}\"", k.as_str())
            );
        }
        assert_eq!(EventKind::parse("done"), None);
    }
}
