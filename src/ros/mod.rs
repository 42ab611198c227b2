//! ROS 2 face of the emulator (DESIGN §6): message mirrors of `msgs/`, the DDS context
//! (loopback by default), the device, readout and source nodes; the `--ros-args` parser and
//! the YAML launcher are in `crate::launch`.
pub mod device_node;
pub mod msgs;
pub mod node;
pub mod pairing;
pub mod params;
pub mod pipeline_bench;
pub mod readout_core;
pub mod readout_node;
pub mod record_bench;
pub mod recorder_node;
pub mod replay;
pub mod source_node;
