//! numpy's `.npy` format, version 1.0, for little-endian float64 arrays in C order: the
//! film snapshots' writer and the reader of `--input` series (1-D arrays, as
//! `numpy.save(path, u)` writes them for a float64 `u`).

use crate::kernel::npz::{self, Array};
use crate::{Error, Result};

/// The magic string that starts every `.npy` file.
pub const MAGIC: &[u8] = b"\x93NUMPY";

/// An `.npy` file of `data` (float64, C order: the last axis fastest) with `shape`.
///
/// # Errors
/// [`Error::Shape`] when `data` does not have `shape`'s number of elements.
pub fn f64_bytes(shape: &[usize], data: &[f64]) -> Result<Vec<u8>> {
    let n: usize = shape.iter().product();
    if n != data.len() {
        return Err(Error::shape(
            "npy array",
            format!("{shape:?} = {n} values"),
            data.len(),
        ));
    }
    Ok(npz::npy_bytes(&Array::F64 {
        shape: shape.to_vec(),
        data: data.to_vec(),
    }))
}

/// The values of a 1-D float64 `.npy` file; `what` names it in errors.
///
/// # Errors
/// [`Error::Format`] naming `what` for anything but a 1-D little-endian float64 array in
/// C order whose data has the header's length.
pub fn read_f64_series(bytes: &[u8], what: &str) -> Result<Vec<f64>> {
    let bad = |detail: String| {
        Error::format(
            what,
            format!("{detail}: expected a 1-D float64 .npy array ('<f8', shape (N,))"),
        )
    };
    match npz::parse_npy(bytes).map_err(bad)? {
        Array::F64 { shape, data } if shape.len() == 1 => Ok(data),
        Array::F64 { shape, .. } => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            Err(bad(format!("shape ({})", dims.join(", "))))
        }
        Array::Str(_) => Err(bad("a unicode string".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_1d_array_round_trips_with_its_header_padded_to_64_bytes() {
        let v = vec![0.25, -1e-300, f64::MAX, 0.0];
        let b = f64_bytes(&[4], &v).unwrap();
        assert_eq!((b.len() - 8 * 4) % 64, 0);
        assert!(
            std::str::from_utf8(&b[10..b.len() - 32])
                .unwrap()
                .contains("(4,)")
        );
        assert_eq!(read_f64_series(&b, "u.npy").unwrap(), v);
        let m = f64_bytes(&[1, 2, 2, 3], &[0.0; 12]).unwrap();
        assert_eq!((m.len() - 8 * 12) % 64, 0);
        let header = std::str::from_utf8(&m[10..m.len() - 8 * 12]).unwrap();
        assert!(header.contains("(1, 2, 2, 3)") && header.ends_with('\n'));
        assert!(f64_bytes(&[2, 2], &[0.0; 3]).is_err());
    }

    #[test]
    fn other_arrays_are_refused_by_name() {
        let e = |b: &[u8]| read_f64_series(b, "input u.npy").unwrap_err().to_string();
        assert!(e(b"1,2,3").contains("not an .npy array"), "{}", e(b"1,2,3"));
        let two_d = f64_bytes(&[2, 2], &[0.0; 4]).unwrap();
        assert!(e(&two_d).contains("shape (2, 2)"), "{}", e(&two_d));
        let mut f4 = f64_bytes(&[2], &[0.0; 2]).unwrap();
        let at = f4.windows(3).position(|w| w == b"<f8").unwrap();
        f4[at + 2] = b'4';
        assert!(e(&f4).contains("dtype <f4"), "{}", e(&f4));
        let full = f64_bytes(&[3], &[1.0; 3]).unwrap();
        let short = e(&full[..full.len() - 1]);
        assert!(
            short.contains("23 data bytes") && short.contains("u.npy"),
            "{short}"
        );
        assert!(e(&full[..12]).contains("truncated"));
    }
}
