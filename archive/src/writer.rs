//! The deterministic MCAP writer shared by run archives and demonstration files.
//!
//! Every option that could change the bytes is pinned here: no compression (pure Rust, and no
//! compressor version can change the output), a fixed library string (not the `mcap` crate's
//! version), a fixed chunk size, all summary parts on, and logical timestamps chosen by the
//! caller. The same input therefore always gives the same file, whether it is written into
//! memory or straight into a file (the bytes do not depend on where they go).

use std::collections::BTreeMap;
use std::io::{Cursor, Seek, Write};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions};
use serde::Serialize;

use crate::error::ArchiveError;

/// The library string written into every file's Header record. It names the format family and
/// changes only when our on-disk layout does, never with a dependency upgrade.
pub const LIBRARY: &str = "pipeline-archive/1";

/// Target size of one (uncompressed) chunk.
pub const CHUNK_SIZE: u64 = 256 * 1024;

/// The registered MCAP schema encoding for JSON Schema, and the message encoding for JSON.
pub const SCHEMA_ENCODING: &str = "jsonschema";
pub const MESSAGE_ENCODING: &str = "json";

/// An MCAP writer with the pinned options, into memory (the default) or any seekable output.
pub(crate) struct JsonMcapWriter<W: Write + Seek = Cursor<Vec<u8>>> {
    w: mcap::Writer<W>,
}

impl JsonMcapWriter {
    /// A writer into memory.
    pub fn new() -> Result<Self, ArchiveError> {
        JsonMcapWriter::into_output(Cursor::new(Vec::new()))
    }

    /// The file's bytes.
    pub fn finish(self) -> Result<Vec<u8>, ArchiveError> {
        Ok(self.finish_output()?.into_inner())
    }
}

impl<W: Write + Seek> JsonMcapWriter<W> {
    /// A writer into `out`, from its current position.
    pub fn into_output(out: W) -> Result<Self, ArchiveError> {
        let options = WriteOptions::new()
            .compression(None)
            .profile("")
            .library(LIBRARY)
            .chunk_size(Some(CHUNK_SIZE))
            .use_chunks(true)
            .emit_statistics(true)
            .emit_summary_offsets(true)
            .emit_message_indexes(true)
            .emit_chunk_indexes(true)
            .emit_attachment_indexes(true)
            .emit_metadata_indexes(true)
            .repeat_channels(true)
            .repeat_schemas(true)
            .calculate_chunk_crcs(true)
            .calculate_data_section_crc(true)
            .calculate_summary_section_crc(true)
            .calculate_attachment_crcs(true);
        Ok(JsonMcapWriter {
            w: options.create(out)?,
        })
    }

    /// Adds a JSON-schema channel; returns its id.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
    ) -> Result<u16, ArchiveError> {
        let schema = self
            .w
            .add_schema(schema_name, SCHEMA_ENCODING, schema_json.as_bytes())?;
        Ok(self
            .w
            .add_channel(schema, topic, MESSAGE_ENCODING, &BTreeMap::new())?)
    }

    pub fn write_json<T: Serialize>(
        &mut self,
        channel: u16,
        sequence: u64,
        log_time: u64,
        value: &T,
    ) -> Result<(), ArchiveError> {
        let sequence = u32::try_from(sequence).map_err(|_| ArchiveError::InvalidInput {
            what: "message".into(),
            reason: format!("more than {} messages on one channel", u32::MAX),
        })?;
        let data = serde_json::to_vec(value).map_err(|e| ArchiveError::InvalidInput {
            what: "message".into(),
            reason: e.to_string(),
        })?;
        let header = MessageHeader {
            channel_id: channel,
            sequence,
            log_time,
            publish_time: log_time,
        };
        self.w.write_to_known_channel(&header, &data)?;
        Ok(())
    }

    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        time: u64,
        data: &[u8],
    ) -> Result<(), ArchiveError> {
        self.w.attach(&Attachment {
            log_time: time,
            create_time: time,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: std::borrow::Cow::Borrowed(data),
        })?;
        Ok(())
    }

    pub fn metadata(
        &mut self,
        name: &str,
        map: BTreeMap<String, String>,
    ) -> Result<(), ArchiveError> {
        self.w.write_metadata(&Metadata {
            name: name.to_string(),
            metadata: map,
        })?;
        Ok(())
    }

    /// Writes the summary and the footer; returns the output.
    pub fn finish_output(mut self) -> Result<W, ArchiveError> {
        self.w.finish()?;
        Ok(self.w.into_inner())
    }
}

/// A media type for an artifact's file name, so that viewers open attachments sensibly.
pub fn media_type_for(file_name: &str) -> &'static str {
    let ext = file_name
        .rsplit_once('.')
        .map(|(_, e)| e.to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "json" => "application/json",
        "yaml" | "yml" | "lock" => "application/yaml",
        "csv" => "text/csv",
        "tsv" => "text/tab-separated-values",
        "md" => "text/markdown",
        "txt" | "bif" | "dot" => "text/plain",
        "html" | "htm" => "text/html",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        _ => "application/octet-stream",
    }
}
