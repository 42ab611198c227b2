//! The plain data the streaming protocol takes and gives: what it is asked to do (task,
//! mode, what a lost step does), what it emits, its running counts and its final report.

use crate::protocol::scoring::LorenzTrajectory;
use crate::{Error, Result};
use serde::Serialize;

/// What the readout is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// Predict the NARMA10 target of each step from one scalar input.
    Narma10,
    /// Predict the next Lorenz-63 state (three variables), teacher forced then closed loop.
    Lorenz,
}

impl Task {
    /// Input (and target) dimension.
    pub fn dims(self) -> usize {
        match self {
            Task::Narma10 => 1,
            Task::Lorenz => 3,
        }
    }
}

/// Operating mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Follow the task's schedule: burn-in, train, test (or the Lorenz episodes).
    Auto,
    /// Train on every step whose target arrives.
    Train,
    /// Publish a prediction for every step, with the readout trained so far.
    Predict,
    /// Predict and feed each prediction back as the next input.
    ClosedLoop,
}

/// What the run does when a step sent to the device is never answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnGap {
    /// End the run with an error naming the step (the default).
    Fail,
    /// Go on without the step and mark the result partial (where the schedule allows it).
    Skip,
}

/// `parse` and `name` of an enum of parameter values; any other value is refused with
/// the list of names.
macro_rules! parameter_names {
    ($ty:ident for $key:literal, $names:literal: $($variant:ident = $text:literal),+) => {
        impl $ty {
            #[doc = concat!("Parses ", $names, ".")]
            ///
            /// # Errors
            #[doc = concat!("[`Error::InvalidParameter`] naming `", $key, "`.")]
            pub fn parse(s: &str) -> Result<Self> {
                match s {
                    $($text => Ok($ty::$variant),)+
                    _ => Err(Error::invalid($key, s, $names)),
                }
            }

            /// The name as a parameter value.
            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $text,)+
                }
            }
        }
    };
}

parameter_names!(Task for "task", "narma10 or lorenz": Narma10 = "narma10", Lorenz = "lorenz");
parameter_names!(Mode for "mode", "auto, train, predict or closed_loop":
    Auto = "auto", Train = "train", Predict = "predict", ClosedLoop = "closed_loop");
parameter_names!(OnGap for "on_gap", "fail or skip": Fail = "fail", Skip = "skip");

/// What the protocol asks its driver to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Send these current densities (`[slot][contact]`, A/m^2) to the device for `step`,
    /// after resetting it if `reset`.
    Current {
        /// The device step the waveform drives.
        step: u64,
        /// Whether the device returns to its initial state before the step.
        reset: bool,
        /// Current densities, `[slot][contact]`, A/m^2.
        current_density: Vec<f64>,
    },
    /// The readout's prediction after `step`.
    Prediction {
        /// The step predicted.
        step: u64,
        /// One value per target dimension.
        values: Vec<f64>,
    },
}

/// Running counts and scores (the readout node publishes them as its status).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Status {
    /// The current mode's name (`auto`, `train`, `predict`, `closed_loop`).
    pub mode: String,
    /// Input samples accepted.
    pub signals: u64,
    /// Waveforms sent to the device.
    pub encoded: u64,
    /// Device readouts accepted.
    pub received: u64,
    /// Rows trained on one at a time (train mode).
    pub trained: u64,
    /// Predictions published.
    pub predicted: u64,
    /// Messages rejected (wrong length, non-finite, repeated or out of order).
    pub rejected: u64,
    /// Steps skipped over by the input, target or readout streams.
    pub gaps: u64,
    /// Why the last message was rejected.
    pub last_rejection: String,
    /// NARMA10 test NRMSE once the test block is scored.
    pub nrmse: f64,
    /// Lorenz median valid prediction time, Lyapunov times, once every episode is done.
    pub vpt: f64,
    /// Whether the schedule has finished.
    pub done: bool,
}

/// The final figures of a scheduled run.
#[derive(Debug, Clone, Serialize)]
pub struct ReadoutReport {
    /// The task's name.
    pub task: String,
    /// The trainer's name (`lstsq`, `rls`).
    pub solver: String,
    /// Seed of the masks and inputs.
    pub seed: u64,
    /// Number of contacts Np.
    pub np: usize,
    /// Virtual nodes (slots) per step Nv.
    pub nv: usize,
    /// Slot duration, s.
    pub theta: f64,
    /// Features per step the readout is fitted on.
    pub n_features: usize,
    /// narma10: test NRMSE (mean-subtracted).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nrmse: Option<f64>,
    /// narma10: test NRMSE in the paper's form.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nrmse_paper: Option<f64>,
    /// narma10: in-sample NRMSE of the training block.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub train_nrmse: Option<f64>,
    /// Rank of the standardised features (narma10: of the fit; lorenz: of the last episode).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rank: Option<usize>,
    /// lorenz: median valid prediction time, Lyapunov times.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vpt_lyapunov: Option<f64>,
    /// lorenz: valid prediction time of each trajectory, Lyapunov times.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub vpt_each: Vec<f64>,
    /// Device readouts received.
    pub steps: u64,
    /// Predictions published.
    pub predictions: u64,
    /// Messages rejected.
    pub rejected: u64,
    /// Steps skipped over by the input, target or readout streams.
    pub gaps: u64,
    /// Whether steps whose readout never came were skipped (`on_gap = skip`); the score is
    /// then over the steps that remain.
    pub partial: bool,
    /// The skipped steps, as `[first, last]` ranges.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub lost_steps: Vec<[u64; 2]>,
    /// Why the run ended early (a lost step under `on_gap = fail`, a restarted device).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// lorenz: each trajectory's closed-loop run, for plots.
    #[serde(skip)]
    pub trajectories: Vec<LorenzTrajectory>,
}
