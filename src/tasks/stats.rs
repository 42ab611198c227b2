//! Special functions for significance thresholds: the regularized incomplete gamma
//! function and the chi-square quantile.
//!
//! The information-processing-capacity threshold of `reference/ipc.md` §6 is
//! `theta = chi2_ppf(1 - p, r) / T`: if a target is independent of the r retained features,
//! `T C` is approximately chi-square with r degrees of freedom, so capacities below `theta`
//! are indistinguishable from chance at level p.
//!
//! The incomplete gamma function follows Numerical Recipes (3rd ed., §6.2): the power series
//! for `x < a + 1` and the Lentz continued fraction for the upper tail otherwise, each to
//! machine precision. The quantile starts from the Wilson-Hilferty approximation and is
//! polished by Newton steps safeguarded by bisection on a bracket, solving on the upper tail
//! when `p > 1/2` so that `1 - 1e-4` keeps its digits.
//!
//! ```
//! use swrc::tasks::stats::chi2_ppf;
//! let theta = chi2_ppf(1.0 - 1e-4, 128.0)? / 5000.0;
//! assert!((theta - 0.0392).abs() < 5e-5);
//! # Ok::<(), swrc::Error>(())
//! ```

use crate::{Error, Result};

/// Iteration cap of the series and the continued fraction (enough for `a` up to ~1e8).
const MAX_ITER: usize = 1_000_000;
/// Smallest representable magnitude used by the Lentz algorithm to avoid division by zero.
const FPMIN: f64 = f64::MIN_POSITIVE / f64::EPSILON;

/// Natural logarithm of the gamma function for `x > 0` (Lanczos, g = 7, 9 terms;
/// relative error ~1e-15).
///
/// # Errors
/// [`Error::InvalidParameter`] if `x` is not finite and positive.
pub fn ln_gamma(x: f64) -> Result<f64> {
    if !(x.is_finite() && x > 0.0) {
        return Err(Error::invalid("x", x, "a finite number > 0"));
    }
    Ok(ln_gamma_pos(x))
}

/// Lanczos approximation, valid for finite `x > 0`.
fn ln_gamma_pos(x: f64) -> f64 {
    const G: f64 = 7.0;
    const COEF: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Gamma(x) = Gamma(x + 1) / x keeps the Lanczos sum in its accurate range.
        return ln_gamma_pos(x + 1.0) - x.ln();
    }
    let z = x - 1.0;
    let t = z + G + 0.5;
    let mut s = COEF[0];
    for (i, c) in COEF.iter().enumerate().skip(1) {
        s += c / (z + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (z + 0.5) * t.ln() - t + s.ln()
}

fn check_gamma_args(a: f64, x: f64) -> Result<()> {
    if !(a.is_finite() && a > 0.0) {
        return Err(Error::invalid("a", a, "a finite shape parameter > 0"));
    }
    if x.is_nan() || x < 0.0 {
        return Err(Error::invalid("x", x, "a number >= 0"));
    }
    Ok(())
}

/// `ln(x^a e^-x / Gamma(a))`, the common prefactor of the series and the fraction.
///
/// For `a >= 20` it is evaluated as `a (ln(1 + t) - t) + ln(a / 2 pi) / 2 - stirling(a)` with
/// `t = (x - a) / a`, which avoids the cancellation of `a ln x - x - ln Gamma(a)` (terms of
/// size `a ln a`) and keeps P and Q accurate to ~1e-15 relative for large dof.
fn ln_prefactor(a: f64, x: f64) -> f64 {
    if a >= 20.0 {
        let t = (x - a) / a;
        let inv = 1.0 / a;
        let inv2 = inv * inv;
        // Stirling series of ln Gamma(a) - [(a - 1/2) ln a - a + ln(2 pi)/2].
        let stirling = inv
            * (1.0 / 12.0
                - inv2
                    * (1.0 / 360.0
                        - inv2 * (1.0 / 1260.0 - inv2 * (1.0 / 1680.0 - inv2 / 1188.0))));
        a * (t.ln_1p() - t) + 0.5 * (a / (2.0 * std::f64::consts::PI)).ln() - stirling
    } else {
        a * x.ln() - x - ln_gamma_pos(a)
    }
}

/// Power series `P(a, x) = e^-x x^a / Gamma(a+1) sum x^n / ((a+1)...(a+n))`, for `x < a + 1`.
fn gamma_series(a: f64, x: f64) -> Result<f64> {
    let mut ap = a;
    let mut del = 1.0 / a;
    let mut sum = del;
    for _ in 0..MAX_ITER {
        ap += 1.0;
        del *= x / ap;
        sum += del;
        if del.abs() < sum.abs() * f64::EPSILON {
            return Ok((sum * (ln_prefactor(a, x)).exp()).min(1.0));
        }
    }
    Err(Error::numerical(
        "regularized_gamma_p (series)",
        format!("no convergence in {MAX_ITER} terms for a = {a}, x = {x}"),
    ))
}

/// Continued fraction for `Q(a, x)` (modified Lentz), for `x >= a + 1`.
fn gamma_cont_frac(a: f64, x: f64) -> Result<f64> {
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / FPMIN;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..=MAX_ITER {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < FPMIN {
            d = FPMIN;
        }
        c = b + an / c;
        if c.abs() < FPMIN {
            c = FPMIN;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() <= f64::EPSILON {
            return Ok((ln_prefactor(a, x).exp() * h).clamp(0.0, 1.0));
        }
    }
    Err(Error::numerical(
        "regularized_gamma_q (continued fraction)",
        format!("no convergence in {MAX_ITER} terms for a = {a}, x = {x}"),
    ))
}

/// Regularized lower incomplete gamma function `P(a, x) = gamma(a, x) / Gamma(a)`,
/// the CDF of a Gamma(a, 1) variable at `x`.
///
/// # Errors
/// * [`Error::InvalidParameter`] if `a` is not finite and positive or `x` is negative or NaN;
/// * [`Error::Numerical`] if the series or fraction fails to converge (only for huge `a`).
pub fn regularized_gamma_p(a: f64, x: f64) -> Result<f64> {
    check_gamma_args(a, x)?;
    if x == 0.0 {
        return Ok(0.0);
    }
    if x.is_infinite() {
        return Ok(1.0);
    }
    if x < a + 1.0 {
        gamma_series(a, x)
    } else {
        Ok(1.0 - gamma_cont_frac(a, x)?)
    }
}

/// Regularized upper incomplete gamma function `Q(a, x) = 1 - P(a, x)`, computed directly
/// in the upper tail so that small values keep their relative precision.
///
/// # Errors
/// As [`regularized_gamma_p`].
pub fn regularized_gamma_q(a: f64, x: f64) -> Result<f64> {
    check_gamma_args(a, x)?;
    if x == 0.0 {
        return Ok(1.0);
    }
    if x.is_infinite() {
        return Ok(0.0);
    }
    if x < a + 1.0 {
        Ok(1.0 - gamma_series(a, x)?)
    } else {
        gamma_cont_frac(a, x)
    }
}

/// CDF of the chi-square distribution with `dof` degrees of freedom at `x`:
/// `P(dof / 2, x / 2)`.
///
/// # Errors
/// [`Error::InvalidParameter`] if `dof` is not finite and positive or `x` is negative or NaN.
pub fn chi2_cdf(x: f64, dof: f64) -> Result<f64> {
    check_dof(dof)?;
    if x.is_nan() || x < 0.0 {
        return Err(Error::invalid("x", x, "a number >= 0"));
    }
    regularized_gamma_p(0.5 * dof, 0.5 * x)
}

/// Survival function `1 - CDF` of the chi-square distribution, accurate in the far tail.
///
/// # Errors
/// As [`chi2_cdf`].
pub fn chi2_sf(x: f64, dof: f64) -> Result<f64> {
    check_dof(dof)?;
    if x.is_nan() || x < 0.0 {
        return Err(Error::invalid("x", x, "a number >= 0"));
    }
    regularized_gamma_q(0.5 * dof, 0.5 * x)
}

fn check_dof(dof: f64) -> Result<()> {
    if !(dof.is_finite() && dof > 0.0) {
        return Err(Error::invalid(
            "dof",
            dof,
            "a finite number of degrees of freedom > 0",
        ));
    }
    Ok(())
}

/// Quantile (inverse CDF) of the chi-square distribution: the `x` with `CDF(x; dof) = p`,
/// to about 1e-13 relative (scipy's `chi2.ppf`). `p = 0` gives 0.
///
/// # Errors
/// * [`Error::InvalidParameter`] if `p` is not in `[0, 1)` (the quantile at 1 is infinite)
///   or `dof` is not finite and positive;
/// * [`Error::Numerical`] if the root finder fails to converge.
pub fn chi2_ppf(p: f64, dof: f64) -> Result<f64> {
    check_dof(dof)?;
    if !(0.0..1.0).contains(&p) {
        return Err(Error::invalid("p", p, "a probability in [0, 1)"));
    }
    if p == 0.0 {
        return Ok(0.0);
    }
    Ok(2.0 * gamma_p_inv(0.5 * dof, p)?)
}

/// Inverse of `P(a, .)` for `p` in (0, 1).
fn gamma_p_inv(a: f64, p: f64) -> Result<f64> {
    let upper = p > 0.5;
    let q = 1.0 - p; // exact for p in [0.5, 1) (Sterbenz)
    let lga = ln_gamma_pos(a);
    // g(x) increases with x and vanishes at the root.
    let g = |x: f64| -> Result<f64> {
        Ok(if upper {
            q - regularized_gamma_q(a, x)?
        } else {
            regularized_gamma_p(a, x)? - p
        })
    };
    let density = |x: f64| (ln_prefactor(a, x) - x.ln()).exp();

    let mut x = initial_guess(a, p, lga);
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    for _ in 0..200 {
        let gx = g(x)?;
        if gx == 0.0 {
            return Ok(x);
        }
        if gx < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let f = density(x);
        let dx = gx / f;
        if dx.is_finite() && dx.abs() <= 2.0 * f64::EPSILON * x {
            return Ok(x - dx);
        }
        let mut next = x - dx;
        if !(next > lo && next < hi) {
            // Newton left the bracket (or the density under/overflowed): bisect, or expand
            // while there is no upper end yet.
            next = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * x.max(1.0)
            };
        }
        x = next;
        if hi.is_finite() && hi - lo <= 4.0 * f64::EPSILON * hi {
            return Ok(x);
        }
    }
    if hi.is_finite() && hi - lo <= 1e-12 * hi {
        return Ok(0.5 * (lo + hi));
    }
    Err(Error::numerical(
        "chi2_ppf",
        format!("inverse incomplete gamma did not converge for a = {a}, p = {p}"),
    ))
}

/// Wilson-Hilferty start for the Gamma(a) quantile, with the small-x power law
/// `P(a, x) ~ x^a / Gamma(a + 1)` where that cube-root approximation breaks down.
fn initial_guess(a: f64, p: f64, lga: f64) -> f64 {
    let k = 2.0 * a;
    let z = normal_ppf(p);
    let c = 2.0 / (9.0 * k);
    let wh = 1.0 - c + z * c.sqrt();
    let small = ((p.ln() + lga + a.ln()) / a).exp();
    if wh > 0.0 {
        let x = 0.5 * k * wh * wh * wh;
        // In the lower tail of a shape below 1 the power law is the better start.
        if a < 1.0 && p < 0.5 && small < x {
            small
        } else {
            x
        }
    } else {
        small
    }
    .max(f64::MIN_POSITIVE)
}

/// Standard normal quantile (Acklam's rational approximation, relative error ~1e-9),
/// used only as a starting point.
fn normal_ppf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    let tail = |q: f64| {
        let r = (-2.0 * q.ln()).sqrt();
        (((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    };
    if p < P_LOW {
        tail(p)
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail(1.0 - p)
    }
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
    fn incomplete_gamma_values() {
        // (a, x, P, Q) from mpmath.
        let cases = [
            (0.5, 0.1, 0.34527915398142298, 0.65472084601857702),
            (3.0, 2.5, 0.45618688411667048, 0.54381311588332952),
            (100.0, 90.0, 0.15822098918643017, 0.84177901081356983),
            (100.0, 120.0, 0.97213626010947934, 0.027863739890520661),
            (1e-3, 1e-3, 0.99368764670886029, 0.0063123532911397099),
        ];
        for (a, x, p, q) in cases {
            let gp = regularized_gamma_p(a, x).unwrap();
            let gq = regularized_gamma_q(a, x).unwrap();
            assert!(rel(gp, p) < 1e-13, "P({a}, {x}) = {gp}, want {p}");
            assert!(rel(gq, q) < 1e-12, "Q({a}, {x}) = {gq}, want {q}");
        }
        let tiny = regularized_gamma_p(50.0, 1.0).unwrap();
        assert!(rel(tiny, 1.2337508979097351e-65) < 1e-12);
        // Gamma(1, x) is the exponential distribution.
        assert!((regularized_gamma_p(1.0, 2.0).unwrap() - (1.0 - (-2.0f64).exp())).abs() < 1e-15);
        assert!((ln_gamma(5.0).unwrap() - 24f64.ln()).abs() < 1e-14);
        assert!((ln_gamma(0.5).unwrap() - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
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
        assert!(regularized_gamma_p(0.0, 1.0).is_err());
        assert!(regularized_gamma_p(1.0, -1.0).is_err());
        assert!(regularized_gamma_q(1.0, f64::NAN).is_err());
        assert!(ln_gamma(-1.0).is_err());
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
                assert!((back - p).abs() < 1e-13, "k = {k}, p = {p}: cdf = {back}");
            }
        }
    }
}
