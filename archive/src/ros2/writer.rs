//! A deterministic writer of ROS 2 MCAP files: profile `ros2`, `ros2msg` schemas (the type's
//! definition and those it depends on, as rosbag2 stores them), CDR messages. Like the JSON
//! writer it pins everything that could change the bytes: no compression, the fixed library
//! string, a fixed chunk size, a full summary, times chosen by the caller.

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::WriteOptions;
use mcap::records::MessageHeader;

use super::{MsgDefs, Value, encode};
use crate::error::ArchiveError;
use crate::writer::{CHUNK_SIZE, LIBRARY};

/// One topic of a [`Ros2McapWriter`]: its channel and its parsed definitions.
pub struct Ros2Topic {
    channel: u16,
    defs: MsgDefs,
    sequence: u32,
}

/// Writes a ROS 2 bag as one MCAP file.
pub struct Ros2McapWriter {
    w: mcap::Writer<Cursor<Vec<u8>>>,
}

impl Ros2McapWriter {
    pub fn new() -> Result<Self, ArchiveError> {
        let options = WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .library(LIBRARY)
            .chunk_size(Some(CHUNK_SIZE))
            .calculate_chunk_crcs(true)
            .calculate_data_section_crc(true)
            .calculate_summary_section_crc(true);
        Ok(Ros2McapWriter {
            w: options.create(Cursor::new(Vec::new()))?,
        })
    }

    /// A topic of type `type_name` (`pkg/msg/Name`) whose definition is `msgdef` (the type's
    /// fields, then each dependency after a `===` line and `MSG: pkg/Name`).
    pub fn add_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        msgdef: &str,
    ) -> Result<Ros2Topic, ArchiveError> {
        let defs = MsgDefs::parse(type_name, msgdef).map_err(|e| ArchiveError::InvalidInput {
            what: format!("topic '{topic}'"),
            reason: e.to_string(),
        })?;
        let schema = self.w.add_schema(type_name, "ros2msg", msgdef.as_bytes())?;
        let channel = self.w.add_channel(schema, topic, "cdr", &BTreeMap::new())?;
        Ok(Ros2Topic {
            channel,
            defs,
            sequence: 0,
        })
    }

    /// Writes `value` on `topic` at `log_time` (also its publish time).
    pub fn write(
        &mut self,
        topic: &mut Ros2Topic,
        log_time: u64,
        value: &Value,
    ) -> Result<(), ArchiveError> {
        let data = encode(&topic.defs, value).map_err(|e| ArchiveError::InvalidInput {
            what: format!("message {} of type {}", topic.sequence, topic.defs.root),
            reason: e.to_string(),
        })?;
        self.write_cdr(topic, log_time, &data)
    }

    /// Writes already encoded CDR bytes on `topic`.
    pub fn write_cdr(
        &mut self,
        topic: &mut Ros2Topic,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), ArchiveError> {
        let header = MessageHeader {
            channel_id: topic.channel,
            sequence: topic.sequence,
            log_time,
            publish_time: log_time,
        };
        self.w.write_to_known_channel(&header, data)?;
        topic.sequence = topic.sequence.wrapping_add(1);
        Ok(())
    }

    pub fn finish(mut self) -> Result<Vec<u8>, ArchiveError> {
        self.w.finish()?;
        Ok(self.w.into_inner().into_inner())
    }
}
