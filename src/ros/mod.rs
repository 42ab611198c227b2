//! ROS 2 face of the emulator (DESIGN §6): the DDS context (loopback by default), the
//! device, readout, source and recorder nodes and replay; the `--ros-args` parser and the
//! YAML launcher are in `crate::launch`.
pub mod device_node;
pub mod node;
pub mod pairing;
pub mod params;
pub mod raw;
pub mod readout_node;
pub mod recorder_node;
pub mod replay;
pub mod source_node;
