//! The run record's events and labels as the archive holds them: events in a canonical order
//! (nothing that depends on thread scheduling reaches the archive), labels split into stage
//! and matrix point.

use crate::error::{RunArchiveError, failed};
use archive::{EventKind, RunEvent};
use engine::record::run_record::RecordEvent;
use std::collections::BTreeMap;

/// The matrix point of an instance label: `fig9_trial[error_rate=0.1,trial=7]` of stage
/// `fig9_trial` gives `Some("error_rate=0.1,trial=7")`, a plain stage's label `None`.
pub fn split_label(stage: &str, label: &str) -> Option<String> {
    label
        .strip_prefix(stage)
        .and_then(|rest| rest.strip_prefix('['))
        .and_then(|rest| rest.strip_suffix(']'))
        .map(str::to_string)
}

fn event_kind(e: &RecordEvent) -> Result<EventKind, RunArchiveError> {
    Ok(match e.kind.as_str() {
        "planned" => EventKind::Planned,
        "cached" => EventKind::Cached,
        "started" => EventKind::Started,
        "finished" => EventKind::Finished,
        "failed" => EventKind::Failed,
        "skipped" => EventKind::Skipped,
        other => {
            return Err(failed(format!(
                "the run record has an event of unknown kind `{other}` (instance {})",
                e.instance
            )));
        }
    })
}

/// The run's events in canonical order: every `planned` event first, then each instance's
/// other events, instances in plan order (`order`: label → position), each instance's
/// events in the order they happened. Sequence numbers are renumbered from 0. Durations are
/// rounded to whole milliseconds; a `cached` event gets the duration of the execution that
/// computed the result, from `computed` (label → ms), when known.
pub fn canonical_events(
    events: &[RecordEvent],
    order: &BTreeMap<&str, usize>,
    computed: &BTreeMap<String, f64>,
) -> Result<Vec<RunEvent>, RunArchiveError> {
    let mut keyed = Vec::with_capacity(events.len());
    for e in events {
        let kind = event_kind(e)?;
        let phase = u8::from(kind != EventKind::Planned);
        let pos = order
            .get(e.instance.as_str())
            .copied()
            .unwrap_or(usize::MAX);
        keyed.push(((phase, pos, e.seq), e, kind));
    }
    keyed.sort_by_key(|(k, _, _)| *k);
    Ok(keyed
        .into_iter()
        .enumerate()
        .map(|(i, (_, e, kind))| RunEvent {
            seq: i as u64,
            stage: e.stage.clone(),
            instance: split_label(&e.stage, &e.instance),
            kind,
            duration_ms: match kind {
                EventKind::Cached => computed.get(&e.instance).copied(),
                _ => e.duration_ms,
            }
            .map(|d| d.max(0.0).round() as u64),
            message: e.message.clone(),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_split_into_their_matrix_point() {
        assert_eq!(
            split_label("fig9_trial", "fig9_trial[error_rate=0.1,trial=7]").as_deref(),
            Some("error_rate=0.1,trial=7")
        );
        assert_eq!(split_label("learn", "learn"), None);
    }
}
