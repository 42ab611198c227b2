//! ROS 2 face of the emulator (DESIGN §6): the `--ros-args`
//! parser, the DDS context (loopback by default), the device, readout and source nodes and
//! the YAML launcher.
pub mod args;
pub mod device_node;
pub mod launch_file;
pub mod launcher;
pub mod node;
pub mod pairing;
pub mod params;
pub mod readout_core;
pub mod readout_node;
pub mod recorder_node;
pub mod replay;
pub mod source_node;
