//! What a scan of a recording finds: its schemas and channels, errors, damaged stretches
//! and the state of its summary section.

use std::collections::BTreeMap;

pub(super) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// A schema record as read.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemaInfo {
    /// Schema name, e.g. `spinwave_msgs/msg/Signal`.
    pub name: String,
    /// Schema encoding, e.g. `ros2msg`.
    pub encoding: String,
    /// The schema text as stored.
    pub data: Vec<u8>,
}

/// A channel record as read, with what the scan counted on it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// Channel id, unique in the file.
    pub id: u16,
    /// The topic recorded on the channel.
    pub topic: String,
    /// Id of the channel's schema (0: none).
    pub schema_id: u16,
    /// Message encoding, e.g. `cdr`.
    pub message_encoding: String,
    /// The channel's metadata (rosbag2 puts the offered QoS here).
    pub metadata: BTreeMap<String, String>,
    /// Messages the scan read on the channel.
    pub messages: u64,
}

/// Where and why a scan stopped early.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanError {
    /// Byte offset of the record that could not be read.
    pub offset: u64,
    /// Why it could not be read.
    pub reason: String,
}

/// What a scan of the data section found.
#[derive(Debug, Clone, Default)]
pub struct ScanReport {
    /// The header's profile, e.g. `ros2`.
    pub profile: String,
    /// The header's writer library.
    pub library: String,
    /// Schemas by id.
    pub schemas: BTreeMap<u16, SchemaInfo>,
    /// Channels by id.
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Metadata records: name and key-value pairs.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Messages read.
    pub messages: u64,
    /// Complete chunks read.
    pub chunks: u64,
    /// Chunks read per compression (`none`, `zstd`, `lz4`).
    pub compression: BTreeMap<String, u64>,
    /// Earliest log time, ns since the epoch (none without messages).
    pub start_ns: Option<u64>,
    /// Latest log time, ns since the epoch.
    pub end_ns: Option<u64>,
    /// Bytes of the file through the last complete record read.
    pub good_bytes: u64,
    /// Whether the data section ended with its DataEnd record.
    pub data_end: bool,
    /// Whether the header record was read.
    pub header: bool,
    /// The first problem found.
    pub error: Option<ScanError>,
    /// Every stretch that could not be read, in file order (reading went on after each).
    pub damaged: Vec<DamagedRange>,
}

impl ScanReport {
    /// "N messages on T topics in C chunks, up to byte B" — what could be read.
    pub fn readable(&self) -> String {
        let n = |n: u64, what: &str| format!("{n} {what}{}", if n == 1 { "" } else { "s" });
        let where_ = if self.damaged.is_empty() {
            format!("up to byte {}", self.good_bytes)
        } else {
            let ranges: Vec<String> = self
                .damaged
                .iter()
                .map(|d| format!("{}..{}", d.start, d.end))
                .collect();
            format!("around the damaged bytes {}", ranges.join(", "))
        };
        format!(
            "{} on {} in {} could be read ({where_})",
            n(self.messages, "message"),
            n(self.channels.len() as u64, "topic"),
            n(self.chunks, "complete chunk"),
        )
    }
}
/// The summary section's state.
#[derive(Debug, Clone)]
pub enum SummaryState {
    /// A summary that checks out, as parsed.
    Present(Box<mcap::Summary>),
    /// No footer or summary (the file was not closed, or was written without one).
    Missing(String),
    /// A summary that is there but fails its CRC or does not parse.
    Corrupt(String),
}
/// A stretch of the data section that could not be read; reading goes on after it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DamagedRange {
    /// Byte offset of the record that could not be read.
    pub start: u64,
    /// Offset of the next chunk that checks out (header and CRC), where reading went on,
    /// or the end of the file.
    pub end: u64,
    /// Why the record at `start` could not be read.
    pub reason: String,
    /// Messages in the range, where the file says: a damaged chunk's message index
    /// records (they follow it) list its messages. `None`: not knowable from the range.
    pub messages: Option<u64>,
}

impl DamagedRange {
    /// "bytes 120..4711 (37 messages): reason".
    pub fn describe(&self) -> String {
        format!(
            "bytes {}..{} ({}): {}",
            self.start,
            self.end,
            match self.messages {
                Some(1) => "1 message".to_string(),
                Some(n) => format!("{n} messages"),
                None => "an unknown number of messages".to_string(),
            },
            self.reason
        )
    }
}
