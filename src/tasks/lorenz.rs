//! Lorenz-63 closed-loop prediction (DESIGN §3, after Pathak et al. 2018).
//!
//! The truth is integrated by RK4 with dt = 0.025 over t in [-60, 75]. Each contact i gets
//! sum_l B^(l)_i[k] A_l(t) with three {-1, 1} masks, rescaled to [0, 0.5] with the range
//! seen over the teacher-forced window. [-60, -50] relaxes the device; on (-50, 0) the
//! readout learns the one-step map A(t) -> A(t + dt); from t = 0 the prediction is fed back
//! as the next input. The valid prediction time is the first t > 0 where
//! sqrt(mean_i (err_i / sigma_i)^2) exceeds the threshold (0.4), sigma_i the std of A_i over
//! the training window, in Lyapunov times (lambda_max = 0.9056).

use crate::config::RunConfig;
use crate::linalg::{LinearReadout, LstsqBasis};
use crate::reservoir::mask::MaskValues;
use crate::reservoir::readout::RidgeStats;
use crate::tasks::experiment::{RunHeader, build_reservoir};
use crate::tasks::lorenz_system::{LorenzParams, integrate, random_initial_condition};
use crate::{Error, Result};
use nalgebra::DMatrix;
use serde::Serialize;

/// Largest Lyapunov exponent of Lorenz-63 used to express the VPT.
pub const LAMBDA_MAX: f64 = 0.9056;
/// Integration step of the truth and the input step, model time units.
pub const DT: f64 = 0.025;
/// Steps that relax the device, [-60, -50].
pub const RELAX_STEPS: usize = 400;
/// Teacher-forced training steps, (-50, 0].
pub const TRAIN_STEPS: usize = 2000;
/// Closed-loop steps, (0, 75].
pub const PREDICT_STEPS: usize = 3000;
/// Relax plus training steps: the input at this step (A(0)) is the last one from the truth.
pub const TEACHER_STEPS: usize = RELAX_STEPS + TRAIN_STEPS;
/// Input steps of one trajectory.
pub const EPISODE_STEPS: usize = RELAX_STEPS + TRAIN_STEPS + PREDICT_STEPS;

/// One trajectory's closed-loop run.
#[derive(Debug, Clone, Serialize)]
pub struct LorenzTrajectory {
    pub vpt_lyapunov: f64,
    /// Truth and free run over the prediction window, (A1, A2, A3) per step.
    #[serde(skip)]
    pub truth: Vec<[f64; 3]>,
    #[serde(skip)]
    pub free_run: Vec<[f64; 3]>,
    /// One-step (teacher-forced) training NRMSE per variable.
    pub train_nrmse: [f64; 3],
}

/// Lorenz figures.
#[derive(Debug, Clone, Serialize)]
pub struct LorenzReport {
    #[serde(flatten)]
    pub header: RunHeader,
    /// Median VPT over the trajectories, Lyapunov times.
    pub vpt_lyapunov: f64,
    pub vpt_each: Vec<f64>,
    pub threshold: f64,
    pub lambda_max: f64,
    pub ridge: f64,
    pub rank: usize,
    pub n_features: usize,
    pub wall_s: f64,
    #[serde(skip)]
    pub trajectories: Vec<LorenzTrajectory>,
}

/// Runs `cfg.lorenz_trajectories` closed-loop predictions with initial conditions seeded
/// from `cfg.seed` (trajectory t uses seed + t); the masks are the same for all.
///
/// # Errors
/// Invalid config, device or solver failure.
pub fn run_lorenz(cfg: &RunConfig) -> Result<LorenzReport> {
    cfg.validate_task(crate::config::TaskKind::Lorenz)?;
    let t0 = std::time::Instant::now();
    let mut each = Vec::new();
    let mut trajectories = Vec::new();
    let mut header = None;
    let mut rank = 0;
    let mut n_features = 0;
    for t in 0..cfg.lorenz_trajectories {
        let (traj, h, r, n) = run_one(cfg, cfg.seed.wrapping_add(t as u64))?;
        each.push(traj.vpt_lyapunov);
        trajectories.push(traj);
        header = Some(h);
        rank = r;
        n_features = n;
    }
    let mut sorted = each.clone();
    sorted.sort_by(f64::total_cmp);
    let median = if sorted.len() % 2 == 1 {
        sorted[sorted.len() / 2]
    } else {
        0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
    };
    let header = header.ok_or_else(|| Error::invalid("lorenz_trajectories", 0, "at least 1"))?;
    Ok(LorenzReport {
        header,
        vpt_lyapunov: median,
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

fn run_one(cfg: &RunConfig, ic_seed: u64) -> Result<(LorenzTrajectory, RunHeader, usize, usize)> {
    let (mut res, info) = build_reservoir(cfg, MaskValues::PlusMinusOne, 3)?;
    let total = RELAX_STEPS + TRAIN_STEPS + PREDICT_STEPS;
    let truth = integrate(
        &LorenzParams::default(),
        random_initial_condition(ic_seed),
        DT,
        total,
    );
    let np = cfg.np;
    let nv = cfg.nv;
    let n = res.n_features();
    // Range of the masked sum over the teacher-forced window fixes the [0, 0.5] rescaling.
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for a in &truth[..RELAX_STEPS + TRAIN_STEPS + 1] {
        for k in 0..nv {
            for i in 0..np {
                let v = res.masked_input(a, k, i);
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !(hi > lo) {
        return Err(Error::numerical("lorenz", "the masked input has no range"));
    }
    let scale = 0.5 / (hi - lo);
    let mut masked = vec![0.0; np * nv];
    let mut feed =
        |res: &mut crate::reservoir::Reservoir, a: &[f64; 3], row: &mut [f64]| -> Result<()> {
            for k in 0..nv {
                for i in 0..np {
                    masked[k * np + i] = (res.masked_input(a, k, i) - lo) * scale;
                }
            }
            res.step_masked(&masked, row)
        };
    let mut rows = vec![0.0; (TRAIN_STEPS) * n];
    let mut row = vec![0.0; n];
    for a in &truth[..RELAX_STEPS] {
        feed(&mut res, a, &mut row)?;
    }
    for s in 0..TRAIN_STEPS {
        feed(
            &mut res,
            &truth[RELAX_STEPS + s],
            &mut rows[s * n..(s + 1) * n],
        )?;
    }
    let x = DMatrix::from_row_slice(TRAIN_STEPS, n, &rows);
    let mut y = DMatrix::zeros(TRAIN_STEPS, 3);
    for s in 0..TRAIN_STEPS {
        for v in 0..3 {
            y[(s, v)] = truth[RELAX_STEPS + s + 1][v];
        }
    }
    let (readout, rank) = lorenz_readout(&x, &y, cfg)?;
    let fit = readout.predict(&x)?;
    let mut sigma = [0.0; 3];
    let mut train_nrmse = [0.0; 3];
    for v in 0..3 {
        let col: Vec<f64> = y.column(v).iter().copied().collect();
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        sigma[v] = (col.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / col.len() as f64).sqrt();
        let pred: Vec<f64> = fit.column(v).iter().copied().collect();
        train_nrmse[v] = crate::tasks::metrics::nrmse(&pred, &col)?;
    }
    // Closed loop: the state after input A(0) predicts A(dt); from then on feed predictions.
    let start = RELAX_STEPS + TRAIN_STEPS;
    feed(&mut res, &truth[start], &mut row)?;
    let mut pred = [0.0; 3];
    let mut free_run = Vec::with_capacity(PREDICT_STEPS);
    let mut vpt_steps = None;
    for s in 1..=PREDICT_STEPS {
        readout.predict_row(&row, &mut pred)?;
        if !pred.iter().all(|v| v.is_finite()) {
            vpt_steps.get_or_insert(s);
            break;
        }
        free_run.push(pred);
        let t = &truth[start + s];
        let err = ((0..3)
            .map(|v| ((pred[v] - t[v]) / sigma[v]).powi(2))
            .sum::<f64>()
            / 3.0)
            .sqrt();
        if err > cfg.lorenz_threshold && vpt_steps.is_none() {
            vpt_steps = Some(s);
        }
        if s < PREDICT_STEPS {
            // Keep the free run bounded so the plot stays readable if it escapes.
            let clipped = pred.map(|v| v.clamp(-1e3, 1e3));
            feed(&mut res, &clipped, &mut row)?;
        }
    }
    let steps = vpt_steps.unwrap_or(PREDICT_STEPS);
    let traj = LorenzTrajectory {
        vpt_lyapunov: steps as f64 * DT * LAMBDA_MAX,
        truth: truth[start + 1..start + 1 + free_run.len()].to_vec(),
        free_run,
        train_nrmse,
    };
    let header = crate::tasks::experiment::header_for(cfg, "lorenz", &info);
    Ok((traj, header, rank, n))
}

/// The Lorenz readout of features `x` on targets `y` (ridge on standardised features with
/// `cfg.lorenz_ridge`, or the pseudo-inverse when it is 0) and the features' rank.
///
/// # Errors
/// Shape or solver failures.
pub fn lorenz_readout(
    x: &DMatrix<f64>,
    y: &DMatrix<f64>,
    cfg: &RunConfig,
) -> Result<(LinearReadout, usize)> {
    let basis = LstsqBasis::new(x, cfg.rcond)?;
    let rank = basis.rank();
    if cfg.lorenz_ridge == 0.0 {
        return Ok((basis.solve(y)?, rank));
    }
    // Ridge on standardised features: the penalty is relative to each feature's spread.
    let n = x.ncols();
    let mut scale = vec![1.0; n];
    let mut xs = x.clone();
    for c in 0..n {
        let col = x.column(c);
        let mean = col.mean();
        let sd = (col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64).sqrt();
        if sd > 0.0 {
            scale[c] = 1.0 / sd;
        }
        for r in 0..x.nrows() {
            xs[(r, c)] = (x[(r, c)] - mean) * scale[c];
        }
    }
    let mut stats = RidgeStats::new(n, y.ncols())?;
    stats.accumulate_matrix(&xs, y)?;
    let fitted = stats.solve(cfg.lorenz_ridge * x.nrows() as f64)?;
    // Back to raw feature units: w_raw = w_std * scale, b_raw = b - sum w_raw mean.
    let mut weights = fitted.weights.clone();
    let mut intercept = fitted.intercept.clone();
    for c in 0..n {
        let mean = x.column(c).mean();
        for o in 0..y.ncols() {
            weights[(c, o)] *= scale[c];
            intercept[o] -= weights[(c, o)] * mean;
        }
    }
    Ok((LinearReadout { weights, intercept }, rank))
}
