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
    let (mut term, mut sum) = if odd {
        let t = (-h).exp() * 2.0 * (h / std::f64::consts::PI).sqrt();
        (t, libm::erfc(h.sqrt()))
    } else {
        ((-h).exp(), 0.0)
    };
    let mut terms = Vec::with_capacity(m);
    for j in 1..=m {
        terms.push(term);
        term *= if odd {
            h / (j as f64 + 0.5)
        } else {
            h / j as f64
        };
    }
    // Smallest first.
    terms.sort_by(f64::total_cmp);
    for t in terms {
        sum += t;
    }
    sum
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

#[cfg(test)]
// Reference values are quoted with all the digits mpmath printed.
#[allow(clippy::excessive_precision)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn textbook_quantiles() {
        // Reference values: scipy.stats.chi2.ppf / mpmath at 40 digits.
        // Exact quantiles for the given f64 arguments (mpmath, 40 digits); the first three
        // are also scipy's 3.841458820694124, 18.307038053275146 and 2 ln 2.
        let cases = [
            (0.95, 1.0, 3.8414588206941245),
            (0.95, 10.0, 18.307038053275144),
            (0.5, 2.0, 1.3862943611198906),
            (0.5, 1.0, 0.45493642311957275),
            (1e-10, 1.0, 1.5707963267948967e-20),
            (0.001, 0.5, 1.3499395786230751e-12),
            (0.999999, 3.0, 30.664849706154268),
            (0.3, 5000.0, 4947.0805448577414),
            (0.9999, 20000.0, 20752.37130594103),
            (0.01, 0.1, 1.1689264114573064e-40),
            (1.0 - 1e-4, 64.0, 114.83372168773387),
            (1.0 - 1e-4, 400.0, 513.8357636010787),
            (0.99, 128.0, 168.1332030666649),
        ];
        for (p, k, want) in cases {
            let got = chi2_ppf(p, k).unwrap();
            assert!(
                rel(got, want) < 1e-12,
                "chi2_ppf({p}, {k}) = {got}, want {want}"
            );
            let back = chi2_cdf(got, k).unwrap();
            assert!(rel(back, p) < 1e-12, "cdf(ppf) = {back} for p = {p}");
        }
        assert!((chi2_ppf(0.5, 2.0).unwrap() - 2.0 * std::f64::consts::LN_2).abs() < 4e-15);
        assert!(rel(chi2_ppf(0.95, 1.0).unwrap(), 3.841458820694124) < 1e-14);
        assert!(rel(chi2_ppf(0.95, 10.0).unwrap(), 18.307038053275146) < 1e-14);
    }

    #[test]
    fn whole_dof_upper_tail_is_exact_to_a_few_ulps() {
        // mpmath gammainc(k/2, x/2, inf, regularized=True) at 40 digits, rounded to f64.
        let cases = [
            (108.16339913268521, 59.0, 9.999999999998876e-05),
            (30.0, 10.0, 0.0008566412107753004),
            (3.0, 1.0, 0.0832645166635504),
            (200.0, 64.0, 6.515867561572111e-16),
            (1.5, 2.0, 0.4723665527410147),
            (400.0, 301.0, 0.00011284440060793548),
        ];
        for (x, k, want) in cases {
            let got = chi2_sf(x, k).unwrap();
            assert!(
                rel(got, want) < 8.0 * f64::EPSILON,
                "sf({x}, {k}) = {got}, want {want}"
            );
        }
        // The quantile behind the default IPC run's threshold (rank 59, T = 5000) is the
        // correctly rounded one (mpmath: 108.163399132685204593).
        assert_eq!(chi2_ppf(1.0 - 1e-4, 59.0).unwrap(), 108.1633991326852);
    }

    #[test]
    fn ipc_threshold_table() {
        // reference/ipc.md §6: theta = chi2.ppf(1 - p, r) / 5000.
        let rs = [64.0, 65.0, 128.0, 256.0, 400.0];
        let p4 = [0.0230, 0.0232, 0.0392, 0.0698, 0.1028];
        let p2 = [0.0186, 0.0189, 0.0336, 0.0623, 0.0937];
        for (i, &r) in rs.iter().enumerate() {
            let t4 = chi2_ppf(1.0 - 1e-4, r).unwrap() / 5000.0;
            let t2 = chi2_ppf(1.0 - 1e-2, r).unwrap() / 5000.0;
            assert!((t4 - p4[i]).abs() <= 5e-5, "p = 1e-4, r = {r}: {t4}");
            assert!((t2 - p2[i]).abs() <= 5e-5, "p = 1e-2, r = {r}: {t2}");
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert_eq!(chi2_ppf(0.0, 3.0).unwrap(), 0.0);
        for (p, k) in [
            (1.0, 3.0),
            (-0.1, 3.0),
            (f64::NAN, 3.0),
            (0.5, 0.0),
            (0.5, -2.0),
            (0.5, f64::INFINITY),
        ] {
            assert!(chi2_ppf(p, k).is_err(), "chi2_ppf({p}, {k}) should fail");
        }
        assert!(chi2_cdf(-1.0, 2.0).is_err());
    }

    #[test]
    fn quantile_is_monotone_and_inverts_cdf() {
        for &k in &[0.3, 1.0, 2.0, 7.5, 65.0, 1000.0] {
            let mut prev = 0.0;
            for i in 1..100 {
                let p = i as f64 / 100.0;
                let x = chi2_ppf(p, k).unwrap();
                assert!(x > prev, "ppf not increasing at p = {p}, k = {k}");
                prev = x;
                let back = chi2_cdf(x, k).unwrap();
                // statrs' regularised gamma carries ~1e-13 of its own error at k = 1000, so
                // no x brings its CDF closer to p than that.
                assert!((back - p).abs() < 5e-13, "k = {k}, p = {p}: cdf = {back}");
            }
        }
    }
}
