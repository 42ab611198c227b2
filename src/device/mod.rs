//! The device interface every backend implements (DESIGN §4).
//!
//! A device has Np contacts. It takes a waveform segment — any number of slots of duration
//! theta, one current density per contact and slot, row-major `[slot][contact]`, in A/m^2 —
//! and returns the magnetisation m = (m_x, m_y, m_z) averaged over each contact at the end
//! of every slot, in the same layout. Everything downstream (masks, features, readouts,
//! tasks, nodes, recorder) sees only this trait.

pub mod checkpoint;
pub mod factory;
pub mod film;

pub use film::FilmView;

use crate::{Error, Result};

/// Per-contact magnetisation at the end of each slot, `[slot][contact]` row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ContactStates {
    /// Number of contacts Np (the row length).
    pub n_contacts: usize,
    /// m_x, `n_slots * n_contacts` values.
    pub mx: Vec<f64>,
    /// m_y.
    pub my: Vec<f64>,
    /// m_z.
    pub mz: Vec<f64>,
}

impl ContactStates {
    /// Empty states for `n_contacts` contacts.
    pub fn new(n_contacts: usize) -> Self {
        ContactStates {
            n_contacts,
            ..Default::default()
        }
    }

    /// Number of slots held.
    pub fn n_slots(&self) -> usize {
        self.mx.len().checked_div(self.n_contacts).unwrap_or(0)
    }

    /// Resizes to `n_slots` slots (contents unspecified until written).
    pub fn resize(&mut self, n_slots: usize) {
        let n = n_slots * self.n_contacts;
        self.mx.resize(n, 0.0);
        self.my.resize(n, 0.0);
        self.mz.resize(n, 0.0);
    }
}

/// A spin-wave device: currents in, per-contact magnetisation out.
pub trait Device: Send {
    /// Number of contacts Np.
    fn n_contacts(&self) -> usize;
    /// Slot duration theta in s.
    fn slot_duration(&self) -> f64;
    /// Backend name (`response`, `llg`).
    fn backend(&self) -> &'static str;
    /// Advances the device through `currents` (`[slot][contact]`, A/m^2; the length must be
    /// a multiple of Np) and writes m at the end of each slot into `out` (resized to fit).
    ///
    /// # Errors
    /// [`Error::Shape`] when the length is not a multiple of Np, [`Error::NonFinite`] for
    /// NaN or infinite currents; the device state is unchanged then. Backends may also
    /// report solver failures; no state that failed is ever returned as data.
    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> Result<()>;
    /// Returns to the initial state m = e_z with no history.
    fn reset(&mut self);
    /// Simulated time since the last reset, in s.
    fn simulated_time(&self) -> f64;
    /// Allows or forbids open-loop fast paths (e.g. one FFT over a long segment from rest)
    /// whose rounding differs from step-by-step processing. Forbidden, the output does not
    /// depend on how the input is split into segments, so a run streamed one step per
    /// message (the device node, a replay) equals the offline run bit for bit. Allowed by
    /// default; backends without such a path ignore it.
    fn set_fast_paths(&mut self, _allowed: bool) {}
    /// A one-line report of the work done so far and its cost, for slow backends
    /// (`llg`: measured and estimated full-size cost per input step); `None` by default.
    fn cost_report(&self) -> Option<String> {
        None
    }
    /// The device's whole dynamical state, for a checkpoint that
    /// [`Device::restore_state`] takes back; `None` when the backend cannot save one.
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }
    /// Restores a state saved by [`Device::save_state`] of a device built from the same
    /// settings; afterwards the device continues exactly as the saved one would have.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the backend cannot restore states; format errors
    /// when `state` is not one of this device's.
    fn restore_state(&mut self, _state: &[u8]) -> Result<()> {
        Err(Error::invalid(
            "checkpoint",
            self.backend(),
            "a backend that saves its state (llg)",
        ))
    }
    /// The film's magnetisation now, for tables and snapshots; `None` for backends
    /// without a simulated film (`response`, `kernel`).
    fn film(&self) -> Option<FilmView<'_>> {
        None
    }
}

/// Wraps each device a task driver builds, before it is driven: the index counts the
/// devices of one run (0, 1, ...: a Lorenz run builds one per trajectory). Checkpoints,
/// tables and snapshots are such wrappers.
pub type DeviceWrap = dyn Fn(usize, Box<dyn Device>) -> Result<Box<dyn Device>> + Send + Sync;

/// Checks a segment at the device boundary and returns its number of slots.
///
/// # Errors
/// [`Error::Shape`] or [`Error::NonFinite`] as described in [`Device::process`].
pub fn validate_segment(currents: &[f64], n_contacts: usize) -> Result<usize> {
    if n_contacts == 0 || !currents.len().is_multiple_of(n_contacts) {
        return Err(Error::shape(
            "current segment",
            format!("a multiple of {n_contacts} values ([slot][contact])"),
            currents.len(),
        ));
    }
    if let Some(i) = currents.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            what: "current density".into(),
            index: format!("slot {}, contact {}", i / n_contacts, i % n_contacts),
            value: currents[i],
        });
    }
    Ok(currents.len() / n_contacts)
}

/// Checks a slot duration theta (s); shared by every backend's spec.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `theta` outside 1e-12 s ..= 1e-7 s.
pub fn validate_theta(theta: f64) -> Result<()> {
    if theta.is_finite() && (1e-12..=1e-7).contains(&theta) {
        Ok(())
    } else {
        Err(Error::invalid("theta", theta, "1e-12 s <= theta <= 1e-7 s"))
    }
}

// Devices move into node threads.
const _: fn() = || {
    fn assert_send<T: Send + ?Sized>() {}
    assert_send::<Box<dyn Device>>();
};
