//! Run archives: one MCAP file that holds everything a reviewer needs to inspect and re-run a
//! pipeline run (pipeline file, overrides, lock, environment, events, metrics, artifacts).
//!
//! Layout (format `pipeline-run-archive`, version 2; `archive/README.md` documents it in full):
//! JSON-schema channels `/run/events` (one message per run event, logged on the run's
//! timeline, see [`event_times`]), `/run/log` (the same events as `foxglove.Log` lines, level
//! by outcome, for Foxglove's Log panel), `/run/metrics` and `/run/artifacts` (the artifact
//! manifest; logged at the last event's time); attachments `run/pipeline.yaml`, `run/pipeline.lock` and one
//! `artifacts/<stage>[<instance>]/<output>/<file>` per artifact whose bytes are kept, and one
//! `inputs/<path>` per file the pipeline read (always with its bytes); Metadata
//! records `pipeline.format`, `pipeline.timeline` (the run's start), `pipeline.environment`,
//! `pipeline.overrides` and `pipeline.attachment_hashes` (attachment name -> blake3 hex of its
//! bytes).

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::io::{Cursor, Seek, Write};

use serde::{Deserialize, Serialize};

use crate::error::{ArchiveError, RecordKind};
use crate::format::{
    RUN_ARCHIVE_FORMAT, TIMELINE_METADATA, check_format, decode_json, expect_channels,
    format_marker, require_our_layout, single_metadata, timeline,
};
use crate::foxglove::{self, Log, LogLevel, Time};
use crate::jsonnum::{NUM_SCHEMA, Num};
use crate::scan::{AttachmentRec, MessageRec, ScannedMcap, scan};
use crate::writer::{JsonMcapWriter, media_type_for};

/// Topic of the run events.
pub const EVENTS_TOPIC: &str = "/run/events";
/// Topic of the run events as `foxglove.Log` lines.
pub const RUN_LOG_TOPIC: &str = "/run/log";
/// Topic of the metrics.
pub const METRICS_TOPIC: &str = "/run/metrics";
/// Topic of the artifact manifest.
pub const ARTIFACTS_TOPIC: &str = "/run/artifacts";
/// Attachment holding the pipeline file as run.
pub const PIPELINE_ATTACHMENT: &str = "run/pipeline.yaml";
/// Attachment holding the lock file.
pub const LOCK_ATTACHMENT: &str = "run/pipeline.lock";
/// Prefix of the attachments holding the pipeline's file inputs (`inputs/<path>`).
pub const INPUT_ATTACHMENT_PREFIX: &str = "inputs/";
/// Metadata record names.
pub const ENVIRONMENT_METADATA: &str = "pipeline.environment";
pub const OVERRIDES_METADATA: &str = "pipeline.overrides";
pub const HASHES_METADATA: &str = "pipeline.attachment_hashes";

const EVENT_SCHEMA_NAME: &str = "pipeline.RunEvent";
const METRIC_SCHEMA_NAME: &str = "pipeline.Metric";
const ARTIFACT_SCHEMA_NAME: &str = "pipeline.Artifact";

/// The channels of a run archive; version 1 archives have the first three.
const CHANNELS: [(&str, &str); 4] = [
    (EVENTS_TOPIC, EVENT_SCHEMA_NAME),
    (METRICS_TOPIC, METRIC_SCHEMA_NAME),
    (ARTIFACTS_TOPIC, ARTIFACT_SCHEMA_NAME),
    (RUN_LOG_TOPIC, "foxglove.Log"),
];

const EVENT_SCHEMA: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"pipeline.RunEvent","description":"One event of a pipeline run, logged on the run's timeline: the run's start, then each instance's events one after the other, a finished or failed event its duration after the previous event","type":"object","properties":{"seq":{"type":"integer","minimum":0},"stage":{"type":"string"},"instance":{"type":["string","null"],"description":"matrix point of a matrix stage, null otherwise"},"kind":{"enum":["planned","cached","started","finished","failed","skipped"]},"duration_ms":{"type":["integer","null"],"minimum":0},"message":{"type":["string","null"]}},"required":["seq","stage","instance","kind","duration_ms","message"],"additionalProperties":false}"#;

fn metric_schema() -> String {
    format!(
        r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"pipeline.Metric","description":"A metric a stage reported","type":"object","properties":{{"stage":{{"type":"string"}},"instance":{{"type":["string","null"]}},"name":{{"type":"string"}},"value":{NUM_SCHEMA}}},"required":["stage","instance","name","value"],"additionalProperties":false}}"#
    )
}

const ARTIFACT_SCHEMA: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"pipeline.Artifact","description":"One artifact of the run; attachment is the name of the attachment holding its bytes, or null when only the hash was archived","type":"object","properties":{"stage":{"type":"string"},"instance":{"type":["string","null"]},"output":{"type":"string"},"file_name":{"type":"string"},"blake3":{"type":"string","pattern":"^[0-9a-f]{64}$"},"size":{"type":"integer","minimum":0},"attachment":{"type":["string","null"]}},"required":["stage","instance","output","file_name","blake3","size","attachment"],"additionalProperties":false}"#;

/// Everything archived about one run, as plain data.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunArchive {
    /// When the run started (Unix time, milliseconds, as the run record has it): the
    /// archive's timeline starts there.
    #[serde(default)]
    pub started_unix_ms: u64,
    /// The pipeline file as run.
    pub pipeline_yaml: String,
    /// `--set key=value` overrides, in the order given.
    pub overrides: Vec<(String, String)>,
    /// The lock file (`pipeline.lock`).
    pub lock_yaml: String,
    /// Tool version, git commit, OS, architecture, thread count, ...
    pub environment: BTreeMap<String, String>,
    /// The run's events, in order; `seq` strictly increasing.
    pub events: Vec<RunEvent>,
    /// Metrics, in the order the stages reported them.
    pub metrics: Vec<Metric>,
    /// Every artifact; `bytes: None` archives only the hash (`--no-artifacts`).
    pub artifacts: Vec<ArtifactEntry>,
    /// The files the pipeline read (its file inputs), with their bytes, in the order the
    /// pipeline first reads them.
    pub inputs: Vec<InputFile>,
}

/// What happened to a stage (instance).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    Planned,
    Cached,
    Started,
    Finished,
    Failed,
    /// Not run because something it needs failed.
    Skipped,
}

/// One run event.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunEvent {
    /// The event's sequence number in the run (strictly increasing).
    pub seq: u64,
    pub stage: String,
    /// Matrix point of a matrix stage (e.g. `error_rate=0.1,trial=3`), `None` otherwise.
    pub instance: Option<String>,
    pub kind: EventKind,
    /// Wall-clock duration, for finished/failed events; for a cached event, the duration of
    /// the execution that computed the cached result (when the run cache recorded it), which
    /// the run's timeline ([`event_times`]) does not count.
    pub duration_ms: Option<u64>,
    /// Free text, e.g. the error of a failed stage.
    pub message: Option<String>,
}

/// One file input of the pipeline, archived with its bytes so that the archive re-executes
/// elsewhere. Its size is the length of its bytes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    /// The path as the pipeline names it (after `${...}` substitution): relative to the
    /// pipeline file's directory, e.g. `datasets/world.yaml` or `../outside/data/x.tsv`, or
    /// absolute.
    pub path: String,
    /// blake3 of the bytes, 64 lowercase hex digits.
    pub blake3: String,
    #[serde(skip)]
    pub bytes: Vec<u8>,
}

impl InputFile {
    /// An input file with the hash of `bytes`.
    pub fn new(path: impl Into<String>, bytes: Vec<u8>) -> InputFile {
        InputFile {
            path: path.into(),
            blake3: blake3_hex(&bytes),
            bytes,
        }
    }

    /// The attachment name used for this input's bytes: `inputs/<path>`.
    pub fn attachment_name(&self) -> String {
        format!("{INPUT_ATTACHMENT_PREFIX}{}", self.path)
    }
}

/// One metric a stage reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metric {
    pub stage: String,
    pub instance: Option<String>,
    pub name: String,
    pub value: f64,
}

/// One artifact of the run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArtifactEntry {
    pub stage: String,
    pub instance: Option<String>,
    pub output: String,
    pub file_name: String,
    /// blake3 of the bytes, 64 lowercase hex digits.
    pub blake3: String,
    pub size: u64,
    /// The bytes, or `None` to archive only the hash.
    #[serde(skip)]
    pub bytes: Option<Vec<u8>>,
}

impl ArtifactEntry {
    /// The attachment name used for this artifact's bytes.
    pub fn attachment_name(&self) -> String {
        match &self.instance {
            Some(i) => format!(
                "artifacts/{}[{}]/{}/{}",
                self.stage, i, self.output, self.file_name
            ),
            None => format!(
                "artifacts/{}/{}/{}",
                self.stage, self.output, self.file_name
            ),
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MetricWire {
    stage: String,
    instance: Option<String>,
    name: String,
    value: Num,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArtifactWire {
    stage: String,
    instance: Option<String>,
    output: String,
    file_name: String,
    blake3: String,
    size: u64,
    attachment: Option<String>,
}

fn invalid(what: impl Into<String>, reason: impl Into<String>) -> ArchiveError {
    ArchiveError::InvalidInput {
        what: what.into(),
        reason: reason.into(),
    }
}

fn is_blake3_hex(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

fn blake3_hex(data: &[u8]) -> String {
    blake3::hash(data).to_hex().to_string()
}

/// Key of the i-th override in the `pipeline.overrides` metadata record. Fixed-width so that
/// the record's (sorted) map lists the overrides in order.
fn override_key(i: usize, part: &str) -> String {
    format!("{i:06}.{part}")
}

fn check_for_writing(a: &RunArchive) -> Result<(), ArchiveError> {
    if a.started_unix_ms.checked_mul(1_000_000).is_none() {
        return Err(invalid(
            "the run's start",
            format!(
                "{} ms is past what MCAP's 64-bit nanosecond times hold",
                a.started_unix_ms
            ),
        ));
    }
    for w in a.events.windows(2) {
        if w[1].seq <= w[0].seq {
            return Err(invalid(
                format!("event seq {} (stage '{}')", w[1].seq, w[1].stage),
                format!(
                    "event sequence numbers must increase strictly; it follows seq {}",
                    w[0].seq
                ),
            ));
        }
    }
    let mut names = BTreeSet::new();
    for e in &a.artifacts {
        let what = || format!("artifact '{}'", e.attachment_name());
        if !is_blake3_hex(&e.blake3) {
            return Err(invalid(
                what(),
                format!("blake3 '{}' is not 64 lowercase hex digits", e.blake3),
            ));
        }
        if !names.insert(e.attachment_name()) {
            return Err(invalid(
                what(),
                "another artifact has the same attachment name (same stage, instance, output \
                 and file name)"
                    .to_string(),
            ));
        }
    }
    let mut paths = BTreeSet::new();
    for i in &a.inputs {
        let what = || format!("input file '{}'", i.path);
        if i.path.is_empty() || i.path.contains('\0') {
            return Err(invalid(
                what(),
                "the path must be non-empty and free of NUL bytes",
            ));
        }
        if !paths.insert(i.path.as_str()) {
            return Err(invalid(what(), "listed twice"));
        }
    }
    if a.overrides.len() >= 1_000_000 {
        return Err(invalid("overrides", "more than 999999 overrides"));
    }
    Ok(())
}

/// The log time of each event: a serial replay of the run from its start, each instance's
/// events after the previous ones, a finished or failed event its duration after the event
/// before it (every other event adds no time). Parallel instances therefore follow one
/// another, and the timeline is as long as the run's stage time; it depends on the archive's
/// content alone, so identical archives get identical times.
pub fn event_times(start_ns: u64, events: &[RunEvent]) -> Vec<u64> {
    let mut cursor = start_ns;
    events
        .iter()
        .map(|e| {
            if matches!(e.kind, EventKind::Finished | EventKind::Failed) {
                let ns = e.duration_ms.unwrap_or(0).saturating_mul(1_000_000);
                cursor = cursor.saturating_add(ns);
            }
            cursor
        })
        .collect()
}

/// An event as a `foxglove.Log` line: named by stage and instance, its level by outcome.
fn event_log(e: &RunEvent, time: u64) -> Log {
    let level = match e.kind {
        EventKind::Planned | EventKind::Started => LogLevel::Debug,
        EventKind::Cached | EventKind::Finished => LogLevel::Info,
        EventKind::Skipped => LogLevel::Warning,
        EventKind::Failed => LogLevel::Error,
    };
    let kind = serde_json::to_value(e.kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    let mut message = match e.duration_ms {
        Some(ms) if e.kind == EventKind::Cached => format!("{kind}, computed in {ms} ms"),
        Some(ms) => format!("{kind} in {ms} ms"),
        None => kind,
    };
    if let Some(m) = &e.message {
        message.push_str(": ");
        message.push_str(m);
    }
    Log {
        timestamp: Time::from_ns(time),
        level: level as u8,
        message,
        name: match &e.instance {
            Some(i) => format!("{}[{i}]", e.stage),
            None => e.stage.clone(),
        },
        file: String::new(),
        line: 0,
    }
}

/// Where the writer takes the bytes of an archive's artifacts and input files: the archive's
/// own `bytes` fields ([`HeldBytes`]), or read one at a time as the writer reaches them, so
/// that an archive written into a file holds one attachment at a time (`pipeline archive`).
/// The writer checks what it is given against the archive's sizes and hashes.
pub trait AttachmentBytes {
    /// Whether the artifact `e` (the `index`-th) is archived with its bytes, not only its hash.
    fn has_artifact_bytes(&self, index: usize, e: &ArtifactEntry) -> bool;
    /// The bytes of the artifact `e` (the `index`-th, one that has them).
    fn artifact_bytes<'e>(
        &mut self,
        index: usize,
        e: &'e ArtifactEntry,
    ) -> Result<Cow<'e, [u8]>, ArchiveError>;
    /// The bytes of the input file `i` (the `index`-th).
    fn input_bytes<'e>(
        &mut self,
        index: usize,
        i: &'e InputFile,
    ) -> Result<Cow<'e, [u8]>, ArchiveError>;
}

/// The bytes the archive holds: an artifact's `bytes` (`None`: its hash only), an input
/// file's `bytes`.
pub struct HeldBytes;

impl AttachmentBytes for HeldBytes {
    fn has_artifact_bytes(&self, _: usize, e: &ArtifactEntry) -> bool {
        e.bytes.is_some()
    }

    fn artifact_bytes<'e>(
        &mut self,
        _: usize,
        e: &'e ArtifactEntry,
    ) -> Result<Cow<'e, [u8]>, ArchiveError> {
        Ok(Cow::Borrowed(e.bytes.as_deref().unwrap_or_default()))
    }

    fn input_bytes<'e>(
        &mut self,
        _: usize,
        i: &'e InputFile,
    ) -> Result<Cow<'e, [u8]>, ArchiveError> {
        Ok(Cow::Borrowed(&i.bytes))
    }
}

/// Writes a run archive into memory. Identical input gives identical bytes.
pub fn write_run_archive(a: &RunArchive) -> Result<Vec<u8>, ArchiveError> {
    let out = write_run_archive_to(a, &mut HeldBytes, Cursor::new(Vec::new()))?;
    Ok(out.into_inner())
}

/// Writes a run archive into `out`, taking the attachments' bytes from `bytes`; returns
/// `out`. The bytes are those [`write_run_archive`] gives for the same archive and bytes.
pub fn write_run_archive_to<W: Write + Seek>(
    a: &RunArchive,
    bytes: &mut dyn AttachmentBytes,
    out: W,
) -> Result<W, ArchiveError> {
    check_for_writing(a)?;
    let mut w = JsonMcapWriter::into_output(out)?;
    let start_ns = a.started_unix_ms.saturating_mul(1_000_000);
    let end_time = write_messages(&mut w, a, &*bytes, start_ns)?;
    let hashes = write_attachments(&mut w, a, bytes, end_time)?;
    w.metadata(
        crate::format::FORMAT_METADATA,
        format_marker(RUN_ARCHIVE_FORMAT),
    )?;
    w.metadata(
        TIMELINE_METADATA,
        BTreeMap::from([("start_ns".to_string(), start_ns.to_string())]),
    )?;
    w.metadata(ENVIRONMENT_METADATA, a.environment.clone())?;
    let mut overrides = BTreeMap::new();
    for (i, (k, v)) in a.overrides.iter().enumerate() {
        overrides.insert(override_key(i, "key"), k.clone());
        overrides.insert(override_key(i, "value"), v.clone());
    }
    w.metadata(OVERRIDES_METADATA, overrides)?;
    w.metadata(HASHES_METADATA, hashes)?;
    w.finish_output()
}

/// The channels and their messages (events, log lines, metrics, the artifact manifest);
/// returns the time of the run's end, which metrics, manifest and attachments take.
fn write_messages<W: Write + Seek>(
    w: &mut JsonMcapWriter<W>,
    a: &RunArchive,
    bytes: &dyn AttachmentBytes,
    start_ns: u64,
) -> Result<u64, ArchiveError> {
    let events = w.add_channel(EVENTS_TOPIC, EVENT_SCHEMA_NAME, EVENT_SCHEMA)?;
    let metrics = w.add_channel(METRICS_TOPIC, METRIC_SCHEMA_NAME, &metric_schema())?;
    let artifacts = w.add_channel(ARTIFACTS_TOPIC, ARTIFACT_SCHEMA_NAME, ARTIFACT_SCHEMA)?;
    let log = w.add_channel(RUN_LOG_TOPIC, "foxglove.Log", foxglove::LOG_SCHEMA)?;
    let times = event_times(start_ns, &a.events);
    for (i, (e, &t)) in a.events.iter().zip(&times).enumerate() {
        w.write_json(events, i as u64, t, e)?;
        w.write_json(log, i as u64, t, &event_log(e, t))?;
    }
    // Metrics and the manifest describe the run's end: they take the last event's time.
    let end_time = times.last().copied().unwrap_or(start_ns);
    for (i, m) in a.metrics.iter().enumerate() {
        let wire = MetricWire {
            stage: m.stage.clone(),
            instance: m.instance.clone(),
            name: m.name.clone(),
            value: Num(m.value),
        };
        w.write_json(metrics, i as u64, end_time, &wire)?;
    }
    for (i, e) in a.artifacts.iter().enumerate() {
        let wire = ArtifactWire {
            stage: e.stage.clone(),
            instance: e.instance.clone(),
            output: e.output.clone(),
            file_name: e.file_name.clone(),
            blake3: e.blake3.clone(),
            size: e.size,
            attachment: bytes.has_artifact_bytes(i, e).then(|| e.attachment_name()),
        };
        w.write_json(artifacts, i as u64, end_time, &wire)?;
    }
    Ok(end_time)
}

/// The attachments (pipeline file, lock, artifacts with bytes, input files), each checked
/// against its recorded size and hash; returns the attachment hashes (name → blake3 hex).
fn write_attachments<W: Write + Seek>(
    w: &mut JsonMcapWriter<W>,
    a: &RunArchive,
    bytes: &mut dyn AttachmentBytes,
    end_time: u64,
) -> Result<BTreeMap<String, String>, ArchiveError> {
    let mut hashes = BTreeMap::new();
    for (name, text) in [
        (PIPELINE_ATTACHMENT, &a.pipeline_yaml),
        (LOCK_ATTACHMENT, &a.lock_yaml),
    ] {
        w.attach(name, "application/yaml", end_time, text.as_bytes())?;
        hashes.insert(name.to_string(), blake3_hex(text.as_bytes()));
    }
    for (i, e) in a.artifacts.iter().enumerate() {
        if !bytes.has_artifact_bytes(i, e) {
            continue;
        }
        let data = bytes.artifact_bytes(i, e)?;
        let what = || format!("artifact '{}'", e.attachment_name());
        if data.len() as u64 != e.size {
            return Err(invalid(
                what(),
                format!("size is {} but the bytes are {} long", e.size, data.len()),
            ));
        }
        check_bytes_hash(what, &e.blake3, &data)?;
        let name = e.attachment_name();
        w.attach(&name, media_type_for(&e.file_name), end_time, &data)?;
        hashes.insert(name, e.blake3.clone());
    }
    for (n, i) in a.inputs.iter().enumerate() {
        let data = bytes.input_bytes(n, i)?;
        check_bytes_hash(|| format!("input file '{}'", i.path), &i.blake3, &data)?;
        let name = i.attachment_name();
        w.attach(&name, media_type_for(&i.path), end_time, &data)?;
        hashes.insert(name, i.blake3.clone());
    }
    Ok(hashes)
}

/// The bytes must hash to the blake3 recorded for them.
fn check_bytes_hash(
    what: impl Fn() -> String,
    recorded: &str,
    data: &[u8],
) -> Result<(), ArchiveError> {
    let actual = blake3_hex(data);
    if actual != recorded {
        return Err(invalid(
            what(),
            format!("blake3 is {recorded} but the bytes hash to {actual}"),
        ));
    }
    Ok(())
}

/// Result of checking one attachment against its recorded hash.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum HashCheck {
    /// The bytes are in the archive and hash to the recorded value.
    Verified,
    /// Only the hash was archived (`--no-artifacts`).
    HashOnly,
    /// The bytes are in the archive but hash to something else.
    Mismatch { actual: String },
}

/// Where an attachment's bytes lie in the archive file, and what they hashed to when the scan
/// read them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Span {
    /// Offset of the Attachment record, for messages.
    pub record: u64,
    pub offset: u64,
    pub len: u64,
    pub blake3: blake3::Hash,
}

impl Span {
    pub(crate) fn of(a: &AttachmentRec<'_>) -> Span {
        Span {
            record: a.offset,
            offset: a.data_offset,
            len: a.data_len,
            blake3: a.blake3,
        }
    }

    /// The bytes of an archive held in memory.
    pub(crate) fn slice<'b>(&self, bytes: &'b [u8]) -> &'b [u8] {
        // The scan of these very bytes found the span inside them.
        &bytes[self.offset as usize..(self.offset + self.len) as usize]
    }
}

/// A decoded archive plus the per-attachment hash checks (shared by read and inspect). The
/// archive's input files and artifacts come without their bytes: the spans say where they are.
pub(crate) struct Decoded {
    pub archive: RunArchive,
    /// Per input file (same order as `archive.inputs`): where its bytes are.
    pub input_spans: Vec<Span>,
    /// Per artifact (same order as `archive.artifacts`): where its bytes are (None: only the
    /// hash was archived).
    pub artifact_spans: Vec<Option<Span>>,
    /// Per artifact (same order as `archive.artifacts`): check and attachment offset.
    pub artifact_checks: Vec<(HashCheck, Option<u64>)>,
    /// Checks of the pipeline file and the lock.
    pub run_file_checks: Vec<(String, HashCheck, u64, String)>,
    /// Per input file (same order as `archive.inputs`): check and attachment offset.
    pub input_checks: Vec<(HashCheck, u64)>,
    pub scanned_summary: ScanCounts,
    pub library: String,
}

/// Record counts of the file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ScanCounts {
    pub file_size: u64,
    pub messages: u64,
    pub chunks: u64,
    pub attachments: u64,
    pub metadata: u64,
    pub schemas: u64,
    pub channels: u64,
}

fn content(
    what: impl Into<String>,
    record: RecordKind,
    offset: u64,
    reason: impl Into<String>,
) -> ArchiveError {
    ArchiveError::Content {
        what: what.into(),
        record,
        offset,
        reason: reason.into(),
    }
}

fn check_hash(a: &AttachmentRec<'_>, recorded: &str) -> HashCheck {
    let actual = a.blake3.to_hex().to_string();
    if actual == recorded {
        HashCheck::Verified
    } else {
        HashCheck::Mismatch { actual }
    }
}

/// Decodes an archive held in memory.
pub(crate) fn decode_bytes(bytes: &[u8]) -> Result<Decoded, ArchiveError> {
    let s = scan(bytes)?;
    // A scan in memory borrows every attachment's data.
    decode(&s, &mut |a| Ok(a.data.unwrap_or_default().to_vec()))
}

/// Decodes a scanned archive; `run_file` gives the bytes of the pipeline file's and the lock's
/// attachments (the only ones decoded here).
pub(crate) fn decode(
    s: &ScannedMcap<'_>,
    run_file: &mut dyn FnMut(&AttachmentRec<'_>) -> Result<Vec<u8>, ArchiveError>,
) -> Result<Decoded, ArchiveError> {
    let version = check_format(s, RUN_ARCHIVE_FORMAT, "run archive")?;
    require_our_layout(s)?;
    let channels: &[(&str, &str)] = if version == 1 {
        &CHANNELS[..3]
    } else {
        &CHANNELS
    };
    let topics = expect_channels(s, channels, "run archive")?;
    let mut archive = RunArchive::default();
    let (manifest, event_messages) = read_messages(s, &topics, &mut archive)?;
    let start_ns = timeline(s, version, &["start_ns"])?["start_ns"];
    check_event_times(version, start_ns, &archive.events, &event_messages)?;
    archive.started_unix_ms = start_ns / 1_000_000;
    let env = single_metadata(s, ENVIRONMENT_METADATA)?;
    archive.environment = env.metadata.clone();
    let ov = single_metadata(s, OVERRIDES_METADATA)?;
    archive.overrides = decode_overrides(&ov.metadata).map_err(|r| {
        content(
            format!("metadata '{OVERRIDES_METADATA}'"),
            RecordKind::METADATA,
            ov.offset,
            r,
        )
    })?;
    let d = Attachments::index(s)?;
    let run_file_checks = d.run_files(&mut archive, run_file)?;
    let mut artifact_checks = Vec::new();
    let mut artifact_spans = Vec::new();
    let mut used = BTreeSet::new();
    for (w, offset) in manifest {
        let (entry, check, span) = d.manifest_entry(w, offset, &mut used)?;
        archive.artifacts.push(entry);
        artifact_checks.push(check);
        artifact_spans.push(span);
    }
    let (input_checks, input_spans) = d.inputs(&used, &mut archive)?;
    Ok(Decoded {
        archive,
        input_spans,
        artifact_spans,
        artifact_checks,
        run_file_checks,
        input_checks,
        scanned_summary: counts(s),
        library: s.header.library.clone(),
    })
}

/// Each event message's log time is its place on the run's timeline ([`event_times`]; in a
/// version 1 archive, its seq).
fn check_event_times(
    version: u32,
    start_ns: u64,
    events: &[RunEvent],
    messages: &[(u64, u64)],
) -> Result<(), ArchiveError> {
    let expected = if version == 1 {
        events.iter().map(|e| e.seq).collect()
    } else {
        event_times(start_ns, events)
    };
    for ((e, &(log_time, offset)), want) in events.iter().zip(messages).zip(expected) {
        if log_time != want {
            return Err(content(
                format!("message on '{EVENTS_TOPIC}'"),
                RecordKind::MESSAGE,
                offset,
                format!(
                    "event seq {} is logged at {log_time}, but the run's timeline puts it at {want}",
                    e.seq
                ),
            ));
        }
    }
    Ok(())
}

/// Reads the events and metrics into `archive`; returns the artifact manifest entries with
/// their message offsets, checked later against the attachments, and each event message's
/// (log time, offset).
#[allow(clippy::type_complexity)]
fn read_messages(
    s: &ScannedMcap<'_>,
    topics: &BTreeMap<u16, usize>,
    archive: &mut RunArchive,
) -> Result<(Vec<(ArtifactWire, u64)>, Vec<(u64, u64)>), ArchiveError> {
    let mut manifest = Vec::new();
    let mut event_messages = Vec::new();
    for m in &s.messages {
        let Some(&pos) = topics.get(&m.channel_id) else {
            continue; // unreachable: scan() checked every message's channel exists
        };
        let topic = CHANNELS[pos].0;
        match pos {
            0 => {
                let e = read_event(m, topic, archive.events.last())?;
                archive.events.push(e);
                event_messages.push((m.log_time, m.offset));
            }
            1 => {
                let w: MetricWire = decode_json(m, topic)?;
                archive.metrics.push(Metric {
                    stage: w.stage,
                    instance: w.instance,
                    name: w.name,
                    value: w.value.0,
                });
            }
            2 => {
                let w: ArtifactWire = decode_json(m, topic)?;
                manifest.push((w, m.offset));
            }
            // `/run/log`: the events again, for Foxglove.
            _ => {}
        }
    }
    Ok((manifest, event_messages))
}

/// One event message: its seq follows the previous event's.
fn read_event(
    m: &MessageRec<'_>,
    topic: &str,
    prev: Option<&RunEvent>,
) -> Result<RunEvent, ArchiveError> {
    let e: RunEvent = decode_json(m, topic)?;
    let bad = |reason: String| {
        content(
            format!("message on '{topic}'"),
            RecordKind::MESSAGE,
            m.offset,
            reason,
        )
    };
    if let Some(prev) = prev
        && e.seq <= prev.seq
    {
        return Err(bad(format!(
            "event seq {} does not follow seq {}",
            e.seq, prev.seq
        )));
    }
    Ok(e)
}

/// The attachments of a scanned archive by name, with the hash record that lists them.
struct Attachments<'s, 'b> {
    s: &'s ScannedMcap<'b>,
    /// The `pipeline.attachment_hashes` record: name -> blake3 hex.
    hashes: &'s BTreeMap<String, String>,
    by_name: BTreeMap<&'s str, &'s AttachmentRec<'b>>,
}

impl<'s, 'b> Attachments<'s, 'b> {
    /// Every attachment must be listed in the hash record, and the other way round.
    fn index(s: &'s ScannedMcap<'b>) -> Result<Self, ArchiveError> {
        let hashes_rec = single_metadata(s, HASHES_METADATA)?;
        let hashes = &hashes_rec.metadata;
        let bad_record = |reason: String| {
            content(
                format!("metadata '{HASHES_METADATA}'"),
                RecordKind::METADATA,
                hashes_rec.offset,
                reason,
            )
        };
        let mut by_name: BTreeMap<&str, &AttachmentRec<'_>> = BTreeMap::new();
        for a in &s.attachments {
            let bad = |reason: String| {
                content(
                    format!("attachment '{}'", a.name),
                    RecordKind::ATTACHMENT,
                    a.offset,
                    reason,
                )
            };
            if by_name.insert(a.name.as_str(), a).is_some() {
                return Err(bad("a second attachment with this name".into()));
            }
            let Some(h) = hashes.get(&a.name) else {
                return Err(bad(format!(
                    "it has no entry in the '{HASHES_METADATA}' Metadata record"
                )));
            };
            if !is_blake3_hex(h) {
                return Err(bad_record(format!(
                    "hash '{h}' of '{}' is not 64 lowercase hex digits",
                    a.name
                )));
            }
        }
        for name in hashes.keys() {
            if !by_name.contains_key(name.as_str()) {
                return Err(bad_record(format!(
                    "it lists '{name}', but no attachment has that name"
                )));
            }
        }
        Ok(Attachments { s, hashes, by_name })
    }

    /// The pipeline file and the lock, as text into `archive` (their bytes from `bytes`), with
    /// their hash checks.
    fn run_files(
        &self,
        archive: &mut RunArchive,
        bytes: &mut dyn FnMut(&AttachmentRec<'_>) -> Result<Vec<u8>, ArchiveError>,
    ) -> Result<Vec<(String, HashCheck, u64, String)>, ArchiveError> {
        let mut checks = Vec::new();
        for (name, slot) in [
            (PIPELINE_ATTACHMENT, &mut archive.pipeline_yaml),
            (LOCK_ATTACHMENT, &mut archive.lock_yaml),
        ] {
            let Some(a) = self.by_name.get(name) else {
                return Err(ArchiveError::Corrupt {
                    record: RecordKind::FOOTER,
                    offset: self.s.footer_offset,
                    reason: format!("no attachment named '{name}' in the file"),
                });
            };
            *slot = String::from_utf8(bytes(a)?).map_err(|e| {
                content(
                    format!("attachment '{name}'"),
                    RecordKind::ATTACHMENT,
                    a.offset,
                    format!("not UTF-8 text ({e})"),
                )
            })?;
            let recorded = &self.hashes[name];
            checks.push((
                name.to_string(),
                check_hash(a, recorded),
                a.offset,
                recorded.clone(),
            ));
        }
        Ok(checks)
    }

    /// One artifact manifest entry (at message `offset`, its bytes left in the file) with its
    /// hash check, the offset of its attachment and where its bytes are; `used` collects the
    /// attachments entries refer to.
    #[allow(clippy::type_complexity)]
    fn manifest_entry(
        &self,
        w: ArtifactWire,
        offset: u64,
        used: &mut BTreeSet<String>,
    ) -> Result<(ArtifactEntry, (HashCheck, Option<u64>), Option<Span>), ArchiveError> {
        let label = format!("artifact manifest entry for '{}'", w.file_name);
        let bad = |reason: String| content(label.clone(), RecordKind::MESSAGE, offset, reason);
        if !is_blake3_hex(&w.blake3) {
            return Err(bad(format!(
                "blake3 '{}' is not 64 lowercase hex digits",
                w.blake3
            )));
        }
        let entry = ArtifactEntry {
            stage: w.stage,
            instance: w.instance,
            output: w.output,
            file_name: w.file_name,
            blake3: w.blake3,
            size: w.size,
            bytes: None,
        };
        let Some(name) = &w.attachment else {
            return Ok((entry, (HashCheck::HashOnly, None), None));
        };
        if *name != entry.attachment_name() {
            return Err(bad(format!(
                "attachment is '{name}', expected '{}'",
                entry.attachment_name()
            )));
        }
        let Some(a) = self.by_name.get(name.as_str()) else {
            return Err(bad(format!(
                "it names attachment '{name}', which the file does not hold"
            )));
        };
        if !used.insert(name.clone()) {
            return Err(bad(format!(
                "a second manifest entry for attachment '{name}'"
            )));
        }
        let recorded = &self.hashes[name.as_str()];
        if *recorded != entry.blake3 || a.data_len != entry.size {
            return Err(bad(format!(
                "it records blake3 {} and {} bytes, but '{HASHES_METADATA}' records {} and the attachment has {} bytes",
                entry.blake3, entry.size, recorded, a.data_len
            )));
        }
        let check = (check_hash(a, &entry.blake3), Some(a.offset));
        Ok((entry, check, Some(Span::of(a))))
    }

    /// The input files into `archive` (their bytes left in the file), with their hash checks
    /// and where their bytes are; every other attachment must be a run file or `used` by a
    /// manifest entry.
    #[allow(clippy::type_complexity)]
    fn inputs(
        &self,
        used: &BTreeSet<String>,
        archive: &mut RunArchive,
    ) -> Result<(Vec<(HashCheck, u64)>, Vec<Span>), ArchiveError> {
        let mut checks = Vec::new();
        let mut spans = Vec::new();
        for a in &self.s.attachments {
            let bad = |reason: &str| {
                content(
                    format!("attachment '{}'", a.name),
                    RecordKind::ATTACHMENT,
                    a.offset,
                    reason,
                )
            };
            if let Some(path) = a.name.strip_prefix(INPUT_ATTACHMENT_PREFIX) {
                if path.is_empty() {
                    return Err(bad("an input attachment needs a path after 'inputs/'"));
                }
                let recorded = self.hashes[a.name.as_str()].clone();
                checks.push((check_hash(a, &recorded), a.offset));
                spans.push(Span::of(a));
                archive.inputs.push(InputFile {
                    path: path.to_string(),
                    blake3: recorded,
                    bytes: Vec::new(),
                });
                continue;
            }
            if a.name != PIPELINE_ATTACHMENT && a.name != LOCK_ATTACHMENT && !used.contains(&a.name)
            {
                return Err(bad("no artifact manifest entry refers to it"));
            }
        }
        Ok((checks, spans))
    }
}

fn counts(s: &ScannedMcap<'_>) -> ScanCounts {
    ScanCounts {
        file_size: s.file_len,
        messages: s.messages.len() as u64,
        chunks: s.chunks.len() as u64,
        attachments: s.attachments.len() as u64,
        metadata: s.metadata.len() as u64,
        schemas: s.schemas.len() as u64,
        channels: s.channels.len() as u64,
    }
}

fn decode_overrides(map: &BTreeMap<String, String>) -> Result<Vec<(String, String)>, String> {
    let n = map.len() / 2;
    if !map.len().is_multiple_of(2) {
        return Err(format!(
            "{} entries, expected a key and a value per override",
            map.len()
        ));
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let k = map.get(&override_key(i, "key"));
        let v = map.get(&override_key(i, "value"));
        match (k, v) {
            (Some(k), Some(v)) => out.push((k.clone(), v.clone())),
            _ => {
                return Err(format!(
                    "entries '{}' and '{}' are expected (overrides are numbered from 0 without gaps)",
                    override_key(i, "key"),
                    override_key(i, "value")
                ));
            }
        }
    }
    Ok(out)
}

/// Reads a run archive and checks every attachment against its recorded blake3 hash.
/// (`RunArchiveFile` reads one from its file, without holding it.)
pub fn read_run_archive(bytes: &[u8]) -> Result<RunArchive, ArchiveError> {
    let mut d = decode_bytes(bytes)?;
    first_mismatch(&d)?;
    for (i, span) in d.archive.inputs.iter_mut().zip(&d.input_spans) {
        i.bytes = span.slice(bytes).to_vec();
    }
    for (e, span) in d.archive.artifacts.iter_mut().zip(&d.artifact_spans) {
        e.bytes = span.map(|s| s.slice(bytes).to_vec());
    }
    Ok(d.archive)
}

/// The first attachment (run file, input, artifact) whose bytes do not match its recorded
/// hash, as an error.
pub(crate) fn first_mismatch(d: &Decoded) -> Result<(), ArchiveError> {
    for (name, check, offset, recorded) in &d.run_file_checks {
        if let HashCheck::Mismatch { actual } = check {
            return Err(ArchiveError::HashMismatch {
                name: name.clone(),
                record: RecordKind::ATTACHMENT,
                offset: *offset,
                recorded: recorded.clone(),
                actual: actual.clone(),
            });
        }
    }
    for (i, (check, offset)) in d.archive.inputs.iter().zip(&d.input_checks) {
        if let HashCheck::Mismatch { actual } = check {
            return Err(ArchiveError::HashMismatch {
                name: i.attachment_name(),
                record: RecordKind::ATTACHMENT,
                offset: *offset,
                recorded: i.blake3.clone(),
                actual: actual.clone(),
            });
        }
    }
    for (e, (check, offset)) in d.archive.artifacts.iter().zip(&d.artifact_checks) {
        if let HashCheck::Mismatch { actual } = check {
            return Err(ArchiveError::HashMismatch {
                name: e.attachment_name(),
                record: RecordKind::ATTACHMENT,
                offset: offset.unwrap_or(0),
                recorded: e.blake3.clone(),
                actual: actual.clone(),
            });
        }
    }
    Ok(())
}
