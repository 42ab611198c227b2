//! Helpers shared by the launch tests.

use std::path::PathBuf;

use crate::Result;

/// A unique temporary file holding `text`.
pub(super) fn temp_file(tag: &str, text: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let path = std::env::temp_dir().join(format!(
        "swrc-args-test-{}-{}-{tag}.yaml",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&path, text).unwrap();
    path
}

/// The message of an error result.
pub(crate) fn err_text<T: std::fmt::Debug>(r: Result<T>) -> String {
    r.unwrap_err().to_string()
}
