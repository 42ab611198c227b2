//! The chi-square quantile of the significance thresholds, from `statrs`.
//!
//! The information-processing-capacity threshold of `reference/ipc.md` §6 is
//! `theta = chi2_ppf(1 - p, r) / T`: if a target is independent of the r retained features,
//! `T C` is approximately chi-square with r degrees of freedom, so capacities below `theta`
//! are indistinguishable from chance at level p. These wrappers check their arguments
//! (statrs panics on a probability outside [0, 1]) and keep the error type of the crate;
//! the quantile is polished on statrs' CDF, or on an exact upper tail for whole degrees of
//! freedom, to the digits its reference tests need.
//!
//! ```
//! use swrc::tasks::stats::chi2_ppf;
//! let theta = chi2_ppf(1.0 - 1e-4, 128.0)? / 5000.0;
//! assert!((theta - 0.0392).abs() < 5e-5);
//! # Ok::<(), swrc::Error>(())
//! ```

use crate::{Error, Result};
use statrs::distribution::{ChiSquared, Continuous, ContinuousCDF};

fn distribution(dof: f64) -> Result<ChiSquared> {
    if !(dof.is_finite() && dof > 0.0) {
        return Err(Error::invalid(
            "dof",
            dof,
            "a finite number of degrees of freedom > 0",
        ));
    }
    ChiSquared::new(dof).map_err(|e| Error::invalid("dof", dof, &e.to_string()))
}

fn check_x(x: f64) -> Result<()> {
    if x.is_nan() || x < 0.0 {
        return Err(Error::invalid("x", x, "a number >= 0"));
    }
    Ok(())
}

/// CDF of the chi-square distribution with `dof` degrees of freedom at `x`.
///
/// # Errors
/// [`Error::InvalidParameter`] if `dof` is not finite and positive or `x` is negative or NaN.
pub fn chi2_cdf(x: f64, dof: f64) -> Result<f64> {
    let d = distribution(dof)?;
    check_x(x)?;
    Ok(d.cdf(x))
}

/// Survival function `1 - CDF` of the chi-square distribution, accurate in the far tail.
///
/// # Errors
/// As [`chi2_cdf`].
pub fn chi2_sf(x: f64, dof: f64) -> Result<f64> {
    let d = distribution(dof)?;
    check_x(x)?;
    Ok(upper_tail(&d, x, dof))
}

/// The survival function. For a whole number of degrees of freedom (the IPC thresholds'
/// case) it is a finite sum of positive terms (and libm's erfc, within an ulp, for odd
/// dof), exact to a few ulps, where statrs' regularised gamma carries ~1e-14 of its own
/// error (its erfc ~1e-11): enough to move the threshold by tens of ulps.
fn upper_tail(d: &ChiSquared, x: f64, dof: f64) -> f64 {
    let h = x / 2.0;
    if dof.fract() != 0.0 || dof > 1000.0 || !(h > 0.0 && h < 700.0) {
        return d.sf(x);
    }
    let m = (dof / 2.0).floor() as usize;
    // Even dof = 2m: e^-h sum_{j<m} h^j / j!. Odd dof = 2m + 1:
    // erfc(sqrt h) + e^-h sum_{j=1..m} h^(j - 1/2) / Gamma(j + 1/2).
    let odd = dof % 2.0 != 0.0;
    let (mut term, sum) = if odd {
        let t = (-h).exp() * 2.0 * (h / std::f64::consts::PI).sqrt();
        (t, libm::erfc(h.sqrt()))
    } else {
        ((-h).exp(), 0.0)
    };
    let mut terms: Vec<f64> = (1..=m)
        .map(|j| {
            let t = term;
            term *= if odd {
                h / (j as f64 + 0.5)
            } else {
                h / j as f64
            };
            t
        })
        .collect();
    // Smallest first.
    terms.sort_by(f64::total_cmp);
    terms.iter().fold(sum, |acc, t| acc + t)
}

/// Quantile (inverse CDF) of the chi-square distribution: the `x` with `CDF(x; dof) = p`.
/// `p = 0` gives 0.
///
/// # Errors
/// * [`Error::InvalidParameter`] if `p` is not in `[0, 1)` (the quantile at 1 is infinite)
///   or `dof` is not finite and positive;
/// * [`Error::Numerical`] if the result is not a finite number.
pub fn chi2_ppf(p: f64, dof: f64) -> Result<f64> {
    let d = distribution(dof)?;
    if !(0.0..1.0).contains(&p) {
        return Err(Error::invalid("p", p, "a probability in [0, 1)"));
    }
    if p == 0.0 {
        return Ok(0.0);
    }
    // statrs' own quantile (bisection and Newton on the CDF) loses digits in both tails:
    // near 0 the CDF grows like x^(dof/2), near the upper end it is flat. Newton steps on
    // ln(tail) against ln x, on the tail that holds p (statrs' CDF or SF), converge there in
    // a few steps: ln CDF is nearly linear in ln x at small x.
    let lower = p <= 0.5;
    let target = if lower { p.ln() } else { (1.0 - p).ln() };
    let mut x = d.inverse_cdf(p);
    if !(x.is_finite() && x > 0.0) {
        x = dof;
    }
    for _ in 0..200 {
        let tail = if lower {
            d.cdf(x)
        } else {
            upper_tail(&d, x, dof)
        };
        let density = d.pdf(x);
        if !(tail > 0.0 && density > 0.0) {
            break;
        }
        let slope = if lower {
            x * density / tail
        } else {
            -x * density / tail
        };
        let step = ((tail.ln() - target) / slope).clamp(-1.0, 1.0);
        let next = x * (-step).exp();
        let done = (next - x).abs() <= 2.0 * f64::EPSILON * x;
        x = next;
        if done {
            break;
        }
    }
    if !x.is_finite() {
        return Err(Error::numerical(
            "chi2_ppf",
            format!("no finite quantile for p = {p}, dof = {dof}"),
        ));
    }
    Ok(x)
}
