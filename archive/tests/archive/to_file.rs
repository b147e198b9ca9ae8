//! An archive written straight into a file, its attachments' bytes handed over one at a time
//! as the writer reaches them (`write_run_archive_to`, what `pipeline archive` does), is the
//! file the in-memory writer gives: byte for byte the committed `tests/corpus/run_archive.mcap`
//! (written by the in-memory writer before the file writer existed) for the sample archive,
//! and the in-memory bytes for random archives. Bytes that do not match the archive's sizes
//! and hashes are refused.

use std::borrow::Cow;
use std::io::{Read, Seek};

use crate::common::*;
use archive::{
    ArchiveError, ArtifactEntry, AttachmentBytes, HeldBytes, InputFile, RunArchive,
    write_run_archive, write_run_archive_to,
};
use proptest::prelude::*;

/// Serves the bytes of `full` to the writer of [`stripped`]`(full)`, each one a fresh copy.
struct Lazy<'a>(&'a RunArchive);

impl AttachmentBytes for Lazy<'_> {
    fn has_artifact_bytes(&self, index: usize, _: &ArtifactEntry) -> bool {
        self.0.artifacts[index].bytes.is_some()
    }

    fn artifact_bytes<'e>(
        &mut self,
        index: usize,
        _: &'e ArtifactEntry,
    ) -> Result<Cow<'e, [u8]>, ArchiveError> {
        Ok(Cow::Owned(self.0.artifacts[index].bytes.clone().unwrap()))
    }

    fn input_bytes<'e>(
        &mut self,
        index: usize,
        _: &'e InputFile,
    ) -> Result<Cow<'e, [u8]>, ArchiveError> {
        Ok(Cow::Owned(self.0.inputs[index].bytes.clone()))
    }
}

/// The archive without the bytes of its artifacts and input files.
fn stripped(a: &RunArchive) -> RunArchive {
    let mut s = a.clone();
    for e in &mut s.artifacts {
        e.bytes = None;
    }
    for i in &mut s.inputs {
        i.bytes = Vec::new();
    }
    s
}

/// The archive written into a temp file from `stripped(a)` and `Lazy(a)`, read back.
fn through_a_file(a: &RunArchive) -> Result<Vec<u8>, ArchiveError> {
    let mut file = write_run_archive_to(&stripped(a), &mut Lazy(a), tempfile::tempfile().unwrap())?;
    file.rewind().unwrap();
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes).unwrap();
    Ok(bytes)
}

#[test]
fn the_sample_archive_written_into_a_file_is_the_committed_in_memory_one() {
    let committed = std::fs::read(corpus_dir().join("run_archive.mcap")).unwrap();
    let a = sample_archive();
    assert!(a.artifacts.iter().any(|e| e.bytes.is_some()) && !a.inputs.is_empty());
    assert!(through_a_file(&a).unwrap() == committed);
    // The archive's own bytes, into a file, too.
    let mut out = std::io::Cursor::new(Vec::new());
    out = write_run_archive_to(&a, &mut HeldBytes, out).unwrap();
    assert!(out.into_inner() == committed);
}

#[test]
fn bytes_that_do_not_match_the_archive_are_refused() {
    let a = sample_archive();
    let i = a.artifacts.iter().position(|e| e.bytes.is_some()).unwrap();
    let mut other = a.clone();
    let bytes = other.artifacts[i].bytes.as_mut().unwrap();
    bytes[0] ^= 1;
    let e = through_a_file_of(&a, &other).unwrap_err().to_string();
    assert!(e.contains("bytes hash to"), "{e}");
    other = a.clone();
    other.artifacts[i].bytes.as_mut().unwrap().push(0);
    let e = through_a_file_of(&a, &other).unwrap_err().to_string();
    assert!(e.contains("bytes are") && e.contains("long"), "{e}");
    other = a.clone();
    other.inputs[0].bytes.push(b'\n');
    let e = through_a_file_of(&a, &other).unwrap_err().to_string();
    assert!(
        e.contains(&format!("input file '{}'", a.inputs[0].path)) && e.contains("bytes hash to"),
        "{e}"
    );
}

/// `stripped(a)` written with the bytes of `served`.
fn through_a_file_of(a: &RunArchive, served: &RunArchive) -> Result<(), ArchiveError> {
    write_run_archive_to(
        &stripped(a),
        &mut Lazy(served),
        tempfile::tempfile().unwrap(),
    )
    .map(|_| ())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_archives_written_into_a_file_are_the_in_memory_bytes(
        a in crate::proptests::run_archive()
    ) {
        let memory = write_run_archive(&a).unwrap();
        prop_assert!(through_a_file(&a).unwrap() == memory);
    }
}
