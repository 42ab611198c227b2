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

use std::cell::RefCell;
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
    /// Items finished before the task started (a resumed run): they count towards the
    /// total but not towards the rate.
    pub done_before: u64,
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
            done_before: 0,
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

    /// The finished count.
    pub fn position(&self) -> u64 {
        self.done.load(Ordering::Relaxed)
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

/// What a run plans for one counted task over many calls: `steps` in all, done by
/// `parts` workers one after another (the devices of a Lorenz run, one per trajectory),
/// `steps / parts` each. `steps` = 0: unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunPlan {
    /// Planned count of the whole run (0: unknown).
    pub steps: u64,
    /// Workers that share the count, one after another (at least 1).
    pub parts: u64,
}

impl Default for RunPlan {
    fn default() -> Self {
        RunPlan { steps: 0, parts: 1 }
    }
}

impl RunPlan {
    /// A plan of `steps` for one worker.
    pub fn single(steps: u64) -> Self {
        RunPlan { steps, parts: 1 }
    }

    /// Whether the plan is known.
    pub fn is_known(&self) -> bool {
        self.steps > 0
    }

    /// One worker's share.
    pub fn share(&self) -> u64 {
        self.steps / self.parts.max(1)
    }
}

thread_local! {
    /// The task of a plan with several parts, open between its workers on this thread.
    static OPEN_RUN: RefCell<Option<(TaskSpec, Arc<Handle>)>> = const { RefCell::new(None) };
}

/// One worker's view of a run's task ([`RunPlan`]): the first worker opens it, the later
/// ones on the same thread continue its count, so a run of several devices shows one task.
pub struct RunTask {
    handle: Arc<Handle>,
    plan: RunPlan,
    /// Items this worker finished (including those it started with).
    mine: u64,
}

impl RunTask {
    /// A task that reports nothing.
    pub fn hidden() -> Self {
        RunTask {
            handle: Arc::new(Handle::hidden()),
            plan: RunPlan::default(),
            mine: 0,
        }
    }

    /// Opens `spec` (its total is the plan's) for a worker that already finished `done`
    /// items (a restored state). With several parts it continues this thread's open task
    /// of the same spec when the earlier workers finished whole shares of it.
    pub fn start(mut spec: TaskSpec, plan: RunPlan, done: u64) -> Self {
        if plan.is_known() {
            spec.total = plan.steps;
        }
        let share = plan.share().max(1);
        let open = (plan.parts > 1)
            .then(|| {
                OPEN_RUN.with_borrow(|open| match open {
                    Some((s, h))
                        if *s == spec
                            && h.position() < spec.total
                            && h.position().is_multiple_of(share) =>
                    {
                        Some(h.clone())
                    }
                    _ => None,
                })
            })
            .flatten();
        let handle = match open {
            Some(h) => {
                h.inc(done);
                h
            }
            None => {
                let h = Arc::new(start(TaskSpec {
                    done_before: done,
                    ..spec.clone()
                }));
                if done > 0 {
                    h.set_position(done);
                }
                if plan.parts > 1 {
                    // Replacing a stale task of an earlier run ends it.
                    OPEN_RUN.set(Some((spec, h.clone())));
                }
                h
            }
        };
        RunTask {
            handle,
            plan,
            mine: done,
        }
    }

    /// The task's finished count (of every worker that shared it).
    pub fn position(&self) -> u64 {
        self.handle.position()
    }

    /// Adds `n` finished items.
    pub fn inc(&mut self, n: u64) {
        self.handle.inc(n);
        self.mine += n;
        if self.plan.parts > 1 && self.handle.position() >= self.plan.steps {
            self.close();
        }
    }

    /// Leaves this thread's open task if it is this one, so that it ends with its last
    /// worker.
    fn close(&self) {
        // The thread-local is gone only while the thread exits.
        let _ = OPEN_RUN.try_with(|open| {
            let mut open = open.borrow_mut();
            if open
                .as_ref()
                .is_some_and(|(_, h)| Arc::ptr_eq(h, &self.handle))
            {
                *open = None;
            }
        });
    }
}

impl Drop for RunTask {
    fn drop(&mut self) {
        // A worker that stops short of its share failed: no later worker continues it.
        if self.plan.parts > 1 && self.mine != self.plan.share() {
            self.close();
        }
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

    /// Without an observer the counts are still kept: the run's workers share one.
    #[test]
    fn the_workers_of_a_run_continue_one_task() {
        let spec = TaskSpec::new("llg", "input steps", 0);
        let plan = RunPlan { steps: 6, parts: 2 };
        let mut first = RunTask::start(spec.clone(), plan, 0);
        first.inc(3);
        let handle = first.handle.clone();
        drop(first);
        let mut second = RunTask::start(spec.clone(), plan, 0);
        assert!(Arc::ptr_eq(&second.handle, &handle));
        second.inc(3);
        assert_eq!(handle.position(), 6);
        // The plan is done: the next run starts over.
        let third = RunTask::start(spec.clone(), plan, 1);
        assert!(!Arc::ptr_eq(&third.handle, &handle));
        assert_eq!(third.handle.position(), 1);
        drop(third);
        // A worker that stops short of its share is not continued.
        let mut short = RunTask::start(spec.clone(), plan, 0);
        short.inc(2);
        let h = short.handle.clone();
        drop(short);
        let next = RunTask::start(spec.clone(), plan, 0);
        assert!(!Arc::ptr_eq(&next.handle, &h));
        // One part: never shared.
        let single = RunTask::start(spec.clone(), RunPlan::single(4), 0);
        let other = RunTask::start(spec, RunPlan::single(4), 0);
        assert!(!Arc::ptr_eq(&single.handle, &other.handle));
        assert_eq!(single.handle.position(), 0);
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
