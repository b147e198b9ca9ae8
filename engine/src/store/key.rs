//! The cache key of an instance, and how a lock records the code a kind ran.
//!
//! Key = BLAKE3 of the canonical JSON of `{scheme, kind, version, code, params, seed,
//! inputs}`. Changing it changes every key ever recorded; a golden test guards the scheme.

use crate::base::canonical::{Digest, canonical_json};
use serde_json::Value;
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
    // "inputs"} (keys sorted, compact, a final newline), streamed into the hash: no copy of
    // the parameters, no intermediate tree. `cache_key_reference` builds the same bytes
    // the slow way, and a test holds the two equal.
    struct Hash(blake3::Hasher);
    impl std::io::Write for Hash {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.update(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let code: BTreeMap<&str, &str> = code.iter().copied().collect();
    let mut h = Hash(blake3::Hasher::new());
    let mut write = || -> Result<(), serde_json::Error> {
        use std::io::Write;
        h.write_all(b"{\"code\":").map_err(serde_json::Error::io)?;
        serde_json::to_writer(&mut h, &code)?;
        h.write_all(b",\"inputs\":")
            .map_err(serde_json::Error::io)?;
        serde_json::to_writer(&mut h, inputs)?;
        h.write_all(b",\"kind\":").map_err(serde_json::Error::io)?;
        serde_json::to_writer(&mut h, kind)?;
        h.write_all(b",\"params\":")
            .map_err(serde_json::Error::io)?;
        serde_json::to_writer(&mut h, params)?;
        writeln!(
            h,
            ",\"scheme\":\"pipeline cache key v2\",\"seed\":{seed},\"version\":{version}}}"
        )
        .map_err(serde_json::Error::io)
    };
    match write() {
        Ok(()) => Digest(*h.0.finalize().as_bytes()),
        // Serializing a JSON value and string maps cannot fail; stay correct if it ever does.
        Err(_) => cache_key_reference(kind, version, &code, params, seed, inputs),
    }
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
