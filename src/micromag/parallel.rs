//! Threads for the step loop: a small persistent pool that runs one parallel section
//! (the demag FFT stages, the exchange and torque loops) on borrowed data.
//!
//! A section splits its buffers into disjoint parts (`split_at_mut`), hands one part to
//! each thread and returns when all are done. Workers are spawned once, when the thread
//! count is set, and wait on a condition variable between sections, so a section costs
//! a wake-up of a few microseconds and allocates nothing (`std::thread::scope` would
//! spawn threads per section: tens of microseconds each, with allocations, against a
//! field evaluation of ~1.5 ms). Every element is computed by the same operations in
//! the same order whatever the split, so results do not depend on the thread count.

use crate::{Error, Result};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

/// The largest thread count of [`Threads::new`].
pub const MAX_THREADS: usize = 32;

/// A thread count for the solver's parallel sections, with its workers (`count - 1`
/// pool threads; the calling thread does the first part). Cloning shares the workers.
#[derive(Clone, Default)]
pub struct Threads {
    pool: Option<Arc<Pool>>,
}

impl std::fmt::Debug for Threads {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Threads({})", self.count())
    }
}

impl PartialEq for Threads {
    /// Equal thread counts (the workers are a resource, not a setting).
    fn eq(&self, other: &Self) -> bool {
        self.count() == other.count()
    }
}

impl Threads {
    /// One thread: sections run inline on the caller.
    pub fn single() -> Self {
        Threads { pool: None }
    }

    /// `n` threads: spawns `n - 1` workers.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `threads` unless `1 <= n <=`
    /// [`MAX_THREADS`]; [`Error::Numerical`] when a worker cannot be spawned.
    pub fn new(n: usize) -> Result<Self> {
        if !(1..=MAX_THREADS).contains(&n) {
            return Err(Error::invalid(
                "threads",
                n,
                &format!("1 <= threads <= {MAX_THREADS}"),
            ));
        }
        if n == 1 {
            return Ok(Self::single());
        }
        Ok(Threads {
            pool: Some(Arc::new(Pool::new(n)?)),
        })
    }

    /// The number of threads (1 without workers).
    pub fn count(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.workers.len() + 1)
    }

    /// Runs `job` on every part, each part on its own thread (the first on the caller),
    /// and returns when all are done. With one thread the parts run in order on the
    /// caller.
    ///
    /// # Panics
    /// When there are more parts than threads, and (after all parts finished) when a
    /// job panicked. Must not be called from inside a job of the same pool.
    pub fn for_each<P: Send>(&self, parts: impl IntoIterator<Item = P>, job: impl Fn(P) + Sync) {
        let Some(pool) = &self.pool else {
            parts.into_iter().for_each(job);
            return;
        };
        let mut slots: [Mutex<Option<P>>; MAX_THREADS] = std::array::from_fn(|_| Mutex::new(None));
        for (k, p) in parts.into_iter().enumerate() {
            assert!(
                k < self.count(),
                "parallel section: more parts than threads"
            );
            *slots[k].get_mut().unwrap_or_else(|e| e.into_inner()) = Some(p);
        }
        pool.run(&|t| {
            let part = lock(&slots[t]).take();
            if let Some(p) = part {
                job(p);
            }
        });
    }
}

/// The contiguous range of part `t` of `len` items split into `n` near-equal parts.
pub fn part(len: usize, n: usize, t: usize) -> std::ops::Range<usize> {
    len * t / n..len * (t + 1) / n
}

/// Splits three buffers of `len` units of `unit` items each into the `n` parts of
/// [`part`]: yields each part's unit range and its three sub-slices.
pub fn split3<T>(
    bufs: [&mut [T]; 3],
    unit: usize,
    len: usize,
    n: usize,
) -> impl Iterator<Item = (std::ops::Range<usize>, [&mut [T]; 3])> {
    let mut rest = bufs;
    (0..n).map(move |t| {
        let r = part(len, n, t);
        let take = (r.end - r.start) * unit;
        let mine = rest.each_mut().map(|b| {
            let (head, tail) = std::mem::take(b).split_at_mut(take);
            *b = tail;
            head
        });
        (r, mine)
    })
}

/// [`split3`] for one buffer.
pub fn split1<T>(
    buf: &mut [T],
    unit: usize,
    len: usize,
    n: usize,
) -> impl Iterator<Item = (std::ops::Range<usize>, &mut [T])> {
    let mut rest = buf;
    (0..n).map(move |t| {
        let r = part(len, n, t);
        let (head, tail) = std::mem::take(&mut rest).split_at_mut((r.end - r.start) * unit);
        rest = tail;
        (r, head)
    })
}

/// The largest of `f(range)` over the parts of `len` items split over `threads` (each
/// part on its own thread), NaN when a part gives NaN; 0 for `len = 0`.
pub fn max_over(
    threads: &Threads,
    len: usize,
    f: impl Fn(std::ops::Range<usize>) -> f64 + Sync,
) -> f64 {
    let t = threads.count();
    let mut partial = [0.0_f64; MAX_THREADS];
    let parts = split1(&mut partial[..t], 1, t, t).map(|(i, slot)| (part(len, t, i.start), slot));
    threads.for_each(parts, |(r, slot)| slot[0] = f(r));
    partial[..t].iter().fold(0.0, |acc: f64, &v| {
        if acc.is_nan() || v.is_nan() {
            f64::NAN
        } else {
            acc.max(v)
        }
    })
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A job of one section, its lifetime erased (see [`Pool::run`]).
struct JobPtr(*const (dyn Fn(usize) + Sync + 'static));

// SAFETY: the pointee is `Sync`, and `Pool::run` keeps it alive while workers use it.
unsafe impl Send for JobPtr {}

struct State {
    job: Option<JobPtr>,
    /// Incremented per section; each worker runs each generation once.
    generation: u64,
    /// Workers still running the current section.
    pending: usize,
    panicked: bool,
    quit: bool,
}

struct Shared {
    state: Mutex<State>,
    start: Condvar,
    done: Condvar,
}

struct Pool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    /// One section at a time (clones of a [`Threads`] may be used from several threads).
    gate: Mutex<()>,
}

impl Pool {
    fn new(n: usize) -> Result<Self> {
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                job: None,
                generation: 0,
                pending: 0,
                panicked: false,
                quit: false,
            }),
            start: Condvar::new(),
            done: Condvar::new(),
        });
        let mut pool = Pool {
            shared: shared.clone(),
            workers: Vec::with_capacity(n - 1),
            gate: Mutex::new(()),
        };
        for index in 1..n {
            let sh = shared.clone();
            let handle = std::thread::Builder::new()
                .name(format!("swrc-llg-{index}"))
                .spawn(move || worker(&sh, index))
                .map_err(|e| Error::numerical("solver threads", e))?;
            pool.workers.push(handle);
        }
        Ok(pool)
    }

    /// Runs `job(t)` for t = 0 (on the caller) and t = 1 .. n (on the workers); returns
    /// when every worker has finished.
    fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        let _gate = lock(&self.gate);
        // SAFETY: only the lifetime is erased. The pointer is published to the workers
        // below and withdrawn by `Finish::drop`, which first waits until no worker runs
        // the job; it runs before `run` returns or unwinds, so `job` outlives every use.
        let ptr = unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const (dyn Fn(usize) + Sync + 'static),
            >(job)
        };
        {
            let mut s = lock(&self.shared.state);
            s.job = Some(JobPtr(ptr));
            s.generation += 1;
            s.pending = self.workers.len();
            s.panicked = false;
        }
        self.shared.start.notify_all();
        struct Finish<'a>(&'a Shared);
        impl Drop for Finish<'_> {
            fn drop(&mut self) {
                let mut s = lock(&self.0.state);
                while s.pending > 0 {
                    s = self.0.done.wait(s).unwrap_or_else(|e| e.into_inner());
                }
                s.job = None;
            }
        }
        let finish = Finish(&self.shared);
        job(0);
        drop(finish);
        if lock(&self.shared.state).panicked {
            panic!("a solver worker thread panicked");
        }
    }
}

fn worker(sh: &Shared, index: usize) {
    let mut seen = 0;
    loop {
        let job = {
            let mut s = lock(&sh.state);
            while s.generation == seen && !s.quit {
                s = sh.start.wait(s).unwrap_or_else(|e| e.into_inner());
            }
            if s.quit {
                return;
            }
            seen = s.generation;
            s.job.as_ref().map(|j| j.0)
        };
        // SAFETY: `Pool::run` keeps the job alive until `pending` drops to zero below.
        let ok =
            job.is_none_or(|p| catch_unwind(AssertUnwindSafe(|| unsafe { (*p)(index) })).is_ok());
        let mut s = lock(&sh.state);
        s.panicked |= !ok;
        s.pending -= 1;
        if s.pending == 0 {
            sh.done.notify_all();
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        lock(&self.shared.state).quit = true;
        self.shared.start.notify_all();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_cover_the_range_and_run_on_every_thread() {
        for n in [1, 2, 3, 5] {
            let threads = Threads::new(n).unwrap();
            assert_eq!(threads.count(), n);
            let mut a: Vec<usize> = vec![0; 103];
            let mut b: Vec<usize> = vec![0; 206];
            let mut c: Vec<usize> = vec![0; 309];
            for round in 0..50 {
                let bufs = [&mut a[..], &mut b[..], &mut c[..]];
                let parts = split3(bufs, 1, 103, n);
                threads.for_each(parts, |(r, [x, _, _])| {
                    for (v, i) in x.iter_mut().zip(r) {
                        *v += i + round;
                    }
                });
                let mut d = [0usize; 206];
                let parts = split3([&mut b[..], &mut c[..206], &mut d[..]], 2, 103, n);
                threads.for_each(parts, |(_, [x, y, _])| {
                    x.iter_mut().for_each(|v| *v += 1);
                    y.iter_mut().for_each(|v| *v += 2);
                });
            }
            let sum: usize = (0..50).sum();
            assert!(a.iter().enumerate().all(|(i, v)| *v == 50 * i + sum));
            assert!(b.iter().all(|v| *v == 50));
            assert!(c[..206].iter().all(|v| *v == 100) && c[206..].iter().all(|v| *v == 0));
        }
    }

    #[test]
    fn a_panicking_part_panics_the_caller_after_all_parts_finished() {
        let threads = Threads::new(2).unwrap();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let r = catch_unwind(AssertUnwindSafe(|| {
            threads.for_each([0, 1], |t| {
                if t == 1 {
                    panic!("part 1");
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
                done.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            });
        }));
        assert!(r.is_err());
        assert_eq!(done.load(std::sync::atomic::Ordering::SeqCst), 1);
        // The pool is still usable.
        let mut v = [0; 2];
        let [x, y] = &mut v;
        threads.for_each([x, y], |p| *p = 7);
        assert_eq!(v, [7, 7]);
    }

    #[test]
    fn thread_counts_are_checked() {
        assert!(Threads::new(0).is_err());
        assert!(Threads::new(MAX_THREADS + 1).is_err());
        assert_eq!(Threads::single(), Threads::new(1).unwrap());
        assert_eq!(Threads::default().count(), 1);
    }
}
