//! Snapshots of the film's m(x, y) every T of simulated time, as mumax3's `autosave(m, T)`
//! keeps them: `m000000.ovf` ([`super::ovf`], OVF 2.0 binary 8) and `m000000.npy`
//! ([`super::npy`], float64 of shape `(nz, ny, nx, 3)`: the same values in the same order),
//! numbered in order. The first is the initial state (t = 0); then one at the end of the
//! first slot that reaches each multiple of T (slots are the device's time resolution).

use super::observe::{Slot, SlotObserver};
use super::{io_error, npy, ovf, write_file};
use crate::device::{Device, FilmView};
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Relative slack with which a slot's end reaches a multiple of T: slot ends and multiples
/// of T are products of different floats, equal in exact arithmetic.
const SLACK: f64 = 1e-9;

/// The snapshot observer.
#[derive(Debug)]
pub struct Snapshots {
    dir: PathBuf,
    every: f64,
    /// The multiple of `every` the next snapshot waits for.
    next: u64,
    written: u64,
}

impl Snapshots {
    /// Snapshots into `dir` (created if missing) every `every` s of simulated time.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `--snapshot-every` when `every` is not a finite
    /// time > 0; [`Error::Io`] when `dir` cannot be created.
    pub fn create(dir: &Path, every: f64) -> Result<Snapshots> {
        if !(every.is_finite() && every > 0.0) {
            return Err(Error::invalid(
                "--snapshot-every",
                every,
                "a simulated time in s > 0",
            ));
        }
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        Ok(Snapshots {
            dir: dir.to_path_buf(),
            every,
            next: 0,
            written: 0,
        })
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Snapshots written so far.
    pub fn written(&self) -> u64 {
        self.written
    }

    fn write(&mut self, film: &FilmView<'_>, time: f64) -> Result<()> {
        let name = format!("m{:06}", self.written);
        ovf::write_film(&self.dir.join(format!("{name}.ovf")), film, time)?;
        let [nx, ny, nz] = film.nodes;
        let bytes = npy::f64_bytes(&[nz, ny, nx, 3], &ovf::interleaved(film))?;
        write_file(&self.dir.join(format!("{name}.npy")), &bytes)?;
        self.written += 1;
        // Several multiples of T may pass within one slot: one snapshot stands for them.
        self.next = (time / self.every * (1.0 + SLACK)).floor() as u64 + 1;
        Ok(())
    }

    fn due(&self, time: f64) -> bool {
        time * (1.0 + SLACK) >= self.next as f64 * self.every
    }
}

impl SlotObserver for Snapshots {
    fn begin(&mut self, _index: usize, device: &dyn Device, time: f64) -> Result<()> {
        let Some(film) = device.film() else {
            return Err(Error::invalid(
                "backend",
                device.backend(),
                "llg for snapshots (the film's m(x, y) exists only in the micromagnetic \
                 backend)",
            ));
        };
        if self.due(time) {
            self.write(&film, time)?;
        }
        Ok(())
    }

    fn slot(&mut self, slot: &Slot<'_>) -> Result<()> {
        match &slot.film {
            Some(film) if self.due(slot.time) => self.write(film, slot.time),
            _ => Ok(()),
        }
    }

    fn flush(&mut self) -> Result<()> {
        Ok(())
    }
}
