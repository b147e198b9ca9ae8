//! The run cache under `artifacts/runs/`: for every cache key ever executed, what it
//! produced (output digests and metrics), so that reverting a param is a restore, not a
//! recompute. An entry is written only after every object it names (see
//! `exec::instance::run_instance`), so an entry is the completion signal of its instance.

use super::{Store, StoreError};
use crate::base::canonical::{Digest, canonical_json};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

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
}

impl Store {
    /// Where the run-cache entry of `key` lives (whether or not it exists).
    pub fn run_path(&self, key: &Digest) -> PathBuf {
        self.root.join("runs").join(Store::run_rel(key))
    }

    /// [`Store::run_path`] relative to `runs/`.
    pub(crate) fn run_rel(key: &Digest) -> String {
        let hex = key.hex();
        format!("{}/{}.json", &hex[..2], &hex[2..])
    }

    /// The run-cache entry for `key`; an unreadable or unparsable entry counts as absent.
    pub fn run_entry(&self, key: &Digest) -> Option<RunEntry> {
        let bytes = std::fs::read(self.run_path(key)).ok()?;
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
        let mut out = Vec::new();
        let dir = self.root.join("runs");
        for sub in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let prefix = sub.file_name().to_string_lossy().into_owned();
            for f in std::fs::read_dir(sub.path())
                .into_iter()
                .flatten()
                .flatten()
            {
                let name = f.file_name().to_string_lossy().into_owned();
                if let Some(stem) = name.strip_suffix(".json")
                    && let Some(d) = Digest::parse(&format!("{prefix}{stem}"))
                {
                    let size = f.metadata().map(|m| m.len()).unwrap_or(0);
                    out.push((d, f.path(), size));
                }
            }
        }
        out.sort();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        };
        store.put_run_entry(&key, &e).unwrap();
        assert_eq!(store.run_entry(&key), Some(e));
        assert_eq!(store.list_runs().len(), 1);
    }
}
