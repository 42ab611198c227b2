//! Benchmark tasks and their metrics.
pub mod capacity;
pub mod lorenz_system;
pub mod metrics;
pub mod narma;
pub mod stats;
