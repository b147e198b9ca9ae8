//! The run record of the latest run (`artifacts/last-run/<stem>.json`) and the bundle of
//! everything a run archive is built from.
//!
//! The record may hold wall-clock times: it is provenance, never an artifact, never hashed.
//!
//! A run replayed from its no-op record (`record::noop`) writes only its own fields and the
//! identity of the no-op record it replayed ([`ReplayedRecord`]); [`read_record`] reads that
//! back as the full record (the no-op record's run record with those fields), the same
//! record as a planned no-op's with this run's `-j`, start time and duration.

use crate::base::canonical::Digest;
use crate::base::events::RunEvent;
use crate::exec::Status;
use crate::exec::runner::Execution;
use crate::plan::Plan;
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::statcache::StatKey;
use crate::store::workspace::Workspace;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One instance's outcome in the run record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordInstance {
    pub stage: String,
    pub instance: String,
    pub kind: String,
    /// "executed", "cached", "failed", "skipped".
    pub status: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<Digest>,
    /// Output name → (file name, digest, size in bytes).
    #[serde(default)]
    pub outputs: BTreeMap<String, RecordOutput>,
    #[serde(default)]
    pub metrics: BTreeMap<String, f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_ms: Option<f64>,
    /// The execution's log (a command's stdout and stderr, bounded); never an artifact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordOutput {
    pub file: String,
    pub digest: Digest,
    pub size: u64,
}

/// The persisted record of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Engine version that ran.
    pub tool: String,
    pub pipeline_file: String,
    /// The pipeline file's text as run.
    pub pipeline_yaml: String,
    pub overrides: Vec<String>,
    pub targets: Vec<String>,
    pub forced: Vec<String>,
    pub jobs: usize,
    pub ok: bool,
    /// Wall clock (milliseconds since the Unix epoch) at the start; provenance only.
    pub started_unix_ms: u64,
    pub duration_ms: f64,
    pub events: Vec<RecordEvent>,
    pub instances: Vec<RecordInstance>,
    /// Per stage: its metrics (a matrix stage's summarised, see [`crate::record::metrics`]).
    #[serde(default)]
    pub stage_metrics: crate::record::metrics::StageMetrics,
    /// Remote (redacted URL) → the instances restored from it for keys the lock did not
    /// record: results nothing but that remote vouched for (`verify --rerun` recomputes).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub from_remotes: BTreeMap<String, Vec<String>>,
}

/// The [`RunRecord::from_remotes`] of the latest run record of `ws` (empty when there is
/// none).
pub fn from_remotes(ws: &Workspace) -> BTreeMap<String, Vec<String>> {
    #[derive(Deserialize)]
    struct Only {
        #[serde(default)]
        from_remotes: BTreeMap<String, Vec<String>>,
    }
    std::fs::read(&ws.record_file)
        .ok()
        .and_then(|b| expanded(ws, b).ok())
        .and_then(|b| serde_json::from_slice::<Only>(&b).ok())
        .map(|o| o.from_remotes)
        .unwrap_or_default()
}

/// The run record of a run replayed from its no-op record, as written: the no-op record it
/// replayed (by the stat identity of its file, which every rewrite, a rename, changes) and
/// this run's own fields. Read back ([`read_record`]) it is the no-op record's run record
/// with these fields spliced in ([`with_run_fields`]): what the replay would have written in
/// full, 120 KB for 200 instances, of which only these fields differ from run to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct ReplayedRecord {
    /// The stat identity of the run's no-op record file when it was replayed.
    pub replay_of: StatKey,
    pub jobs: usize,
    pub ok: bool,
    pub started_unix_ms: u64,
    pub duration_ms: f64,
}

/// How a [`ReplayedRecord`]'s text starts (a full record starts with `{"tool":`).
const REPLAYED_START: &[u8] = br#"{"replay_of":"#;

/// The bytes of a full run record from `bytes`, the run record file of `ws` as read: itself,
/// or, for a [`ReplayedRecord`], the record of the replayed run with this run's fields.
fn expanded(ws: &Workspace, bytes: Vec<u8>) -> Result<Vec<u8>, EngineError> {
    if !bytes.starts_with(REPLAYED_START) {
        return Ok(bytes);
    }
    let gone = || {
        EngineError::Failed(format!(
            "{}: the record of a replayed run, whose no-op record {} is gone or was rewritten since; run `pipeline run` again",
            ws.record_file.display(),
            crate::record::noop::record_path(ws, crate::record::noop::Command::Run).display()
        ))
    };
    let stub: ReplayedRecord = serde_json::from_slice(&bytes).map_err(|e| {
        EngineError::Failed(format!(
            "{}: unreadable run record: {e}",
            ws.record_file.display()
        ))
    })?;
    let (stat, json) = crate::record::noop::recorded_run(ws).ok_or_else(gone)?;
    if stat != stub.replay_of {
        return Err(gone());
    }
    let fields = RunFields {
        jobs: stub.jobs,
        ok: stub.ok,
        started_unix_ms: stub.started_unix_ms,
        duration_ms: stub.duration_ms,
    };
    splice(&json, &fields).ok_or_else(gone)
}

/// A run event as stored (the same fields as [`RunEvent`], deserializable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordEvent {
    pub seq: u64,
    pub stage: String,
    pub instance: String,
    pub kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_ms: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub metrics: BTreeMap<String, f64>,
}

impl From<&RunEvent> for RecordEvent {
    fn from(e: &RunEvent) -> Self {
        RecordEvent {
            seq: e.seq,
            stage: e.stage.clone(),
            instance: e.instance.clone(),
            kind: e.kind.as_str().to_string(),
            duration_ms: e.duration_ms,
            message: e.message.clone(),
            metrics: e.metrics.clone(),
        }
    }
}

pub fn record_path(ws: &Workspace) -> std::path::PathBuf {
    ws.record_file.clone()
}

/// Reads the latest run record of the workspace's pipeline file.
pub fn read_record(ws: &Workspace) -> Result<RunRecord, EngineError> {
    let path = record_path(ws);
    let bytes = std::fs::read(&path).map_err(|e| match &ws.experiment {
        Some(name) => EngineError::Failed(format!(
            "no run of experiment `{name}` recorded at {} ({e}); run `pipeline run --exp {name}` (with its --set flags) first",
            path.display()
        )),
        None => EngineError::Failed(format!(
            "no run record at {} ({e}); run `pipeline run` first",
            path.display()
        )),
    })?;
    let bytes = expanded(ws, bytes)?;
    serde_json::from_slice(&bytes)
        .map_err(|e| EngineError::Failed(format!("{}: unreadable run record: {e}", path.display())))
}

/// Writes the run record; returns its bytes.
pub fn save_record(store: &Store, path: &Path, record: &RunRecord) -> Result<Vec<u8>, EngineError> {
    let bytes =
        serde_json::to_vec(record).map_err(|e| EngineError::Failed(format!("run record: {e}")))?;
    store.write_atomic(path, &bytes)?;
    Ok(bytes)
}

/// Writes a replayed run's record, `bytes`, over the record at `path`: written into the
/// store's spare record file ([`SPARE`]) and exchanged with it
/// (`renameat2(RENAME_EXCHANGE)`, as atomic for a reader as a rename), so the old record
/// becomes the spare the next replay writes into. A rename over an existing file makes ext4
/// start writing the new file back at once (its `auto_da_alloc` rule for files replaced
/// without fsync), about 0.1 ms of the replay's CPU; the exchange does not. Where the
/// exchange is not available (another file system or libc, no record yet) it is the store's
/// atomic write.
pub(crate) fn write_replayed(store: &Store, path: &Path, bytes: &[u8]) -> Result<(), EngineError> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if exchange_into(store, path, bytes) {
        return Ok(());
    }
    store.write_atomic(path, bytes)?;
    Ok(())
}

/// The spare run record file, under the store's `last-run/`: the record a replay exchanged
/// out, kept (instead of unlinked) for the next replay to write its record into. One for the
/// store (only a baseline's run is replayed; the replays of every pipeline file beside it
/// take turns under the workspace lock). Its name is hidden and no reader lists `last-run/` for
/// records (each reads its own `<stem>.json`); the UI's watch of the folder sees it change
/// with the record itself. Not under `tmp/`, which each run empties.
pub const SPARE: &str = ".replayed-spare";

/// A spare more than this many times longer than the record to write is cut to its length
/// (once: the first replay after a planned run finds the planned run's full record there,
/// 4.7 KB for 6 instances, 120 KB for 200, against a replayed record's 130 bytes).
const SPARE_SLACK: u64 = 4;

/// The bytes written at offset 0 of a spare `len` bytes long: `bytes`, padded with spaces
/// (JSON whitespace, which every reader's `serde_json` skips after the value) to `len` when
/// shorter, so that no tail of a longer old record is left after them.
fn padded(bytes: &[u8], len: u64) -> std::borrow::Cow<'_, [u8]> {
    match usize::try_from(len) {
        Ok(len) if len > bytes.len() => {
            let mut v = Vec::with_capacity(len);
            v.extend_from_slice(bytes);
            v.resize(len, b' ');
            std::borrow::Cow::Owned(v)
        }
        _ => std::borrow::Cow::Borrowed(bytes),
    }
}

/// [`write_replayed`] by exchange; false if it could not be done (nothing changed at `path`).
///
/// The spare is opened for writing without `O_CREAT` or `O_TRUNC` (created only when
/// missing) and written with one `pwrite`: on this machine's ext4, a temp file's create,
/// write, exchange and unlink cost 35–40 µs of CPU, a kept file's open, `pwrite` and
/// exchange 13 µs, and `O_TRUNC` on it 90 µs (its blocks freed), hence the padding.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn exchange_into(store: &Store, path: &Path, bytes: &[u8]) -> bool {
    use std::os::unix::ffi::OsStrExt;
    use std::os::unix::fs::FileExt;
    // The workspace lock is held: no other run writes the spare.
    let spare = store.root().join("last-run").join(SPARE);
    let f = match std::fs::File::options().write(true).open(&spare) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => std::fs::File::options()
            .write(true)
            .create(true)
            .truncate(false)
            .open(&spare),
        r => r,
    };
    let Ok(f) = f else {
        return false;
    };
    let Ok(mut len) = f.metadata().map(|m| m.len()) else {
        return false;
    };
    if len > SPARE_SLACK.saturating_mul(bytes.len() as u64) {
        if f.set_len(bytes.len() as u64).is_err() {
            return false;
        }
        len = bytes.len() as u64;
    }
    let (Ok(from), Ok(to)) = (
        std::ffi::CString::new(spare.as_os_str().as_bytes()),
        std::ffi::CString::new(path.as_os_str().as_bytes()),
    ) else {
        return false;
    };
    // SAFETY: both paths are NUL-terminated C strings that outlive the call.
    f.write_all_at(&padded(bytes, len), 0).is_ok()
        && unsafe {
            libc::renameat2(
                libc::AT_FDCWD,
                from.as_ptr(),
                libc::AT_FDCWD,
                to.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        } == 0
}

/// The bytes [`save_record`] writes for `record`, made from `json`, the same record
/// serialized with other values of its run fields (`jobs`, `ok`, `started_unix_ms`,
/// `duration_ms`), by splicing those in instead of serializing the rest again (a replayed
/// no-op rewrites a record of every instance and event with only these changed). They are
/// serialized, in that order, between `forced` and `events`, and the first `"jobs":` in the
/// text is theirs: what comes before is strings and lists of strings, in which a `"` is
/// always escaped. None if `json` does not have that shape.
pub fn with_run_fields(json: &[u8], record: &RunRecord) -> Option<Vec<u8>> {
    let fields = RunFields {
        jobs: record.jobs,
        ok: record.ok,
        started_unix_ms: record.started_unix_ms,
        duration_ms: record.duration_ms,
    };
    splice(json, &fields)
}

/// The fields of a run record that differ between a no-op run and its replays, in the
/// order a [`RunRecord`] serializes them.
#[derive(Serialize)]
struct RunFields {
    jobs: usize,
    ok: bool,
    started_unix_ms: u64,
    duration_ms: f64,
}

/// Whether [`with_run_fields`] can splice new run fields into `json` (a replay that
/// writes a [`ReplayedRecord`] relies on it being read back).
pub(crate) fn splices(json: &[u8]) -> bool {
    run_fields_span(json).is_some()
}

/// Where the run fields are in `json`, a serialized [`RunRecord`] (see [`with_run_fields`]).
fn run_fields_span(json: &[u8]) -> Option<(usize, usize)> {
    let find = |from: usize, what: &[u8]| {
        json.get(from..)?
            .windows(what.len())
            .position(|w| w == what)
            .map(|i| from + i)
    };
    let start = find(0, br#""jobs":"#)?;
    let end = find(start, br#","events":"#)?;
    Some((start, end))
}

/// [`with_run_fields`] of `fields`.
fn splice(json: &[u8], fields: &RunFields) -> Option<Vec<u8>> {
    let (start, end) = run_fields_span(json)?;
    let fields = serde_json::to_vec(fields).ok()?;
    let mut out = Vec::with_capacity(json.len() + 16);
    out.extend_from_slice(&json[..start]);
    out.extend_from_slice(&fields[1..fields.len() - 1]);
    out.extend_from_slice(&json[end..]);
    Some(out)
}

/// The run record's instances: every instance of the run with its outcome, outputs (file
/// names and sizes) and metrics.
pub fn record_instances(plan: &Plan, exec: &Execution, store: &Store) -> Vec<RecordInstance> {
    let mut out = Vec::new();
    for (inst, r) in plan.instances.iter().zip(&exec.results) {
        if r.status == Status::NotInRun {
            continue;
        }
        let kind = plan.stages[inst.stage].kind;
        let outputs = r
            .record
            .iter()
            .flat_map(|rec| rec.outputs.iter())
            .map(|(name, d)| {
                let file = kind
                    .outputs()
                    .iter()
                    .find(|o| o.name == name)
                    .map(|o| o.file)
                    .unwrap_or("")
                    .to_string();
                let size = store.object_size(d).unwrap_or(0);
                (
                    name.clone(),
                    RecordOutput {
                        file,
                        digest: *d,
                        size,
                    },
                )
            })
            .collect();
        out.push(RecordInstance {
            stage: plan.stages[inst.stage].name.clone(),
            instance: inst.label.clone(),
            kind: kind.name().to_string(),
            status: r.status.as_str().to_string(),
            message: match &r.status {
                Status::Failed(m) | Status::Skipped(m) => Some(m.clone()),
                _ => None,
            },
            seed: Some(inst.seed),
            key: r.record.as_ref().map(|rec| rec.key),
            outputs,
            metrics: r.metrics.clone(),
            duration_ms: r.duration_ms,
            log: r.log.clone(),
        });
    }
    out
}

/// One artifact of the latest run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BundleArtifact {
    pub stage: String,
    pub instance: String,
    pub output: String,
    pub file: String,
    pub digest: Digest,
    pub size: u64,
}

/// Everything a run archive is built from: the pipeline file as run, the overrides, the lock,
/// the run record (events, metrics) and the artifacts (read their bytes with
/// [`RunBundle::read_artifact`], which re-hashes them).
pub struct RunBundle {
    pub pipeline_file: String,
    pub pipeline_yaml: String,
    pub overrides: Vec<String>,
    /// The lock's text (empty if there is none).
    pub lock_yaml: String,
    pub record: RunRecord,
    pub artifacts: Vec<BundleArtifact>,
    store: Store,
}

impl RunBundle {
    pub fn read_artifact(&self, digest: &Digest) -> Result<Vec<u8>, EngineError> {
        Ok(self.store.get(digest)?)
    }
}

/// The bundle of the latest run of the workspace's pipeline file.
pub fn run_bundle(ws: &Workspace) -> Result<RunBundle, EngineError> {
    let record = read_record(ws)?;
    let lock_yaml = std::fs::read_to_string(&ws.lock_file).unwrap_or_default();
    let mut artifacts = Vec::new();
    for i in &record.instances {
        for (name, o) in &i.outputs {
            artifacts.push(BundleArtifact {
                stage: i.stage.clone(),
                instance: i.instance.clone(),
                output: name.clone(),
                file: o.file.clone(),
                digest: o.digest,
                size: o.size,
            });
        }
    }
    Ok(RunBundle {
        pipeline_file: record.pipeline_file.clone(),
        pipeline_yaml: record.pipeline_yaml.clone(),
        overrides: record.overrides.clone(),
        lock_yaml,
        artifacts,
        store: Store::open(&ws.store_dir),
        record,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splicing_the_run_fields_gives_the_bytes_of_serializing_the_record_again() {
        let instance = RecordInstance {
            stage: "s".into(),
            instance: "s[k=1]".into(),
            kind: "command".into(),
            status: "cached".into(),
            message: Some(r#"a "jobs": 3, "events": [] inside"#.into()),
            seed: Some(7),
            key: Some(Digest::of(b"k")),
            outputs: BTreeMap::new(),
            // A metric named like a run field, after the run fields.
            metrics: [("jobs".to_string(), 2.0)].into(),
            duration_ms: Some(1.5),
            log: None,
        };
        let mut record = RunRecord {
            tool: "pipeline 1".into(),
            pipeline_file: "pipeline.yaml".into(),
            pipeline_yaml: "stages:\n  s: {\"jobs\": 1}\n".into(),
            overrides: vec![r#""jobs":9"#.into()],
            targets: vec![r#"x","events":"#.into()],
            forced: Vec::new(),
            jobs: 2,
            ok: true,
            started_unix_ms: 1_700_000_000_000,
            duration_ms: 12.25,
            events: vec![RecordEvent {
                seq: 0,
                stage: "s".into(),
                instance: "s[k=1]".into(),
                kind: "cached".into(),
                duration_ms: None,
                message: None,
                metrics: BTreeMap::new(),
            }],
            instances: vec![instance],
            stage_metrics: Default::default(),
            from_remotes: BTreeMap::new(),
        };
        let stored = serde_json::to_vec(&record).unwrap();
        record.jobs = 1;
        record.ok = false;
        record.started_unix_ms = 1_800_000_000_123;
        record.duration_ms = 0.875;
        let spliced = with_run_fields(&stored, &record).unwrap();
        assert_eq!(
            String::from_utf8(spliced).unwrap(),
            String::from_utf8(serde_json::to_vec(&record).unwrap()).unwrap()
        );
        assert!(with_run_fields(b"{\"tool\":\"x\"}", &record).is_none());
    }
    #[test]
    fn a_replayed_record_replaces_the_one_there_and_leaves_no_temp_file() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("artifacts"));
        let path = dir.path().join("artifacts/last-run/p.json");
        // No record yet (nothing to exchange with): the store's atomic write.
        write_replayed(&store, &path, b"one").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"one");
        let reader = std::fs::File::open(&path).unwrap();
        write_replayed(&store, &path, b"two, longer").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two, longer");
        // A new file: whoever had the old one open still reads it whole.
        let mut old = String::new();
        std::io::Read::read_to_string(&mut &reader, &mut old).unwrap();
        assert_eq!(old, "one");
        let tmp: Vec<_> = std::fs::read_dir(store.root().join("tmp"))
            .map(|d| d.flatten().collect())
            .unwrap_or_default();
        assert!(tmp.is_empty(), "{tmp:?}");
    }

    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn a_replay_writes_into_the_record_the_last_one_exchanged_out_padded_and_cut_when_far_longer() {
        use std::os::unix::fs::MetadataExt;
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("artifacts"));
        let path = dir.path().join("artifacts/last-run/p.json");
        let spare = dir.path().join("artifacts/last-run").join(SPARE);
        let ino = |p: &Path| std::fs::metadata(p).unwrap().ino();
        // A planned run's full record, then replays of records of varying length.
        let full = format!("{{\"tool\":\"x\",\"pad\":\"{}\"}}", "y".repeat(1000));
        store.write_atomic(&path, full.as_bytes()).unwrap();
        let planned = ino(&path);
        let first = br#"{"replay_of":[1,2],"jobs":1,"duration_ms":0.25}"#;
        write_replayed(&store, &path, first).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), first);
        // The planned record was exchanged out and kept at the spare's name, whole.
        assert_eq!(ino(&spare), planned);
        assert_eq!(std::fs::read_to_string(&spare).unwrap(), full);
        // The next replay writes into it: cut to its record's length (it was > 4× longer).
        let second = br#"{"replay_of":[1,2],"jobs":1,"duration_ms":0.125}"#;
        write_replayed(&store, &path, second).unwrap();
        assert_eq!(ino(&path), planned, "the spare, not a new file");
        assert_eq!(std::fs::read(&path).unwrap(), second);
        // A shorter record than the spare holds: padded with spaces to the spare's length,
        // and it reads as the same JSON.
        let third = br#"{"replay_of":[1,2],"jobs":2}"#;
        let was = std::fs::metadata(&spare).unwrap().len();
        write_replayed(&store, &path, third).unwrap();
        let text = std::fs::read(&path).unwrap();
        assert_eq!(text.len() as u64, was);
        assert_eq!(&text[..third.len()], third);
        assert!(text[third.len()..].iter().all(|&b| b == b' '));
        let parsed: serde_json::Value = serde_json::from_slice(&text).unwrap();
        assert_eq!(
            parsed,
            serde_json::from_slice::<serde_json::Value>(third).unwrap()
        );
        // Two files in `last-run/`, whatever the number of replays.
        for _ in 0..5 {
            write_replayed(&store, &path, second).unwrap();
        }
        let mut names: Vec<_> = std::fs::read_dir(dir.path().join("artifacts/last-run"))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, [SPARE, "p.json"]);
    }
}
