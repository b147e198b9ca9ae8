//! A strict, panic-free reader of MCAP files that checks every record.
//!
//! Why our own reader next to the `mcap` crate's: a reviewer handed a damaged archive needs to
//! know *which record at which byte offset* is wrong, and a fuzzer must never find a panic. This
//! module walks the file record by record with bounds-checked arithmetic, verifies every CRC
//! (data section, chunks, attachments, summary), and cross-checks every index and statistic in
//! the summary section against the records it describes. Missing summary parts are allowed here
//! (the MCAP specification makes them optional); the format readers built on top of this
//! demand the complete summary that our writer always produces.
//!
//! Chunks may be uncompressed, or compressed with `zstd` or `lz4` (the two compressions the
//! specification names; rosbag2 and the reference writers use zstd by default), decoded by
//! pure-Rust decoders (`chunk.rs`) within [`MAX_CHUNK_UNCOMPRESSED`] and
//! [`MAX_FILE_UNCOMPRESSED`]. Records with opcodes the specification reserves for its future
//! versions are skipped, as it asks, and listed in [`ScannedMcap::unknown_records`].
//!
//! The walk is split by what it reads: `body.rs` (bounds-checked fields and records, CRCs),
//! `records.rs` (Schema, Channel, Message, Attachment, Metadata), `chunk.rs` (Chunk and
//! MessageIndex records, decompression) and `summary.rs` (Footer, indexes, Statistics,
//! SummaryOffset groups); this file holds the types and the section-by-section loop.

mod body;
mod chunk;
mod records;
mod source;
mod summary;

use std::borrow::Cow;
use std::collections::BTreeMap;

use crate::error::{ArchiveError, RecordKind};
use body::{Body, Fields, check_crc_value, corrupt, hex_preview, record_at};
use records::Keep;
use source::{FileSource, Source, prefix_bytes};
use summary::{PendingIndexes, statistics};

pub use chunk::{MAX_CHUNK_UNCOMPRESSED, MAX_FILE_UNCOMPRESSED};

/// The 8 magic bytes at the start and end of every MCAP file.
pub const MAGIC: &[u8; 8] = &[0x89, b'M', b'C', b'A', b'P', 0x30, b'\r', b'\n'];

/// Opcode (1 byte) and record length (8 bytes) in front of every record.
const RECORD_PREFIX: u64 = 9;

/// A Header record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeaderRec {
    pub profile: String,
    pub library: String,
}

/// A Schema record (the first definition seen for its id).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaRec<'a> {
    /// Byte offset of the record (of its Chunk record when it sits in a compressed chunk).
    pub offset: u64,
    pub id: u16,
    pub name: String,
    pub encoding: String,
    /// Borrowed from the file, or owned when it came out of a compressed chunk.
    pub data: Cow<'a, [u8]>,
}

/// A Channel record (the first definition seen for its id).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelRec {
    pub offset: u64,
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// A Message record, in or out of a chunk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageRec<'a> {
    /// Absolute byte offset of the record in the file (inside the chunk's records for a
    /// chunked message, which is where a hex viewer finds it in an uncompressed file; the
    /// Chunk record's offset for a message in a compressed chunk, which has no file offset).
    pub offset: u64,
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    /// Borrowed from the file, or owned when it came out of a compressed chunk.
    pub data: Cow<'a, [u8]>,
}

/// An Attachment record whose CRC (when present) has been checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentRec<'a> {
    pub offset: u64,
    pub length: u64,
    pub log_time: u64,
    pub create_time: u64,
    pub name: String,
    pub media_type: String,
    /// Absolute offset of the data in the file, and its length.
    pub data_offset: u64,
    pub data_len: u64,
    /// blake3 of the data, computed as the scan read it.
    pub blake3: blake3::Hash,
    /// The data, borrowed from the file when it was scanned in memory; `None` when it was
    /// read from a file ([`scan_file`]), which keeps only where the data lies.
    pub data: Option<&'a [u8]>,
}

/// A Metadata record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataRec {
    pub offset: u64,
    pub length: u64,
    pub name: String,
    pub metadata: BTreeMap<String, String>,
}

/// What the scanner learnt about one Chunk record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkRec {
    pub offset: u64,
    pub length: u64,
    pub message_start_time: u64,
    pub message_end_time: u64,
    /// `""` (none), `zstd` or `lz4`.
    pub compression: String,
    /// Length of the (compressed) `records` field.
    pub compressed_size: u64,
    pub uncompressed_size: u64,
    /// Offsets of the MessageIndex records that followed the chunk, by channel.
    pub message_index_offsets: BTreeMap<u16, u64>,
    /// Total length of those MessageIndex records.
    pub message_index_length: u64,
}

/// A Statistics record.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct StatisticsRec {
    pub offset: u64,
    pub message_count: u64,
    pub schema_count: u16,
    pub channel_count: u32,
    pub attachment_count: u32,
    pub metadata_count: u32,
    pub chunk_count: u32,
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub channel_message_counts: BTreeMap<u16, u64>,
}

/// Which parts of the summary section were present (each was checked when present).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SummaryPresence {
    pub start: u64,
    pub statistics: Option<StatisticsRec>,
    pub chunk_indexes: usize,
    pub attachment_indexes: usize,
    pub metadata_indexes: usize,
    pub summary_offsets: usize,
    pub repeated_schemas: usize,
    pub repeated_channels: usize,
}

/// Everything a scan found, every record checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScannedMcap<'a> {
    pub file_len: u64,
    pub header: HeaderRec,
    pub schemas: BTreeMap<u16, SchemaRec<'a>>,
    pub channels: BTreeMap<u16, ChannelRec>,
    /// Messages in file order.
    pub messages: Vec<MessageRec<'a>>,
    pub attachments: Vec<AttachmentRec<'a>>,
    pub metadata: Vec<MetadataRec>,
    pub chunks: Vec<ChunkRec>,
    pub summary: SummaryPresence,
    /// Offset of the Footer record.
    pub footer_offset: u64,
    /// (opcode, offset) of every record whose opcode the specification reserves for its
    /// future versions (0x10..=0x7F): skipped, as the specification asks of readers.
    pub unknown_records: Vec<(RecordKind, u64)>,
}

/// Offset of the Header record (right after the leading magic).
pub const HEADER_OFFSET: u64 = 8;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Section {
    Data,
    Summary,
}

struct Scanner<'a> {
    src: Source<'a>,
    /// CRC-32 of the section read so far: from the file start in the data section (checked at
    /// the DataEnd record), from the DataEnd record's end in the summary section (checked at
    /// the Footer).
    section_crc: crc32fast::Hasher,
    out: ScannedMcap<'a>,
    /// Per chunk: message positions relative to the chunk's records, for MessageIndex checks.
    chunk_messages: Vec<BTreeMap<u64, usize>>,
    /// Index of the chunk that MessageIndex records currently belong to.
    open_chunk: Option<usize>,
    /// Bytes decompressed so far, against [`MAX_FILE_UNCOMPRESSED`].
    decompressed: u64,
}

/// Scans and checks a whole MCAP file held in memory.
pub fn scan(bytes: &[u8]) -> Result<ScannedMcap<'_>, ArchiveError> {
    scan_source(Source::Memory(bytes))
}

/// Scans and checks the MCAP file `file` (named `name` in errors), read front to back: as
/// [`scan`] checks, holding about one record at a time and never an attachment's data
/// (each [`AttachmentRec`] says where its data lies and what it hashes to).
pub fn scan_file(file: std::fs::File, name: &str) -> Result<ScannedMcap<'static>, ArchiveError> {
    scan_source(Source::File(FileSource::new(file, name)?))
}

fn scan_source(mut src: Source<'_>) -> Result<ScannedMcap<'_>, ArchiveError> {
    let file_len = src.len();
    let magic = src.up_to(0, 8)?;
    if file_len < 8 || &magic[..] != MAGIC {
        let n = magic.len();
        if n < 8 && magic[..] == MAGIC[..n] {
            return Err(ArchiveError::Truncated {
                record: "leading magic".into(),
                offset: 0,
                needed: 8,
                available: file_len,
            });
        }
        return Err(ArchiveError::BadMagic {
            what: "the leading magic",
            offset: 0,
            found: hex_preview(&magic),
        });
    }
    let mut section_crc = crc32fast::Hasher::new();
    section_crc.update(&magic);
    let mut s = Scanner {
        src,
        section_crc,
        out: ScannedMcap {
            file_len,
            header: HeaderRec {
                profile: String::new(),
                library: String::new(),
            },
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            messages: Vec::new(),
            attachments: Vec::new(),
            metadata: Vec::new(),
            chunks: Vec::new(),
            summary: SummaryPresence::default(),
            footer_offset: 0,
            unknown_records: Vec::new(),
        },
        chunk_messages: Vec::new(),
        open_chunk: None,
        decompressed: 0,
    };
    s.run()?;
    Ok(s.out)
}

/// Keeps the first definition of an id (a Schema or Channel record may repeat in the
/// summary section); a later one must define the same thing (`same`).
fn define_once<R>(
    defined: &mut BTreeMap<u16, R>,
    (id, rec): (u16, R),
    offset_of: impl Fn(&R) -> u64,
    same: impl Fn(&R, &R) -> bool,
    kind: RecordKind,
    what: &str,
) -> Result<(), ArchiveError> {
    match defined.get(&id) {
        Some(prev) if !same(prev, &rec) => Err(corrupt(
            kind,
            offset_of(&rec),
            format!(
                "{what} id {id} was defined differently at offset {}",
                offset_of(prev)
            ),
        )),
        Some(_) => Ok(()),
        None => {
            defined.insert(id, rec);
            Ok(())
        }
    }
}

/// One record of the file: its opcode, body and where it starts and ends.
struct Record<'a> {
    kind: RecordKind,
    /// Borrowed from a file in memory, copied from one read from disk.
    body: Cow<'a, [u8]>,
    offset: u64,
    end: u64,
}

/// What a section's record handler did with a record.
enum Step {
    /// Read it; go on with the next record.
    Next,
    /// Read the Footer record: the records end here.
    Footer,
    /// Not a record this section reads (see [`other_record`]).
    Other,
}

/// Where the scan is and what the summary section has shown so far.
struct Pass<'a> {
    section: Section,
    /// (kind, start, end) of each summary-section record, for the summary offsets.
    summary_records: Vec<(RecordKind, u64, u64)>,
    /// (record offset, group opcode, group start, group length) of each SummaryOffset.
    summary_offsets: Vec<(u64, u8, u64, u64)>,
    pending_indexes: PendingIndexes<'a>,
    data_end_seen_at: u64,
}

/// A record neither section reads: private records (allowed anywhere by the specification)
/// and records of opcodes reserved for its future versions (which readers must skip, so that
/// files stay readable within the major version) are skipped; a known record in the wrong
/// section is an error saying why it cannot stand there.
fn other_record(
    pass: &mut Pass<'_>,
    unknown: &mut Vec<(RecordKind, u64)>,
    r: &Record<'_>,
) -> Result<(), ArchiveError> {
    let (kind, offset) = (r.kind, r.offset);
    if !is_known(kind) && kind.0 != 0 {
        if pass.section == Section::Summary {
            pass.summary_records.push((kind, offset, r.end));
        }
        if kind.0 < 0x80 {
            unknown.push((kind, offset));
        }
        return Ok(());
    }
    Err(match (pass.section, kind) {
        (Section::Data, RecordKind::FOOTER) => corrupt(
            kind,
            offset,
            "a Footer record before the DataEnd record (the DataEnd record is \
             missing or damaged)",
        ),
        (Section::Data, k) if is_known(k) => corrupt(
            kind,
            offset,
            format!("a {} record is not allowed in the data section", k.name()),
        ),
        (Section::Summary, k) if is_known(k) => corrupt(
            kind,
            offset,
            format!(
                "a {} record is not allowed in the summary section",
                k.name()
            ),
        ),
        _ => corrupt(
            kind,
            offset,
            "opcode 0x00, which no MCAP record has (a damaged byte?)",
        ),
    })
}

impl<'a> Scanner<'a> {
    fn run(&mut self) -> Result<(), ArchiveError> {
        let mut pos = self.header()?;
        let mut pass = Pass {
            section: Section::Data,
            summary_records: Vec::new(),
            summary_offsets: Vec::new(),
            pending_indexes: PendingIndexes::default(),
            data_end_seen_at: 0,
        };
        loop {
            let offset = pos;
            let (kind, len, end) = self.src.record_prefix(offset)?;
            pos = end;
            if kind.0 != RecordKind::MESSAGE_INDEX.0 {
                self.open_chunk = None;
            }
            if kind == RecordKind::HEADER {
                return Err(corrupt(kind, offset, "a second Header record"));
            }
            if kind == RecordKind::ATTACHMENT
                && pass.section == Section::Data
                && let Source::File(src) = &mut self.src
            {
                self.section_crc.update(&prefix_bytes(kind, len));
                let rec = records::attachment_streamed(src, &mut self.section_crc, offset, len)?;
                self.out.attachments.push(rec);
                continue;
            }
            let body = self.src.bytes(offset + RECORD_PREFIX, len)?;
            // The DataEnd record's CRC covers what comes before it; the Footer's, the summary
            // section and the Footer's own first fields (see `footer`).
            if kind != RecordKind::DATA_END && kind != RecordKind::FOOTER {
                self.section_crc.update(&prefix_bytes(kind, len));
                self.section_crc.update(&body);
            }
            let record = Record {
                kind,
                body,
                offset,
                end,
            };
            match self.section_record(&mut pass, &record)? {
                Step::Next => {}
                Step::Footer => break,
                Step::Other => other_record(&mut pass, &mut self.out.unknown_records, &record)?,
            }
        }
        self.closing_magic(pos)?;
        self.check_indexes(&pass.pending_indexes)?;
        self.check_statistics()?;
        let summary_end = pass
            .summary_offsets
            .first()
            .map_or(self.out.footer_offset, |o| o.0);
        self.check_summary_offsets(
            &pass.summary_offsets,
            &pass.summary_records,
            (pass.data_end_seen_at, summary_end),
        )?;
        Ok(())
    }

    /// The Header record, which must come first; returns the offset after it.
    fn header(&mut self) -> Result<u64, ArchiveError> {
        let (kind, len, pos) = self.src.record_prefix(HEADER_OFFSET)?;
        if kind != RecordKind::HEADER {
            return Err(ArchiveError::Corrupt {
                record: kind,
                offset: HEADER_OFFSET,
                reason: "the first record must be a Header record".into(),
            });
        }
        let body = self.src.bytes(HEADER_OFFSET + RECORD_PREFIX, len)?;
        self.section_crc.update(&prefix_bytes(kind, len));
        self.section_crc.update(&body);
        let mut b = Body::new(&body, kind, HEADER_OFFSET);
        self.out.header = HeaderRec {
            profile: b.string("profile")?,
            library: b.string("library")?,
        };
        Ok(pos)
    }

    /// A record of the section the scan is in, its body with the [`Keep`] that fits where
    /// it came from: borrowed from a file in memory, copied from one read from disk.
    fn section_record(
        &mut self,
        pass: &mut Pass<'a>,
        r: &Record<'a>,
    ) -> Result<Step, ArchiveError> {
        match &r.body {
            Cow::Borrowed(body) => self.section_body(pass, r, body, Cow::Borrowed),
            Cow::Owned(body) => self.section_body(pass, r, body, owned),
        }
    }

    fn section_body<'b>(
        &mut self,
        pass: &mut Pass<'a>,
        r: &Record<'_>,
        body: &'b [u8],
        keep: Keep<'a, 'b>,
    ) -> Result<Step, ArchiveError> {
        match pass.section {
            Section::Data => self.data_record(pass, r, body, keep),
            Section::Summary => self.summary_record(pass, r, body, keep),
        }
    }

    /// A record of the data section, up to and including the DataEnd record; `keep` keeps
    /// parts of its `body`.
    fn data_record<'b>(
        &mut self,
        pass: &mut Pass<'a>,
        r: &Record<'_>,
        body: &'b [u8],
        keep: Keep<'a, 'b>,
    ) -> Result<Step, ArchiveError> {
        let (offset, end) = (r.offset, r.end);
        match r.kind {
            RecordKind::SCHEMA => self.schema(body, offset, None, keep)?,
            RecordKind::CHANNEL => self.channel(body, offset, None)?,
            RecordKind::MESSAGE => self.message(body, offset, None, keep)?,
            RecordKind::CHUNK => self.chunk(body, offset, end, keep)?,
            RecordKind::MESSAGE_INDEX => self.message_index(body, offset)?,
            RecordKind::ATTACHMENT => self.attachment(body, offset, end, keep)?,
            RecordKind::METADATA => self.metadata_rec(body, offset, end)?,
            RecordKind::DATA_END => {
                let mut b = Body::new(body, r.kind, offset);
                let crc = b.u32("data_section_crc")?;
                check_crc_value(
                    r.kind,
                    offset,
                    "the data section (file start to this record)",
                    crc,
                    std::mem::take(&mut self.section_crc).finalize(),
                )?;
                pass.section = Section::Summary;
                pass.data_end_seen_at = end;
            }
            _ => return Ok(Step::Other),
        }
        Ok(Step::Next)
    }

    /// A record of the summary section, up to and including the Footer record; `keep` keeps
    /// parts of its `body`.
    fn summary_record<'b>(
        &mut self,
        pass: &mut Pass<'a>,
        r: &Record<'_>,
        body: &'b [u8],
        keep: Keep<'a, 'b>,
    ) -> Result<Step, ArchiveError> {
        let (kind, offset, end) = (r.kind, r.offset, r.end);
        let offsets_started = !pass.summary_offsets.is_empty();
        if offsets_started && kind != RecordKind::SUMMARY_OFFSET && kind != RecordKind::FOOTER {
            return Err(corrupt(
                kind,
                offset,
                "a record after the SummaryOffset records (the summary offset section comes \
                 last, right before the Footer record)",
            ));
        }
        match kind {
            RecordKind::SCHEMA => {
                self.schema(body, offset, Some(&mut pass.summary_records), keep)?;
                self.out.summary.repeated_schemas += 1;
            }
            RecordKind::CHANNEL => {
                self.channel(body, offset, Some(&mut pass.summary_records))?;
                self.out.summary.repeated_channels += 1;
            }
            RecordKind::STATISTICS => {
                if self.out.summary.statistics.is_some() {
                    return Err(corrupt(kind, offset, "a second Statistics record"));
                }
                self.out.summary.statistics = Some(statistics(body, offset)?);
                pass.summary_records.push((kind, offset, end));
            }
            RecordKind::CHUNK_INDEX => {
                pass.pending_indexes.chunk.push((keep(body), offset));
                pass.summary_records.push((kind, offset, end));
            }
            RecordKind::ATTACHMENT_INDEX => {
                pass.pending_indexes.attachment.push((keep(body), offset));
                pass.summary_records.push((kind, offset, end));
            }
            RecordKind::METADATA_INDEX => {
                pass.pending_indexes.metadata.push((keep(body), offset));
                pass.summary_records.push((kind, offset, end));
            }
            RecordKind::SUMMARY_OFFSET => {
                let mut b = Body::new(body, kind, offset);
                let op = b.u8("group_opcode")?;
                let start = b.u64("group_start")?;
                let len = b.u64("group_length")?;
                pass.summary_offsets.push((offset, op, start, len));
            }
            RecordKind::FOOTER => {
                self.footer(body, offset, pass.data_end_seen_at, &pass.summary_offsets)?;
                return Ok(Step::Footer);
            }
            _ => return Ok(Step::Other),
        }
        Ok(Step::Next)
    }

    /// Closing magic right after the footer (at `pos`), and nothing after it.
    fn closing_magic(&mut self, pos: u64) -> Result<(), ArchiveError> {
        let rest_len = self.src.len().saturating_sub(pos);
        let rest = self.src.up_to(pos, 8)?;
        if rest.len() < 8 && rest[..] == MAGIC[..rest.len()] {
            return Err(ArchiveError::Truncated {
                record: "closing magic".into(),
                offset: pos,
                needed: 8,
                available: rest_len,
            });
        }
        if rest.len() < 8 || rest[..] != MAGIC[..] {
            return Err(ArchiveError::BadMagic {
                what: "the closing magic after the Footer record",
                offset: pos,
                found: hex_preview(&rest),
            });
        }
        if rest_len > 8 {
            return Err(ArchiveError::Corrupt {
                record: RecordKind::FOOTER,
                offset: self.out.footer_offset,
                reason: format!(
                    "{} unexpected bytes follow the closing magic at offset {}",
                    rest_len - 8,
                    pos + 8
                ),
            });
        }
        Ok(())
    }
}

/// A [`Keep`] that copies: for bodies read from a file, which the scan does not keep.
fn owned<'a>(d: &[u8]) -> Cow<'a, [u8]> {
    Cow::Owned(d.to_vec())
}

fn is_known(k: RecordKind) -> bool {
    (0x01..=0x0F).contains(&k.0)
}
