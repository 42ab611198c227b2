//! MCAP recordings in the ROS 2 profile (DESIGN §6): the writer the recorder node uses,
//! a reader that checks what it reads (and says what it could read of a damaged file),
//! recovery of a file cut short, and offline evaluation straight from a recording.
//!
//! Files follow rosbag2's MCAP storage: profile `ros2`, schemas `ros2msg` (the .msg text
//! with its dependencies appended), messages `cdr` with the 4-byte encapsulation header,
//! `log_time` (receive) and `publish_time` (send) in ns since the Unix epoch, zstd chunks,
//! message and chunk indexes, statistics, and `offered_qos_profiles` channel metadata.

#[cfg(feature = "ros")]
pub mod eval;
pub mod reader;
pub mod types;
pub mod writer;

pub use reader::{Recorded, Recording, RecordingInfo, ScanReport};
pub use types::{AnyMessage, MessageType};
pub use writer::{McapRecorder, RecordOptions};

/// Name of the MCAP metadata record holding the run configuration of the recorded graph.
pub const RUN_METADATA: &str = "swrc_run";
