//! The reservoir protocol (DESIGN §3), defined once for every driver: `swrc run`
//! ([`crate::tasks`]), the readout node (`ros::readout_core`) and `swrc eval`.
//!
//! * encoder: masks, time multiplexing and input scaling ([`Encoder`], [`InputScale`]);
//! * feature map: device states to feature rows ([`FeatureKind`]);
//! * [`schedule`]: burn-in / train / test blocks, or Lorenz episodes (teacher forcing, then
//!   closed loop);
//! * [`trainer`]: readouts fitted at once ([`trainer::Fit`]) or row by row
//!   ([`trainer::PartialFit`]);
//! * [`scoring`]: NRMSE, MC, IPC and the Lorenz valid prediction time;
//! * [`stream`]: the state machine that runs them over a message stream ([`Protocol`]),
//!   with its plain data in [`data`].
//!
//! The offline tasks drive the same pieces in batch (whole series at once where a device
//! has a faster open-loop path); the state machine is what a streaming driver feeds.
pub mod data;
pub mod schedule;
pub mod scoring;
pub mod stream;
pub mod trainer;

pub use crate::reservoir::encoder::{Encoder, InputScale};
pub use crate::reservoir::features::FeatureKind;
pub use data::{Mode, OnGap, Output, ReadoutReport, Status, Task};
pub use schedule::{Phase, Schedule};
pub use stream::Protocol;
