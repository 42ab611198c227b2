//! Globally adaptive Gauss-Kronrod (7/15) quadrature of complex-valued functions, in the
//! manner of QUADPACK's `qag`: the interval with the largest error estimate is bisected
//! until the summed estimate meets the tolerance.
//!
//! The response kernels have near-singular wave fronts (dipole, alpha = 5e-4) and fast
//! oscillations; callers pass the fronts as breakpoints and enough initial panels to
//! resolve the oscillation, and the bisection does the rest.

use num_complex::Complex64 as C64;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_18,
    0.140_653_259_715_525_92,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_83,
];
/// Gauss weights for the nodes XGK[1], XGK[3], XGK[5], XGK[7].
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// Kronrod estimate and error estimate |K15 - G7| on [a, b].
fn gk15<F: Fn(f64) -> C64>(f: &F, a: f64, b: f64) -> (C64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut k = fc * WGK[7];
    let mut g = fc * WG[3];
    for j in 0..7 {
        let dx = h * XGK[j];
        let s = f(c - dx) + f(c + dx);
        k += s * WGK[j];
        if j % 2 == 1 {
            g += s * WG[j / 2];
        }
    }
    (k * h, ((k - g) * h).norm())
}

struct Piece {
    a: f64,
    b: f64,
    value: C64,
    err: f64,
}

impl PartialEq for Piece {
    fn eq(&self, other: &Self) -> bool {
        self.err == other.err
    }
}
impl Eq for Piece {}
impl PartialOrd for Piece {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Piece {
    fn cmp(&self, other: &Self) -> Ordering {
        self.err.total_cmp(&other.err)
    }
}

/// Result of [`integrate`].
#[derive(Debug, Clone, Copy)]
pub struct Quadrature {
    /// The integral.
    pub value: C64,
    /// Summed error estimate (conservative: |K15 - G7| per piece).
    pub error: f64,
    /// Whether the tolerance was met before the interval budget ran out.
    pub converged: bool,
}

/// Accuracy and cost limits of [`integrate`].
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    /// Absolute error target.
    pub abs: f64,
    /// Relative error target (of |I|).
    pub rel: f64,
    /// Largest number of pieces before giving up.
    pub max_pieces: usize,
}

/// Integrates `f` over [a, b] to max(tol.abs, tol.rel |I|).
///
/// `breakpoints` inside (a, b) start new pieces (fronts, where f is near-singular);
/// each piece is first cut into `panels` equal parts. At most `tol.max_pieces` pieces are
/// used; if the tolerance is not met then, the best estimate is returned with
/// `converged = false`.
pub fn integrate<F: Fn(f64) -> C64>(
    f: &F,
    a: f64,
    b: f64,
    breakpoints: &[f64],
    panels: usize,
    tol: Tolerance,
) -> Quadrature {
    let Tolerance {
        abs: abs_tol,
        rel: rel_tol,
        max_pieces,
    } = tol;
    let mut cuts = vec![a];
    let mut inner: Vec<f64> = breakpoints
        .iter()
        .copied()
        .filter(|&t| t > a && t < b)
        .collect();
    inner.sort_by(f64::total_cmp);
    cuts.extend(inner);
    cuts.push(b);
    let panels = panels.max(1);
    let mut heap = BinaryHeap::new();
    let mut total = C64::new(0.0, 0.0);
    let mut err = 0.0;
    for w in cuts.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        if hi <= lo {
            continue;
        }
        let step = (hi - lo) / panels as f64;
        for p in 0..panels {
            let x0 = lo + step * p as f64;
            let x1 = if p + 1 == panels { hi } else { x0 + step };
            let (value, e) = gk15(f, x0, x1);
            total += value;
            err += e;
            heap.push(Piece {
                a: x0,
                b: x1,
                value,
                err: e,
            });
        }
    }
    let mut converged = err <= abs_tol.max(rel_tol * total.norm());
    while !converged && heap.len() < max_pieces {
        let Some(worst) = heap.pop() else { break };
        let mid = 0.5 * (worst.a + worst.b);
        if mid <= worst.a || mid >= worst.b {
            // Interval at machine resolution: nothing more to gain here.
            heap.push(Piece { err: 0.0, ..worst });
            err -= worst.err;
            continue;
        }
        let (v1, e1) = gk15(f, worst.a, mid);
        let (v2, e2) = gk15(f, mid, worst.b);
        total += v1 + v2 - worst.value;
        err += e1 + e2 - worst.err;
        heap.push(Piece {
            a: worst.a,
            b: mid,
            value: v1,
            err: e1,
        });
        heap.push(Piece {
            a: mid,
            b: worst.b,
            value: v2,
            err: e2,
        });
        converged = err <= abs_tol.max(rel_tol * total.norm());
    }
    // Re-sum to shed the round-off of the running updates.
    let value = heap.iter().fold(C64::new(0.0, 0.0), |s, p| s + p.value);
    let error = heap.iter().map(|p| p.err).sum();
    Quadrature {
        value,
        error,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tol(abs: f64, rel: f64, max_pieces: usize) -> Tolerance {
        Tolerance {
            abs,
            rel,
            max_pieces,
        }
    }

    #[test]
    fn polynomial_and_oscillation_are_exact() {
        let q = integrate(
            &|x| C64::new(x * x * x, 0.0),
            0.0,
            2.0,
            &[],
            1,
            tol(1e-14, 1e-14, 100),
        );
        assert!((q.value.re - 4.0).abs() < 1e-13);
        // int_0^{10} e^{i 7 x} dx = (e^{70 i} - 1) / (7 i)
        let q = integrate(
            &|x| C64::new(0.0, 7.0 * x).exp(),
            0.0,
            10.0,
            &[],
            4,
            tol(1e-14, 1e-13, 10_000),
        );
        let exact = (C64::new(0.0, 70.0).exp() - 1.0) / C64::new(0.0, 7.0);
        assert!(
            (q.value - exact).norm() < 1e-12,
            "{:?} vs {exact:?}",
            q.value
        );
        assert!(q.converged);
    }

    #[test]
    fn near_singular_front_converges_with_a_breakpoint() {
        // int_0^2 ((x-1)^2 + eps^2)^{-1/2}... use a Lorentzian: exact 2 atan(1/eps)/eps.
        let eps = 1e-4;
        let f = |x: f64| C64::new(1.0 / ((x - 1.0).powi(2) + eps * eps), 0.0);
        let q = integrate(&f, 0.0, 2.0, &[1.0], 1, tol(1e-12, 1e-12, 10_000));
        let exact = 2.0 * (1.0 / eps).atan() / eps;
        assert!(
            ((q.value.re - exact) / exact).abs() < 1e-11,
            "{} vs {exact}",
            q.value.re
        );
    }
}
