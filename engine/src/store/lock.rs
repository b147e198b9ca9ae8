//! `pipeline.lock`: what the last run produced, one short block per stage, in stage order.
//!
//! A plain stage records its kind, version, seed, resolved params, input digests, cache key
//! and output digests. A matrix stage records only its instance count, one digest per output
//! (over all instances, in matrix order) and the digest of an *items* object in the store that
//! holds the per-instance detail, so the lock stays a few lines per stage however large the
//! sweep is, while `verify` can still name the first differing instance.
//!
//! The stages that sweep members bring into a plan (see `plan::sweep`) are kept the same
//! way: one block per sweep, `experiments.NAME`, with the number of member stages, a digest
//! over all their outputs and the digest of a *group* object in the store holding their
//! blocks. [`Lock::expand`] puts those blocks back in for the commands that need them.

use crate::base::canonical::{Digest, canonical_json};
use crate::base::names::{is_identifier, is_lock_block_name};
use crate::file::{OrderedMap, PipelineError, parse_yaml};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The first line of every lock the engine writes (how `gc` tells a pipeline lock from
/// other tools' `*.lock` files).
pub const LOCK_HEADER: &str =
    "# Written by `pipeline run`, checked by `pipeline verify`; do not edit by hand.";

pub const LOCK_VERSION: u32 = 1;

/// Everything about one executed instance that decides its cache key, plus its outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
// Fields in alphabetical order: serialized directly, this is already canonical JSON.
pub struct InstanceRecord {
    /// Input name → digest (an artifact's, or the list digest of a matrix stage's outputs).
    pub inputs: BTreeMap<String, Digest>,
    pub key: Digest,
    pub label: String,
    pub outputs: BTreeMap<String, Digest>,
    pub params: Value,
    pub seed: u64,
}

/// The items object of a matrix stage (stored as canonical JSON in the store).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
// Fields in alphabetical order, as for InstanceRecord.
pub struct ItemsRecord {
    pub items: Vec<InstanceRecord>,
    pub kind: String,
    pub stage: String,
    pub version: u32,
}

impl ItemsRecord {
    /// Canonical JSON bytes, written without the intermediate `Value` tree (which costs
    /// more than everything else on a no-op run of a large sweep); a test checks that they
    /// equal `canonical_json`.
    pub fn to_bytes(&self) -> Vec<u8> {
        let items: Vec<&InstanceRecord> = self.items.iter().collect();
        items_bytes(&self.stage, &self.kind, self.version, &items)
    }
}

/// [`ItemsRecord::to_bytes`] of the record of these fields, from borrowed instance records
/// (a run's lock need not copy every instance's params to write its items objects).
pub fn items_bytes(stage: &str, kind: &str, version: u32, items: &[&InstanceRecord]) -> Vec<u8> {
    // The fields of `ItemsRecord`, in its (alphabetical) order.
    #[derive(Serialize)]
    struct Borrowed<'a> {
        items: &'a [&'a InstanceRecord],
        kind: &'a str,
        stage: &'a str,
        version: u32,
    }
    let record = Borrowed {
        items,
        kind,
        stage,
        version,
    };
    let mut out = Vec::with_capacity(512 * items.len() + 64);
    // Serializing maps of strings and JSON values cannot fail.
    let _ = serde_json::to_writer(&mut out, &record);
    out.push(b'\n');
    out
}

/// One stage block of the lock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LockStage {
    pub kind: String,
    pub version: u32,
    /// The code the kind ran: component → digest prefix (see [`code_record`](super::key::code_record)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub code: Option<BTreeMap<String, String>>,
    #[serde(default)]
    pub seed: Option<u64>,
    #[serde(default)]
    pub params: Option<Value>,
    #[serde(default)]
    pub inputs: BTreeMap<String, Digest>,
    #[serde(default)]
    pub key: Option<Digest>,
    /// Matrix stages: number of instances.
    #[serde(default)]
    pub count: Option<usize>,
    /// Matrix stages: digest of the items object in the store.
    #[serde(default)]
    pub items: Option<Digest>,
    pub outputs: BTreeMap<String, Digest>,
}

impl LockStage {
    pub fn is_matrix(&self) -> bool {
        self.count.is_some()
    }
    /// The instance record of a plain stage.
    pub fn plain_record(&self, label: &str) -> Option<InstanceRecord> {
        Some(InstanceRecord {
            label: label.to_string(),
            key: self.key?,
            seed: self.seed?,
            params: self.params.clone()?,
            inputs: self.inputs.clone(),
            outputs: self.outputs.clone(),
        })
    }
}

/// The group object of a sweep's member stages (stored as canonical JSON in the store).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupRecord {
    /// `experiments.NAME`.
    pub group: String,
    /// The member stages' blocks, by their plan names (`NAME/MEMBER/STAGE`), in plan order.
    pub stages: Vec<(String, LockStage)>,
}

impl GroupRecord {
    pub fn to_bytes(&self) -> Vec<u8> {
        canonical_json(self).unwrap_or_default()
    }
    /// The digest over every output of every member stage, in order (the group block's
    /// `outputs.all`).
    pub fn outputs_digest(&self) -> Digest {
        let all: Vec<Digest> = self
            .stages
            .iter()
            .flat_map(|(_, st)| st.outputs.values().copied())
            .collect();
        Digest::of_list(&all)
    }
    /// The block that stands for this group in the lock, once its object is stored under
    /// `items`.
    pub fn block(&self, items: Digest) -> LockStage {
        LockStage {
            kind: GROUP_KIND.to_string(),
            version: 1,
            code: None,
            seed: None,
            params: None,
            inputs: BTreeMap::new(),
            key: None,
            count: Some(self.stages.len()),
            items: Some(items),
            outputs: [("all".to_string(), self.outputs_digest())].into(),
        }
    }
}

/// The `kind` of a group block.
pub const GROUP_KIND: &str = "sweep";

/// Whether a lock block name is a sweep group (`experiments.NAME`), not a stage.
pub fn is_group(name: &str) -> bool {
    name.starts_with("experiments.")
}

/// The whole lock.
#[derive(Debug, Clone, PartialEq)]
pub struct Lock {
    pub file: String,
    pub seed: u64,
    pub overrides: Vec<String>,
    pub stages: Vec<(String, LockStage)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLock {
    version: u32,
    file: String,
    seed: u64,
    #[serde(default)]
    overrides: Vec<String>,
    #[serde(default)]
    stages: OrderedMap<LockStage>,
}

impl Lock {
    pub fn stage(&self, name: &str) -> Option<&LockStage> {
        self.stages.iter().find(|(n, _)| n == name).map(|(_, s)| s)
    }

    /// The lock with every sweep group's member blocks appended after the group block (read
    /// from the store), and the names of the groups whose object is missing or unreadable.
    pub fn expand(&self, store: &super::Store) -> (Lock, Vec<String>) {
        let mut out = self.clone();
        let mut missing = Vec::new();
        for (name, st) in &self.stages {
            if !is_group(name) {
                continue;
            }
            let record = st
                .items
                .and_then(|d| store.get(&d).ok())
                .and_then(|b| serde_json::from_slice::<GroupRecord>(&b).ok());
            match record {
                Some(r) => out.stages.extend(r.stages),
                None => missing.push(name.clone()),
            }
        }
        (out, missing)
    }

    /// The stage blocks only (no group blocks).
    pub fn plain_stages(&self) -> impl Iterator<Item = &(String, LockStage)> {
        self.stages.iter().filter(|(n, _)| !is_group(n))
    }

    pub fn parse(text: &str, file: &str) -> Result<Lock, PipelineError> {
        let raw: RawLock = parse_yaml(text, file)?;
        if raw.version != LOCK_VERSION {
            return Err(PipelineError::new(
                file,
                None,
                format!(
                    "lock version {} is not supported (expected {LOCK_VERSION})",
                    raw.version
                ),
            ));
        }
        Ok(Lock {
            file: raw.file,
            seed: raw.seed,
            overrides: raw.overrides,
            stages: raw.stages.0.into_iter().map(|e| (e.key, e.value)).collect(),
        })
    }

    /// Whether every name the lock's text would hold raw is one the engine writes: block
    /// names [`is_lock_block_name`], input and output names identifiers. Everything else in
    /// the text is a JSON value. A name that is none of these (a newline from a forged
    /// run-cache entry would split the file) is an error naming it, escaped: the writer
    /// refuses, it never escapes silently.
    pub fn check_names(&self) -> Result<(), String> {
        for (name, st) in &self.stages {
            if !is_lock_block_name(name) {
                return Err(format!("stage name {name:?} is not a stage name"));
            }
            let bad = st
                .inputs
                .keys()
                .map(|k| ("input", k))
                .chain(st.outputs.keys().map(|k| ("output", k)))
                .find(|(_, k)| !is_identifier(k));
            if let Some((what, k)) = bad {
                return Err(format!(
                    "stage `{name}`: {what} name {k:?} is not an identifier"
                ));
            }
        }
        Ok(())
    }

    /// The lock's text: stable order, one block per stage, JSON flow values.
    pub fn render(&self) -> String {
        let json = |v: &Value| serde_json::to_string(v).unwrap_or_else(|_| "null".into());
        let mut s = String::new();
        let _ = writeln!(s, "{LOCK_HEADER}");
        let _ = writeln!(s, "version: {LOCK_VERSION}");
        let _ = writeln!(s, "file: {}", json(&Value::String(self.file.clone())));
        let _ = writeln!(s, "seed: {}", self.seed);
        let overrides: Vec<Value> = self.overrides.iter().cloned().map(Value::String).collect();
        let _ = writeln!(s, "overrides: {}", json(&Value::Array(overrides)));
        if self.stages.is_empty() {
            let _ = writeln!(s, "stages: {{}}");
        } else {
            let _ = writeln!(s, "stages:");
        }
        for (name, st) in &self.stages {
            let _ = writeln!(s, "  {name}:");
            let _ = writeln!(s, "    kind: {}", json(&Value::String(st.kind.clone())));
            let _ = writeln!(s, "    version: {}", st.version);
            if let Some(code) = &st.code {
                let _ = writeln!(
                    s,
                    "    code: {}",
                    serde_json::to_string(code).unwrap_or_else(|_| "{}".into())
                );
            }
            if let Some(c) = st.count {
                let _ = writeln!(s, "    count: {c}");
            }
            if let Some(i) = st.items {
                let _ = writeln!(s, "    items: {i}");
            }
            if let Some(seed) = st.seed {
                let _ = writeln!(s, "    seed: {seed}");
            }
            if let Some(p) = &st.params {
                let _ = writeln!(s, "    params: {}", json(p));
            }
            if !st.inputs.is_empty() {
                let _ = writeln!(s, "    inputs:");
                for (k, d) in &st.inputs {
                    let _ = writeln!(s, "      {k}: {d}");
                }
            }
            if let Some(k) = st.key {
                let _ = writeln!(s, "    key: {k}");
            }
            let _ = writeln!(s, "    outputs:");
            for (k, d) in &st.outputs {
                let _ = writeln!(s, "      {k}: {d}");
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn d(s: &str) -> Digest {
        Digest::of(s.as_bytes())
    }

    fn sample() -> Lock {
        Lock {
            file: "pipeline.yaml".into(),
            seed: 2007,
            overrides: vec!["params.eta=10".into()],
            stages: vec![
                (
                    "learn".into(),
                    LockStage {
                        kind: "learn_affordances".into(),
                        version: 3,
                        code: Some([("irl".to_string(), "0123456789ab".to_string())].into()),
                        seed: Some(42),
                        params: Some(
                            json!({"eta": 5, "name": "a \"quoted\" string", "xs": [0.1, 1e-9]}),
                        ),
                        inputs: [("trials".to_string(), d("t"))].into(),
                        key: Some(d("k")),
                        count: None,
                        items: None,
                        outputs: [
                            ("model".to_string(), d("m")),
                            ("table".to_string(), d("t2")),
                        ]
                        .into(),
                    },
                ),
                (
                    "fig9_trial".into(),
                    LockStage {
                        kind: "birl_trial".into(),
                        version: 1,
                        code: None,
                        seed: None,
                        params: None,
                        inputs: BTreeMap::new(),
                        key: None,
                        count: Some(1100),
                        items: Some(d("items")),
                        outputs: [("result".to_string(), d("r"))].into(),
                    },
                ),
            ],
        }
    }

    #[test]
    fn render_parse_round_trip() {
        let lock = sample();
        let text = lock.render();
        assert_eq!(Lock::parse(&text, "pipeline.lock").unwrap(), lock);
        // Short: a matrix stage of 1100 instances takes a handful of lines.
        assert!(text.lines().count() < 30, "{text}");
    }

    #[test]
    fn names_that_would_break_the_text_are_refused() {
        assert_eq!(sample().check_names(), Ok(()));
        let mut lock = sample();
        lock.stages[0]
            .1
            .outputs
            .insert("table\nreport:".into(), d("x"));
        let e = lock.check_names().unwrap_err();
        assert!(e.contains("`learn`") && e.contains("\\n"), "{e}");
        let mut lock = sample();
        lock.stages[1].0 = "fig9 trial".into();
        assert!(lock.check_names().is_err());
    }

    #[test]
    fn items_bytes_are_canonical_json() {
        let r = |label: &str| InstanceRecord {
            inputs: [("b".to_string(), d("x")), ("a".to_string(), d("y"))].into(),
            key: d(label),
            label: label.into(),
            outputs: [("z".to_string(), d("o")), ("m".to_string(), d("p"))].into(),
            params: json!({"zeta": [1, 2.5], "alpha": {"y": null, "b": "s"}}),
            seed: 7,
        };
        let items = ItemsRecord {
            items: vec![r("s[t=1]"), r("s[t=2]")],
            kind: "k".into(),
            stage: "s".into(),
            version: 3,
        };
        assert_eq!(items.to_bytes(), canonical_json(&items).unwrap());
    }
}
