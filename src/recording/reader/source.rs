//! The bytes a scan reads: a file read piece by piece at given offsets (so a recording of
//! any size is read with memory bounded by its largest record), or bytes already in memory.

use crate::recording::writer::MAX_CHUNK_BYTES;
use crate::{Error, Result};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// The largest record read whole: a chunk of [`MAX_CHUNK_BYTES`] uncompressed bytes that
/// compression made a little larger (zstd and lz4 add under 1/128), with room to spare. A
/// chunk record longer than this is read up to its compressed data; any other record
/// longer than this is not taken in.
pub(super) const RECORD_CAP: u64 = MAX_CHUNK_BYTES + (MAX_CHUNK_BYTES >> 7) + (1 << 20);

/// Bytes read per piece where a range is read through (CRCs, searching for a chunk).
pub(super) const BLOCK: u64 = 1 << 20;

/// Random access to the bytes of a recording.
pub(crate) trait Bytes {
    /// The number of bytes.
    fn size(&self) -> u64;
    /// What the bytes are, for an error (the file's path).
    fn name(&self) -> String;
    /// Fills `buf` with the bytes from `offset` (which, with `buf`, lies inside `size`).
    ///
    /// # Errors
    /// A failed read.
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()>;

    /// [`Bytes::read_at`] with the error naming the file.
    ///
    /// # Errors
    /// A failed read.
    fn read_into(&self, offset: u64, buf: &mut [u8]) -> Result<()> {
        self.read_at(offset, buf).map_err(|e| Error::Io {
            path: self.name().into(),
            source: e,
        })
    }

    /// The `n` bytes from `offset`, `n` cut at the end.
    ///
    /// # Errors
    /// A failed read.
    fn read_vec(&self, offset: u64, n: u64) -> Result<Vec<u8>> {
        let n = n.min(self.size().saturating_sub(offset));
        let mut v = vec![0; usize::try_from(n).unwrap_or(usize::MAX)];
        self.read_into(offset, &mut v)?;
        Ok(v)
    }

    /// CRC-32 of the bytes `from..to`, read a block at a time onto `hasher`.
    ///
    /// # Errors
    /// A failed read.
    fn hash_range(&self, hasher: &mut crc32fast::Hasher, from: u64, to: u64) -> Result<()> {
        let mut at = from;
        while at < to {
            let piece = self.read_vec(at, (to - at).min(BLOCK))?;
            if piece.is_empty() {
                break;
            }
            hasher.update(&piece);
            at += piece.len() as u64;
        }
        Ok(())
    }
}

impl Bytes for Vec<u8> {
    fn size(&self) -> u64 {
        self.len() as u64
    }

    fn name(&self) -> String {
        "(bytes in memory)".into()
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        let start = usize::try_from(offset).unwrap_or(usize::MAX);
        let src = self
            .get(start..start.saturating_add(buf.len()))
            .ok_or(std::io::ErrorKind::UnexpectedEof)?;
        buf.copy_from_slice(src);
        Ok(())
    }
}

/// A recording file, read at offsets. Its length is taken when it is opened: bytes
/// appended later (a recorder still writing) are not read, so every scan of one opened
/// file sees the same bytes.
pub(crate) struct FileBytes {
    file: File,
    len: u64,
    path: PathBuf,
}

impl FileBytes {
    /// Opens `path` for reading.
    ///
    /// # Errors
    /// A file that cannot be opened.
    pub(crate) fn open(path: &Path) -> Result<Self> {
        let io = |e| Error::Io {
            path: path.to_path_buf(),
            source: e,
        };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        Ok(FileBytes {
            file,
            len,
            path: path.to_path_buf(),
        })
    }
}

impl Bytes for FileBytes {
    fn size(&self) -> u64 {
        self.len
    }

    fn name(&self) -> String {
        self.path.display().to_string()
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        self.file.read_exact_at(buf, offset)
    }
}
