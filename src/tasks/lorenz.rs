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
use crate::device::factory::build_device;
use crate::protocol::local::run_local;
use crate::protocol::stream::LORENZ_INPUT_WIDTH;
use crate::protocol::{Protocol, Task};
use crate::tasks::experiment::RunHeader;
use crate::tasks::lorenz_system::{LorenzParams, integrate, random_initial_condition};
use crate::tasks::metrics;
use crate::{Error, Result};
use serde::Serialize;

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
    cfg.check_task(crate::config::TaskKind::Lorenz)?;
    let t0 = std::time::Instant::now();
    let mut trajectories = Vec::new();
    let mut last = None;
    for t in 0..cfg.lorenz_trajectories {
        let (traj, header, rank, n_features) = run_one(cfg, t)?;
        trajectories.push(traj);
        last = Some((header, rank, n_features));
    }
    let each: Vec<f64> = trajectories.iter().map(|t| t.vpt_lyapunov).collect();
    let (header, rank, n_features) =
        last.ok_or_else(|| Error::invalid("lorenz_trajectories", 0, "at least 1"))?;
    Ok(LorenzReport {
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
    })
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

/// One trajectory through the streaming protocol (the readout node's) on a fresh device:
/// every input and target first, then each current the protocol asks for, answered at once.
fn run_one(cfg: &ValidConfig, t: usize) -> Result<(LorenzTrajectory, RunHeader, usize, usize)> {
    let (mut device, info) = build_device(cfg)?;
    let truth = lorenz_truth(cfg, t);
    let one = cfg.one_trajectory();
    let mut run = Protocol::new(&one, Task::Lorenz, ReadoutSolver::Lstsq, 0.0, 1)?;
    let window = truth[..TEACHER_STEPS + 1].iter().map(|a| a.as_slice());
    if !run
        .encoder()
        .range_scale(window, LORENZ_INPUT_WIDTH)
        .has_range()
    {
        return Err(Error::numerical("lorenz", "the masked input has no range"));
    }
    let steps = truth.windows(2).map(|a| (a[0].as_slice(), a[1].as_slice()));
    let mut report = run_local("lorenz", &mut run, device.as_mut(), steps)?;
    let traj = report
        .trajectories
        .pop()
        .ok_or_else(|| Error::numerical("lorenz", "the episode was not scored"))?;
    let header = crate::tasks::experiment::header_for(cfg, "lorenz", &info);
    Ok((traj, header, report.rank.unwrap_or(0), report.n_features))
}
