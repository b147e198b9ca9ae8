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
const HEX_PAIRS: [[u8; 2]; 256] = {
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
        self.hex_str(&mut [0; 64]).to_owned()
    }
    /// Appends the 64 lowercase hex digits to `out` (a path built in one string).
    pub fn push_hex(&self, out: &mut String) {
        out.push_str(self.hex_str(&mut [0; 64]));
    }
    /// The 64 lowercase hex digits in `buf`, as text (a digest serialized or shown without
    /// allocating).
    pub fn hex_str<'b>(&self, buf: &'b mut [u8; 64]) -> &'b str {
        *buf = self.hex_bytes();
        // SAFETY: `hex_bytes` gives ASCII hex digits only.
        unsafe { std::str::from_utf8_unchecked(&buf[..]) }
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
    /// Parses 64 hex digits (either case, as blake3's `from_hex`: a test holds the two
    /// equal), by a table (records and caches hold thousands of digests; `from_hex` takes
    /// about four times the instructions).
    pub fn parse(s: &str) -> Option<Digest> {
        /// A byte's value as a hex digit, 0xff if it is none.
        const VALUES: [u8; 256] = {
            let mut t = [0xffu8; 256];
            let mut i = 0;
            while i < 10 {
                t[b'0' as usize + i] = i as u8;
                i += 1;
            }
            let mut i = 0;
            while i < 6 {
                t[b'a' as usize + i] = 10 + i as u8;
                t[b'A' as usize + i] = 10 + i as u8;
                i += 1;
            }
            t
        };
        let b = s.as_bytes();
        if b.len() != 64 {
            return None;
        }
        let mut out = [0u8; 32];
        let mut bad = 0u8;
        for (o, pair) in out.iter_mut().zip(b.chunks_exact(2)) {
            let (hi, lo) = (VALUES[usize::from(pair[0])], VALUES[usize::from(pair[1])]);
            bad |= hi | lo;
            *o = (hi << 4) | (lo & 15);
        }
        // Every valid value is below 16; 0xff marks a byte that is not a digit.
        (bad < 16).then_some(Digest(out))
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
        f.write_str(self.hex_str(&mut [0; 64]))
    }
}

impl fmt::Debug for Digest {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Digest({})", &self.hex()[..12])
    }
}

impl Serialize for Digest {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.hex_str(&mut [0; 64]))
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
    fn parse_accepts_what_blake3s_from_hex_accepts() {
        let reference = |s: &str| {
            blake3::Hash::from_hex(s)
                .ok()
                .map(|h| Digest(*h.as_bytes()))
        };
        let good = Digest::of(b"x").hex();
        let mut cases = vec![
            good.clone(),
            good.to_uppercase(),
            String::new(),
            good[..63].to_string(),
            format!("{good}0"),
            "0".repeat(64),
            "F".repeat(64),
            "f".repeat(64),
        ];
        for at in [0, 1, 31, 62, 63] {
            for c in (0u8..=127).map(char::from).chain(['é', '\u{ff}']) {
                let mut s: Vec<char> = good.chars().collect();
                s[at] = c;
                cases.push(s.into_iter().collect());
            }
        }
        for s in &cases {
            assert_eq!(Digest::parse(s), reference(s), "{s:?}");
        }
    }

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
