//! The cache key of an instance, and how a lock records the code a kind ran.
//!
//! Key = BLAKE3 of the canonical JSON of `{scheme, kind, version, code, params, seed,
//! inputs}`. Changing it changes every key ever recorded; a golden test guards the scheme.

use crate::base::canonical::{Digest, canonical_json};
use serde_json::Value;
use std::cell::RefCell;
use std::collections::BTreeMap;

/// The cache key of an instance: BLAKE3 over canonical JSON of the kind, its version, the
/// digests of the code it runs, the resolved params, the derived seed and the input digests.
/// Changing this function changes every key ever recorded; the golden test below guards it.
pub fn cache_key(
    kind: &str,
    version: u32,
    code: &[(&str, &str)],
    params: &Value,
    seed: u64,
    inputs: &BTreeMap<String, Digest>,
) -> Digest {
    // The canonical JSON of {"scheme", "kind", "version", "code", "params", "seed",
    // "inputs"} (keys sorted, compact, a final newline). The document opens with the code,
    // the same for every instance of a kind: the hasher's state after `{"code":{..},` is
    // kept per code list and cloned, so an instance hashes only the rest, written into one
    // buffer and hashed in one update (the hasher's cost is per call, the serializer's
    // writes are a few bytes each). `cache_key_reference` builds the same bytes the slow
    // way, and a test holds the two equal.
    let mut h = code_prefix(code);
    let streamed = KEY_TAIL.with(|buf| {
        let mut buf = buf.borrow_mut();
        buf.clear();
        write_tail(&mut buf, kind, version, params, seed, inputs)?;
        h.update(&buf);
        if buf.capacity() > MAX_KEPT_TAIL {
            // A huge params value once need not keep its buffer for the rest of the process.
            *buf = Vec::new();
        }
        Ok::<(), serde_json::Error>(())
    });
    match streamed {
        Ok(()) => Digest(*h.finalize().as_bytes()),
        // Serializing a JSON value and string maps cannot fail; stay correct if it ever does.
        Err(_) => {
            let code: BTreeMap<&str, &str> = code.iter().copied().collect();
            cache_key_reference(kind, version, &code, params, seed, inputs)
        }
    }
}

thread_local! {
    /// The bytes of a key's document after its code, reused from key to key.
    static KEY_TAIL: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
    /// The hasher after `{"code":{..},` for the code lists seen on this thread (one per kind;
    /// compared by content, so a list is never mistaken for another that lived at its address).
    static CODE_PREFIXES: RefCell<Vec<CodePrefix>> = const { RefCell::new(Vec::new()) };
}

/// A code list as (component, digest) pairs, and the hasher after `{"code":{..},` for it.
type CodePrefix = (Vec<(String, String)>, blake3::Hasher);

/// The largest key-document buffer a thread keeps between keys.
const MAX_KEPT_TAIL: usize = 1 << 20;

/// How many code lists a thread keeps the hasher state of (the kinds a plan uses are fewer).
const MAX_CODE_PREFIXES: usize = 64;

/// A hasher that has hashed `{"code":CODE,` of the key document (CODE as sorted, compact JSON).
fn code_prefix(code: &[(&str, &str)]) -> blake3::Hasher {
    CODE_PREFIXES.with(|cache| {
        let mut cache = cache.borrow_mut();
        let same = |seen: &[(String, String)]| {
            seen.len() == code.len() && seen.iter().zip(code).all(|(a, b)| a.0 == b.0 && a.1 == b.1)
        };
        if let Some((_, h)) = cache.iter().find(|(seen, _)| same(seen)) {
            return h.clone();
        }
        let sorted: BTreeMap<&str, &str> = code.iter().copied().collect();
        let mut bytes = b"{\"code\":".to_vec();
        // A map of strings always serializes.
        let _ = serde_json::to_writer(&mut bytes, &sorted);
        bytes.push(b',');
        let mut h = blake3::Hasher::new();
        h.update(&bytes);
        if cache.len() >= MAX_CODE_PREFIXES {
            cache.clear();
        }
        let owned = code
            .iter()
            .map(|(c, d)| (c.to_string(), d.to_string()))
            .collect();
        cache.push((owned, h.clone()));
        h
    })
}

/// The key document after `{"code":{..},`: inputs, kind, params, scheme, seed, version.
fn write_tail(
    buf: &mut Vec<u8>,
    kind: &str,
    version: u32,
    params: &Value,
    seed: u64,
    inputs: &BTreeMap<String, Digest>,
) -> Result<(), serde_json::Error> {
    use std::io::Write;
    buf.extend_from_slice(b"\"inputs\":");
    serde_json::to_writer(&mut *buf, inputs)?;
    buf.extend_from_slice(b",\"kind\":");
    serde_json::to_writer(&mut *buf, kind)?;
    buf.extend_from_slice(b",\"params\":");
    serde_json::to_writer(&mut *buf, params)?;
    writeln!(
        buf,
        ",\"scheme\":\"pipeline cache key v2\",\"seed\":{seed},\"version\":{version}}}"
    )
    .map_err(serde_json::Error::io)
}

/// [`cache_key`] built through a `serde_json::Value` tree and [`canonical_json`]: the
/// definition of the key's bytes.
fn cache_key_reference(
    kind: &str,
    version: u32,
    code: &BTreeMap<&str, &str>,
    params: &Value,
    seed: u64,
    inputs: &BTreeMap<String, Digest>,
) -> Digest {
    let doc = serde_json::json!({
        "scheme": "pipeline cache key v2",
        "kind": kind,
        "version": version,
        "code": code,
        "params": params,
        "seed": seed,
        "inputs": inputs,
    });
    Digest::of(&canonical_json(&doc).unwrap_or_default())
}

/// How a lock block records a kind's code: each component with the first 12 hex digits of
/// its digest (enough to say which changed; the key holds the whole digests).
pub fn code_record(code: &[(&str, &str)]) -> Option<BTreeMap<String, String>> {
    (!code.is_empty()).then(|| {
        code.iter()
            .map(|(c, d)| (c.to_string(), d.chars().take(12).collect()))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn d(s: &str) -> Digest {
        Digest::of(s.as_bytes())
    }

    #[test]
    fn streamed_cache_key_equals_the_canonical_json_definition() {
        let inputs: BTreeMap<String, Digest> =
            [("b".to_string(), d("1")), ("a \"q\"".to_string(), d("2"))].into();
        let params = [
            json!({}),
            json!({"eta": 3, "gamma": 0.9, "nested": {"z": [1, 2.5e-300, null], "a": "\u{e9}\n\u{1}"}}),
            json!({"k": {"Contact": 2, "HandVel": 2}, "neg": -7, "big": 18446744073709551615u64}),
            json!([1, "two", true]),
        ];
        for (code, p) in [
            (vec![], &params[0]),
            (vec![("irl", "ab"), ("bayesnet", "cd")], &params[1]),
        ]
        .into_iter()
        .chain(params[2..].iter().map(|p| (vec![("x", "\"y\"")], p)))
        {
            let sorted: BTreeMap<&str, &str> = code.iter().copied().collect();
            for (seed, version) in [(0u64, 1u32), (u64::MAX, 7)] {
                assert_eq!(
                    cache_key("simulate_trials", version, &code, p, seed, &inputs),
                    cache_key_reference("simulate_trials", version, &sorted, p, seed, &inputs),
                    "{p}"
                );
            }
        }
    }

    #[test]
    fn golden_cache_key() {
        // An accidental change of the key scheme (field names, canonical form, hash) fails here.
        let inputs: BTreeMap<String, Digest> =
            [("trials".to_string(), Digest::of(b"trials"))].into();
        let code = [("irl", "ab12"), ("bayesnet", "cd34")];
        let key = cache_key(
            "learn_affordances",
            1,
            &code,
            &json!({"eta": 5, "beta": [0.5, 1.0]}),
            2007,
            &inputs,
        );
        // The canonical document, spelled out by hand:
        let doc = format!(
            "{{\"code\":{{\"bayesnet\":\"cd34\",\"irl\":\"ab12\"}},\"inputs\":{{\"trials\":\"{}\"}},\"kind\":\"learn_affordances\",\"params\":{{\"beta\":[0.5,1.0],\"eta\":5}},\"scheme\":\"pipeline cache key v2\",\"seed\":2007,\"version\":1}}\n",
            Digest::of(b"trials")
        );
        assert_eq!(key, Digest::of(doc.as_bytes()));
        assert_eq!(key.hex(), GOLDEN);
    }
    const GOLDEN: &str = "233e66dde86c564aaceb35c7fabc8e4d46881bce9a1aa050e75d20fd4a3eddee";

    #[test]
    fn key_depends_on_every_part() {
        let i: BTreeMap<String, Digest> = [("a".to_string(), d("a"))].into();
        let c: &[(&str, &str)] = &[("irl", "01")];
        let base = cache_key("k", 1, c, &json!({"x": 1}), 7, &i);
        assert_ne!(base, cache_key("k2", 1, c, &json!({"x": 1}), 7, &i));
        assert_ne!(base, cache_key("k", 2, c, &json!({"x": 1}), 7, &i));
        assert_ne!(
            base,
            cache_key("k", 1, &[("irl", "02")], &json!({"x": 1}), 7, &i)
        );
        assert_ne!(base, cache_key("k", 1, &[], &json!({"x": 1}), 7, &i));
        assert_ne!(base, cache_key("k", 1, c, &json!({"x": 2}), 7, &i));
        assert_ne!(base, cache_key("k", 1, c, &json!({"x": 1}), 8, &i));
        let j: BTreeMap<String, Digest> = [("a".to_string(), d("b"))].into();
        assert_ne!(base, cache_key("k", 1, c, &json!({"x": 1}), 7, &j));
    }

    #[test]
    fn code_is_recorded_by_digest_prefix() {
        assert_eq!(code_record(&[]), None);
        let r = code_record(&[("irl", "0123456789abcdef")]).unwrap();
        assert_eq!(r["irl"], "0123456789ab");
    }
}
