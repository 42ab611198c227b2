//! numpy's `.npz` container, the subset a kernel file needs: a zip archive of stored
//! (uncompressed) members, each a `.npy` array of little-endian float64 or a 0-d unicode
//! string. `numpy.load(path)` reads what [`write()`] writes; [`read`] reads what
//! `numpy.savez` writes for those types (not `savez_compressed`, whose members are deflated).

use crate::error::kernel::FileProblem;
use crate::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// One member of the archive.
#[derive(Debug, Clone, PartialEq)]
pub enum Array {
    /// float64, C order, with its shape.
    F64 {
        /// Length of each axis.
        shape: Vec<usize>,
        /// The elements, last axis fastest.
        data: Vec<f64>,
    },
    /// A 0-d unicode string (numpy dtype `<U n`).
    Str(String),
}

/// Writes `bytes` to `path` through a temporary file beside it and a rename, so a reader
/// (or a killed writer) never leaves a half-written archive at `path`.
///
/// # Errors
/// [`Error::Io`] naming `path`.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Serialises `members` (name without `.npy`, array) as an `.npz` archive.
pub fn write(members: &[(&str, &Array)]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, array) in members {
        let file_name = format!("{name}.npy");
        let body = npy_bytes(array);
        let crc = crc32fast::hash(&body);
        let offset = out.len() as u32;
        // Local file header: stored, no data descriptor, no extra field.
        put32(&mut out, &[0x0403_4b50]);
        push_common_header(&mut out, crc, body.len() as u32, file_name.len() as u16);
        out.extend_from_slice(file_name.as_bytes());
        out.extend_from_slice(&body);
        put32(&mut central, &[0x0201_4b50]);
        put16(&mut central, &[20]); // version made by
        push_common_header(&mut central, crc, body.len() as u32, file_name.len() as u16);
        // Comment length, disk number, internal and external attributes.
        put16(&mut central, &[0, 0, 0]);
        put32(&mut central, &[0, offset]);
        central.extend_from_slice(file_name.as_bytes());
    }
    let central_offset = out.len() as u32;
    let central_len = central.len() as u32;
    out.extend_from_slice(&central);
    let n = members.len() as u16;
    // End of central directory: disk numbers, entry counts, size, offset, comment length.
    put32(&mut out, &[0x0605_4b50]);
    put16(&mut out, &[0, 0, n, n]);
    put32(&mut out, &[central_len, central_offset]);
    put16(&mut out, &[0]);
    out
}

fn put16(out: &mut Vec<u8>, values: &[u16]) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

fn put32(out: &mut Vec<u8>, values: &[u32]) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// The fields shared by the local and the central header, from "version needed" to the
/// extra-field length.
fn push_common_header(out: &mut Vec<u8>, crc: u32, size: u32, name_len: u16) {
    // Version needed, flags, method (stored), time, date (1980-01-01).
    put16(out, &[20, 0, 0, 0, 0x21]);
    put32(out, &[crc, size, size]);
    put16(out, &[name_len, 0]); // extra length 0
}

/// Writes a `tag` string and the float64 `members` (name, shape, data) to `path`
/// ([`write_file`]): a result file that [`load_tagged`] reads back only for the same tag.
pub(crate) fn save_tagged(
    path: &Path,
    tag: &str,
    members: Vec<(&str, Vec<usize>, Vec<f64>)>,
) -> Result<()> {
    let tag = Array::Str(tag.into());
    let arrays: Vec<(&str, Array)> = members
        .into_iter()
        .map(|(name, shape, data)| (name, Array::F64 { shape, data }))
        .collect();
    let mut refs = vec![("tag", &tag)];
    refs.extend(arrays.iter().map(|(name, a)| (*name, a)));
    write_file(path, &write(&refs))
}

/// Float64 members by name: shape and data.
type F64Members = HashMap<String, (Vec<usize>, Vec<f64>)>;

/// The float64 members of the archive at `path`, if it reads and its `tag` member is `tag`.
pub(crate) fn load_tagged(path: &Path, tag: &str) -> Option<F64Members> {
    let members = read(&std::fs::read(path).ok()?, "tagged archive").ok()?;
    let mut tagged = false;
    let mut arrays = HashMap::new();
    for (name, a) in members {
        match a {
            Array::Str(s) => tagged |= name == "tag" && s == tag,
            Array::F64 { shape, data } => {
                arrays.insert(name, (shape, data));
            }
        }
    }
    tagged.then_some(arrays)
}

/// One `.npy` array (version 1.0, header padded to 64 bytes), as a member or a file.
pub(crate) fn npy_bytes(array: &Array) -> Vec<u8> {
    let (descr, shape, payload): (String, Vec<usize>, Vec<u8>) = match array {
        Array::F64 { shape, data } => (
            "<f8".into(),
            shape.clone(),
            data.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
        Array::Str(s) => {
            let chars: Vec<char> = s.chars().collect();
            (
                format!("<U{}", chars.len().max(1)),
                Vec::new(),
                if chars.is_empty() {
                    vec![0; 4]
                } else {
                    chars
                        .iter()
                        .flat_map(|c| (*c as u32).to_le_bytes())
                        .collect()
                },
            )
        }
    };
    let shape_text = match shape.len() {
        0 => "()".to_string(),
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    // Magic (6) + version (2) + length (2) + header + '\n', padded to 64 bytes.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat(total.next_multiple_of(64) - total));
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&payload);
    out
}

fn u16_at(b: &[u8], at: usize) -> Option<usize> {
    b.get(at..at + 2)
        .map(|s| u16::from_le_bytes([s[0], s[1]]) as usize)
}

fn u32_at(b: &[u8], at: usize) -> Option<usize> {
    b.get(at..at + 4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
}

/// Parses an `.npz` archive into (name without `.npy`, array) pairs, in archive order.
/// `what` names the file in errors.
///
/// # Errors
/// [`Error::Kernel`] for anything but a well-formed archive of stored `.npy` members of
/// float64 or unicode dtype, or a member whose checksum does not match.
pub fn read(bytes: &[u8], what: &str) -> Result<Vec<(String, Array)>> {
    let eocd = (0..bytes.len().saturating_sub(21))
        .rev()
        .take(1 << 16)
        .find(|&i| bytes[i..].starts_with(&0x0605_4b50u32.to_le_bytes()))
        .ok_or_else(|| FileProblem::NoZipEnd.of(what))?;
    let count = u16_at(bytes, eocd + 10).unwrap_or(0);
    let mut at = u32_at(bytes, eocd + 16).unwrap_or(usize::MAX);
    let mut members = Vec::with_capacity(count.min(64));
    for _ in 0..count {
        let entry = bytes
            .get(at..at + 46)
            .filter(|e| e.starts_with(&0x0201_4b50u32.to_le_bytes()))
            .ok_or_else(|| FileProblem::CentralDirectory(at).of(what))?;
        let method = u16_at(entry, 10).unwrap_or(0);
        let crc = u32_at(entry, 16).unwrap_or(0) as u32;
        let size = u32_at(entry, 20).unwrap_or(0);
        let name_len = u16_at(entry, 28).unwrap_or(0);
        let extra_len = u16_at(entry, 30).unwrap_or(0);
        let comment_len = u16_at(entry, 32).unwrap_or(0);
        let local = u32_at(entry, 42).unwrap_or(0);
        let member = bytes
            .get(at + 46..at + 46 + name_len)
            .and_then(|n| std::str::from_utf8(n).ok())
            .ok_or_else(|| FileProblem::MemberName(at + 46).of(what))?
            .to_string();
        at += 46 + name_len + extra_len + comment_len;
        if method != 0 {
            return Err(FileProblem::Compressed { member, method }.of(what));
        }
        let Some(header) = bytes
            .get(local..local + 30)
            .filter(|h| h.starts_with(&0x0403_4b50u32.to_le_bytes()))
        else {
            let offset = local;
            return Err(FileProblem::LocalHeader { member, offset }.of(what));
        };
        let offset = local + 30 + u16_at(header, 26).unwrap_or(0) + u16_at(header, 28).unwrap_or(0);
        let Some(body) = bytes.get(offset..offset.saturating_add(size)) else {
            return Err(FileProblem::PastEnd { member, offset }.of(what));
        };
        if crc32fast::hash(body) != crc {
            return Err(FileProblem::Crc(member).of(what));
        }
        let key = member.strip_suffix(".npy").unwrap_or(&member).to_string();
        let array = match parse_npy(body) {
            Ok(array) => array,
            Err(reason) => return Err(FileProblem::Npy { member, reason }.of(what)),
        };
        members.push((key, array));
    }
    Ok(members)
}

/// Parses one `.npy` array of float64 or 0-d unicode dtype; the error says what is wrong.
pub(crate) fn parse_npy(b: &[u8]) -> std::result::Result<Array, String> {
    if !b.starts_with(b"\x93NUMPY") {
        return Err("not an .npy array".into());
    }
    let (header_len, start) = match b.get(6) {
        Some(1) => (u16_at(b, 8).ok_or("truncated")?, 10),
        Some(2 | 3) => (u32_at(b, 8).ok_or("truncated")?, 12),
        _ => return Err("unknown .npy version".into()),
    };
    let header = b
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("truncated header")?;
    let field = |key: &str| -> std::result::Result<&str, String> {
        let at = header
            .find(&format!("'{key}':"))
            .ok_or(format!("header lacks {key}"))?;
        Ok(header[at + key.len() + 3..].trim_start())
    };
    let descr = field("descr")?;
    let descr = descr
        .strip_prefix('\'')
        .and_then(|d| d.split('\'').next())
        .ok_or("bad descr")?;
    if field("fortran_order")?.starts_with("True") {
        return Err("Fortran order: expected C order".into());
    }
    let shape_text = field("shape")?;
    let shape_text = shape_text
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or("bad shape")?;
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("bad shape entry {s:?}"))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let n = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or("shape overflows")?;
    let payload = &b[start + header_len..];
    if descr == "<f8" {
        if payload.len() != n.checked_mul(8).ok_or("shape overflows")? {
            return Err(format!(
                "{} data bytes for shape {shape:?}: expected {}",
                payload.len(),
                n * 8
            ));
        }
        let data = payload
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        Ok(Array::F64 { shape, data })
    } else if let Some(width) = descr.strip_prefix("<U") {
        let width: usize = width.parse().map_err(|_| "bad unicode width")?;
        if !shape.is_empty() || payload.len() != width * 4 {
            return Err("expected a 0-d unicode string".into());
        }
        let s: String = payload
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .take_while(|&c| c != 0)
            .map(|c| char::from_u32(c).ok_or("bad code point"))
            .collect::<std::result::Result<_, _>>()?;
        Ok(Array::Str(s))
    } else {
        Err(format!("dtype {descr}: expected <f8 or <U"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let a = Array::F64 {
            shape: vec![2, 3],
            data: vec![1.0, -2.5, 3.0, f64::MIN_POSITIVE, 0.0, 1e300],
        };
        let s = Array::Str("{\"é\": 1}".into());
        let e = Array::Str(String::new());
        let bytes = write(&[("a", &a), ("spec", &s), ("empty", &e)]);
        let back = read(&bytes, "test").unwrap();
        assert_eq!(back[0], ("a".to_string(), a));
        assert_eq!(back[1], ("spec".to_string(), s));
        assert_eq!(back[2], ("empty".to_string(), e));
    }

    #[test]
    fn headers_are_aligned_and_damage_is_caught() {
        let a = Array::F64 {
            shape: vec![4],
            data: vec![1.0; 4],
        };
        let npy = npy_bytes(&a);
        assert_eq!((npy.len() - 32) % 64, 0, "header padded to 64 bytes");
        let mut bytes = write(&[("a", &a)]);
        let at = bytes.len() / 2;
        bytes[at] ^= 1;
        let e = read(&bytes, "k.npz").unwrap_err().to_string();
        assert!(e.contains("CRC-32") || e.contains("damaged"), "{e}");
        assert!(read(b"not a zip", "k.npz").is_err());
    }
}
