//! The record-by-record scan of a recording's data section, a chunk at a time: each
//! record is read from the file at its offset, each chunk decompressed and CRC-checked on
//! its own, so memory stays bounded by the largest chunk whatever the size of the file.
//! Damage is reported with its byte offsets, and the scan resynchronises after it.

use super::report::{ChannelInfo, DamagedRange, MAGIC, ScanError, ScanReport, SchemaInfo};
use super::source::{BLOCK, Bytes, RECORD_CAP};
use crate::recording::types::MessageType;
use crate::recording::writer::{MAX_CHUNK_BYTES, MAX_CHUNK_SIZE, MAX_MESSAGE_BYTES};
use crate::{Error, Result};
use mcap::records::{MessageHeader, Record};

pub(super) fn le_u64(b: &[u8]) -> u64 {
    u64::from_le_bytes(b[..8].try_into().unwrap_or([0; 8]))
}

pub(super) fn le_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes(b[..4].try_into().unwrap_or([0; 4]))
}

/// Callback for each message of a complete chunk (or an unchunked message).
pub(super) type OnMessage<'f> =
    dyn FnMut(&ChannelInfo, Option<MessageType>, &MessageHeader, &[u8]) -> Result<()> + 'f;

/// Why a record could not be taken in: the file is damaged there, or the caller's
/// callback stopped the scan or the file could not be read (that error is handed back as
/// it is, not as damage).
enum Fail {
    Damage(String),
    Caller(Error),
}

impl From<String> for Fail {
    fn from(reason: String) -> Self {
        Fail::Damage(reason)
    }
}

impl From<Error> for Fail {
    fn from(e: Error) -> Self {
        Fail::Caller(e)
    }
}

/// The CRC of the bytes `0..through`, taken in as the scan reads records in file order
/// (records read out of order are left to [`Bytes::hash_range`] at the end).
#[derive(Default)]
struct DataCrc {
    hasher: crc32fast::Hasher,
    through: u64,
}

impl DataCrc {
    fn take(&mut self, at: u64, bytes: &[u8]) {
        if at == self.through {
            self.hasher.update(bytes);
            self.through += bytes.len() as u64;
        }
    }

    /// The CRC of `0..end`, reading what was not taken in.
    fn of<B: Bytes + ?Sized>(mut self, src: &B, end: u64) -> Result<u32> {
        if self.through > end {
            self = DataCrc::default();
        }
        src.hash_range(&mut self.hasher, self.through, end)?;
        Ok(self.hasher.finalize())
    }
}

/// Scans the data section of `src` (which starts with the magic) record by record.
/// Messages of a chunk reach `on_message` only once the whole chunk has been read and its
/// CRC checked, so what a damaged file yields is exactly its complete chunks. After a
/// record that cannot be read the scan resynchronises on the next chunk that checks out
/// (see [`next_valid_chunk`]), so damage loses only the records it hits.
///
/// # Errors
/// What `on_message` returns, or a failed read; damage is reported in the [`ScanReport`].
pub(super) fn scan<B: Bytes + ?Sized>(
    src: &B,
    on_message: &mut OnMessage<'_>,
) -> Result<ScanReport> {
    let size = src.size();
    let mut r = ScanReport {
        good_bytes: MAGIC.len() as u64,
        ..Default::default()
    };
    let mut pos = MAGIC.len() as u64;
    let mut data_crc_end = None;
    let mut crc = DataCrc::default();
    crc.take(0, &src.read_vec(0, pos)?);
    while pos < size {
        match read_record(src, pos, &mut r, on_message, &mut data_crc_end, &mut crc) {
            Ok((next, stop)) => {
                r.good_bytes = next;
                if stop {
                    break;
                }
                pos = next;
            }
            Err(Fail::Caller(e)) => return Err(e),
            Err(Fail::Damage(reason)) => {
                // Without the header the file is not taken for MCAP at all: no resync.
                let resume = if r.header {
                    next_valid_chunk(src, pos + 1)?
                } else {
                    None
                };
                let end = resume.unwrap_or(size);
                r.damaged.push(DamagedRange {
                    start: pos,
                    end,
                    reason: reason.clone(),
                    messages: messages_in(src, pos, end)?,
                });
                r.error.get_or_insert(ScanError {
                    offset: pos,
                    reason,
                });
                match resume {
                    Some(q) => pos = q,
                    None => break,
                }
            }
        }
    }
    if let Some((end, want)) = data_crc_end
        && want != 0
    {
        let got = crc.of(src, end)?;
        if got != want {
            r.error.get_or_insert(ScanError {
                offset: end,
                reason: format!(
                    "data section CRC is {got:08x}, the DataEnd record says {want:08x}: bytes were changed"
                ),
            });
        }
    }
    Ok(r)
}

/// How much of a record was read.
enum Read {
    /// The whole record, opcode and length first.
    Whole(Vec<u8>),
    /// A chunk longer than [`RECORD_CAP`]: its header and compressed data, as a record
    /// whose length field says so (the bytes after the compressed data are not used).
    Cut(Vec<u8>),
    /// A record longer than [`RECORD_CAP`] of a kind the scan does not take in
    /// (attachments, indexes): left unread.
    Skipped,
}

/// Reads the record of opcode `op` and body length `len` (which fits the file) at `pos`,
/// never more than [`RECORD_CAP`] bytes.
fn read_bytes<B: Bytes + ?Sized>(
    src: &B,
    pos: u64,
    op: u8,
    len: u64,
) -> std::result::Result<Read, Fail> {
    if len <= RECORD_CAP {
        return Ok(Read::Whole(src.read_vec(pos, 9 + len)?));
    }
    match op {
        0x06 => {
            // The chunk header is 40 bytes and its compression name.
            let head = src.read_vec(pos + 9, len.min(1 << 16))?;
            let damaged = || {
                Fail::Damage(
                    "record (opcode 0x06) does not parse: its chunk header is damaged".into(),
                )
            };
            if head.len() < 32 {
                return Err(damaged());
            }
            let name_len = le_u32(&head[28..]) as usize;
            let header_len = 40 + name_len;
            if head.len() < header_len {
                return Err(damaged());
            }
            let header = mcap::records::ChunkHeader {
                message_start_time: le_u64(&head[0..]),
                message_end_time: le_u64(&head[8..]),
                uncompressed_size: le_u64(&head[16..]),
                uncompressed_crc: le_u32(&head[24..]),
                compression: String::from_utf8(head[32..32 + name_len].to_vec())
                    .map_err(|_| damaged())?,
                compressed_size: le_u64(&head[32 + name_len..]),
            };
            let available = len - header_len as u64;
            if header.compressed_size > available {
                let e = mcap::McapError::BadChunkLength {
                    header: header.compressed_size,
                    available,
                };
                return Err(Fail::Damage(format!(
                    "record (opcode 0x06) does not parse: {e}"
                )));
            }
            check_chunk_header(&header, pos)?;
            let body = header_len as u64 + header.compressed_size;
            if body > RECORD_CAP {
                return Err(Fail::Damage(format!(
                    "chunk header says {} compressed bytes (the chunk at byte {pos}), more than a chunk of at most {MAX_CHUNK_BYTES} uncompressed bytes takes (at most {RECORD_CAP}): the chunk header is damaged",
                    header.compressed_size
                )));
            }
            let mut record = Vec::with_capacity(9 + body as usize);
            record.push(op);
            record.extend_from_slice(&body.to_le_bytes());
            record.extend_from_slice(&src.read_vec(pos + 9, body)?);
            Ok(Read::Cut(record))
        }
        0x01..=0x05 | 0x0c => Err(Fail::Damage(format!(
            "record (opcode 0x{op:02x}) of {len} bytes, more than the {RECORD_CAP} bytes any record outside a chunk takes: the length is damaged"
        ))),
        _ => Ok(Read::Skipped),
    }
}

/// Reads the record at `pos` into `r`: the offset after it, and whether the data section
/// ends there (DataEnd or Footer).
fn read_record<B: Bytes + ?Sized>(
    src: &B,
    pos: u64,
    r: &mut ScanReport,
    on_message: &mut OnMessage<'_>,
    data_crc_end: &mut Option<(u64, u32)>,
    crc: &mut DataCrc,
) -> std::result::Result<(u64, bool), Fail> {
    let size = src.size();
    if size - pos < 9 {
        return Err(Fail::Damage(format!(
            "file ends inside a record header ({} of 9 bytes)",
            size - pos
        )));
    }
    let head = src.read_vec(pos, 9)?;
    let op = head[0];
    let len = le_u64(&head[1..]);
    let body_start = pos + 9;
    if len > size - body_start {
        let left = size - body_start;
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
    let next = body_start + len;
    let first_not_header = || {
        Fail::Damage(format!(
            "the first record has opcode 0x{op:02x}, not the header (0x01)"
        ))
    };
    if pos == MAGIC.len() as u64 && op != 0x01 && len > RECORD_CAP {
        return Err(first_not_header());
    }
    let bytes = match read_bytes(src, pos, op, len)? {
        Read::Whole(b) => {
            // The DataEnd record is not under the data section CRC.
            if op != 0x0f {
                crc.take(pos, &b);
            }
            b
        }
        Read::Cut(b) => b,
        Read::Skipped => return Ok((next, false)),
    };
    let record = mcap::read::parse_record(op, &bytes[9..])
        .map_err(|e| format!("record (opcode 0x{op:02x}) does not parse: {e}"))?;
    if pos == MAGIC.len() as u64 && !matches!(record, Record::Header(_)) {
        return Err(first_not_header());
    }
    match record {
        Record::Header(h) => {
            if pos != MAGIC.len() as u64 {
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
            let inner = chunk_records(&bytes, &header, pos)?;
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
///
/// # Errors
/// A failed read.
fn next_valid_chunk<B: Bytes + ?Sized>(src: &B, from: u64) -> Result<Option<u64>> {
    let mut q = from;
    while q < src.size() {
        let block = src.read_vec(q, BLOCK)?;
        let mut i = 0;
        while let Some(k) = block[i..].iter().position(|&b| b == 0x06) {
            let at = q + (i + k) as u64;
            if chunk_checks_out(src, at)? {
                return Ok(Some(at));
            }
            i += k + 1;
        }
        q += block.len() as u64;
    }
    Ok(None)
}

fn chunk_checks_out<B: Bytes + ?Sized>(src: &B, q: u64) -> Result<bool> {
    if src.size() - q < 9 {
        return Ok(false);
    }
    let len = le_u64(&src.read_vec(q + 1, 8)?);
    if len > src.size() - q - 9 {
        return Ok(false);
    }
    let bytes = match read_bytes(src, q, 0x06, len) {
        Ok(Read::Whole(b) | Read::Cut(b)) => b,
        Ok(Read::Skipped) | Err(Fail::Damage(_)) => return Ok(false),
        Err(Fail::Caller(e)) => return Err(e),
    };
    Ok(match mcap::read::parse_record(0x06, &bytes[9..]) {
        Ok(Record::Chunk { header, .. }) => {
            header.uncompressed_crc != 0
                && matches!(header.compression.as_str(), "" | "zstd" | "lz4")
                && chunk_records(&bytes, &header, q).is_ok()
        }
        _ => false,
    })
}

/// Messages in the damaged range `start..end`, where the records' own lengths lead from
/// `start` exactly to `end` (so they can be trusted) and every chunk in it is followed by
/// its message index records, one entry per message. `None` where that is not so.
///
/// # Errors
/// A failed read.
fn messages_in<B: Bytes + ?Sized>(src: &B, start: u64, end: u64) -> Result<Option<u64>> {
    let mut p = start;
    let mut n = 0u64;
    // Whether the last chunk seen is still waiting for a message index record.
    let mut chunk_without_index = false;
    let mut in_chunk = false;
    while p < end {
        if end - p < 9 {
            return Ok(None);
        }
        let head = src.read_vec(p, 9)?;
        let op = head[0];
        let len = le_u64(&head[1..]);
        let Some(e) = p.checked_add(9).and_then(|b| b.checked_add(len)) else {
            return Ok(None);
        };
        if e > end {
            return Ok(None);
        }
        match op {
            0x06 => {
                if chunk_without_index {
                    return Ok(None);
                }
                chunk_without_index = true;
                in_chunk = true;
            }
            // Message indexes before the range's first chunk belong to a chunk already read.
            0x07 if in_chunk => {
                if len > RECORD_CAP {
                    return Ok(None);
                }
                let body = src.read_vec(p + 9, len)?;
                match mcap::read::parse_record(op, &body) {
                    Ok(Record::MessageIndex(mi)) => {
                        n += mi.records.len() as u64;
                        chunk_without_index = false;
                    }
                    _ => return Ok(None),
                }
            }
            0x05 => n += 1,
            0x01..=0x10 => {}
            _ => return Ok(None),
        }
        p = e;
    }
    Ok((!chunk_without_index).then_some(n))
}

/// Checks a chunk header's sizes before anything is read or allocated for its data: the
/// declared uncompressed size against [`MAX_CHUNK_BYTES`] and against what the compressed
/// bytes can hold. The most the chunk may decompress to.
fn check_chunk_header(
    header: &mcap::records::ChunkHeader,
    at: u64,
) -> std::result::Result<u64, String> {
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
    Ok(most)
}

/// The records of one chunk (`record`: the whole chunk record, opcode and length first;
/// `at`: its offset in the file). The sizes are checked first ([`check_chunk_header`]),
/// decompression never goes past the declared size, and the CRC is checked before any
/// record is parsed, so a damaged or hostile chunk is an error, never an allocation the
/// size of a length field.
fn chunk_records(
    record: &[u8],
    header: &mcap::records::ChunkHeader,
    at: u64,
) -> std::result::Result<Vec<Record<'static>>, String> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let most = check_chunk_header(header, at)?;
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

#[cfg(test)]
mod tests {
    use super::*;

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

    /// `size` bytes, zero but for the pieces placed at their offsets: never held whole.
    struct Sparse {
        pieces: Vec<(u64, Vec<u8>)>,
        size: u64,
    }

    impl Bytes for Sparse {
        fn size(&self) -> u64 {
            self.size
        }

        fn name(&self) -> String {
            "sparse".into()
        }

        fn read_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
            buf.fill(0);
            for (at, piece) in &self.pieces {
                for (i, &b) in piece.iter().enumerate() {
                    let k = at + i as u64;
                    if (offset..offset + buf.len() as u64).contains(&k) {
                        buf[(k - offset) as usize] = b;
                    }
                }
            }
            Ok(())
        }
    }

    #[test]
    fn records_over_the_cap_are_never_read_whole() {
        let big = RECORD_CAP + 1;
        let mut start = MAGIC.to_vec();
        // Header record: profile "ros2", library "x".
        start.extend([0x01, 13, 0, 0, 0, 0, 0, 0, 0]);
        start.extend([4, 0, 0, 0, b'r', b'o', b's', b'2', 1, 0, 0, 0, b'x']);
        // An attachment over the cap (skipped), then a message over it (a damaged length).
        let attachment = start.len() as u64;
        start.push(0x09);
        start.extend(big.to_le_bytes());
        let message = attachment + 9 + big;
        let mut head = vec![0x05];
        head.extend(big.to_le_bytes());
        let src = Sparse {
            pieces: vec![(0, start), (message, head)],
            size: message + 9 + big,
        };
        let r = scan(&src, &mut |_, _, _, _| Ok(())).unwrap();
        assert!(r.header);
        assert_eq!(r.damaged.len(), 1, "{:?}", r.damaged);
        let d = &r.damaged[0];
        assert_eq!((d.start, d.end), (message, src.size));
        assert!(
            d.reason.contains("any record outside a chunk"),
            "{}",
            d.reason
        );
        assert_eq!(d.messages, Some(1));
        assert_eq!(r.good_bytes, message);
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
