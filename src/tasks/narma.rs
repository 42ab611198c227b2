//! NARMA10 benchmark: the target series and its i.i.d. uniform input.
//!
//! The tenth-order nonlinear auto-regressive moving average task of Atiya & Parlos
//! (2000), as used for reservoir computing by Appeltant et al. (2011) and by the
//! spin-wave paper (DESIGN.md section 3):
//!
//! ```text
//! Y_{n+1} = 0.3 Y_n + 0.05 Y_n sum_{p=0..9} Y_{n-p} + 1.5 U_n U_{n-9} + 0.1
//! ```
//!
//! with the input `U_n` i.i.d. Uniform(0, 0.5) (see [`uniform_input`]).
//!
//! ```
//! use swrc::tasks::narma::{narma10, uniform_input};
//! let u = uniform_input(2000, 0.0, 0.5, 42);
//! let y = narma10(&u);
//! assert_eq!(y.len(), u.len());
//! assert!(y.iter().all(|v| v.is_finite()));
//! ```

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Order of the NARMA task: the recurrence looks back over this many steps.
pub const ORDER: usize = 10;

/// NARMA10 target series for the input `u`, aligned index by index with `u`.
///
/// Index convention (paper's formula, with `u[n] = U_n` and `y[n] = Y_n`):
///
/// ```text
/// y[n+1] = 0.3 y[n] + 0.05 y[n] (y[n] + y[n-1] + ... + y[n-9]) + 1.5 u[n] u[n-9] + 0.1
/// ```
///
/// so `y[n+1]` depends on `u[n]` and `y[n]` depends only on `u[0..n]` (exclusive
/// of `u[n]`). `y[n]` is the target the reservoir must output at step `n`, i.e.
/// after having been driven with `u[0]..=u[n]`; the most recent input `u[n]` first
/// enters the target at step `n + 1`. A caller who prefers the alignment "output
/// at step n predicts Y_{n+1}" uses `y[n + 1]` as the target of step `n`.
///
/// History before the series starts is zero: `Y_n = 0` and `U_n = 0` for `n < 0`.
/// The recurrence is applied from `n = -1` on, hence `y[0] = 0.1` and, as long as
/// `u[n-9]` would reach before the start, the `1.5 U_n U_{n-9}` term vanishes
/// (it first contributes to `y[10]`, through `u[9] u[0]`).
///
/// Divergence: NARMA10 is not guaranteed to stay bounded. With the standard
/// input Uniform(0, 0.5) a series usually stays within (0.1, ~1.3), but now and
/// then a run of large inputs tips it over and it overflows to infinity
/// within a few dozen steps: with [`uniform_input`] this happened to 53 of 1000
/// seeds (0..1000) at the paper's length of 11 000 steps (seed 2 is one). Larger
/// inputs (e.g. a constant 1, for which the map has no fixed point) always
/// diverge. Values are returned as computed, not clamped: callers must check
/// `y.iter().all(|v| v.is_finite())` and, for benchmarks, draw another input
/// (another seed) when it fails.
///
/// An empty input gives an empty output.
pub fn narma10(u: &[f64]) -> Vec<f64> {
    let mut y = Vec::with_capacity(u.len());
    if u.is_empty() {
        return y;
    }
    // y[0] from the zero history (n = -1): 0.3*0 + 0.05*0*0 + 1.5*0*0 + 0.1.
    y.push(0.1);
    for n in 0..u.len() - 1 {
        let y_n = y[n];
        // sum_{p=0..9} y[n-p], with zeros before the start (10 adds: cheaper
        // than it looks, and free of the drift of a running sum).
        let window_sum: f64 = y[(n + 1).saturating_sub(ORDER)..=n].iter().sum();
        let u_lag = if n + 1 >= ORDER {
            u[n + 1 - ORDER]
        } else {
            0.0
        };
        y.push(0.3 * y_n + 0.05 * y_n * window_sum + 1.5 * u[n] * u_lag + 0.1);
    }
    y
}

/// `n` i.i.d. samples from Uniform(lo, hi), reproducible from `seed`.
///
/// Uses a `ChaCha8Rng` seeded with `SeedableRng::seed_from_u64(seed)`: the same
/// `(n, lo, hi, seed)` gives the same numbers on every platform and run, and a
/// longer series with the same seed starts with the shorter one. Each value is
/// `lo + (hi - lo) r` with `r` uniform in [0, 1), so it lies in [lo, hi) up to
/// rounding; `lo == hi` gives a constant series. The paper's input is
/// `uniform_input(n, 0.0, 0.5, seed)`.
pub fn uniform_input(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let width = hi - lo;
    (0..n)
        .map(|_| {
            let r: f64 = rng.random();
            lo + width * r
        })
        .collect()
}
