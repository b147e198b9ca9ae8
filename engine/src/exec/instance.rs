//! Running one stage instance: the single code path behind every executor.
//!
//! An [`InstanceSpec`] says everything an execution needs (kind, label, seed, resolved
//! params, cache key, and each input's items as store objects or files with their expected
//! digests); it is serializable, so a SLURM job receives exactly what a local thread does.
//! [`run_instance`] loads the inputs (re-hashing every byte), runs the kind, stores the outputs
//! with the store's atomic writes and then writes the run-cache entry, in that order: an
//! entry only ever names complete objects, so the entry is the completion signal. A failure
//! writes nothing of the instance's own.

use super::executor::{ItemRef, Job, Produced};
use super::objects::VerifiedObjects;
use crate::base::canonical::Digest;
use crate::base::scratch::ScratchPool;
use crate::kind::StageKind;
use crate::kind::context::{InputData, StageContext, StageOutputs};
use crate::kind::memo::DecodeCache;
use crate::plan::{Plan, Source};
use crate::store::key::cache_key;
use crate::store::runs::RunEntry;
use crate::store::{Store, StoreError};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;

/// Everything one execution of an instance needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceSpec {
    pub kind: String,
    pub version: u32,
    /// "fig9_trial[error_rate=0.1,trial=7]".
    pub label: String,
    pub seed: u64,
    /// Fully resolved params.
    pub params: serde_json::Value,
    pub key: Digest,
    /// Connected inputs, in the kind's declaration order.
    pub inputs: Vec<InputItems>,
}

/// One connected input: where its items come from, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputItems {
    pub name: String,
    /// The sources as written ("discretize.trials", a file path), for messages.
    pub source: String,
    pub items: Vec<Item>,
    /// A file name per item (see [`InputData::names`]).
    #[serde(default)]
    pub names: Vec<String>,
    /// How the items make the input's digest in the cache key, one entry per source in
    /// order: `None`, one item whose digest is the source's (a file, a plain stage's output);
    /// `Some(n)`, n items whose list digest is the source's (a matrix stage's outputs). With
    /// it a worker recomputes the key from the spec ([`InstanceSpec::recomputed_key`]).
    pub shape: Vec<Option<usize>>,
}

/// One item of an input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Item {
    /// A store object.
    Object { digest: Digest },
    /// A file: its absolute path, the path as written, and the digest the run hashed.
    File {
        path: PathBuf,
        text: String,
        digest: Digest,
    },
}

/// Why an instance did not produce its outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    pub message: String,
    /// An input object was corrupt (it was quarantined; running again recomputes it).
    #[serde(default)]
    pub corrupt_input: bool,
}

impl Failure {
    fn new(message: impl Into<String>) -> Self {
        Failure {
            message: message.into(),
            corrupt_input: false,
        }
    }
}

impl InstanceSpec {
    /// The spec of a coordinator's job. A file item without a digest in `files` (which the
    /// coordinator filled for every file input of the run) gets the zero digest, which no
    /// file matches, so it fails as "changed during the run".
    pub fn of_job(plan: &Plan, files: &HashMap<PathBuf, Digest>, job: &Job) -> InstanceSpec {
        let inst = &plan.instances[job.inst];
        let kind = plan.stages[inst.stage].kind;
        let inputs = inst
            .inputs
            .iter()
            .map(|input| InputItems {
                name: input.name.clone(),
                source: plan.sources_text(&input.sources),
                names: plan.item_names(&input.sources),
                shape: input
                    .sources
                    .iter()
                    .map(|src| match src {
                        Source::Stage { stage, .. } if plan.stages[*stage].is_matrix() => {
                            Some(plan.stages[*stage].instances.len())
                        }
                        _ => None,
                    })
                    .collect(),
                items: job
                    .objects
                    .get(&input.name)
                    .map(Vec::as_slice)
                    .unwrap_or_default()
                    .iter()
                    .map(|item| match item {
                        ItemRef::Object(d) => Item::Object { digest: *d },
                        ItemRef::File(path, text) => Item::File {
                            path: path.clone(),
                            text: text.clone(),
                            digest: files.get(path).copied().unwrap_or(Digest([0; 32])),
                        },
                    })
                    .collect(),
            })
            .collect();
        InstanceSpec {
            kind: kind.name().to_string(),
            version: kind.version(),
            label: inst.label.clone(),
            seed: inst.seed,
            params: inst.params.clone(),
            key: job.key,
            inputs,
        }
    }
}

impl InstanceSpec {
    /// The cache key this spec describes, computed as the coordinator computes it (kind,
    /// version, `kind`'s code, params, seed, and each input's digest from its items and
    /// [`InputItems::shape`]). A worker runs an instance only if this equals [`Self::key`]:
    /// a job file edited while it waited could otherwise store another computation's result
    /// under the original key.
    pub fn recomputed_key(&self, kind: &dyn StageKind) -> Result<Digest, String> {
        let mut inputs = BTreeMap::new();
        for input in &self.inputs {
            let digests: Vec<Digest> = input.items.iter().map(Item::digest).collect();
            let mut rest = digests.as_slice();
            let mut per_source = Vec::with_capacity(input.shape.len());
            for group in &input.shape {
                let n = group.unwrap_or(1);
                if rest.len() < n {
                    return Err(format!(
                        "input `{}` has fewer items than its sources",
                        input.name
                    ));
                }
                let (these, after) = rest.split_at(n);
                rest = after;
                per_source.push(match group {
                    None => these[0],
                    Some(_) => Digest::of_list(these),
                });
            }
            if !rest.is_empty() {
                return Err(format!(
                    "input `{}` has more items than its sources",
                    input.name
                ));
            }
            // One source: its digest; a list of sources: the digest over theirs.
            let d = match per_source.as_slice() {
                [one] => *one,
                many => Digest::of_list(many),
            };
            inputs.insert(input.name.clone(), d);
        }
        Ok(cache_key(
            kind.name(),
            kind.version(),
            kind.code(),
            &self.params,
            self.seed,
            &inputs,
        ))
    }
}

impl Item {
    /// The digest the run recorded for this item.
    pub fn digest(&self) -> Digest {
        match self {
            Item::Object { digest } | Item::File { digest, .. } => *digest,
        }
    }
}

/// Loads the inputs of `spec`, runs `kind`, stores the outputs and then the run-cache entry.
pub fn run_instance(
    kind: &dyn StageKind,
    spec: &InstanceSpec,
    store: &Store,
) -> Result<Produced, Failure> {
    run_instance_with(kind, spec, store, Shared::default())
}

/// What an executor lends the instances it runs: the run's cache of decoded inputs (see
/// [`crate::kind::memo`]), the scratch directories of its worker (see
/// [`crate::base::scratch`]) and the input objects the run has read and verified (see
/// [`super::objects`]). Without them each instance decodes, makes and reads its own.
#[derive(Clone, Copy, Default)]
pub struct Shared<'a> {
    pub decode_cache: Option<&'a DecodeCache>,
    pub scratch: Option<&'a ScratchPool>,
    pub objects: Option<&'a VerifiedObjects>,
    /// A stage of the run reads this instance's outputs: once stored, their bytes (which
    /// the store hashed to their digests as it took them) join `objects`, so the readers do
    /// not read each back from the store and hash it again.
    pub keep_outputs: bool,
}

/// [`run_instance`] with what the executor shares between instances.
pub fn run_instance_with(
    kind: &dyn StageKind,
    spec: &InstanceSpec,
    store: &Store,
    shared: Shared<'_>,
) -> Result<Produced, Failure> {
    if kind.name() != spec.kind || kind.version() != spec.version {
        return Err(Failure::new(format!(
            "this pipeline binary has kind `{}` version {}, the instance needs `{}` version {} \
             (run every node with the same build of pipeline)",
            kind.name(),
            kind.version(),
            spec.kind,
            spec.version
        )));
    }
    let start = std::time::Instant::now();
    let data = load_inputs(kind, spec, store, shared.objects)?;
    let mut ctx = StageContext::new(kind, &spec.label, spec.seed, &spec.params, &data);
    if let Some(cache) = shared.decode_cache {
        ctx = ctx.with_decode_cache(cache);
    }
    if let Some(pool) = shared.scratch {
        ctx = ctx.with_scratch_pool(pool);
    }
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| kind.run(&mut ctx)));
    match r {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(Failure::new(e.to_string())),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            return Err(Failure::new(format!("stage panicked: {msg}")));
        }
    }
    let produced = ctx.finish().map_err(|e| Failure::new(e.to_string()))?;
    let computed_ms = start.elapsed().as_secs_f64() * 1000.0;
    let objects = shared.objects.filter(|_| shared.keep_outputs);
    store_outputs(kind, spec, store, produced, computed_ms, objects)
}

/// Every input's items, read and checked: a file must still hash to the digest the run
/// recorded, an object is re-hashed by the store (a corrupt one is flagged). The program a
/// kind runs ([`crate::kind::InputSpec::program`]) is only checked, through the stat cache
/// (re-hashed when its stat identity changed), and handed over empty: the kind runs it by
/// its path and never reads its bytes, so every instance need not read and copy the same
/// interpreter. An object this run has already read and verified comes from `objects`.
fn load_inputs(
    kind: &dyn StageKind,
    spec: &InstanceSpec,
    store: &Store,
    objects: Option<&VerifiedObjects>,
) -> Result<BTreeMap<String, InputData>, Failure> {
    let mut data: BTreeMap<String, InputData> = BTreeMap::new();
    for input in &spec.inputs {
        let program = kind
            .inputs()
            .iter()
            .any(|s| s.name == input.name && s.program);
        let mut items: Vec<Arc<[u8]>> = Vec::with_capacity(input.items.len());
        // The digest of each item's bytes as handed over: a loaded item's is the one it was
        // checked against, a program's (handed over empty) that of no bytes.
        let mut digests: Vec<Digest> = Vec::with_capacity(input.items.len());
        for item in &input.items {
            let (bytes, digest) = match item {
                Item::File { path, text, digest } if program => {
                    check_program(input, path, text, digest, store)?;
                    (Arc::from(&[][..]), Digest::of(&[]))
                }
                Item::Object { digest } => (load_object(input, digest, store, objects)?, *digest),
                Item::File { digest, .. } => (Arc::from(load_item(input, item, store)?), *digest),
            };
            items.push(bytes);
            digests.push(digest);
        }
        data.insert(
            input.name.clone(),
            InputData {
                source: input.source.clone(),
                items,
                names: input.names.clone(),
                digests,
            },
        );
    }
    Ok(data)
}

/// A program input still has the digest the run recorded (its stat identity as the stat
/// cache knew it, or its bytes hashed again).
fn check_program(
    input: &InputItems,
    path: &std::path::Path,
    text: &str,
    digest: &Digest,
    store: &Store,
) -> Result<(), Failure> {
    // One stat when the stat cache knows the file as it is (hash_file asks twice: whether
    // it is a directory, then its identity).
    if store.known_stat(path, digest).is_some() {
        return Ok(());
    }
    let d = store.hash_file(path).map_err(|e| {
        Failure::new(format!(
            "input `{}`: cannot read `{text}` ({}): {e}",
            input.name,
            path.display()
        ))
    })?;
    if d != *digest {
        return Err(Failure::new(format!(
            "input `{}`: file `{text}` changed during the run; run again",
            input.name
        )));
    }
    Ok(())
}

/// An object's bytes: the ones this run already verified (`objects`), or read from the store
/// and re-hashed (and then kept for the instances after).
fn load_object(
    input: &InputItems,
    digest: &Digest,
    store: &Store,
    objects: Option<&VerifiedObjects>,
) -> Result<Arc<[u8]>, Failure> {
    if let Some(bytes) = objects.and_then(|o| o.get(digest)) {
        return Ok(bytes);
    }
    let item = Item::Object { digest: *digest };
    let bytes: Arc<[u8]> = Arc::from(load_item(input, &item, store)?);
    if let Some(o) = objects {
        o.keep_verified(*digest, &bytes);
    }
    Ok(bytes)
}

fn load_item(input: &InputItems, item: &Item, store: &Store) -> Result<Vec<u8>, Failure> {
    match item {
        Item::File { path, text, digest } => {
            let bytes = crate::store::tree::read_input(path).map_err(|e| {
                Failure::new(format!(
                    "input `{}`: cannot read `{text}` ({}): {e}",
                    input.name,
                    path.display()
                ))
            })?;
            if Digest::of(&bytes) != *digest {
                return Err(Failure::new(format!(
                    "input `{}`: file `{text}` changed during the run; run again",
                    input.name
                )));
            }
            Ok(bytes)
        }
        Item::Object { digest } => store.get(digest).map_err(|e| Failure {
            corrupt_input: matches!(e, StoreError::Corrupt { .. }),
            message: format!(
                "input `{}` ({}): {e}; run again to recompute it",
                input.name, input.source
            ),
        }),
    }
}

/// Stores the outputs, then the run-cache entry that names them (in that order: an entry
/// only ever names complete objects) and records how long computing them took. An entry
/// the store already holds with the same result (a forced rerun that reproduced it) is left
/// as it is, with the time of the execution that first produced it: replacing it would say
/// nothing new, and on ext4 a file renamed over another costs the writeback of the new one
/// and the freeing of the old (in a forced 200-stage run, more than the rest of the store's
/// writes together).
fn store_outputs(
    kind: &dyn StageKind,
    spec: &InstanceSpec,
    store: &Store,
    produced: StageOutputs,
    computed_ms: f64,
    keep: Option<&VerifiedObjects>,
) -> Result<Produced, Failure> {
    let mut outputs = BTreeMap::new();
    for (name, bytes) in &produced.outputs {
        let d = store
            .put(bytes)
            .map_err(|e| Failure::new(format!("storing output `{name}`: {e}")))?;
        // `put` hashed these very bytes to `d` and left the object in the store: they are
        // what a verified read of it gives.
        if let Some(objects) = keep
            && bytes.len() <= super::objects::MAX_OBJECT_BYTES
        {
            objects.keep_verified(d, &std::sync::Arc::from(bytes.as_slice()));
        }
        outputs.insert(name.clone(), d);
    }
    let entry = RunEntry {
        kind: kind.name().to_string(),
        version: kind.version(),
        label: spec.label.clone(),
        outputs: outputs.clone(),
        metrics: produced.metrics.clone(),
        computed_ms: Some(computed_ms),
    };
    if !store
        .run_entry(&spec.key)
        .is_some_and(|held| same_result(&held, &entry))
    {
        store
            .put_run_entry(&spec.key, &entry)
            .map_err(|e| Failure::new(format!("writing run-cache entry: {e}")))?;
    }
    Ok(Produced {
        outputs,
        metrics: produced.metrics,
        log: produced.log,
    })
}

/// Whether two run-cache entries record the same result: the same kind, version, label,
/// outputs and metrics (bit for bit), whatever their times.
fn same_result(held: &RunEntry, new: &RunEntry) -> bool {
    held.kind == new.kind
        && held.version == new.version
        && held.label == new.label
        && held.outputs == new.outputs
        && held.metrics.len() == new.metrics.len()
        && held
            .metrics
            .iter()
            .zip(&new.metrics)
            .all(|((k1, v1), (k2, v2))| k1 == k2 && v1.to_bits() == v2.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinds::builtin::{Fail, RandomVector};

    fn spec(kind: &str, params: serde_json::Value, inputs: Vec<InputItems>) -> InstanceSpec {
        InstanceSpec {
            kind: kind.into(),
            version: 1,
            label: "s".into(),
            seed: 7,
            params,
            key: Digest::of(kind.as_bytes()),
            inputs,
        }
    }

    #[test]
    fn a_spec_survives_json_and_runs_to_the_same_entry() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let offset = store.put(b"[1.0,2.0]\n").unwrap();
        let s = spec(
            "random_vector",
            serde_json::json!({"n": 2, "scale": 0.1}),
            vec![InputItems {
                name: "offset".into(),
                source: "base.vector".into(),
                items: vec![Item::Object { digest: offset }],
                names: Vec::new(),
                shape: vec![None],
            }],
        );
        let back: InstanceSpec = serde_json::from_slice(&serde_json::to_vec(&s).unwrap()).unwrap();
        assert_eq!(back, s);
        let a = run_instance(&RandomVector, &s, &store).unwrap();
        let b = run_instance(&RandomVector, &back, &store).unwrap();
        assert_eq!(a, b);
        let entry = store.run_entry(&s.key).unwrap();
        assert_eq!(entry.outputs, a.outputs);
        let v: Vec<f64> =
            serde_json::from_slice(&store.get(&a.outputs["vector"]).unwrap()).unwrap();
        assert!(
            v[0] > 0.8 && v[0] < 1.2 && v[1] > 1.8 && v[1] < 2.2,
            "{v:?}"
        );
    }

    #[test]
    fn a_failure_writes_no_entry_and_a_changed_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("store"));
        let s = spec("fail", serde_json::json!({"message": "no"}), vec![]);
        let e = run_instance(&Fail, &s, &store).unwrap_err();
        assert_eq!(e.message, "no");
        assert!(store.run_entry(&s.key).is_none());
        let file = dir.path().join("offset.json");
        std::fs::write(&file, "[1, 2]").unwrap();
        let s = spec(
            "random_vector",
            serde_json::json!({"n": 2}),
            vec![InputItems {
                name: "offset".into(),
                source: "data/offset.json".into(),
                items: vec![Item::File {
                    path: file,
                    text: "data/offset.json".into(),
                    digest: Digest::of(b"[1, 3]"),
                }],
                names: Vec::new(),
                shape: vec![None],
            }],
        );
        let e = run_instance(&RandomVector, &s, &store).unwrap_err();
        assert!(e.message.contains("changed during the run"), "{e:?}");
        let e = run_instance(&Fail, &s, &store).unwrap_err();
        assert!(
            e.message
                .contains("version 1, the instance needs `random_vector`"),
            "{e:?}"
        );
    }

    #[test]
    fn the_key_is_recomputed_from_the_spec_and_any_edit_changes_it() {
        let (a, b, c) = (Digest::of(b"a"), Digest::of(b"b"), Digest::of(b"c"));
        let object = |digest| Item::Object { digest };
        let mut s = spec(
            "random_vector",
            serde_json::json!({"n": 2}),
            vec![InputItems {
                name: "offset".into(),
                source: "m.vector, base.vector".into(),
                items: vec![object(a), object(b), object(c)],
                names: Vec::new(),
                // A matrix stage of two instances, then a plain stage.
                shape: vec![Some(2), None],
            }],
        );
        let inputs: BTreeMap<String, Digest> = [(
            "offset".to_string(),
            Digest::of_list(&[Digest::of_list(&[a, b]), c]),
        )]
        .into();
        let expected = cache_key(
            "random_vector",
            1,
            RandomVector.code(),
            &serde_json::json!({"n": 2}),
            7,
            &inputs,
        );
        assert_eq!(s.recomputed_key(&RandomVector).unwrap(), expected);
        s.params = serde_json::json!({"n": 3});
        assert_ne!(s.recomputed_key(&RandomVector).unwrap(), expected);
        s.params = serde_json::json!({"n": 2});
        s.seed = 8;
        assert_ne!(s.recomputed_key(&RandomVector).unwrap(), expected);
        s.seed = 7;
        s.inputs[0].items.swap(0, 2);
        assert_ne!(s.recomputed_key(&RandomVector).unwrap(), expected);
        s.inputs[0].shape = vec![Some(2)];
        let e = s.recomputed_key(&RandomVector).unwrap_err();
        assert!(e.contains("more items than its sources"), "{e}");
        s.inputs[0].shape = vec![Some(4)];
        assert!(s.recomputed_key(&RandomVector).is_err());
    }

    #[test]
    fn an_entry_holding_the_same_result_is_not_written_again() {
        use std::os::unix::fs::MetadataExt;
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let s = spec("random_vector", serde_json::json!({"n": 2}), vec![]);
        let first = run_instance(&RandomVector, &s, &store).unwrap();
        let path = store.run_path(&s.key);
        let (bytes, inode) = (
            std::fs::read(&path).unwrap(),
            std::fs::metadata(&path).unwrap().ino(),
        );
        // A rerun reproduces the result: the entry stays the file it was, its time included.
        assert_eq!(run_instance(&RandomVector, &s, &store).unwrap(), first);
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        assert_eq!(std::fs::metadata(&path).unwrap().ino(), inode);
        // An entry that says anything else is replaced by what the execution produced.
        let held = store.run_entry(&s.key).unwrap();
        let other = |f: &dyn Fn(&mut RunEntry)| {
            let mut e = held.clone();
            f(&mut e);
            store.put_run_entry(&s.key, &e).unwrap();
            run_instance(&RandomVector, &s, &store).unwrap();
            let now = store.run_entry(&s.key).unwrap();
            assert!(same_result(&now, &held), "{now:?}");
            assert_ne!(now.computed_ms, Some(-1.0));
        };
        other(&|e| (e.label, e.computed_ms) = ("other".into(), Some(-1.0)));
        other(&|e| (e.version, e.computed_ms) = (2, Some(-1.0)));
        other(&|e| {
            e.metrics.insert("m".into(), -0.0);
            e.computed_ms = Some(-1.0);
        });
        other(&|e| {
            e.outputs.insert("vector".into(), Digest::of(b"x"));
            e.computed_ms = Some(-1.0);
        });
    }

    /// A one-number random vector offset by the object `d`.
    fn offset_by(d: Digest) -> InstanceSpec {
        spec(
            "random_vector",
            serde_json::json!({"n": 1}),
            vec![InputItems {
                name: "offset".into(),
                source: "a.vector".into(),
                items: vec![Item::Object { digest: d }],
                names: Vec::new(),
                shape: vec![None],
            }],
        )
    }

    #[test]
    fn a_corrupt_input_is_flagged() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let d = store.put(b"[1.0]\n").unwrap();
        std::fs::write(store.object_path(&d), b"[9.0]\n").unwrap();
        let e = run_instance(&RandomVector, &offset_by(d), &store).unwrap_err();
        assert!(e.corrupt_input, "{e:?}");
    }

    #[test]
    fn a_program_changed_since_it_was_hashed_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("store"));
        let program = dir.path().join("tool");
        std::fs::write(&program, b"#!/bin/sh\necho one\n").unwrap();
        let digest = store.hash_file(&program).unwrap();
        let input = InputItems {
            name: "program".into(),
            source: "tool".into(),
            items: Vec::new(),
            names: Vec::new(),
            shape: vec![None],
        };
        assert!(check_program(&input, &program, "tool", &digest, &store).is_ok());
        // Asked again with the file as it is: known, or hashed again, and the same.
        assert!(check_program(&input, &program, "tool", &digest, &store).is_ok());
        std::fs::write(&program, b"#!/bin/sh\necho two, longer\n").unwrap();
        let e = check_program(&input, &program, "tool", &digest, &store).unwrap_err();
        assert!(e.message.contains("changed during the run"), "{e:?}");
    }

    #[test]
    fn a_run_keeps_only_objects_it_verified() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let objects = VerifiedObjects::new();
        let shared = Shared {
            objects: Some(&objects),
            ..Shared::default()
        };
        // A corrupt object is not kept: every instance that reads it fails (the first finds
        // it corrupt and quarantines it, the next finds it missing).
        let bad = store.put(b"[1.0]\n").unwrap();
        std::fs::write(store.object_path(&bad), b"[9.0]\n").unwrap();
        let e = run_instance_with(&RandomVector, &offset_by(bad), &store, shared).unwrap_err();
        assert!(e.corrupt_input, "{e:?}");
        assert!(objects.get(&bad).is_none());
        assert!(run_instance_with(&RandomVector, &offset_by(bad), &store, shared).is_err());
        // A verified object is kept, and what the next instance gets is its digest's bytes
        // (not what is at its path now).
        let good = store.put(b"[2.0]\n").unwrap();
        let first = run_instance_with(&RandomVector, &offset_by(good), &store, shared).unwrap();
        assert_eq!(objects.get(&good).as_deref(), Some(&b"[2.0]\n"[..]));
        std::fs::write(store.object_path(&good), b"[7.0]\n").unwrap();
        let again = run_instance_with(&RandomVector, &offset_by(good), &store, shared).unwrap();
        assert_eq!(again, first);
        // Without the run's cache the object is read again, and found corrupt.
        let e = run_instance(&RandomVector, &offset_by(good), &store).unwrap_err();
        assert!(e.corrupt_input, "{e:?}");
    }

    #[test]
    fn outputs_kept_for_their_readers_are_the_stored_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let offset = store.put(b"[1.0]\n").unwrap();
        // Not asked to keep them: the outputs stay out of the run's objects.
        let objects = VerifiedObjects::new();
        let plain = Shared {
            objects: Some(&objects),
            ..Shared::default()
        };
        let p = run_instance_with(&RandomVector, &offset_by(offset), &store, plain).unwrap();
        let out = p.outputs["vector"];
        assert!(objects.get(&out).is_none());
        // Asked to: what is kept is what the store holds for the digest.
        let keeping = Shared {
            keep_outputs: true,
            ..plain
        };
        let again = run_instance_with(&RandomVector, &offset_by(offset), &store, keeping).unwrap();
        assert_eq!(again.outputs, p.outputs);
        let stored = store.get(&out).unwrap();
        assert_eq!(Digest::of(&stored), out);
        assert_eq!(objects.get(&out).as_deref(), Some(&stored[..]));
        // A reader of the output is given those bytes, not read back from the store (a
        // damaged copy there is not what it gets; without the run's objects it fails).
        let reader = run_instance_with(&RandomVector, &offset_by(out), &store, keeping).unwrap();
        std::fs::write(store.object_path(&out), b"[5.0]\n").unwrap();
        let after = run_instance_with(&RandomVector, &offset_by(out), &store, keeping).unwrap();
        assert_eq!(after, reader);
        assert!(
            run_instance(&RandomVector, &offset_by(out), &store)
                .unwrap_err()
                .corrupt_input
        );
    }
}
