//! Properties over random inputs: every random run archive and demonstrations set survives
//! write -> read unchanged (floats bit for bit, NaN and infinities included), writing twice
//! gives the same bytes, and random damage to a valid file never panics a reader. The same
//! damage generator stands in for the cargo-fuzz targets on machines without nightly.

use std::collections::BTreeMap;

use crate::common::*;
use archive::{
    ArtifactEntry, DemoStep, Demonstrations, EventKind, InputFile, Metric, PerceivedEffects,
    Recognition, RunArchive, RunEvent, Transition, inspect, load_demonstrations,
    read_demonstrations, read_run_archive, write_demonstrations, write_run_archive,
};
use proptest::prelude::*;

fn text() -> impl Strategy<Value = String> {
    // Short strings with quotes, backslashes, separators, and non-ASCII characters.
    prop::string::string_regex("[a-zA-Z0-9_ .,=/\\[\\]\"\\\\é€\u{1F916}-]{0,12}").unwrap()
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(-0.0),
        1 => Just(f64::MIN_POSITIVE / 2.0), // subnormal
    ]
}

fn event_kind() -> impl Strategy<Value = EventKind> {
    prop_oneof![
        Just(EventKind::Planned),
        Just(EventKind::Cached),
        Just(EventKind::Started),
        Just(EventKind::Finished),
        Just(EventKind::Failed),
        Just(EventKind::Skipped),
    ]
}

prop_compose! {
    pub(crate) fn run_archive()(
        started_unix_ms in 0u64..4_000_000_000_000,
        pipeline_yaml in text(),
        overrides in prop::collection::vec((text(), text()), 0..4),
        lock_yaml in text(),
        environment in prop::collection::btree_map(text(), text(), 0..4),
        raw_events in prop::collection::vec(
            (1u64..1000, text(), prop::option::of(text()), event_kind(), prop::option::of(any::<u64>()), prop::option::of(text())),
            0..8,
        ),
        metrics in prop::collection::vec((text(), prop::option::of(text()), text(), any_f64()), 0..5),
        artifacts in prop::collection::vec((text(), prop::option::of(text()), prop::collection::vec(any::<u8>(), 0..64), any::<bool>()), 0..5),
        inputs in prop::collection::btree_map(text(), prop::collection::vec(any::<u8>(), 0..64), 0..3),
    ) -> RunArchive {
        let mut seq = 0u64;
        let events = raw_events.into_iter().map(|(gap, stage, instance, kind, duration_ms, message)| {
            seq += gap;
            RunEvent { seq, stage, instance, kind, duration_ms, message }
        }).collect();
        let metrics = metrics.into_iter().map(|(stage, instance, name, value)| Metric { stage, instance, name, value }).collect();
        // Distinct outputs keep attachment names unique.
        let artifacts = artifacts.into_iter().enumerate().map(|(i, (stage, instance, bytes, keep))| ArtifactEntry {
            stage,
            instance,
            output: format!("out{i}"),
            file_name: format!("file{i}.json"),
            blake3: blake3_hex(&bytes),
            size: bytes.len() as u64,
            bytes: keep.then_some(bytes),
        }).collect();
        // Distinct, non-empty paths (the map's keys, prefixed) keep attachment names unique.
        let inputs = inputs.into_iter().map(|(path, bytes)| InputFile::new(format!("d/{path}"), bytes)).collect();
        RunArchive { started_unix_ms, pipeline_yaml, overrides, lock_yaml, environment, events, metrics, artifacts, inputs }
    }
}

fn perceived() -> impl Strategy<Value = PerceivedEffects> {
    (
        prop::collection::btree_map(text(), text(), 0..3),
        prop::collection::btree_map(text(), any_f64(), 0..3),
        prop::collection::btree_map(text(), text(), 0..3),
    )
        .prop_map(|(object, continuous, discrete)| PerceivedEffects {
            object,
            continuous,
            discrete,
        })
}

prop_compose! {
    fn demo_step()(
        episode in 0u32..4, step in any::<u32>(), state in text(), action in text(),
        effects in prop::option::of(perceived()),
        recognition in prop::option::of((text(), prop::collection::vec((text(), any_f64()), 0..4))),
        transition in prop::option::of((text(), prop::option::of(text()))),
    ) -> DemoStep {
        DemoStep {
            episode, step, state, action, effects,
            recognition: recognition.map(|(action, posterior)| Recognition { action, posterior }),
            transition: transition.map(|(next_state, outcome)| Transition { next_state, outcome }),
        }
    }
}

prop_compose! {
    fn demonstrations()(
        info in prop::collection::btree_map(text(), text(), 0..3),
        steps in prop::collection::vec(demo_step(), 0..6),
    ) -> Demonstrations {
        Demonstrations { info, steps }
    }
}

/// Damage: a few byte changes, an optional cut, and an optional splice of random bytes.
#[derive(Debug, Clone)]
struct Damage {
    flips: Vec<(usize, u8)>,
    cut: Option<usize>,
    insert: Option<(usize, Vec<u8>)>,
}

fn damage() -> impl Strategy<Value = Damage> {
    (
        prop::collection::vec((any::<usize>(), 1u8..=255), 0..4),
        prop::option::of(any::<usize>()),
        prop::option::of((any::<usize>(), prop::collection::vec(any::<u8>(), 1..16))),
    )
        .prop_map(|(flips, cut, insert)| Damage { flips, cut, insert })
}

fn apply(d: &Damage, bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for (pos, mask) in &d.flips {
        if !b.is_empty() {
            let n = b.len();
            b[pos % n] ^= mask;
        }
    }
    if let Some((pos, ins)) = &d.insert {
        let at = pos % (b.len() + 1);
        b.splice(at..at, ins.iter().copied());
    }
    if let Some(cut) = d.cut {
        b.truncate(cut % (b.len() + 1));
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn run_archives_round_trip_and_are_deterministic(a in run_archive()) {
        let bytes = write_run_archive(&a).unwrap();
        prop_assert_eq!(&bytes, &write_run_archive(&a).unwrap());
        let back = read_run_archive(&bytes).unwrap();
        prop_assert!(same_archive(&a, &back), "{:?}\n!=\n{:?}", a, back);
        let report = inspect(&bytes).unwrap();
        prop_assert!(report.all_verified());
        prop_assert_eq!(report.artifacts.len(), a.artifacts.len());
    }

    #[test]
    fn demonstrations_round_trip_and_are_deterministic(d in demonstrations()) {
        let bytes = write_demonstrations(&d).unwrap();
        prop_assert_eq!(&bytes, &write_demonstrations(&d).unwrap());
        let back = read_demonstrations(&bytes).unwrap();
        prop_assert!(same_demos(&d, &back), "{:?}\n!=\n{:?}", d, back);
    }

    /// Random damage to a valid archive never panics any reader, and whatever a reader
    /// accepts is exactly what was written (damage is never silently read as other data).
    #[test]
    fn damaged_archives_never_panic_or_lie(d in damage()) {
        let a = sample_archive();
        let good = write_run_archive(&a).unwrap();
        let bad = apply(&d, &good);
        if let Ok(back) = read_run_archive(&bad) {
            prop_assert!(bad == good || same_archive(&a, &back));
        }
        let _ = inspect(&bad);
        let _ = read_demonstrations(&bad);
    }

    #[test]
    fn damaged_demonstrations_never_panic_or_lie(d in damage()) {
        let demos = sample_demonstrations();
        let good = write_demonstrations(&demos).unwrap();
        let bad = apply(&d, &good);
        if let Ok(back) = read_demonstrations(&bad) {
            prop_assert!(bad == good || same_demos(&demos, &back));
        }
        let _ = read_run_archive(&bad);
        let _ = load_demonstrations(&bad, "x.csv");
        let _ = load_demonstrations(&bad, "x.yaml");
    }

    #[test]
    fn random_text_never_panics_the_text_parsers(s in "[a-z:,\"\\- \\[\\]{}#\n.0-9]{0,120}") {
        let _ = archive::parse_demonstrations_csv(&s, "x.csv");
        let _ = archive::parse_demonstrations_yaml(&s, "x.yaml");
    }
}

#[test]
fn a_text_with_every_kind_of_character_round_trips() {
    let mut a = sample_archive();
    a.environment = BTreeMap::from([("k\u{0}\n\"".into(), "v\u{7f}\t\\".into())]);
    a.overrides = vec![("a=b".into(), "=".into())];
    let back = read_run_archive(&write_run_archive(&a).unwrap()).unwrap();
    assert!(same_archive(&a, &back));
}
