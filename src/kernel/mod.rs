//! The `kernel` backend (DESIGN §4): an llg film's own linear response, measured once
//! (`swrc calibrate`, [`calibrate`]), kept in a self-describing file ([`mod@file`]) and
//! streamed through the response backend's convolution engine ([`device`]).

pub mod calibrate;
pub mod device;
pub mod file;
pub mod npz;

use crate::{Error, Result};
use file::{FilmSpec, KernelFile};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Directories searched for the shipped calibrations, in order: `$SWRC_KERNEL_DIR`,
/// `./kernels`, and the `kernels/` folder of the source tree this binary was built from.
pub(crate) fn shipped_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(d) = std::env::var_os("SWRC_KERNEL_DIR") {
        dirs.push(PathBuf::from(d));
    }
    dirs.push(PathBuf::from("kernels"));
    dirs.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("kernels"));
    dirs
}

/// The kernel file of a `kernel` run on `film`: `kernels` (a path), checked against the
/// film, or the shipped calibration whose film matches.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `kernels` when the file's film differs (listing
/// each difference) or no shipped file matches (naming the nearest and how it differs);
/// file errors.
pub fn resolve(film: &FilmSpec, kernels: Option<&str>) -> Result<(PathBuf, Arc<KernelFile>)> {
    if let Some(path) = kernels.filter(|p| !p.is_empty()) {
        let path = PathBuf::from(path);
        let file = KernelFile::load(&path)?;
        let diff = file.film.differences(film);
        if !diff.is_empty() {
            return Err(Error::invalid(
                "kernels",
                path.display(),
                &format!(
                    "a kernel file measured on this run's film; it differs in {} (calibrate \
                     this film with `swrc calibrate [the same run flags] -o FILE`)",
                    diff.join("; ")
                ),
            ));
        }
        return Ok((path, Arc::new(file)));
    }
    let mut seen = 0;
    let mut nearest: Option<(usize, PathBuf, Vec<String>)> = None;
    for dir in shipped_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "npz"))
            .collect();
        paths.sort();
        for path in paths {
            let Ok(file) = KernelFile::load(&path) else {
                continue;
            };
            seen += 1;
            let diff = file.film.differences(film);
            if diff.is_empty() {
                return Ok((path, Arc::new(file)));
            }
            if nearest.as_ref().is_none_or(|(n, _, _)| diff.len() < *n) {
                nearest = Some((diff.len(), path, diff));
            }
        }
        if seen > 0 {
            break;
        }
    }
    let searched: Vec<String> = shipped_dirs()
        .iter()
        .map(|d| d.display().to_string())
        .collect();
    Err(match nearest {
        Some((_, path, diff)) => Error::invalid(
            "kernels",
            "(unset)",
            &format!(
                "a kernel file for this run's film: no shipped calibration matches; the nearest, \
                 {}, differs in {} (pass --kernels FILE, or calibrate this film with `swrc \
                 calibrate [the same run flags] -o FILE`)",
                path.display(),
                diff.join("; ")
            ),
        ),
        None => Error::invalid(
            "kernels",
            "(unset)",
            &format!(
                "a kernel file (--kernels FILE): no shipped calibration found in {}",
                searched.join(", ")
            ),
        ),
    })
}
