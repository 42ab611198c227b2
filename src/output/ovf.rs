//! OVF 2.0 files of a vector field, in the "Binary 8" data format: the format mumax3 and
//! OOMMF write, which Ubermag's `discretisedfield` and mumax3's own tools read.
//!
//! The text header follows mumax3's writer (`oommf/ovf2.go`) line by line: rectangular mesh
//! in m from (0, 0, 0) to the film's size, three value components labelled `m_x m_y m_z` of
//! unit `1`, the simulated time in a `Desc` line, and cell-centred `base`s. The data block
//! starts with the check value [`CHECK_VALUE_8`] and holds the cells x fastest, then y, then
//! z, each cell's three components in turn, as little-endian float64.

use super::write_file;
use crate::Result;
use crate::device::FilmView;
use std::fmt::Write;
use std::path::Path;

/// The number that opens a "Binary 8" data block, by which readers check the byte order.
pub const CHECK_VALUE_8: f64 = 123_456_789_012_345.0;

/// The film's m as one array, cells x fastest and each cell's (m_x, m_y, m_z) in turn: the
/// data order of OVF and of a C-order `(nz, ny, nx, 3)` array.
pub fn interleaved(film: &FilmView<'_>) -> Vec<f64> {
    let [x, y, z] = film.m.components();
    (0..film.m.len()).flat_map(|i| [x[i], y[i], z[i]]).collect()
}

/// An OVF 2.0 file of the three-component field `data` ([`interleaved`] order) on a grid
/// of `nodes` cells of size `cell` (m), titled `title`, at simulated time `time` (s).
pub fn binary8_bytes(
    nodes: [usize; 3],
    cell: [f64; 3],
    title: &str,
    time: f64,
    data: &[f64],
) -> Vec<u8> {
    let mut h = String::new();
    let mut line = |key: &str, value: &dyn std::fmt::Display| {
        let _ = writeln!(h, "# {key}: {value}");
    };
    let axes = ["x", "y", "z"];
    line("Segment count", &1);
    line("Begin", &"Segment");
    line("Begin", &"Header");
    line("Title", &title);
    line("meshtype", &"rectangular");
    line("meshunit", &"m");
    for a in axes {
        line(&format!("{a}min"), &0);
    }
    for (a, (n, d)) in axes.iter().zip(nodes.iter().zip(cell)) {
        line(&format!("{a}max"), &Sci(d * *n as f64));
    }
    line("valuedim", &3);
    line("valuelabels", &format!("{title}_x {title}_y {title}_z"));
    line("valueunits", &"1 1 1");
    line("Desc", &format!("Total simulation time: {time:e} s"));
    for (a, d) in axes.iter().zip(cell) {
        line(&format!("{a}base"), &Sci(d / 2.0));
    }
    for (a, n) in axes.iter().zip(nodes) {
        line(&format!("{a}nodes"), &n);
    }
    for (a, d) in axes.iter().zip(cell) {
        line(&format!("{a}stepsize"), &Sci(d));
    }
    line("End", &"Header");
    line("Begin", &"Data Binary 8");
    let mut out = b"# OOMMF OVF 2.0\n".to_vec();
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(&CHECK_VALUE_8.to_le_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    // As mumax3 and OOMMF: the closing lines follow the last value directly.
    out.extend_from_slice(b"# End: Data Binary 8\n# End: Segment\n");
    out
}

/// Writes the film's m at simulated time `time` (s) to `path` as OVF 2.0, binary 8.
///
/// # Errors
/// [`crate::Error::Io`] naming `path`.
pub fn write_film(path: &Path, film: &FilmView<'_>, time: f64) -> Result<()> {
    let bytes = binary8_bytes(film.nodes, film.cell, "m", time, &interleaved(film));
    write_file(path, &bytes)
}

/// A float in the shortest scientific form that reads back exactly (`1e-8`, `1.6e-7`).
struct Sci(f64);

impl std::fmt::Display for Sci {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:e}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_lines_check_value_and_data_order_are_those_of_the_format() {
        let data: Vec<f64> = (0..4 * 2 * 3).map(|i| i as f64 * 0.5).collect();
        let b = binary8_bytes([4, 2, 1], [5e-9, 5e-9, 1e-9], "m", 2.5e-10, &data);
        let begin = b"# Begin: Data Binary 8\n";
        let at = b.windows(begin.len()).position(|w| w == begin).unwrap() + begin.len();
        let header = std::str::from_utf8(&b[..at]).unwrap();
        let lines: Vec<&str> = header.lines().collect();
        assert_eq!(lines[0], "# OOMMF OVF 2.0");
        for want in [
            "# Segment count: 1",
            "# meshtype: rectangular",
            "# meshunit: m",
            "# xmin: 0",
            "# xmax: 2e-8",
            "# ymax: 1e-8",
            "# zmax: 1e-9",
            "# valuedim: 3",
            "# valuelabels: m_x m_y m_z",
            "# valueunits: 1 1 1",
            "# Desc: Total simulation time: 2.5e-10 s",
            "# xbase: 2.5e-9",
            "# xnodes: 4",
            "# ynodes: 2",
            "# znodes: 1",
            "# ystepsize: 5e-9",
            "# End: Header",
        ] {
            assert!(lines.contains(&want), "{want} missing from\n{header}");
        }
        assert_eq!(
            f64::from_le_bytes(b[at..at + 8].try_into().unwrap()),
            CHECK_VALUE_8
        );
        let body = &b[at + 8..at + 8 + 8 * data.len()];
        let back: Vec<f64> = body
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(back, data);
        assert_eq!(
            &b[at + 8 + 8 * data.len()..],
            b"# End: Data Binary 8\n# End: Segment\n"
        );
    }
}
