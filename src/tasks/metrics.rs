//! Scores of the benchmark tasks: NRMSE (two normalisations), squared
//! correlation (memory capacity), Legendre polynomials (IPC targets), and the spread and
//! median the Lorenz scores use.
//!
//! All functions are pure. Those that take series validate them at the boundary:
//! equal lengths, non-empty, all finite.
//!
//! ```
//! use swrc::tasks::metrics::{nrmse, squared_correlation};
//! let truth = [1.0, 2.0, 3.0, 4.0];
//! let pred = [1.1, 1.9, 3.2, 3.8];
//! assert!(nrmse(&pred, &truth)? < 0.2);
//! assert!(squared_correlation(&pred, &truth)? > 0.98);
//! # Ok::<(), swrc::Error>(())
//! ```

use crate::{Error, Result};

/// Checks that `a` and `b` have the same non-zero length and only finite values.
fn validate_pair(a: &[f64], b: &[f64], name_a: &str, name_b: &str) -> Result<()> {
    if a.len() != b.len() {
        return Err(Error::shape(
            name_a,
            format!("length of {name_b} ({})", b.len()),
            a.len(),
        ));
    }
    if a.is_empty() {
        return Err(Error::shape(name_a, "at least 1 value", 0));
    }
    for (name, values) in [(name_a, a), (name_b, b)] {
        if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: name.to_string(),
                index: i.to_string(),
                value: *v,
            });
        }
    }
    Ok(())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn sum_sq_error(pred: &[f64], truth: &[f64]) -> f64 {
    pred.iter().zip(truth).map(|(p, t)| (p - t) * (p - t)).sum()
}

/// Normalised root-mean-square error, normalised by the target's spread:
///
/// ```text
/// NRMSE = sqrt( sum (pred - truth)^2 / sum (truth - mean(truth))^2 )
/// ```
///
/// i.e. the RMS error divided by the standard deviation of `truth`. This is the
/// usual NARMA10 score (DESIGN.md section 3): 0 is perfect, 1 is no better than
/// predicting the mean.
///
/// # Errors
///
/// [`Error::Shape`] when the lengths differ or the series are empty,
/// [`Error::NonFinite`] for a NaN or infinite value, and [`Error::Numerical`] when
/// `truth` is constant (zero variance: the score is undefined).
pub fn nrmse(pred: &[f64], truth: &[f64]) -> Result<f64> {
    validate_pair(pred, truth, "prediction", "truth")?;
    let m = mean(truth);
    let var: f64 = truth.iter().map(|t| (t - m) * (t - m)).sum();
    if var <= 0.0 {
        return Err(Error::numerical(
            "nrmse",
            "truth has zero variance; NRMSE is undefined",
        ));
    }
    Ok((sum_sq_error(pred, truth) / var).sqrt())
}

/// NRMSE in the paper's printed form, normalised without mean subtraction:
///
/// ```text
/// NRMSE_paper = sqrt( sum (pred - truth)^2 / sum truth^2 )
/// ```
///
/// This is the formula as printed in the paper; it omits the mean subtraction of
/// [`nrmse`], so for a target with a large mean (NARMA10's is about 0.2-0.5) it is
/// much smaller than the standard score. Report it labelled as the paper's literal
/// form, next to [`nrmse`].
///
/// # Errors
///
/// [`Error::Shape`] when the lengths differ or the series are empty,
/// [`Error::NonFinite`] for a NaN or infinite value, and [`Error::Numerical`] when
/// `truth` is all zeros.
pub fn nrmse_paper(pred: &[f64], truth: &[f64]) -> Result<f64> {
    validate_pair(pred, truth, "prediction", "truth")?;
    let norm: f64 = truth.iter().map(|t| t * t).sum();
    if norm <= 0.0 {
        return Err(Error::numerical(
            "nrmse_paper",
            "truth is all zeros; the paper's NRMSE is undefined",
        ));
    }
    Ok((sum_sq_error(pred, truth) / norm).sqrt())
}

/// Squared Pearson correlation `r^2` of `a` and `b`, in [0, 1].
///
/// ```text
/// r^2 = cov(a, b)^2 / (var(a) var(b))
/// ```
///
/// Memory capacity `MC_k` is this quantity between the delayed input and its
/// reconstruction. Returns 0 when either series has zero variance (a constant
/// prediction carries no information about the target).
///
/// # Errors
///
/// [`Error::Shape`] when the lengths differ or the series are empty, and
/// [`Error::NonFinite`] for a NaN or infinite value.
pub fn squared_correlation(a: &[f64], b: &[f64]) -> Result<f64> {
    validate_pair(a, b, "a", "b")?;
    let (saa, sbb, sab) = centred_sums(a, b);
    if saa <= 0.0 || sbb <= 0.0 {
        return Ok(0.0);
    }
    // Rounding can push the ratio a hair above 1.
    Ok((sab * sab / (saa * sbb)).min(1.0))
}

/// The centred sums of squares and products `(sum da^2, sum db^2, sum da db)`, `da` and
/// `db` the deviations from each series' mean.
pub(crate) fn centred_sums(a: &[f64], b: &[f64]) -> (f64, f64, f64) {
    let (ma, mb) = (mean(a), mean(b));
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        saa += dx * dx;
        sbb += dy * dy;
        sab += dx * dy;
    }
    (saa, sbb, sab)
}

/// Population standard deviation sqrt(mean (v - mean v)^2) (NaN when `v` is empty).
pub fn population_std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|c| (c - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Median of `v` (the mean of the middle two for an even count; NaN when empty).
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Legendre polynomial `P_n(x)` of any degree, by Bonnet's recurrence
/// `(k + 1) P_{k+1} = (2k + 1) x P_k - k P_{k-1}`.
///
/// `P_0 = 1`, `P_1 = x`, `P_2 = (3x^2 - 1)/2`, `P_3 = (5x^3 - 3x)/2`. They are
/// orthogonal on [-1, 1] under the uniform weight, which is why IPC rescales
/// Uniform(0, 0.5) inputs to [-1, 1] before using them (Dambre et al. 2012).
/// Defined for any real `x`; a NaN `x` gives NaN (pure and infallible, so it can
/// sit in inner loops: validate series before).
pub fn legendre(n: usize, x: f64) -> f64 {
    match n {
        0 => 1.0,
        1 => x,
        _ => {
            let (mut p_prev, mut p) = (1.0, x);
            for k in 1..n {
                let kf = k as f64;
                let next = ((2.0 * kf + 1.0) * x * p - kf * p_prev) / (kf + 1.0);
                p_prev = p;
                p = next;
            }
            p
        }
    }
}
