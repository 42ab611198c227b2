//! The recording subsystem's errors (reading, checking and writing MCAP files), with the
//! file, the byte offset of a damaged record and what could still be read as typed fields.

use std::path::PathBuf;

/// A recording that cannot be read or written as asked.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// Fewer bytes than the MCAP magic.
    #[error(
        "recording {}: {len} bytes, shorter than the 8-byte MCAP magic: not an MCAP file (truncated?); nothing could be read",
        path.display()
    )]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Its length in bytes.
        len: u64,
    },
    /// A file that does not start with the MCAP magic.
    #[error(
        "recording {}: does not start with the MCAP magic (first bytes {first:02x?}): not an MCAP file; nothing could be read",
        path.display()
    )]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// Its first 8 bytes.
        first: Vec<u8>,
    },
    /// The header record does not parse.
    #[error(
        "recording {}: the MCAP header record cannot be read: {why}; nothing could be read",
        path.display()
    )]
    NoHeader {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// A record of the data section that does not parse.
    #[error("recording {}: damaged at byte {offset}: {reason}; {readable}{hint}", path.display())]
    Damaged {
        /// The file.
        path: PathBuf,
        /// Byte offset of the damaged record.
        offset: u64,
        /// What is wrong with it.
        reason: String,
        /// What could be read before it (messages, chunks, topics).
        readable: String,
        /// What to do about it (empty, or `; ` and a hint).
        hint: &'static str,
    },
    /// The summary's message count disagrees with the data section.
    #[error(
        "recording {}: the summary's statistics count {in_summary} messages, the data section holds {in_data}; {readable}",
        path.display()
    )]
    MessageCount {
        /// The file.
        path: PathBuf,
        /// Messages the summary counts.
        in_summary: u64,
        /// Messages in the data section.
        in_data: u64,
        /// What could be read.
        readable: String,
    },
    /// The summary's chunk index disagrees with the data section.
    #[error(
        "recording {}: the summary indexes {in_summary} chunks, the data section holds {in_data}; {readable}",
        path.display()
    )]
    ChunkCount {
        /// The file.
        path: PathBuf,
        /// Chunks the summary indexes.
        in_summary: u64,
        /// Chunks in the data section.
        in_data: u64,
        /// What could be read.
        readable: String,
    },
    /// No summary section (a recording cut short).
    #[error(
        "recording {}: no summary: {why}; {readable}; `swrc recover` writes a complete file",
        path.display()
    )]
    NoSummary {
        /// The file.
        path: PathBuf,
        /// Why the summary is missing.
        why: String,
        /// What could be read.
        readable: String,
    },
    /// A summary section that does not parse or check.
    #[error("recording {}: {why}; {readable}", path.display())]
    BadSummary {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
        /// What could be read.
        readable: String,
    },
    /// A data section without its end record.
    #[error("recording {}: the data section has no end record; {readable}", path.display())]
    NoDataEnd {
        /// The file.
        path: PathBuf,
        /// What could be read.
        readable: String,
    },
    /// Not a ROS 2 recording.
    #[error(
        "recording {}: profile '{profile}', expected ros2 (a ROS 2 recording); {readable}",
        path.display()
    )]
    Profile {
        /// The file.
        path: PathBuf,
        /// The profile in its header.
        profile: String,
        /// What could be read.
        readable: String,
    },
    /// A topic whose schema or encoding this build cannot decode.
    #[error(
        "recording {}: topic {topic}: {detail}; {readable}, {messages} of them on {topic} cannot be decoded by this build",
        path.display()
    )]
    Undecodable {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What does not match.
        detail: String,
        /// What could be read.
        readable: String,
        /// Messages on the topic.
        messages: u64,
    },
    /// A channel whose schema or encoding this build cannot decode.
    #[error("recording {} topic {topic}: {detail}", path.display())]
    Topic {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What does not match.
        detail: String,
    },
    /// A recorded schema this build cannot decode.
    #[error("recording schema: {detail}")]
    Schema {
        /// The schema's name as recorded.
        name: String,
        /// What differs (naming the schema).
        detail: String,
    },
    /// No `readout` topic to evaluate.
    #[error(
        "recording {}: no `readout` topic (recorded: {}); eval needs the readout, signal and target streams",
        path.display(),
        recorded.join(", ")
    )]
    NoReadoutTopic {
        /// The file.
        path: PathBuf,
        /// The topics it holds.
        recorded: Vec<String>,
    },
    /// Readout streams in more than one namespace, none chosen.
    #[error(
        "recording {}: readout streams in several namespaces ({}): choose one with --namespace",
        path.display(),
        namespaces.join(", ")
    )]
    SeveralNamespaces {
        /// The file.
        path: PathBuf,
        /// The namespaces with a `readout` topic.
        namespaces: Vec<String>,
    },
    /// A stream recorded with another message type than eval reads on it.
    #[error("recording {}: topic {topic} holds {holds}, expected {expected}", path.display())]
    WrongType {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its recorded type.
        holds: String,
        /// The type eval reads there.
        expected: String,
    },
    /// A message whose payload does not decode as its type.
    #[error(
        "recording {}: topic {topic} message {sequence} does not decode: {detail}",
        path.display()
    )]
    Undecoded {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's sequence number.
        sequence: u64,
        /// The decoder's error.
        detail: String,
    },
    /// A stream eval needs with no message.
    #[error("recording {}: no messages on {topic}", path.display())]
    NoMessages {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
    },
    /// Run metadata that does not parse.
    #[error("recording {} metadata {key}: {detail}", path.display())]
    Metadata {
        /// The file.
        path: PathBuf,
        /// The metadata record.
        key: String,
        /// What does not parse.
        detail: String,
    },
    /// Recorded streams that do not fit the run's settings or each other.
    #[error("recording {}: {detail}", path.display())]
    Streams {
        /// The file.
        path: PathBuf,
        /// What does not fit, with the steps and counts concerned.
        detail: String,
    },
    /// The disk filled up while writing.
    #[error(
        "recording {}: disk full: the write failed after {written} bytes were written to {} ({detail}); free space and record again (`swrc recover` copies the complete chunks written so far)",
        path.display(),
        path.display()
    )]
    DiskFull {
        /// The file.
        path: PathBuf,
        /// Bytes the file holds.
        written: u64,
        /// The write's error.
        detail: String,
    },
    /// Any other write failure.
    #[error("recording {}: write failed: {detail}", path.display())]
    WriteFailed {
        /// The file.
        path: PathBuf,
        /// The write's error.
        detail: String,
    },
    /// A damaged recording with no complete chunk left to copy.
    #[error(
        "recording {}: nothing could be recovered (no complete chunk holds a message); damaged: {}",
        path.display(),
        damaged.join("; ")
    )]
    Unrecoverable {
        /// The file.
        path: PathBuf,
        /// Each damaged stretch, described.
        damaged: Vec<String>,
    },
    /// Another writer holds the file's lock.
    #[error(
        "recording {}: another process is writing this file (it holds its exclusive lock): refused, the file is left as it is; choose another output",
        path.display()
    )]
    Locked {
        /// The file.
        path: PathBuf,
    },
}
