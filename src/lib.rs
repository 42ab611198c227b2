//! swrc: a streaming spin-wave reservoir emulator.
pub mod bench;
pub mod cli;
pub mod config;
pub mod device;
pub mod error;
pub mod fuzz;
pub mod geometry;
pub mod input_file;
pub mod kernel;
pub mod linalg;
pub mod micromag;
pub mod physics;
pub mod plot;
pub mod protocol;
pub mod recording;
pub mod reservoir;
pub mod response;
pub mod ros;
pub mod sweep;
pub mod tasks;
pub mod validation;

pub use error::{Error, Result};
