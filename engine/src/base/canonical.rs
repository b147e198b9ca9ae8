//! Canonical JSON and content digests: the byte forms that get hashed.
//!
//! Canonical JSON = compact, object keys sorted (serde_json's map is a BTreeMap here),
//! shortest round-trip floats (ryu), one `'\n'` at the end. Non-finite floats become `null`
//! (serde_json's rule), so stages should not emit them.

use serde::Serialize;
use std::fmt;

/// Serializes `v` to canonical JSON bytes.
pub fn canonical_json<T: Serialize + ?Sized>(v: &T) -> Result<Vec<u8>, serde_json::Error> {
    // Going through Value sorts the keys of maps and structs alike.
    let value = serde_json::to_value(v)?;
    let mut out = serde_json::to_vec(&value)?;
    out.push(b'\n');
    Ok(out)
}

/// A BLAKE3 digest of some bytes, shown as 64 lowercase hex digits.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Digest(pub [u8; 32]);

/// The two lowercase hex digits of each byte (one load a byte, where a digit table takes two
/// shifts and two loads).
pub(crate) const HEX_PAIRS: [[u8; 2]; 256] = {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut t = [[0u8; 2]; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = [DIGITS[i >> 4], DIGITS[i & 15]];
        i += 1;
    }
    t
};

impl Digest {
    pub fn of(bytes: &[u8]) -> Digest {
        Digest(*blake3::hash(bytes).as_bytes())
    }
    /// The 64 lowercase hex digits.
    pub fn hex(&self) -> String {
        let mut out = String::with_capacity(64);
        self.push_hex(&mut out);
        out
    }
    /// Appends the 64 lowercase hex digits to `out` (a path built in one string).
    pub fn push_hex(&self, out: &mut String) {
        const DIGITS: &[u8; 16] = b"0123456789abcdef";
        for b in self.0 {
            out.push(DIGITS[usize::from(b >> 4)] as char);
            out.push(DIGITS[usize::from(b & 15)] as char);
        }
    }
    /// The 64 lowercase hex digits as bytes, on the stack (a path built without allocating:
    /// blake3's own `to_hex` takes about five times the instructions).
    pub fn hex_bytes(&self) -> [u8; 64] {
        let mut out = [0u8; 64];
        for (pair, b) in out.chunks_exact_mut(2).zip(self.0) {
            pair.copy_from_slice(&HEX_PAIRS[usize::from(b)]);
        }
        out
    }
    /// Parses 64 hex digits.
    pub fn parse(s: &str) -> Option<Digest> {
        blake3::Hash::from_hex(s)
            .ok()
            .map(|h| Digest(*h.as_bytes()))
    }
    /// Digest over an ordered list of digests (a matrix stage's items).
    pub fn of_list<'a>(items: impl IntoIterator<Item = &'a Digest>) -> Digest {
        let mut h = blake3::Hasher::new_derive_key("pipeline digest list v1");
        for d in items {
            h.update(&d.0);
        }
        Digest(*h.finalize().as_bytes())
    }
}

impl fmt::Display for Digest {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

impl fmt::Debug for Digest {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Digest({})", &self.hex()[..12])
    }
}

impl Serialize for Digest {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.hex())
    }
}

impl<'de> serde::Deserialize<'de> for Digest {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // A visitor, so that a digest read from a byte slice borrows its text instead of
        // allocating a string (run records and caches hold thousands of them).
        struct Hex;
        impl serde::de::Visitor<'_> for Hex {
            type Value = Digest;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a 64-digit hex digest")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Digest, E> {
                Digest::parse(s)
                    .ok_or_else(|| E::custom(format!("`{s}` is not a 64-digit hex digest")))
            }
        }
        d.deserialize_str(Hex)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_is_blake3s_lowercase_hex() {
        for d in [
            Digest([0; 32]),
            Digest([255; 32]),
            Digest::of(b"x"),
            Digest::of(b""),
        ] {
            assert_eq!(d.hex(), blake3::Hash::from_bytes(d.0).to_hex().as_str());
            assert_eq!(
                &d.hex_bytes()[..],
                blake3::Hash::from_bytes(d.0).to_hex().as_bytes()
            );
            assert_eq!(Digest::parse(&d.hex()), Some(d));
        }
    }
    use std::collections::HashMap;

    #[test]
    fn a_digest_reads_back_from_its_hex_and_a_bad_one_is_named() {
        let d = Digest::of(b"x");
        let json = serde_json::to_string(&d).unwrap();
        assert_eq!(serde_json::from_str::<Digest>(&json).unwrap(), d);
        // From a reader too (no borrowed text there).
        assert_eq!(
            serde_json::from_reader::<_, Digest>(json.as_bytes()).unwrap(),
            d
        );
        let e = serde_json::from_str::<Digest>("\"abc\"").unwrap_err();
        assert!(
            e.to_string().contains("`abc` is not a 64-digit hex digest"),
            "{e}"
        );
        assert!(serde_json::from_str::<Digest>("12").is_err());
    }

    #[test]
    fn keys_are_sorted_whatever_the_insertion_order() {
        let mut a = HashMap::new();
        let mut b = HashMap::new();
        for k in ["zeta", "alpha", "mid", "beta"] {
            a.insert(k, 1);
        }
        for k in ["beta", "mid", "alpha", "zeta"] {
            b.insert(k, 1);
        }
        assert_eq!(canonical_json(&a).unwrap(), canonical_json(&b).unwrap());
        assert_eq!(
            canonical_json(&a).unwrap(),
            b"{\"alpha\":1,\"beta\":1,\"mid\":1,\"zeta\":1}\n"
        );
    }

    #[test]
    fn nested_struct_fields_are_sorted_and_compact() {
        #[derive(Serialize)]
        struct S {
            z: Vec<f64>,
            a: Inner,
        }
        #[derive(Serialize)]
        struct Inner {
            y: bool,
            b: &'static str,
        }
        let s = S {
            z: vec![0.1, 1.0, 1e-7],
            a: Inner { y: true, b: "x" },
        };
        assert_eq!(
            String::from_utf8(canonical_json(&s).unwrap()).unwrap(),
            "{\"a\":{\"b\":\"x\",\"y\":true},\"z\":[0.1,1.0,1e-7]}\n"
        );
    }

    proptest::proptest! {
        #[test]
        fn floats_round_trip_exactly(x in proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO) {
            let bytes = canonical_json(&x).unwrap();
            let back: f64 = serde_json::from_slice(&bytes).unwrap();
            proptest::prop_assert_eq!(back.to_bits(), x.to_bits());
        }

        #[test]
        fn digest_hex_round_trips(bytes in proptest::collection::vec(0u8..=255, 0..64)) {
            let d = Digest::of(&bytes);
            proptest::prop_assert_eq!(Digest::parse(&d.hex()), Some(d));
        }
    }

    #[test]
    fn digest_matches_blake3_reference() {
        // BLAKE3 of the empty input, from the BLAKE3 specification's test vectors.
        assert_eq!(
            Digest::of(b"").hex(),
            "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
        );
    }
}
