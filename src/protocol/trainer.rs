//! Readout training behind two abilities:
//!
//! * [`Fit`]: a readout from the whole training matrix at once ([`Lstsq`], the
//!   pseudo-inverse; [`StandardisedRidge`], the Lorenz readout).
//! * [`PartialFit`]: rows one at a time, a readout whenever asked. [`Batch`] gives any
//!   [`Fit`] this ability by keeping the rows; [`Rls`] has it natively (constant memory).

use crate::linalg::{LinearReadout, LstsqBasis};
use crate::reservoir::readout::RidgeStats;
use crate::reservoir::rls::QrRls;
use crate::reservoir::standardise::Standardiser;
use crate::{Error, Result};
use nalgebra::DMatrix;
use std::sync::Arc;

/// A fitted readout and the rank of the standardised features (where the solver knows it).
#[derive(Debug, Clone)]
pub struct Fitted {
    /// Weights and intercepts in original feature units.
    pub readout: LinearReadout,
    /// Rank of the standardised features, where the solver computes it.
    pub rank: Option<usize>,
}

/// The warning for a least-squares readout fitted on fewer training rows than features
/// (`None` with enough rows): such a fit is underdetermined, reproduces its training rows
/// and predicts poorly. `rows_key` names the config key that sets the rows, where one does.
pub fn few_rows_warning(rows: usize, features: usize, rows_key: Option<&str>) -> Option<String> {
    if rows >= features {
        return None;
    }
    let remedy = match rows_key {
        Some(key) => format!("use at least {features} `{key}` steps or fewer features"),
        None => "use fewer features".to_string(),
    };
    Some(format!(
        "warning: the readout is fitted on {rows} training rows for {features} features: with \
         fewer rows than features the least-squares fit is underdetermined and predicts \
         poorly; {remedy} (`readout`, `np`, `nv`)"
    ))
}

/// Fits a readout from all training rows at once.
pub trait Fit {
    /// The readout of `x` (T x N, rows = steps) on `y` (T x M).
    ///
    /// # Errors
    /// Shape, finiteness or solver failures.
    fn fit(&self, x: &DMatrix<f64>, y: &DMatrix<f64>) -> Result<Fitted>;
}

/// Minimum-norm least squares on standardised features with the relative cut-off `rcond`
/// ([`LstsqBasis`]).
#[derive(Debug, Clone, Copy)]
pub struct Lstsq {
    /// Singular values below `rcond` times the largest are dropped.
    pub rcond: f64,
}

impl Fit for Lstsq {
    fn fit(&self, x: &DMatrix<f64>, y: &DMatrix<f64>) -> Result<Fitted> {
        let basis = LstsqBasis::new(x, self.rcond)?;
        Ok(Fitted {
            rank: Some(basis.rank()),
            readout: basis.solve(y)?,
        })
    }
}

/// Ridge on standardised features with the penalty `ridge` per sample (relative to each
/// feature's spread), or the pseudo-inverse when it is 0; the rank is that of
/// [`LstsqBasis`] with `rcond`.
#[derive(Debug, Clone, Copy)]
pub struct StandardisedRidge {
    /// Relative singular-value cut-off of the rank (and of the pseudo-inverse at 0 ridge).
    pub rcond: f64,
    /// Ridge penalty per sample, relative to each feature's spread (0: pseudo-inverse).
    pub ridge: f64,
}

impl Fit for StandardisedRidge {
    fn fit(&self, x: &DMatrix<f64>, y: &DMatrix<f64>) -> Result<Fitted> {
        let basis = LstsqBasis::new(x, self.rcond)?;
        let readout = if self.ridge == 0.0 {
            basis.solve(y)?
        } else {
            let mut scale = Standardiser::of_columns(x);
            let mut stats = RidgeStats::new(x.ncols(), y.ncols())?;
            stats.accumulate_matrix(&scale.apply_matrix(x), y)?;
            scale.unscale(stats.solve(self.ridge * x.nrows() as f64)?)
        };
        Ok(Fitted {
            readout,
            rank: Some(basis.rank()),
        })
    }
}

/// Trains on rows one at a time.
pub trait PartialFit {
    /// A row seen before training starts (the burn-in): solvers that standardise on the
    /// fly learn their statistics from it.
    fn observe(&mut self, _row: &[f64]) {}

    /// Adds a training row and its target.
    ///
    /// # Errors
    /// Shape or finiteness failures.
    fn partial_fit(&mut self, row: &[f64], target: &[f64]) -> Result<()>;

    /// The readout of the rows so far.
    ///
    /// # Errors
    /// Solver failures (too few rows, no convergence).
    fn readout(&mut self) -> Result<Fitted>;

    /// The rows kept, for solvers that keep them.
    fn as_batch(&self) -> Option<&Batch> {
        None
    }

    /// Training rows the next readout is fitted on, where the solver counts them.
    fn rows(&self) -> Option<usize> {
        None
    }

    /// Forgets the rows (a new episode).
    fn clear(&mut self);
}

/// A batch readout with its in-sample predictions, `(fit, target)` per training row.
#[derive(Debug, Clone)]
pub struct BatchFit {
    /// The readout and rank.
    pub fitted: Fitted,
    /// First output's prediction and target on each training row.
    pub in_sample: Vec<(f64, f64)>,
}

/// Keeps every row and fits with `solver` when asked.
pub struct Batch {
    solver: Arc<dyn Fit + Send + Sync>,
    n_features: usize,
    dims: usize,
    rows: Vec<f64>,
    targets: Vec<f64>,
}

impl Batch {
    /// Rows of `n_features` and targets of `dims` values, fitted by `solver`.
    pub fn new(solver: Arc<dyn Fit + Send + Sync>, n_features: usize, dims: usize) -> Self {
        Batch {
            solver,
            n_features,
            dims,
            rows: Vec::new(),
            targets: Vec::new(),
        }
    }

    /// The rows (T x N) and targets (T x M) kept.
    pub fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let t = self.rows.len() / self.n_features.max(1);
        (
            DMatrix::from_row_slice(t, self.n_features, &self.rows),
            DMatrix::from_row_slice(t, self.dims, &self.targets),
        )
    }

    /// The readout of the rows kept by `solver` instead of this batch's own.
    ///
    /// # Errors
    /// As [`Fit::fit`].
    pub fn fit_with(&self, solver: &dyn Fit) -> Result<Fitted> {
        let (x, y) = self.matrices();
        solver.fit(&x, &y)
    }

    /// The readout of the rows kept so far and its in-sample predictions, as a job for
    /// another thread: it works on a copy of the rows, so the batch goes on meanwhile.
    pub fn fit_job(&self) -> impl FnOnce() -> Result<BatchFit> + Send + 'static {
        let (rows, targets) = (self.rows.clone(), self.targets.clone());
        let (n_features, dims) = (self.n_features, self.dims);
        let solver = Arc::clone(&self.solver);
        move || {
            let t = rows.len() / n_features.max(1);
            let x = DMatrix::from_row_slice(t, n_features, &rows);
            let y = DMatrix::from_row_slice(t, dims, &targets);
            drop((rows, targets));
            let fitted = solver.fit(&x, &y)?;
            let fit = fitted.readout.predict(&x)?;
            let in_sample = (0..x.nrows()).map(|i| (fit[(i, 0)], y[(i, 0)])).collect();
            Ok(BatchFit { fitted, in_sample })
        }
    }
}

impl PartialFit for Batch {
    fn partial_fit(&mut self, row: &[f64], target: &[f64]) -> Result<()> {
        if row.len() != self.n_features || target.len() != self.dims {
            return Err(Error::shape(
                "training row",
                format!("{} features, {} targets", self.n_features, self.dims),
                format!("{}, {}", row.len(), target.len()),
            ));
        }
        self.rows.extend_from_slice(row);
        self.targets.extend_from_slice(target);
        Ok(())
    }

    fn readout(&mut self) -> Result<Fitted> {
        self.fit_with(self.solver.as_ref())
    }

    fn as_batch(&self) -> Option<&Batch> {
        Some(self)
    }

    fn rows(&self) -> Option<usize> {
        Some(self.rows.len() / self.n_features.max(1))
    }

    fn clear(&mut self) {
        self.rows.clear();
        self.targets.clear();
    }
}

/// Recursive least squares in square-root form on features standardised with the
/// statistics of the rows observed before training (so that the prior `P0 = I / delta`
/// weighs every feature alike); the readout is truncated at `rcond`.
pub struct Rls {
    rls: QrRls,
    scale: Standardiser,
    rcond: f64,
    rows: usize,
}

impl Rls {
    /// `n_features` inputs, `dims` outputs, prior `delta`, no forgetting.
    ///
    /// # Errors
    /// Invalid sizes or `delta`.
    pub fn new(n_features: usize, dims: usize, delta: f64, rcond: f64) -> Result<Self> {
        Ok(Rls {
            rls: QrRls::new(n_features, dims, delta, 1.0)?,
            scale: Standardiser::new(n_features),
            rcond,
            rows: 0,
        })
    }
}

impl PartialFit for Rls {
    fn observe(&mut self, row: &[f64]) {
        self.scale.observe(row);
    }

    fn partial_fit(&mut self, row: &[f64], target: &[f64]) -> Result<()> {
        self.rls.update(self.scale.apply(row), target)?;
        self.rows += 1;
        Ok(())
    }

    fn readout(&mut self) -> Result<Fitted> {
        let r = self.rls.readout_truncated(self.rcond)?;
        Ok(Fitted {
            readout: self.scale.unscale_summed(r),
            rank: None,
        })
    }

    fn rows(&self) -> Option<usize> {
        Some(self.rows)
    }

    fn clear(&mut self) {}
}
