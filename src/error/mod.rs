//! The crate's one error type. Variants carry the field, the value and what is allowed,
//! so that a message tells the user what to change.

pub mod kernel;
pub mod launch;
pub mod recording;

pub use kernel::KernelError;
pub use launch::LaunchError;
pub use recording::RecordingError;

/// Errors returned by every fallible function of the crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter or config value outside its allowed range.
    #[error("invalid {field} = {value}: expected {allowed}")]
    InvalidParameter {
        /// The parameter's name, as on the command line or in the config.
        field: String,
        /// The value given, as text.
        value: String,
        /// What the parameter accepts.
        allowed: String,
    },
    /// An array of the wrong length or shape.
    #[error("wrong shape for {what}: expected {expected}, got {got}")]
    Shape {
        /// The array's name.
        what: String,
        /// The shape or length it must have.
        expected: String,
        /// The shape or length it has.
        got: String,
    },
    /// NaN or infinity where a finite number is required.
    #[error("non-finite value in {what} at {index}: {value}")]
    NonFinite {
        /// The array or quantity holding the value.
        what: String,
        /// Where in it the value sits (an index, a step, a time).
        index: String,
        /// The offending value.
        value: f64,
    },
    /// A numerical method failed (no convergence, singular system, ...).
    #[error("numerical failure in {what}: {detail}")]
    Numerical {
        /// The computation that failed.
        what: String,
        /// How it failed.
        detail: String,
    },
    /// A config file that cannot be parsed or has unknown keys.
    #[error("config {}: {detail}", path.display())]
    Config {
        /// The config file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// An I/O error on a named path.
    #[error("I/O error on {}: {source}", path.display())]
    Io {
        /// The file or directory the operation was on.
        path: std::path::PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A DDS / ROS 2 middleware operation failed (participant, topic, publish, ...).
    #[error("middleware {what}: {detail}")]
    Middleware {
        /// The middleware operation that failed.
        what: String,
        /// The middleware's error, as text.
        detail: String,
    },
    /// A launch file, recording or message stream that cannot be used as given.
    #[error("{what}: {detail}")]
    Format {
        /// The input that cannot be used, with where in it when known.
        what: String,
        /// What is wrong with it.
        detail: String,
    },
    /// A recording that cannot be read or written as asked.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A launch file, launch argument or `--ros-args` that cannot be used as given.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// A kernel file that cannot be read, written or used as asked.
    #[error(transparent)]
    Kernel(#[from] KernelError),
    /// A value that cannot be written or read as JSON.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Plot rendering failed.
    #[error("plot {path}: {detail}")]
    Plot {
        /// The image file being drawn.
        path: String,
        /// The renderer's error, as text.
        detail: String,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(field: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        Error::InvalidParameter {
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// Shorthand for [`Error::Shape`].
    pub fn shape(
        what: &str,
        expected: impl std::fmt::Display,
        got: impl std::fmt::Display,
    ) -> Self {
        Error::Shape {
            what: what.to_string(),
            expected: expected.to_string(),
            got: got.to_string(),
        }
    }

    /// Shorthand for [`Error::Middleware`].
    pub fn middleware(what: &str, detail: impl std::fmt::Display) -> Self {
        Error::Middleware {
            what: what.to_string(),
            detail: detail.to_string(),
        }
    }

    /// Shorthand for [`Error::Format`].
    pub fn format(what: &str, detail: impl std::fmt::Display) -> Self {
        Error::Format {
            what: what.to_string(),
            detail: detail.to_string(),
        }
    }

    /// Shorthand for [`Error::Numerical`].
    pub fn numerical(what: &str, detail: impl std::fmt::Display) -> Self {
        Error::Numerical {
            what: what.to_string(),
            detail: detail.to_string(),
        }
    }
}

// Errors cross threads (sweeps run on a pool).
const _: fn() = || {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Error>();
};
