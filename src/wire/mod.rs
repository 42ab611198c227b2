//! What crosses the wire and what a recording holds, below both the DDS nodes and the
//! recorder: the message mirrors of `msgs/` ([`msgs`]) and the depths of the streams.
pub mod msgs;

/// Keep-last depth of the data topics. Producers never run more than
/// [`FLOW_WINDOW`] messages ahead of their consumer, so a reliable writer with this
/// history never overwrites an unacknowledged sample (FINDINGS risk 5).
pub const STREAM_DEPTH: usize = 1024;

/// Largest number of messages a producer keeps in flight before it waits for the
/// consumer's progress (credit-based flow control).
pub const FLOW_WINDOW: u64 = 512;

pub mod latency;
