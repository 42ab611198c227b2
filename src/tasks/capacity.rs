//! Memory capacity and information processing capacity (degrees 1 and 2) of a feature
//! matrix, whatever made the features (micromagnetics, the response-function model, a
//! delay line).
//!
//! Conventions (`DESIGN.md` §3, `reference/ipc.md` §1, §8): row i of a feature block is the
//! state after the input `u[first_step + i]` has been fed in, and delay k refers to the input
//! `u[first_step + i - k]`; delay 0 is the current input. The full input series `u` is passed
//! together with the global step index of each block's first row, so the delayed inputs of
//! the first rows come from the history before the block.
//!
//! * [`memory_capacity`]: linear memory `MC_k = corr(u_{n-k}, yhat_k)^2`, trained on one
//!   block and scored on another (out of sample), `MC = sum_{k=1}^{k_max} MC_k`.
//! * [`ipc2`]: in-sample capacities `C = ||Q' z||^2 / ||z||^2` of the Legendre targets of
//!   degrees 1 and 2 (Dambre et al., Sci. Rep. 2, 514, 2012), each set to zero below the
//!   chi-square threshold `chi2_ppf(1 - p, r) / T` that removes the finite-T bias
//!   `E[C] ~ r / T` (`reference/ipc.md` §5, §6).

use nalgebra::DMatrix;

use crate::linalg::{DEFAULT_RCOND, LstsqBasis, check_finite_slice};
use crate::protocol::trainer::few_rows_warning;
use crate::tasks::metrics::centred_sums;
use crate::tasks::stats::chi2_ppf;
use crate::{Error, Result};

/// A feature block (rows = consecutive time steps) and the global step index of its first row:
/// row i holds the state after input `u[first_step + i]`.
#[derive(Debug, Clone, Copy)]
pub struct StepBlock<'a> {
    /// Features, T x N.
    pub x: &'a DMatrix<f64>,
    /// Index into the input series of the input fed just before row 0 was sampled.
    pub first_step: usize,
}

impl<'a> StepBlock<'a> {
    /// A block whose row 0 is the state after input `u[first_step]`.
    pub fn new(x: &'a DMatrix<f64>, first_step: usize) -> Self {
        Self { x, first_step }
    }

    /// Checks that `u` covers the block and `max_delay` steps of history before it.
    fn check_history(&self, name: &str, u: &[f64], max_delay: usize) -> Result<()> {
        let t = self.x.nrows();
        if self.first_step < max_delay {
            return Err(Error::invalid(
                &format!("{name}.first_step"),
                self.first_step,
                &format!(
                    "at least the largest delay {max_delay}, so every target has its input history"
                ),
            ));
        }
        if self.first_step + t > u.len() {
            return Err(Error::shape(
                &format!("input series u for the {name} block"),
                format!(
                    "at least first_step + rows = {} + {} = {} samples",
                    self.first_step,
                    t,
                    self.first_step + t
                ),
                u.len(),
            ));
        }
        check_finite_slice(
            "input series u",
            &u[self.first_step - max_delay..self.first_step + t],
        )
    }
}

/// Options of [`memory_capacity`]; `Default` gives the paper's protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryCapacityOptions {
    /// Largest delay; MC sums delays 1..=k_max (default 100).
    pub k_max: usize,
    /// Relative singular-value cutoff of the least-squares readout (default 1e-10).
    pub rcond: f64,
    /// `MC_k` below this are dropped in [`MemoryCapacity::mc_thresholded`] (default 0.01,
    /// `reference/ipc.md` §8; the out-of-sample chance level per delay is about 1 / T_test).
    pub threshold: f64,
}

impl Default for MemoryCapacityOptions {
    fn default() -> Self {
        Self {
            k_max: 100,
            rcond: DEFAULT_RCOND,
            threshold: 0.01,
        }
    }
}

/// Result of [`memory_capacity`].
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryCapacity {
    /// `MC = sum_{k=1}^{k_max} MC_k` (the paper's MC; delay 0 excluded).
    pub mc: f64,
    /// `MC_0`, the current input (about 1 for most reservoirs), reported separately.
    pub mc0: f64,
    /// `sum_{k=1}^{k_max} MC_k` over the delays with `MC_k >= threshold`.
    pub mc_thresholded: f64,
    /// `MC_k` for k = 0..=k_max (index = delay).
    pub curve: Vec<f64>,
    /// The threshold used for `mc_thresholded`.
    pub threshold: f64,
    /// Rank of the training feature matrix after the cutoff.
    pub rank: usize,
    /// The relative singular-value cutoff used.
    pub rcond: f64,
    /// Number of training rows.
    pub n_train: usize,
    /// Number of test rows.
    pub n_test: usize,
}

/// Linear memory capacity: for each delay k = 0..=k_max a least-squares readout (one
/// [`LstsqBasis`] and one multi-column solve for all delays) is trained on `train` to output
/// `u_{n-k}`, and `MC_k` is the squared Pearson correlation of its prediction with `u_{n-k}`
/// on `test`. A constant prediction (no usable feature) scores 0.
///
/// # Errors
/// * [`Error::InvalidParameter`] if a block's `first_step < k_max`, `rcond` is invalid or
///   `threshold` is not finite, or the input is constant on the test block;
/// * [`Error::Shape`] if `u` is too short, the blocks have different feature counts, or a
///   block has fewer than 2 rows;
/// * [`Error::NonFinite`] for NaN or infinity in the features or the used part of `u`.
pub fn memory_capacity(
    u: &[f64],
    train: StepBlock<'_>,
    test: StepBlock<'_>,
    options: &MemoryCapacityOptions,
) -> Result<MemoryCapacity> {
    let k_max = options.k_max;
    if !options.threshold.is_finite() {
        return Err(Error::invalid(
            "threshold",
            options.threshold,
            "a finite number",
        ));
    }
    if train.x.ncols() != test.x.ncols() {
        return Err(Error::shape(
            "test features",
            format!("{} columns like the training block", train.x.ncols()),
            test.x.ncols(),
        ));
    }
    if test.x.nrows() < 2 {
        return Err(Error::shape(
            "test features",
            "at least 2 rows",
            test.x.nrows(),
        ));
    }
    train.check_history("train", u, k_max)?;
    test.check_history("test", u, k_max)?;

    let basis = LstsqBasis::new(train.x, options.rcond)?;
    // One basis serves every delay: one warning for the run.
    if let Some(w) = few_rows_warning(train.x.nrows(), train.x.ncols(), Some("train")) {
        crate::progress::notice(&w);
    }
    let y = delayed_inputs(u, train.first_step, train.x.nrows(), k_max);
    let readout = basis.solve(&y)?;
    let pred = readout.predict(test.x)?;
    let target = delayed_inputs(u, test.first_step, test.x.nrows(), k_max);
    let curve = (0..=k_max)
        .map(|k| squared_correlation(pred.column(k).as_slice(), target.column(k).as_slice(), k))
        .collect::<Result<Vec<_>>>()?;
    let mc = curve[1..].iter().sum();
    let mc_thresholded = curve[1..].iter().filter(|&&c| c >= options.threshold).sum();
    Ok(MemoryCapacity {
        mc,
        mc0: curve[0],
        mc_thresholded,
        curve,
        threshold: options.threshold,
        rank: basis.rank(),
        rcond: options.rcond,
        n_train: train.x.nrows(),
        n_test: test.x.nrows(),
    })
}

/// T x (k_max + 1) matrix with column k = `u[first + i - k]`.
fn delayed_inputs(u: &[f64], first: usize, t: usize, k_max: usize) -> DMatrix<f64> {
    DMatrix::from_fn(t, k_max + 1, |i, k| u[first + i - k])
}

/// Squared Pearson correlation; 0 if `pred` is constant.
fn squared_correlation(pred: &[f64], target: &[f64], k: usize) -> Result<f64> {
    let (spp, stt, spt) = centred_sums(pred, target);
    if stt.is_nan() || stt <= 0.0 {
        return Err(Error::invalid(
            &format!("delayed input u_(n-{k}) on the test block"),
            "a constant series",
            "an input with nonzero variance",
        ));
    }
    if spp.is_nan() || spp <= 0.0 {
        return Ok(0.0);
    }
    Ok((spt * spt / (spp * stt)).clamp(0.0, 1.0))
}

/// Options of [`ipc2`]; `Default` gives the recipe of `reference/ipc.md`.
#[derive(Debug, Clone, PartialEq)]
pub struct IpcOptions {
    /// Support `(lo, hi)` of the uniform input; targets use `s = 2 (u - lo) / (hi - lo) - 1`,
    /// uniform on [-1, 1] where the Legendre polynomials are orthogonal (default (0, 0.5)).
    pub input_range: (f64, f64),
    /// Largest delay of the degree-1 targets `s_{n-k}`, k = 0..=k1_max (default 100).
    pub k1_max: usize,
    /// Delay window K of the degree-2 targets: `P2(s_{n-k})`, k < K, and
    /// `s_{n-k1} s_{n-k2}`, k1 < k2 < K; K + K (K - 1) / 2 targets (default 30: 465).
    pub k2_window: usize,
    /// Degree-2 sums are also reported over the targets with all delays below this
    /// (default 20: 210 targets), to check that the K window has saturated.
    pub short_window: usize,
    /// Significance level of the chi-square threshold (default 1e-4).
    pub p: f64,
    /// Relative singular-value cutoff of the feature basis (default 1e-10).
    pub rcond: f64,
}

impl Default for IpcOptions {
    fn default() -> Self {
        Self {
            input_range: (0.0, 0.5),
            k1_max: 100,
            k2_window: 30,
            short_window: 20,
            p: 1e-4,
            rcond: DEFAULT_RCOND,
        }
    }
}

/// One degree-2 target and its capacity: `P2(s_{n-k1})` if `k1 == k2`, otherwise
/// `s_{n-k1} s_{n-k2}` with `k1 < k2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ipc2Term {
    /// Smaller delay.
    pub k1: usize,
    /// Larger delay (equal to `k1` for the `P2` term).
    pub k2: usize,
    /// Capacity after the threshold (0 if below it).
    pub capacity: f64,
    /// In-sample capacity before the threshold.
    pub capacity_raw: f64,
}

/// Result of [`ipc2`]: capacities of degrees 1 and 2, thresholded and raw.
#[derive(Debug, Clone, PartialEq)]
pub struct Ipc2 {
    /// Sum of the thresholded degree-1 capacities, delays 0..=k1_max.
    pub ipc1: f64,
    /// Sum of the raw degree-1 capacities.
    pub ipc1_raw: f64,
    /// Thresholded degree-1 capacity per delay (index = delay).
    pub ipc1_curve: Vec<f64>,
    /// Raw degree-1 capacity per delay.
    pub ipc1_curve_raw: Vec<f64>,
    /// Sum of the thresholded degree-2 capacities over the K window.
    pub ipc2: f64,
    /// Sum of the raw degree-2 capacities over the K window (biased up by ~n r / T).
    pub ipc2_raw: f64,
    /// Thresholded degree-2 sum over the targets with all delays < `short_window`.
    pub ipc2_short: f64,
    /// Raw degree-2 sum over the targets with all delays < `short_window`.
    pub ipc2_short_raw: f64,
    /// Every degree-2 target: the `P2` terms for k = 0..K, then the products in
    /// lexicographic (k1, k2) order.
    pub ipc2_terms: Vec<Ipc2Term>,
    /// The threshold `theta = chi2_ppf(1 - p, rank) / T` (0 when the rank is 0).
    pub threshold: f64,
    /// Significance level used for the threshold.
    pub p: f64,
    /// Numerical rank r of the centred feature matrix.
    pub rank: usize,
    /// Relative singular-value cutoff used.
    pub rcond: f64,
    /// Number of samples T.
    pub n_samples: usize,
    /// Number of degree-1 targets (k1_max + 1).
    pub n_targets_degree1: usize,
    /// Number of degree-2 targets (K + K (K - 1) / 2).
    pub n_targets_degree2: usize,
    /// The degree-2 window K.
    pub k2_window: usize,
    /// The short degree-2 window.
    pub short_window: usize,
}

/// Information processing capacity of degrees 1 and 2 (Dambre et al. 2012), exactly as in
/// `reference/ipc.md`: in-sample capacities `C = ||Q_r' z||^2 / ||z||^2` of the centred
/// Legendre targets against the basis of the centred, standardised features of `block`
/// (all targets in one matrix product), with capacities below
/// `theta = chi2_ppf(1 - p, r) / T` set to 0.
///
/// The bound `sum C <= r` holds for the raw capacities; the threshold removes the chance
/// level `~ r / T` per target that would otherwise add `~ 465 r / T` to the degree-2 sum.
///
/// # Errors
/// * [`Error::InvalidParameter`] if `k2_window < 2`, `short_window > k2_window`, `p` is not
///   in (0, 1), `input_range` is not finite with `lo < hi`, `rcond` is invalid, or
///   `block.first_step` is smaller than the largest delay;
/// * [`Error::Shape`] if `u` does not cover the block or the block has fewer than 2 rows;
/// * [`Error::NonFinite`] for NaN or infinity in the features or the used part of `u`.
pub fn ipc2(u: &[f64], block: StepBlock<'_>, options: &IpcOptions) -> Result<Ipc2> {
    let (lo, hi) = options.input_range;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(Error::invalid(
            "input_range",
            format!("({lo}, {hi})"),
            "finite (lo, hi) with lo < hi",
        ));
    }
    let kw = options.k2_window;
    if kw < 2 {
        return Err(Error::invalid(
            "k2_window",
            kw,
            "at least 2 (the degree-2 products need two delays)",
        ));
    }
    if options.short_window > kw {
        return Err(Error::invalid(
            "short_window",
            options.short_window,
            &format!("at most k2_window = {kw}"),
        ));
    }
    if !(options.p > 0.0 && options.p < 1.0) {
        return Err(Error::invalid(
            "p",
            options.p,
            "a significance level in (0, 1)",
        ));
    }
    let k1_max = options.k1_max;
    let max_delay = k1_max.max(kw - 1);
    block.check_history("block", u, max_delay)?;

    let t = block.x.nrows();
    let basis = LstsqBasis::new(block.x, options.rcond)?;
    let rank = basis.rank();
    // In sample, such a basis captures any target whole: the capacities mean nothing.
    if let Some(w) = few_rows_warning(t, block.x.ncols(), Some("train")) {
        crate::progress::notice(&w);
    }

    // s on the rows' history: s_hist[i + max_delay - k] = s_{n-k} for row i.
    let scale = 2.0 / (hi - lo);
    let start = block.first_step - max_delay;
    let s_hist: Vec<f64> = u[start..block.first_step + t]
        .iter()
        .map(|&v| scale * (v - lo) - 1.0)
        .collect();
    let s = |i: usize, k: usize| s_hist[i + max_delay - k];

    let n1 = k1_max + 1;
    let n2 = kw + kw * (kw - 1) / 2;
    let pairs: Vec<(usize, usize)> = (0..kw)
        .map(|k| (k, k))
        .chain((0..kw).flat_map(|k1| (k1 + 1..kw).map(move |k2| (k1, k2))))
        .collect();
    // Degree 1 in columns 0..n1, then the degree-2 targets of `pairs`.
    let z = DMatrix::from_fn(t, n1 + n2, |i, c| {
        if c < n1 {
            return s(i, c);
        }
        match pairs[c - n1] {
            (k1, k2) if k1 == k2 => {
                let x = s(i, k1);
                1.5 * x * x - 0.5
            }
            (k1, k2) => s(i, k1) * s(i, k2),
        }
    });
    let raw = basis.captured_fractions_owned(z)?;

    let threshold = if rank > 0 {
        chi2_ppf(1.0 - options.p, rank as f64)? / t as f64
    } else {
        0.0
    };
    let cut = |c: f64| if rank > 0 && c >= threshold { c } else { 0.0 };

    let ipc1_curve_raw = raw[..n1].to_vec();
    let ipc1_curve: Vec<f64> = ipc1_curve_raw.iter().map(|&c| cut(c)).collect();
    let ipc2_terms: Vec<Ipc2Term> = pairs
        .iter()
        .zip(&raw[n1..])
        .map(|(&(k1, k2), &c)| Ipc2Term {
            k1,
            k2,
            capacity: cut(c),
            capacity_raw: c,
        })
        .collect();
    let short = |term: &&Ipc2Term| term.k2 < options.short_window;
    Ok(Ipc2 {
        ipc1: ipc1_curve.iter().sum(),
        ipc1_raw: ipc1_curve_raw.iter().sum(),
        ipc1_curve,
        ipc1_curve_raw,
        ipc2: ipc2_terms.iter().map(|term| term.capacity).sum(),
        ipc2_raw: ipc2_terms.iter().map(|term| term.capacity_raw).sum(),
        ipc2_short: ipc2_terms
            .iter()
            .filter(short)
            .map(|term| term.capacity)
            .sum(),
        ipc2_short_raw: ipc2_terms
            .iter()
            .filter(short)
            .map(|term| term.capacity_raw)
            .sum(),
        ipc2_terms,
        threshold,
        p: options.p,
        rank,
        rcond: options.rcond,
        n_samples: t,
        n_targets_degree1: n1,
        n_targets_degree2: n2,
        k2_window: kw,
        short_window: options.short_window,
    })
}
