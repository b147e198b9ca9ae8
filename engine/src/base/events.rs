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
    /// Whether this sink takes a replayed run's events from their log lines alone
    /// ([`Replay::log_tails`], see [`EventSink::replay`]). When every sink does, a replay
    /// need not decode the events from its record.
    fn replays_from_log(&self) -> bool {
        false
    }
    /// The events of a run replayed from its no-op record. By default they are taken as
    /// [`EventSink::events`]; a sink that says [`EventSink::replays_from_log`] reads only
    /// the log tails (the events are then left empty unless another sink needs them).
    fn replay(&mut self, r: &Replay) {
        self.events(r.events);
    }
}

/// The events of a run replayed from its no-op record, in the two forms the record keeps.
pub struct Replay<'a> {
    /// How many events the run had.
    pub count: usize,
    /// The events; empty when every sink [`EventSink::replays_from_log`].
    pub events: &'a [RunEvent],
    /// Each event's line of the event log after its run fields, one a line (written by
    /// `record::event_log::log_tails`).
    pub log_tails: &'a [u8],
}

/// Discards events (`--quiet`).
pub struct NullSink;
impl EventSink for NullSink {
    fn event(&mut self, _: &RunEvent) {}
    fn replays_from_log(&self) -> bool {
        true
    }
    fn replay(&mut self, _: &Replay) {}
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
    fn replays_from_log(&self) -> bool {
        self.0.replays_from_log() && self.1.replays_from_log()
    }
    fn replay(&mut self, r: &Replay) {
        self.0.replay(r);
        self.1.replay(r);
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
