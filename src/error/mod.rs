//! The crate's one error type. Variants carry the field, the value and what is allowed,
//! so that a message tells the user what to change.

pub mod kernel;
pub mod launch;
pub mod recording;

pub use kernel::KernelError;
pub use launch::LaunchError;
pub use recording::RecordingError;

use std::fmt;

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

/// A quantity as messages write it: in scientific notation where a plain decimal is hard to
/// read (non-zero magnitudes below 1e-3 or from 1e6 on: `-1e-10`, `3e-8`, `2.5e6`), plainly
/// otherwise (`0.25`, `300`). A precision (`{:.3}`) applies to either form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Si(pub f64);

impl fmt::Display for Si {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        let scientific = v.is_finite() && v != 0.0 && !(1e-3..1e6).contains(&v.abs());
        match (scientific, f.precision()) {
            (true, Some(p)) => write!(f, "{v:.p$e}"),
            (true, None) => write!(f, "{v:e}"),
            (false, Some(p)) => write!(f, "{v:.p$}"),
            (false, None) => write!(f, "{v}"),
        }
    }
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Shorthand for [`Error::InvalidParameter`]; a real number is written as [`Si`] writes
    /// it (`theta = -1e-10`), anything else as its `Display` does.
    pub fn invalid<T: fmt::Display>(field: &str, value: T, allowed: &str) -> Self {
        let mut text = value.to_string();
        // Without specialisation only the type's name tells a real number from other values;
        // its `Display` text reads back to the same number.
        if matches!(
            std::any::type_name::<T>().trim_start_matches('&'),
            "f64" | "f32"
        ) && let Ok(v) = text.parse::<f64>()
        {
            text = Si(v).to_string();
        }
        Error::InvalidParameter {
            field: field.to_string(),
            value: text,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn real_numbers_are_scientific_only_where_a_decimal_is_hard_to_read() {
        for (v, text) in [
            (-1e-10, "-1e-10"),
            (3e-8, "3e-8"),
            (2.5e6, "2.5e6"),
            (1e-3, "0.001"),
            (0.25, "0.25"),
            (999_999.0, "999999"),
            (0.0, "0"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(Si(v).to_string(), text);
        }
        assert_eq!(format!("{:.2}", Si(1.2345e-9)), "1.23e-9");
        let text = |e: Error| e.to_string();
        assert_eq!(
            text(Error::invalid("theta", -1e-10, "1e-12 s <= theta")),
            "invalid theta = -1e-10: expected 1e-12 s <= theta"
        );
        let r0: &f64 = &3e-8;
        assert!(text(Error::invalid("r0", r0, "")).contains("r0 = 3e-8"));
        // Counts and text keep their form, however large or small.
        assert!(text(Error::invalid("steps", 10_000_000_usize, "")).contains("= 10000000"));
        assert!(text(Error::invalid("theta", "0.0000000001", "")).contains("= 0.0000000001"));
    }
}
