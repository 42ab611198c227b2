//! An input series from a file (`swrc run --input`), in place of the generated one.
//!
//! Two formats, told apart by their first bytes:
//! * a 1-D float64 `.npy` array (`numpy.save(path, u)`);
//! * CSV text: numbers separated by commas, newlines or both (one value per line, or rows
//!   of several), read row by row; blank lines and lines starting with `#` (numpy's
//!   `savetxt` header) are skipped. Any number Rust's `f64` parser takes is allowed
//!   (`0.25`, `2.5e-1`); `nan` and `inf` are refused.
//!
//! The file is read with the bounds of [`crate::input_file`] (a regular file of at most
//! [`MAX_INPUT_BYTES`]). Every error names the file and, where one value is at fault, its
//! line (CSV) or index (`.npy`) and the value.

use super::npy;
use crate::input_file::read_bytes;
use crate::tasks::experiment::InputSeries;
use crate::{Error, Result};
use std::path::Path;

/// Largest input file, in bytes (64 MiB: millions of steps).
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// Longest piece of a bad field quoted in an error.
const QUOTE_CHARS: usize = 32;

/// The series in `path` ([module docs](self)).
///
/// # Errors
/// [`Error::Io`] or [`Error::Format`] for a file that cannot be read (see
/// [`crate::input_file::read_bytes`]); [`Error::Format`] naming the file for a field that
/// is not a number, a non-finite value, or a file without values.
pub fn read_series(path: &Path) -> Result<InputSeries> {
    let what = format!("input {}", path.display());
    let bytes = read_bytes(path, "input", MAX_INPUT_BYTES)?;
    let values = if bytes.starts_with(npy::MAGIC) {
        let values = npy::read_f64_series(&bytes, &what)?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::format(
                &what,
                format!(
                    "index {i}: {} is not finite: expected finite numbers",
                    values[i]
                ),
            ));
        }
        values
    } else {
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            let at = e.valid_up_to();
            let line = 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count();
            Error::format(
                &what,
                format!("line {line}: not UTF-8 text: expected CSV text or a .npy array"),
            )
        })?;
        parse_csv(text, &what)?
    };
    if values.is_empty() {
        return Err(Error::format(
            &what,
            "no values: expected numbers separated by commas or newlines, or a 1-D float64 .npy",
        ));
    }
    Ok(InputSeries {
        values,
        source: path.display().to_string(),
    })
}

/// The numbers of CSV `text` ([module docs](self)); `what` names it in errors.
///
/// # Errors
/// [`Error::Format`] for a field that is not a finite number.
pub fn parse_csv(text: &str, what: &str) -> Result<Vec<f64>> {
    let mut values = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        for (k, field) in line.split(',').map(str::trim).enumerate() {
            let at = if line.contains(',') {
                format!("line {}, field {}", i + 1, k + 1)
            } else {
                format!("line {}", i + 1)
            };
            let v: f64 = field.parse().map_err(|_| {
                Error::format(
                    what,
                    format!(
                        "{at}: {} is not a number: expected numbers separated by commas or \
                         newlines (lines starting with # are skipped)",
                        quote(field)
                    ),
                )
            })?;
            if !v.is_finite() {
                return Err(Error::format(
                    what,
                    format!(
                        "{at}: {} is not finite: expected finite numbers",
                        quote(field)
                    ),
                ));
            }
            values.push(v);
        }
    }
    Ok(values)
}

/// `field` in quotes, cut to [`QUOTE_CHARS`] characters.
fn quote(field: &str) -> String {
    let cut: String = field.chars().take(QUOTE_CHARS).collect();
    if cut.len() < field.len() {
        format!("{cut:?}...")
    } else {
        format!("{cut:?}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_commas_mix_and_comments_are_skipped() {
        let v = parse_csv("# u\n0.1\n0.2, 0.3\n\n 2.5e-1 \r\n", "input u.csv").unwrap();
        assert_eq!(v, [0.1, 0.2, 0.3, 0.25]);
    }

    #[test]
    fn bad_fields_are_named_by_line_and_value() {
        let e = |t: &str| parse_csv(t, "input u.csv").unwrap_err().to_string();
        let bad = e("0.1\n0.2;0.3\n");
        assert!(
            bad.starts_with("input u.csv: line 2: \"0.2;0.3\" is not a number"),
            "{bad}"
        );
        let empty = e("0.1,,0.2\n");
        assert!(
            empty.contains("line 1, field 2: \"\" is not a number"),
            "{empty}"
        );
        let nan = e("0.1\nNaN\n");
        assert!(nan.contains("line 2: \"NaN\" is not finite"), "{nan}");
        assert!(e("1e999").contains("is not finite"));
        let long = e(&"x".repeat(100));
        assert!(
            long.contains("...") && !long.contains(&"x".repeat(33)),
            "{long}"
        );
    }
}
