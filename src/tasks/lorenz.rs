//! Lorenz-63 closed-loop prediction (DESIGN §3, after Pathak et al. 2018).
//!
//! The truth is integrated by RK4 with dt = 0.025 over t in [-60, 75]. Each contact i gets
//! sum_l B^(l)_i\[k\] A_l(t) with three {-1, 1} masks, rescaled to [0, 0.5] with the range
//! seen over the teacher-forced window. [-60, -50] relaxes the device; on (-50, 0) the
//! readout learns the one-step map A(t) -> A(t + dt); from t = 0 the prediction is fed back
//! as the next input. The valid prediction time is the first t > 0 where
//! sqrt(mean_i (err_i / sigma_i)^2) exceeds the threshold (0.4), sigma_i the std of A_i over
//! the training window, in Lyapunov times (lambda_max = 0.9056).

use crate::config::{ReadoutSolver, RunConfig, ValidConfig};
use crate::device::factory::build_device_for;
use crate::protocol::local::run_local_keeping;
use crate::protocol::stream::LORENZ_INPUT_WIDTH;
use crate::protocol::{Protocol, Task};
use crate::tasks::experiment::{RunFeatures, RunHeader, RunOptions, feature_matrix};
use crate::tasks::lorenz_system::{LorenzParams, integrate, random_initial_condition};
use crate::tasks::metrics;
use crate::{Error, Result};
use nalgebra::DMatrix;
use serde::Serialize;
use std::collections::BTreeMap;

pub use crate::protocol::schedule::{DT, EPISODE_STEPS, LAMBDA_MAX, TEACHER_STEPS};
pub use crate::protocol::scoring::LorenzTrajectory;

/// Lorenz figures.
#[derive(Debug, Clone, Serialize)]
pub struct LorenzReport {
    /// The settings of the run.
    #[serde(flatten)]
    pub header: RunHeader,
    /// Median VPT over the trajectories, Lyapunov times.
    pub vpt_lyapunov: f64,
    /// VPT of each trajectory, Lyapunov times.
    pub vpt_each: Vec<f64>,
    /// Error threshold of the valid prediction time.
    pub threshold: f64,
    /// Largest Lyapunov exponent of Lorenz-63 used to express the VPT.
    pub lambda_max: f64,
    /// Ridge penalty of the readout (0: pseudo-inverse).
    pub ridge: f64,
    /// Rank of the standardised features.
    pub rank: usize,
    /// Features per step the readout is fitted on.
    pub n_features: usize,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Each trajectory's closed-loop run, for plots.
    #[serde(skip)]
    pub trajectories: Vec<LorenzTrajectory>,
}

/// Runs `cfg.lorenz_trajectories` closed-loop predictions with initial conditions seeded
/// from `cfg.seed` (trajectory t uses seed + t); the masks are the same for all.
///
/// # Errors
/// Invalid config, device or solver failure.
pub fn run_lorenz(cfg: &ValidConfig) -> Result<LorenzReport> {
    run_lorenz_with_options(cfg, &RunOptions::default()).map(|(report, _)| report)
}

/// [`run_lorenz`] with `opts`: each trajectory's device (index t) through `opts`' wrappers,
/// and, when asked for, the run's `u` (the truth A(n) given to the protocol), `y` (A_{n+1})
/// and `X`, the trajectories stacked in order with their index in `trajectory`.
///
/// # Errors
/// As [`run_lorenz`]; [`Error::InvalidParameter`] for an `opts.input`: the input of this
/// task is the Lorenz system itself.
pub fn run_lorenz_with_options(
    cfg: &ValidConfig,
    opts: &RunOptions,
) -> Result<(LorenzReport, Option<RunFeatures>)> {
    cfg.check_task(crate::config::TaskKind::Lorenz)?;
    if let Some(input) = &opts.input {
        return Err(Error::invalid(
            "input",
            &input.source,
            "no input file for lorenz, whose input is the Lorenz system itself (--input \
             replaces the generated series of narma10, mc and ipc)",
        ));
    }
    let t0 = std::time::Instant::now();
    let mut trajectories = Vec::new();
    let mut features = Vec::new();
    let mut last = None;
    for t in 0..cfg.lorenz_trajectories {
        let (traj, header, rank, n_features, f) = run_one(cfg, t, opts)?;
        trajectories.push(traj);
        features.extend(f);
        last = Some((header, rank, n_features));
    }
    let each: Vec<f64> = trajectories.iter().map(|t| t.vpt_lyapunov).collect();
    let (header, rank, n_features) =
        last.ok_or_else(|| Error::invalid("lorenz_trajectories", 0, "at least 1"))?;
    let features = opts.keep_features.then(|| stack(&features));
    let report = LorenzReport {
        header,
        vpt_lyapunov: metrics::median(each.clone()),
        vpt_each: each,
        threshold: cfg.lorenz_threshold,
        lambda_max: LAMBDA_MAX,
        ridge: cfg.lorenz_ridge,
        rank,
        n_features,
        wall_s: t0.elapsed().as_secs_f64(),
        trajectories,
    };
    Ok((report, features))
}

/// The trajectories' features one after the other, each row marked with its trajectory.
fn stack(parts: &[RunFeatures]) -> RunFeatures {
    let rows: usize = parts.iter().map(|p| p.u.nrows()).sum();
    let n_features = parts.first().map_or(0, |p| p.x.ncols());
    let mut u = DMatrix::zeros(rows, 3);
    let mut y = DMatrix::zeros(rows, 3);
    let mut x = DMatrix::zeros(rows, n_features);
    let mut trajectory = Vec::with_capacity(rows);
    let mut at = 0;
    for (t, p) in parts.iter().enumerate() {
        let n = p.u.nrows();
        u.rows_mut(at, n).copy_from(&p.u);
        if let Some(py) = &p.y {
            y.rows_mut(at, n).copy_from(py);
        }
        x.rows_mut(at, n).copy_from(&p.x);
        trajectory.extend(std::iter::repeat_n(t, n));
        at += n;
    }
    RunFeatures {
        u,
        y: Some(y),
        x,
        trajectory: Some(trajectory),
    }
}

/// The truth of trajectory `t`: A(0), A(dt), ... over one episode and one step beyond
/// (the last step's target), from the initial condition seeded with `cfg.seed + t`.
pub fn lorenz_truth(cfg: &RunConfig, t: usize) -> Vec<[f64; 3]> {
    integrate(
        &LorenzParams::default(),
        random_initial_condition(cfg.seed.wrapping_add(t as u64)),
        DT,
        EPISODE_STEPS,
    )
}

/// One trajectory's figures, its report header, rank, feature count and, when asked for,
/// its features.
type OneTrajectory = (
    LorenzTrajectory,
    RunHeader,
    usize,
    usize,
    Option<RunFeatures>,
);

/// One trajectory through the streaming protocol (the readout node's) on a fresh device:
/// every input and target first, then each current the protocol asks for, answered at once.
fn run_one(cfg: &ValidConfig, t: usize, opts: &RunOptions) -> Result<OneTrajectory> {
    let (device, info) = build_device_for(cfg, crate::config::TaskKind::Lorenz)?;
    let mut device = opts.wrap(t, device)?;
    let truth = lorenz_truth(cfg, t);
    let one = cfg.one_trajectory();
    let mut run = Protocol::new(&one, Task::Lorenz, ReadoutSolver::Lstsq, 0.0, 1)?;
    if t > 0 {
        run.mute_fit_warnings();
    }
    let window = truth[..TEACHER_STEPS + 1].iter().map(|a| a.as_slice());
    if !run
        .encoder()
        .range_scale(window, LORENZ_INPUT_WIDTH)
        .has_range()
    {
        return Err(Error::numerical("lorenz", "the masked input has no range"));
    }
    let steps = truth.windows(2).map(|a| (a[0].as_slice(), a[1].as_slice()));
    let mut rows = opts.keep_features.then(BTreeMap::new);
    let mut report = run_local_keeping("lorenz", &mut run, device.as_mut(), steps, rows.as_mut())?;
    let traj = report
        .trajectories
        .pop()
        .ok_or_else(|| Error::numerical("lorenz", "the episode was not scored"))?;
    let header = crate::tasks::experiment::header_for(cfg, "lorenz", &info);
    let features = rows.map(|rows| {
        let n = truth.len() - 1;
        let flat =
            |a: &[[f64; 3]]| DMatrix::from_row_iterator(a.len(), 3, a.iter().flatten().copied());
        RunFeatures {
            u: flat(&truth[..n]),
            y: Some(flat(&truth[1..])),
            x: feature_matrix(n, report.n_features, &rows),
            trajectory: None,
        }
    });
    Ok((
        traj,
        header,
        report.rank.unwrap_or(0),
        report.n_features,
        features,
    ))
}
