//! The interface of one Runge-Kutta method ([`Stepper`]) and the vector updates the
//! methods share, run over the right-hand side's threads with per-cell arithmetic
//! identical to one thread.

use super::mesh::VectorField;
use super::parallel::{Threads, max_over, split3};
use super::torque::Llg;

/// One Runge-Kutta method: computes a trial step; the [`Solver`](super::solver::Solver) decides.
pub trait Stepper: Send {
    /// Short name: "rk4", "rk45".
    fn name(&self) -> &'static str;

    /// For embedded (adaptive) methods, the order p of the error estimate's leading
    /// term, the controller's exponent `1/p`; `None` for fixed-step methods.
    fn error_order(&self) -> Option<u32>;

    /// Writes the trial solution of one step of size `h` (s) from `m` into `out`
    /// (not normalised) and returns the error estimate for embedded methods (max |dm|
    /// difference), `None` otherwise. Never fails or allocates.
    fn try_step(
        &mut self,
        llg: &mut Llg,
        m: &VectorField,
        h: f64,
        out: &mut VectorField,
    ) -> Option<f64>;

    /// The solver accepted the last trial step (FSAL methods keep its last stage).
    fn accept(&mut self);

    /// m or the right-hand side changed outside a step: forget cached stages.
    fn reset(&mut self);

    /// The stage a later step reuses without recomputing it (FSAL: the derivative at
    /// the last accepted solution, before its renormalisation), when one is held. A
    /// checkpoint keeps it: recomputing it at the renormalised m would differ in the
    /// last bits.
    fn cached_stage(&self) -> Option<&VectorField> {
        None
    }

    /// Takes back a stage of [`Stepper::cached_stage`] (`None`: forget any), for a
    /// stepper of the same method and size. Methods that cache nothing ignore it.
    fn restore_cached_stage(&mut self, stage: Option<&VectorField>) {
        let _ = stage;
        self.reset();
    }
}

/// `out = base + sum_s c_s k_s`, component-wise, without allocating.
///
/// # Panics
/// When the lengths differ.
pub fn lincomb(out: &mut VectorField, base: &VectorField, terms: &[(f64, &VectorField)]) {
    lincomb_on(&Threads::single(), out, base, terms);
}

/// [`lincomb`] with the cells split over `threads` (the same result).
///
/// # Panics
/// When the lengths differ.
pub fn lincomb_on(
    threads: &Threads,
    out: &mut VectorField,
    base: &VectorField,
    terms: &[(f64, &VectorField)],
) {
    let n = base.len();
    assert_eq!(out.len(), n, "lincomb: lengths differ");
    for t in terms {
        assert_eq!(t.1.len(), n, "lincomb: lengths differ");
    }
    let parts = split3(out.components_mut(), 1, n, threads.count());
    threads.for_each(parts, |(cells, o)| {
        for (c, o) in o.into_iter().enumerate() {
            o.copy_from_slice(&base.components()[c][cells.clone()]);
            for &(a, k) in terms {
                let kc = &k.components()[c][cells.clone()];
                for (o, k) in o.iter_mut().zip(kc) {
                    *o += a * k;
                }
            }
        }
    });
}

/// `max_i |sum_s c_s k_s(i)|` (vector norm per cell), without allocating; NaN when a
/// value is NaN.
///
/// # Panics
/// When `terms` is empty or the lengths differ.
pub fn max_vec_norm_lincomb(terms: &[(f64, &VectorField)]) -> f64 {
    max_vec_norm_lincomb_on(&Threads::single(), terms)
}

/// [`max_vec_norm_lincomb`] with the cells split over `threads` (the same result).
///
/// # Panics
/// As [`max_vec_norm_lincomb`].
pub fn max_vec_norm_lincomb_on(threads: &Threads, terms: &[(f64, &VectorField)]) -> f64 {
    let n = terms[0].1.len();
    for t in terms {
        assert_eq!(t.1.len(), n, "max_vec_norm_lincomb: lengths differ");
    }
    max_over(threads, n, |cells| {
        let mut worst = 0.0_f64;
        for i in cells {
            let mut v = [0.0; 3];
            for &(a, k) in terms {
                v[0] += a * k.x[i];
                v[1] += a * k.y[i];
                v[2] += a * k.z[i];
            }
            let s = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            if s.is_nan() {
                return f64::NAN;
            }
            worst = worst.max(s);
        }
        worst
    })
    .sqrt()
}
