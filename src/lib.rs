//! swrc: a streaming spin-wave reservoir emulator.
pub mod error;
pub mod linalg;
pub mod plot;
pub mod reservoir;
pub mod tasks;

pub use error::{Error, Result};
