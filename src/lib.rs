//! swrc: a streaming spin-wave reservoir emulator.
#![warn(missing_docs)]
pub mod config;
pub mod device;
pub mod error;
#[cfg(feature = "ros")]
pub mod fuzz;
pub mod geometry;
pub mod input_file;
pub mod kernel;
pub mod launch;
pub mod linalg;
pub mod micromag;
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
