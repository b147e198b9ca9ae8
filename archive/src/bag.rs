//! ROS 2 bags as input: a rosbag2 bag (its `metadata.yaml` and the MCAP files it lists) or
//! one `.mcap` file, read with the strict scanner and decoded with the `ros2msg` schema text
//! each channel carries. [`read_bag`] gives the chosen topics' messages as plain
//! [`Value`]s in one deterministic order: log time, then topic, then sequence number, then
//! file and position, so that an import never depends on how a recorder interleaved its
//! writes. [`summarize_bag`] lists every topic without decoding anything.
//!
//! Errors name the file, the topic and the message's index on its topic (counted from 0 in
//! that order), and for CDR the field and byte offset.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::error::ArchiveError;
use crate::ros2::{MsgDefs, Value, decode};
use crate::scan::{ScannedMcap, scan};

/// The name of rosbag2's description of a bag directory.
pub const BAG_METADATA: &str = "metadata.yaml";

/// One file of a bag, by the name the bag's `metadata.yaml` uses for it (its file name).
#[derive(Debug, Clone, Copy)]
pub struct BagFile<'a> {
    pub name: &'a str,
    pub bytes: &'a [u8],
}

/// One decoded message.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    pub topic: String,
    /// The schema's type, `pkg/msg/Name` as the bag names it.
    pub type_name: String,
    pub log_time: u64,
    /// Its position among its topic's messages, in the bag's order (from 0).
    pub index: usize,
    /// The MCAP file it came from.
    pub file: String,
    pub value: Value,
}

/// One topic of a bag, as [`summarize_bag`] lists it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct BagTopic {
    pub topic: String,
    pub type_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub messages: u64,
}

fn bag_error(place: impl Into<String>, reason: impl Into<String>) -> ArchiveError {
    ArchiveError::Bag {
        place: place.into(),
        reason: reason.into(),
    }
}

/// What this reader needs of rosbag2's `metadata.yaml` (other keys are ignored).
#[derive(Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagInfo,
}

#[derive(Deserialize)]
struct BagInfo {
    storage_identifier: String,
    #[serde(default)]
    relative_file_paths: Vec<String>,
    #[serde(default)]
    compression_format: String,
    #[serde(default)]
    topics_with_message_count: Vec<TopicCount>,
}

#[derive(Deserialize)]
struct TopicCount {
    topic_metadata: TopicMetadata,
    message_count: u64,
}

#[derive(Deserialize)]
struct TopicMetadata {
    name: String,
}

/// The bag's MCAP files in the order `metadata.yaml` lists them (every listed file must be
/// given, and nothing else), or the one file given; with the message counts it declares.
pub(crate) fn bag_files<'a>(
    files: &[BagFile<'a>],
) -> Result<(Vec<BagFile<'a>>, BTreeMap<String, u64>), ArchiveError> {
    let meta: Vec<&BagFile> = files
        .iter()
        .filter(|f| file_name(f.name) == BAG_METADATA)
        .collect();
    let mcaps: Vec<BagFile> = files
        .iter()
        .filter(|f| file_name(f.name) != BAG_METADATA)
        .copied()
        .collect();
    let Some(meta) = meta.first() else {
        return match mcaps.as_slice() {
            [one] => Ok((vec![*one], BTreeMap::new())),
            [] => Err(bag_error("the bag", "no files given")),
            _ => Err(bag_error(
                "the bag",
                format!(
                    "{} MCAP files but no {BAG_METADATA} saying how they form one bag (give the \
                     bag's {BAG_METADATA} too, or one .mcap file)",
                    mcaps.len()
                ),
            )),
        };
    };
    let text = std::str::from_utf8(meta.bytes)
        .map_err(|e| bag_error(meta.name, format!("not UTF-8 text ({e})")))?;
    let parsed: MetadataFile = serde_saphyr::from_str(text)
        .map_err(|e| bag_error(meta.name, format!("not a rosbag2 metadata file: {e}")))?;
    let info = parsed.rosbag2_bagfile_information;
    if info.storage_identifier != "mcap" {
        return Err(bag_error(
            meta.name,
            format!(
                "storage_identifier is '{}': only MCAP bags are read here (convert with `ros2 \
                 bag convert` to storage mcap)",
                info.storage_identifier
            ),
        ));
    }
    if !info.compression_format.is_empty() {
        return Err(bag_error(
            meta.name,
            format!(
                "the bag's files are compressed whole ('{}'); record with MCAP chunk \
                 compression instead (the default), or decompress them",
                info.compression_format
            ),
        ));
    }
    let mut ordered = Vec::new();
    for path in &info.relative_file_paths {
        let want = file_name(path);
        let found = mcaps
            .iter()
            .find(|f| file_name(f.name) == want)
            .ok_or_else(|| {
                bag_error(meta.name, format!("it lists '{path}', which was not given"))
            })?;
        ordered.push(*found);
    }
    if let Some(extra) = mcaps
        .iter()
        .find(|f| !ordered.iter().any(|o| o.name == f.name))
    {
        return Err(bag_error(
            extra.name,
            format!("not one of the files {} lists", meta.name),
        ));
    }
    let counts = info
        .topics_with_message_count
        .into_iter()
        .map(|t| (t.topic_metadata.name, t.message_count))
        .collect();
    Ok((ordered, counts))
}

fn file_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

/// Where one message sits, for the bag's order.
struct Located<'s> {
    key: (u64, &'s str, u32, usize, usize),
    schema: Option<&'s crate::scan::SchemaRec<'s>>,
    data: &'s [u8],
}

/// Every topic of the bag with its type, encodings and message count (in topic order), and
/// the counts checked against `metadata.yaml`.
pub fn summarize_bag(files: &[BagFile<'_>]) -> Result<Vec<BagTopic>, ArchiveError> {
    let (files, declared) = bag_files(files)?;
    let scanned = scan_all(&files)?;
    let topics = topics_of(&scanned);
    check_declared_counts(&files, &declared, &topics)?;
    Ok(topics.into_values().collect())
}

fn scan_all<'a>(files: &[BagFile<'a>]) -> Result<Vec<(&'a str, ScannedMcap<'a>)>, ArchiveError> {
    files
        .iter()
        .map(|f| {
            scan(f.bytes)
                .map(|s| (f.name, s))
                .map_err(|e| bag_error(f.name, e.to_string()))
        })
        .collect()
}

fn topics_of(scanned: &[(&str, ScannedMcap<'_>)]) -> BTreeMap<String, BagTopic> {
    let mut topics: BTreeMap<String, BagTopic> = BTreeMap::new();
    for (_, s) in scanned {
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        for m in &s.messages {
            *counts.entry(m.channel_id).or_default() += 1;
        }
        for ch in s.channels.values() {
            let schema = s.schemas.get(&ch.schema_id);
            let t = topics.entry(ch.topic.clone()).or_insert_with(|| BagTopic {
                topic: ch.topic.clone(),
                type_name: schema.map(|sc| sc.name.clone()).unwrap_or_default(),
                schema_encoding: schema.map(|sc| sc.encoding.clone()).unwrap_or_default(),
                message_encoding: ch.message_encoding.clone(),
                messages: 0,
            });
            t.messages += counts.get(&ch.id).copied().unwrap_or(0);
        }
    }
    topics
}

fn check_declared_counts(
    files: &[BagFile<'_>],
    declared: &BTreeMap<String, u64>,
    topics: &BTreeMap<String, BagTopic>,
) -> Result<(), ArchiveError> {
    for (topic, n) in declared {
        let found = topics.get(topic).map_or(0, |t| t.messages);
        if found != *n {
            let names: Vec<&str> = files.iter().map(|f| f.name).collect();
            return Err(bag_error(
                BAG_METADATA,
                format!(
                    "it declares {n} messages on '{topic}', but {} hold {found}",
                    names.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// The messages of `wanted` topics, decoded, in the bag's order. Every wanted topic must be
/// in the bag, with `ros2msg` schemas and `cdr` messages.
pub fn read_bag(files: &[BagFile<'_>], wanted: &[&str]) -> Result<Vec<BagMessage>, ArchiveError> {
    let (files, declared) = bag_files(files)?;
    let scanned = scan_all(&files)?;
    let topics = topics_of(&scanned);
    check_declared_counts(&files, &declared, &topics)?;
    for w in wanted {
        let Some(t) = topics.get(*w) else {
            let names: Vec<&str> = topics.keys().map(String::as_str).collect();
            return Err(bag_error(
                format!("topic '{w}'"),
                format!("not in the bag, whose topics are {}", names.join(", ")),
            ));
        };
        if t.schema_encoding != "ros2msg" || t.message_encoding != "cdr" {
            return Err(bag_error(
                format!("topic '{w}'"),
                format!(
                    "its messages are '{}' with a '{}' schema; a ROS 2 bag's are 'cdr' with \
                     'ros2msg' schemas",
                    t.message_encoding, t.schema_encoding
                ),
            ));
        }
    }
    let mut located = Vec::new();
    for (f, (_, s)) in scanned.iter().enumerate() {
        for (pos, m) in s.messages.iter().enumerate() {
            let ch = &s.channels[&m.channel_id];
            if wanted.contains(&ch.topic.as_str()) {
                located.push(Located {
                    key: (m.log_time, ch.topic.as_str(), m.sequence, f, pos),
                    schema: s.schemas.get(&ch.schema_id),
                    data: &m.data,
                });
            }
        }
    }
    located.sort_by(|a, b| a.key.cmp(&b.key));
    decode_located(&scanned, &located)
}

fn decode_located(
    scanned: &[(&str, ScannedMcap<'_>)],
    located: &[Located<'_>],
) -> Result<Vec<BagMessage>, ArchiveError> {
    // One parse per schema text: (type name, text) -> definitions.
    let mut defs: BTreeMap<(&str, &[u8]), MsgDefs> = BTreeMap::new();
    let mut per_topic: BTreeMap<&str, usize> = BTreeMap::new();
    let mut out = Vec::with_capacity(located.len());
    for l in located {
        let (log_time, topic, _, f, _) = l.key;
        let file = scanned[f].0;
        let index = per_topic.entry(topic).or_default();
        let place = || format!("message {index} on '{topic}' (log time {log_time}) in {file}");
        let schema = l
            .schema
            .ok_or_else(|| bag_error(place(), "its channel has no schema"))?;
        let key = (schema.name.as_str(), schema.data.as_ref());
        let parsed = match defs.entry(key) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(v) => {
                let text = std::str::from_utf8(&schema.data)
                    .map_err(|e| bag_error(place(), format!("schema text is not UTF-8 ({e})")))?;
                v.insert(
                    MsgDefs::parse(&schema.name, text)
                        .map_err(|e| bag_error(place(), e.to_string()))?,
                )
            }
        };
        let value = decode(parsed, l.data)
            .map_err(|e| bag_error(place(), format!("{}: {e}", schema.name)))?;
        out.push(BagMessage {
            topic: topic.to_string(),
            type_name: schema.name.clone(),
            log_time,
            index: *index,
            file: file.to_string(),
            value,
        });
        *index += 1;
    }
    Ok(out)
}
