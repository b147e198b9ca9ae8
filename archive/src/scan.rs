//! A strict, panic-free reader of uncompressed MCAP files that checks every record.
//!
//! Why our own reader next to the `mcap` crate's: a reviewer handed a damaged archive needs to
//! know *which record at which byte offset* is wrong, and a fuzzer must never find a panic. This
//! module walks the file record by record with bounds-checked arithmetic, verifies every CRC
//! (data section, chunks, attachments, summary), and cross-checks every index and statistic in
//! the summary section against the records it describes. Missing summary parts are allowed here
//! (the MCAP specification makes them optional); the format readers built on top of this
//! demand the complete summary that our writer always produces.

use std::collections::BTreeMap;

use crate::error::{ArchiveError, RecordKind};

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
    pub offset: u64,
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: &'a [u8],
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
    /// chunked message, which is where a hex viewer finds it in an uncompressed file).
    pub offset: u64,
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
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
    pub data: &'a [u8],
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
}

/// Offset of the Header record (right after the leading magic).
pub const HEADER_OFFSET: u64 = 8;

/// A bounds-checked cursor over one record's body; every error names the record and offset.
struct Body<'a> {
    data: &'a [u8],
    pos: usize,
    kind: RecordKind,
    /// Absolute offset of the record (its opcode byte).
    offset: u64,
}

impl<'a> Body<'a> {
    fn new(data: &'a [u8], kind: RecordKind, offset: u64) -> Self {
        Body {
            data,
            pos: 0,
            kind,
            offset,
        }
    }

    fn corrupt(&self, reason: impl Into<String>) -> ArchiveError {
        ArchiveError::Corrupt {
            record: self.kind,
            offset: self.offset,
            reason: reason.into(),
        }
    }

    fn take(&mut self, n: u64, field: &str) -> Result<&'a [u8], ArchiveError> {
        let remaining = (self.data.len() - self.pos) as u64;
        if n > remaining {
            return Err(self.corrupt(format!(
                "field '{field}' needs {n} bytes at position {} of the record body, but the \
                 body has only {remaining} left (wrong length field?)",
                self.pos
            )));
        }
        // n <= remaining <= usize::MAX, so the cast is lossless.
        let start = self.pos;
        self.pos += n as usize;
        Ok(&self.data[start..self.pos])
    }

    fn u8(&mut self, field: &str) -> Result<u8, ArchiveError> {
        Ok(self.take(1, field)?[0])
    }

    fn u16(&mut self, field: &str) -> Result<u16, ArchiveError> {
        let b = self.take(2, field)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn u32(&mut self, field: &str) -> Result<u32, ArchiveError> {
        let b = self.take(4, field)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self, field: &str) -> Result<u64, ArchiveError> {
        let b = self.take(8, field)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    fn string(&mut self, field: &str) -> Result<String, ArchiveError> {
        let len = self.u32(field)?;
        let bytes = self.take(u64::from(len), field)?;
        String::from_utf8(bytes.to_vec())
            .map_err(|e| self.corrupt(format!("field '{field}' is not valid UTF-8 ({e})")))
    }

    fn bytes_u32(&mut self, field: &str) -> Result<&'a [u8], ArchiveError> {
        let len = self.u32(field)?;
        self.take(u64::from(len), field)
    }

    fn bytes_u64(&mut self, field: &str) -> Result<&'a [u8], ArchiveError> {
        let len = self.u64(field)?;
        self.take(len, field)
    }

    fn rest(&mut self) -> &'a [u8] {
        let start = self.pos;
        self.pos = self.data.len();
        &self.data[start..]
    }

    fn string_map(&mut self, field: &str) -> Result<BTreeMap<String, String>, ArchiveError> {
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

    fn u16_u64_map(&mut self, field: &str) -> Result<BTreeMap<u16, u64>, ArchiveError> {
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

/// Reads the opcode and length of the record at `offset` and returns (kind, body, end).
fn record_at(bytes: &[u8], offset: u64) -> Result<(RecordKind, &[u8], u64), ArchiveError> {
    let file_len = bytes.len() as u64;
    let available = file_len.saturating_sub(offset);
    if available < RECORD_PREFIX {
        let what = match bytes.get(offset as usize) {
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
    let start = offset as usize;
    let kind = RecordKind(bytes[start]);
    let mut len_bytes = [0u8; 8];
    len_bytes.copy_from_slice(&bytes[start + 1..start + 9]);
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
    let end = offset + needed;
    Ok((kind, &bytes[start + 9..end as usize], end))
}

fn check_crc(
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
    let computed = h.finalize();
    if computed != stored {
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

#[derive(Clone, Copy, PartialEq, Eq)]
enum Section {
    Data,
    Summary,
}

struct Scanner<'a> {
    bytes: &'a [u8],
    out: ScannedMcap<'a>,
    /// Per chunk: message positions relative to the chunk's records, for MessageIndex checks.
    chunk_messages: Vec<BTreeMap<u64, usize>>,
    /// Index of the chunk that MessageIndex records currently belong to.
    open_chunk: Option<usize>,
}

/// Scans and checks a whole MCAP file held in memory.
pub fn scan(bytes: &[u8]) -> Result<ScannedMcap<'_>, ArchiveError> {
    let file_len = bytes.len() as u64;
    if file_len < 8 || &bytes[..8] != MAGIC {
        let n = bytes.len().min(8);
        if n < 8 && bytes[..n] == MAGIC[..n] {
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
            found: hex_preview(&bytes[..n]),
        });
    }
    let mut s = Scanner {
        bytes,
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
        },
        chunk_messages: Vec::new(),
        open_chunk: None,
    };
    s.run()?;
    Ok(s.out)
}

fn hex_preview(b: &[u8]) -> String {
    if b.is_empty() {
        return "empty".into();
    }
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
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
    body: &'a [u8],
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
/// are skipped; anything else is an error saying why it cannot stand here.
fn other_record(pass: &mut Pass<'_>, r: &Record<'_>) -> Result<(), ArchiveError> {
    let (kind, offset) = (r.kind, r.offset);
    if kind.0 >= 0x80 {
        if pass.section == Section::Summary {
            pass.summary_records.push((kind, offset, r.end));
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
            "reserved opcode that no MCAP writer emits (a damaged byte?)",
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
            let (kind, body, end) = record_at(self.bytes, offset)?;
            pos = end;
            if kind.0 != RecordKind::MESSAGE_INDEX.0 {
                self.open_chunk = None;
            }
            if kind == RecordKind::HEADER {
                return Err(corrupt(kind, offset, "a second Header record"));
            }
            let record = Record {
                kind,
                body,
                offset,
                end,
            };
            let step = match pass.section {
                Section::Data => self.data_record(&mut pass, &record)?,
                Section::Summary => self.summary_record(&mut pass, &record)?,
            };
            match step {
                Step::Next => {}
                Step::Footer => break,
                Step::Other => other_record(&mut pass, &record)?,
            }
        }
        self.closing_magic(pos)?;
        self.check_indexes(&pass.pending_indexes)?;
        self.check_statistics()?;
        self.check_summary_offsets(&pass.summary_offsets, &pass.summary_records)?;
        Ok(())
    }

    /// The Header record, which must come first; returns the offset after it.
    fn header(&mut self) -> Result<u64, ArchiveError> {
        let (kind, body, pos) = record_at(self.bytes, HEADER_OFFSET)?;
        if kind != RecordKind::HEADER {
            return Err(ArchiveError::Corrupt {
                record: kind,
                offset: HEADER_OFFSET,
                reason: "the first record must be a Header record".into(),
            });
        }
        let mut b = Body::new(body, kind, HEADER_OFFSET);
        self.out.header = HeaderRec {
            profile: b.string("profile")?,
            library: b.string("library")?,
        };
        Ok(pos)
    }

    /// A record of the data section, up to and including the DataEnd record.
    fn data_record(&mut self, pass: &mut Pass<'a>, r: &Record<'a>) -> Result<Step, ArchiveError> {
        let (body, offset, end) = (r.body, r.offset, r.end);
        match r.kind {
            RecordKind::SCHEMA => self.schema(body, offset, None)?,
            RecordKind::CHANNEL => self.channel(body, offset, None)?,
            RecordKind::MESSAGE => self.message(body, offset, None)?,
            RecordKind::CHUNK => self.chunk(body, offset, end)?,
            RecordKind::MESSAGE_INDEX => self.message_index(body, offset)?,
            RecordKind::ATTACHMENT => self.attachment(body, offset, end)?,
            RecordKind::METADATA => self.metadata_rec(body, offset, end)?,
            RecordKind::DATA_END => {
                let mut b = Body::new(body, r.kind, offset);
                let crc = b.u32("data_section_crc")?;
                check_crc(
                    r.kind,
                    offset,
                    "the data section (file start to this record)",
                    crc,
                    &[&self.bytes[..offset as usize]],
                )?;
                pass.section = Section::Summary;
                pass.data_end_seen_at = end;
            }
            _ => return Ok(Step::Other),
        }
        Ok(Step::Next)
    }

    /// A record of the summary section, up to and including the Footer record.
    fn summary_record(
        &mut self,
        pass: &mut Pass<'a>,
        r: &Record<'a>,
    ) -> Result<Step, ArchiveError> {
        let (kind, body, offset, end) = (r.kind, r.body, r.offset, r.end);
        match kind {
            RecordKind::SCHEMA => {
                self.schema(body, offset, Some(&mut pass.summary_records))?;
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
                pass.pending_indexes.chunk.push((body, offset));
                pass.summary_records.push((kind, offset, end));
            }
            RecordKind::ATTACHMENT_INDEX => {
                pass.pending_indexes.attachment.push((body, offset));
                pass.summary_records.push((kind, offset, end));
            }
            RecordKind::METADATA_INDEX => {
                pass.pending_indexes.metadata.push((body, offset));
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
    fn closing_magic(&self, pos: u64) -> Result<(), ArchiveError> {
        let rest = &self.bytes[pos as usize..];
        if rest.len() < 8 && rest == &MAGIC[..rest.len()] {
            return Err(ArchiveError::Truncated {
                record: "closing magic".into(),
                offset: pos,
                needed: 8,
                available: rest.len() as u64,
            });
        }
        if rest.len() < 8 || &rest[..8] != MAGIC {
            return Err(ArchiveError::BadMagic {
                what: "the closing magic after the Footer record",
                offset: pos,
                found: hex_preview(&rest[..rest.len().min(8)]),
            });
        }
        if rest.len() > 8 {
            return Err(ArchiveError::Corrupt {
                record: RecordKind::FOOTER,
                offset: self.out.footer_offset,
                reason: format!(
                    "{} unexpected bytes follow the closing magic at offset {}",
                    rest.len() - 8,
                    pos + 8
                ),
            });
        }
        Ok(())
    }

    fn schema(
        &mut self,
        body: &'a [u8],
        offset: u64,
        in_summary: Option<&mut Vec<(RecordKind, u64, u64)>>,
    ) -> Result<(), ArchiveError> {
        let kind = RecordKind::SCHEMA;
        let mut b = Body::new(body, kind, offset);
        let id = b.u16("id")?;
        let name = b.string("name")?;
        let encoding = b.string("encoding")?;
        let data = b.bytes_u32("data")?;
        if id == 0 {
            return Err(corrupt(
                kind,
                offset,
                "schema id 0 is reserved for 'no schema'",
            ));
        }
        let rec = SchemaRec {
            offset,
            id,
            name,
            encoding,
            data,
        };
        if let Some(records) = in_summary {
            records.push((kind, offset, offset + RECORD_PREFIX + body.len() as u64));
        }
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

    fn channel(
        &mut self,
        body: &'a [u8],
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
    fn message(
        &mut self,
        body: &'a [u8],
        offset: u64,
        chunk: Option<(usize, u64)>,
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
            data,
        });
        Ok(())
    }

    fn chunk(&mut self, body: &'a [u8], offset: u64, end: u64) -> Result<(), ArchiveError> {
        let kind = RecordKind::CHUNK;
        let mut b = Body::new(body, kind, offset);
        let message_start_time = b.u64("message_start_time")?;
        let message_end_time = b.u64("message_end_time")?;
        let uncompressed_size = b.u64("uncompressed_size")?;
        let uncompressed_crc = b.u32("uncompressed_crc")?;
        let compression = b.string("compression")?;
        let records = b.bytes_u64("records")?;
        if !compression.is_empty() {
            return Err(ArchiveError::UnsupportedCompression {
                record: kind,
                offset,
                compression,
            });
        }
        if uncompressed_size != records.len() as u64 {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "uncompressed_size is {uncompressed_size} but the uncompressed records are {} bytes",
                    records.len()
                ),
            ));
        }
        if b.pos != body.len() {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "{} bytes follow the chunk's records inside the record",
                    body.len() - b.pos
                ),
            ));
        }
        check_crc(
            kind,
            offset,
            "the chunk's records",
            uncompressed_crc,
            &[records],
        )?;
        let records_start = offset + RECORD_PREFIX + b.pos as u64 - records.len() as u64;
        let c = self.out.chunks.len();
        self.out.chunks.push(ChunkRec {
            offset,
            length: end - offset,
            message_start_time,
            message_end_time,
            uncompressed_size,
            message_index_offsets: BTreeMap::new(),
            message_index_length: 0,
        });
        self.chunk_messages.push(BTreeMap::new());
        let mut rel = 0u64;
        while rel < records.len() as u64 {
            let (k, inner, inner_end) = record_at(records, rel).map_err(|e| match e {
                ArchiveError::Truncated {
                    record,
                    offset: o,
                    needed,
                    available,
                } => ArchiveError::Truncated {
                    record: format!("{record} inside the Chunk record at offset {offset},"),
                    offset: records_start + o,
                    needed,
                    available,
                },
                other => other,
            })?;
            let abs = records_start + rel;
            match k {
                RecordKind::SCHEMA => self.schema(inner, abs, None)?,
                RecordKind::CHANNEL => self.channel(inner, abs, None)?,
                RecordKind::MESSAGE => self.message(inner, abs, Some((c, rel)))?,
                _ => {
                    return Err(corrupt(
                        k,
                        abs,
                        format!(
                            "a chunk may hold only Schema, Channel and Message records (chunk at offset {offset})"
                        ),
                    ));
                }
            }
            rel = inner_end;
        }
        self.open_chunk = Some(c);
        Ok(())
    }

    fn message_index(&mut self, body: &'a [u8], offset: u64) -> Result<(), ArchiveError> {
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

    fn attachment(&mut self, body: &'a [u8], offset: u64, end: u64) -> Result<(), ArchiveError> {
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
            "the attachment's fields and data",
            crc,
            &[&body[..covered_end]],
        )?;
        self.out.attachments.push(AttachmentRec {
            offset,
            length: end - offset,
            log_time,
            create_time,
            name,
            media_type,
            data,
        });
        Ok(())
    }

    fn metadata_rec(&mut self, body: &'a [u8], offset: u64, end: u64) -> Result<(), ArchiveError> {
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

    fn footer(
        &mut self,
        body: &'a [u8],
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
        let has_summary = offset > summary_start_actual;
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
        // The summary CRC covers the summary section and the footer up to its CRC field.
        let covered_end = offset as usize + RECORD_PREFIX as usize + crc_field_end;
        check_crc(
            kind,
            offset,
            "the summary section and the footer's first fields",
            summary_crc,
            &[&self.bytes[summary_start_actual as usize..covered_end]],
        )?;
        self.out.summary.start = expected_start;
        self.out.summary.summary_offsets = summary_offsets.len();
        Ok(())
    }

    /// The summary section's index records against the records they index.
    fn check_indexes(&mut self, p: &PendingIndexes<'a>) -> Result<(), ArchiveError> {
        for &(body, offset) in &p.chunk {
            self.check_chunk_index(body, offset)?;
            self.out.summary.chunk_indexes += 1;
        }
        for &(body, offset) in &p.attachment {
            self.check_attachment_index(body, offset)?;
            self.out.summary.attachment_indexes += 1;
        }
        for &(body, offset) in &p.metadata {
            self.check_metadata_index(body, offset)?;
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
        if !compression.is_empty()
            || compressed_size != chunk.uncompressed_size
            || uncompressed_size != chunk.uncompressed_size
        {
            problems.push(format!(
                "compression '{compression}', sizes {compressed_size}/{uncompressed_size} (the chunk is uncompressed, {} bytes)",
                chunk.uncompressed_size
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
            || a.data.len() as u64 != data_size
            || a.name != name
            || a.media_type != media_type
        {
            return Err(corrupt(
                kind,
                offset,
                format!(
                    "disagrees with the Attachment record at offset {at}: index says '{name}' ({media_type}), {data_size} data bytes, record length {length}; the record is '{}' ({}), {} data bytes, length {}",
                    a.name,
                    a.media_type,
                    a.data.len(),
                    a.length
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

    fn check_statistics(&self) -> Result<(), ArchiveError> {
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
        // Writers may omit channels with zero messages from the map.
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

    fn check_summary_offsets(
        &self,
        offsets: &[(u64, u8, u64, u64)],
        records: &[(RecordKind, u64, u64)],
    ) -> Result<(), ArchiveError> {
        for &(at, op, start, len) in offsets {
            let kind = RecordKind::SUMMARY_OFFSET;
            let group: Vec<_> = records.iter().filter(|r| r.0.0 == op).collect();
            let ok = match (group.first(), group.last()) {
                (Some(first), Some(last)) => {
                    first.1 == start && start.checked_add(len) == Some(last.2)
                }
                _ => false,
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
struct PendingIndexes<'a> {
    chunk: Vec<(&'a [u8], u64)>,
    attachment: Vec<(&'a [u8], u64)>,
    metadata: Vec<(&'a [u8], u64)>,
}

fn statistics(body: &[u8], offset: u64) -> Result<StatisticsRec, ArchiveError> {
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

fn is_known(k: RecordKind) -> bool {
    (0x01..=0x0F).contains(&k.0)
}

fn corrupt(kind: RecordKind, offset: u64, reason: impl Into<String>) -> ArchiveError {
    ArchiveError::Corrupt {
        record: kind,
        offset,
        reason: reason.into(),
    }
}

/// Records are collected in file order, so their offsets are sorted: binary search.
fn find_by_offset<T>(items: &[T], offset: u64, key: impl Fn(&T) -> u64) -> Option<&T> {
    items
        .binary_search_by_key(&offset, key)
        .ok()
        .map(|i| &items[i])
}
