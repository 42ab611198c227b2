//! Per-feature centring and scaling for readouts trained on standardised features, and the
//! map of such a readout back to raw feature units.
//!
//! The statistics come either from a whole training matrix (two passes:
//! [`Standardiser::of_columns`]) or from a stream of rows (Welford:
//! [`Standardiser::observe`], frozen at the first use), so that a penalty or a prior weighs
//! every feature alike whatever its units.

use crate::linalg::LinearReadout;
use nalgebra::DMatrix;

/// Per-feature mean and inverse standard deviation (population).
#[derive(Debug, Clone)]
pub struct Standardiser {
    count: usize,
    mean: Vec<f64>,
    m2: Vec<f64>,
    /// Set once the statistics are fixed: the rows observed after are ignored.
    inv: Option<Vec<f64>>,
    scratch: Vec<f64>,
}

/// 1 / sd, or 1 for a constant (or unseen) feature.
fn inverse_spread(sd: f64) -> f64 {
    if sd > 0.0 && sd.is_finite() {
        1.0 / sd
    } else {
        1.0
    }
}

impl Standardiser {
    /// A streaming standardiser of `n` features, nothing observed yet.
    pub fn new(n: usize) -> Self {
        Standardiser {
            count: 0,
            mean: vec![0.0; n],
            m2: vec![0.0; n],
            inv: None,
            scratch: vec![0.0; n],
        }
    }

    /// The column means and spreads of `x` (rows = samples), frozen.
    pub fn of_columns(x: &DMatrix<f64>) -> Self {
        let n = x.ncols();
        let mut s = Standardiser::new(n);
        let mut inv = vec![1.0; n];
        for c in 0..n {
            let col = x.column(c);
            let mean = col.mean();
            let sd =
                (col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64).sqrt();
            s.mean[c] = mean;
            inv[c] = inverse_spread(sd);
        }
        s.count = x.nrows();
        s.inv = Some(inv);
        s
    }

    /// Adds a row to the statistics (ignored once they are frozen).
    pub fn observe(&mut self, row: &[f64]) {
        if self.inv.is_some() {
            return;
        }
        self.count += 1;
        let k = self.count as f64;
        for ((m, q), &x) in self.mean.iter_mut().zip(self.m2.iter_mut()).zip(row) {
            let d = x - *m;
            *m += d / k;
            *q += d * (x - *m);
        }
    }

    /// Fixes the statistics (1 as the inverse spread of constant or unseen features).
    pub fn freeze(&mut self) {
        if self.inv.is_some() {
            return;
        }
        let n = self.count.max(1) as f64;
        self.inv = Some(
            self.m2
                .iter()
                .map(|q| inverse_spread((q / n).sqrt()))
                .collect(),
        );
    }

    fn frozen(&mut self) -> &[f64] {
        self.freeze();
        self.inv.as_deref().unwrap_or(&[])
    }

    /// `(x - mean) * inv` of one row (freezes the statistics).
    pub fn apply(&mut self, row: &[f64]) -> &[f64] {
        self.freeze();
        if let Some(inv) = &self.inv {
            for (j, v) in self.scratch.iter_mut().enumerate() {
                *v = (row[j] - self.mean[j]) * inv[j];
            }
        }
        &self.scratch
    }

    /// `(x - mean) * inv` of every row of `x` (freezes the statistics).
    pub fn apply_matrix(&mut self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let inv = self.frozen().to_vec();
        let mut xs = x.clone();
        for c in 0..x.ncols() {
            for r in 0..x.nrows() {
                xs[(r, c)] = (x[(r, c)] - self.mean[c]) * inv[c];
            }
        }
        xs
    }

    /// `readout` (on standardised features) in raw feature units:
    /// `w_raw = w_std * inv`, `b_raw = b - sum w_raw mean`, subtracted feature by feature.
    pub fn unscale(&mut self, readout: LinearReadout) -> LinearReadout {
        self.unscale_with(readout, false)
    }

    /// [`Standardiser::unscale`] with each output's `sum w_raw mean` summed first and
    /// subtracted once. Equal in exact arithmetic; the RLS readout has always rounded
    /// this way and the ridge readout the other, and each keeps its figures.
    pub fn unscale_summed(&mut self, readout: LinearReadout) -> LinearReadout {
        self.unscale_with(readout, true)
    }

    fn unscale_with(&mut self, mut readout: LinearReadout, summed: bool) -> LinearReadout {
        let inv = self.frozen().to_vec();
        let (rows, outputs) = (
            inv.len().min(readout.weights.nrows()),
            readout.weights.ncols(),
        );
        let mut shift = vec![0.0; outputs];
        for (c, &s) in inv.iter().enumerate().take(rows) {
            for (o, sum) in shift.iter_mut().enumerate() {
                readout.weights[(c, o)] *= s;
                let w_mean = readout.weights[(c, o)] * self.mean[c];
                if summed {
                    *sum += w_mean;
                } else {
                    readout.intercept[o] -= w_mean;
                }
            }
        }
        if summed {
            for (b, s) in readout.intercept.iter_mut().zip(shift) {
                *b -= s;
            }
        }
        readout
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    #[test]
    fn streamed_and_batch_statistics_agree_and_unscale_inverts_apply() {
        let x = DMatrix::from_row_slice(4, 2, &[1.0, 5.0, 2.0, 5.0, 3.0, 5.0, 6.0, 5.0]);
        let mut batch = Standardiser::of_columns(&x);
        let mut stream = Standardiser::new(2);
        for r in 0..4 {
            stream.observe(&[x[(r, 0)], x[(r, 1)]]);
        }
        let a = batch.apply(&[2.0, 5.0]).to_vec();
        let b = stream.apply(&[2.0, 5.0]).to_vec();
        assert!((a[0] - b[0]).abs() < 1e-12 && a[1] == 0.0 && b[1] == 0.0);
        stream.observe(&[100.0, 100.0]);
        assert_eq!(stream.apply(&[2.0, 5.0]), b.as_slice(), "frozen");
        let std = LinearReadout {
            weights: DMatrix::from_row_slice(2, 1, &[0.7, 0.0]),
            intercept: DVector::from_element(1, 0.25),
        };
        let xs = batch.apply_matrix(&x);
        let want = std.predict(&xs).unwrap();
        let got = batch.unscale(std).predict(&x).unwrap();
        assert!((want - got).abs().max() < 1e-12);
    }
}
