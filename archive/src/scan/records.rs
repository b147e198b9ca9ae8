//! The scanner's readers of the records that carry content: Schema, Channel and Message
//! records (in the data section, in chunks, repeated in the summary), Attachment records
//! (CRC checked) and Metadata records. Schema and Channel ids are defined once; a repeat must
//! define the same thing.

use std::borrow::Cow;

use super::body::{Fields, check_crc, check_crc_value};
use super::source::{FileSource, Streamed};
use super::{
    AttachmentRec, Body, ChannelRec, MessageRec, MetadataRec, RECORD_PREFIX, Scanner, SchemaRec,
    corrupt, define_once,
};
use crate::error::{ArchiveError, RecordKind};

/// What an Attachment record's CRC covers.
const ATTACHMENT_COVERED: &str = "the attachment's fields and data";

/// How a record's bytes are kept: borrowed from the file (`Cow::Borrowed`), or copied out of
/// a decompressed chunk, which the scan does not keep.
pub(super) type Keep<'a, 'b> = fn(&'b [u8]) -> Cow<'a, [u8]>;

impl<'a> Scanner<'a> {
    /// A Schema record. One with id 0 is invalid and, as the specification asks, ignored.
    pub(super) fn schema<'b>(
        &mut self,
        body: &'b [u8],
        offset: u64,
        in_summary: Option<&mut Vec<(RecordKind, u64, u64)>>,
        keep: Keep<'a, 'b>,
    ) -> Result<(), ArchiveError> {
        let kind = RecordKind::SCHEMA;
        let mut b = Body::new(body, kind, offset);
        let id = b.u16("id")?;
        let name = b.string("name")?;
        let encoding = b.string("encoding")?;
        let data = b.bytes_u32("data")?;
        if let Some(records) = in_summary {
            records.push((kind, offset, offset + RECORD_PREFIX + body.len() as u64));
        }
        if id == 0 {
            return Ok(());
        }
        let rec = SchemaRec {
            offset,
            id,
            name,
            encoding,
            data: keep(data),
        };
        let same = |a: &SchemaRec, b: &SchemaRec| {
            a.name == b.name && a.encoding == b.encoding && a.data == b.data
        };
        define_once(
            &mut self.out.schemas,
            (id, rec),
            |r| r.offset,
            same,
            kind,
            "schema",
        )
    }

    pub(super) fn channel(
        &mut self,
        body: &[u8],
        offset: u64,
        in_summary: Option<&mut Vec<(RecordKind, u64, u64)>>,
    ) -> Result<(), ArchiveError> {
        let kind = RecordKind::CHANNEL;
        let mut b = Body::new(body, kind, offset);
        let id = b.u16("id")?;
        let schema_id = b.u16("schema_id")?;
        let topic = b.string("topic")?;
        let message_encoding = b.string("message_encoding")?;
        let metadata = b.string_map("metadata")?;
        if schema_id != 0 && !self.out.schemas.contains_key(&schema_id) {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "channel {id} ('{topic}') refers to schema id {schema_id}, which no earlier Schema record defines"
                ),
            ));
        }
        let rec = ChannelRec {
            offset,
            id,
            schema_id,
            topic,
            message_encoding,
            metadata,
        };
        if let Some(records) = in_summary {
            records.push((kind, offset, offset + RECORD_PREFIX + body.len() as u64));
        }
        let same = |a: &ChannelRec, b: &ChannelRec| {
            a.schema_id == b.schema_id
                && a.topic == b.topic
                && a.message_encoding == b.message_encoding
                && a.metadata == b.metadata
        };
        define_once(
            &mut self.out.channels,
            (id, rec),
            |r| r.offset,
            same,
            kind,
            "channel",
        )
    }

    /// `chunk`: (chunk number, offset of the message relative to the chunk's records).
    pub(super) fn message<'b>(
        &mut self,
        body: &'b [u8],
        offset: u64,
        chunk: Option<(usize, u64)>,
        keep: Keep<'a, 'b>,
    ) -> Result<(), ArchiveError> {
        let kind = RecordKind::MESSAGE;
        let mut b = Body::new(body, kind, offset);
        let channel_id = b.u16("channel_id")?;
        let sequence = b.u32("sequence")?;
        let log_time = b.u64("log_time")?;
        let publish_time = b.u64("publish_time")?;
        let data = b.rest();
        if !self.out.channels.contains_key(&channel_id) {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "message on channel id {channel_id}, which no earlier Channel record defines"
                ),
            ));
        }
        if let Some((c, rel)) = chunk {
            let chunk = &self.out.chunks[c];
            if log_time < chunk.message_start_time || log_time > chunk.message_end_time {
                return Err(corrupt(
                    kind,
                    offset,
                    format!(
                        "log_time {log_time} lies outside its chunk's range {}..={} (chunk at offset {})",
                        chunk.message_start_time, chunk.message_end_time, chunk.offset
                    ),
                ));
            }
            self.chunk_messages[c].insert(rel, self.out.messages.len());
        }
        self.out.messages.push(MessageRec {
            offset,
            channel_id,
            sequence,
            log_time,
            publish_time,
            data: keep(data),
        });
        Ok(())
    }

    pub(super) fn attachment<'b>(
        &mut self,
        body: &'b [u8],
        offset: u64,
        end: u64,
        keep: Keep<'a, 'b>,
    ) -> Result<(), ArchiveError> {
        let kind = RecordKind::ATTACHMENT;
        let mut b = Body::new(body, kind, offset);
        let log_time = b.u64("log_time")?;
        let create_time = b.u64("create_time")?;
        let name = b.string("name")?;
        let media_type = b.string("media_type")?;
        let data = b.bytes_u64("data")?;
        let covered_end = b.pos;
        let crc = b.u32("crc")?;
        check_crc(
            kind,
            offset,
            ATTACHMENT_COVERED,
            crc,
            &[&body[..covered_end]],
        )?;
        let data_start = covered_end - data.len();
        self.out.attachments.push(AttachmentRec {
            offset,
            length: end - offset,
            log_time,
            create_time,
            name,
            media_type,
            data_offset: offset + RECORD_PREFIX + data_start as u64,
            data_len: data.len() as u64,
            blake3: blake3::hash(data),
            data: match keep(data) {
                Cow::Borrowed(d) => Some(d),
                // Not the file's own bytes: read them from the file when needed.
                Cow::Owned(_) => None,
            },
        });
        Ok(())
    }

    pub(super) fn metadata_rec(
        &mut self,
        body: &[u8],
        offset: u64,
        end: u64,
    ) -> Result<(), ArchiveError> {
        let mut b = Body::new(body, RecordKind::METADATA, offset);
        let name = b.string("name")?;
        let metadata = b.string_map("metadata")?;
        self.out.metadata.push(MetadataRec {
            offset,
            length: end - offset,
            name,
            metadata,
        });
        Ok(())
    }
}

/// An Attachment record of a file read front to back (at `offset`, its body `len` bytes):
/// its fields read one by one, its data streamed through the record's CRC, the data
/// section's CRC (`section`) and blake3, never held.
pub(super) fn attachment_streamed(
    src: &mut FileSource,
    section: &mut crc32fast::Hasher,
    offset: u64,
    len: u64,
) -> Result<AttachmentRec<'static>, ArchiveError> {
    let kind = RecordKind::ATTACHMENT;
    let mut b = Streamed::new(src, section, kind, offset, len)?;
    let log_time = b.u64("log_time")?;
    let create_time = b.u64("create_time")?;
    let name = b.string("name")?;
    let media_type = b.string("media_type")?;
    // The data starts after its 8-byte length.
    let data_start = b.pos + 8;
    let blake3 = b.hashed_bytes_u64("data")?;
    let data_len = b.pos - data_start;
    let computed = b.end_covered();
    let crc = b.u32("crc")?;
    b.skip_rest()?;
    check_crc_value(kind, offset, ATTACHMENT_COVERED, crc, computed)?;
    Ok(AttachmentRec {
        offset,
        length: RECORD_PREFIX + len,
        log_time,
        create_time,
        name,
        media_type,
        data_offset: offset + RECORD_PREFIX + data_start,
        data_len,
        blake3,
        data: None,
    })
}
