//! Reading from a file against reading from memory (issue 29.22): the streaming scanner
//! (`scan::scan_file`) must find exactly what the in-memory one finds in every file of the
//! corpus and in every truncation and flipped byte of a sample archive (the same records, or
//! the same error naming the same record and offset), and `RunArchiveFile` must report and
//! return what `inspect` and `read_run_archive` do, each attachment read one at a time and
//! hashed again.

use crate::common::*;
use archive::scan::{ScannedMcap, scan, scan_file};
use archive::{RunArchiveFile, inspect, read_run_archive, write_run_archive};
use std::path::Path;

/// The scan of `bytes` from memory and from a file holding them: equal results, or equal
/// errors. A scan from a file keeps no attachment data, so that part is left out.
fn same_scan(bytes: &[u8], what: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, bytes).unwrap();
    let from_file = scan_file(std::fs::File::open(&path).unwrap(), "x.mcap");
    match (scan(bytes), from_file) {
        (Ok(mut m), Ok(f)) => {
            for a in &mut m.attachments {
                assert_eq!(a.data.map(blake3::hash), Some(a.blake3), "{what}");
                assert_eq!(a.data.map(<[u8]>::len), Some(a.data_len as usize), "{what}");
                a.data = None;
            }
            assert!(same(&m, &f), "{what}: memory {m:?}\nfile {f:?}");
        }
        (Err(m), Err(f)) => assert_eq!(m.to_string(), f.to_string(), "{what}"),
        (m, f) => panic!("{what}: memory gave {m:?}, the file {f:?}"),
    }
}

fn same(a: &ScannedMcap<'_>, b: &ScannedMcap<'_>) -> bool {
    a == b
}

#[test]
fn every_corpus_file_scans_from_its_file_as_from_memory() {
    let mut n = 0;
    for entry in std::fs::read_dir(corpus_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) == Some("mcap") {
            same_scan(&std::fs::read(&path).unwrap(), &path.display().to_string());
            n += 1;
        }
    }
    assert!(n >= 20, "only {n} corpus files");
}

#[test]
fn every_cut_and_flipped_byte_scans_from_a_file_as_from_memory() {
    let bytes = write_run_archive(&sample_archive()).unwrap();
    let step = (bytes.len() / 300).max(1);
    for at in (0..bytes.len()).step_by(step) {
        same_scan(&bytes[..at], &format!("cut at {at}"));
        let mut flipped = bytes.clone();
        flipped[at] ^= 0x20;
        same_scan(&flipped, &format!("flipped byte {at}"));
    }
}

fn written(dir: &Path, bytes: &[u8]) -> std::path::PathBuf {
    let path = dir.join("run.mcap");
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn a_run_archive_file_reports_and_returns_what_its_bytes_do() {
    let a = sample_archive();
    assert!(!a.inputs.is_empty() && a.artifacts.iter().any(|e| e.bytes.is_some()));
    let bytes = write_run_archive(&a).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = RunArchiveFile::open(&written(dir.path(), &bytes)).unwrap();
    // Debug text: the sample's NaN metric is not equal to itself.
    assert_eq!(
        format!("{:?}", file.inspect()),
        format!("{:?}", inspect(&bytes).unwrap())
    );
    file.check_hashes().unwrap();
    let read = read_run_archive(&bytes).unwrap();
    let held = file.archive();
    assert_eq!(
        (&held.pipeline_yaml, &held.lock_yaml, &held.events),
        (&read.pipeline_yaml, &read.lock_yaml, &read.events)
    );
    for (i, input) in read.inputs.iter().enumerate() {
        assert!(
            held.inputs[i].bytes.is_empty(),
            "the bytes stay in the file"
        );
        assert_eq!(file.input_bytes(i).unwrap(), input.bytes);
    }
    for (i, artifact) in read.artifacts.iter().enumerate() {
        assert_eq!(held.artifacts[i].bytes, None);
        assert_eq!(file.artifact_bytes(i).unwrap(), artifact.bytes);
    }
    assert!(file.input_bytes(read.inputs.len()).is_err());
}

#[test]
fn a_replaced_attachment_is_reported_and_a_file_changed_after_opening_refused() {
    let replaced = std::fs::read(corpus_dir().join("replaced_attachment.mcap")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = RunArchiveFile::open(&written(dir.path(), &replaced)).unwrap();
    assert_eq!(
        format!("{:?}", file.inspect()),
        format!("{:?}", inspect(&replaced).unwrap())
    );
    let want = read_run_archive(&replaced).unwrap_err().to_string();
    assert_eq!(file.check_hashes().unwrap_err().to_string(), want);

    let bytes = write_run_archive(&sample_archive()).unwrap();
    let path = written(dir.path(), &bytes);
    let file = RunArchiveFile::open(&path).unwrap();
    let first = file.input_bytes(0).unwrap();
    // Every byte of the file is flipped after it was checked: a later read says so.
    let flipped: Vec<u8> = bytes.iter().map(|b| b ^ 0xFF).collect();
    std::fs::write(&path, flipped).unwrap();
    let e = file.input_bytes(0).unwrap_err().to_string();
    assert!(e.contains("changed since the archive was checked"), "{e}");
    assert!(!first.is_empty());
}
