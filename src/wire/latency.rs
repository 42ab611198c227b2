//! Step latencies in fixed log-spaced bins: constant memory however long a run, quantiles
//! to the bin width, and a compact form that crosses a process boundary in a JSON line (the
//! readout reports its histogram; `swrc bench pipeline` reads and plots it).

use serde::{Deserialize, Serialize};

/// Lower edge of the first bin, s.
pub const LAT_MIN: f64 = 1e-6;
/// Bins per decade (2% wide).
pub const LAT_BINS_PER_DECADE: f64 = 115.0;
/// Decades covered (1 us to 100 s); longer latencies go to the last bin.
const DECADES: f64 = 8.0;

/// Counts of latencies per log-spaced bin, with the exact maximum.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyHistogram {
    bins: Vec<u64>,
    /// Latencies added.
    pub count: u64,
    /// Largest latency added, s (0 when empty).
    pub max: f64,
}

/// The histogram as it crosses the wire: non-empty bins only.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HistogramJson {
    /// Lower edge of bin 0, s.
    pub min_s: f64,
    /// Bins per decade.
    pub bins_per_decade: f64,
    /// `(bin index, count)` of every non-empty bin, in index order.
    pub counts: Vec<(usize, u64)>,
    /// Largest latency, s.
    pub max_s: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            bins: vec![0; (DECADES * LAT_BINS_PER_DECADE) as usize + 1],
            count: 0,
            max: 0.0,
        }
    }
}

impl LatencyHistogram {
    /// Adds one latency, s (negative or NaN count as the first bin).
    pub fn add(&mut self, s: f64) {
        let s = if s.is_finite() { s.max(0.0) } else { 0.0 };
        let i = ((s.max(LAT_MIN) / LAT_MIN).log10() * LAT_BINS_PER_DECADE) as usize;
        let last = self.bins.len() - 1;
        self.bins[i.min(last)] += 1;
        self.count += 1;
        self.max = self.max.max(s);
    }

    /// Upper edge of bin `i`, s.
    pub fn upper_edge(i: usize) -> f64 {
        LAT_MIN * 10f64.powf((i + 1) as f64 / LAT_BINS_PER_DECADE)
    }

    /// Lower edge of bin `i`, s.
    pub fn lower_edge(i: usize) -> f64 {
        LAT_MIN * 10f64.powf(i as f64 / LAT_BINS_PER_DECADE)
    }

    /// Upper edge of the bin holding quantile `q` (never above the maximum; NaN when
    /// empty).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let want = (q * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (i, &b) in self.bins.iter().enumerate() {
            seen += b;
            if seen >= want {
                return Self::upper_edge(i).min(self.max);
            }
        }
        self.max
    }

    /// `NAME_p50_s`, `NAME_p99_s`, `NAME_p999_s` and `NAME_max_s`, as the readout reports them.
    pub fn summary(&self, name: &str) -> [(String, serde_json::Value); 4] {
        [
            (format!("{name}_p50_s"), self.quantile(0.5).into()),
            (format!("{name}_p99_s"), self.quantile(0.99).into()),
            (format!("{name}_p999_s"), self.quantile(0.999).into()),
            (format!("{name}_max_s"), self.max.into()),
        ]
    }

    /// The non-empty bins, for a JSON report.
    pub fn to_json(&self) -> HistogramJson {
        HistogramJson {
            min_s: LAT_MIN,
            bins_per_decade: LAT_BINS_PER_DECADE,
            counts: self
                .bins
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(i, c)| (i, *c))
                .collect(),
            max_s: self.max,
        }
    }

    /// Back from [`LatencyHistogram::to_json`]; `None` when the bin layout differs or an
    /// index is out of range.
    pub fn from_json(j: &HistogramJson) -> Option<Self> {
        if j.min_s != LAT_MIN || j.bins_per_decade != LAT_BINS_PER_DECADE {
            return None;
        }
        let mut h = LatencyHistogram::default();
        for &(i, c) in &j.counts {
            *h.bins.get_mut(i)? += c;
            h.count += c;
        }
        h.max = j.max_s;
        Some(h)
    }

    /// `(lower edge, count)` of every non-empty bin.
    pub fn nonempty(&self) -> impl Iterator<Item = (usize, u64)> + '_ {
        self.bins
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(i, c)| (i, *c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_round_trip() {
        let mut h = LatencyHistogram::default();
        // 990 fast steps at 0.3 ms, 9 at 2 ms, one at 50 ms.
        (0..990).for_each(|_| h.add(3e-4));
        (0..9).for_each(|_| h.add(2e-3));
        h.add(5e-2);
        let near = |a: f64, b: f64| (a / b - 1.0).abs() < 0.03;
        assert!(near(h.quantile(0.5), 3e-4), "{}", h.quantile(0.5));
        assert!(near(h.quantile(0.99), 3e-4), "{}", h.quantile(0.99));
        assert!(near(h.quantile(0.999), 2e-3), "{}", h.quantile(0.999));
        assert_eq!(h.quantile(1.0), 5e-2);
        assert_eq!(h.max, 5e-2);
        let j = h.to_json();
        assert_eq!(j.counts.len(), 3);
        let back = LatencyHistogram::from_json(&j).expect("same layout");
        assert_eq!(back, h);
        let wrong = HistogramJson {
            bins_per_decade: 10.0,
            ..j.clone()
        };
        assert!(LatencyHistogram::from_json(&wrong).is_none());
        let out_of_range = HistogramJson {
            counts: vec![(100_000, 1)],
            ..j
        };
        assert!(LatencyHistogram::from_json(&out_of_range).is_none());
        assert!(LatencyHistogram::default().quantile(0.5).is_nan());
    }
}
