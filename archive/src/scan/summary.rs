//! The scanner's checks of the summary section against the data section, after the
//! whole file has been read: the Footer's offsets and CRC, every ChunkIndex,
//! AttachmentIndex and MetadataIndex against the record it points at, the Statistics against
//! what the file holds, and every SummaryOffset against its group of records.
//!
//! Each check follows the MCAP specification, including what it leaves to writers: an empty
//! `channel_message_counts` map means the statistic is not available, a SummaryOffset may
//! describe an empty group (the reference writers emit one for every index kind, also when
//! the file has no attachments or metadata), and records must be grouped by opcode.

use std::borrow::Cow;
use std::collections::BTreeMap;

use super::body::{Fields, check_crc_value};
use super::source::prefix_bytes;
use super::{Body, Scanner, StatisticsRec, corrupt};
use crate::error::{ArchiveError, RecordKind};

impl<'a> Scanner<'a> {
    pub(super) fn footer(
        &mut self,
        body: &[u8],
        offset: u64,
        summary_start_actual: u64,
        summary_offsets: &[(u64, u8, u64, u64)],
    ) -> Result<(), ArchiveError> {
        let kind = RecordKind::FOOTER;
        let mut b = Body::new(body, kind, offset);
        let summary_start = b.u64("summary_start")?;
        let summary_offset_start = b.u64("summary_offset_start")?;
        let crc_field_end = b.pos;
        let summary_crc = b.u32("summary_crc")?;
        self.out.footer_offset = offset;
        // Summary records stand between the DataEnd record and the summary offset section.
        let summary_end = summary_offsets.first().map_or(offset, |o| o.0);
        let has_summary = summary_end > summary_start_actual;
        let expected_start = if has_summary { summary_start_actual } else { 0 };
        if summary_start != expected_start {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "summary_start is {summary_start} but the summary section starts at {expected_start}"
                ),
            ));
        }
        let expected_offsets_start = summary_offsets.first().map(|o| o.0).unwrap_or(0);
        if summary_offset_start != expected_offsets_start {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "summary_offset_start is {summary_offset_start} but the SummaryOffset records start at {expected_offsets_start}"
                ),
            ));
        }
        // The summary CRC covers the summary section (read so far, from the DataEnd record's
        // end) and the footer up to its CRC field.
        let mut crc = std::mem::take(&mut self.section_crc);
        crc.update(&prefix_bytes(kind, body.len() as u64));
        crc.update(&body[..crc_field_end]);
        check_crc_value(
            kind,
            offset,
            "the summary section and the footer's first fields",
            summary_crc,
            crc.finalize(),
        )?;
        self.out.summary.start = expected_start;
        self.out.summary.summary_offsets = summary_offsets.len();
        Ok(())
    }

    /// The summary section's index records against the records they index.
    pub(super) fn check_indexes(&mut self, p: &PendingIndexes<'a>) -> Result<(), ArchiveError> {
        for (body, offset) in &p.chunk {
            self.check_chunk_index(body, *offset)?;
            self.out.summary.chunk_indexes += 1;
        }
        for (body, offset) in &p.attachment {
            self.check_attachment_index(body, *offset)?;
            self.out.summary.attachment_indexes += 1;
        }
        for (body, offset) in &p.metadata {
            self.check_metadata_index(body, *offset)?;
            self.out.summary.metadata_indexes += 1;
        }
        Ok(())
    }

    /// A ChunkIndex record agrees with the Chunk record it points at.
    fn check_chunk_index(&self, body: &[u8], offset: u64) -> Result<(), ArchiveError> {
        let kind = RecordKind::CHUNK_INDEX;
        let mut b = Body::new(body, kind, offset);
        let start = b.u64("message_start_time")?;
        let end = b.u64("message_end_time")?;
        let chunk_start = b.u64("chunk_start_offset")?;
        let chunk_length = b.u64("chunk_length")?;
        let mi_offsets = b.u16_u64_map("message_index_offsets")?;
        let mi_length = b.u64("message_index_length")?;
        let compression = b.string("compression")?;
        let compressed_size = b.u64("compressed_size")?;
        let uncompressed_size = b.u64("uncompressed_size")?;
        let Some(chunk) = find_by_offset(&self.out.chunks, chunk_start, |c| c.offset) else {
            return Err(corrupt(
                kind,
                offset,
                format!("chunk_start_offset {chunk_start} is not the offset of a Chunk record"),
            ));
        };
        let mut problems = Vec::new();
        if chunk.length != chunk_length {
            problems.push(format!(
                "chunk_length {chunk_length} (the chunk is {} bytes)",
                chunk.length
            ));
        }
        if chunk.message_start_time != start || chunk.message_end_time != end {
            problems.push(format!(
                "time range {start}..={end} (the chunk says {}..={})",
                chunk.message_start_time, chunk.message_end_time
            ));
        }
        if chunk.message_index_offsets != mi_offsets {
            problems.push(format!(
                "message_index_offsets {mi_offsets:?} (found {:?})",
                chunk.message_index_offsets
            ));
        }
        if chunk.message_index_length != mi_length {
            problems.push(format!(
                "message_index_length {mi_length} (found {})",
                chunk.message_index_length
            ));
        }
        if compression != chunk.compression
            || compressed_size != chunk.compressed_size
            || uncompressed_size != chunk.uncompressed_size
        {
            problems.push(format!(
                "compression '{compression}', sizes {compressed_size}/{uncompressed_size} (the \
                 chunk has '{}', {}/{})",
                chunk.compression, chunk.compressed_size, chunk.uncompressed_size
            ));
        }
        if !problems.is_empty() {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "disagrees with the Chunk record at offset {chunk_start}: {}",
                    problems.join("; ")
                ),
            ));
        }
        Ok(())
    }

    /// An AttachmentIndex record agrees with the Attachment record it points at.
    fn check_attachment_index(&self, body: &[u8], offset: u64) -> Result<(), ArchiveError> {
        let kind = RecordKind::ATTACHMENT_INDEX;
        let mut b = Body::new(body, kind, offset);
        let at = b.u64("offset")?;
        let length = b.u64("length")?;
        let log_time = b.u64("log_time")?;
        let create_time = b.u64("create_time")?;
        let data_size = b.u64("data_size")?;
        let name = b.string("name")?;
        let media_type = b.string("media_type")?;
        let Some(a) = find_by_offset(&self.out.attachments, at, |a| a.offset) else {
            return Err(corrupt(
                kind,
                offset,
                format!("offset {at} is not the offset of an Attachment record"),
            ));
        };
        if a.length != length
            || a.log_time != log_time
            || a.create_time != create_time
            || a.data_len != data_size
            || a.name != name
            || a.media_type != media_type
        {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "disagrees with the Attachment record at offset {at}: index says '{name}' ({media_type}), {data_size} data bytes, record length {length}; the record is '{}' ({}), {} data bytes, length {}",
                    a.name, a.media_type, a.data_len, a.length
                ),
            ));
        }
        Ok(())
    }

    /// A MetadataIndex record agrees with the Metadata record it points at.
    fn check_metadata_index(&self, body: &[u8], offset: u64) -> Result<(), ArchiveError> {
        let kind = RecordKind::METADATA_INDEX;
        let mut b = Body::new(body, kind, offset);
        let at = b.u64("offset")?;
        let length = b.u64("length")?;
        let name = b.string("name")?;
        let Some(m) = find_by_offset(&self.out.metadata, at, |m| m.offset) else {
            return Err(corrupt(
                kind,
                offset,
                format!("offset {at} is not the offset of a Metadata record"),
            ));
        };
        if m.length != length || m.name != name {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "disagrees with the Metadata record at offset {at}: index says '{name}', length {length}; the record is '{}', length {}",
                    m.name, m.length
                ),
            ));
        }
        Ok(())
    }

    pub(super) fn check_statistics(&self) -> Result<(), ArchiveError> {
        let Some(st) = &self.out.summary.statistics else {
            return Ok(());
        };
        let kind = RecordKind::STATISTICS;
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        for m in &self.out.messages {
            *counts.entry(m.channel_id).or_default() += 1;
        }
        let (t0, t1) = self
            .out
            .messages
            .iter()
            .fold(None, |acc: Option<(u64, u64)>, m| match acc {
                None => Some((m.log_time, m.log_time)),
                Some((a, b)) => Some((a.min(m.log_time), b.max(m.log_time))),
            })
            .unwrap_or((0, 0));
        let checks: [(&str, u64, u64); 8] = [
            (
                "message_count",
                st.message_count,
                self.out.messages.len() as u64,
            ),
            (
                "schema_count",
                u64::from(st.schema_count),
                self.out.schemas.len() as u64,
            ),
            (
                "channel_count",
                u64::from(st.channel_count),
                self.out.channels.len() as u64,
            ),
            (
                "attachment_count",
                u64::from(st.attachment_count),
                self.out.attachments.len() as u64,
            ),
            (
                "metadata_count",
                u64::from(st.metadata_count),
                self.out.metadata.len() as u64,
            ),
            (
                "chunk_count",
                u64::from(st.chunk_count),
                self.out.chunks.len() as u64,
            ),
            ("message_start_time", st.message_start_time, t0),
            ("message_end_time", st.message_end_time, t1),
        ];
        for (field, stored, found) in checks {
            if stored != found {
                return Err(corrupt(
                    kind,
                    st.offset,
                    format!("{field} is {stored} but the file holds {found}"),
                ));
            }
        }
        // An empty map means the statistic is not available; writers may omit channels with
        // zero messages from a map they do write.
        if st.channel_message_counts.is_empty() {
            return Ok(());
        }
        let stored: BTreeMap<u16, u64> = st
            .channel_message_counts
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, v)| (*k, *v))
            .collect();
        if stored != counts {
            return Err(corrupt(
                kind,
                st.offset,
                format!("channel_message_counts {stored:?} but the file holds {counts:?}"),
            ));
        }
        Ok(())
    }

    /// Summary records grouped by opcode, and each SummaryOffset record against its group:
    /// a group that exists starts and ends where the record says; an empty group (length 0)
    /// has no records and a start inside the summary section (`summary` = its start..end).
    pub(super) fn check_summary_offsets(
        &self,
        offsets: &[(u64, u8, u64, u64)],
        records: &[(RecordKind, u64, u64)],
        summary: (u64, u64),
    ) -> Result<(), ArchiveError> {
        check_grouping(records)?;
        for &(at, op, start, len) in offsets {
            let kind = RecordKind::SUMMARY_OFFSET;
            let group: Vec<_> = records.iter().filter(|r| r.0.0 == op).collect();
            let ok = match (group.first(), group.last()) {
                (Some(first), Some(last)) => {
                    first.1 == start && start.checked_add(len) == Some(last.2)
                }
                _ => len == 0 && (summary.0..=summary.1).contains(&start),
            };
            if !ok {
                return Err(corrupt(
                    kind,
                    at,
                    format!(
                        "group of {} records at {start}..{} does not match the summary section's {} {} records",
                        RecordKind(op).name(),
                        start.saturating_add(len),
                        group.len(),
                        RecordKind(op).name()
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[derive(Default)]
pub(super) struct PendingIndexes<'a> {
    pub(super) chunk: Vec<(Cow<'a, [u8]>, u64)>,
    pub(super) attachment: Vec<(Cow<'a, [u8]>, u64)>,
    pub(super) metadata: Vec<(Cow<'a, [u8]>, u64)>,
}

pub(super) fn statistics(body: &[u8], offset: u64) -> Result<StatisticsRec, ArchiveError> {
    let mut b = Body::new(body, RecordKind::STATISTICS, offset);
    Ok(StatisticsRec {
        offset,
        message_count: b.u64("message_count")?,
        schema_count: b.u16("schema_count")?,
        channel_count: b.u32("channel_count")?,
        attachment_count: b.u32("attachment_count")?,
        metadata_count: b.u32("metadata_count")?,
        chunk_count: b.u32("chunk_count")?,
        message_start_time: b.u64("message_start_time")?,
        message_end_time: b.u64("message_end_time")?,
        channel_message_counts: b.u16_u64_map("channel_message_counts")?,
    })
}

/// Records are collected in file order, so their offsets are sorted: binary search.
fn find_by_offset<T>(items: &[T], offset: u64, key: impl Fn(&T) -> u64) -> Option<&T> {
    items
        .binary_search_by_key(&offset, key)
        .ok()
        .map(|i| &items[i])
}

/// The specification: "All records in the summary section MUST be grouped by opcode."
fn check_grouping(records: &[(RecordKind, u64, u64)]) -> Result<(), ArchiveError> {
    let mut closed: BTreeMap<u8, u64> = BTreeMap::new();
    for pair in records.windows(2) {
        let (prev, next) = (pair[0], pair[1]);
        if prev.0 != next.0 {
            closed.insert(prev.0.0, prev.2);
            if let Some(&ended) = closed.get(&next.0.0) {
                return Err(corrupt(
                    next.0,
                    next.1,
                    format!(
                        "the summary section's {} records are not grouped together (an earlier \
                         group of them ended at offset {ended}; summary records must be grouped \
                         by opcode)",
                        next.0.name()
                    ),
                ));
            }
        }
    }
    Ok(())
}
