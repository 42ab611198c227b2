//! Least squares that survives nearly collinear features.
//!
//! Reservoir features such as `m_x` and `m_x^2` of a weakly driven node are almost
//! collinear, so the normal equations `X'X w = X'y` lose half the digits (the condition
//! number is squared) and a plain inverse of `X'X` amplifies rounding noise into huge
//! weights. [`LstsqBasis`] instead standardises the columns, factors the T x N matrix with
//! a blocked Householder QR (backward stable, `O(T N^2)` mostly in matrix products), takes
//! the SVD of the small N x N factor R and keeps the singular values above a relative
//! cutoff. The resulting orthonormal basis `Q_r` of the column space gives
//! minimum-norm least-squares readouts ([`LstsqBasis::solve`]) and in-sample capacities
//! `C = ||Q_r' z||^2 / ||z||^2` ([`LstsqBasis::captured_fraction`], Dambre et al. 2012,
//! see `reference/ipc.md` §3) from the same factorisation.
//!
//! ```
//! use nalgebra::DMatrix;
//! use swrc::linalg::{LstsqBasis, DEFAULT_RCOND};
//!
//! // y = 2 x0 - x1 + 3, with a duplicated (collinear) column.
//! let x = DMatrix::from_row_slice(4, 3, &[0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 2.0, 1.0, 2.0, 3.0, 5.0, 3.0]);
//! let y = DMatrix::from_fn(4, 1, |i, _| 2.0 * x[(i, 0)] - x[(i, 1)] + 3.0);
//! let basis = LstsqBasis::new(&x, DEFAULT_RCOND)?;
//! assert_eq!(basis.rank(), 2);
//! let readout = basis.solve(&y)?;
//! let yhat = readout.predict(&x)?;
//! assert!((yhat - y).amax() < 1e-12);
//! # Ok::<(), swrc::Error>(())
//! ```

use nalgebra::{DMatrix, DMatrixView, DVector, Dyn, Matrix, SVD, Storage};

/// A column-major view with run-time strides (used for transposed views).
type StridedView<'a> = DMatrixView<'a, f64, Dyn, Dyn>;

use crate::{Error, Result};
use std::sync::OnceLock;

/// Default relative singular-value cutoff: singular values of the standardised feature
/// matrix at or below `1e-10` times the largest are treated as zero (`reference/ipc.md` §3).
pub const DEFAULT_RCOND: f64 = 1e-10;

/// Panel width of the blocked Householder QR.
const QR_BLOCK: usize = 32;

/// An orthonormal basis of the column space of a centred, standardised feature matrix,
/// with everything needed to solve least-squares problems and score targets against it.
///
/// Built once from X (T x N, rows = samples, columns = features), it answers any number of
/// targets: [`solve`](Self::solve) for readout weights, [`captured_fraction`](Self::captured_fraction)
/// and [`captured_fractions`](Self::captured_fractions) for capacities.
///
/// Columns are centred (equivalent to fitting a bias) and divided by their standard deviation
/// so that the rank cutoff does not depend on feature units. Constant columns are dropped
/// (they carry nothing once centred) and get weight 0.
#[derive(Debug, Clone)]
pub struct LstsqBasis {
    n_samples: usize,
    n_features: usize,
    rcond: f64,
    /// Column means of the original X, length N.
    means: Vec<f64>,
    /// Column standard deviations (population, divided by T), length N; 0 for dropped columns.
    stds: Vec<f64>,
    /// Indices of the kept (non-constant) columns, increasing.
    kept: Vec<usize>,
    /// All singular values of the standardised kept columns, descending.
    singular_values: Vec<f64>,
    /// The QR reflectors of the standardised kept columns (none without any).
    reflectors: Option<Reflectors>,
    /// Left singular vectors of R for the retained directions, k x r (r: the rank).
    u_r: DMatrix<f64>,
    /// Orthonormal basis of the retained column space, T x r: `Q U_R[:, ..r]`, formed on
    /// first use (a fit needs only its projections, from the reflectors).
    q: OnceLock<DMatrix<f64>>,
    /// Right singular vectors of the retained directions, n_kept x r.
    v: DMatrix<f64>,
}

impl LstsqBasis {
    /// Factor the feature matrix `x` (T x N) with the relative singular-value cutoff `rcond`.
    ///
    /// Each column is centred and divided by its standard deviation; constant columns are
    /// dropped. The standardised matrix is factored by Householder QR and the SVD of its
    /// R factor; singular values `> rcond * largest` define the rank r and the basis
    /// `Q_r = Q U_R[:, ..r]`. Callers normally pass [`DEFAULT_RCOND`].
    ///
    /// # Errors
    /// * [`Error::Shape`] if `x` has fewer than 2 rows or no column;
    /// * [`Error::NonFinite`] if `x` contains NaN or infinity;
    /// * [`Error::InvalidParameter`] if `rcond` is not in `[0, 1)`;
    /// * [`Error::Numerical`] if the SVD does not converge.
    pub fn new(x: &DMatrix<f64>, rcond: f64) -> Result<Self> {
        let (t, n) = x.shape();
        if t < 2 {
            return Err(Error::shape(
                "feature matrix x (rows = samples)",
                "at least 2 rows",
                format!("{t} x {n}"),
            ));
        }
        if n == 0 {
            return Err(Error::shape(
                "feature matrix x (columns = features)",
                "at least 1 column",
                format!("{t} x {n}"),
            ));
        }
        if !(rcond.is_finite() && (0.0..1.0).contains(&rcond)) {
            return Err(Error::invalid("rcond", rcond, "a finite number in [0, 1)"));
        }
        check_finite_matrix("feature matrix x", x)?;

        // Centre and standardise; keep the non-constant columns.
        let mut means = vec![0.0; n];
        let mut stds = vec![0.0; n];
        let mut kept = Vec::with_capacity(n);
        for j in 0..n {
            let col = x.column(j);
            let col = col.as_slice();
            let first = col[0];
            let constant = col.iter().all(|&v| v == first);
            let mu = mean(col);
            means[j] = mu;
            if constant {
                continue;
            }
            let sd = std_about(col, mu);
            if sd > 0.0 && sd.is_finite() {
                stds[j] = sd;
                kept.push(j);
            }
        }
        let nk = kept.len();
        if nk == 0 {
            return Ok(Self {
                n_samples: t,
                n_features: n,
                rcond,
                means,
                stds,
                kept,
                singular_values: Vec::new(),
                reflectors: None,
                u_r: DMatrix::zeros(0, 0),
                q: OnceLock::new(),
                v: DMatrix::zeros(0, 0),
            });
        }
        let mut a = DMatrix::<f64>::zeros(t, nk);
        for (jk, &j) in kept.iter().enumerate() {
            let (mu, inv) = (means[j], 1.0 / stds[j]);
            let src = x.column(j);
            let mut dst = a.column_mut(jk);
            for (d, s) in dst.iter_mut().zip(src.iter()) {
                *d = (s - mu) * inv;
            }
        }

        let qr = BlockedQr::factor(a);
        let k = qr.n_reflectors();
        let r_mat = qr.r();
        let max_niter = 200 * k.max(nk) + 1000;
        let svd = SVD::try_new(r_mat, true, true, f64::EPSILON, max_niter).ok_or_else(|| {
            Error::numerical(
                "LstsqBasis::new",
                format!(
                    "SVD of the {k} x {nk} R factor did not converge in {max_niter} iterations"
                ),
            )
        })?;
        let singular_values: Vec<f64> = svd.singular_values.iter().copied().collect();
        let smax = singular_values.first().copied().unwrap_or(0.0);
        let rank = if smax > 0.0 {
            singular_values
                .iter()
                .take_while(|&&s| s > rcond * smax)
                .count()
        } else {
            0
        };
        let (u_r, v_t) = match (svd.u, svd.v_t) {
            (Some(u), Some(v_t)) => (u, v_t),
            _ => {
                return Err(Error::numerical(
                    "LstsqBasis::new",
                    "SVD returned no singular vectors",
                ));
            }
        };
        let u_r = u_r.columns(0, rank).into_owned();
        let v = v_t.view((0, 0), (rank, nk)).transpose();

        Ok(Self {
            n_samples: t,
            n_features: n,
            rcond,
            means,
            stds,
            kept,
            singular_values,
            reflectors: Some(qr.reflectors),
            u_r,
            q: OnceLock::new(),
            v,
        })
    }

    /// Numerical rank r: the number of singular values above `cutoff() * largest`.
    pub fn rank(&self) -> usize {
        self.u_r.ncols()
    }

    /// The relative singular-value cutoff (`rcond`) this basis was built with.
    pub fn cutoff(&self) -> f64 {
        self.rcond
    }

    /// All singular values of the centred, standardised non-constant columns, in descending
    /// order (length `min(T, number of non-constant columns)`), including the discarded ones.
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }

    /// Number of samples T (rows of the feature matrix).
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// Number of features N (columns of the feature matrix, constant ones included).
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// Indices of the columns that were kept (the non-constant ones), in increasing order.
    pub fn kept_columns(&self) -> &[usize] {
        &self.kept
    }

    /// The orthonormal basis `Q_r` (T x r) of the centred feature column space.
    pub fn basis(&self) -> &DMatrix<f64> {
        self.q.get_or_init(|| {
            // Q_r = Q [U_R[:, ..r]; 0], by applying the reflectors to the padded U_R.
            let mut q = DMatrix::<f64>::zeros(self.n_samples, self.rank());
            if let Some(reflectors) = &self.reflectors {
                q.view_mut((0, 0), self.u_r.shape()).copy_from(&self.u_r);
                reflectors.apply_q(&mut q);
            }
            q
        })
    }

    /// `Q_r' y` (r x M) from the reflectors, `U_R[:, ..r]' (Q' y)[..k]`: the same
    /// projection as `basis()' y` without forming the basis, which is most of a fit's work.
    fn project(&self, mut y: DMatrix<f64>) -> DMatrix<f64> {
        let Some(reflectors) = &self.reflectors else {
            return DMatrix::zeros(0, y.ncols());
        };
        reflectors.apply_qt(&mut y);
        tr_mul(&self.u_r, &y.rows(0, self.u_r.nrows()))
    }

    /// Minimum-norm least-squares readout for each column of `y` (T x M).
    ///
    /// The weights are fitted on the centred, standardised features (with the rank cutoff)
    /// and returned in the original feature units with an intercept, so that
    /// `prediction = x_row . w + b`; this equals a least-squares fit with a bias.
    /// Dropped (constant) columns get weight 0.
    ///
    /// # Errors
    /// * [`Error::Shape`] if `y` does not have T rows or has no column;
    /// * [`Error::NonFinite`] if `y` contains NaN or infinity.
    pub fn solve(&self, y: &DMatrix<f64>) -> Result<LinearReadout> {
        let (t, m) = y.shape();
        if t != self.n_samples || m == 0 {
            return Err(Error::shape(
                "targets y",
                format!(
                    "{} rows (one per sample) and at least 1 column",
                    self.n_samples
                ),
                format!("{t} x {m}"),
            ));
        }
        check_finite_matrix("targets y", y)?;
        let mut yc = y.clone();
        let mut y_mean = DVector::<f64>::zeros(m);
        for c in 0..m {
            let mut col = yc.column_mut(c);
            let mu = mean(col.as_slice());
            y_mean[c] = mu;
            col.add_scalar_mut(-mu);
        }
        let r = self.rank();
        let mut weights = DMatrix::<f64>::zeros(self.n_features, m);
        if r > 0 {
            // w_std = V_r S_r^-1 Q_r' y_c.
            let mut c = self.project(yc);
            for i in 0..r {
                let inv = 1.0 / self.singular_values[i];
                c.row_mut(i).scale_mut(inv);
            }
            let w_std = &self.v * c;
            for (jk, &j) in self.kept.iter().enumerate() {
                let inv = 1.0 / self.stds[j];
                for col in 0..m {
                    weights[(j, col)] = w_std[(jk, col)] * inv;
                }
            }
        }
        let mut intercept = y_mean;
        for col in 0..m {
            let mut s = 0.0;
            for &j in &self.kept {
                s += weights[(j, col)] * self.means[j];
            }
            intercept[col] -= s;
        }
        Ok(LinearReadout { weights, intercept })
    }

    /// In-sample capacity of one target: `C = ||Q_r' (z - mean z)||^2 / ||z - mean z||^2`,
    /// the fraction of the centred target's variance in the feature column space
    /// (`reference/ipc.md` §3). It lies in `[0, 1]` (clamped against rounding).
    ///
    /// # Errors
    /// * [`Error::Shape`] if `z.len() != T`;
    /// * [`Error::NonFinite`] for NaN or infinity in `z`;
    /// * [`Error::InvalidParameter`] if `z` is constant (its capacity is undefined).
    pub fn captured_fraction(&self, z: &[f64]) -> Result<f64> {
        let zm = DMatrix::from_column_slice(z.len(), 1, z);
        if z.len() != self.n_samples {
            return Err(Error::shape(
                "target z",
                format!("length {} (one per sample)", self.n_samples),
                z.len(),
            ));
        }
        Ok(self.captured_fractions_owned(zm)?[0])
    }

    /// Batch version of [`captured_fraction`](Self::captured_fraction): the capacity of each
    /// column of `z` (T x M), computed with one matrix product `Q_r' Z`.
    ///
    /// # Errors
    /// * [`Error::Shape`] if `z` does not have T rows;
    /// * [`Error::NonFinite`] for NaN or infinity in `z`;
    /// * [`Error::InvalidParameter`] if a column of `z` is constant (names the column).
    pub fn captured_fractions(&self, z: &DMatrix<f64>) -> Result<Vec<f64>> {
        self.check_targets(z)?;
        self.captured_fractions_owned(z.clone())
    }

    /// [`captured_fractions`](Self::captured_fractions) that centres `z` in place instead of
    /// copying it (for large batches of generated targets).
    ///
    /// # Errors
    /// As [`captured_fractions`](Self::captured_fractions).
    pub fn captured_fractions_owned(&self, mut z: DMatrix<f64>) -> Result<Vec<f64>> {
        self.check_targets(&z)?;
        let m = z.ncols();
        let mut norms = vec![0.0; m];
        for (c, norm) in norms.iter_mut().enumerate() {
            let mut col = z.column_mut(c);
            let mu = mean(col.as_slice());
            col.add_scalar_mut(-mu);
            let nrm2 = dot(col.as_slice(), col.as_slice());
            if nrm2.is_nan() || nrm2 <= 0.0 {
                return Err(Error::invalid(
                    &format!("target column {c}"),
                    "a constant series",
                    "a target with nonzero variance",
                ));
            }
            *norm = nrm2;
        }
        if self.rank() == 0 {
            return Ok(vec![0.0; m]);
        }
        let p = tr_mul(self.basis(), &z);
        Ok((0..m)
            .map(|c| (p.column(c).norm_squared() / norms[c]).clamp(0.0, 1.0))
            .collect())
    }

    fn check_targets(&self, z: &DMatrix<f64>) -> Result<()> {
        let (t, m) = z.shape();
        if t != self.n_samples {
            return Err(Error::shape(
                "targets z",
                format!("{} rows (one per sample)", self.n_samples),
                format!("{t} x {m}"),
            ));
        }
        check_finite_matrix("targets z", z)
    }
}

/// A linear readout `y = x . w + b` in original feature units: what a least-squares or
/// ridge fit returns, ready to predict one row at a time or a whole block.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearReadout {
    /// Weights, N x M (features x outputs).
    pub weights: DMatrix<f64>,
    /// Intercepts, length M.
    pub intercept: DVector<f64>,
}

impl LinearReadout {
    /// Number of input features N.
    pub fn n_features(&self) -> usize {
        self.weights.nrows()
    }

    /// Number of outputs M.
    pub fn n_outputs(&self) -> usize {
        self.weights.ncols()
    }

    /// Predictions for every row of `x` (T x N), returned as T x M.
    ///
    /// # Errors
    /// * [`Error::Shape`] if `x` does not have N columns or the readout itself is inconsistent;
    /// * [`Error::NonFinite`] for NaN or infinity in `x`.
    pub fn predict(&self, x: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        self.check_consistent()?;
        if x.ncols() != self.n_features() {
            return Err(Error::shape(
                "features x",
                format!("{} columns (features)", self.n_features()),
                format!("{} x {}", x.nrows(), x.ncols()),
            ));
        }
        check_finite_matrix("features x", x)?;
        // Row by row with the same dot product as `predict_row`, so that a batch prediction
        // equals the streamed one bit for bit (fitted weights can be large and cancel, and a
        // different summation order would show in the last digits of a score).
        let mut out = DMatrix::<f64>::zeros(x.nrows(), self.n_outputs());
        let mut row = vec![0.0; x.ncols()];
        for r in 0..x.nrows() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = x[(r, j)];
            }
            for (c, &b) in self.intercept.iter().enumerate() {
                out[(r, c)] = b + dot(self.weights.column(c).as_slice(), &row);
            }
        }
        Ok(out)
    }

    /// Prediction for one feature row `x` (length N), written to `out` (length M).
    /// Does not allocate.
    ///
    /// # Errors
    /// * [`Error::Shape`] if `x.len() != N` or `out.len() != M`;
    /// * [`Error::NonFinite`] for NaN or infinity in `x`.
    pub fn predict_row(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        self.check_consistent()?;
        if x.len() != self.n_features() {
            return Err(Error::shape(
                "feature row x",
                format!("length {}", self.n_features()),
                x.len(),
            ));
        }
        if out.len() != self.n_outputs() {
            return Err(Error::shape(
                "output row",
                format!("length {}", self.n_outputs()),
                out.len(),
            ));
        }
        check_finite_slice("feature row x", x)?;
        for (c, o) in out.iter_mut().enumerate() {
            *o = self.intercept[c] + dot(self.weights.column(c).as_slice(), x);
        }
        Ok(())
    }

    fn check_consistent(&self) -> Result<()> {
        if self.intercept.len() != self.weights.ncols() {
            return Err(Error::shape(
                "readout intercept",
                format!("length {} (one per output)", self.weights.ncols()),
                self.intercept.len(),
            ));
        }
        Ok(())
    }
}

/// `A' B` through matrixmultiply (nalgebra's `tr_mul` is a loop of dot products).
///
/// nalgebra only hands products with every dimension above 5 to matrixmultiply; its
/// fallback for small products mishandles a transposed (row-strided) view, so small
/// products go through `tr_mul` instead.
pub(crate) fn tr_mul<S>(a: &DMatrix<f64>, b: &Matrix<f64, Dyn, Dyn, S>) -> DMatrix<f64>
where
    S: Storage<f64, Dyn, Dyn>,
{
    let (ra, ca) = a.shape();
    let cb = b.ncols();
    debug_assert_eq!(ra, b.nrows());
    if ra <= 5 || ca <= 5 || cb <= 5 {
        return a.tr_mul(b);
    }
    let mut out = DMatrix::<f64>::zeros(ca, cb);
    let at = StridedView::from_slice_with_strides(a.as_slice(), ca, ra, ra, 1);
    out.gemm(1.0, &at, b, 0.0);
    out
}

/// Error for the first NaN or infinity of a matrix, with its (row, column).
pub(crate) fn check_finite_matrix(what: &str, x: &DMatrix<f64>) -> Result<()> {
    let nrows = x.nrows().max(1);
    match x.as_slice().iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(idx) => Err(Error::NonFinite {
            what: what.to_string(),
            index: format!("(row {}, column {})", idx % nrows, idx / nrows),
            value: x.as_slice()[idx],
        }),
    }
}

/// Error for the first NaN or infinity of a slice, with its index.
pub(crate) fn check_finite_slice(what: &str, x: &[f64]) -> Result<()> {
    match x.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(idx) => Err(Error::NonFinite {
            what: what.to_string(),
            index: idx.to_string(),
            value: x[idx],
        }),
    }
}

/// Mean with one correction pass (accurate for large means and tiny spreads).
fn mean(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let m0 = x.iter().sum::<f64>() / n;
    m0 + x.iter().map(|v| v - m0).sum::<f64>() / n
}

/// Population standard deviation about `mu`, scaled against overflow and underflow.
fn std_about(x: &[f64], mu: f64) -> f64 {
    let scale = x.iter().fold(0.0f64, |acc, v| acc.max((v - mu).abs()));
    if !scale.is_finite() || scale <= 0.0 {
        return 0.0;
    }
    let inv = 1.0 / scale;
    let ss: f64 = x
        .iter()
        .map(|v| {
            let d = (v - mu) * inv;
            d * d
        })
        .sum();
    scale * (ss / x.len() as f64).sqrt()
}

/// Dot product with four accumulators (vectorises; deterministic order).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut s = [0.0f64; 4];
    for (x, y) in ca.zip(cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// `y += alpha x`.
#[inline]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// One panel of reflectors in compact WY form: `H_j0 ... H_j1-1 = I - V T V'`.
#[derive(Debug, Clone)]
struct ReflectorBlock {
    /// First row/column of the block.
    j0: usize,
    /// Explicit reflector vectors, (T - j0) x nb, unit diagonal, zeros above.
    v: DMatrix<f64>,
    /// Upper-triangular nb x nb factor.
    t: DMatrix<f64>,
}

/// Blocked Householder QR (LAPACK `dgeqrf`/`dlarft`/`dlarfb` scheme): panels of
/// [`QR_BLOCK`] columns are factored with level-2 operations, the trailing matrix is
/// updated with matrix products.
struct BlockedQr {
    /// R in the upper triangle (reflector tails below it, not used afterwards).
    a: DMatrix<f64>,
    reflectors: Reflectors,
}

/// Q of a [`BlockedQr`] as its blocks of reflectors, first block first: all that applying
/// Q or Q' needs, without the factored matrix.
#[derive(Debug, Clone)]
struct Reflectors(Vec<ReflectorBlock>);

impl BlockedQr {
    fn factor(mut a: DMatrix<f64>) -> Self {
        let (t, n) = a.shape();
        let k = t.min(n);
        let mut blocks = Vec::with_capacity(k.div_ceil(QR_BLOCK));
        let mut j0 = 0;
        while j0 < k {
            let j1 = (j0 + QR_BLOCK).min(k);
            let nb = j1 - j0;
            let mut tau = vec![0.0; nb];
            Self::factor_panel(&mut a, j0, j1, &mut tau);
            let m = t - j0;
            let v = DMatrix::from_fn(m, nb, |r, l| match r.cmp(&l) {
                std::cmp::Ordering::Less => 0.0,
                std::cmp::Ordering::Equal => 1.0,
                std::cmp::Ordering::Greater => a[(j0 + r, j0 + l)],
            });
            // T factor (dlarft, forward, columnwise) from the Gram matrix V'V.
            let g = tr_mul(&v, &v);
            let mut tm = DMatrix::<f64>::zeros(nb, nb);
            for i in 0..nb {
                tm[(i, i)] = tau[i];
                for l in 0..i {
                    let mut s = 0.0;
                    for p in l..i {
                        s += tm[(l, p)] * g[(p, i)];
                    }
                    tm[(l, i)] = -tau[i] * s;
                }
            }
            // Trailing update: A2 <- (I - V T' V') A2.
            if j1 < n {
                let n2 = n - j1;
                let w = tm.tr_mul(&tr_mul(&v, &a.view((j0, j1), (m, n2))));
                a.view_mut((j0, j1), (m, n2)).gemm(-1.0, &v, &w, 1.0);
            }
            blocks.push(ReflectorBlock { j0, v, t: tm });
            j0 = j1;
        }
        Self {
            a,
            reflectors: Reflectors(blocks),
        }
    }

    /// Unblocked Householder factorisation of columns `j0..j1` (rows `j..T` for reflector j).
    fn factor_panel(a: &mut DMatrix<f64>, j0: usize, j1: usize, tau: &mut [f64]) {
        let t = a.nrows();
        let data = a.as_mut_slice();
        for j in j0..j1 {
            let (left, right) = data.split_at_mut((j + 1) * t);
            let x = &mut left[j * t + j..];
            let alpha = x[0];
            let sigma = dot(&x[1..], &x[1..]);
            if sigma == 0.0 {
                tau[j - j0] = 0.0;
                continue;
            }
            let norm = (alpha * alpha + sigma).sqrt();
            let beta = if alpha <= 0.0 { norm } else { -norm };
            let tj = (beta - alpha) / beta;
            tau[j - j0] = tj;
            let scale = 1.0 / (alpha - beta);
            for v in x[1..].iter_mut() {
                *v *= scale;
            }
            x[0] = beta;
            let v = &x[1..];
            for c in (j + 1)..j1 {
                let off = (c - j - 1) * t + j;
                let col = &mut right[off..off + (t - j)];
                let w = tj * (col[0] + dot(v, &col[1..]));
                col[0] -= w;
                axpy(-w, v, &mut col[1..]);
            }
        }
    }

    fn n_reflectors(&self) -> usize {
        self.a.nrows().min(self.a.ncols())
    }

    /// The k x N upper-trapezoidal factor R.
    fn r(&self) -> DMatrix<f64> {
        let k = self.n_reflectors();
        DMatrix::from_fn(
            k,
            self.a.ncols(),
            |i, j| if j >= i { self.a[(i, j)] } else { 0.0 },
        )
    }
}

impl Reflectors {
    /// `B <- Q' B` for B with T rows, `Q' = H_k-1 ... H_1 H_0` (each block's
    /// `I - V T' V'`, as the factorisation applied it to the trailing columns).
    fn apply_qt(&self, b: &mut DMatrix<f64>) {
        let nc = b.ncols();
        if nc == 0 {
            return;
        }
        let t = b.nrows();
        for blk in &self.0 {
            let m = t - blk.j0;
            let w = blk.t.tr_mul(&tr_mul(&blk.v, &b.view((blk.j0, 0), (m, nc))));
            b.view_mut((blk.j0, 0), (m, nc)).gemm(-1.0, &blk.v, &w, 1.0);
        }
    }

    /// `B <- Q B` for B with T rows, `Q = H_0 H_1 ... H_k-1`.
    fn apply_q(&self, b: &mut DMatrix<f64>) {
        let nc = b.ncols();
        if nc == 0 {
            return;
        }
        let t = b.nrows();
        for blk in self.0.iter().rev() {
            let m = t - blk.j0;
            let w = &blk.t * tr_mul(&blk.v, &b.view((blk.j0, 0), (m, nc)));
            b.view_mut((blk.j0, 0), (m, nc)).gemm(-1.0, &blk.v, &w, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_matrix(rng: &mut ChaCha8Rng, t: usize, n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(t, n, |_, _| rng.random::<f64>() - 0.5)
    }

    #[test]
    fn blocked_qr_reconstructs_and_is_orthonormal() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for &(t, n) in &[(200usize, 70usize), (50, 50), (40, 90), (300, 33)] {
            let a = random_matrix(&mut rng, t, n);
            let qr = BlockedQr::factor(a.clone());
            let k = qr.n_reflectors();
            let mut q = DMatrix::<f64>::zeros(t, k);
            for i in 0..k {
                q[(i, i)] = 1.0;
            }
            qr.reflectors.apply_q(&mut q);
            let err = (&q * qr.r() - &a).amax();
            assert!(err < 1e-12, "({t},{n}) reconstruction error {err}");
            let orth = (q.transpose() * &q - DMatrix::<f64>::identity(k, k)).amax();
            assert!(orth < 1e-12, "({t},{n}) orthogonality error {orth}");
        }
    }

    /// The fit's projection from the reflectors equals the one through the formed basis,
    /// and that basis is orthonormal and spans the standardised columns.
    #[test]
    fn projection_from_the_reflectors_equals_the_formed_basis() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for &(t, n) in &[(300usize, 70usize), (90, 40), (64, 33)] {
            let mut x = random_matrix(&mut rng, t, n);
            // A rank-deficient block, as a feature set with redundant columns is.
            for j in n - 5..n {
                let c = x.column(0) * 0.5 + x.column(1) * (j as f64);
                x.set_column(j, &c);
            }
            let basis = LstsqBasis::new(&x, DEFAULT_RCOND).unwrap();
            assert_eq!(basis.rank(), n - 5);
            let y = random_matrix(&mut rng, t, 3);
            let implicit = basis.project(y.clone());
            let q = basis.basis();
            let explicit = tr_mul(q, &y);
            assert!((implicit - explicit).amax() < 1e-12);
            let r = basis.rank();
            assert!((q.transpose() * q - DMatrix::<f64>::identity(r, r)).amax() < 1e-12);
        }
    }

    #[test]
    fn solve_matches_reference_and_original_units() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (t, n) = (400, 6);
        // Features with large offsets and very different scales.
        let mut x = random_matrix(&mut rng, t, n);
        for j in 0..n {
            let (s, o) = (10f64.powi(j as i32 - 3), 0.5 + j as f64);
            x.column_mut(j).apply(|v| *v = o + s * *v);
        }
        let w_true = DVector::from_fn(n, |j, _| (j as f64 + 1.0) / 10f64.powi(j as i32 - 3));
        let noise = random_matrix(&mut rng, t, 1);
        let y = DMatrix::from_fn(t, 1, |i, _| {
            x.row(i).transpose().dot(&w_true) + 2.0 + 1e-3 * noise[(i, 0)]
        });
        let basis = LstsqBasis::new(&x, DEFAULT_RCOND).unwrap();
        assert_eq!(basis.rank(), n);
        let ro = basis.solve(&y).unwrap();
        // Reference: normal equations of the augmented, column-scaled problem.
        let mut xa = DMatrix::<f64>::zeros(t, n + 1);
        xa.view_mut((0, 0), (t, n)).copy_from(&x);
        xa.column_mut(n).fill(1.0);
        let sol = xa.clone().svd(true, true).solve(&y, 1e-14).unwrap();
        for j in 0..n {
            let rel = (ro.weights[(j, 0)] - sol[(j, 0)]).abs() / sol[(j, 0)].abs();
            assert!(
                rel < 1e-8,
                "weight {j}: {} vs {}",
                ro.weights[(j, 0)],
                sol[(j, 0)]
            );
        }
        assert!((ro.intercept[0] - sol[(n, 0)]).abs() < 1e-6);
        let yhat = ro.predict(&x).unwrap();
        let mut row = [0.0];
        ro.predict_row(x.row(5).transpose().as_slice(), &mut row)
            .unwrap();
        assert!((row[0] - yhat[(5, 0)]).abs() < 1e-10);
    }

    #[test]
    fn collinear_and_constant_columns() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let t = 500;
        let base = random_matrix(&mut rng, t, 3);
        // Columns: a, b, const, a + 1e-14-ish copy, 2b + c (exactly dependent), c.
        let x = DMatrix::from_fn(t, 6, |i, j| match j {
            0 => base[(i, 0)],
            1 => base[(i, 1)],
            2 => 0.7,
            3 => 3.0 * base[(i, 0)] + 1.0,
            4 => 2.0 * base[(i, 1)] + base[(i, 2)],
            _ => base[(i, 2)],
        });
        let basis = LstsqBasis::new(&x, DEFAULT_RCOND).unwrap();
        assert_eq!(basis.rank(), 3);
        assert_eq!(basis.kept_columns(), &[0, 1, 3, 4, 5]);
        let y = DMatrix::from_fn(t, 2, |i, c| {
            if c == 0 {
                base[(i, 0)] - base[(i, 2)]
            } else {
                4.0
            }
        });
        let ro = basis.solve(&y).unwrap();
        assert_eq!(ro.weights[(2, 0)], 0.0);
        let err = (ro.predict(&x).unwrap() - &y).amax();
        assert!(err < 1e-10, "err {err}");
        assert!(ro.weights.iter().all(|w| w.abs() < 10.0), "minimum norm");
        let c = basis.captured_fraction(y.column(0).as_slice()).unwrap();
        assert!((c - 1.0).abs() < 1e-12);
        let q = basis.basis();
        let orth = (q.transpose() * q - DMatrix::<f64>::identity(3, 3)).amax();
        assert!(orth < 1e-12);
    }

    #[test]
    fn fewer_samples_than_features() {
        // Centring removes one dimension: rank T - 1, and any target is fitted exactly.
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let x = random_matrix(&mut rng, 20, 50);
        let basis = LstsqBasis::new(&x, DEFAULT_RCOND).unwrap();
        assert_eq!(basis.rank(), 19);
        assert_eq!(basis.singular_values().len(), 20);
        let y = random_matrix(&mut rng, 20, 2);
        let ro = basis.solve(&y).unwrap();
        assert!((ro.predict(&x).unwrap() - &y).amax() < 1e-10);
        let c = basis.captured_fractions(&y).unwrap();
        assert!(c.iter().all(|&c| (c - 1.0).abs() < 1e-12));
    }

    #[test]
    fn captured_fraction_of_independent_target_is_about_r_over_t() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (t, n, m) = (2000, 40, 200);
        let x = random_matrix(&mut rng, t, n);
        let z = random_matrix(&mut rng, t, m);
        let basis = LstsqBasis::new(&x, DEFAULT_RCOND).unwrap();
        let c = basis.captured_fractions(&z).unwrap();
        let mean_c = c.iter().sum::<f64>() / m as f64;
        let expected = n as f64 / (t as f64 - 1.0);
        assert!(
            (mean_c / expected - 1.0).abs() < 0.1,
            "{mean_c} vs {expected}"
        );
        let single = basis.captured_fraction(z.column(7).as_slice()).unwrap();
        assert!((single - c[7]).abs() < 1e-14);
    }

    #[test]
    fn bad_input_gives_errors() {
        let x = DMatrix::from_fn(10, 2, |i, j| (i * (j + 1)) as f64);
        assert!(matches!(
            LstsqBasis::new(&DMatrix::zeros(1, 3), 1e-10),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            LstsqBasis::new(&DMatrix::zeros(5, 0), 1e-10),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            LstsqBasis::new(&x, -1.0),
            Err(Error::InvalidParameter { .. })
        ));
        let mut xn = x.clone();
        xn[(3, 1)] = f64::NAN;
        assert!(matches!(
            LstsqBasis::new(&xn, 1e-10),
            Err(Error::NonFinite { .. })
        ));
        let basis = LstsqBasis::new(&x, 1e-10).unwrap();
        assert!(matches!(
            basis.solve(&DMatrix::zeros(9, 1)),
            Err(Error::Shape { .. })
        ));
        assert!(basis.captured_fraction(&[1.0; 3]).is_err());
        assert!(basis.captured_fraction(&[1.0; 10]).is_err());
        let ro = basis
            .solve(&DMatrix::from_fn(10, 1, |i, _| i as f64))
            .unwrap();
        let mut out = [0.0; 1];
        assert!(ro.predict_row(&[1.0], &mut out).is_err());
        assert!(ro.predict_row(&[1.0, 2.0], &mut [0.0; 2]).is_err());
        assert!(ro.predict_row(&[1.0, f64::INFINITY], &mut out).is_err());
        assert!(ro.predict(&DMatrix::zeros(3, 3)).is_err());
        // All-constant features: rank 0, prediction = mean.
        let basis = LstsqBasis::new(&DMatrix::from_element(4, 2, 1.5), 1e-10).unwrap();
        assert_eq!(basis.rank(), 0);
        let ro = basis
            .solve(&DMatrix::from_column_slice(4, 1, &[1.0, 2.0, 3.0, 6.0]))
            .unwrap();
        assert_eq!(ro.intercept[0], 3.0);
    }
}
