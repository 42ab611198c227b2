//! The reservoir protocol: masks, multiplexing, features and readouts.
pub mod readout;
