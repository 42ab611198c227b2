//! Threads for the step loop: a rayon pool of a fixed size that runs one parallel
//! section (the demag FFT stages, the exchange and torque loops) on borrowed data.
//!
//! A section splits its buffers into disjoint parts (`split_at_mut`) and hands one part
//! to each thread; the split is static, so every element is computed by the same
//! operations in the same order whatever the thread count, and results do not depend on
//! it. The pool is built once, when the thread count is set, so a section costs a
//! wake-up of a few microseconds.

use crate::{Error, Result};
use std::sync::Arc;

/// The largest thread count of [`Threads::new`].
pub const MAX_THREADS: usize = 32;

/// A thread count for the solver's parallel sections, with its workers (`count - 1`
/// pool threads; the calling thread does the first part). Cloning shares the workers.
#[derive(Clone, Default)]
pub struct Threads {
    pool: Option<Arc<rayon::ThreadPool>>,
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

    /// `n` threads: a pool of `n` workers.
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
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|index| format!("swrc-llg-{index}"))
            .build()
            .map_err(|e| Error::numerical("solver threads", e))?;
        Ok(Threads {
            pool: Some(Arc::new(pool)),
        })
    }

    /// The number of threads (1 without workers).
    pub fn count(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// Runs `job` on every part, each part on its own thread, and returns when all are
    /// done. With one thread the parts run in order on the caller.
    ///
    /// # Panics
    /// When there are more parts than threads, and (after all parts finished) when a
    /// job panicked.
    pub fn for_each<P: Send>(&self, parts: impl IntoIterator<Item = P>, job: impl Fn(P) + Sync) {
        let Some(pool) = &self.pool else {
            parts.into_iter().for_each(job);
            return;
        };
        let mut slots: [Option<P>; MAX_THREADS] = std::array::from_fn(|_| None);
        for (k, p) in parts.into_iter().enumerate() {
            assert!(
                k < self.count(),
                "parallel section: more parts than threads"
            );
            slots[k] = Some(p);
        }
        let job = &job;
        pool.scope(|s| {
            for p in slots.iter_mut().filter_map(Option::take) {
                s.spawn(move |_| job(p));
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::panic::{AssertUnwindSafe, catch_unwind};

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
