//! The run cache under `artifacts/runs/`: for every cache key ever executed, what it
//! produced (output digests and metrics), so that reverting a param is a restore, not a
//! recompute. An entry is written only after every object it names (see
//! `exec::instance::run_instance`), so an entry is the completion signal of its instance.

use super::{Store, StoreError};
use crate::base::canonical::{Digest, canonical_json};
use crate::base::names::{is_identifier, is_metric_name};
use crate::kind::{EMPTY_METRICS, METRICS_OUTPUT};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A run-cache entry: what one execution of a cache key produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEntry {
    pub kind: String,
    pub version: u32,
    /// The instance label that first produced it (informational).
    pub label: String,
    pub outputs: BTreeMap<String, Digest>,
    #[serde(default)]
    pub metrics: BTreeMap<String, f64>,
    /// How long the execution that produced the entry took (loading its inputs, running,
    /// collecting its outputs), in milliseconds: what a later run that restores the entry
    /// reports as "computed in". Wall-clock time, so it never enters a key, the lock or an
    /// artifact, and no check compares it (entries from older versions lack it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub computed_ms: Option<f64>,
}

impl RunEntry {
    /// Whether every name the entry would bring into a lock, `results/` or a record is one
    /// the engine could have written: output names are identifiers, metric names
    /// [`is_metric_name`]s. An entry from a remote, another machine's cache or a crafted
    /// file is checked before anything of it is used; the error names the offender (escaped).
    pub fn check_names(&self) -> Result<(), String> {
        if let Some(o) = self.outputs.keys().find(|o| !is_identifier(o)) {
            return Err(format!("output name {o:?} is not an identifier"));
        }
        if let Some(m) = self.metrics.keys().find(|m| !is_metric_name(m)) {
            return Err(format!("metric name {m:?} is not a metric name"));
        }
        Ok(())
    }

    /// Whether the entry's metrics are those its `metrics` output holds (the object must be
    /// in `store`): the metrics map is a copy for speed, and a copy that disagrees with the
    /// object it copies was forged. An entry without a `metrics` output records none.
    pub fn check_metrics(&self, store: &Store) -> Result<(), String> {
        let Some(d) = self.outputs.get(METRICS_OUTPUT.name) else {
            return match self.metrics.is_empty() {
                true => Ok(()),
                false => Err("it records metrics but has no `metrics` output".into()),
            };
        };
        let held: BTreeMap<String, f64> = if *d == Digest::of(EMPTY_METRICS) {
            BTreeMap::new()
        } else {
            let bytes = store
                .get(d)
                .map_err(|e| format!("its `metrics` output cannot be read: {e}"))?;
            serde_json::from_slice(&bytes)
                .map_err(|e| format!("its `metrics` output is not a metrics object: {e}"))?
        };
        let same = held.len() == self.metrics.len()
            && held
                .iter()
                .zip(&self.metrics)
                .all(|((k1, v1), (k2, v2))| k1 == k2 && v1.to_bits() == v2.to_bits());
        match same {
            true => Ok(()),
            false => Err("its metrics differ from those its `metrics` output holds".into()),
        }
    }
}

impl Store {
    /// Where the run-cache entry of `key` lives (whether or not it exists).
    pub fn run_path(&self, key: &Digest) -> PathBuf {
        self.sharded_path("runs", key, ".json")
    }

    /// [`Store::run_path`] relative to `runs/`.
    #[cfg(test)]
    pub(crate) fn run_rel(key: &Digest) -> String {
        let hex = key.hex();
        format!("{}/{}.json", &hex[..2], &hex[2..])
    }

    /// The run-cache entry for `key`; an unreadable or unparsable entry counts as absent.
    pub fn run_entry(&self, key: &Digest) -> Option<RunEntry> {
        let bytes = read_small(&self.run_path(key)).ok()?;
        serde_json::from_slice(&bytes).ok()
    }

    pub fn put_run_entry(&self, key: &Digest, entry: &RunEntry) -> Result<(), StoreError> {
        let bytes = canonical_json(entry).map_err(|e| StoreError::Io {
            path: self.run_path(key),
            source: e.into(),
        })?;
        self.write_atomic(&self.run_path(key), &bytes)
    }

    /// Every run-cache key in the store.
    pub fn list_runs(&self) -> Vec<(Digest, PathBuf, u64)> {
        self.list_sharded("runs", ".json")
    }
}

/// How much [`read_small`] asks for at first: a run-cache entry is a few hundred bytes.
const SMALL_READ: usize = 4096;

/// The bytes of the file at `path`, read without asking its size first: an open, one read
/// of [`SMALL_READ`] bytes and a close for a file that fits (where `std::fs::read` adds a
/// `statx` and a second read that returns 0). A read that comes up short is taken as the
/// end of the file, as it is for a regular file on a local file system; a file that fills
/// the buffer is read on to the end. An entry read short elsewhere fails to parse, which is
/// a missing entry (the instance runs and the entry is written again), never a wrong one.
fn read_small(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut f = std::fs::File::open(path)?;
    let mut bytes = vec![0u8; SMALL_READ];
    let mut filled = 0;
    loop {
        match f.read(&mut bytes[filled..]) {
            Ok(0) => break,
            Ok(n) => {
                filled += n;
                if filled < bytes.len() {
                    break;
                }
                bytes.resize(bytes.len() * 2, 0);
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    bytes.truncate(filled);
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_reads_give_the_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        for len in [
            0,
            1,
            255,
            SMALL_READ - 1,
            SMALL_READ,
            SMALL_READ + 1,
            3 * SMALL_READ + 7,
        ] {
            let bytes: Vec<u8> = (0..len).map(|i| (i * 7 % 251) as u8).collect();
            let path = dir.path().join(format!("f{len}"));
            std::fs::write(&path, &bytes).unwrap();
            assert_eq!(read_small(&path).unwrap(), bytes, "{len} bytes");
        }
        assert!(read_small(&dir.path().join("missing")).is_err());
    }

    #[test]
    fn run_entries_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let key = Digest::of(b"k");
        assert!(store.run_entry(&key).is_none());
        let e = RunEntry {
            kind: "k".into(),
            version: 1,
            label: "s".into(),
            outputs: [("o".to_string(), Digest::of(b"x"))].into(),
            metrics: [("m".to_string(), 0.5)].into(),
            computed_ms: Some(12.5),
        };
        store.put_run_entry(&key, &e).unwrap();
        assert_eq!(store.run_entry(&key), Some(e));
        assert_eq!(store.list_runs().len(), 1);
    }

    #[test]
    fn names_and_metrics_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let metrics = store.put(b"{\"m\":0.5}").unwrap();
        let mut e = RunEntry {
            kind: "k".into(),
            version: 1,
            label: "s".into(),
            outputs: [("metrics".to_string(), metrics)].into(),
            metrics: [("m".to_string(), 0.5)].into(),
            computed_ms: Some(12.5),
        };
        assert_eq!(e.check_names(), Ok(()));
        assert_eq!(e.check_metrics(&store), Ok(()));
        e.metrics.insert("m".into(), 0.75);
        assert!(e.check_metrics(&store).unwrap_err().contains("differ"));
        e.metrics.insert("m\nx".into(), 0.5);
        assert!(e.check_names().unwrap_err().contains("\\n"));
        e.outputs.insert("a\nb".into(), metrics);
        assert!(e.check_names().unwrap_err().contains("output name"));
    }
}
