//! The plain data the streaming protocol takes and gives: what it is asked to do (task,
//! mode, what a lost step does), what it emits, its running counts and its final report.

use crate::protocol::scoring::LorenzTrajectory;
use crate::{Error, Result};
use serde::Serialize;

/// What the readout is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    Narma10,
    Lorenz,
}

impl Task {
    /// Parses `narma10` or `lorenz`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `task`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "narma10" => Ok(Task::Narma10),
            "lorenz" => Ok(Task::Lorenz),
            _ => Err(Error::invalid("task", s, "narma10 or lorenz")),
        }
    }

    /// The name as a parameter value.
    pub fn name(self) -> &'static str {
        match self {
            Task::Narma10 => "narma10",
            Task::Lorenz => "lorenz",
        }
    }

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
    Auto,
    Train,
    Predict,
    ClosedLoop,
}

impl Mode {
    /// Parses `auto`, `train`, `predict` or `closed_loop`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `mode`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Mode::Auto),
            "train" => Ok(Mode::Train),
            "predict" => Ok(Mode::Predict),
            "closed_loop" => Ok(Mode::ClosedLoop),
            _ => Err(Error::invalid(
                "mode",
                s,
                "auto, train, predict or closed_loop",
            )),
        }
    }

    /// The name as a parameter value.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Auto => "auto",
            Mode::Train => "train",
            Mode::Predict => "predict",
            Mode::ClosedLoop => "closed_loop",
        }
    }
}

/// What the run does when a step sent to the device is never answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnGap {
    /// End the run with an error naming the step (the default).
    Fail,
    /// Go on without the step and mark the result partial (where the schedule allows it).
    Skip,
}

impl OnGap {
    /// Parses `fail` or `skip`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `on_gap`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "fail" => Ok(OnGap::Fail),
            "skip" => Ok(OnGap::Skip),
            _ => Err(Error::invalid("on_gap", s, "fail or skip")),
        }
    }
}

/// What the protocol asks its driver to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Send these current densities (`[slot][contact]`, A/m^2) to the device for `step`,
    /// after resetting it if `reset`.
    Current {
        step: u64,
        reset: bool,
        current_density: Vec<f64>,
    },
    /// The readout's prediction after `step`.
    Prediction { step: u64, values: Vec<f64> },
}

/// Running counts and scores (the readout node publishes them as its status).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Status {
    pub mode: String,
    pub signals: u64,
    pub encoded: u64,
    pub received: u64,
    pub trained: u64,
    pub predicted: u64,
    pub rejected: u64,
    pub gaps: u64,
    pub last_rejection: String,
    pub nrmse: f64,
    pub vpt: f64,
    pub done: bool,
}

/// The final figures of a scheduled run.
#[derive(Debug, Clone, Serialize)]
pub struct ReadoutReport {
    pub task: String,
    pub solver: String,
    pub seed: u64,
    pub np: usize,
    pub nv: usize,
    pub theta: f64,
    pub n_features: usize,
    /// narma10: test NRMSE (mean-subtracted), the paper's form and the in-sample NRMSE.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nrmse: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nrmse_paper: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub train_nrmse: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rank: Option<usize>,
    /// lorenz: median and per-trajectory valid prediction time, Lyapunov times.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vpt_lyapunov: Option<f64>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub vpt_each: Vec<f64>,
    pub steps: u64,
    pub predictions: u64,
    pub rejected: u64,
    pub gaps: u64,
    /// Steps whose readout never came and were skipped (`on_gap = skip`), as
    /// `[first, last]` ranges; the score is then over the steps that remain.
    pub partial: bool,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub lost_steps: Vec<[u64; 2]>,
    /// Why the run ended early (a lost step under `on_gap = fail`, a restarted device).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(skip)]
    pub trajectories: Vec<LorenzTrajectory>,
}
