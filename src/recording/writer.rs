//! The MCAP writer behind the recorder: one schema per message type, one channel per
//! topic with rosbag2's `offered_qos_profiles` metadata, zstd chunks, and `flush` that
//! closes the open chunk so a process killed afterwards leaves every message up to it
//! readable.

use crate::error::RecordingError;
use crate::recording::types::MessageType;
use crate::{Error, Result};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Largest `chunk_size` the writer takes (32 MiB; the default is 1 MiB).
pub const MAX_CHUNK_SIZE: u64 = 32 << 20;

/// Largest message payload the writer takes (32 MiB): one message may overfill a chunk,
/// so it counts towards the largest chunk a reader has to expect.
pub const MAX_MESSAGE_BYTES: u64 = 32 << 20;

/// Most uncompressed bytes a reader accepts in one chunk: the largest chunk the writer
/// closes (`MAX_CHUNK_SIZE`, then the message that overfills it, and the schema and
/// channel records it may hold). A chunk declaring more is refused before anything is
/// allocated or decompressed.
pub const MAX_CHUNK_BYTES: u64 = MAX_CHUNK_SIZE + MAX_MESSAGE_BYTES + (1 << 20);

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCompression {
    /// Zstandard.
    Zstd,
    /// LZ4 frames.
    Lz4,
    /// Chunks stored uncompressed.
    None,
}

impl ChunkCompression {
    /// Parses `zstd`, `lz4` or `none`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `compression`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "zstd" => Ok(Self::Zstd),
            "lz4" => Ok(Self::Lz4),
            "none" => Ok(Self::None),
            _ => Err(Error::invalid("compression", s, "zstd, lz4 or none")),
        }
    }

    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::Lz4 => Some(mcap::Compression::Lz4),
            Self::None => None,
        }
    }
}

/// How a recording is written.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// How chunks are compressed.
    pub compression: ChunkCompression,
    /// Uncompressed bytes after which a chunk is closed.
    pub chunk_size: u64,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            compression: ChunkCompression::Zstd,
            chunk_size: 1 << 20,
        }
    }
}

impl RecordOptions {
    /// Checks the values.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a chunk size outside 1 KiB ..= [`MAX_CHUNK_SIZE`]
    /// (the readers' cap on a chunk, [`MAX_CHUNK_BYTES`], is derived from it).
    pub fn validate(&self) -> Result<()> {
        if !(1024..=MAX_CHUNK_SIZE).contains(&self.chunk_size) {
            return Err(Error::invalid(
                "chunk_size",
                self.chunk_size,
                &format!(
                    "1024 ..= {MAX_CHUNK_SIZE} bytes (readers refuse chunks over {MAX_CHUNK_BYTES} uncompressed bytes)"
                ),
            ));
        }
        Ok(())
    }
}

/// The QoS a channel's publishers offered, as rosbag2 writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OfferedQos {
    /// History depth (keep-last).
    pub depth: usize,
    /// Reliable (true) or best effort.
    pub reliable: bool,
    /// Transient-local (true) or volatile durability.
    pub transient_local: bool,
}

impl OfferedQos {
    /// The data topics' profile (reliable, volatile, deep keep-last).
    pub fn stream() -> Self {
        OfferedQos {
            depth: crate::wire::STREAM_DEPTH,
            reliable: true,
            transient_local: false,
        }
    }

    /// The status topics' profile (ROS 2's default: reliable, volatile, keep-last 10).
    pub fn status() -> Self {
        OfferedQos {
            depth: 10,
            reliable: true,
            transient_local: false,
        }
    }

    /// The profile of a topic of type `t` published by swrc nodes.
    pub fn for_type(t: MessageType) -> Self {
        if t.is_data() {
            Self::stream()
        } else {
            Self::status()
        }
    }

    /// `offered_qos_profiles` in rosbag2's integer form (read as metadata version 8 when
    /// the file has no rosbag2 metadata record): history KEEP_LAST = 1, reliability
    /// RELIABLE = 1 / BEST_EFFORT = 2, durability TRANSIENT_LOCAL = 1 / VOLATILE = 2,
    /// liveliness AUTOMATIC = 1, infinite durations.
    pub fn yaml(&self) -> String {
        let inf = "{sec: 9223372036, nsec: 854775807}";
        format!(
            "- history: 1\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline: {inf}\n  lifespan: {inf}\n  liveliness: 1\n  liveliness_lease_duration: {inf}\n  avoid_ros_namespace_conventions: false\n",
            self.depth,
            if self.reliable { 1 } else { 2 },
            if self.transient_local { 1 } else { 2 },
        )
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct WriteSummary {
    /// Messages written.
    pub messages: u64,
    /// Message payload bytes (uncompressed).
    pub payload_bytes: u64,
    /// Bytes in the file.
    pub file_bytes: u64,
    /// Chunks written.
    pub chunks: u64,
}

/// An MCAP file being written.
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<MessageType, u16>,
    channels: BTreeMap<String, (u16, MessageType)>,
    counts: BTreeMap<u16, u64>,
    sequence: u32,
    payload_bytes: u64,
    chunk_size: u64,
    /// Uncompressed bytes of the open chunk (0: none open), counted as the mcap writer
    /// counts them to decide when a chunk is full, so `chunks` is the number it closed.
    in_chunk: u64,
    chunks: u64,
}

/// Bytes of a serialised string or byte array with its 4-byte length prefix.
fn prefixed(len: usize) -> u64 {
    4 + len as u64
}

/// A write failure on `path`; a full disk (ENOSPC, EDQUOT) is called one, with the bytes
/// the file holds.
pub fn write_failure(path: &Path, e: &dyn std::fmt::Display, io: Option<&std::io::Error>) -> Error {
    let full = matches!(
        io.and_then(std::io::Error::raw_os_error),
        Some(libc::ENOSPC | libc::EDQUOT)
    );
    let (path, detail) = (path.to_path_buf(), e.to_string());
    if full {
        let written = std::fs::metadata(&path).map_or(0, |m| m.len());
        return RecordingError::DiskFull {
            path,
            written,
            detail,
        }
        .into();
    }
    RecordingError::WriteFailed { path, detail }.into()
}

/// [`write_failure`] of an mcap write failure.
pub(crate) fn write_err(path: &Path, e: mcap::McapError) -> Error {
    let io = match &e {
        mcap::McapError::Io(io) => Some(io),
        _ => None,
    };
    write_failure(path, &e, io)
}

fn io_err(path: &Path, e: std::io::Error) -> Error {
    write_failure(path, &e, Some(&e))
}

/// Whether an existing output file may be replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overwrite {
    /// Refuse a file that exists (the default everywhere).
    No,
    /// Replace it (`--overwrite`, recorder parameter `overwrite`), once this process holds
    /// its lock.
    Yes,
}

/// Opens `path` for writing a recording and takes an exclusive lock on it
/// (`flock(LOCK_EX | LOCK_NB)`, held until the file is closed), so no two writers ever
/// share a file. Without `Overwrite::Yes` the file is created exclusively (`O_EXCL`): an
/// existing file is refused, never truncated. With it, the file is truncated only after
/// the lock is held, so a file another writer still holds is left alone.
///
/// # Errors
/// An existing file (without overwrite), a file locked by another writer, or an I/O error.
pub fn open_exclusive(path: &Path, overwrite: Overwrite) -> Result<File> {
    use std::os::fd::AsRawFd;
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut o = std::fs::OpenOptions::new();
    o.write(true);
    match overwrite {
        Overwrite::No => o.create_new(true),
        Overwrite::Yes => o.create(true).truncate(false),
    };
    let file = o.open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            Error::invalid(
                "output",
                path.display(),
                "a file that does not exist yet: an existing recording is never replaced unless asked (--overwrite, recorder parameter overwrite:=true)",
            )
        } else {
            io(e)
        }
    })?;
    // A thread of this process that forks holds a copy of every descriptor, locks
    // included, until its child execs, so a lock that was just released can look taken for
    // a moment: only one still held after ~200 ms belongs to another writer.
    let mut attempts = 0;
    let rc = loop {
        // SAFETY: flock on a descriptor this function owns; it only sets a lock.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        let busy =
            rc != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EWOULDBLOCK);
        if !busy || attempts == 20 {
            break rc;
        }
        attempts += 1;
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        return Err(if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
            RecordingError::Locked {
                path: path.to_path_buf(),
            }
            .into()
        } else {
            io(e)
        });
    }
    if overwrite == Overwrite::Yes && file.metadata().is_ok_and(|m| m.is_file()) {
        file.set_len(0).map_err(|e| io_err(path, e))?;
    }
    Ok(file)
}

impl McapRecorder {
    /// Creates `path` (which must not exist yet), locks it for the writer's lifetime and
    /// writes the MCAP header, profile `ros2`.
    ///
    /// # Errors
    /// Invalid options, an existing or locked file, or a file that cannot be created.
    pub fn create(path: &Path, opts: &RecordOptions) -> Result<Self> {
        Self::create_with(path, opts, Overwrite::No)
    }

    /// [`McapRecorder::create`], replacing an existing file with `Overwrite::Yes` (never
    /// one that another writer holds locked).
    ///
    /// # Errors
    /// As [`McapRecorder::create`].
    pub fn create_with(path: &Path, opts: &RecordOptions, overwrite: Overwrite) -> Result<Self> {
        opts.validate()?;
        let file = open_exclusive(path, overwrite)?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("swrc/{}", env!("CARGO_PKG_VERSION")))
            .compression(opts.compression.to_mcap())
            // zstd's fastest level, compressed on the calling thread: the recorder already
            // writes on a thread of its own, and extra compression threads only compete
            // with the graph for cores.
            .compression_level(1)
            .compression_threads(0)
            .chunk_size(Some(opts.chunk_size))
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| write_err(path, e))?;
        Ok(McapRecorder {
            path: path.to_path_buf(),
            writer,
            schemas: HashMap::new(),
            channels: BTreeMap::new(),
            counts: BTreeMap::new(),
            sequence: 0,
            payload_bytes: 0,
            chunk_size: opts.chunk_size,
            in_chunk: 0,
            chunks: 0,
        })
    }

    /// The channel of `topic` (created with its schema on first use).
    ///
    /// # Errors
    /// The topic already recorded with another type, or a write failure.
    pub fn channel(&mut self, topic: &str, ty: MessageType, qos: OfferedQos) -> Result<u16> {
        if let Some(&(id, t)) = self.channels.get(topic) {
            if t != ty {
                return Err(Error::format(
                    "recording channel",
                    format!(
                        "topic {topic} is recorded as {}, not {}",
                        t.schema_name(),
                        ty.schema_name()
                    ),
                ));
            }
            return Ok(id);
        }
        let schema = match self.schemas.get(&ty) {
            Some(&s) => s,
            None => {
                let (name, text) = (ty.schema_name(), ty.schema_text());
                let s = self
                    .writer
                    .add_schema(&name, "ros2msg", text.as_bytes())
                    .map_err(|e| write_err(&self.path, e))?;
                // Schema record (in the open chunk): opcode + length, id, name, encoding, data.
                self.in_chunk += 9 + 2 + prefixed(name.len()) + prefixed(7) + prefixed(text.len());
                self.schemas.insert(ty, s);
                s
            }
        };
        let md = BTreeMap::from([("offered_qos_profiles".to_string(), qos.yaml())]);
        let id = self
            .writer
            .add_channel(schema, topic, "cdr", &md)
            .map_err(|e| write_err(&self.path, e))?;
        // Channel record: opcode + length, id, schema id, topic, encoding, metadata map.
        self.in_chunk += 9
            + 2
            + 2
            + prefixed(topic.len())
            + prefixed(3)
            + 4
            + md.iter()
                .map(|(k, v)| prefixed(k.len()) + prefixed(v.len()))
                .sum::<u64>();
        self.channels.insert(topic.to_string(), (id, ty));
        self.counts.insert(id, 0);
        Ok(id)
    }

    /// Writes one message: `data` is the CDR payload with its encapsulation header.
    ///
    /// # Errors
    /// A write failure (disk full, ...).
    pub fn write(
        &mut self,
        channel: u16,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<()> {
        if data.len() as u64 > MAX_MESSAGE_BYTES {
            return Err(Error::invalid(
                "message size",
                format!("{} bytes (channel {channel})", data.len()),
                &format!(
                    "at most {MAX_MESSAGE_BYTES} bytes, so that every chunk stays below the readers' cap of {MAX_CHUNK_BYTES} bytes"
                ),
            ));
        }
        self.sequence = self.sequence.wrapping_add(1);
        // The mcap writer closes the open chunk before a message once the chunk holds more
        // than chunk_size uncompressed bytes.
        if self.in_chunk > self.chunk_size {
            self.chunks += 1;
            self.in_chunk = 0;
        }
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: self.sequence,
                    log_time,
                    publish_time,
                },
                data,
            )
            .map_err(|e| write_err(&self.path, e))?;
        self.payload_bytes += data.len() as u64;
        *self.counts.entry(channel).or_insert(0) += 1;
        // A message record: opcode 1 + length 8 + channel 2 + sequence 4 + times 16.
        self.in_chunk += data.len() as u64 + 31;
        Ok(())
    }

    /// Writes a metadata record (e.g. the run configuration, [`super::RUN_METADATA`]).
    ///
    /// # Errors
    /// A write failure.
    pub fn write_metadata(&mut self, name: &str, values: BTreeMap<String, String>) -> Result<()> {
        // A metadata record goes between chunks: the open one is closed first.
        self.close_chunk();
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: values,
            })
            .map_err(|e| write_err(&self.path, e))
    }

    /// Closes the open chunk and pushes everything to the OS, so a crash after this point
    /// loses nothing written before it.
    ///
    /// # Errors
    /// A write failure.
    pub fn flush(&mut self) -> Result<()> {
        self.close_chunk();
        self.writer.flush().map_err(|e| write_err(&self.path, e))
    }

    fn close_chunk(&mut self) {
        if self.in_chunk > 0 {
            self.chunks += 1;
            self.in_chunk = 0;
        }
    }

    /// Messages written per topic.
    pub fn counts(&self) -> Vec<(String, u64)> {
        self.channels
            .iter()
            .map(|(t, (id, _))| (t.clone(), self.counts.get(id).copied().unwrap_or(0)))
            .collect()
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.counts.values().sum()
    }

    /// Bytes of the file on disk (what the last chunk boundary or flush pushed out).
    pub fn file_bytes(&self) -> u64 {
        std::fs::metadata(&self.path).map_or(0, |m| m.len())
    }

    /// Chunks closed so far (the open one not counted).
    pub fn chunks(&self) -> u64 {
        self.chunks
    }

    /// Writes the summary (schemas, channels, statistics, chunk and message indexes) and
    /// the footer, and closes the file.
    ///
    /// # Errors
    /// A write failure.
    pub fn finish(mut self) -> Result<WriteSummary> {
        let summary = self.writer.finish().map_err(|e| write_err(&self.path, e))?;
        let messages = self.messages();
        let mut sink = self.writer.into_inner();
        sink.flush().map_err(|e| io_err(&self.path, e))?;
        sink.get_ref()
            .sync_data()
            .map_err(|e| io_err(&self.path, e))?;
        drop(sink);
        Ok(WriteSummary {
            messages,
            payload_bytes: self.payload_bytes,
            file_bytes: std::fs::metadata(&self.path).map_or(0, |m| m.len()),
            chunks: summary.chunk_indexes.len() as u64,
        })
    }
}
