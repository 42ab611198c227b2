//! Benchmark tasks and their metrics.
pub mod capacity;
pub mod experiment;
pub mod lorenz;
pub mod lorenz_system;
pub mod metrics;
pub mod narma;
pub mod stats;
