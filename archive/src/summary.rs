//! A summary of any MCAP file or ROS 2 bag, for `pipeline inspect` on what is not a run
//! archive: what kind of file it is (one of the project's demonstrations or Fig. 7
//! recordings, a ROS 2 bag, someone else's MCAP), its profile and writer, every channel with
//! its topic, schema name and encodings, message count and log-time range, and its
//! attachments and metadata by name. [`McapSummary::detail`] adds every message, decoded
//! where the file says how (JSON, or CDR with a `ros2msg` schema).
//!
//! Every file is read with the strict scanner, so a damaged file is an error naming the
//! record and offset, never a partial summary.

use std::collections::BTreeMap;
use std::fmt;

use serde::Serialize;

use crate::bag::{BAG_METADATA, BagFile, bag_files};
use crate::error::ArchiveError;
use crate::format::{DEMONSTRATIONS_FORMAT, FORMAT_METADATA, RUN_ARCHIVE_FORMAT};
use crate::ros2::{MsgDefs, decode};
use crate::scan::{ScannedMcap, scan};

/// What a file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum McapKind {
    RunArchive,
    /// The project's demonstrations and Fig. 7 recordings (one format).
    Demonstrations,
    /// Profile `ros2` or CDR messages with `ros2msg` schemas.
    Ros2,
    Foreign,
}

/// One channel (topics of several files of a bag are merged).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChannelSummary {
    pub topic: String,
    pub schema: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub messages: u64,
    /// First and last log time (ns), when it has messages.
    pub log_times: Option<(u64, u64)>,
}

/// One message, decoded where the file says how.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MessageDetail {
    pub topic: String,
    pub log_time: u64,
    pub sequence: u32,
    /// The message as JSON: a JSON message as written, a CDR message decoded with its
    /// schema, else `null`.
    pub value: serde_json::Value,
    pub bytes: usize,
}

/// What `pipeline inspect` says of a file that is not a run archive.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct McapSummary {
    pub kind: McapKind,
    /// The MCAP files read (one, or a bag's in its `metadata.yaml` order).
    pub files: Vec<String>,
    pub profile: String,
    pub library: String,
    /// The chunk compressions used (`""` for none), sorted.
    pub compression: Vec<String>,
    pub channels: Vec<ChannelSummary>,
    pub messages: u64,
    pub log_times: Option<(u64, u64)>,
    pub attachments: Vec<String>,
    pub metadata: Vec<String>,
    /// Every message, in log time then file order; only with [`summarize_mcap`]'s `detail`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<Vec<MessageDetail>>,
}

/// Summarises one MCAP file, or a bag (its `metadata.yaml` and MCAP files), with every
/// message when `detail` is set.
pub fn summarize_mcap(files: &[BagFile<'_>], detail: bool) -> Result<McapSummary, ArchiveError> {
    let (files, _) = bag_files(files)?;
    let scanned: Vec<(&str, ScannedMcap)> = files
        .iter()
        .map(|f| scan(f.bytes).map(|s| (f.name, s)))
        .collect::<Result<_, _>>()?;
    let first = &scanned[0].1;
    let mut out = McapSummary {
        kind: kind_of(first),
        files: scanned.iter().map(|(n, _)| n.to_string()).collect(),
        profile: first.header.profile.clone(),
        library: first.header.library.clone(),
        compression: Vec::new(),
        channels: Vec::new(),
        messages: 0,
        log_times: None,
        attachments: Vec::new(),
        metadata: Vec::new(),
        detail: None,
    };
    let mut channels: BTreeMap<String, ChannelSummary> = BTreeMap::new();
    for (_, s) in &scanned {
        add_file(&mut out, &mut channels, s);
    }
    out.compression.sort();
    out.compression.dedup();
    out.channels = channels.into_values().collect();
    if detail {
        out.detail = Some(messages(&scanned)?);
    }
    Ok(out)
}

fn kind_of(s: &ScannedMcap<'_>) -> McapKind {
    let format = s
        .metadata
        .iter()
        .find(|m| m.name == FORMAT_METADATA)
        .and_then(|m| m.metadata.get("format"));
    match format.map(String::as_str) {
        Some(RUN_ARCHIVE_FORMAT) => McapKind::RunArchive,
        Some(DEMONSTRATIONS_FORMAT) => McapKind::Demonstrations,
        _ if s.header.profile == "ros2"
            || s.schemas.values().any(|sc| sc.encoding == "ros2msg") =>
        {
            McapKind::Ros2
        }
        _ => McapKind::Foreign,
    }
}

fn widen(range: &mut Option<(u64, u64)>, t: u64) {
    *range = Some(range.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
}

fn add_file(
    out: &mut McapSummary,
    channels: &mut BTreeMap<String, ChannelSummary>,
    s: &ScannedMcap<'_>,
) {
    out.compression
        .extend(s.chunks.iter().map(|c| c.compression.clone()));
    out.attachments
        .extend(s.attachments.iter().map(|a| a.name.clone()));
    out.metadata
        .extend(s.metadata.iter().map(|m| m.name.clone()));
    for ch in s.channels.values() {
        let schema = s.schemas.get(&ch.schema_id);
        channels
            .entry(ch.topic.clone())
            .or_insert_with(|| ChannelSummary {
                topic: ch.topic.clone(),
                schema: schema.map(|sc| sc.name.clone()).unwrap_or_default(),
                schema_encoding: schema.map(|sc| sc.encoding.clone()).unwrap_or_default(),
                message_encoding: ch.message_encoding.clone(),
                messages: 0,
                log_times: None,
            });
    }
    for m in &s.messages {
        // The scanner checked that every message's channel is defined.
        let Some(c) = s
            .channels
            .get(&m.channel_id)
            .and_then(|ch| channels.get_mut(&ch.topic))
        else {
            continue;
        };
        c.messages += 1;
        widen(&mut c.log_times, m.log_time);
        out.messages += 1;
        widen(&mut out.log_times, m.log_time);
    }
}

fn messages(scanned: &[(&str, ScannedMcap<'_>)]) -> Result<Vec<MessageDetail>, ArchiveError> {
    let mut defs: BTreeMap<(usize, u16), MsgDefs> = BTreeMap::new();
    let mut all = Vec::new();
    for (f, (name, s)) in scanned.iter().enumerate() {
        for m in &s.messages {
            let Some(ch) = s.channels.get(&m.channel_id) else {
                continue;
            };
            let schema = s.schemas.get(&ch.schema_id);
            let value = match (ch.message_encoding.as_str(), schema) {
                ("json", _) => serde_json::from_slice(&m.data).unwrap_or(serde_json::Value::Null),
                ("cdr", Some(sc)) if sc.encoding == "ros2msg" => {
                    let place = || {
                        format!(
                            "message (sequence {}) on '{}' in {name}",
                            m.sequence, ch.topic
                        )
                    };
                    let parsed = match defs.entry((f, sc.id)) {
                        std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                        std::collections::btree_map::Entry::Vacant(v) => {
                            let text = String::from_utf8_lossy(&sc.data);
                            v.insert(MsgDefs::parse(&sc.name, &text).map_err(|e| {
                                ArchiveError::Bag {
                                    place: place(),
                                    reason: e.to_string(),
                                }
                            })?)
                        }
                    };
                    decode(parsed, &m.data)
                        .map_err(|e| ArchiveError::Bag {
                            place: place(),
                            reason: format!("{}: {e}", sc.name),
                        })?
                        .to_json()
                }
                _ => serde_json::Value::Null,
            };
            all.push((
                (m.log_time, f),
                MessageDetail {
                    topic: ch.topic.clone(),
                    log_time: m.log_time,
                    sequence: m.sequence,
                    value,
                    bytes: m.data.len(),
                },
            ));
        }
    }
    // Stable: file order within one log time.
    all.sort_by_key(|(k, _)| *k);
    Ok(all.into_iter().map(|(_, d)| d).collect())
}

fn kind_name(k: McapKind) -> &'static str {
    match k {
        McapKind::RunArchive => "run archive",
        McapKind::Demonstrations => "pipeline demonstrations or recording",
        McapKind::Ros2 => "ROS 2 bag",
        McapKind::Foreign => "MCAP file",
    }
}

fn seconds(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
}

impl fmt::Display for McapSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let comp: Vec<&str> = self
            .compression
            .iter()
            .map(|c| if c.is_empty() { "none" } else { c.as_str() })
            .collect();
        writeln!(
            f,
            "{}: {}; profile '{}', written by '{}'; chunk compression {}",
            kind_name(self.kind),
            self.files.join(", "),
            self.profile,
            self.library,
            if comp.is_empty() {
                "(no chunks)".to_string()
            } else {
                comp.join(", ")
            }
        )?;
        match self.log_times {
            Some((a, b)) => writeln!(
                f,
                "{} messages from {} s to {} s (log time; {} s long)",
                self.messages,
                seconds(a),
                seconds(b),
                seconds(b - a)
            )?,
            None => writeln!(f, "no messages")?,
        }
        writeln!(f, "channels ({}):", self.channels.len())?;
        for c in &self.channels {
            write!(
                f,
                "  {}: {} ({} schema, {} messages), {} messages",
                c.topic, c.schema, c.schema_encoding, c.message_encoding, c.messages
            )?;
            if let Some((a, b)) = c.log_times {
                write!(f, ", {} s to {} s", seconds(a), seconds(b))?;
            }
            writeln!(f)?;
        }
        for (what, names) in [
            ("attachments", &self.attachments),
            ("metadata", &self.metadata),
        ] {
            if !names.is_empty() {
                writeln!(f, "{what}: {}", names.join(", "))?;
            }
        }
        if let Some(detail) = &self.detail {
            writeln!(f, "messages:")?;
            for m in detail {
                writeln!(
                    f,
                    "  {} s {} #{}: {}",
                    seconds(m.log_time),
                    m.topic,
                    m.sequence,
                    m.value
                )?;
            }
        }
        Ok(())
    }
}

/// Whether a file name is a bag's `metadata.yaml` (for callers listing a bag directory).
pub fn is_bag_metadata(name: &str) -> bool {
    name.rsplit(['/', '\\']).next() == Some(BAG_METADATA)
}
