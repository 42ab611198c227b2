//! Reading recordings: a record-by-record scan of the data section that stops at the first
//! damaged record and says where, CRC checks of the chunks, the data section and the
//! summary, schema checks against this build's messages, `swrc info`'s figures, and
//! `swrc recover`, which copies every message of the complete chunks of a damaged file
//! into a new, complete one.

use crate::recording::types::{MessageType, check_schema};
use crate::recording::writer::{MAX_CHUNK_BYTES, MAX_CHUNK_SIZE, MAX_MESSAGE_BYTES, Overwrite};
use crate::{Error, Result};
use mcap::records::{MessageHeader, Record};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// A schema record as read.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemaInfo {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel record as read, with what the scan counted on it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub schema_id: u16,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub messages: u64,
}

/// Where and why a scan stopped early.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanError {
    /// Byte offset of the record that could not be read.
    pub offset: u64,
    pub reason: String,
}

/// What a scan of the data section found.
#[derive(Debug, Clone, Default)]
pub struct ScanReport {
    pub profile: String,
    pub library: String,
    pub schemas: BTreeMap<u16, SchemaInfo>,
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    pub messages: u64,
    pub chunks: u64,
    pub compression: BTreeMap<String, u64>,
    pub start_ns: Option<u64>,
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

/// A message as recorded.
#[derive(Debug, Clone, Copy)]
pub struct Recorded<'a> {
    pub channel: &'a ChannelInfo,
    pub message_type: Option<MessageType>,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

/// The summary section's state.
#[derive(Debug, Clone)]
pub enum SummaryState {
    Present(Box<mcap::Summary>),
    /// No footer or summary (the file was not closed, or was written without one).
    Missing(String),
    /// A summary that is there but fails its CRC or does not parse.
    Corrupt(String),
}

/// A recording read into memory.
pub struct Recording {
    pub path: PathBuf,
    data: Vec<u8>,
    pub scan: ScanReport,
    pub summary: SummaryState,
    /// Data section CRC mismatch, if any.
    pub data_crc_error: Option<String>,
}

fn le_u64(b: &[u8]) -> u64 {
    u64::from_le_bytes(b[..8].try_into().unwrap_or([0; 8]))
}

fn le_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes(b[..4].try_into().unwrap_or([0; 4]))
}

/// Callback for each message of a complete chunk (or an unchunked message).
type OnMessage<'f> =
    dyn FnMut(&ChannelInfo, Option<MessageType>, &MessageHeader, &[u8]) -> Result<()> + 'f;

/// Why a record could not be taken in: the file is damaged there, or the caller's
/// callback stopped the scan (its error is handed back as it is, not as damage).
enum Fail {
    Damage(String),
    Caller(Error),
}

impl From<String> for Fail {
    fn from(reason: String) -> Self {
        Fail::Damage(reason)
    }
}

/// A stretch of the data section that could not be read; reading goes on after it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DamagedRange {
    /// Byte offset of the record that could not be read.
    pub start: u64,
    /// Offset of the next chunk that checks out (header and CRC), where reading went on,
    /// or the end of the file.
    pub end: u64,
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

/// Scans the data section of `buf` (which starts with the magic) record by record.
/// Messages of a chunk reach `on_message` only once the whole chunk has been read and its
/// CRC checked, so what a damaged file yields is exactly its complete chunks. After a
/// record that cannot be read the scan resynchronises on the next chunk that checks out
/// (see [`next_valid_chunk`]), so damage loses only the records it hits.
///
/// # Errors
/// Only what `on_message` returns; damage is reported in the [`ScanReport`].
fn scan(buf: &[u8], on_message: &mut OnMessage<'_>) -> Result<ScanReport> {
    let mut r = ScanReport {
        good_bytes: MAGIC.len() as u64,
        ..Default::default()
    };
    let mut pos = MAGIC.len();
    let mut data_crc_end = None;
    while pos < buf.len() {
        match read_record(buf, pos, &mut r, on_message, &mut data_crc_end) {
            Ok((next, stop)) => {
                r.good_bytes = next as u64;
                if stop {
                    break;
                }
                pos = next;
            }
            Err(Fail::Caller(e)) => return Err(e),
            Err(Fail::Damage(reason)) => {
                // Without the header the file is not taken for MCAP at all: no resync.
                let resume = if r.header {
                    next_valid_chunk(buf, pos + 1)
                } else {
                    None
                };
                let end = resume.unwrap_or(buf.len());
                r.damaged.push(DamagedRange {
                    start: pos as u64,
                    end: end as u64,
                    reason: reason.clone(),
                    messages: messages_in(buf, pos, end),
                });
                r.error.get_or_insert(ScanError {
                    offset: pos as u64,
                    reason,
                });
                match resume {
                    Some(q) => pos = q,
                    None => break,
                }
            }
        }
    }
    if let Some((end, crc)) = data_crc_end
        && crc != 0
    {
        let got = crc32fast::hash(&buf[..end]);
        if got != crc {
            r.error.get_or_insert(ScanError {
                offset: end as u64,
                reason: format!(
                    "data section CRC is {got:08x}, the DataEnd record says {crc:08x}: bytes were changed"
                ),
            });
        }
    }
    Ok(r)
}

/// Reads the record at `pos` into `r`: the offset after it, and whether the data section
/// ends there (DataEnd or Footer).
fn read_record(
    buf: &[u8],
    pos: usize,
    r: &mut ScanReport,
    on_message: &mut OnMessage<'_>,
    data_crc_end: &mut Option<(usize, u32)>,
) -> std::result::Result<(usize, bool), Fail> {
    if buf.len() - pos < 9 {
        return Err(Fail::Damage(format!(
            "file ends inside a record header ({} of 9 bytes)",
            buf.len() - pos
        )));
    }
    let op = buf[pos];
    let len = le_u64(&buf[pos + 1..]);
    let body_start = pos + 9;
    if len > (buf.len() - body_start) as u64 {
        let left = buf.len() - body_start;
        return Err(Fail::Damage(if op == 0x06 && len == u64::MAX {
            format!(
                "a chunk the writer had not finished ({left} bytes of it are in the file): the file was cut short while it was being written"
            )
        } else {
            format!(
                "record (opcode 0x{op:02x}) of {len} bytes runs past the end of the file ({left} bytes left): the file was cut short, or the length is damaged"
            )
        }));
    }
    let next = body_start + len as usize;
    let record = mcap::read::parse_record(op, &buf[body_start..next])
        .map_err(|e| format!("record (opcode 0x{op:02x}) does not parse: {e}"))?;
    if pos == MAGIC.len() && !matches!(record, Record::Header(_)) {
        return Err(Fail::Damage(format!(
            "the first record has opcode 0x{op:02x}, not the header (0x01)"
        )));
    }
    match record {
        Record::Header(h) => {
            if pos != MAGIC.len() {
                return Err(Fail::Damage("a second header record".into()));
            }
            r.header = true;
            r.profile = h.profile;
            r.library = h.library;
        }
        Record::DataEnd(d) => {
            *data_crc_end = Some((pos, d.data_section_crc));
            r.data_end = true;
            return Ok((next, true));
        }
        Record::Footer(_) => return Ok((next, true)),
        Record::Chunk { header, .. } => {
            let compression = header.compression.clone();
            let inner = chunk_records(&buf[pos..next], &header, pos as u64)?;
            // The chunk is whole: take in its records.
            for rec in inner {
                absorb(r, rec, on_message)?;
            }
            r.chunks += 1;
            let c = if compression.is_empty() {
                "none".to_string()
            } else {
                compression
            };
            *r.compression.entry(c).or_insert(0) += 1;
        }
        other => absorb(r, other, on_message)?,
    }
    Ok((next, false))
}

/// The offset of the first chunk record at or after `from` that checks out: its length
/// fits the file, its header parses with a known compression, and its records decompress
/// and match its CRC. Only a chunk under a CRC counts, so bytes that merely parse as a
/// chunk header are never taken for one.
fn next_valid_chunk(buf: &[u8], from: usize) -> Option<usize> {
    let mut q = from;
    while q < buf.len() {
        q += buf[q..].iter().position(|&b| b == 0x06)?;
        if chunk_checks_out(buf, q) {
            return Some(q);
        }
        q += 1;
    }
    None
}

fn chunk_checks_out(buf: &[u8], q: usize) -> bool {
    if buf.len() - q < 9 {
        return false;
    }
    let len = le_u64(&buf[q + 1..]);
    if len > (buf.len() - q - 9) as u64 {
        return false;
    }
    let end = q + 9 + len as usize;
    match mcap::read::parse_record(0x06, &buf[q + 9..end]) {
        Ok(Record::Chunk { header, .. }) => {
            header.uncompressed_crc != 0
                && matches!(header.compression.as_str(), "" | "zstd" | "lz4")
                && chunk_records(&buf[q..end], &header, q as u64).is_ok()
        }
        _ => false,
    }
}

/// Messages in the damaged range `start..end`, where the records' own lengths lead from
/// `start` exactly to `end` (so they can be trusted) and every chunk in it is followed by
/// its message index records, one entry per message. `None` where that is not so.
fn messages_in(buf: &[u8], start: usize, end: usize) -> Option<u64> {
    let mut p = start;
    let mut n = 0u64;
    // Whether the last chunk seen is still waiting for a message index record.
    let mut chunk_without_index = false;
    let mut in_chunk = false;
    while p < end {
        if end - p < 9 {
            return None;
        }
        let op = buf[p];
        let len = usize::try_from(le_u64(&buf[p + 1..])).ok()?;
        let e = p.checked_add(9)?.checked_add(len)?;
        if e > end {
            return None;
        }
        match op {
            0x06 => {
                if chunk_without_index {
                    return None;
                }
                chunk_without_index = true;
                in_chunk = true;
            }
            // Message indexes before the range's first chunk belong to a chunk already read.
            0x07 if in_chunk => match mcap::read::parse_record(op, &buf[p + 9..e]) {
                Ok(Record::MessageIndex(mi)) => {
                    n += mi.records.len() as u64;
                    chunk_without_index = false;
                }
                _ => return None,
            },
            0x05 => n += 1,
            0x01..=0x10 => {}
            _ => return None,
        }
        p = e;
    }
    (!chunk_without_index).then_some(n)
}

/// The records of one chunk (`record`: the whole chunk record, opcode and length first;
/// `at`: its offset in the file). The declared uncompressed size is checked against
/// [`MAX_CHUNK_BYTES`] and against what the compressed bytes can hold before anything is
/// allocated, decompression never goes past the declared size, and the CRC is checked
/// before any record is parsed, so a damaged or hostile chunk is an error, never an
/// allocation the size of a length field.
fn chunk_records(
    record: &[u8],
    header: &mcap::records::ChunkHeader,
    at: u64,
) -> std::result::Result<Vec<Record<'static>>, String> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let stored = if header.compression.is_empty() {
        "stored"
    } else {
        header.compression.as_str()
    };
    if header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(format!(
            "chunk header says {} uncompressed bytes (the chunk at byte {at}, from {} {stored} bytes), more than the cap of {MAX_CHUNK_BYTES} bytes per chunk (a chunk_size of at most {MAX_CHUNK_SIZE} bytes and one message of at most {MAX_MESSAGE_BYTES}): refused before decompressing; the header is damaged or the chunk is a decompression bomb",
            header.uncompressed_size, header.compressed_size
        ));
    }
    // Largest expansion of each compression: zstd RLE blocks (4 bytes per 128 KiB block),
    // lz4 (about 255x), stored data (1x).
    let ratio: u64 = match header.compression.as_str() {
        "zstd" => 1 << 15,
        "lz4" => 256,
        _ => 1,
    };
    let most = header
        .compressed_size
        .saturating_mul(ratio)
        .saturating_add(1 << 16)
        .min(MAX_CHUNK_BYTES);
    if header.compression.is_empty() && header.uncompressed_size != header.compressed_size {
        return Err(format!(
            "chunk header says {} uncompressed bytes, but the chunk stores {} bytes uncompressed: the chunk header is damaged",
            header.uncompressed_size, header.compressed_size
        ));
    }
    if header.uncompressed_size > most {
        return Err(format!(
            "chunk header says {} uncompressed bytes, more than its {} {stored} bytes can hold (at most {most}): the chunk header is damaged",
            header.uncompressed_size, header.compressed_size,
        ));
    }
    let limit = usize::try_from(most.max(record.len() as u64)).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    let mut rest = record;
    let mut out = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| format!("chunk is damaged: {e}"))? {
            LinearReadEvent::ReadRequest(_) => {
                let n = rest.len();
                reader.insert(n).copy_from_slice(rest);
                reader.notify_read(n);
                rest = &[];
            }
            LinearReadEvent::Record { opcode, data } => {
                let rec = mcap::read::parse_record(opcode, data).map_err(|e| {
                    format!("chunk is damaged: record (opcode 0x{opcode:02x}) does not parse: {e}")
                })?;
                if matches!(rec, Record::Chunk { .. }) {
                    return Err("chunk is damaged: it holds a chunk".into());
                }
                out.push(rec.into_owned());
            }
        }
    }
    Ok(out)
}

/// Takes one non-chunk record into the report.
fn absorb(
    r: &mut ScanReport,
    rec: Record<'_>,
    on_message: &mut OnMessage<'_>,
) -> std::result::Result<(), Fail> {
    match rec {
        Record::Schema { header, data } => {
            let s = SchemaInfo {
                name: header.name,
                encoding: header.encoding,
                data: data.into_owned(),
            };
            if let Some(old) = r.schemas.get(&header.id)
                && *old != s
            {
                return Err(format!("schema {} redefined differently", header.id).into());
            }
            r.schemas.insert(header.id, s);
        }
        Record::Channel(c) => {
            if c.schema_id != 0 && !r.schemas.contains_key(&c.schema_id) {
                return Err(format!(
                    "channel {} ({}) names schema {}, which was not defined before it",
                    c.id, c.topic, c.schema_id
                )
                .into());
            }
            let info = ChannelInfo {
                id: c.id,
                topic: c.topic,
                schema_id: c.schema_id,
                message_encoding: c.message_encoding,
                metadata: c.metadata,
                messages: 0,
            };
            match r.channels.get(&c.id) {
                Some(old) if old.topic != info.topic || old.schema_id != info.schema_id => {
                    return Err(format!("channel {} redefined differently", c.id).into());
                }
                Some(_) => {}
                None => {
                    r.channels.insert(c.id, info);
                }
            }
        }
        Record::Message { header, data } => {
            let schemas = &r.schemas;
            let ch = r.channels.get_mut(&header.channel_id).ok_or_else(|| {
                format!(
                    "message on channel {}, which was not defined before it",
                    header.channel_id
                )
            })?;
            let ty = schemas
                .get(&ch.schema_id)
                .and_then(|s| MessageType::from_schema_name(&s.name));
            ch.messages += 1;
            on_message(ch, ty, &header, &data).map_err(Fail::Caller)?;
            r.messages += 1;
            r.start_ns = Some(
                r.start_ns
                    .map_or(header.log_time, |t| t.min(header.log_time)),
            );
            r.end_ns = Some(r.end_ns.map_or(header.log_time, |t| t.max(header.log_time)));
        }
        Record::Metadata(m) => r.metadata.push((m.name, m.metadata)),
        _ => {}
    }
    Ok(())
}

/// Reads the summary behind the footer, checking its CRC.
fn read_summary(buf: &[u8]) -> SummaryState {
    // Footer record: opcode 1 + length 8 + summary_start 8 + summary_offset_start 8 + crc 4.
    const FOOTER: usize = 29;
    if buf.len() < MAGIC.len() * 2 + FOOTER || &buf[buf.len() - 8..] != MAGIC {
        return SummaryState::Missing(
            "the file does not end with a footer and the MCAP magic: it was not closed (recorder killed?) or was cut short".into(),
        );
    }
    let f = buf.len() - 8 - FOOTER;
    if buf[f] != 0x02 || le_u64(&buf[f + 1..]) != 20 {
        return SummaryState::Corrupt(format!("the footer record at byte {f} is damaged"));
    }
    let summary_start = le_u64(&buf[f + 9..]);
    let crc = le_u32(&buf[f + 25..]);
    if summary_start == 0 {
        return SummaryState::Missing("the footer says the file has no summary section".into());
    }
    if summary_start as usize > f {
        return SummaryState::Corrupt(format!(
            "the footer puts the summary at byte {summary_start}, past the footer at byte {f}"
        ));
    }
    if crc != 0 {
        let got = crc32fast::hash(&buf[summary_start as usize..f + 25]);
        if got != crc {
            return SummaryState::Corrupt(format!(
                "summary section CRC is {got:08x}, the footer says {crc:08x}: bytes were changed"
            ));
        }
    }
    match mcap::Summary::read(buf) {
        Ok(Some(s)) => SummaryState::Present(Box::new(s)),
        Ok(None) => SummaryState::Missing("no summary section".into()),
        Err(e) => SummaryState::Corrupt(format!("summary section does not parse: {e}")),
    }
}

impl Recording {
    /// Reads `path` and scans it, keeping whatever is damaged as findings ([`Recording::check`]
    /// turns them into an error).
    ///
    /// # Errors
    /// A file that cannot be read or is not MCAP at all.
    pub fn open_lenient(path: &Path) -> Result<Self> {
        let data = std::fs::read(path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let what = format!("recording {}", path.display());
        if data.len() < MAGIC.len() || &data[..MAGIC.len()] != MAGIC {
            return Err(Error::format(
                &what,
                if data.len() < MAGIC.len() {
                    format!(
                        "{} bytes, shorter than the 8-byte MCAP magic: not an MCAP file (truncated?); nothing could be read",
                        data.len()
                    )
                } else {
                    format!(
                        "does not start with the MCAP magic (first bytes {:02x?}): not an MCAP file; nothing could be read",
                        &data[..8]
                    )
                },
            ));
        }
        let scan = scan(&data, &mut |_, _, _, _| Ok(()))?;
        if !scan.header {
            let why = scan
                .error
                .as_ref()
                .map_or("no header record".to_string(), |e| e.reason.clone());
            return Err(Error::format(
                &what,
                format!("the MCAP header record cannot be read: {why}; nothing could be read"),
            ));
        }
        let summary = read_summary(&data);
        Ok(Recording {
            path: path.to_path_buf(),
            data,
            scan,
            summary,
            data_crc_error: None,
        })
    }

    /// Reads `path` and checks it whole: every record, chunk CRC, data and summary CRC, and
    /// every schema against this build's messages.
    ///
    /// # Errors
    /// [`Error::Format`] that says what is wrong and what could be read.
    pub fn open(path: &Path) -> Result<Self> {
        let r = Self::open_lenient(path)?;
        r.check()?;
        Ok(r)
    }

    /// The problems of a leniently opened file as one error, or `Ok` for a sound file.
    ///
    /// # Errors
    /// [`Error::Format`] that says what is wrong and what could be read.
    pub fn check(&self) -> Result<()> {
        let what = format!("recording {}", self.path.display());
        let readable = self.scan.readable();
        if let Some(e) = &self.scan.error {
            return Err(Error::format(
                &what,
                format!(
                    "damaged at byte {}: {}; {readable}; `swrc recover` copies them into a complete file",
                    e.offset, e.reason
                ),
            ));
        }
        match &self.summary {
            SummaryState::Present(s) => {
                if let Some(st) = &s.stats
                    && st.message_count != self.scan.messages
                {
                    return Err(Error::format(
                        &what,
                        format!(
                            "the summary's statistics count {} messages, the data section holds {}; {readable}",
                            st.message_count, self.scan.messages
                        ),
                    ));
                }
                if !s.chunk_indexes.is_empty() && s.chunk_indexes.len() as u64 != self.scan.chunks {
                    return Err(Error::format(
                        &what,
                        format!(
                            "the summary indexes {} chunks, the data section holds {}; {readable}",
                            s.chunk_indexes.len(),
                            self.scan.chunks
                        ),
                    ));
                }
            }
            SummaryState::Missing(why) => {
                return Err(Error::format(
                    &what,
                    format!("no summary: {why}; {readable}; `swrc recover` writes a complete file"),
                ));
            }
            SummaryState::Corrupt(why) => {
                return Err(Error::format(&what, format!("{why}; {readable}")));
            }
        }
        if !self.scan.data_end {
            return Err(Error::format(
                &what,
                format!("the data section has no end record; {readable}"),
            ));
        }
        if self.scan.profile != "ros2" {
            return Err(Error::format(
                &what,
                format!(
                    "profile '{}', expected ros2 (a ROS 2 recording); {readable}",
                    self.scan.profile
                ),
            ));
        }
        for c in self.scan.channels.values() {
            self.channel_problem(c).map_err(|detail| {
                Error::format(
                    &what,
                    format!(
                        "topic {}: {detail}; {readable}, {} of them on {} cannot be decoded by this build",
                        c.topic, c.messages, c.topic
                    ),
                )
            })?;
        }
        Ok(())
    }

    /// The message type of a channel, checking its schema and encoding.
    ///
    /// # Errors
    /// [`Error::Format`] naming the topic and what does not match.
    pub fn channel_type(&self, c: &ChannelInfo) -> Result<MessageType> {
        self.channel_problem(c).map_err(|detail| {
            Error::format(
                &format!("recording {} topic {}", self.path.display(), c.topic),
                detail,
            )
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
            Error::Format { detail, .. } => format!("schema {detail}"),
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
        let r = scan(&self.data, &mut cb)?;
        match &r.error {
            Some(e) => Err(Error::format(
                &format!("recording {}", self.path.display()),
                format!(
                    "damaged at byte {}: {}; {}",
                    e.offset,
                    e.reason,
                    r.readable()
                ),
            )),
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
        let stats = match &self.summary {
            SummaryState::Present(s) => s.stats.clone(),
            _ => None,
        };
        RecordingInfo {
            path: self.path.display().to_string(),
            bytes: self.data.len() as u64,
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
            statistics_messages: stats.as_ref().map(|s| s.message_count),
            metadata: self.scan.metadata.iter().map(|(n, _)| n.clone()).collect(),
            topics,
            problem: self.check().err().map(|e| e.to_string()),
        }
    }
}

/// One topic of `swrc info`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TopicInfo {
    pub topic: String,
    pub message_type: String,
    pub messages: u64,
    pub schema_ok: bool,
}

/// What `swrc info` reports.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecordingInfo {
    pub path: String,
    pub bytes: u64,
    pub profile: String,
    pub library: String,
    pub messages: u64,
    pub chunks: u64,
    pub compression: BTreeMap<String, u64>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub duration_s: f64,
    pub summary: String,
    pub statistics_messages: Option<u64>,
    pub metadata: Vec<String>,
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

/// What `swrc recover` restored, and what it could not.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecoverReport {
    /// Messages copied.
    pub messages: u64,
    /// Complete chunks they came from.
    pub chunks: u64,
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
        path: input.display().to_string(),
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
        let d: Vec<String> = rec
            .scan
            .damaged
            .iter()
            .map(DamagedRange::describe)
            .collect();
        return Err(Error::format(
            &format!("recording {}", input.display()),
            format!(
                "nothing could be recovered (no complete chunk holds a message); damaged: {}",
                d.join("; ")
            ),
        ));
    }
    let werr = |e: mcap::McapError| {
        let io = match &e {
            mcap::McapError::Io(io) => Some(io),
            _ => None,
        };
        crate::recording::writer::write_failure(output, &e, io)
    };
    let file = crate::recording::writer::open_exclusive(output, overwrite)?;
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
    let scan2 = scan(&rec.data, &mut cb)?;
    w.finish().map_err(werr)?;
    let mut sink = w.into_inner();
    std::io::Write::flush(&mut sink)
        .map_err(|e| crate::recording::writer::write_failure(output, &e, Some(&e)))?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readable_says_what_could_be_read() {
        let mut r = ScanReport {
            messages: 1,
            chunks: 1,
            good_bytes: 100,
            ..Default::default()
        };
        assert_eq!(
            r.readable(),
            "1 message on 0 topics in 1 complete chunk could be read (up to byte 100)"
        );
        r.messages = 0;
        r.chunks = 2;
        assert!(
            r.readable()
                .starts_with("0 messages on 0 topics in 2 complete chunks")
        );
    }

    #[test]
    fn chunk_sizes_are_bounded_before_reading() {
        let header =
            |compression: &str, compressed: u64, uncompressed: u64| mcap::records::ChunkHeader {
                message_start_time: 0,
                message_end_time: 0,
                uncompressed_size: uncompressed,
                uncompressed_crc: 0,
                compression: compression.into(),
                compressed_size: compressed,
            };
        for (c, compressed, uncompressed) in [
            ("zstd", 100, 1 << 40),
            ("zstd", 1 << 20, u64::MAX),
            ("lz4", 100, 100 * 256 + (1 << 16) + 1),
            ("", 100, 101),
        ] {
            let e = chunk_records(&[], &header(c, compressed, uncompressed), 0).unwrap_err();
            assert!(e.contains("chunk header says"), "{c}: {e}");
        }
    }

    #[test]
    fn scan_needs_the_header_first() {
        let mut buf = MAGIC.to_vec();
        // A DataEnd record (opcode 0x0f, 4 bytes) where the header should be.
        buf.extend([0x0f, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
        let r = scan(&buf, &mut |_, _, _, _| Ok(())).unwrap();
        let e = r.error.expect("an error");
        assert_eq!(e.offset, 8);
        assert!(e.reason.contains("not the header"), "{}", e.reason);
        assert_eq!(r.good_bytes, 8);
    }
}
