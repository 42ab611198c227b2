//! Online readouts: recursive least squares with a forgetting factor, in covariance form
//! ([`Rls`]) and in square-root form ([`QrRls`]), trained one row at a time and usable for
//! prediction at any point (ReservoirPy's `RLS`).

use nalgebra::{DMatrix, DVector};

use crate::linalg::{LinearReadout, check_finite_slice};
use crate::{Error, Result};

/// Recursive least squares on the augmented features `a = [x, 1]`, with forgetting factor
/// `lambda_f` in (0, 1] and initial inverse correlation `P0 = I / delta`.
///
/// After n rows the weights `[w; b]` minimise
/// `sum_i lambda_f^(n-i) ||y_i - w' x_i - b||^2 + lambda_f^n delta (||w||^2 + b^2)`.
/// With `forgetting = 1` this is exactly ridge on `[x, 1]` with penalty `delta` on all
/// coefficients, the bias included, i.e. [`RidgeStats::solve_augmented`](super::readout::RidgeStats::solve_augmented)`(delta)`; with
/// `forgetting < 1` old rows (and the prior) fade with time constant `1 / (1 - lambda_f)`
/// rows, which lets the readout track a drifting system. A small `delta` (weak prior) is the
/// usual choice; ReservoirPy's `RLS` uses the same parametrisation.
#[derive(Debug, Clone)]
pub struct Rls {
    n_features: usize,
    n_outputs: usize,
    forgetting: f64,
    count: usize,
    /// Inverse correlation matrix, (N + 1) x (N + 1), kept exactly symmetric.
    p: DMatrix<f64>,
    /// Augmented weights [w; b], (N + 1) x M.
    w: DMatrix<f64>,
    /// Scratch: augmented row, P a, error.
    a: Vec<f64>,
    pa: Vec<f64>,
    e: Vec<f64>,
}

impl Rls {
    /// A fresh RLS readout with zero weights and `P0 = I / delta`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if a size is 0, `delta` is not finite and positive, or
    /// `forgetting` is not in (0, 1] (the error names the field).
    pub fn new(n_features: usize, n_outputs: usize, delta: f64, forgetting: f64) -> Result<Self> {
        check_rls_args(n_features, n_outputs, delta, forgetting)?;
        let na = n_features + 1;
        Ok(Self {
            n_features,
            n_outputs,
            forgetting,
            count: 0,
            p: DMatrix::from_diagonal_element(na, na, 1.0 / delta),
            w: DMatrix::zeros(na, n_outputs),
            a: vec![0.0; na],
            pa: vec![0.0; na],
            e: vec![0.0; n_outputs],
        })
    }

    /// Number of rows used so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// One RLS step with feature row `x` (length N) and target row `y` (length M):
    /// `k = P a / (lambda_f + a' P a)`, `[w; b] += k (y - [w; b]' a)'`,
    /// `P = (P - k a' P) / lambda_f`. Costs `O(N (N + M))`, no allocation.
    ///
    /// # Errors
    /// [`Error::Shape`] for wrong lengths, [`Error::NonFinite`] for NaN or infinity (state
    /// unchanged), [`Error::Numerical`] if P has lost positive definiteness.
    pub fn update(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.check_x(x)?;
        if y.len() != self.n_outputs {
            return Err(Error::shape(
                "RLS target row y",
                format!("length {}", self.n_outputs),
                y.len(),
            ));
        }
        check_finite_slice("RLS target row y", y)?;
        let na = self.n_features + 1;
        self.a[..self.n_features].copy_from_slice(x);
        self.a[self.n_features] = 1.0;
        let p = self.p.as_slice();
        // P is symmetric, so column j of P dotted with a gives (P a)_j.
        for j in 0..na {
            self.pa[j] = crate::linalg::dot(&p[j * na..(j + 1) * na], &self.a);
        }
        let denom = self.forgetting + crate::linalg::dot(&self.a, &self.pa);
        if !(denom > 0.0 && denom.is_finite()) {
            return Err(Error::numerical(
                "Rls::update",
                format!("a' P a + forgetting = {denom}: P is no longer positive definite"),
            ));
        }
        let w = self.w.as_slice();
        for (k, e) in self.e.iter_mut().enumerate() {
            *e = y[k] - crate::linalg::dot(&w[k * na..(k + 1) * na], &self.a);
        }
        let w = self.w.as_mut_slice();
        for (k, &e) in self.e.iter().enumerate() {
            let c = e / denom;
            for (wi, &pai) in w[k * na..(k + 1) * na].iter_mut().zip(&self.pa) {
                *wi += c * pai;
            }
        }
        let inv_l = 1.0 / self.forgetting;
        let p = self.p.as_mut_slice();
        for j in 0..na {
            let paj = self.pa[j];
            for (pij, &pai) in p[j * na..(j + 1) * na].iter_mut().zip(&self.pa) {
                // (pa_i pa_j) / denom is bitwise symmetric in i and j, so P stays symmetric.
                *pij = (*pij - pai * paj / denom) * inv_l;
            }
        }
        self.count += 1;
        Ok(())
    }

    /// Prediction for feature row `x` (length N) with the current weights, into `out`
    /// (length M). No allocation.
    ///
    /// # Errors
    /// [`Error::Shape`] for wrong lengths, [`Error::NonFinite`] for NaN or infinity in `x`.
    pub fn predict(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        self.check_x(x)?;
        if out.len() != self.n_outputs {
            return Err(Error::shape(
                "RLS output row",
                format!("length {}", self.n_outputs),
                out.len(),
            ));
        }
        let na = self.n_features + 1;
        let w = self.w.as_slice();
        for (k, o) in out.iter_mut().enumerate() {
            let col = &w[k * na..(k + 1) * na];
            *o = crate::linalg::dot(&col[..self.n_features], x) + col[self.n_features];
        }
        Ok(())
    }

    /// The current weights as a [`LinearReadout`] (the last augmented coefficient is the
    /// intercept).
    pub fn readout(&self) -> LinearReadout {
        LinearReadout {
            weights: self.w.rows(0, self.n_features).into_owned(),
            intercept: self.w.row(self.n_features).transpose(),
        }
    }

    fn check_x(&self, x: &[f64]) -> Result<()> {
        if x.len() != self.n_features {
            return Err(Error::shape(
                "RLS feature row x",
                format!("length {}", self.n_features),
                x.len(),
            ));
        }
        check_finite_slice("RLS feature row x", x)
    }
}

/// Recursive least squares in square-root (QR) form: the upper-triangular factor R of the
/// information matrix `A'A + delta I` (augmented rows `a = [x, 1]`) and the rotated targets
/// `z = Q'y` are updated with Givens rotations, one row at a time; the weights solve
/// `R [w; b] = z` whenever they are asked for. It minimises the same cost as [`Rls`] but
/// never forms `P = (A'A + delta I)^-1`, whose recursion loses positive definiteness on
/// nearly collinear features; the rotations are backward stable, so a tiny `delta` (close
/// to the unregularised least squares) works.
#[derive(Debug, Clone)]
pub struct QrRls {
    n_features: usize,
    n_outputs: usize,
    forgetting: f64,
    /// R, (N + 1) x (N + 1), row-major upper triangle.
    r: Vec<f64>,
    /// z, (N + 1) x M, row-major.
    z: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl QrRls {
    /// A fresh readout with prior `R = sqrt(delta) I`, zero weights.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if a size is 0, `delta` is not finite and positive, or
    /// `forgetting` is not in (0, 1].
    pub fn new(n_features: usize, n_outputs: usize, delta: f64, forgetting: f64) -> Result<Self> {
        check_rls_args(n_features, n_outputs, delta, forgetting)?;
        let p = n_features + 1;
        let mut r = vec![0.0; p * p];
        for k in 0..p {
            r[k * p + k] = delta.sqrt();
        }
        Ok(QrRls {
            n_features,
            n_outputs,
            forgetting,
            r,
            z: vec![0.0; p * n_outputs],
            a: vec![0.0; p],
            b: vec![0.0; n_outputs],
        })
    }

    /// Adds one row `x` (length N) with target `y` (length M).
    ///
    /// # Errors
    /// [`Error::Shape`] for wrong lengths, [`Error::NonFinite`] for NaN or infinity.
    pub fn update(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        if x.len() != self.n_features {
            return Err(Error::shape("RLS feature row x", self.n_features, x.len()));
        }
        if y.len() != self.n_outputs {
            return Err(Error::shape("RLS target y", self.n_outputs, y.len()));
        }
        if let Some(i) = x.iter().chain(y).position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "RLS row".into(),
                index: format!("{i}"),
                value: x.iter().chain(y).nth(i).copied().unwrap_or(f64::NAN),
            });
        }
        let (p, m) = (self.n_features + 1, self.n_outputs);
        if self.forgetting < 1.0 {
            let s = self.forgetting.sqrt();
            self.r.iter_mut().for_each(|v| *v *= s);
            self.z.iter_mut().for_each(|v| *v *= s);
        }
        self.a[..self.n_features].copy_from_slice(x);
        self.a[self.n_features] = 1.0;
        self.b.copy_from_slice(y);
        for k in 0..p {
            let ak = self.a[k];
            if ak == 0.0 {
                continue;
            }
            let rkk = self.r[k * p + k];
            let h = rkk.hypot(ak);
            let (c, s) = (rkk / h, ak / h);
            self.r[k * p + k] = h;
            self.a[k] = 0.0;
            for j in k + 1..p {
                let (rv, av) = (self.r[k * p + j], self.a[j]);
                self.r[k * p + j] = c * rv + s * av;
                self.a[j] = c * av - s * rv;
            }
            for j in 0..m {
                let (zv, bv) = (self.z[k * m + j], self.b[j]);
                self.z[k * m + j] = c * zv + s * bv;
                self.b[j] = c * bv - s * zv;
            }
        }
        Ok(())
    }

    /// The current weights (back substitution, `O(N^2 M)`).
    pub fn readout(&self) -> LinearReadout {
        let (p, m) = (self.n_features + 1, self.n_outputs);
        let mut w = vec![0.0; p * m];
        for c in 0..m {
            for k in (0..p).rev() {
                let mut acc = self.z[k * m + c];
                for j in k + 1..p {
                    acc -= self.r[k * p + j] * w[j * m + c];
                }
                w[k * m + c] = acc / self.r[k * p + k];
            }
        }
        LinearReadout {
            weights: DMatrix::from_fn(self.n_features, m, |j, c| w[j * m + c]),
            intercept: DVector::from_fn(m, |c, _| w[self.n_features * m + c]),
        }
    }

    /// Minimum-norm weights with a rank cutoff: `R = U S V'`, singular values below
    /// `rcond * s_max` dropped, `[w; b] = V S_r^-1 U_r' z`. With a tiny `delta` this is the
    /// pseudo-inverse least squares of the rows seen, from the streamed statistics alone.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `rcond` outside [0, 1); [`Error::Numerical`] if the
    /// SVD does not converge.
    pub fn readout_truncated(&self, rcond: f64) -> Result<LinearReadout> {
        if !(rcond.is_finite() && (0.0..1.0).contains(&rcond)) {
            return Err(Error::invalid("rcond", rcond, "a finite number in [0, 1)"));
        }
        let (p, m) = (self.n_features + 1, self.n_outputs);
        let r = DMatrix::from_row_slice(p, p, &self.r);
        let z = DMatrix::from_row_slice(p, m, &self.z);
        let svd = nalgebra::SVD::try_new(r, true, true, f64::EPSILON, 200 * p + 1000)
            .ok_or_else(|| Error::numerical("QrRls::readout_truncated", "SVD did not converge"))?;
        let (Some(u), Some(v_t)) = (&svd.u, &svd.v_t) else {
            return Err(Error::numerical(
                "QrRls::readout_truncated",
                "SVD returned no vectors",
            ));
        };
        let smax = svd.singular_values.iter().copied().fold(0.0, f64::max);
        let mut c = u.transpose() * z;
        for (i, &sv) in svd.singular_values.iter().enumerate() {
            let keep = sv > rcond * smax && sv > 0.0;
            let inv = if keep { 1.0 / sv } else { 0.0 };
            c.row_mut(i).scale_mut(inv);
        }
        let w = v_t.transpose() * c;
        Ok(LinearReadout {
            weights: w.rows(0, self.n_features).into_owned(),
            intercept: w.row(self.n_features).transpose(),
        })
    }
}

/// The sizes and prior of an RLS readout ([`Rls`], [`QrRls`]).
fn check_rls_args(n_features: usize, n_outputs: usize, delta: f64, forgetting: f64) -> Result<()> {
    super::readout::check_sizes(n_features, n_outputs)?;
    if !(delta.is_finite() && delta > 0.0) {
        return Err(Error::invalid(
            "delta",
            delta,
            "a finite regularisation > 0 (P0 = I / delta)",
        ));
    }
    if !(forgetting > 0.0 && forgetting <= 1.0) {
        return Err(Error::invalid(
            "forgetting",
            forgetting,
            "a factor in (0, 1]",
        ));
    }
    Ok(())
}
