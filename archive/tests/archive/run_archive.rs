//! Run archives: round trip, determinism, independent reading with the `mcap` crate, hash
//! checks, inspect, and refusal of inconsistent input.

use crate::common::*;
use archive::{
    ArchiveError, EventKind, HashCheck, RunArchive, inspect, read_run_archive, write_run_archive,
};

#[test]
fn round_trip_gives_back_the_same_archive() {
    let a = sample_archive();
    let bytes = write_run_archive(&a).unwrap();
    let b = read_run_archive(&bytes).unwrap();
    assert!(same_archive(&a, &b), "{a:#?}\n!=\n{b:#?}");
}

#[test]
fn identical_input_gives_identical_bytes() {
    let a = sample_archive();
    let x = write_run_archive(&a).unwrap();
    let y = write_run_archive(&a.clone()).unwrap();
    assert_eq!(x, y);
    // And the bytes depend on the content: one changed duration changes the file.
    let mut c = a.clone();
    c.events[4].duration_ms = Some(13);
    assert_ne!(write_run_archive(&c).unwrap(), x);
}

#[test]
fn empty_archive_round_trips() {
    let a = RunArchive::default();
    let bytes = write_run_archive(&a).unwrap();
    assert!(same_archive(&a, &read_run_archive(&bytes).unwrap()));
}

/// The `mcap` crate's own reader (an independent implementation) sees the JSON-schema
/// channels, the messages on the run's timeline, the attachments and the metadata.
#[test]
fn the_mcap_crate_reads_our_archive() {
    let a = sample_archive();
    let bytes = write_run_archive(&a).unwrap();
    // The timeline, restated: the run's start, and each finished or failed event its
    // duration after the event before it.
    let mut at = a.started_unix_ms * 1_000_000;
    let mut times = std::collections::VecDeque::new();
    for e in &a.events {
        if e.kind == archive::EventKind::Finished || e.kind == archive::EventKind::Failed {
            at += e.duration_ms.unwrap_or(0) * 1_000_000;
        }
        times.push_back(at);
    }
    let mut events = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        let _: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        if m.channel.topic == "/run/events" {
            assert_eq!(times.pop_front(), Some(m.log_time), "{v}");
            events.push(v);
        }
    }
    assert_eq!(events.len(), a.events.len());
    assert_eq!(events[7]["kind"], "failed");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    // 9 events (and their 9 log lines), 3 metrics, 4 manifest entries; the pipeline file,
    // the lock, 3 artifacts with bytes and 2 input files.
    assert_eq!(stats.message_count, (2 * 9 + 3 + 4) as u64);
    let last = a.started_unix_ms * 1_000_000
        + a.events.iter().filter_map(|e| e.duration_ms).sum::<u64>() * 1_000_000;
    assert!(
        stats.message_end_time <= last && stats.message_start_time == a.started_unix_ms * 1_000_000
    );
    assert_eq!(stats.attachment_count, 2 + 3 + 2);
    assert_eq!(summary.attachment_indexes.len(), 7);
    let names: Vec<String> = summary
        .attachment_indexes
        .iter()
        .map(|i| mcap::read::attachment(&bytes, i).unwrap().name)
        .collect();
    assert!(
        names.contains(&"artifacts/trial[eps=0.1]/result/result.json".to_string()),
        "{names:?}"
    );
    assert!(
        names.contains(&"inputs/../outside/data/trials.tsv".to_string()),
        "{names:?}"
    );
    let mut meta = Vec::new();
    for i in &summary.metadata_indexes {
        meta.push(mcap::read::metadata(&bytes, i).unwrap());
    }
    let env = meta
        .iter()
        .find(|m| m.name == "pipeline.environment")
        .unwrap();
    assert_eq!(env.metadata, a.environment);
    let hashes = meta
        .iter()
        .find(|m| m.name == "pipeline.attachment_hashes")
        .unwrap();
    assert_eq!(
        hashes.metadata["artifacts/bn/network/network.json"],
        a.artifacts[0].blake3
    );
    // The header carries our fixed library string, not the mcap crate's version.
    let header_library_len = u32::from_le_bytes(bytes[21..25].try_into().unwrap()) as usize;
    assert_eq!(
        &bytes[25..25 + header_library_len],
        archive::LIBRARY.as_bytes()
    );
}

#[test]
fn hash_only_artifacts_keep_their_hash_and_no_bytes() {
    let mut a = sample_archive();
    for e in &mut a.artifacts {
        e.bytes = None;
    }
    let bytes = write_run_archive(&a).unwrap();
    let b = read_run_archive(&bytes).unwrap();
    assert!(same_archive(&a, &b));
    let r = inspect(&bytes).unwrap();
    assert!(r.artifacts.iter().all(|x| x.check == HashCheck::HashOnly));
    assert!(r.all_verified());
    assert!(bytes.len() < write_run_archive(&sample_archive()).unwrap().len());
}

/// Replaces the byte `at` past `needle` in attachment `index` by `byte` and recomputes every
/// CRC, so that only the blake3 hash can notice; returns the attachment's offset.
fn tamper(bytes: &mut [u8], l: &Layout, index: usize, needle: &[u8], at: usize, byte: u8) -> usize {
    let (off, len) = l.attachments[index];
    let pos = off
        + bytes[off..off + len]
            .windows(needle.len())
            .position(|w| w == needle)
            .unwrap();
    bytes[pos + at] = byte;
    fix_attachment_and_data_crc(bytes, off, len, l.data_end);
    off
}

/// Asserts that reading `bytes` fails with a hash mismatch of attachment `name` at `offset`.
fn expect_hash_mismatch(bytes: &[u8], name: &str, offset: usize, recorded: &str, actual: &str) {
    match read_run_archive(bytes) {
        Err(ArchiveError::HashMismatch {
            name: n,
            offset: o,
            recorded: r,
            actual: a,
            ..
        }) => {
            assert_eq!(n, name);
            assert_eq!(o as usize, offset);
            assert_eq!(r, recorded);
            assert_eq!(a, actual);
        }
        other => panic!("expected a hash mismatch, got {other:?}"),
    }
}

/// An attachment whose bytes were replaced (with every CRC recomputed, so only the blake3
/// hash can notice) is refused by read and flagged by inspect.
#[test]
fn a_replaced_attachment_fails_its_hash_check() {
    let a = sample_archive();
    let mut bytes = write_run_archive(&a).unwrap();
    let l = layout(&bytes);
    // Attachments: pipeline.yaml, pipeline.lock, then the kept artifacts in order.
    let off = tamper(&mut bytes, &l, 2, br#"{"nodes":8}"#, 9, b'9');
    expect_hash_mismatch(
        &bytes,
        "artifacts/bn/network/network.json",
        off,
        &a.artifacts[0].blake3,
        &blake3_hex(br#"{"nodes":9}"#),
    );
    let r = inspect(&bytes).unwrap();
    assert!(!r.all_verified());
    assert_eq!(r.mismatches().len(), 1);
    assert_eq!(r.artifacts[1].check, HashCheck::Verified);
    assert!(r.to_string().contains("MISMATCH"));
}

/// An input file whose bytes were replaced (CRCs fixed) is refused by read and flagged by
/// inspect under its attachment name.
#[test]
fn a_replaced_input_file_fails_its_hash_check() {
    let a = sample_archive();
    let mut bytes = write_run_archive(&a).unwrap();
    let l = layout(&bytes);
    // Attachments: pipeline.yaml, pipeline.lock, 3 kept artifacts, then the inputs.
    let off = tamper(&mut bytes, &l, 5, b"objects: 3", 9, b'4');
    expect_hash_mismatch(
        &bytes,
        "inputs/datasets/world.yaml",
        off,
        &a.inputs[0].blake3,
        &blake3_hex(b"objects: 4\n"),
    );
    let r = inspect(&bytes).unwrap();
    assert!(!r.all_verified());
    assert!(r.mismatches().is_empty(), "no artifact is affected");
    assert_eq!(
        r.mismatched_attachments(),
        vec!["inputs/datasets/world.yaml".to_string()]
    );
    assert_eq!(r.inputs[1].check, HashCheck::Verified);
}

#[test]
fn inspect_summarises_stages_artifacts_and_metrics() {
    let a = sample_archive();
    let bytes = write_run_archive(&a).unwrap();
    let r = inspect(&bytes).unwrap();
    assert_eq!(r.events, 9);
    assert_eq!(r.stages.len(), 3);
    let bn = &r.stages[0];
    assert_eq!(
        (
            bn.stage.as_str(),
            bn.instances,
            bn.planned,
            bn.finished,
            bn.total_duration_ms
        ),
        ("bn", 1, 1, 1, 12)
    );
    let trial = &r.stages[1];
    assert_eq!((trial.instances, trial.cached, trial.failed), (2, 1, 1));
    assert_eq!(
        trial.failures,
        vec!["BIRL diverged: \"eta\" too large".to_string()]
    );
    let fig9 = &r.stages[2];
    assert_eq!((fig9.planned, fig9.skipped, fig9.failed), (0, 1, 0));
    assert_eq!(r.inputs.len(), 2);
    assert_eq!(r.inputs[1].path, "../outside/data/trials.tsv");
    assert_eq!(r.inputs[1].size, a.inputs[1].bytes.len() as u64);
    assert_eq!(r.inputs[1].blake3, a.inputs[1].blake3);
    assert!(r.inputs.iter().all(|i| i.check == HashCheck::Verified));
    assert_eq!(r.artifacts.len(), 4);
    assert_eq!(r.artifacts[3].check, HashCheck::HashOnly);
    assert!(
        r.artifacts[..3]
            .iter()
            .all(|x| x.check == HashCheck::Verified)
    );
    assert_eq!(r.run_files.len(), 2);
    assert_eq!(r.overrides, a.overrides);
    assert_eq!(r.counts.file_size, bytes.len() as u64);
    assert!(r.all_verified());
    let text = r.to_string();
    for needle in [
        "--set params.eta=5",
        "trial: 2 instance(s)",
        "fig9: 1 instance(s), 0 finished, 0 cached, 0 failed, 1 skipped",
        "inputs (2):",
        "datasets/world.yaml  11 bytes",
        "hash only",
        "log_ml = -1322.1",
        "all attachments match",
    ] {
        assert!(text.contains(needle), "missing '{needle}' in:\n{text}");
    }
    // The report serialises for `--json`.
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["artifacts"][3]["check"]["status"], "hash_only");
}

#[test]
fn inconsistent_input_is_refused_before_writing() {
    let base = sample_archive();
    let mut a = base.clone();
    a.events[3].seq = 2;
    let e = write_run_archive(&a).unwrap_err().to_string();
    assert!(e.contains("must increase strictly"), "{e}");

    let mut a = base.clone();
    a.artifacts[0].blake3 = "00".repeat(32);
    let e = write_run_archive(&a).unwrap_err().to_string();
    assert!(e.contains("bytes hash to"), "{e}");

    let mut a = base.clone();
    a.artifacts[0].size += 1;
    assert!(
        write_run_archive(&a)
            .unwrap_err()
            .to_string()
            .contains("size is")
    );

    let mut a = base.clone();
    a.artifacts[3].blake3 = "XYZ".into();
    assert!(
        write_run_archive(&a)
            .unwrap_err()
            .to_string()
            .contains("64 lowercase hex")
    );

    let mut a = base.clone();
    let dup = a.artifacts[0].clone();
    a.artifacts.push(dup);
    assert!(
        write_run_archive(&a)
            .unwrap_err()
            .to_string()
            .contains("same attachment name")
    );

    let mut a = base.clone();
    a.inputs[0].bytes.push(b'!');
    let e = write_run_archive(&a).unwrap_err().to_string();
    assert!(
        e.contains("input file 'datasets/world.yaml'") && e.contains("bytes hash to"),
        "{e}"
    );

    let mut a = base.clone();
    let dup = a.inputs[1].clone();
    a.inputs.push(dup);
    let e = write_run_archive(&a).unwrap_err().to_string();
    assert!(e.contains("listed twice"), "{e}");

    let mut a = base.clone();
    a.inputs[0].path.clear();
    let e = write_run_archive(&a).unwrap_err().to_string();
    assert!(e.contains("non-empty"), "{e}");
}

#[test]
fn event_kinds_are_written_in_lowercase() {
    let bytes = write_run_archive(&sample_archive()).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains(r#""kind":"cached""#));
    assert!(!text.contains("Cached"));
    let _ = EventKind::Cached;
}

#[test]
fn compare_artifacts_names_every_difference() {
    use archive::{ArtifactDifference, compare_artifacts};
    let archived = read_run_archive(&write_run_archive(&sample_archive()).unwrap())
        .unwrap()
        .artifacts;
    assert!(compare_artifacts(&archived, &archived).is_empty());
    let mut rerun = archived.clone();
    rerun[1].blake3 = "ab".repeat(32);
    let extra = artifact("report", None, "html", "report.html", b"<html/>", false);
    rerun.push(extra.clone());
    rerun.remove(0);
    let d = compare_artifacts(&archived, &rerun);
    assert_eq!(d.len(), 3, "{d:?}");
    assert!(
        matches!(&d[0], ArtifactDifference::Missing { key, .. } if key == "bn.network (network.json)")
    );
    assert!(
        matches!(&d[1], ArtifactDifference::HashDiffers { key, rerun_blake3, .. } if key == "bn.plot (edges.svg)" && *rerun_blake3 == "ab".repeat(32))
    );
    assert!(
        matches!(&d[2], ArtifactDifference::Extra { key, .. } if key == "report.html (report.html)")
    );
    assert!(d[1].to_string().contains("re-run gives abab"));
    // Hash-only archives compare just as well: bytes are not needed.
    let hash_only: Vec<_> = archived
        .iter()
        .cloned()
        .map(|mut e| {
            e.bytes = None;
            e
        })
        .collect();
    assert!(compare_artifacts(&hash_only, &archived).is_empty());
}
