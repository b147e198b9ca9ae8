//! The one error type of this crate: every failure names what went wrong, where (record kind
//! and byte offset for MCAP input, line for text input) and, where it helps, what is valid.

use std::fmt;

/// The kind of an MCAP record, shown with its opcode so that a user can find it with a hex
/// viewer or the `mcap` CLI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RecordKind(pub u8);

impl RecordKind {
    pub const HEADER: RecordKind = RecordKind(0x01);
    pub const FOOTER: RecordKind = RecordKind(0x02);
    pub const SCHEMA: RecordKind = RecordKind(0x03);
    pub const CHANNEL: RecordKind = RecordKind(0x04);
    pub const MESSAGE: RecordKind = RecordKind(0x05);
    pub const CHUNK: RecordKind = RecordKind(0x06);
    pub const MESSAGE_INDEX: RecordKind = RecordKind(0x07);
    pub const CHUNK_INDEX: RecordKind = RecordKind(0x08);
    pub const ATTACHMENT: RecordKind = RecordKind(0x09);
    pub const ATTACHMENT_INDEX: RecordKind = RecordKind(0x0A);
    pub const STATISTICS: RecordKind = RecordKind(0x0B);
    pub const METADATA: RecordKind = RecordKind(0x0C);
    pub const METADATA_INDEX: RecordKind = RecordKind(0x0D);
    pub const SUMMARY_OFFSET: RecordKind = RecordKind(0x0E);
    pub const DATA_END: RecordKind = RecordKind(0x0F);

    /// The record's name as the MCAP specification spells it.
    pub fn name(self) -> &'static str {
        match self.0 {
            0x01 => "Header",
            0x02 => "Footer",
            0x03 => "Schema",
            0x04 => "Channel",
            0x05 => "Message",
            0x06 => "Chunk",
            0x07 => "MessageIndex",
            0x08 => "ChunkIndex",
            0x09 => "Attachment",
            0x0A => "AttachmentIndex",
            0x0B => "Statistics",
            0x0C => "Metadata",
            0x0D => "MetadataIndex",
            0x0E => "SummaryOffset",
            0x0F => "DataEnd",
            0x80..=0xFF => "private",
            _ => "reserved",
        }
    }
}

impl fmt::Display for RecordKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} record (opcode 0x{:02X})", self.name(), self.0)
    }
}

/// Every way reading or writing an archive or a demonstrations file can fail.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    /// The file does not start (or end) with the MCAP magic bytes.
    #[error(
        "not an MCAP file: {what} at byte offset {offset} is {found}, expected the MCAP magic \
         89 4D 43 41 50 30 0D 0A"
    )]
    BadMagic {
        what: &'static str,
        offset: u64,
        found: String,
    },

    /// A record (or the file's closing magic) reaches past the end of the file.
    #[error(
        "truncated MCAP file: {record} at byte offset {offset} needs {needed} bytes but only \
         {available} remain (the file was cut short, or the record's length field is corrupt)"
    )]
    Truncated {
        record: String,
        offset: u64,
        needed: u64,
        available: u64,
    },

    /// A record is malformed: a field runs past its record, a count disagrees, an index points
    /// at the wrong place, a record appears where the format does not allow it.
    #[error("corrupt MCAP file: {record} at byte offset {offset}: {reason}")]
    Corrupt {
        record: RecordKind,
        offset: u64,
        reason: String,
    },

    /// A stored CRC-32 does not match the bytes it covers.
    #[error(
        "corrupt MCAP file: {record} at byte offset {offset}: CRC-32 of {covered} is \
         {computed:#010x} but the file records {stored:#010x}"
    )]
    Crc {
        record: RecordKind,
        offset: u64,
        covered: &'static str,
        stored: u32,
        computed: u32,
    },

    /// A chunk is compressed with something other than the specification's zstd and lz4.
    #[error(
        "unsupported MCAP file: {record} at byte offset {offset} is compressed with \
         '{compression}'; this reader reads uncompressed, zstd and lz4 chunks (the compressions \
         the MCAP specification names). Rewrite the file with one of them to read it here"
    )]
    UnsupportedCompression {
        record: RecordKind,
        offset: u64,
        compression: String,
    },

    /// A well-formed MCAP file that is not the kind of file the caller asked for.
    #[error("not a pipeline {expected}: {reason} (see the {record} at byte offset {offset})")]
    Foreign {
        expected: &'static str,
        record: RecordKind,
        offset: u64,
        reason: String,
    },

    /// A record is well-formed MCAP but its content breaks this crate's format (bad JSON,
    /// unknown channel, missing part, inconsistent manifest).
    #[error("invalid {what} in {record} at byte offset {offset}: {reason}")]
    Content {
        what: String,
        record: RecordKind,
        offset: u64,
        reason: String,
    },

    /// An attachment's bytes do not hash to the blake3 recorded for it.
    #[error(
        "attachment '{name}' ({record} at byte offset {offset}) does not match its recorded \
         hash: recorded blake3 {recorded}, its bytes hash to {actual}"
    )]
    HashMismatch {
        name: String,
        record: RecordKind,
        offset: u64,
        recorded: String,
        actual: String,
    },

    /// The file could not be read (or changed while it was read).
    #[error("cannot read {path}: {reason}")]
    Io { path: String, reason: String },

    /// A ROS 2 bag that cannot be read as asked: `place` names the file, topic or message
    /// (`message 3 on '/effects' (log time ...) in demo_0.mcap`).
    #[error("{place}: {reason}")]
    Bag { place: String, reason: String },

    /// The plain data handed to a writer cannot be written as asked.
    #[error("cannot write {what}: {reason}")]
    InvalidInput { what: String, reason: String },

    /// An archived file cannot be laid out for restoring (see [`crate::restore_layout`]).
    #[error("cannot restore input file '{path}': {reason}")]
    Restore { path: String, reason: String },

    /// The underlying MCAP writer failed (should not happen when writing to memory).
    #[error("MCAP writer failed: {0}")]
    Writer(String),

    /// A user-supplied demonstrations text file (YAML or CSV) is invalid.
    #[error("{source_name}:{line}{}: {message}", column.map(|c| format!(":{c}")).unwrap_or_default())]
    DemoText {
        source_name: String,
        line: u64,
        column: Option<u64>,
        message: String,
    },
}

impl From<mcap::McapError> for ArchiveError {
    fn from(e: mcap::McapError) -> Self {
        ArchiveError::Writer(e.to_string())
    }
}
