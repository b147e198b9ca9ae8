//! The lock wins, a cache proposes: what `pipeline.lock` records for each cache key, and the
//! check every run-cache entry (local, or read through from a remote) passes before a run
//! restores it instead of computing.
//!
//! A run-cache entry is a claim "key K produced these outputs". For a key the lock records,
//! the lock already says what K produced, and it is the file under version control: an
//! entry is accepted only if its output names and digests are the lock's, and its metrics
//! those its `metrics` output holds. Anything else (a forged remote entry, a sweep member's
//! entry copied over the baseline's, a poisoned local entry left by an earlier run) is
//! refused with a notice naming the stage and key, and the stage is computed. So a checkout
//! of the lock restores the results it records, whatever the cache holds. Keys the lock does
//! not know (a changed param) are accepted as before, their names and metrics checked.

use super::Store;
use super::lock::Lock;
use super::references::locked_runs;
use super::runs::RunEntry;
use crate::base::canonical::Digest;
use std::collections::BTreeMap;

/// Cache key → the outputs the lock records for it (plain stages, matrix instances from
/// their items objects, sweep members from their group objects).
#[derive(Debug, Clone, Default)]
pub struct LockedResults {
    /// The lock's file name, for messages.
    file: String,
    runs: BTreeMap<Digest, BTreeMap<String, Digest>>,
    /// Items or group objects that could not be read: the keys they name are unknown here.
    pub unresolved: Vec<String>,
}

/// What the lock says about one entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// The lock records this key, with these outputs.
    Agrees,
    /// The lock does not record this key.
    Unknown,
    /// The lock records other outputs for this key (the text says which).
    Disagrees(String),
}

impl LockedResults {
    /// What `lock` (file name `file`) records. `object` returns the bytes of an items or
    /// group object (from the local store, or fetched and verified from a remote).
    pub fn new(
        file: &str,
        lock: &Lock,
        object: &mut dyn FnMut(&Digest) -> Result<Vec<u8>, String>,
    ) -> LockedResults {
        let (runs, unresolved) = locked_runs(file, lock, object);
        LockedResults {
            file: file.to_string(),
            runs,
            unresolved,
        }
    }

    /// [`LockedResults::new`] with the objects read from `store`.
    pub fn from_store(file: &str, lock: &Lock, store: &Store) -> LockedResults {
        LockedResults::new(file, lock, &mut |d| store.get(d).map_err(|e| e.to_string()))
    }

    /// How many keys the lock records.
    pub fn len(&self) -> usize {
        self.runs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.runs.is_empty()
    }

    /// Whether `entry`, proposed for `key`, gives the outputs the lock records for it.
    pub fn verdict(&self, key: &Digest, entry: &RunEntry) -> Verdict {
        let Some(locked) = self.runs.get(key) else {
            return Verdict::Unknown;
        };
        if *locked == entry.outputs {
            return Verdict::Agrees;
        }
        let differs = locked
            .iter()
            .find(|(name, d)| entry.outputs.get(*name) != Some(d))
            .map(|(name, d)| match entry.outputs.get(name) {
                Some(other) => format!(
                    "output `{name}` is {} where {} records {}",
                    &other.hex()[..12],
                    self.file,
                    &d.hex()[..12]
                ),
                None => format!("it lacks output `{name}`, which {} records", self.file),
            })
            .unwrap_or_else(|| format!("it names other outputs than {} records", self.file));
        Verdict::Disagrees(differs)
    }

    /// The whole acceptance check of an entry proposed for `key` whose output objects are in
    /// `store`: names, then the lock, then metrics. `Err` says why it is refused.
    pub fn accept(&self, key: &Digest, entry: &RunEntry, store: &Store) -> Result<(), String> {
        entry.check_names()?;
        if let Verdict::Disagrees(why) = self.verdict(key, entry) {
            return Err(why);
        }
        entry.check_metrics(store)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::lock::LockStage;

    fn entry(outputs: &[(&str, Digest)]) -> RunEntry {
        RunEntry {
            kind: "k".into(),
            version: 1,
            label: "s".into(),
            outputs: outputs.iter().map(|(n, d)| (n.to_string(), *d)).collect(),
            metrics: BTreeMap::new(),
            computed_ms: None,
        }
    }

    #[test]
    fn the_lock_decides_for_the_keys_it_records() {
        let (key, out, forged) = (
            Digest::of(b"key"),
            Digest::of(b"true"),
            Digest::of(b"forged"),
        );
        let lock = Lock {
            file: "pipeline.yaml".into(),
            seed: 1,
            overrides: vec![],
            stages: vec![(
                "table1".into(),
                LockStage {
                    kind: "k".into(),
                    version: 1,
                    code: None,
                    seed: Some(1),
                    params: Some(serde_json::json!({})),
                    inputs: BTreeMap::new(),
                    key: Some(key),
                    count: None,
                    items: None,
                    outputs: [("table".to_string(), out)].into(),
                },
            )],
        };
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let locked = LockedResults::from_store("pipeline.lock", &lock, &store);
        assert_eq!(locked.len(), 1);
        assert_eq!(
            locked.verdict(&key, &entry(&[("table", out)])),
            Verdict::Agrees
        );
        let Verdict::Disagrees(why) = locked.verdict(&key, &entry(&[("table", forged)])) else {
            panic!("a forged output was agreed to");
        };
        assert!(
            why.contains("`table`") && why.contains(&out.hex()[..12]),
            "{why}"
        );
        assert!(matches!(
            locked.verdict(&key, &entry(&[("other", out)])),
            Verdict::Disagrees(_)
        ));
        assert_eq!(
            locked.verdict(&Digest::of(b"new"), &entry(&[("table", forged)])),
            Verdict::Unknown
        );
        assert!(
            locked
                .accept(&key, &entry(&[("table", forged)]), &store)
                .is_err()
        );
    }
}
