//! `swrc recover`: copies every message of the complete chunks of a damaged recording into
//! a new, complete file, reading the input a chunk at a time and writing as it goes.

use super::Recording;
use super::report::{ChannelInfo, DamagedRange, SummaryState};
use super::scan::scan;
use crate::error::RecordingError;
use crate::recording::types::MessageType;
use crate::recording::writer::{Overwrite, open_exclusive, write_err, write_failure};
use crate::{Error, Result};
use mcap::records::MessageHeader;
use std::collections::BTreeMap;
use std::path::Path;

/// What `swrc recover` restored, and what it could not.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecoverReport {
    /// Messages copied.
    pub messages: u64,
    /// Complete chunks they came from.
    pub chunks: u64,
    /// Channels the scan of the input found.
    pub topics: usize,
    /// Whether every record of the input's data section was read (nothing lost).
    pub lossless: bool,
    /// Bytes of the input in damaged ranges (lost).
    pub lost_bytes: u64,
    /// Messages lost: the sum over the damaged ranges where each is known, else what the
    /// input's intact summary statistics count beyond the messages copied; `None` where
    /// neither says.
    pub lost_messages: Option<u64>,
    /// The damaged ranges, in file order.
    pub damaged: Vec<DamagedRange>,
}

impl RecoverReport {
    /// What `swrc recover` prints: what was copied into `output`, then one line per
    /// damaged range.
    pub fn summary(&self, output: &Path) -> String {
        let mut s = format!(
            "recovered {} messages on {} topics from {} complete chunks into {}",
            self.messages,
            self.topics,
            self.chunks,
            output.display()
        );
        if self.lossless {
            s.push_str("; nothing was lost");
            return s;
        }
        s.push_str(&format!(
            "; lost {} bytes in {} damaged range{} ({}):",
            self.lost_bytes,
            self.damaged.len(),
            if self.damaged.len() == 1 { "" } else { "s" },
            match self.lost_messages {
                Some(n) => format!("{n} messages"),
                None => "an unknown number of messages".into(),
            }
        ));
        for d in &self.damaged {
            s.push_str("\n  lost ");
            s.push_str(&d.describe());
        }
        s
    }
}

/// Exit status of `swrc recover` when every message was copied.
pub const RECOVER_LOSSLESS: i32 = 0;
/// Exit status of `swrc recover` when a complete file was written but parts of the input
/// were damaged and lost (what, by byte range and message count, is in the report).
pub const RECOVER_LOSSY: i32 = 3;

fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

/// Copies every message of the complete chunks of `input` (damaged or not, reading on
/// after each damaged stretch) into a new, complete file `output`, with the same schemas,
/// channels and metadata records. `output` must not exist unless `overwrite` says so, is
/// never the input itself (also not through a link), and is locked while it is written.
///
/// # Errors
/// An input that is not MCAP or holds nothing readable, an output that exists (without
/// overwrite), is the input or is locked, or a write failure.
pub fn recover(input: &Path, output: &Path, overwrite: Overwrite) -> Result<RecoverReport> {
    let in_meta = std::fs::metadata(input).map_err(|e| Error::Io {
        path: input.to_path_buf(),
        source: e,
    })?;
    if let Ok(out_meta) = std::fs::metadata(output) {
        if same_file(&in_meta, &out_meta) {
            return Err(Error::invalid(
                "output",
                output.display(),
                &format!(
                    "a file other than the input {} (it is the same file, directly or through a link: writing it would destroy the input)",
                    input.display()
                ),
            ));
        }
        if overwrite == Overwrite::No {
            return Err(Error::invalid(
                "output",
                output.display(),
                "a file that does not exist yet: an existing file is never replaced unless asked (--overwrite)",
            ));
        }
    }
    let rec = Recording::open_lenient(input)?;
    if rec.scan.messages == 0 && !rec.scan.damaged.is_empty() {
        return Err(RecordingError::Unrecoverable {
            path: input.to_path_buf(),
            damaged: rec
                .scan
                .damaged
                .iter()
                .map(DamagedRange::describe)
                .collect(),
        }
        .into());
    }
    let werr = |e| write_err(output, e);
    let file = open_exclusive(output, overwrite)?;
    let profile = if rec.scan.profile.is_empty() {
        "ros2".to_string()
    } else {
        rec.scan.profile.clone()
    };
    let mut w = mcap::WriteOptions::new()
        .profile(profile)
        .library(format!("swrc/{} (recover)", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .create(std::io::BufWriter::new(file))
        .map_err(werr)?;
    let mut schema_ids = BTreeMap::new();
    for (id, s) in &rec.scan.schemas {
        schema_ids.insert(
            *id,
            w.add_schema(&s.name, &s.encoding, &s.data).map_err(werr)?,
        );
    }
    let mut channel_ids = BTreeMap::new();
    for (id, c) in &rec.scan.channels {
        let sid = schema_ids.get(&c.schema_id).copied().unwrap_or(0);
        channel_ids.insert(
            *id,
            w.add_channel(sid, &c.topic, &c.message_encoding, &c.metadata)
                .map_err(werr)?,
        );
    }
    for (name, m) in &rec.scan.metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.clone(),
            metadata: m.clone(),
        })
        .map_err(werr)?;
    }
    let mut copied = 0u64;
    let mut cb = |c: &ChannelInfo, _: Option<MessageType>, h: &MessageHeader, d: &[u8]| {
        let ch = channel_ids.get(&c.id).copied().unwrap_or(c.id);
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: ch,
                ..*h
            },
            d,
        )
        .map_err(werr)?;
        copied += 1;
        Ok(())
    };
    // A write failure stops the copy and comes back as such (not as damage of the input).
    let scan2 = scan(&rec.file, &mut cb)?;
    w.finish().map_err(werr)?;
    let mut sink = w.into_inner();
    std::io::Write::flush(&mut sink).map_err(|e| write_failure(output, &e, Some(&e)))?;
    drop(sink);
    let damaged = scan2.damaged;
    let lost_messages = if damaged.iter().all(|d| d.messages.is_some()) {
        Some(damaged.iter().filter_map(|d| d.messages).sum())
    } else {
        match &rec.summary {
            SummaryState::Present(s) => s
                .stats
                .as_ref()
                .and_then(|st| st.message_count.checked_sub(copied)),
            _ => None,
        }
    };
    Ok(RecoverReport {
        messages: copied,
        chunks: scan2.chunks,
        topics: rec.scan.channels.len(),
        lossless: damaged.is_empty(),
        lost_bytes: damaged.iter().map(|d| d.end - d.start).sum(),
        lost_messages,
        damaged,
    })
}
