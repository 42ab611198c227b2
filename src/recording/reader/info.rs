//! `swrc info`'s figures of an opened recording, and how they are printed.

use super::Recording;
use super::report::SummaryState;
use super::source::Bytes;
use std::collections::BTreeMap;

impl Recording {
    /// The figures `swrc info` prints.
    pub fn info(&self) -> RecordingInfo {
        let topics = self
            .scan
            .channels
            .values()
            .map(|c| {
                let schema = self.scan.schemas.get(&c.schema_id);
                TopicInfo {
                    topic: c.topic.clone(),
                    message_type: schema.map_or_else(String::new, |s| s.name.clone()),
                    messages: c.messages,
                    schema_ok: self.channel_type(c).is_ok(),
                }
            })
            .collect();
        RecordingInfo {
            path: self.path.display().to_string(),
            bytes: self.file.size(),
            profile: self.scan.profile.clone(),
            library: self.scan.library.clone(),
            messages: self.scan.messages,
            chunks: self.scan.chunks,
            compression: self.scan.compression.clone(),
            start_ns: self.scan.start_ns,
            end_ns: self.scan.end_ns,
            duration_s: match (self.scan.start_ns, self.scan.end_ns) {
                (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
                _ => 0.0,
            },
            summary: match &self.summary {
                SummaryState::Present(_) => "present".into(),
                SummaryState::Missing(w) => format!("missing: {w}"),
                SummaryState::Corrupt(w) => format!("corrupt: {w}"),
            },
            statistics_messages: match &self.summary {
                SummaryState::Present(s) => s.stats.as_ref().map(|s| s.message_count),
                _ => None,
            },
            metadata: self.scan.metadata.iter().map(|(n, _)| n.clone()).collect(),
            topics,
            problem: self.check().err().map(|e| e.to_string()),
        }
    }
}

/// One topic of `swrc info`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TopicInfo {
    /// The topic.
    pub topic: String,
    /// Name of its schema (empty without one).
    pub message_type: String,
    /// Messages read on it.
    pub messages: u64,
    /// Whether its schema and encoding are a `spinwave_msgs` type this crate decodes.
    pub schema_ok: bool,
}

/// What `swrc info` reports.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecordingInfo {
    /// The file.
    pub path: String,
    /// Size of the file, bytes.
    pub bytes: u64,
    /// The header's profile, e.g. `ros2`.
    pub profile: String,
    /// The header's writer library.
    pub library: String,
    /// Messages read.
    pub messages: u64,
    /// Complete chunks read.
    pub chunks: u64,
    /// Chunks per compression (`none`, `zstd`, `lz4`).
    pub compression: BTreeMap<String, u64>,
    /// Earliest log time, ns since the epoch.
    pub start_ns: Option<u64>,
    /// Latest log time, ns since the epoch.
    pub end_ns: Option<u64>,
    /// From the earliest to the latest log time, s (0 without messages).
    pub duration_s: f64,
    /// The summary section: `present`, or `missing: ...` / `corrupt: ...` with why.
    pub summary: String,
    /// Message count of the summary's statistics record, if there is one.
    pub statistics_messages: Option<u64>,
    /// Names of the metadata records.
    pub metadata: Vec<String>,
    /// One entry per channel, in channel-id order.
    pub topics: Vec<TopicInfo>,
    /// Why the file is not sound, if it is not.
    pub problem: Option<String>,
}

impl std::fmt::Display for RecordingInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = |ns: Option<u64>| ns.map_or("-".to_string(), |n| format!("{:.9}", n as f64 * 1e-9));
        writeln!(f, "file:        {} ({} bytes)", self.path, self.bytes)?;
        writeln!(
            f,
            "profile:     {}  library: {}",
            self.profile, self.library
        )?;
        writeln!(f, "messages:    {}", self.messages)?;
        writeln!(f, "duration:    {:.3} s", self.duration_s)?;
        writeln!(f, "start:       {}", t(self.start_ns))?;
        writeln!(f, "end:         {}", t(self.end_ns))?;
        let comp: Vec<String> = self
            .compression
            .iter()
            .map(|(c, n)| format!("{c}: {n}"))
            .collect();
        writeln!(
            f,
            "compression: {} chunks ({})",
            self.chunks,
            comp.join(", ")
        )?;
        writeln!(f, "summary:     {}", self.summary)?;
        if !self.metadata.is_empty() {
            writeln!(f, "metadata:    {}", self.metadata.join(", "))?;
        }
        writeln!(f, "channels:")?;
        let w = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
        for tp in &self.topics {
            writeln!(
                f,
                "  {:<w$}  {:>8} msgs  {}{}",
                tp.topic,
                tp.messages,
                tp.message_type,
                if tp.schema_ok {
                    ""
                } else {
                    "  (schema not this build's)"
                },
            )?;
        }
        if let Some(p) = &self.problem {
            writeln!(f, "problem:     {p}")?;
        }
        Ok(())
    }
}
