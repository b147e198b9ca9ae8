//! Where the scanner reads an MCAP file from: bytes in memory, whose records it borrows, or an
//! open file read front to back, whose records it copies out one at a time.
//!
//! Why a file source: a run archive is mostly attachments (every artifact and input file), and
//! reading it whole, then copying each attachment out, held it twice (issue 29.22). Read from a
//! file, an Attachment record's data is never held: [`Streamed`] passes it in pieces through
//! the record's CRC, the data section's CRC and its blake3 hash, and keeps only where it lies;
//! every other record is copied out and checked as from memory. So a scan holds about one
//! chunk plus what it reports (schemas, messages, metadata), whatever the attachments weigh.

use std::borrow::Cow;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};

use super::RECORD_PREFIX;
use super::body::{Fields, prefix_at, short_field};
use crate::error::{ArchiveError, RecordKind};

/// How many bytes of an attachment's data pass through the hashes at a time.
const PIECE: usize = 64 * 1024;

/// The file a scan reads.
pub(super) enum Source<'a> {
    Memory(&'a [u8]),
    File(FileSource),
}

/// An open file, read front to back.
pub(super) struct FileSource {
    reader: BufReader<File>,
    /// Where the reader stands.
    pos: u64,
    len: u64,
    /// The file's name, for I/O errors.
    name: String,
}

impl FileSource {
    pub(super) fn new(file: File, name: &str) -> Result<FileSource, ArchiveError> {
        let len = file.metadata().map_err(|e| io_error(name, &e))?.len();
        Ok(FileSource {
            reader: BufReader::with_capacity(PIECE, file),
            pos: 0,
            len,
            name: name.to_string(),
        })
    }

    fn seek_to(&mut self, offset: u64) -> Result<(), ArchiveError> {
        if offset != self.pos {
            self.reader
                .seek(SeekFrom::Start(offset))
                .map_err(|e| io_error(&self.name, &e))?;
            self.pos = offset;
        }
        Ok(())
    }

    /// Fills `buf` from where the reader stands.
    fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), ArchiveError> {
        self.reader
            .read_exact(buf)
            .map_err(|e| io_error(&self.name, &e))?;
        self.pos += buf.len() as u64;
        Ok(())
    }

    /// `n` bytes at `offset`, which the caller checked lie in the file.
    fn read_at(&mut self, offset: u64, n: u64) -> Result<Vec<u8>, ArchiveError> {
        self.seek_to(offset)?;
        let mut out = Vec::new();
        let want = usize::try_from(n).ok();
        if want.is_none_or(|w| out.try_reserve_exact(w).is_err()) {
            return Err(ArchiveError::Io {
                path: self.name.clone(),
                reason: format!("cannot hold a record of {n} bytes at offset {offset}"),
            });
        }
        out.resize(n as usize, 0);
        self.read_exact(&mut out)?;
        Ok(out)
    }
}

fn io_error(name: &str, e: &std::io::Error) -> ArchiveError {
    ArchiveError::Io {
        path: name.to_string(),
        reason: e.to_string(),
    }
}

impl<'a> Source<'a> {
    pub(super) fn len(&self) -> u64 {
        match self {
            Source::Memory(b) => b.len() as u64,
            Source::File(f) => f.len,
        }
    }

    /// `n` bytes at `offset`, which the caller checked lie in the file: borrowed from memory,
    /// copied from a file.
    pub(super) fn bytes(&mut self, offset: u64, n: u64) -> Result<Cow<'a, [u8]>, ArchiveError> {
        match self {
            // offset + n <= len <= usize::MAX: the casts are lossless.
            Source::Memory(b) => Ok(Cow::Borrowed(&b[offset as usize..(offset + n) as usize])),
            Source::File(f) => f.read_at(offset, n).map(Cow::Owned),
        }
    }

    /// Up to `n` bytes at `offset` (fewer where the file ends).
    pub(super) fn up_to(&mut self, offset: u64, n: u64) -> Result<Cow<'a, [u8]>, ArchiveError> {
        let n = n.min(self.len().saturating_sub(offset));
        self.bytes(offset.min(self.len()), n)
    }

    /// The opcode and length of the record at `offset`; returns (kind, body length, end).
    /// A record that reaches past the end of the file is a truncation.
    pub(super) fn record_prefix(
        &mut self,
        offset: u64,
    ) -> Result<(RecordKind, u64, u64), ArchiveError> {
        let head = self.up_to(offset, RECORD_PREFIX)?;
        prefix_at(&head, offset, self.len().saturating_sub(offset))
    }
}

/// The opcode and length bytes in front of a record, as the file holds them.
pub(super) fn prefix_bytes(kind: RecordKind, len: u64) -> [u8; 9] {
    let mut p = [0u8; 9];
    p[0] = kind.0;
    p[1..].copy_from_slice(&len.to_le_bytes());
    p
}

/// One record's body read field by field from a file, every byte passed to the CRC of the
/// section it stands in, and (up to [`Streamed::end_covered`]) to the record's own CRC.
pub(super) struct Streamed<'s> {
    src: &'s mut FileSource,
    section: &'s mut crc32fast::Hasher,
    record: crc32fast::Hasher,
    covering: bool,
    kind: RecordKind,
    /// Absolute offset of the record (its opcode byte).
    offset: u64,
    /// Position within the body, and the body's length.
    pub(super) pos: u64,
    len: u64,
}

impl Fields for Streamed<'_> {
    fn next_bytes(&mut self, n: u64, field: &str) -> Result<Cow<'_, [u8]>, ArchiveError> {
        self.take(n, field).map(Cow::Owned)
    }

    fn record(&self) -> (RecordKind, u64) {
        (self.kind, self.offset)
    }
}

impl<'s> Streamed<'s> {
    /// The body of the record at `offset` whose body is `len` bytes long.
    pub(super) fn new(
        src: &'s mut FileSource,
        section: &'s mut crc32fast::Hasher,
        kind: RecordKind,
        offset: u64,
        len: u64,
    ) -> Result<Self, ArchiveError> {
        src.seek_to(offset + RECORD_PREFIX)?;
        Ok(Streamed {
            src,
            section,
            record: crc32fast::Hasher::new(),
            covering: true,
            kind,
            offset,
            pos: 0,
            len,
        })
    }

    /// Passes the next `n` bytes to `each` piece by piece (and to the CRCs).
    fn pass(
        &mut self,
        n: u64,
        field: &str,
        each: &mut dyn FnMut(&[u8]),
    ) -> Result<(), ArchiveError> {
        let remaining = self.len - self.pos;
        if n > remaining {
            return Err(short_field(
                self.kind,
                self.offset,
                field,
                n,
                self.pos,
                remaining,
            ));
        }
        let mut buf = vec![0u8; PIECE.min(n as usize)];
        let mut left = n;
        while left > 0 {
            let piece = &mut buf[..PIECE.min(left as usize)];
            self.src.read_exact(piece)?;
            self.section.update(piece);
            if self.covering {
                self.record.update(piece);
            }
            each(piece);
            left -= piece.len() as u64;
        }
        self.pos += n;
        Ok(())
    }

    fn take(&mut self, n: u64, field: &str) -> Result<Vec<u8>, ArchiveError> {
        let mut out = Vec::new();
        self.pass(n, field, &mut |p| out.extend_from_slice(p))?;
        Ok(out)
    }

    /// A u64 length and that many bytes, streamed through blake3: returns their hash.
    pub(super) fn hashed_bytes_u64(&mut self, field: &str) -> Result<blake3::Hash, ArchiveError> {
        let len = self.u64(field)?;
        let mut h = blake3::Hasher::new();
        self.pass(len, field, &mut |p| {
            h.update(p);
        })?;
        Ok(h.finalize())
    }

    /// The record's own CRC covers the bytes read so far: what follows is not covered.
    pub(super) fn end_covered(&mut self) -> u32 {
        self.covering = false;
        self.record.clone().finalize()
    }

    /// The rest of the body (fields of a later version, which readers ignore), passed to the
    /// section's CRC only.
    pub(super) fn skip_rest(&mut self) -> Result<(), ArchiveError> {
        let rest = self.len - self.pos;
        self.pass(rest, "(rest)", &mut |_| {})
    }
}
