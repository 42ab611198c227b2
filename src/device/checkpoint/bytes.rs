//! Little-endian fields with a CRC32: the checkpoint file and the llg device state.

use crate::{Error, Result};

/// Little-endian bytes of a checkpoint or a device state.
pub(crate) struct ByteWriter(Vec<u8>);

impl ByteWriter {
    pub(crate) fn with_capacity(n: usize) -> Self {
        ByteWriter(Vec::with_capacity(n))
    }

    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
    }

    pub(crate) fn u8(&mut self, v: u8) {
        self.0.push(v);
    }

    pub(crate) fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }

    /// The bytes with their CRC32 appended.
    pub(crate) fn finish_with_crc(mut self) -> Vec<u8> {
        let crc = crc32fast::hash(&self.0);
        self.0.extend_from_slice(&crc.to_le_bytes());
        self.0
    }
}

/// Reads what [`ByteWriter`] wrote; every error names `what`, the field and the offset.
pub(crate) struct ByteReader<'a> {
    data: &'a [u8],
    at: usize,
    what: String,
}

impl<'a> ByteReader<'a> {
    /// Checks the magic, then the CRC32 at the end; the reader starts after the magic.
    pub(crate) fn open(data: &'a [u8], what: &str, magic: &[u8], kind: &str) -> Result<Self> {
        let fail = |detail: String| Error::format(what, detail);
        if data.len() < magic.len() + 4 {
            return Err(fail(format!(
                "is {} bytes: too short for {kind} (truncated?)",
                data.len()
            )));
        }
        if &data[..magic.len()] != magic {
            let magic = String::from_utf8_lossy(magic);
            return Err(fail(format!("does not start with {magic:?}: not {kind}")));
        }
        let (body, crc) = data.split_at(data.len() - 4);
        let stored = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        let computed = crc32fast::hash(body);
        if stored != computed {
            return Err(fail(format!(
                "CRC32 mismatch (stored {stored:08x}, computed {computed:08x} over {} bytes): \
                 the file is truncated or corrupted",
                body.len()
            )));
        }
        Ok(ByteReader {
            data: body,
            at: magic.len(),
            what: what.to_string(),
        })
    }

    pub(crate) fn error(&self, detail: impl std::fmt::Display) -> Error {
        Error::format(&self.what, detail)
    }

    pub(crate) fn bytes(&mut self, n: usize, field: &str) -> Result<&'a [u8]> {
        let left = self.data.len() - self.at;
        if n > left {
            return Err(self.error(format!(
                "{field} at byte {}: needs {n} bytes, {left} left",
                self.at
            )));
        }
        let b = &self.data[self.at..self.at + n];
        self.at += n;
        Ok(b)
    }

    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N]> {
        let b = self.bytes(N, field)?;
        let mut a = [0; N];
        a.copy_from_slice(b);
        Ok(a)
    }

    pub(crate) fn u8(&mut self, field: &str) -> Result<u8> {
        Ok(self.array::<1>(field)?[0])
    }

    pub(crate) fn u32(&mut self, field: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    pub(crate) fn u64(&mut self, field: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array(field)?))
    }

    pub(crate) fn f64(&mut self, field: &str) -> Result<f64> {
        Ok(f64::from_le_bytes(self.array(field)?))
    }

    /// A count of items of at least `item_bytes` each, checked against the bytes left.
    pub(crate) fn len(&mut self, item_bytes: usize, field: &str) -> Result<usize> {
        let n = self.u64(field)?;
        let left = (self.data.len() - self.at) as u64;
        if n.saturating_mul(item_bytes as u64) > left {
            return Err(self.error(format!(
                "{field} {n} at byte {}: more than the {left} bytes left hold",
                self.at - 8
            )));
        }
        Ok(n as usize)
    }

    pub(crate) fn f64s(&mut self, n: usize, field: &str) -> Result<Vec<f64>> {
        let b = self.bytes(n.saturating_mul(8), field)?;
        Ok(b.chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect())
    }

    /// Checks that nothing is left.
    pub(crate) fn end(&self) -> Result<()> {
        let left = self.data.len() - self.at;
        if left != 0 {
            return Err(self.error(format!("{left} bytes left over at byte {}", self.at)));
        }
        Ok(())
    }
}
