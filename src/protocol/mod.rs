//! The reservoir protocol (DESIGN §3), defined once for every driver: `swrc run`
//! ([`crate::tasks`]), the readout node (through [`messages`]) and `swrc eval`.
//!
//! * encoder: masks, time multiplexing and input scaling ([`Encoder`], [`InputScale`]);
//! * feature map: device states to feature rows ([`FeatureKind`]);
//! * [`schedule`]: burn-in / train / test blocks, or Lorenz episodes (teacher forcing, then
//!   closed loop);
//! * [`trainer`]: readouts fitted at once ([`trainer::Fit`]) or row by row
//!   ([`trainer::PartialFit`]);
//! * [`scoring`]: the Lorenz valid prediction time (NRMSE, MC and IPC: [`crate::tasks`]);
//! * [`stream`]: the state machine that runs them over a message stream ([`Protocol`]),
//!   with its plain data in [`data`]; [`local`] runs it against an in-process device.
//!
//! `swrc run narma10` and `swrc run lorenz` run the state machine through [`local`]; MC and
//! IPC drive the same encoder and schedule in batch (the whole series at once, where a
//! device has a faster open-loop path).
pub mod data;
pub mod local;
pub mod messages;
pub mod schedule;
pub mod scoring;
pub mod stream;
pub mod trainer;

pub use crate::reservoir::encoder::{Encoder, InputScale};
pub use crate::reservoir::features::FeatureKind;
pub use data::{Mode, OnGap, Output, ReadoutReport, Status, Task};
pub use schedule::{Phase, Schedule};
pub use stream::Protocol;
