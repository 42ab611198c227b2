//! A linear or logarithmic plot axis with its own tick choice, and the number formats
//! of its labels.

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use std::ops::Range;

/// `v` with `sig` significant digits, in scientific notation when very small or large.
pub(super) fn format_sig(v: f64, sig: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        let decimals = (sig as i32 - 1 - e).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.prec$e}", prec = sig.saturating_sub(1))
    }
}

/// Tick label: the value rounded to 7 significant digits, printed in its
/// shortest form (scientific notation when very small or large).
pub(super) fn format_tick(v: f64) -> String {
    let r: f64 = format!("{v:.6e}").parse().unwrap_or(v);
    if r == 0.0 {
        "0".to_string()
    } else if (1e-3..1e5).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

// ---------------------------------------------------------------------------
// A linear or logarithmic axis with its own tick choice.

/// One axis: value range, scale and optional fixed tick positions.
///
/// plotters' own log axis puts no tick on a range inside one decade; this one
/// falls back to 1-2-5 and then linear ticks.
#[derive(Debug, Clone)]
pub(super) struct Axis {
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) log: bool,
    pub(super) fixed_ticks: Option<Vec<f64>>,
}

impl Axis {
    pub(super) fn new(lo: f64, hi: f64, log: bool) -> Self {
        Self {
            lo,
            hi,
            log,
            fixed_ticks: None,
        }
    }

    /// Range covering `values` (finite ones; positive ones on a log axis), padded
    /// by `pad` of its width on each side (in log space for log axes); degenerate
    /// ranges are widened.
    pub(super) fn fit(values: impl Iterator<Item = f64>, log: bool, pad: f64) -> Self {
        let t = values
            .filter(|v| !log || *v > 0.0)
            .map(|v| if log { v.log10() } else { v });
        let (mut lo, mut hi) = finite_range(t).unwrap_or((0.0, 1.0));
        if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) || hi <= lo {
            let half = if log {
                0.5
            } else if lo == 0.0 {
                1.0
            } else {
                0.1 * lo.abs()
            };
            lo -= half;
            hi += half;
        } else {
            let w = hi - lo;
            lo -= pad * w;
            hi += pad * w;
        }
        let value = |t: f64| if log { 10f64.powf(t) } else { t };
        Self::new(value(lo), value(hi), log)
    }

    pub(super) fn transform(&self, v: f64) -> f64 {
        if self.log { v.log10() } else { v }
    }

    /// Position of `v` along the axis, 0 at `lo` and 1 at `hi`.
    pub(super) fn fraction(&self, v: f64) -> f64 {
        let (a, b) = (self.transform(self.lo), self.transform(self.hi));
        (self.transform(v) - a) / (b - a)
    }

    /// Visual centre of the interval [a, b] (geometric mean on log axes).
    pub(super) fn centre(&self, a: f64, b: f64) -> f64 {
        if self.log {
            (a * b).sqrt()
        } else {
            0.5 * (a + b)
        }
    }

    pub(super) fn ticks(&self, max_n: usize) -> Vec<f64> {
        let max_n = max_n.max(2);
        let inside = |v: &f64| {
            let tol = 1e-9 * (self.hi - self.lo).abs();
            *v >= self.lo - tol && *v <= self.hi + tol
        };
        if let Some(fixed) = &self.fixed_ticks {
            let step = fixed.len().div_ceil(max_n).max(1);
            return fixed.iter().copied().filter(inside).step_by(step).collect();
        }
        if self.log {
            let (a, b) = (self.lo.log10(), self.hi.log10());
            let mantissa_ticks = |mantissas: &[f64]| -> Vec<f64> {
                (a.floor() as i32..=b.ceil() as i32)
                    .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
                    .filter(inside)
                    .collect()
            };
            // 1-2-5 ticks when they fit, else every (few) decade(s), else
            // denser mantissas inside a single decade, else linear ticks.
            let one_two_five = mantissa_ticks(&[1.0, 2.0, 5.0]);
            if one_two_five.len() >= 3 && one_two_five.len() <= max_n {
                return one_two_five;
            }
            let (k0, k1) = (a.ceil() as i32, b.floor() as i32);
            if k1 > k0 {
                let decades = (k1 - k0 + 1) as usize;
                let step = decades.div_ceil(max_n).max(1);
                return (k0..=k1).step_by(step).map(|k| 10f64.powi(k)).collect();
            }
            let dense = mantissa_ticks(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0]);
            if dense.len() >= 3 && dense.len() <= max_n {
                return dense;
            }
        }
        linear_ticks(self.lo, self.hi, max_n)
    }
}

/// "Nice" ticks (1, 2, 2.5 or 5 times a power of ten apart) inside [lo, hi].
pub(super) fn linear_ticks(lo: f64, hi: f64, max_n: usize) -> Vec<f64> {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return vec![lo];
    }
    let raw = span / max_n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    (k0..=k1).map(|k| k as f64 * step).collect()
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let f = self.fraction(*value);
        let len = (limit.1 - limit.0) as f64;
        let f = if f.is_nan() {
            0.0
        } else {
            f.clamp(-10.0, 11.0)
        };
        limit.0 + (len * f).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        self.ticks(hint.max_num_points())
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format(value: &f64) -> String {
        format_tick(*value)
    }
}

pub(super) fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}
