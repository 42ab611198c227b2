//! The summary section behind the footer: found from the file's last bytes, its CRC
//! checked a block at a time, and parsed by the mcap crate's summary reader, which asks
//! for the bytes it needs (the summary, not the data section).

use super::report::{MAGIC, SummaryState};
use super::scan::{le_u32, le_u64};
use super::source::Bytes;
use crate::Result;

/// Reads the summary behind the footer, checking its CRC.
///
/// # Errors
/// A failed read.
pub(super) fn read_summary<B: Bytes + ?Sized>(src: &B) -> Result<SummaryState> {
    // Footer record: opcode 1 + length 8 + summary_start 8 + summary_offset_start 8 + crc 4.
    const FOOTER: u64 = 29;
    let size = src.size();
    let missing = || {
        SummaryState::Missing(
            "the file does not end with a footer and the MCAP magic: it was not closed (recorder killed?) or was cut short".into(),
        )
    };
    if size < MAGIC.len() as u64 * 2 + FOOTER {
        return Ok(missing());
    }
    let f = size - 8 - FOOTER;
    let tail = src.read_vec(f, FOOTER + 8)?;
    if &tail[FOOTER as usize..] != MAGIC {
        return Ok(missing());
    }
    if tail[0] != 0x02 || le_u64(&tail[1..]) != 20 {
        return Ok(SummaryState::Corrupt(format!(
            "the footer record at byte {f} is damaged"
        )));
    }
    let summary_start = le_u64(&tail[9..]);
    let crc = le_u32(&tail[25..]);
    if summary_start == 0 {
        return Ok(SummaryState::Missing(
            "the footer says the file has no summary section".into(),
        ));
    }
    if summary_start > f {
        return Ok(SummaryState::Corrupt(format!(
            "the footer puts the summary at byte {summary_start}, past the footer at byte {f}"
        )));
    }
    if crc != 0 {
        let mut h = crc32fast::Hasher::new();
        src.hash_range(&mut h, summary_start, f + 25)?;
        let got = h.finalize();
        if got != crc {
            return Ok(SummaryState::Corrupt(format!(
                "summary section CRC is {got:08x}, the footer says {crc:08x}: bytes were changed"
            )));
        }
    }
    let mut failed_read = None;
    let parsed = summary(src, &mut failed_read);
    if let Some(e) = failed_read {
        return Err(e);
    }
    Ok(match parsed {
        Ok(Some(s)) => SummaryState::Present(Box::new(s)),
        Ok(None) => SummaryState::Missing("no summary section".into()),
        Err(e) => SummaryState::Corrupt(format!("summary section does not parse: {e}")),
    })
}

/// The summary as `mcap::Summary::read` makes it from the whole file, with the reads it
/// asks for served from `src` (a failed one is put in `failed_read`).
fn summary<B: Bytes + ?Sized>(
    src: &B,
    failed_read: &mut Option<crate::Error>,
) -> mcap::McapResult<Option<mcap::Summary>> {
    use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::SeekFrom;
    let size = src.size();
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    let mut at = 0u64;
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(n) => {
                // As a cursor over the whole file: short at the end.
                let n = (n as u64).min(size.saturating_sub(at)) as usize;
                if let Err(e) = src.read_into(at, reader.insert(n)) {
                    *failed_read = Some(e);
                    return Ok(None);
                }
                reader.notify_read(n);
                at += n as u64;
            }
            SummaryReadEvent::SeekRequest(to) => {
                let target = match to {
                    SeekFrom::Start(p) => Some(p),
                    SeekFrom::End(d) => size.checked_add_signed(d),
                    SeekFrom::Current(d) => at.checked_add_signed(d),
                };
                at = target.ok_or_else(|| {
                    mcap::McapError::Io(std::io::Error::new(
                        std::io::ErrorKind::InvalidInput,
                        "invalid seek to a negative or overflowing position",
                    ))
                })?;
                reader.notify_seeked(at);
            }
        }
    }
    Ok(reader.finish())
}
