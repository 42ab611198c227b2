//! The kernel subsystem's errors: an `.npz` or kernel file that does not read, and calibration.

/// A kernel file that cannot be read, written or used as asked.
#[derive(Debug, thiserror::Error)]
pub enum KernelError {
    /// A kernel file (or another `.npz` archive) that does not read or check.
    #[error("{what}: {problem}")]
    File {
        /// The file, as named in messages (`kernel file PATH`).
        what: String,
        /// What is wrong with it.
        problem: FileProblem,
    },
    /// A calibration job whose simulation failed.
    #[error("numerical failure in calibrate: {job}: {source}")]
    Job {
        /// The job (`source-3`, `linearity-2e0jc`, ...).
        job: String,
        /// The simulation's error.
        source: Box<crate::Error>,
    },
    /// A calibration job that ended without a result (its worker stopped first).
    #[error("numerical failure in calibrate: a job left no result")]
    NoResult,
}

/// What is wrong with an `.npz` archive or the kernel file it holds.
#[derive(Debug, thiserror::Error)]
pub enum FileProblem {
    /// No zip end-of-central-directory record.
    #[error("no zip end-of-directory record: not an .npz file")]
    NoZipEnd,
    /// A central directory entry, at this byte offset, cut short or without its signature.
    #[error("damaged zip central directory")]
    CentralDirectory(usize),
    /// A member name, at this byte offset, cut short or not UTF-8.
    #[error("damaged zip member name")]
    MemberName(usize),
    /// A deflated (or otherwise compressed) member.
    #[error(
        "member {member} is compressed (method {method}): expected stored members, as numpy.savez writes (not savez_compressed)"
    )]
    Compressed {
        /// The member's file name.
        member: String,
        /// Its zip compression method.
        method: usize,
    },
    /// A local file header that is cut short or lacks its signature.
    #[error("damaged local header of {member}")]
    LocalHeader {
        /// The member's file name.
        member: String,
        /// Byte offset of the header.
        offset: usize,
    },
    /// A member whose data runs past the end of the archive.
    #[error("member {member} runs past the end of the file")]
    PastEnd {
        /// The member's file name.
        member: String,
        /// Byte offset of its data.
        offset: usize,
    },
    /// A member (this file name) whose CRC-32 differs from the central directory's.
    #[error("member {0} fails its CRC-32 check")]
    Crc(String),
    /// A member that is not an `.npy` array of float64 or a 0-d unicode string.
    #[error("member {member}: {reason}")]
    Npy {
        /// The member's file name.
        member: String,
        /// What is wrong with it.
        reason: String,
    },
    /// This member (without `.npy`), which the kernel file needs, is absent.
    #[error("has no member {0}.npy")]
    NoMember(&'static str),
    /// A member of the other dtype.
    #[error("{member} is not {expected}")]
    WrongType {
        /// The member (`spec.npy`, `m0`, `step`).
        member: &'static str,
        /// The dtype it must have.
        expected: &'static str,
    },
    /// A `spec` that does not parse as the kernel file's JSON.
    #[error("spec JSON: {0}")]
    SpecJson(#[source] serde_json::Error),
    /// A `spec` of another format.
    #[error("format {found:?}: expected {expected:?}")]
    Format {
        /// The file's format.
        found: String,
        /// This version's.
        expected: &'static str,
    },
    /// NaN or infinity in `m0` or `step`.
    #[error("{member} has a non-finite value at flat index {index}")]
    NonFinite {
        /// The member.
        member: &'static str,
        /// Flat (C order) index of the first such value.
        index: usize,
    },
    /// A member whose shape disagrees with the spec's `Np` and `T`.
    #[error("{member} has shape {shape:?}: expected {expected:?} (Np {np}, T {t})")]
    Shape {
        /// The member.
        member: &'static str,
        /// Its shape.
        shape: Vec<usize>,
        /// The shape the spec implies.
        expected: Vec<usize>,
        /// The spec's contact count.
        np: usize,
        /// The spec's sample count.
        t: usize,
    },
    /// A spec with no contact or no sample.
    #[error("Np and T must be at least 1")]
    Empty,
    /// Data whose SHA-256 differs from the spec's `content_hash`.
    #[error(
        "content hash {computed} does not match the recorded {recorded}: the data was changed or damaged"
    )]
    Hash {
        /// The hash of the data read.
        computed: String,
        /// The hash the spec records.
        recorded: String,
    },
    /// A sampling interval (s) that is not a positive number.
    #[error("sample_dt {0}: expected > 0")]
    SampleDt(f64),
}

impl FileProblem {
    /// The crate's error for this problem in the file `what` names (`kernel file PATH`).
    pub fn of(self, what: &str) -> crate::Error {
        let (what, problem) = (what.to_string(), self);
        KernelError::File { what, problem }.into()
    }
}
