//! What a set of locks refers to: every object (outputs, items and group objects) and
//! every run-cache key. The one walk behind `gc` (what to keep) and `push`/`pull` (what to
//! transfer).

use super::lock::{GroupRecord, ItemsRecord, Lock, LockStage, is_group};
use crate::base::canonical::Digest;
use serde::Deserialize;
use serde::de::{DeserializeOwned, IgnoredAny};
use std::borrow::Cow;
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
        let mut groups = Vec::new();
        let blocks = blocks(name, lock, items_object, &mut r.unresolved, &mut groups);
        for (stage, d) in groups {
            r.objects.insert(d);
            r.items.insert(d);
            r.names
                .entry(d)
                .or_insert_with(|| format!("{stage} (group)"));
        }
        for (stage, st) in &blocks {
            if let Some(items) = st.items {
                r.objects.insert(items);
                r.items.insert(items);
                r.names
                    .entry(items)
                    .or_insert_with(|| format!("{stage} (items)"));
                let Some(detail) = items_record::<ItemsRecord>(
                    (name, stage, items),
                    items_object,
                    &mut r.unresolved,
                ) else {
                    continue;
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
                    r.names.entry(k).or_insert_with(|| stage.to_string());
                    r.runs.insert(k, st.outputs.clone());
                }
            }
        }
    }
    r
}

/// Cache key → the outputs one lock (file name `name`) records for it, and the items or
/// group objects that could not be read: [`referenced`]'s `runs` and `unresolved` for that
/// lock alone, without naming every object (what a run checks cache entries against).
pub fn locked_runs(
    name: &str,
    lock: &Lock,
    items_object: &mut dyn FnMut(&Digest) -> Result<Vec<u8>, String>,
) -> (BTreeMap<Digest, BTreeMap<String, Digest>>, Vec<String>) {
    let mut runs = BTreeMap::new();
    let mut unresolved = Vec::new();
    let blocks = blocks(name, lock, items_object, &mut unresolved, &mut Vec::new());
    for (stage, st) in &blocks {
        if let Some(items) = st.items {
            let detail =
                items_record::<ItemOutputs>((name, stage, items), items_object, &mut unresolved);
            for rec in detail.into_iter().flat_map(|d| d.items) {
                runs.insert(rec.key, rec.outputs);
            }
        } else if let Some(k) = st.key {
            runs.insert(k, st.outputs.clone());
        }
    }
    (runs, unresolved)
}

/// A lock's blocks, in order, with each sweep group's block replaced by its member stages'
/// blocks read from the group's object (a group block stands for them); `groups` receives
/// each group block's name and object, and a group object that cannot be read is noted in
/// `unresolved` (its members are then missing).
fn blocks<'l>(
    name: &str,
    lock: &'l Lock,
    items_object: &mut dyn FnMut(&Digest) -> Result<Vec<u8>, String>,
    unresolved: &mut Vec<String>,
    groups: &mut Vec<(&'l str, Digest)>,
) -> Vec<(Cow<'l, str>, Cow<'l, LockStage>)> {
    let mut blocks = Vec::new();
    for (stage, st) in &lock.stages {
        if !is_group(stage) {
            blocks.push((Cow::Borrowed(stage.as_str()), Cow::Borrowed(st)));
            continue;
        }
        let Some(d) = st.items else { continue };
        groups.push((stage, d));
        match items_object(&d).and_then(|b| {
            serde_json::from_slice::<GroupRecord>(&b)
                .map_err(|e| format!("not a sweep group record: {e}"))
        }) {
            Ok(g) => blocks.extend(
                g.stages
                    .into_iter()
                    .map(|(n, b)| (Cow::Owned(n), Cow::Owned(b))),
            ),
            Err(why) => unresolved.push(format!(
                "{name}: sweep group `{stage}`: object {}: {why}",
                &d.hex()[..12]
            )),
        }
    }
    blocks
}

/// The items object `items` of stage `stage` in lock `name`, read as `T` (None, and noted in
/// `unresolved`, when it cannot be read or is not an items record).
fn items_record<T: DeserializeOwned>(
    (name, stage, items): (&str, &str, Digest),
    items_object: &mut dyn FnMut(&Digest) -> Result<Vec<u8>, String>,
    unresolved: &mut Vec<String>,
) -> Option<T> {
    let detail = items_object(&items).and_then(|b| {
        serde_json::from_slice::<T>(&b).map_err(|e| format!("not an items record: {e}"))
    });
    match detail {
        Ok(d) => Some(d),
        Err(why) => {
            unresolved.push(format!(
                "{name}: stage `{stage}`: items object {}: {why}",
                &items.hex()[..12]
            ));
            None
        }
    }
}

/// An [`ItemsRecord`] read for its instances' keys and outputs: the same fields, of the same
/// types, so that it accepts exactly the objects `ItemsRecord` does, but each instance's
/// params (any JSON value) are skipped rather than built.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // read to check them as `ItemsRecord` does
struct ItemOutputs {
    items: Vec<InstanceOutputs>,
    kind: String,
    stage: String,
    version: u32,
}

/// An [`InstanceRecord`](super::lock::InstanceRecord) read for its key and outputs.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // read to check them as `InstanceRecord` does
struct InstanceOutputs {
    inputs: BTreeMap<String, Digest>,
    key: Digest,
    label: String,
    outputs: BTreeMap<String, Digest>,
    params: IgnoredAny,
    seed: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::lock::InstanceRecord;
    use serde_json::json;

    fn d(s: &str) -> Digest {
        Digest::of(s.as_bytes())
    }

    fn block(key: Option<Digest>, items: Option<Digest>, outputs: &[(&str, Digest)]) -> LockStage {
        LockStage {
            kind: "k".into(),
            version: 1,
            code: None,
            seed: Some(1),
            params: Some(json!({})),
            inputs: BTreeMap::new(),
            key,
            count: items.map(|_| 2),
            items,
            outputs: outputs.iter().map(|(n, d)| (n.to_string(), *d)).collect(),
        }
    }

    fn record(label: &str) -> InstanceRecord {
        InstanceRecord {
            inputs: [("x".to_string(), d("in"))].into(),
            key: d(&format!("key {label}")),
            label: label.into(),
            outputs: [("out".to_string(), d(&format!("out {label}")))].into(),
            params: json!({"nested": {"a": [1, 2.5, null, "\u{e9}"]}, "label": label}),
            seed: 3,
        }
    }

    #[test]
    fn locked_runs_are_the_runs_and_unresolved_of_referenced() {
        let items = ItemsRecord {
            items: vec![record("m[i=0]"), record("m[i=1]")],
            kind: "k".into(),
            stage: "m".into(),
            version: 1,
        }
        .to_bytes();
        let member_items = ItemsRecord {
            items: vec![record("s/a/m[i=0]")],
            kind: "k".into(),
            stage: "s/a/m".into(),
            version: 1,
        }
        .to_bytes();
        let group = GroupRecord {
            group: "experiments.s".into(),
            stages: vec![
                (
                    "s/a/m".into(),
                    block(None, Some(Digest::of(&member_items)), &[]),
                ),
                (
                    "s/a/p".into(),
                    block(Some(d("kp")), None, &[("o", d("op"))]),
                ),
                (
                    "s/a/bad".into(),
                    block(None, Some(d("not an items record")), &[]),
                ),
            ],
        }
        .to_bytes();
        let lock = Lock {
            file: "pipeline.yaml".into(),
            seed: 1,
            overrides: vec![],
            stages: vec![
                (
                    "plain".into(),
                    block(Some(d("k1")), None, &[("o", d("o1"))]),
                ),
                ("m".into(), block(None, Some(Digest::of(&items)), &[])),
                ("gone".into(), block(None, Some(d("missing")), &[])),
                (
                    "experiments.s".into(),
                    block(None, Some(Digest::of(&group)), &[]),
                ),
            ],
        };
        let objects: BTreeMap<Digest, Vec<u8>> =
            [items, member_items, group, b"{\"items\": 3}".to_vec()]
                .into_iter()
                .map(|b| (Digest::of(&b), b))
                .chain([(d("not an items record"), b"{\"items\": 3}".to_vec())])
                .collect();
        let mut object = |k: &Digest| objects.get(k).cloned().ok_or_else(|| "absent".to_string());
        let all = referenced(&[("pipeline.lock".into(), lock.clone())], &mut object);
        let (runs, unresolved) = locked_runs("pipeline.lock", &lock, &mut object);
        assert_eq!(runs, all.runs);
        assert_eq!(unresolved, all.unresolved);
        // Both plain blocks, the two matrix instances and the member's: five keys; the
        // missing items object and the one that is no items record are unresolved.
        assert_eq!(runs.len(), 5);
        assert_eq!(runs[&d("key m[i=1]")]["out"], d("out m[i=1]"));
        assert_eq!(unresolved.len(), 2, "{unresolved:?}");
        assert!(
            unresolved[1].contains("not an items record"),
            "{unresolved:?}"
        );
    }
}
