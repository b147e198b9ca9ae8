//! What a set of locks refers to: every object (outputs, items and group objects) and
//! every run-cache key. The one walk behind `gc` (what to keep) and `push`/`pull` (what to
//! transfer).

use super::lock::{GroupRecord, ItemsRecord, Lock, LockStage, is_group};
use crate::base::canonical::Digest;
use std::collections::{BTreeMap, BTreeSet};

/// Every store object and run-cache key that some locks refer to: stage outputs, the items
/// objects of matrix stages and the objects of sweep groups, and every instance key and
/// output those name.
#[derive(Debug, Clone, Default)]
pub struct References {
    /// Every object (outputs and items objects).
    pub objects: BTreeSet<Digest>,
    /// The items and group objects among them (a puller needs these before it can see the
    /// rest; a group names items objects of its own, so a puller reads in rounds).
    pub items: BTreeSet<Digest>,
    /// Every run-cache key, with the outputs the lock records for it.
    pub runs: BTreeMap<Digest, BTreeMap<String, Digest>>,
    /// A name for every object and key, for messages: `stage.output`, `label.output`, `label`.
    pub names: BTreeMap<Digest, String>,
    /// Items objects that could not be read, as `lock: stage: why`; what they name is missing
    /// above. gc refuses to work with any; a pull reports them.
    pub unresolved: Vec<String>,
}

/// The objects and run keys that `locks` (each with its file name, for messages) refer to.
/// `items_object` returns the bytes of an items object (from the local store, or for a pull
/// from the remote), or why it cannot.
pub fn referenced(
    locks: &[(String, Lock)],
    items_object: &mut dyn FnMut(&Digest) -> Result<Vec<u8>, String>,
) -> References {
    let mut r = References::default();
    for (name, lock) in locks {
        // A sweep group's block stands for its member stages' blocks, held in its object.
        let mut blocks: Vec<(String, LockStage)> = Vec::new();
        for (stage, st) in &lock.stages {
            if !is_group(stage) {
                blocks.push((stage.clone(), st.clone()));
                continue;
            }
            let Some(d) = st.items else { continue };
            r.objects.insert(d);
            r.items.insert(d);
            r.names
                .entry(d)
                .or_insert_with(|| format!("{stage} (group)"));
            match items_object(&d).and_then(|b| {
                serde_json::from_slice::<GroupRecord>(&b)
                    .map_err(|e| format!("not a sweep group record: {e}"))
            }) {
                Ok(g) => blocks.extend(g.stages),
                Err(why) => r.unresolved.push(format!(
                    "{name}: sweep group `{stage}`: object {}: {why}",
                    &d.hex()[..12]
                )),
            }
        }
        for (stage, st) in &blocks {
            if let Some(items) = st.items {
                r.objects.insert(items);
                r.items.insert(items);
                r.names
                    .entry(items)
                    .or_insert_with(|| format!("{stage} (items)"));
                let detail = items_object(&items).and_then(|b| {
                    serde_json::from_slice::<ItemsRecord>(&b)
                        .map_err(|e| format!("not an items record: {e}"))
                });
                let detail = match detail {
                    Ok(d) => d,
                    Err(why) => {
                        r.unresolved.push(format!(
                            "{name}: stage `{stage}`: items object {}: {why}",
                            &items.hex()[..12]
                        ));
                        continue;
                    }
                };
                for rec in detail.items {
                    for (o, d) in &rec.outputs {
                        r.objects.insert(*d);
                        r.names
                            .entry(*d)
                            .or_insert_with(|| format!("{}.{o}", rec.label));
                    }
                    r.names.entry(rec.key).or_insert_with(|| rec.label.clone());
                    r.runs.insert(rec.key, rec.outputs);
                }
            } else {
                for (o, d) in &st.outputs {
                    r.objects.insert(*d);
                    r.names.entry(*d).or_insert_with(|| format!("{stage}.{o}"));
                }
                if let Some(k) = st.key {
                    r.names.entry(k).or_insert_with(|| stage.clone());
                    r.runs.insert(k, st.outputs.clone());
                }
            }
        }
    }
    r
}
