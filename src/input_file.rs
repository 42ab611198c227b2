//! Text files named from outside (the `--config` TOML, launch files and their includes,
//! params files): only regular files are read, and at most [`MAX_TEXT_FILE_BYTES`] + 1
//! bytes of them, so that `/dev/zero`, a FIFO or a huge file is refused before it can
//! exhaust memory or block (docs/LIMITS.md).

use crate::{Error, Result};
use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Largest text input file, in bytes (1 MiB: the project's own files are a few KB).
pub const MAX_TEXT_FILE_BYTES: u64 = 1 << 20;

/// Reads the text file `path`, described in errors as `what` (e.g. "config"), refusing
/// anything that is not a regular file or is larger than `cap` bytes.
///
/// # Errors
/// [`Error::Io`] when the file cannot be opened or read; [`Error::Format`] naming the
/// file when it is not a regular file, is larger than `cap`, or is not UTF-8 (with the
/// line and column of the first bad byte). No error quotes the file's content.
pub fn read_text(path: &Path, what: &str, cap: u64) -> Result<String> {
    let label = format!("{what} {}", path.display());
    let bytes = read_bytes(path, what, cap)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let (line, column) = line_column(e.as_bytes(), at);
        Error::format(
            &label,
            format!("byte {at} (line {line}, column {column}) is not UTF-8: expected UTF-8 text"),
        )
    })
}

/// Reads the file `path` as bytes, with the checks of [`read_text`] but no UTF-8 check.
///
/// # Errors
/// As [`read_text`], without the UTF-8 case.
pub fn read_bytes(path: &Path, what: &str, cap: u64) -> Result<Vec<u8>> {
    let label = format!("{what} {}", path.display());
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let regular = |meta: std::fs::Metadata| {
        if meta.is_file() {
            return Ok(meta);
        }
        let detail = format!("is {}: expected a regular file", kind_of(&meta));
        Err(Error::format(&label, detail))
    };
    // Checked before opening: opening a FIFO for reading would block until a writer comes.
    regular(std::fs::metadata(path).map_err(io)?)?;
    // O_NONBLOCK in case the path was swapped for a FIFO since; fstat checks it again.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(io)?;
    let meta = regular(file.metadata().map_err(io)?)?;
    let too_large = |size: u64| {
        Error::format(
            &label,
            format!("is larger than {cap} bytes ({size} or more): expected at most {cap} bytes"),
        )
    };
    if meta.len() > cap {
        return Err(too_large(meta.len()));
    }
    // The size may change while reading (a growing file): never read past cap + 1.
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(cap.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > cap {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// 1-based line and column (in bytes) of byte offset `at` of `text`.
pub(crate) fn line_column(text: &[u8], at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = 1 + before.iter().filter(|&&b| b == b'\n').count();
    let column = 1 + before.iter().rev().take_while(|&&b| b != b'\n').count();
    (line, column)
}

fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    [
        (t.is_dir(), "a directory"),
        (t.is_fifo(), "a FIFO"),
        (t.is_char_device(), "a character device"),
        (t.is_block_device(), "a block device"),
        (t.is_socket(), "a socket"),
    ]
    .into_iter()
    .find_map(|(is, kind)| is.then_some(kind))
    .unwrap_or("not a regular file")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("swrc-input-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn special_files_large_files_and_bad_utf8_are_refused_by_name() {
        let e = read_text(Path::new("/dev/zero"), "config", 100)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("character device") && e.contains("regular"),
            "{e}"
        );
        let d = dir("special");
        let e = read_text(&d, "config", 100).unwrap_err().to_string();
        assert!(e.contains("directory"), "{e}");
        let fifo = d.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = read_text(&fifo, "config", 100).unwrap_err().to_string();
        assert!(e.contains("FIFO"), "{e}");
        let big = d.join("big.toml");
        std::fs::write(&big, vec![b'#'; 101]).unwrap();
        let e = read_text(&big, "config", 100).unwrap_err().to_string();
        assert!(
            e.contains("larger than 100 bytes") && !e.contains('#'),
            "{e}"
        );
        std::fs::write(&big, vec![b'#'; 100]).unwrap();
        assert_eq!(read_text(&big, "config", 100).unwrap().len(), 100);
        std::fs::write(&big, b"a = 1\nb = \"\xff\"\n").unwrap();
        let e = read_text(&big, "config", 100).unwrap_err().to_string();
        assert!(e.contains("line 2, column 6"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }
}
