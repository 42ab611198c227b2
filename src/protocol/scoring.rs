//! The Lorenz closed-loop score: the valid prediction time (VPT) of a free run, the bound
//! on what is fed back, and the teacher-forced fit's figures. NRMSE, MC and IPC are in
//! [`crate::tasks::metrics`] and [`crate::tasks::capacity`].

use crate::Result;
use crate::protocol::schedule::{DT, LAMBDA_MAX, PREDICT_STEPS};
use crate::tasks::metrics;
use nalgebra::DMatrix;
use serde::Serialize;

/// Bound on each value fed back in a free run: a run that escapes stays finite (and its
/// plot readable).
pub const FEEDBACK_BOUND: f64 = 1e3;

/// A prediction as the next input: each value clamped to +-[`FEEDBACK_BOUND`].
pub fn feedback(pred: &[f64]) -> Vec<f64> {
    pred.iter()
        .map(|v| v.clamp(-FEEDBACK_BOUND, FEEDBACK_BOUND))
        .collect()
}

/// `steps` model steps in Lyapunov times.
pub fn lyapunov_times(steps: usize) -> f64 {
    steps as f64 * DT * LAMBDA_MAX
}

/// One trajectory's closed-loop run.
#[derive(Debug, Clone, Serialize)]
pub struct LorenzTrajectory {
    /// Valid prediction time of the free run, Lyapunov times.
    pub vpt_lyapunov: f64,
    /// Truth over the prediction window, (A1, A2, A3) per step.
    #[serde(skip)]
    pub truth: Vec<[f64; 3]>,
    /// The free run's prediction over the same window, (A1, A2, A3) per step.
    #[serde(skip)]
    pub free_run: Vec<[f64; 3]>,
    /// One-step (teacher-forced) training NRMSE per variable.
    pub train_nrmse: [f64; 3],
}

/// The teacher-forced fit's figures: per variable the spread sigma of the target (the VPT's
/// unit) and the in-sample NRMSE of `fit` against `y` (T x 3).
pub(crate) fn teacher_fit(y: &DMatrix<f64>, fit: &DMatrix<f64>) -> ([f64; 3], [Result<f64>; 3]) {
    let mut sigma = [0.0; 3];
    let nrmse = std::array::from_fn(|v| {
        let col: Vec<f64> = y.column(v).iter().copied().collect();
        sigma[v] = metrics::population_std(&col);
        let pred: Vec<f64> = fit.column(v).iter().copied().collect();
        metrics::nrmse(&pred, &col)
    });
    (sigma, nrmse)
}

/// What a free-run step did to the score.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FreeRunStep {
    /// Scored; the run goes on.
    Scored,
    /// The prediction is not finite: the run ends here.
    Diverged,
}

/// The VPT of one free run: the first step k where
/// sqrt(mean_i ((pred_i - truth_i) / sigma_i)^2) exceeds the threshold.
#[derive(Debug, Clone, Default)]
pub struct FreeRun {
    sigma: [f64; 3],
    threshold: f64,
    vpt_steps: Option<usize>,
    truth: Vec<[f64; 3]>,
    free_run: Vec<[f64; 3]>,
}

impl FreeRun {
    /// A free run scored in units of `sigma` against `threshold`.
    pub fn new(sigma: [f64; 3], threshold: f64) -> Self {
        FreeRun {
            sigma,
            threshold,
            ..Default::default()
        }
    }

    /// Scores closed-loop step `k` (1-based): prediction `pred` against `truth`.
    pub fn score(&mut self, k: usize, pred: [f64; 3], truth: [f64; 3]) -> FreeRunStep {
        if !pred.iter().all(|v| v.is_finite()) {
            self.vpt_steps.get_or_insert(k);
            return FreeRunStep::Diverged;
        }
        self.free_run.push(pred);
        self.truth.push(truth);
        let err = ((0..3)
            .map(|v| ((pred[v] - truth[v]) / self.sigma[v]).powi(2))
            .sum::<f64>()
            / 3.0)
            .sqrt();
        if err > self.threshold && self.vpt_steps.is_none() {
            self.vpt_steps = Some(k);
        }
        FreeRunStep::Scored
    }

    /// The trajectory's figures (a run that never left the threshold scores the whole
    /// prediction window).
    pub fn finish(self, train_nrmse: [f64; 3]) -> LorenzTrajectory {
        LorenzTrajectory {
            vpt_lyapunov: lyapunov_times(self.vpt_steps.unwrap_or(PREDICT_STEPS)),
            truth: self.truth,
            free_run: self.free_run,
            train_nrmse,
        }
    }
}
