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
    let (ma, mb) = (mean(a), mean(b));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return Ok(0.0);
    }
    // Rounding can push the ratio a hair above 1.
    Ok((sab * sab / (saa * sbb)).min(1.0))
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

#[cfg(test)]
mod tests {

    #[test]
    fn median_and_spread() {
        assert_eq!(super::median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(super::median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(super::median(Vec::new()).is_nan());
        assert_eq!(super::population_std(&[1.0, 3.0]), 1.0);
    }

    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn nrmse_by_hand() {
        // truth mean 2.5, sum (t - m)^2 = 2.25 + 0.25 + 0.25 + 2.25 = 5.
        // errors (0.1, -0.1, 0.2, -0.2): sum e^2 = 0.01 + 0.01 + 0.04 + 0.04 = 0.1.
        let truth = [1.0, 2.0, 3.0, 4.0];
        let pred = [1.1, 1.9, 3.2, 3.8];
        assert!(close(nrmse(&pred, &truth).unwrap(), (0.1f64 / 5.0).sqrt()));
        // Paper form: sum t^2 = 1 + 4 + 9 + 16 = 30.
        assert!(close(
            nrmse_paper(&pred, &truth).unwrap(),
            (0.1f64 / 30.0).sqrt()
        ));
        assert_eq!(nrmse(&truth, &truth).unwrap(), 0.0);
        // Predicting the mean gives exactly 1.
        assert!(close(nrmse(&[2.5; 4], &truth).unwrap(), 1.0));
    }

    #[test]
    fn nrmse_rejects_bad_input() {
        let shape = |r: Result<f64>| matches!(r, Err(Error::Shape { .. }));
        let non_finite = |r: Result<f64>| matches!(r, Err(Error::NonFinite { .. }));
        let numerical = |r: Result<f64>| matches!(r, Err(Error::Numerical { .. }));
        assert!(shape(nrmse(&[1.0], &[1.0, 2.0])));
        assert!(shape(nrmse(&[], &[])));
        assert!(non_finite(nrmse(&[1.0, f64::NAN], &[1.0, 2.0])));
        assert!(non_finite(nrmse_paper(&[1.0, 2.0], &[1.0, f64::INFINITY])));
        assert!(numerical(nrmse(&[1.0, 2.0], &[3.0, 3.0])));
        assert!(numerical(nrmse_paper(&[1.0, 2.0], &[0.0, 0.0])));
        // Constant nonzero truth is fine for the paper's form: sqrt(2 / 18).
        assert!(close(
            nrmse_paper(&[2.0, 4.0], &[3.0, 3.0]).unwrap(),
            (2.0f64 / 18.0).sqrt()
        ));
    }

    #[test]
    fn squared_correlation_by_hand() {
        let a = [1.0, 2.0, 3.0, 4.0];
        for (b, want) in [
            // Exact affine relation, either sign: r^2 = 1.
            ([3.0, 5.0, 7.0, 9.0], 1.0),
            ([-1.0, -2.0, -3.0, -4.0], 1.0),
            // b = (1, 3, 2, 4): da = (-1.5, -.5, .5, 1.5), db = (-1.5, .5, -.5, 1.5),
            // cov = 2.25 - .25 - .25 + 2.25 = 4, var = 5 each: r^2 = 16/25.
            ([1.0, 3.0, 2.0, 4.0], 0.64),
            // Uncorrelated: b = (1, -1, -1, 1) is orthogonal to da.
            ([1.0, -1.0, -1.0, 1.0], 0.0),
        ] {
            assert!(close(squared_correlation(&a, &b).unwrap(), want), "{b:?}");
        }
        // Zero variance gives 0, not NaN.
        assert_eq!(squared_correlation(&a, &[2.0; 4]).unwrap(), 0.0);
        assert_eq!(squared_correlation(&[7.0], &[1.0]).unwrap(), 0.0);
        assert!(matches!(
            squared_correlation(&a, &[1.0]),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            squared_correlation(&[f64::NAN, 1.0], &[1.0, 2.0]),
            Err(Error::NonFinite { .. })
        ));
    }

    #[test]
    fn legendre_by_hand() {
        for &x in &[-1.0, -0.3, 0.0, 0.5, 1.0, 2.0] {
            assert_eq!(legendre(0, x), 1.0);
            assert_eq!(legendre(1, x), x);
            assert!(close(legendre(2, x), (3.0 * x * x - 1.0) / 2.0));
            assert!(close(legendre(3, x), (5.0 * x * x * x - 3.0 * x) / 2.0));
            let p4 = (35.0 * x.powi(4) - 30.0 * x * x + 3.0) / 8.0;
            assert!(close(legendre(4, x), p4));
        }
        // P_2(0.5) = (0.75 - 1)/2 = -0.125; P_3(0.5) = (0.625 - 1.5)/2 = -0.4375.
        assert!(close(legendre(2, 0.5), -0.125));
        assert!(close(legendre(3, 0.5), -0.4375));
        // P_n(1) = 1 and P_n(-1) = (-1)^n for every n.
        for n in 0..12 {
            assert!(close(legendre(n, 1.0), 1.0));
            assert!(close(
                legendre(n, -1.0),
                if n % 2 == 0 { 1.0 } else { -1.0 }
            ));
        }
        // Orthogonality on [-1, 1] (midpoint rule): int P_2 P_3 = 0, int P_2^2 = 2/5.
        let m = 20_000;
        let h = 2.0 / m as f64;
        let xs = (0..m).map(|i| -1.0 + (i as f64 + 0.5) * h);
        let (mut i23, mut i22) = (0.0, 0.0);
        for x in xs {
            i23 += legendre(2, x) * legendre(3, x) * h;
            i22 += legendre(2, x) * legendre(2, x) * h;
        }
        assert!(i23.abs() < 1e-9);
        assert!((i22 - 0.4).abs() < 1e-6);
    }
}
