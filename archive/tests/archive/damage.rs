//! Exhaustive damage: every truncation and every single-byte change of a valid run archive
//! and demonstrations file is rejected with an error (never a panic, never a silent success),
//! and the error names a record kind and a byte offset inside the file.

use crate::common::*;
use archive::{
    ArchiveError, inspect, read_demonstrations, read_run_archive, write_demonstrations,
    write_run_archive,
};

/// The byte offset an error reports, if it reports one.
fn offset_of(e: &ArchiveError) -> Option<u64> {
    match e {
        ArchiveError::BadMagic { offset, .. }
        | ArchiveError::Truncated { offset, .. }
        | ArchiveError::Corrupt { offset, .. }
        | ArchiveError::Crc { offset, .. }
        | ArchiveError::UnsupportedCompression { offset, .. }
        | ArchiveError::Foreign { offset, .. }
        | ArchiveError::Content { offset, .. }
        | ArchiveError::HashMismatch { offset, .. } => Some(*offset),
        _ => None,
    }
}

fn assert_rejected(name: &str, what: &str, r: Result<(), ArchiveError>, len: usize) {
    match r {
        Ok(()) => panic!("{name}: {what} was accepted"),
        Err(e) => {
            let off = offset_of(&e)
                .unwrap_or_else(|| panic!("{name}: {what}: error without offset: {e}"));
            assert!(
                off <= len as u64,
                "{name}: {what}: offset {off} beyond the file ({len} bytes): {e}"
            );
            let text = e.to_string();
            assert!(text.contains("offset"), "{name}: {what}: {text}");
        }
    }
}

type Reader = fn(&[u8]) -> Result<(), ArchiveError>;

fn readers() -> Vec<(&'static str, Vec<u8>, Vec<Reader>)> {
    let run = write_run_archive(&sample_archive()).unwrap();
    let demos = write_demonstrations(&sample_demonstrations()).unwrap();
    vec![
        (
            "run archive",
            run,
            vec![|b| read_run_archive(b).map(|_| ()), |b| {
                inspect(b).map(|_| ())
            }],
        ),
        (
            "demonstrations",
            demos,
            vec![|b| read_demonstrations(b).map(|_| ())],
        ),
    ]
}

#[test]
fn every_truncation_is_rejected() {
    for (name, bytes, readers) in readers() {
        for reader in &readers {
            reader(&bytes).unwrap();
            for cut in 0..bytes.len() {
                assert_rejected(
                    name,
                    &format!("truncation to {cut} bytes"),
                    reader(&bytes[..cut]),
                    cut,
                );
            }
        }
    }
}

#[test]
fn every_single_byte_change_is_rejected() {
    for (name, bytes, readers) in readers() {
        for reader in &readers {
            let mut damaged = bytes.clone();
            for pos in 0..bytes.len() {
                for mask in [0x01u8, 0x80, 0xFF] {
                    damaged[pos] ^= mask;
                    assert_rejected(
                        name,
                        &format!("xor {mask:#04x} at byte {pos}"),
                        reader(&damaged),
                        bytes.len(),
                    );
                    damaged[pos] ^= mask;
                }
            }
        }
    }
}

#[test]
fn appended_bytes_are_rejected() {
    for (name, bytes, readers) in readers() {
        for reader in &readers {
            let mut longer = bytes.clone();
            longer.push(0);
            assert_rejected(name, "one appended byte", reader(&longer), longer.len());
        }
    }
}
