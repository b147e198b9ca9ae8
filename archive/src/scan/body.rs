//! The scanner's bounds-checked building blocks: the field reader ([`Fields`]) that a record
//! body read from memory ([`Body`]) and one read from a file (`source::Streamed`) share, every
//! error naming the record kind, its offset and the field; reading one record's opcode and
//! length; checking a CRC-32 as MCAP defines it (zero means none was computed).

use std::borrow::Cow;
use std::collections::BTreeMap;

use super::RECORD_PREFIX;
use crate::error::{ArchiveError, RecordKind};

/// The fields MCAP record bodies are made of (little-endian integers, strings with a u32
/// length), read the same way whether the body lies in memory or streams from a file: the
/// two differ only in how they take the next bytes.
pub(super) trait Fields {
    /// The next `n` bytes of the body; fewer left is an error naming `field`.
    fn next_bytes(&mut self, n: u64, field: &str) -> Result<Cow<'_, [u8]>, ArchiveError>;

    /// The record kind and the record's offset, which every error names.
    fn record(&self) -> (RecordKind, u64);

    /// The next `N` bytes as an array.
    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], ArchiveError> {
        let b = self.next_bytes(N as u64, field)?;
        let mut a = [0u8; N];
        // `next_bytes` returned exactly N bytes.
        a.copy_from_slice(&b);
        Ok(a)
    }

    fn u8(&mut self, field: &str) -> Result<u8, ArchiveError> {
        Ok(self.array::<1>(field)?[0])
    }

    fn u16(&mut self, field: &str) -> Result<u16, ArchiveError> {
        self.array(field).map(u16::from_le_bytes)
    }

    fn u32(&mut self, field: &str) -> Result<u32, ArchiveError> {
        self.array(field).map(u32::from_le_bytes)
    }

    fn u64(&mut self, field: &str) -> Result<u64, ArchiveError> {
        self.array(field).map(u64::from_le_bytes)
    }

    /// A u32 length and that many bytes of UTF-8.
    fn string(&mut self, field: &str) -> Result<String, ArchiveError> {
        let len = self.u32(field)?;
        let bytes = self.next_bytes(u64::from(len), field)?.into_owned();
        String::from_utf8(bytes).map_err(|e| {
            let (kind, offset) = self.record();
            corrupt(
                kind,
                offset,
                format!("field '{field}' is not valid UTF-8 ({e})"),
            )
        })
    }
}

/// A bounds-checked cursor over one record's body; every error names the record and offset.
pub(super) struct Body<'a> {
    data: &'a [u8],
    pub(super) pos: usize,
    kind: RecordKind,
    /// Absolute offset of the record (its opcode byte).
    offset: u64,
}

impl Fields for Body<'_> {
    fn next_bytes(&mut self, n: u64, field: &str) -> Result<Cow<'_, [u8]>, ArchiveError> {
        self.take(n, field).map(Cow::Borrowed)
    }

    fn record(&self) -> (RecordKind, u64) {
        (self.kind, self.offset)
    }
}

impl<'a> Body<'a> {
    pub(super) fn new(data: &'a [u8], kind: RecordKind, offset: u64) -> Self {
        Body {
            data,
            pos: 0,
            kind,
            offset,
        }
    }

    pub(super) fn corrupt(&self, reason: impl Into<String>) -> ArchiveError {
        ArchiveError::Corrupt {
            record: self.kind,
            offset: self.offset,
            reason: reason.into(),
        }
    }

    pub(super) fn take(&mut self, n: u64, field: &str) -> Result<&'a [u8], ArchiveError> {
        let remaining = (self.data.len() - self.pos) as u64;
        if n > remaining {
            return Err(short_field(
                self.kind,
                self.offset,
                field,
                n,
                self.pos as u64,
                remaining,
            ));
        }
        // n <= remaining <= usize::MAX, so the cast is lossless.
        let start = self.pos;
        self.pos += n as usize;
        Ok(&self.data[start..self.pos])
    }

    pub(super) fn bytes_u32(&mut self, field: &str) -> Result<&'a [u8], ArchiveError> {
        let len = self.u32(field)?;
        self.take(u64::from(len), field)
    }

    pub(super) fn bytes_u64(&mut self, field: &str) -> Result<&'a [u8], ArchiveError> {
        let len = self.u64(field)?;
        self.take(len, field)
    }

    pub(super) fn rest(&mut self) -> &'a [u8] {
        let start = self.pos;
        self.pos = self.data.len();
        &self.data[start..]
    }

    pub(super) fn string_map(
        &mut self,
        field: &str,
    ) -> Result<BTreeMap<String, String>, ArchiveError> {
        let map_bytes = self.bytes_u32(field)?;
        let mut inner = Body::new(map_bytes, self.kind, self.offset);
        let mut map = BTreeMap::new();
        while inner.pos < inner.data.len() {
            let k = inner.string(&format!("{field} key"))?;
            let v = inner.string(&format!("{field} value"))?;
            if map.contains_key(&k) {
                return Err(self.corrupt(format!("field '{field}' repeats the key '{k}'")));
            }
            map.insert(k, v);
        }
        Ok(map)
    }

    pub(super) fn u16_u64_map(&mut self, field: &str) -> Result<BTreeMap<u16, u64>, ArchiveError> {
        let map_bytes = self.bytes_u32(field)?;
        let mut inner = Body::new(map_bytes, self.kind, self.offset);
        let mut map = BTreeMap::new();
        while inner.pos < inner.data.len() {
            let k = inner.u16(&format!("{field} key"))?;
            let v = inner.u64(&format!("{field} value"))?;
            if map.insert(k, v).is_some() {
                return Err(self.corrupt(format!("field '{field}' repeats the key {k}")));
            }
        }
        Ok(map)
    }
}

/// The error of a field that needs `n` bytes at position `pos` of a record body that has only
/// `remaining` left.
pub(super) fn short_field(
    kind: RecordKind,
    offset: u64,
    field: &str,
    n: u64,
    pos: u64,
    remaining: u64,
) -> ArchiveError {
    corrupt(
        kind,
        offset,
        format!(
            "field '{field}' needs {n} bytes at position {pos} of the record body, but the \
             body has only {remaining} left (wrong length field?)"
        ),
    )
}

/// The opcode and length of a record at `offset` from `head` (the file's bytes from there,
/// up to 9), with `available` bytes left in the file; returns (kind, body length, end). A
/// record that reaches past the end of the file is a truncation.
pub(super) fn prefix_at(
    head: &[u8],
    offset: u64,
    available: u64,
) -> Result<(RecordKind, u64, u64), ArchiveError> {
    if available < RECORD_PREFIX || head.len() < RECORD_PREFIX as usize {
        let what = match head.first() {
            Some(op) => RecordKind(*op).to_string(),
            None => "record".to_string(),
        };
        return Err(ArchiveError::Truncated {
            record: format!("{what} opcode and length"),
            offset,
            needed: RECORD_PREFIX,
            available,
        });
    }
    let kind = RecordKind(head[0]);
    let mut len_bytes = [0u8; 8];
    len_bytes.copy_from_slice(&head[1..9]);
    let len = u64::from_le_bytes(len_bytes);
    let needed = RECORD_PREFIX.saturating_add(len);
    if needed > available {
        return Err(ArchiveError::Truncated {
            record: kind.to_string(),
            offset,
            needed,
            available,
        });
    }
    Ok((kind, len, offset + needed))
}

/// Reads the opcode and length of the record at `offset` and returns (kind, body, end).
pub(super) fn record_at(
    bytes: &[u8],
    offset: u64,
) -> Result<(RecordKind, &[u8], u64), ArchiveError> {
    let available = (bytes.len() as u64).saturating_sub(offset);
    let start = bytes
        .len()
        .min(usize::try_from(offset).unwrap_or(usize::MAX));
    let head = &bytes[start..bytes.len().min(start + RECORD_PREFIX as usize)];
    let (kind, _, end) = prefix_at(head, offset, available)?;
    // end <= bytes.len(): the casts are lossless.
    Ok((
        kind,
        &bytes[start + RECORD_PREFIX as usize..end as usize],
        end,
    ))
}

pub(super) fn check_crc(
    kind: RecordKind,
    offset: u64,
    covered: &'static str,
    stored: u32,
    data: &[&[u8]],
) -> Result<(), ArchiveError> {
    if stored == 0 {
        // The specification: zero means "no CRC was computed".
        return Ok(());
    }
    let mut h = crc32fast::Hasher::new();
    for d in data {
        h.update(d);
    }
    check_crc_value(kind, offset, covered, stored, h.finalize())
}

/// [`check_crc`] of a CRC computed as the bytes went by.
pub(super) fn check_crc_value(
    kind: RecordKind,
    offset: u64,
    covered: &'static str,
    stored: u32,
    computed: u32,
) -> Result<(), ArchiveError> {
    if stored != 0 && computed != stored {
        return Err(ArchiveError::Crc {
            record: kind,
            offset,
            covered,
            stored,
            computed,
        });
    }
    Ok(())
}

pub(super) fn hex_preview(b: &[u8]) -> String {
    if b.is_empty() {
        return "empty".into();
    }
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

pub(super) fn corrupt(kind: RecordKind, offset: u64, reason: impl Into<String>) -> ArchiveError {
    ArchiveError::Corrupt {
        record: kind,
        offset,
        reason: reason.into(),
    }
}
