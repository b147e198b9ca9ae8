//! A run archive read from its file without holding it: what `pipeline inspect` and
//! `pipeline run --from-archive` open.
//!
//! [`crate::read_run_archive`] takes the file's bytes and hands back every attachment copied
//! out, so the archive is held twice (issue 29.22: a 1 GiB archive needed 2 GiB). Here the
//! file is scanned front to back ([`crate::scan::scan_file`]): every record and CRC is
//! checked and every attachment hashed as it streams by, but only the small parts are kept
//! (events, metrics, manifest, the pipeline file and the lock). An input file's or an
//! artifact's bytes are read when asked for, one at a time, and hashed again on the way
//! (the file may have changed since the scan). Peak memory is about the largest attachment
//! asked for, plus what the small parts weigh.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use crate::error::ArchiveError;
use crate::inspect::{InspectReport, report};
use crate::run_archive::{Decoded, RunArchive, Span, decode, first_mismatch};
use crate::scan::scan_file;

/// A checked run archive on disk; its input files' and artifacts' bytes stay in the file.
pub struct RunArchiveFile {
    file: File,
    /// The path as given, for errors.
    name: String,
    decoded: Decoded,
}

impl RunArchiveFile {
    /// Opens the run archive at `path` and checks it as [`crate::inspect`] does: structural
    /// damage is an error, a hash mismatch is reported per attachment
    /// ([`RunArchiveFile::check_hashes`] turns the first into an error).
    pub fn open(path: &Path) -> Result<RunArchiveFile, ArchiveError> {
        let name = path.display().to_string();
        let io = |e: std::io::Error| ArchiveError::Io {
            path: name.clone(),
            reason: e.to_string(),
        };
        let file = File::open(path).map_err(io)?;
        let scanned = scan_file(file.try_clone().map_err(io)?, &name)?;
        let decoded = decode(&scanned, &mut |a| read_span(&file, &name, &Span::of(a)))?;
        Ok(RunArchiveFile {
            file,
            name,
            decoded,
        })
    }

    /// The archive as plain data, without the bytes of its input files (`bytes` empty) and
    /// artifacts (`bytes: None`): read those with [`RunArchiveFile::input_bytes`] and
    /// [`RunArchiveFile::artifact_bytes`].
    pub fn archive(&self) -> &RunArchive {
        &self.decoded.archive
    }

    /// What [`crate::inspect`] reports for the same bytes.
    pub fn inspect(&self) -> InspectReport {
        report(&self.decoded)
    }

    /// The first attachment whose bytes do not match its recorded hash, as the
    /// [`ArchiveError::HashMismatch`] that [`crate::read_run_archive`] gives.
    pub fn check_hashes(&self) -> Result<(), ArchiveError> {
        first_mismatch(&self.decoded)
    }

    /// The bytes of input file `i` (as `archive().inputs` lists them), hashed again.
    pub fn input_bytes(&self, i: usize) -> Result<Vec<u8>, ArchiveError> {
        let span = self
            .decoded
            .input_spans
            .get(i)
            .ok_or_else(|| self.no_such("input", i))?;
        read_span(&self.file, &self.name, span)
    }

    /// The bytes of artifact `i` (as `archive().artifacts` lists them), hashed again; `None`
    /// when only its hash was archived.
    pub fn artifact_bytes(&self, i: usize) -> Result<Option<Vec<u8>>, ArchiveError> {
        let span = self
            .decoded
            .artifact_spans
            .get(i)
            .ok_or_else(|| self.no_such("artifact", i))?;
        span.as_ref()
            .map(|s| read_span(&self.file, &self.name, s))
            .transpose()
    }

    fn no_such(&self, what: &str, i: usize) -> ArchiveError {
        ArchiveError::InvalidInput {
            what: format!("{what} {i} of {}", self.name),
            reason: format!("the archive has no {what} {i}"),
        }
    }
}

/// The bytes `span` names in `file`, which must still hash to what the scan found.
fn read_span(mut file: &File, name: &str, span: &Span) -> Result<Vec<u8>, ArchiveError> {
    let io = |reason: String| ArchiveError::Io {
        path: name.to_string(),
        reason,
    };
    let len = usize::try_from(span.len).map_err(|_| io(format!("{} bytes", span.len)))?;
    let mut out = Vec::new();
    out.try_reserve_exact(len).map_err(|e| {
        io(format!(
            "cannot hold the attachment at offset {} ({len} bytes): {e}",
            span.record
        ))
    })?;
    file.seek(SeekFrom::Start(span.offset))
        .and_then(|_| file.take(span.len).read_to_end(&mut out))
        .map_err(|e| io(e.to_string()))?;
    if out.len() != len || blake3::hash(&out) != span.blake3 {
        return Err(io(format!(
            "the attachment at offset {} changed since the archive was checked",
            span.record
        )));
    }
    Ok(out)
}
