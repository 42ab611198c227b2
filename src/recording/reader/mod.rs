//! Reading recordings: a record-by-record scan of the data section that says where each
//! damaged record is and reads on past it, CRC checks of the chunks, the data section and
//! the summary, schema checks against this build's messages, `swrc info`'s figures, and
//! `swrc recover`, which copies every message of the complete chunks of a damaged file
//! into a new, complete one. Hand-written rather than the mcap crate's readers (which
//! still parse the records, chunks and summary) for that damage reporting and to stream a
//! file of any size: memory holds one chunk and what the scan found.

mod info;
mod recover;
mod report;
mod scan;
mod source;
mod summary;

pub use info::{RecordingInfo, TopicInfo};
pub use recover::{RECOVER_LOSSLESS, RECOVER_LOSSY, RecoverReport, recover};
pub use report::{ChannelInfo, DamagedRange, ScanError, ScanReport, SchemaInfo, SummaryState};

use crate::error::RecordingError;
use crate::recording::types::{MessageType, check_schema};
use crate::{Error, Result};
use mcap::records::MessageHeader;
use report::MAGIC;
use scan::scan;
use source::{Bytes, FileBytes};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A message as recorded.
#[derive(Debug, Clone, Copy)]
pub struct Recorded<'a> {
    /// The channel it was recorded on.
    pub channel: &'a ChannelInfo,
    /// Its `spinwave_msgs` type, if the channel's schema names one.
    pub message_type: Option<MessageType>,
    /// The writer's sequence number.
    pub sequence: u32,
    /// When it was logged, ns since the epoch.
    pub log_time: u64,
    /// When it was published, ns since the epoch.
    pub publish_time: u64,
    /// The serialised message, as stored.
    pub data: &'a [u8],
}

/// An opened recording: what its scan found, and the file, read again a chunk at a time
/// by [`Recording::for_each`].
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    file: FileBytes,
    /// What the scan of the data section found.
    pub scan: ScanReport,
    /// The summary section's state.
    pub summary: SummaryState,
}

impl Recording {
    /// Reads `path` and scans it, keeping whatever is damaged as findings ([`Recording::check`]
    /// turns them into an error).
    ///
    /// # Errors
    /// A file that cannot be read or is not MCAP at all.
    pub fn open_lenient(path: &Path) -> Result<Self> {
        let file = FileBytes::open(path)?;
        let path_buf = path.to_path_buf();
        let start = file.read_vec(0, MAGIC.len() as u64)?;
        if start.len() < MAGIC.len() {
            return Err(RecordingError::TooShort {
                path: path_buf,
                len: start.len() as u64,
            }
            .into());
        }
        if start[..] != MAGIC[..] {
            return Err(RecordingError::NotMcap {
                path: path_buf,
                first: start[..8].to_vec(),
            }
            .into());
        }
        let scan = scan(&file, &mut |_, _, _, _| Ok(()))?;
        if !scan.header {
            let why = scan
                .error
                .as_ref()
                .map_or("no header record".to_string(), |e| e.reason.clone());
            return Err(RecordingError::NoHeader {
                path: path_buf,
                why,
            }
            .into());
        }
        let summary = summary::read_summary(&file)?;
        Ok(Recording {
            path: path.to_path_buf(),
            file,
            scan,
            summary,
        })
    }

    /// Reads `path` and checks it whole: every record, chunk CRC, data and summary CRC, and
    /// every schema against this build's messages.
    ///
    /// # Errors
    /// [`RecordingError`] that says what is wrong and what could be read.
    pub fn open(path: &Path) -> Result<Self> {
        let r = Self::open_lenient(path)?;
        r.check()?;
        Ok(r)
    }

    /// The problems of a leniently opened file as one error, or `Ok` for a sound file.
    ///
    /// # Errors
    /// [`RecordingError`] that says what is wrong and what could be read.
    pub fn check(&self) -> Result<()> {
        let path = self.path.clone();
        let readable = self.scan.readable();
        if let Some(e) = &self.scan.error {
            return Err(RecordingError::Damaged {
                path,
                offset: e.offset,
                reason: e.reason.clone(),
                readable,
                hint: "; `swrc recover` copies them into a complete file",
            }
            .into());
        }
        match &self.summary {
            SummaryState::Present(s) => {
                if let Some(st) = &s.stats
                    && st.message_count != self.scan.messages
                {
                    return Err(RecordingError::MessageCount {
                        path,
                        in_summary: st.message_count,
                        in_data: self.scan.messages,
                        readable,
                    }
                    .into());
                }
                if !s.chunk_indexes.is_empty() && s.chunk_indexes.len() as u64 != self.scan.chunks {
                    return Err(RecordingError::ChunkCount {
                        path,
                        in_summary: s.chunk_indexes.len() as u64,
                        in_data: self.scan.chunks,
                        readable,
                    }
                    .into());
                }
            }
            SummaryState::Missing(why) => {
                return Err(RecordingError::NoSummary {
                    path,
                    why: why.clone(),
                    readable,
                }
                .into());
            }
            SummaryState::Corrupt(why) => {
                return Err(RecordingError::BadSummary {
                    path,
                    why: why.clone(),
                    readable,
                }
                .into());
            }
        }
        if !self.scan.data_end {
            return Err(RecordingError::NoDataEnd { path, readable }.into());
        }
        if self.scan.profile != "ros2" {
            return Err(RecordingError::Profile {
                path,
                profile: self.scan.profile.clone(),
                readable,
            }
            .into());
        }
        for c in self.scan.channels.values() {
            self.channel_problem(c)
                .map_err(|detail| RecordingError::Undecodable {
                    path: path.clone(),
                    topic: c.topic.clone(),
                    detail,
                    readable: readable.clone(),
                    messages: c.messages,
                })?;
        }
        Ok(())
    }

    /// The message type of a channel, checking its schema and encoding.
    ///
    /// # Errors
    /// [`RecordingError::Topic`] naming the topic and what does not match.
    pub fn channel_type(&self, c: &ChannelInfo) -> Result<MessageType> {
        self.channel_problem(c).map_err(|detail| {
            RecordingError::Topic {
                path: self.path.clone(),
                topic: c.topic.clone(),
                detail,
            }
            .into()
        })
    }

    /// The type of a channel, or what is wrong with its encoding or schema.
    fn channel_problem(&self, c: &ChannelInfo) -> std::result::Result<MessageType, String> {
        if c.message_encoding != "cdr" {
            return Err(format!(
                "message encoding '{}', expected cdr",
                c.message_encoding
            ));
        }
        let s = self
            .scan
            .schemas
            .get(&c.schema_id)
            .ok_or_else(|| format!("schema {} is not in the file", c.schema_id))?;
        check_schema(&s.name, &s.encoding, &s.data).map_err(|e| match e {
            Error::Recording(RecordingError::Schema { detail, .. }) => format!("schema {detail}"),
            other => other.to_string(),
        })
    }

    /// Calls `f` with every message in file order (the order the recorder received them).
    ///
    /// # Errors
    /// What `f` returns, or a damaged file ([`Recording::check`] first to know in advance).
    pub fn for_each(&self, mut f: impl FnMut(Recorded<'_>) -> Result<()>) -> Result<()> {
        let mut cb = |c: &ChannelInfo, ty: Option<MessageType>, h: &MessageHeader, d: &[u8]| {
            f(Recorded {
                channel: c,
                message_type: ty,
                sequence: h.sequence,
                log_time: h.log_time,
                publish_time: h.publish_time,
                data: d,
            })
        };
        // An error of `f` stops the scan and comes back as it is, not as damage.
        let r = scan(&self.file, &mut cb)?;
        match &r.error {
            Some(e) => Err(RecordingError::Damaged {
                path: self.path.clone(),
                offset: e.offset,
                reason: e.reason.clone(),
                readable: r.readable(),
                hint: "",
            }
            .into()),
            None => Ok(()),
        }
    }

    /// The metadata record `name`, if the file has one.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.scan
            .metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }
}
