//! Progress of long library calls (an LLG run, a calibration, a sweep), reported to the
//! observer an application installs; the library itself never draws or prints it.
//!
//! A call that reports progress opens a [`Task`] with [`start`]; without an observer
//! (the default) every report is a no-op.
//!
//! ```
//! use std::sync::{Arc, Mutex};
//! use swrc::progress::{Observer, Task, TaskSpec};
//!
//! struct Count(Arc<Mutex<u64>>);
//! impl Task for Count {
//!     fn set_position(&self, done: u64) { *self.0.lock().unwrap() = done; }
//! }
//! struct Obs(Arc<Mutex<u64>>);
//! impl Observer for Obs {
//!     fn start(&self, _spec: &TaskSpec) -> Box<dyn Task> { Box::new(Count(self.0.clone())) }
//! }
//! let seen = Arc::new(Mutex::new(0));
//! swrc::progress::set_observer(Some(Arc::new(Obs(seen.clone()))));
//! let task = swrc::progress::start(TaskSpec::new("demo", "items", 10));
//! task.set_position(7);
//! assert_eq!(*seen.lock().unwrap(), 7);
//! swrc::progress::set_observer(None);
//! ```

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};

/// What a task is: who reports it (`"llg"`, `"calibrate"`), the unit of its count and
/// the planned total.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    /// Short name of the reporting stage, e.g. `"llg"`.
    pub label: String,
    /// What is counted, e.g. `"input steps"`.
    pub unit: String,
    /// Planned total count.
    pub total: u64,
    /// Show the count as a share of `total` (the total is an upper bound that may shrink).
    pub as_percent: bool,
    /// Without a terminal, still report now and then (for runs of hours).
    pub lines_without_terminal: bool,
    /// Draw nothing while stdout is piped (the result there is read by a program).
    pub quiet_when_piped: bool,
}

impl TaskSpec {
    /// A task counting `total` items of `unit`.
    pub fn new(label: &str, unit: &str, total: u64) -> Self {
        TaskSpec {
            label: label.to_string(),
            unit: unit.to_string(),
            total,
            as_percent: false,
            lines_without_terminal: false,
            quiet_when_piped: false,
        }
    }
}

/// One running task. Every method has a no-op default.
pub trait Task: Send + Sync {
    /// `done` items finished so far.
    fn set_position(&self, done: u64) {
        let _ = done;
    }
    /// The planned total changed.
    fn set_total(&self, total: u64) {
        let _ = total;
    }
    /// A line worth keeping (a finished stage, a reused result).
    fn note(&self, line: &str) {
        let _ = line;
    }
    /// The task ended (also called on drop of a [`Handle`]).
    fn finish(&self) {}
}

/// Renders tasks: one [`Task`] per [`start`].
pub trait Observer: Send + Sync {
    /// A new task begins.
    fn start(&self, spec: &TaskSpec) -> Box<dyn Task>;
    /// A line for the user outside any task: a warning, a note on the settings or the cost.
    fn notice(&self, line: &str) {
        let _ = line;
    }
}

static OBSERVER: RwLock<Option<Arc<dyn Observer>>> = RwLock::new(None);

/// Installs the process-wide observer (`None`: report nothing).
pub fn set_observer(observer: Option<Arc<dyn Observer>>) {
    if let Ok(mut o) = OBSERVER.write() {
        *o = observer;
    }
}

/// A task of the installed observer; counts are kept here so callers can add to them.
pub struct Handle {
    task: Option<Box<dyn Task>>,
    done: AtomicU64,
}

impl Handle {
    /// A handle that reports nothing.
    pub fn hidden() -> Self {
        Handle {
            task: None,
            done: Default::default(),
        }
    }

    /// Adds `n` finished items.
    pub fn inc(&self, n: u64) {
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        if let Some(t) = &self.task {
            t.set_position(done);
        }
    }

    /// Sets the finished count.
    pub fn set_position(&self, done: u64) {
        self.done.store(done, Ordering::Relaxed);
        if let Some(t) = &self.task {
            t.set_position(done);
        }
    }

    /// The planned total changed.
    pub fn set_total(&self, total: u64) {
        if let Some(t) = &self.task {
            t.set_total(total);
        }
    }

    /// Passes a line to the observer.
    pub fn note(&self, line: &str) {
        if let Some(t) = &self.task {
            t.note(line);
        }
    }
}

impl Drop for Handle {
    fn drop(&mut self) {
        if let Some(t) = &self.task {
            t.finish();
        }
    }
}

fn observer() -> Option<Arc<dyn Observer>> {
    OBSERVER.read().ok().and_then(|o| o.clone())
}

/// Passes a notice to the installed observer (nothing without one: the library does not
/// print).
pub fn notice(line: &str) {
    if let Some(o) = observer() {
        o.notice(line);
    }
}

/// Starts a task on the installed observer (a hidden handle without one).
pub fn start(spec: TaskSpec) -> Handle {
    Handle {
        task: observer().map(|o| o.start(&spec)),
        done: Default::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    struct Notices(Arc<Mutex<Vec<String>>>);

    impl Observer for Notices {
        fn start(&self, _spec: &TaskSpec) -> Box<dyn Task> {
            struct Quiet;
            impl Task for Quiet {}
            Box::new(Quiet)
        }
        fn notice(&self, line: &str) {
            self.0.lock().unwrap().push(line.to_string());
        }
    }

    #[test]
    fn notices_reach_the_observer_and_nothing_else() {
        notice("before any observer: dropped");
        let seen = Arc::new(Mutex::new(Vec::new()));
        set_observer(Some(Arc::new(Notices(seen.clone()))));
        notice("history capped");
        set_observer(None);
        notice("after: dropped");
        let seen = seen.lock().unwrap();
        assert!(seen.iter().any(|l| l == "history capped"), "{seen:?}");
        assert!(!seen.iter().any(|l| l.contains("dropped")), "{seen:?}");
    }
}
