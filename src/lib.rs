//! swrc: a streaming spin-wave reservoir emulator.
pub mod error;
pub mod geometry;
pub mod linalg;
pub mod physics;
pub mod plot;
pub mod reservoir;
pub mod response;
pub mod tasks;

pub use error::{Error, Result};
