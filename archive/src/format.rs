//! What our two file formats share on the reading side: the format marker that tells a run
//! archive from a demonstrations file from someone else's MCAP file, the demand for a complete
//! summary and nothing more, and decoding a JSON message with an error that names its record and offset.

use std::collections::BTreeMap;

use serde::de::DeserializeOwned;

use crate::error::{ArchiveError, RecordKind};
use crate::scan::{HEADER_OFFSET, MessageRec, MetadataRec, ScannedMcap};
use crate::writer::{MESSAGE_ENCODING, SCHEMA_ENCODING};

/// Name of the Metadata record that marks a file as one of ours.
pub const FORMAT_METADATA: &str = "pipeline.format";
/// `format` value of a run archive.
pub const RUN_ARCHIVE_FORMAT: &str = "pipeline-run-archive";
/// `format` value of a demonstrations file.
pub const DEMONSTRATIONS_FORMAT: &str = "pipeline-demonstrations";
/// The format version this crate writes. Version 2 put log times on a real time base
/// (the [`TIMELINE_METADATA`] record) and added Foxglove channels; version 1 files (log time
/// = step index or event sequence number) are still read.
pub const FORMAT_VERSION: &str = "2";
/// The versions this crate reads.
const READABLE_VERSIONS: [&str; 2] = ["1", "2"];
/// Name of the Metadata record with a version-2 file's time base: `start_ns` (the log time
/// of the first step or event) and, for recordings, `step_ns` (one step's duration).
pub const TIMELINE_METADATA: &str = "pipeline.timeline";

pub(crate) fn format_marker(format: &str) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("format".to_string(), format.to_string()),
        ("version".to_string(), FORMAT_VERSION.to_string()),
    ])
}

/// Checks that `scanned` is a file of `format` (`expected` is its human name) in a version
/// this crate reads; returns the version (1 or 2).
pub(crate) fn check_format(
    scanned: &ScannedMcap<'_>,
    format: &str,
    expected: &'static str,
) -> Result<u32, ArchiveError> {
    let markers: Vec<&MetadataRec> = scanned
        .metadata
        .iter()
        .filter(|m| m.name == FORMAT_METADATA)
        .collect();
    let Some(marker) = markers.first() else {
        return Err(ArchiveError::Foreign {
            expected,
            record: RecordKind::HEADER,
            offset: HEADER_OFFSET,
            reason: format!(
                "it is an MCAP file written by '{}' (profile '{}') without the '{FORMAT_METADATA}' \
                 Metadata record that every pipeline file carries",
                scanned.header.library, scanned.header.profile
            ),
        });
    };
    let foreign = |reason: String| ArchiveError::Foreign {
        expected,
        record: RecordKind::METADATA,
        offset: marker.offset,
        reason,
    };
    if markers.len() > 1 {
        return Err(foreign(format!(
            "it has {} '{FORMAT_METADATA}' Metadata records; a pipeline file has exactly one",
            markers.len()
        )));
    }
    let found = marker
        .metadata
        .get("format")
        .map(String::as_str)
        .unwrap_or("");
    if found != format {
        let hint = match found {
            RUN_ARCHIVE_FORMAT => {
                "; it is a run archive (read it with read_run_archive or `pipeline inspect`)"
            }
            DEMONSTRATIONS_FORMAT => {
                "; it is a demonstrations file (read it with read_demonstrations)"
            }
            _ => "",
        };
        return Err(foreign(format!(
            "its format is '{found}', expected '{format}'{hint}"
        )));
    }
    let version = marker
        .metadata
        .get("version")
        .map(String::as_str)
        .unwrap_or("");
    if !READABLE_VERSIONS.contains(&version) {
        return Err(foreign(format!(
            "format version '{version}' is not a version this reader understands ({})",
            READABLE_VERSIONS.join(", ")
        )));
    }
    Ok(if version == "1" { 1 } else { 2 })
}

/// A file's time base: (log time of the first step or event, nanoseconds per step). Version
/// 1 files have none: their log times are the step indexes (0, 1 per step).
pub(crate) fn timeline(
    s: &ScannedMcap<'_>,
    version: u32,
    keys: &[&str],
) -> Result<BTreeMap<String, u64>, ArchiveError> {
    if version == 1 {
        return Ok(BTreeMap::from([
            ("start_ns".to_string(), 0),
            ("step_ns".to_string(), 1),
        ]));
    }
    let m = single_metadata(s, TIMELINE_METADATA)?;
    let mut out = BTreeMap::new();
    for key in keys {
        let value = m
            .metadata
            .get(*key)
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| ArchiveError::Content {
                what: format!("metadata '{TIMELINE_METADATA}'"),
                record: RecordKind::METADATA,
                offset: m.offset,
                reason: format!("'{key}' is missing or not a whole number of nanoseconds"),
            })?;
        out.insert((*key).to_string(), value);
    }
    Ok(out)
}

/// What our writer always writes and nothing else: no records of opcodes reserved for later
/// MCAP versions (which the scanner skips in other files) and a full summary; a file of ours
/// without one was damaged or edited.
pub(crate) fn require_our_layout(s: &ScannedMcap<'_>) -> Result<(), ArchiveError> {
    if let Some(&(kind, offset)) = s.unknown_records.first() {
        return Err(ArchiveError::Corrupt {
            record: kind,
            offset,
            reason: "reserved opcode that no MCAP writer of this version emits (a damaged \
                     byte?); a pipeline file has none"
                .into(),
        });
    }
    let missing = |what: String| ArchiveError::Corrupt {
        record: RecordKind::FOOTER,
        offset: s.footer_offset,
        reason: format!("the summary section lacks {what} (a pipeline file always has it)"),
    };
    if s.summary.statistics.is_none() {
        return Err(missing("the Statistics record".into()));
    }
    if s.summary.chunk_indexes != s.chunks.len() {
        return Err(missing(format!(
            "ChunkIndex records: {} for {} chunks",
            s.summary.chunk_indexes,
            s.chunks.len()
        )));
    }
    if s.summary.attachment_indexes != s.attachments.len() {
        return Err(missing(format!(
            "AttachmentIndex records: {} for {} attachments",
            s.summary.attachment_indexes,
            s.attachments.len()
        )));
    }
    if s.summary.metadata_indexes != s.metadata.len() {
        return Err(missing(format!(
            "MetadataIndex records: {} for {} metadata records",
            s.summary.metadata_indexes,
            s.metadata.len()
        )));
    }
    if s.summary.summary_offsets == 0 {
        return Err(missing("SummaryOffset records".into()));
    }
    if s.summary.repeated_channels < s.channels.len()
        || s.summary.repeated_schemas < s.schemas.len()
    {
        return Err(missing("the repeated Schema and Channel records".into()));
    }
    Ok(())
}

/// Maps topic -> channel id for the expected topics (topic, schema name); rejects channels
/// that are not JSON-schema/JSON or not expected.
pub(crate) fn expect_channels(
    s: &ScannedMcap<'_>,
    expected: &[(&str, &str)],
    format_name: &str,
) -> Result<BTreeMap<u16, usize>, ArchiveError> {
    let mut by_id = BTreeMap::new();
    for ch in s.channels.values() {
        let content = |reason: String| ArchiveError::Content {
            what: format!("channel '{}'", ch.topic),
            record: RecordKind::CHANNEL,
            offset: ch.offset,
            reason,
        };
        let Some(pos) = expected.iter().position(|(t, _)| *t == ch.topic) else {
            let names: Vec<&str> = expected.iter().map(|(t, _)| *t).collect();
            return Err(content(format!(
                "a {format_name} has only the topics {}",
                names.join(", ")
            )));
        };
        if by_id.values().any(|p| *p == pos) {
            return Err(content("a second channel with this topic".into()));
        }
        if ch.message_encoding != MESSAGE_ENCODING {
            return Err(content(format!(
                "message encoding is '{}', expected '{MESSAGE_ENCODING}'",
                ch.message_encoding
            )));
        }
        let schema = s.schemas.get(&ch.schema_id);
        match schema {
            Some(sc) if sc.encoding == SCHEMA_ENCODING && sc.name == expected[pos].1 => {}
            Some(sc) => {
                return Err(content(format!(
                    "schema is '{}' ({}), expected '{}' ({SCHEMA_ENCODING})",
                    sc.name, sc.encoding, expected[pos].1
                )));
            }
            None => return Err(content("it has no schema".into())),
        }
        by_id.insert(ch.id, pos);
    }
    Ok(by_id)
}

/// Decodes a JSON message, naming its topic, record and offset on failure.
pub(crate) fn decode_json<T: DeserializeOwned>(
    m: &MessageRec<'_>,
    topic: &str,
) -> Result<T, ArchiveError> {
    serde_json::from_slice(&m.data).map_err(|e| ArchiveError::Content {
        what: format!("JSON message on '{topic}'"),
        record: RecordKind::MESSAGE,
        offset: m.offset,
        reason: e.to_string(),
    })
}

/// Finds the single Metadata record with `name`.
pub(crate) fn single_metadata<'s>(
    s: &'s ScannedMcap<'_>,
    name: &str,
) -> Result<&'s MetadataRec, ArchiveError> {
    let all: Vec<&MetadataRec> = s.metadata.iter().filter(|m| m.name == name).collect();
    match all.as_slice() {
        [one] => Ok(one),
        [] => Err(ArchiveError::Corrupt {
            record: RecordKind::FOOTER,
            offset: s.footer_offset,
            reason: format!("no Metadata record named '{name}' in the file"),
        }),
        [_, second, ..] => Err(ArchiveError::Content {
            what: format!("metadata '{name}'"),
            record: RecordKind::METADATA,
            offset: second.offset,
            reason: "a second Metadata record with this name".into(),
        }),
    }
}
