// ROS 2 launch and `--ros-args` have no Rust implementation; this layer is one, without ROS 2.
//! Starting ROS 2 nodes the way ROS 2 does, without a ROS 2 install: the `--ros-args` command
//! line of a node ([`ros_args`]), the YAML launch schema evaluated into processes and their
//! argv ([`schema`], with its substitutions and `$(eval)` expressions), and running a launch
//! ([`run`]).
//!
//! This layer sits below the DDS nodes of `ros`: the nodes import it, it imports nothing from
//! them.

mod expr;
pub mod ros_args;
pub mod run;
pub mod schema;
mod subst;
