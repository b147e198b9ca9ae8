//! Seed derivation: every stage instance and every substream gets its own 64-bit seed,
//! computed from a parent seed and a label, so results never depend on scheduling.

/// Derives a child seed from `parent` and `label` (BLAKE3 in key-derivation mode, first 8
/// bytes little-endian). Distinct labels give independent seeds; the scheme is fixed forever
/// because seeds are recorded in locks.
pub fn derive(parent: u64, label: &str) -> u64 {
    let mut h = blake3::Hasher::new_derive_key("pipeline seed v1");
    h.update(&parent.to_le_bytes());
    h.update(label.as_bytes());
    let out = h.finalize();
    let mut b = [0u8; 8];
    b.copy_from_slice(&out.as_bytes()[..8]);
    u64::from_le_bytes(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn derivation_is_a_pure_function() {
        assert_eq!(derive(2007, "learn"), derive(2007, "learn"));
    }

    #[test]
    fn parent_and_label_both_matter() {
        assert_ne!(derive(2007, "learn"), derive(2008, "learn"));
        assert_ne!(derive(2007, "learn"), derive(2007, "learn2"));
        // The label is hashed after the fixed-width parent, so no concatenation ambiguity.
        assert_ne!(derive(1, "2"), derive(12, ""));
    }

    #[test]
    fn golden_value_guards_the_scheme() {
        // Computed independently from the BLAKE3 spec: derive_key("pipeline seed v1",
        // le64(2007) || "learn")[0..8] as little-endian u64. A change here changes every seed
        // recorded in every lock.
        let mut h = blake3::Hasher::new_derive_key("pipeline seed v1");
        h.update(&[0xd7, 0x07, 0, 0, 0, 0, 0, 0]);
        h.update(b"learn");
        let bytes = *h.finalize().as_bytes();
        let expected = u64::from_le_bytes(bytes[..8].try_into().unwrap());
        assert_eq!(derive(2007, "learn"), expected);
        assert_eq!(derive(2007, "learn"), GOLDEN_2007_LEARN);
    }
    const GOLDEN_2007_LEARN: u64 = 190_544_372_826_585_412;

    #[test]
    fn a_thousand_matrix_labels_give_distinct_seeds() {
        let seeds: BTreeSet<u64> = (0..1000)
            .map(|t| derive(7, &format!("trial[trial={t}]")))
            .collect();
        assert_eq!(seeds.len(), 1000);
    }
}
