//! Files a run writes beside its figures, and the input series it may read instead of
//! generating one (`swrc run --table`, `--snapshots`, `--features`, `--input`).
//!
//! * [`observe`]: the device wrapper that shows every slot of every device a run builds to
//!   observers: the [`table`] (mumax3-style, tab-separated) and the film [`snapshots`];
//! * [`ovf`] and [`npy`]: the snapshot formats (OVF 2.0 binary 8, as mumax3 and OOMMF write
//!   them; NPY 1.0), and the `.npy` series reader;
//! * [`features`]: a run's `u`, `y` and `X` as named arrays of an `.npz`;
//! * [`input`]: an input series from a CSV or `.npy` file.

pub mod features;
pub mod input;
pub mod npy;
pub mod observe;
pub mod ovf;
pub mod snapshots;
pub mod table;

use crate::{Error, Result};
use std::path::Path;

/// [`Error::Io`] on `path`.
pub(crate) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `bytes` to `path`.
///
/// # Errors
/// [`Error::Io`] naming `path`.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(io_error(path))
}
