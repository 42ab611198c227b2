//! swrc: a streaming spin-wave reservoir emulator.
//!
//! A spin-wave film with Np point contacts is a physical reservoir: currents injected at
//! the contacts excite spin waves, and the magnetisation under each contact, read at the
//! end of every time slot theta, is the reservoir state. The crate emulates such a device
//! (a response-function model, calibrated kernel files, or direct micromagnetics), drives
//! it with masked, time-multiplexed inputs, trains linear readouts and scores them on
//! NARMA10, memory capacity, information processing capacity and Lorenz forecasting. The
//! same protocol runs offline ([`tasks`]), as ROS 2 nodes (feature `ros`) and on MCAP
//! recordings ([`recording`]).
//!
//! Layers, lowest first (docs/ARCHITECTURE.md; a module imports only its own layer and
//! those below):
//!
//! 1. foundation: [`error`], [`sys`], [`progress`], [`physics`], [`geometry`], [`linalg`],
//!    [`input_file`], [`wire`];
//! 2. models: [`device`] (the [`device::Device`] trait), [`response`], [`micromag`],
//!    [`kernel`], [`reservoir`];
//! 3. experiments: [`config`], [`protocol`] (encoder, schedule, trainers, scoring),
//!    [`tasks`], [`validation`];
//! 4. outputs: [`recording`], [`output`] (tables, snapshots, feature files, input series)
//!    and `plot` (feature `plot`);
//! 5. middleware: `ros` (feature `ros`) and [`launch`];
//! 6. application: the `swrc` command (and, beside the crate, the fuzz harness in `fuzz/`).
//!
//! A device takes currents `[slot][contact]` in A/m^2 and returns m per contact at the end
//! of each slot:
//!
//! ```
//! use swrc::config::RunConfig;
//! use swrc::device::{ContactStates, Device};
//! use swrc::response::device::ResponseDevice;
//!
//! let cfg = RunConfig { np: 4, ..Default::default() };
//! let mut device = ResponseDevice::new(cfg.response_spec()?)?;
//! let (mut m, mut m2) = (ContactStates::new(4), ContactStates::new(4));
//!
//! // Three slots with a pulse on contact 0 in the first; then the same, twice as strong.
//! let mut currents = vec![0.0; 3 * 4];
//! currents[0] = 0.1 * cfg.current_per_input();
//! device.process(&currents, &mut m)?;
//! device.reset();
//! currents[0] *= 2.0;
//! device.process(&currents, &mut m2)?;
//! assert_eq!(m.n_slots(), 3);
//! // The pulse tilts m under contact 0 away from e_z, and the model is linear in the
//! // in-plane components: twice the current, twice the tilt.
//! assert!(m.mx[0].abs() > 1e-9);
//! for (a, b) in m.mx.iter().zip(&m2.mx) {
//!     assert!((2.0 * a - b).abs() <= 1e-9 * b.abs().max(1e-12));
//! }
//! // A segment that is not whole slots is refused.
//! assert!(device.process(&[0.0; 3], &mut m).is_err());
//! # Ok::<(), swrc::Error>(())
//! ```
//!
//! `examples/reservoir_basics.rs` adds masks and a readout on top of this (NARMA10 in
//! about twenty lines); `examples/custom_device.rs` plugs a device of one's own into the
//! library's NARMA10 run ([`tasks::experiment::run_narma10_with`]).
#![warn(missing_docs)]
pub mod config;
pub mod device;
pub mod error;
pub mod geometry;
pub mod input_file;
pub mod kernel;
pub mod launch;
pub mod linalg;
pub mod micromag;
mod named;
pub mod output;
pub mod physics;
#[cfg(feature = "plot")]
pub mod plot;
pub mod progress;
pub mod protocol;
pub mod recording;
pub mod reservoir;
pub mod response;
#[cfg(feature = "ros")]
pub mod ros;
pub mod sys;
pub mod tasks;
pub mod validation;
pub mod wire;

pub use error::{Error, Result};
