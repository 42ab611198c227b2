//! A run's inputs, targets and features as named arrays of an `.npz` (`swrc run
//! --features`), as `numpy.load(path)` reads them: `u` (one row per input step: shape
//! `(steps,)`, or `(steps, 3)` for lorenz), `y` (the targets, where the task has its own:
//! narma10 Y_{n+1} `(steps,)`, lorenz A_{n+1} `(steps, 3)`; MC and IPC targets are delays
//! of `u`, so there is no `y`), `X` (`(steps, features)`, each row as the readout sees it)
//! and, for lorenz, `trajectory` (the trajectory of each row; several are stacked in
//! order). All float64.

use crate::kernel::npz::{self, Array};
use crate::tasks::experiment::RunFeatures;
use crate::{Error, Result};
use nalgebra::DMatrix;
use std::path::Path;

/// The largest member a plain (not ZIP64) archive holds, in bytes.
const MAX_MEMBER_BYTES: usize = u32::MAX as usize - (1 << 20);

/// A matrix as an array: 1-D when it has one column.
fn array(m: &DMatrix<f64>) -> Array {
    let shape = if m.ncols() == 1 {
        vec![m.nrows()]
    } else {
        vec![m.nrows(), m.ncols()]
    };
    Array::F64 {
        shape,
        // Row-major: the transpose's column-major storage.
        data: m.transpose().as_slice().to_vec(),
    }
}

/// The archive's members in order.
pub fn members(f: &RunFeatures) -> Vec<(&'static str, Array)> {
    let mut out = vec![("u", array(&f.u))];
    if let Some(y) = &f.y {
        out.push(("y", array(y)));
    }
    out.push(("X", array(&f.x)));
    if let Some(t) = &f.trajectory {
        out.push((
            "trajectory",
            Array::F64 {
                shape: vec![t.len()],
                data: t.iter().map(|&t| t as f64).collect(),
            },
        ));
    }
    out
}

/// Writes `f` to `path` (through a temporary file and a rename).
///
/// # Errors
/// [`Error::InvalidParameter`] naming `features` when the arrays are too large for the
/// archive (4 GiB in all); [`Error::Io`] naming `path`.
pub fn write_npz(path: &Path, f: &RunFeatures) -> Result<()> {
    let members = members(f);
    let bytes: usize = members
        .iter()
        .map(|(_, a)| match a {
            Array::F64 { data, .. } => 8 * data.len(),
            Array::Str(s) => 4 * s.len(),
        })
        .sum();
    if bytes > MAX_MEMBER_BYTES {
        return Err(Error::invalid(
            "--features",
            path.display(),
            &format!(
                "arrays of at most 4 GiB in all (an .npz without ZIP64); this run's are {bytes} bytes"
            ),
        ));
    }
    let refs: Vec<(&str, &Array)> = members.iter().map(|(n, a)| (*n, a)).collect();
    npz::write_file(path, &npz::write(&refs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_are_named_shaped_and_row_major() {
        let f = RunFeatures {
            u: DMatrix::from_column_slice(2, 1, &[0.1, 0.2]),
            y: None,
            x: DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            trajectory: Some(vec![0, 1]),
        };
        let dir = std::env::temp_dir().join(format!("swrc-features-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.npz");
        write_npz(&path, &f).unwrap();
        let back = npz::read(&std::fs::read(&path).unwrap(), "f.npz").unwrap();
        let names: Vec<&str> = back.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["u", "X", "trajectory"]);
        assert_eq!(
            back[1].1,
            Array::F64 {
                shape: vec![2, 3],
                data: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
            }
        );
        assert_eq!(
            back[0].1,
            Array::F64 {
                shape: vec![2],
                data: vec![0.1, 0.2]
            }
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
