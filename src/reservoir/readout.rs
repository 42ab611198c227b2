//! Trainable linear readouts, ReservoirPy style: each training ability is a type.
//!
//! * [`RidgeStats`] — offline ridge (Tikhonov) regression from sufficient statistics: feed
//!   rows one at a time or in blocks, merge statistics of several runs, then solve for any
//!   penalty. Means are removed before the penalty is applied, so the intercept is not
//!   penalised (ReservoirPy's `Ridge`).
//! * [`Rls`](crate::reservoir::rls::Rls) and [`QrRls`](crate::reservoir::rls::QrRls) — online
//!   recursive least squares with a forgetting factor (ReservoirPy's `RLS`), updated one row
//!   at a time and usable for prediction at any point (module [`crate::reservoir::rls`]).
//! * [`crate::linalg::LstsqBasis`] — the pseudo-inverse (minimum-norm least squares with a rank
//!   cutoff), for the unregularised fit.
//!
//! All of them produce a [`LinearReadout`] (`y = x . w + b`, original feature units).
//!
//! ```
//! use swrc::reservoir::readout::RidgeStats;
//! use swrc::reservoir::rls::Rls;
//! let mut stats = RidgeStats::new(2, 1)?;
//! let mut rls = Rls::new(2, 1, 1e-6, 1.0)?;
//! for i in 0..50 {
//!     let x = [(i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()];
//!     let y = [2.0 * x[0] - x[1] + 0.5];
//!     stats.accumulate(&x, &y)?;
//!     rls.update(&x, &y)?;
//! }
//! let ridge = stats.solve(1e-9)?;
//! assert!((ridge.weights[(0, 0)] - 2.0).abs() < 1e-6);
//! assert!((rls.readout().intercept[0] - 0.5).abs() < 1e-4);
//! # Ok::<(), swrc::Error>(())
//! ```

use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};

use crate::linalg::{LinearReadout, check_finite_matrix, check_finite_slice, tr_mul};
use crate::{Error, Result};

/// Reciprocal condition number below which a Cholesky factorisation is not trusted and the
/// ridge system is solved by a symmetric eigen-decomposition (pseudo-inverse) instead.
const MIN_RCOND_CHOLESKY: f64 = 1e-13;
/// Relative eigenvalue cutoff of the pseudo-inverse fallback.
const EIGEN_CUTOFF: f64 = 1e-13;

/// Sufficient statistics for ridge regression: sample count, means of features and
/// targets, and the centred co-moment matrices `Sxx = sum (x - mean x)(x - mean x)'` and
/// `Sxy = sum (x - mean x)(y - mean y)'`.
///
/// Rows are accumulated with Welford's update and blocks are combined with Chan's pairwise
/// formula, so the co-moments are never formed as differences of large raw sums: features
/// with means ~0.5 and variances ~1e-12 keep their digits.
#[derive(Debug, Clone)]
pub struct RidgeStats {
    n_features: usize,
    n_outputs: usize,
    count: usize,
    mean_x: DVector<f64>,
    mean_y: DVector<f64>,
    sxx: DMatrix<f64>,
    sxy: DMatrix<f64>,
    /// Scratch for `x - mean x` and `y - mean y` (no allocation per row).
    dx: Vec<f64>,
    dy: Vec<f64>,
}

impl RidgeStats {
    /// Empty statistics for `n_features` inputs and `n_outputs` targets.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if either size is 0.
    pub fn new(n_features: usize, n_outputs: usize) -> Result<Self> {
        check_sizes(n_features, n_outputs)?;
        Ok(Self {
            n_features,
            n_outputs,
            count: 0,
            mean_x: DVector::zeros(n_features),
            mean_y: DVector::zeros(n_outputs),
            sxx: DMatrix::zeros(n_features, n_features),
            sxy: DMatrix::zeros(n_features, n_outputs),
            dx: vec![0.0; n_features],
            dy: vec![0.0; n_outputs],
        })
    }

    /// Number of rows accumulated so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Add one sample: feature row `x` (length N) and target row `y` (length M).
    /// Costs `O(N (N + M))` and does not allocate.
    ///
    /// # Errors
    /// [`Error::Shape`] for wrong lengths, [`Error::NonFinite`] for NaN or infinity; the
    /// statistics are unchanged on error.
    pub fn accumulate(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.check_row(x, y)?;
        self.count += 1;
        let n = self.count as f64;
        let f = (n - 1.0) / n;
        for (d, (xi, mi)) in self.dx.iter_mut().zip(x.iter().zip(self.mean_x.iter())) {
            *d = xi - mi;
        }
        for (d, (yi, mi)) in self.dy.iter_mut().zip(y.iter().zip(self.mean_y.iter())) {
            *d = yi - mi;
        }
        let nf = self.n_features;
        let sxx = self.sxx.as_mut_slice();
        for (j, &dxj) in self.dx.iter().enumerate() {
            let c = f * dxj;
            for (s, &dxi) in sxx[j * nf..(j + 1) * nf].iter_mut().zip(&self.dx) {
                *s += c * dxi;
            }
        }
        let sxy = self.sxy.as_mut_slice();
        for (k, &dyk) in self.dy.iter().enumerate() {
            let c = f * dyk;
            for (s, &dxi) in sxy[k * nf..(k + 1) * nf].iter_mut().zip(&self.dx) {
                *s += c * dxi;
            }
        }
        for (m, d) in self.mean_x.iter_mut().zip(&self.dx) {
            *m += d / n;
        }
        for (m, d) in self.mean_y.iter_mut().zip(&self.dy) {
            *m += d / n;
        }
        Ok(())
    }

    /// Add a block of samples: `x` is T x N and `y` is T x M (rows = samples). The block's
    /// centred statistics are computed with matrix products and merged in, which is much
    /// faster than T calls of [`accumulate`](Self::accumulate) and gives the same result
    /// up to rounding.
    ///
    /// # Errors
    /// [`Error::Shape`] for wrong shapes, [`Error::NonFinite`] for NaN or infinity; the
    /// statistics are unchanged on error.
    pub fn accumulate_matrix(&mut self, x: &DMatrix<f64>, y: &DMatrix<f64>) -> Result<()> {
        if x.ncols() != self.n_features || y.ncols() != self.n_outputs || x.nrows() != y.nrows() {
            return Err(Error::shape(
                "ridge training block (x, y)",
                format!(
                    "T x {} features and T x {} targets with the same T",
                    self.n_features, self.n_outputs
                ),
                format!(
                    "{} x {} and {} x {}",
                    x.nrows(),
                    x.ncols(),
                    y.nrows(),
                    y.ncols()
                ),
            ));
        }
        check_finite_matrix("ridge features x", x)?;
        check_finite_matrix("ridge targets y", y)?;
        let t = x.nrows();
        if t == 0 {
            return Ok(());
        }
        let (xc, mx) = centre_columns(x);
        let (yc, my) = centre_columns(y);
        let block = RidgeStats {
            n_features: self.n_features,
            n_outputs: self.n_outputs,
            count: t,
            mean_x: mx,
            mean_y: my,
            sxx: tr_mul(&xc, &xc),
            sxy: tr_mul(&xc, &yc),
            dx: Vec::new(),
            dy: Vec::new(),
        };
        self.merge(&block)
    }

    /// Combine with statistics accumulated elsewhere (another run, another thread), as if
    /// all their rows had been accumulated here (Chan et al. pairwise update).
    ///
    /// # Errors
    /// [`Error::Shape`] if the feature or output counts differ.
    pub fn merge(&mut self, other: &RidgeStats) -> Result<()> {
        if other.n_features != self.n_features || other.n_outputs != self.n_outputs {
            return Err(Error::shape(
                "ridge statistics to merge",
                format!("{} features, {} outputs", self.n_features, self.n_outputs),
                format!("{} features, {} outputs", other.n_features, other.n_outputs),
            ));
        }
        if other.count == 0 {
            return Ok(());
        }
        if self.count == 0 {
            self.count = other.count;
            self.mean_x.copy_from(&other.mean_x);
            self.mean_y.copy_from(&other.mean_y);
            self.sxx.copy_from(&other.sxx);
            self.sxy.copy_from(&other.sxy);
            return Ok(());
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let dmx = &other.mean_x - &self.mean_x;
        let dmy = &other.mean_y - &self.mean_y;
        let w = na * nb / n;
        self.sxx += &other.sxx;
        self.sxx.ger(w, &dmx, &dmx, 1.0);
        self.sxy += &other.sxy;
        self.sxy.ger(w, &dmx, &dmy, 1.0);
        self.mean_x.axpy(nb / n, &dmx, 1.0);
        self.mean_y.axpy(nb / n, &dmy, 1.0);
        self.count += other.count;
        Ok(())
    }

    /// Ridge readout: solves `(Sxx + lambda I) w = Sxy` on the centred statistics, then sets
    /// the intercept `b = mean y - w' mean x` (the intercept is not penalised). `lambda`
    /// multiplies the identity added to the summed (not averaged) co-moment matrix, as in
    /// ReservoirPy. The symmetric system is solved by Cholesky; if it is not positive definite
    /// or its estimated reciprocal condition is below 1e-13 (e.g. `lambda = 0` with collinear
    /// features), a symmetric eigen-decomposition gives the minimum-norm solution instead.
    ///
    /// # Errors
    /// * [`Error::InvalidParameter`] if `lambda` is negative or not finite, or no row has been
    ///   accumulated;
    /// * [`Error::Numerical`] if the solution is not finite.
    pub fn solve(&self, lambda: f64) -> Result<LinearReadout> {
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(Error::invalid("lambda", lambda, "a finite penalty >= 0"));
        }
        self.check_nonempty()?;
        let mut a = symmetrised(&self.sxx);
        for i in 0..self.n_features {
            a[(i, i)] += lambda;
        }
        let weights = symmetric_solve(a, &self.sxy)?;
        let intercept = &self.mean_y - weights.tr_mul(&self.mean_x);
        finite_readout("RidgeStats::solve", LinearReadout { weights, intercept })
    }

    /// Ridge on the features augmented with a constant 1, with the penalty `delta` on all
    /// N + 1 coefficients, the intercept included, on the raw (uncentred) data:
    /// `[w; b] = argmin sum ||y - w' x - b||^2 + delta (||w||^2 + ||b||^2)`.
    ///
    /// This is exactly the problem that [`Rls`](crate::reservoir::rls::Rls) with forgetting factor 1 and `P0 = I / delta`
    /// solves, so it serves as its offline reference. Because the raw second moments are
    /// used, it is less accurate than [`solve`](Self::solve) when the means are large compared
    /// with the spreads.
    ///
    /// # Errors
    /// As [`solve`](Self::solve), for `delta` instead of `lambda`.
    pub fn solve_augmented(&self, delta: f64) -> Result<LinearReadout> {
        if !(delta.is_finite() && delta >= 0.0) {
            return Err(Error::invalid("delta", delta, "a finite penalty >= 0"));
        }
        self.check_nonempty()?;
        let (nf, no) = (self.n_features, self.n_outputs);
        let n = self.count as f64;
        let sxx = symmetrised(&self.sxx);
        let mut a = DMatrix::<f64>::zeros(nf + 1, nf + 1);
        let mut b = DMatrix::<f64>::zeros(nf + 1, no);
        for j in 0..nf {
            for i in 0..nf {
                a[(i, j)] = sxx[(i, j)] + n * self.mean_x[i] * self.mean_x[j];
            }
            a[(j, nf)] = n * self.mean_x[j];
            a[(nf, j)] = n * self.mean_x[j];
            for k in 0..no {
                b[(j, k)] = self.sxy[(j, k)] + n * self.mean_x[j] * self.mean_y[k];
            }
        }
        a[(nf, nf)] = n;
        for k in 0..no {
            b[(nf, k)] = n * self.mean_y[k];
        }
        for i in 0..=nf {
            a[(i, i)] += delta;
        }
        let w = symmetric_solve(a, &b)?;
        let weights = w.rows(0, nf).into_owned();
        let intercept = w.row(nf).transpose();
        finite_readout(
            "RidgeStats::solve_augmented",
            LinearReadout { weights, intercept },
        )
    }

    fn check_row(&self, x: &[f64], y: &[f64]) -> Result<()> {
        if x.len() != self.n_features {
            return Err(Error::shape(
                "ridge feature row x",
                format!("length {}", self.n_features),
                x.len(),
            ));
        }
        if y.len() != self.n_outputs {
            return Err(Error::shape(
                "ridge target row y",
                format!("length {}", self.n_outputs),
                y.len(),
            ));
        }
        check_finite_slice("ridge feature row x", x)?;
        check_finite_slice("ridge target row y", y)
    }

    fn check_nonempty(&self) -> Result<()> {
        if self.count == 0 {
            return Err(Error::invalid(
                "RidgeStats.count",
                0,
                "at least one accumulated row before solving",
            ));
        }
        Ok(())
    }
}

/// A readout's input and output counts, each at least 1.
pub(crate) fn check_sizes(n_features: usize, n_outputs: usize) -> Result<()> {
    if n_features == 0 {
        return Err(Error::invalid("n_features", n_features, "at least 1"));
    }
    if n_outputs == 0 {
        return Err(Error::invalid("n_outputs", n_outputs, "at least 1"));
    }
    Ok(())
}

fn centre_columns(x: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let mut xc = x.clone();
    let t = x.nrows() as f64;
    let mut means = DVector::zeros(x.ncols());
    for (j, m) in means.iter_mut().enumerate() {
        let mut col = xc.column_mut(j);
        let m0 = col.sum() / t;
        let mu = m0 + col.iter().map(|v| v - m0).sum::<f64>() / t;
        col.add_scalar_mut(-mu);
        *m = mu;
    }
    (xc, means)
}

fn symmetrised(a: &DMatrix<f64>) -> DMatrix<f64> {
    (a + a.transpose()) * 0.5
}

/// Solve `A X = B` for symmetric positive semi-definite A: Cholesky when it is well
/// conditioned, otherwise the minimum-norm solution from a symmetric eigen-decomposition.
fn symmetric_solve(a: DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    if let Some(chol) = Cholesky::new(a.clone()) {
        let l = chol.l_dirty();
        let diag = l.diagonal();
        let (dmin, dmax) = diag.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &d| {
            (lo.min(d), hi.max(d))
        });
        if dmax > 0.0 && (dmin / dmax).powi(2) >= MIN_RCOND_CHOLESKY {
            let x = chol.solve(b);
            if x.iter().all(|v| v.is_finite()) {
                return Ok(x);
            }
        }
    }
    let eig = SymmetricEigen::try_new(a, f64::EPSILON, 0)
        .ok_or_else(|| Error::numerical("ridge solve", "symmetric eigen-decomposition failed"))?;
    let emax = eig.eigenvalues.iter().fold(0.0f64, |m, &e| m.max(e.abs()));
    let mut c = tr_mul(&eig.eigenvectors, b);
    for (i, &e) in eig.eigenvalues.iter().enumerate() {
        let inv = if emax > 0.0 && e > EIGEN_CUTOFF * emax {
            1.0 / e
        } else {
            0.0
        };
        c.row_mut(i).scale_mut(inv);
    }
    Ok(&eig.eigenvectors * c)
}

fn finite_readout(what: &str, r: LinearReadout) -> Result<LinearReadout> {
    if r.weights
        .iter()
        .chain(r.intercept.iter())
        .all(|v| v.is_finite())
    {
        Ok(r)
    } else {
        Err(Error::numerical(what, "the solution is not finite"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{DEFAULT_RCOND, LstsqBasis};
    use crate::reservoir::rls::{QrRls, Rls};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Seeded data: x with offsets, y = x W + b + noise.
    fn data(seed: u64, t: usize, n: usize, m: usize, noise: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x = DMatrix::from_fn(t, n, |_, j| 0.3 * j as f64 + rng.random::<f64>());
        let w = DMatrix::from_fn(n, m, |_, _| rng.random::<f64>() * 4.0 - 2.0);
        let mut y = &x * &w;
        for (k, mut col) in y.column_iter_mut().enumerate() {
            col.add_scalar_mut(1.0 + k as f64);
        }
        y.apply(|v| *v += noise * (rng.random::<f64>() - 0.5));
        (x, y)
    }

    fn row(m: &DMatrix<f64>, i: usize) -> Vec<f64> {
        m.row(i).iter().copied().collect()
    }

    fn max_rel(a: &LinearReadout, b: &LinearReadout) -> f64 {
        let scale = b
            .weights
            .iter()
            .chain(b.intercept.iter())
            .fold(0.0f64, |s, v| s.max(v.abs()));
        let dw = (&a.weights - &b.weights).amax();
        let db = (&a.intercept - &b.intercept).amax();
        dw.max(db) / scale
    }

    #[test]
    fn rls_equals_augmented_ridge() {
        let (x, y) = data(1, 300, 6, 2, 0.1);
        for &delta in &[1e-3, 0.5, 20.0] {
            let mut rls = Rls::new(6, 2, delta, 1.0).unwrap();
            let mut stats = RidgeStats::new(6, 2).unwrap();
            for i in 0..x.nrows() {
                rls.update(&row(&x, i), &row(&y, i)).unwrap();
                stats.accumulate(&row(&x, i), &row(&y, i)).unwrap();
            }
            assert_eq!(rls.count(), 300);
            let reference = stats.solve_augmented(delta).unwrap();
            let err = max_rel(&rls.readout(), &reference);
            assert!(err < 1e-8, "delta = {delta}: relative difference {err}");
            let mut out = [0.0; 2];
            rls.predict(&row(&x, 7), &mut out).unwrap();
            let mut out2 = [0.0; 2];
            reference.predict_row(&row(&x, 7), &mut out2).unwrap();
            assert!((out[0] - out2[0]).abs() < 1e-7 && (out[1] - out2[1]).abs() < 1e-7);
        }
    }

    #[test]
    fn rls_penalises_the_bias_unlike_ridge() {
        // Guard for the documented equivalence: a strong delta shrinks the intercept in RLS
        // (and solve_augmented), while the centred ridge leaves it unpenalised.
        let (x, y) = data(2, 200, 3, 1, 0.0);
        let mut stats = RidgeStats::new(3, 1).unwrap();
        stats.accumulate_matrix(&x, &y).unwrap();
        let aug = stats.solve_augmented(1e4).unwrap();
        let ridge = stats.solve(1e4).unwrap();
        assert!((aug.intercept[0] - ridge.intercept[0]).abs() > 1e-2);
    }

    #[test]
    fn rls_forgetting_tracks_a_change() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut rls = Rls::new(2, 1, 1e-4, 0.98).unwrap();
        for i in 0..2000 {
            let x = [rng.random::<f64>(), rng.random::<f64>()];
            let y = if i < 1000 {
                [x[0] - x[1]]
            } else {
                [3.0 * x[1] + 1.0]
            };
            rls.update(&x, &y).unwrap();
        }
        let r = rls.readout();
        assert!((r.weights[(0, 0)]).abs() < 1e-6);
        assert!((r.weights[(1, 0)] - 3.0).abs() < 1e-6);
        assert!((r.intercept[0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn ridge_to_zero_matches_lstsq() {
        let (x, y) = data(3, 500, 8, 3, 0.2);
        let mut stats = RidgeStats::new(8, 3).unwrap();
        stats.accumulate_matrix(&x, &y).unwrap();
        let ridge = stats.solve(1e-10).unwrap();
        let lstsq = LstsqBasis::new(&x, DEFAULT_RCOND)
            .unwrap()
            .solve(&y)
            .unwrap();
        let err = max_rel(&ridge, &lstsq);
        assert!(err < 1e-9, "relative difference {err}");
        // And lambda = 0 exactly.
        assert!(max_rel(&stats.solve(0.0).unwrap(), &lstsq) < 1e-9);
    }

    #[test]
    fn merge_of_halves_equals_all() {
        let (x, y) = data(5, 400, 5, 2, 0.3);
        let mut all = RidgeStats::new(5, 2).unwrap();
        let mut first = RidgeStats::new(5, 2).unwrap();
        let mut second = RidgeStats::new(5, 2).unwrap();
        for i in 0..400 {
            all.accumulate(&row(&x, i), &row(&y, i)).unwrap();
            if i < 150 {
                first.accumulate(&row(&x, i), &row(&y, i)).unwrap();
            }
        }
        second
            .accumulate_matrix(
                &x.rows(150, 250).into_owned(),
                &y.rows(150, 250).into_owned(),
            )
            .unwrap();
        first.merge(&second).unwrap();
        assert_eq!(first.count(), 400);
        for lambda in [0.0, 1e-3, 10.0] {
            let err = max_rel(&first.solve(lambda).unwrap(), &all.solve(lambda).unwrap());
            assert!(err < 1e-11, "lambda = {lambda}: {err}");
        }
        // Merging into an empty accumulator copies.
        let mut empty = RidgeStats::new(5, 2).unwrap();
        empty.merge(&all).unwrap();
        assert!(max_rel(&empty.solve(1.0).unwrap(), &all.solve(1.0).unwrap()) < 1e-15);
    }

    #[test]
    fn tiny_variance_around_large_mean_keeps_precision() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let (t, n) = (2000, 3);
        let x = DMatrix::from_fn(t, n, |_, _| 0.5 + 1e-7 * rng.random::<f64>());
        let w = [2e7, -1e7, 5e6];
        let y = DMatrix::from_fn(t, 1, |i, _| {
            (0..n).map(|j| w[j] * (x[(i, j)] - 0.5)).sum::<f64>() + 0.25
        });
        let mut stats = RidgeStats::new(n, 1).unwrap();
        for i in 0..t {
            stats.accumulate(&row(&x, i), &row(&y, i)).unwrap();
        }
        let r = stats.solve(0.0).unwrap();
        for (j, &wj) in w.iter().enumerate() {
            assert!(
                ((r.weights[(j, 0)] - wj) / wj).abs() < 1e-6,
                "weight {j}: {}",
                r.weights[(j, 0)]
            );
        }
        let resid = (r.predict(&x).unwrap() - &y).amax();
        assert!(resid < 1e-6, "residual {resid}");
    }

    #[test]
    fn singular_features_fall_back_to_minimum_norm() {
        let (x0, y) = data(7, 100, 2, 1, 0.0);
        // Third column duplicates the first.
        let x = DMatrix::from_fn(100, 3, |i, j| x0[(i, [0, 1, 0][j])]);
        let mut stats = RidgeStats::new(3, 1).unwrap();
        stats.accumulate_matrix(&x, &y).unwrap();
        let r = stats.solve(0.0).unwrap();
        assert!(
            (r.weights[(0, 0)] - r.weights[(2, 0)]).abs() < 1e-8,
            "minimum norm splits"
        );
        assert!((r.predict(&x).unwrap() - &y).amax() < 1e-9);
    }

    #[test]
    fn bad_input_gives_errors() {
        let mut stats = RidgeStats::new(2, 1).unwrap();
        assert!(matches!(
            stats.solve(1.0),
            Err(Error::InvalidParameter { .. })
        ));
        assert!(matches!(
            stats.accumulate(&[1.0], &[1.0]),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            stats.accumulate(&[1.0, 2.0], &[]),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            stats.accumulate(&[1.0, f64::NAN], &[1.0]),
            Err(Error::NonFinite { .. })
        ));
        assert_eq!(stats.count(), 0);
        assert!(
            stats
                .accumulate_matrix(&DMatrix::zeros(3, 2), &DMatrix::zeros(4, 1))
                .is_err()
        );
        let mut bad = DMatrix::zeros(3, 1);
        bad[(1, 0)] = f64::INFINITY;
        assert!(
            stats
                .accumulate_matrix(&DMatrix::zeros(3, 2), &bad)
                .is_err()
        );
        assert!(stats.merge(&RidgeStats::new(3, 1).unwrap()).is_err());
        stats.accumulate(&[1.0, 2.0], &[3.0]).unwrap();
        assert!(stats.solve(-1.0).is_err());
        assert!(stats.solve(f64::NAN).is_err());
        assert!(stats.solve_augmented(-1.0).is_err());
        assert!(RidgeStats::new(0, 1).is_err());

        for f in [0.0, -0.5, 1.5, f64::NAN] {
            match Rls::new(2, 1, 1.0, f) {
                Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, "forgetting"),
                other => panic!("forgetting = {f}: expected an error, got {other:?}"),
            }
        }
        match Rls::new(2, 1, 0.0, 1.0) {
            Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, "delta"),
            other => panic!("expected an error, got {other:?}"),
        }
        let mut rls = Rls::new(2, 1, 1.0, 1.0).unwrap();
        assert!(rls.update(&[1.0], &[1.0]).is_err());
        assert!(rls.update(&[1.0, 2.0], &[1.0, 2.0]).is_err());
        assert!(rls.update(&[f64::NAN, 2.0], &[1.0]).is_err());
        assert!(rls.update(&[1.0, 2.0], &[f64::NEG_INFINITY]).is_err());
        assert_eq!(rls.count(), 0);
        assert!(rls.predict(&[1.0, 2.0], &mut [0.0; 2]).is_err());
        assert!(rls.predict(&[1.0, 2.0, 3.0], &mut [0.0; 1]).is_err());
    }

    #[test]
    fn qr_rls_equals_classic_rls_and_survives_collinear_features() {
        let mut qr = QrRls::new(2, 1, 1e-3, 1.0).unwrap();
        let mut rls = Rls::new(2, 1, 1e-3, 1.0).unwrap();
        for i in 0..200 {
            let x = [(i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()];
            let y = [2.0 * x[0] - x[1] + 0.5];
            qr.update(&x, &y).unwrap();
            rls.update(&x, &y).unwrap();
        }
        let (a, b) = (qr.readout(), rls.readout());
        assert!((a.weights.clone() - b.weights.clone()).amax() < 1e-9);
        assert!((a.intercept[0] - b.intercept[0]).abs() < 1e-9);
        // A duplicated column at a weak prior: the square-root form still fits exactly.
        let mut qr = QrRls::new(3, 1, 1e-12, 1.0).unwrap();
        for i in 0..300 {
            let t = i as f64 * 0.01;
            let x = [t.sin(), t.sin() * (1.0 + 1e-9), t.cos()];
            qr.update(&x, &[3.0 * x[0] + x[2] - 1.0]).unwrap();
        }
        let r = qr.readout();
        let x = [0.3f64.sin(), 0.3f64.sin() * (1.0 + 1e-9), 0.3f64.cos()];
        let mut out = [0.0];
        r.predict_row(&x, &mut out).unwrap();
        assert!(
            (out[0] - (3.0 * x[0] + x[2] - 1.0)).abs() < 1e-6,
            "{}",
            out[0]
        );
        assert!(QrRls::new(0, 1, 1.0, 1.0).is_err());
        assert!(QrRls::new(1, 1, 0.0, 1.0).is_err());
        assert!(QrRls::new(1, 1, 1.0, 1.5).is_err());
    }
}
