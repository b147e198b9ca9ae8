//! The scanner's Chunk and MessageIndex records: a chunk's records are decompressed (zstd or
//! lz4, pure Rust, within the size caps below), checked against the chunk's CRC and walked
//! as Schema, Channel and Message records; the MessageIndex records after it must point at
//! its messages.
//!
//! Why caps: a compressed chunk declares its uncompressed size, and a few bytes of zstd can
//! claim gigabytes. Every byte an uncompressed file makes the reader hold is a byte of the
//! file; a compressed one is held to [`MAX_CHUNK_UNCOMPRESSED`] per chunk and
//! [`MAX_FILE_UNCOMPRESSED`] per file, and a decoder never produces more than the chunk
//! declares.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Read;

use super::body::{Fields, check_crc};
use super::records::Keep;
use super::{Body, ChunkRec, RECORD_PREFIX, Scanner, corrupt, record_at};
use crate::error::{ArchiveError, RecordKind};

/// The most bytes one compressed chunk may decompress to (1 GiB; rosbag2 and the reference
/// writers make chunks of 1 to 4 MiB).
pub const MAX_CHUNK_UNCOMPRESSED: u64 = 1 << 30;
/// The most bytes all of a file's compressed chunks together may decompress to (4 GiB).
pub const MAX_FILE_UNCOMPRESSED: u64 = 4 << 30;

/// A Chunk record's fields before its records.
struct ChunkHead<'a> {
    message_start_time: u64,
    message_end_time: u64,
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compression: String,
    records: &'a [u8],
    /// Absolute offset of the `records` bytes.
    records_start: u64,
}

impl<'a> ChunkHead<'a> {
    fn read(body: &'a [u8], offset: u64) -> Result<Self, ArchiveError> {
        let mut b = Body::new(body, RecordKind::CHUNK, offset);
        let message_start_time = b.u64("message_start_time")?;
        let message_end_time = b.u64("message_end_time")?;
        let uncompressed_size = b.u64("uncompressed_size")?;
        let uncompressed_crc = b.u32("uncompressed_crc")?;
        let compression = b.string("compression")?;
        let records = b.bytes_u64("records")?;
        // Fields after `records` are a later version's: the specification asks readers to
        // ignore them.
        let records_start = offset + RECORD_PREFIX + b.pos as u64 - records.len() as u64;
        Ok(ChunkHead {
            message_start_time,
            message_end_time,
            uncompressed_size,
            uncompressed_crc,
            compression,
            records,
            records_start,
        })
    }
}

impl<'a> Scanner<'a> {
    pub(super) fn chunk<'b>(
        &mut self,
        body: &'b [u8],
        offset: u64,
        end: u64,
        keep: Keep<'a, 'b>,
    ) -> Result<(), ArchiveError> {
        let kind = RecordKind::CHUNK;
        let head = ChunkHead::read(body, offset)?;
        let decompressed = match head.compression.as_str() {
            "" => None,
            "zstd" | "lz4" => Some(self.decompress(&head, offset)?),
            _ => {
                return Err(ArchiveError::UnsupportedCompression {
                    record: kind,
                    offset,
                    compression: head.compression,
                });
            }
        };
        let records: &[u8] = decompressed.as_deref().unwrap_or(head.records);
        if head.uncompressed_size != records.len() as u64 {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "uncompressed_size is {} but the uncompressed records are {} bytes",
                    head.uncompressed_size,
                    records.len()
                ),
            ));
        }
        check_crc(
            kind,
            offset,
            "the chunk's records",
            head.uncompressed_crc,
            &[records],
        )?;
        let c = self.out.chunks.len();
        self.out.chunks.push(ChunkRec {
            offset,
            length: end - offset,
            message_start_time: head.message_start_time,
            message_end_time: head.message_end_time,
            compression: head.compression.clone(),
            compressed_size: head.records.len() as u64,
            uncompressed_size: head.uncompressed_size,
            message_index_offsets: BTreeMap::new(),
            message_index_length: 0,
        });
        self.chunk_messages.push(BTreeMap::new());
        match &decompressed {
            None => self.chunk_records(c, head.records, Some(head.records_start), keep)?,
            Some(data) => self.chunk_records(c, data, None, |d| Cow::Owned(d.to_vec()))?,
        }
        self.open_chunk = Some(c);
        Ok(())
    }

    /// The chunk's records, decompressed within the caps; the decoder is never asked for
    /// more than the chunk declares.
    fn decompress(&mut self, head: &ChunkHead<'_>, offset: u64) -> Result<Vec<u8>, ArchiveError> {
        let kind = RecordKind::CHUNK;
        let declared = head.uncompressed_size;
        let left = MAX_FILE_UNCOMPRESSED.saturating_sub(self.decompressed);
        if declared > MAX_CHUNK_UNCOMPRESSED || declared > left {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "its {} records declare {declared} uncompressed bytes, over the reader's \
                     limit of {MAX_CHUNK_UNCOMPRESSED} bytes per chunk and \
                     {MAX_FILE_UNCOMPRESSED} per file ({} used by earlier chunks)",
                    head.compression, self.decompressed
                ),
            ));
        }
        let decoded = decode_frames(&head.compression, head.records, declared).map_err(|e| {
            corrupt(
                kind,
                offset,
                format!("its {} records do not decompress: {e}", head.compression),
            )
        })?;
        self.decompressed += decoded.len() as u64;
        Ok(decoded)
    }

    /// Walks one chunk's (uncompressed) records. `records_start` is their absolute offset in
    /// the file when they are the file's own bytes; records of a compressed chunk are named by
    /// the Chunk record's offset and their position in the decompressed records.
    fn chunk_records<'b>(
        &mut self,
        c: usize,
        records: &'b [u8],
        records_start: Option<u64>,
        keep: Keep<'a, 'b>,
    ) -> Result<(), ArchiveError> {
        let offset = self.out.chunks[c].offset;
        let mut rel = 0u64;
        while rel < records.len() as u64 {
            let (k, inner, inner_end) =
                record_at(records, rel).map_err(|e| inner_truncation(e, offset, records_start))?;
            let abs = records_start.map_or(offset, |s| s + rel);
            match k {
                RecordKind::SCHEMA => self.schema(inner, abs, None, keep)?,
                RecordKind::CHANNEL => self.channel(inner, abs, None)?,
                RecordKind::MESSAGE => self.message(inner, abs, Some((c, rel)), keep)?,
                _ => {
                    return Err(corrupt(
                        k,
                        abs,
                        format!(
                            "a chunk may hold only Schema, Channel and Message records (chunk at \
                             offset {offset}, position {rel} of its records)"
                        ),
                    ));
                }
            }
            rel = inner_end;
        }
        Ok(())
    }

    pub(super) fn message_index(&mut self, body: &[u8], offset: u64) -> Result<(), ArchiveError> {
        let kind = RecordKind::MESSAGE_INDEX;
        let Some(c) = self.open_chunk else {
            return Err(corrupt(
                kind,
                offset,
                "a MessageIndex record must directly follow a Chunk record or another MessageIndex",
            ));
        };
        let mut b = Body::new(body, kind, offset);
        let channel_id = b.u16("channel_id")?;
        let entries = b.bytes_u32("records")?;
        if !entries.len().is_multiple_of(16) {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "its entries are {} bytes, not a multiple of 16",
                    entries.len()
                ),
            ));
        }
        let mut eb = Body::new(entries, kind, offset);
        let mut n = 0usize;
        while eb.pos < entries.len() {
            let log_time = eb.u64("log_time")?;
            let rel = eb.u64("offset")?;
            let Some(&mi) = self.chunk_messages[c].get(&rel) else {
                return Err(corrupt(
                    kind,
                    offset,
                    format!(
                        "entry {n} points at chunk offset {rel}, where no Message record starts (chunk at offset {})",
                        self.out.chunks[c].offset
                    ),
                ));
            };
            let m = &self.out.messages[mi];
            if m.channel_id != channel_id || m.log_time != log_time {
                return Err(corrupt(
                    kind,
                    offset,
                    format!(
                        "entry {n} says channel {channel_id}, log_time {log_time}, but the message there (offset {}) has channel {}, log_time {}",
                        m.offset, m.channel_id, m.log_time
                    ),
                ));
            }
            n += 1;
        }
        let chunk = &mut self.out.chunks[c];
        if chunk
            .message_index_offsets
            .insert(channel_id, offset)
            .is_some()
        {
            return Err(corrupt(
                kind,
                offset,
                format!("a second MessageIndex for channel {channel_id} after the same chunk"),
            ));
        }
        chunk.message_index_length += RECORD_PREFIX + body.len() as u64;
        self.open_chunk = Some(c);
        Ok(())
    }
}

/// A record inside a chunk that runs past the chunk's records: in an uncompressed chunk a
/// truncation at its absolute offset, in a compressed one a corrupt Chunk record.
fn inner_truncation(e: ArchiveError, chunk: u64, records_start: Option<u64>) -> ArchiveError {
    match (e, records_start) {
        (
            ArchiveError::Truncated {
                record,
                offset,
                needed,
                available,
            },
            Some(start),
        ) => ArchiveError::Truncated {
            record: format!("{record} inside the Chunk record at offset {chunk},"),
            offset: start + offset,
            needed,
            available,
        },
        (
            ArchiveError::Truncated {
                record,
                offset,
                needed,
                available,
            },
            None,
        ) => corrupt(
            RecordKind::CHUNK,
            chunk,
            format!(
                "its decompressed records end inside a record: {record} at position {offset} \
                 needs {needed} bytes but only {available} remain"
            ),
        ),
        (other, _) => other,
    }
}

/// Decodes `data` (one or more zstd or lz4 frames) to at most `limit` bytes; more is an
/// error, so that a chunk cannot make the reader hold more than it declares.
fn decode_frames(compression: &str, data: &[u8], limit: u64) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    if compression == "lz4" {
        // The frame decoder reads concatenated frames and checks their checksums.
        let decoder = lz4_flex::frame::FrameDecoder::new(data);
        read_capped(decoder, limit, &mut out)?;
        return Ok(out);
    }
    let mut input = data;
    while !input.is_empty() {
        let decoder = match ruzstd::decoding::StreamingDecoder::new(&mut input) {
            Ok(d) => d,
            Err(ruzstd::decoding::errors::FrameDecoderError::ReadFrameHeaderError(
                ruzstd::decoding::errors::ReadFrameHeaderError::SkipFrame { length, .. },
            )) => {
                // A skippable frame (user data): its length follows its 8-byte header.
                input = input
                    .get(length as usize..)
                    .ok_or("a skippable frame runs past the data")?;
                continue;
            }
            Err(e) => return Err(e.to_string()),
        };
        let left = limit - out.len() as u64;
        let decoder = read_capped(decoder, left, &mut out)?;
        let frame = &decoder.decoder;
        if let (Some(stored), Some(computed)) = (
            frame.get_checksum_from_data(),
            frame.get_calculated_checksum(),
        ) && stored != computed
        {
            return Err(format!(
                "a zstd frame's checksum is {stored:#010x} but its content hashes to {computed:#010x}"
            ));
        }
    }
    Ok(out)
}

/// Reads `reader` to its end into `out`, failing once it gives more than `limit` bytes.
fn read_capped<R: Read>(reader: R, limit: u64, out: &mut Vec<u8>) -> Result<R, String> {
    let before = out.len();
    let mut taken = reader.take(limit.saturating_add(1));
    taken.read_to_end(out).map_err(|e| e.to_string())?;
    if (out.len() - before) as u64 > limit {
        return Err(format!(
            "they decompress to more than the {limit} bytes the chunk declares"
        ));
    }
    Ok(taken.into_inner())
}
