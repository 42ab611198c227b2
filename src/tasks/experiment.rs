//! The paper's protocol end to end (DESIGN §3): build the device from a [`RunConfig`],
//! drive it with the seeded input through seeded masks, train the readout and score.
//! Each task returns its figures as a struct that serialises to the CLI's JSON.
//!
//! The `*_with_options` entry points take [`RunOptions`]: an input series in place of the
//! generated one, wrappers applied to each device the run builds (tables, snapshots,
//! checkpoints), and a request for the run's inputs, targets and feature rows
//! ([`RunFeatures`]). With the default options they are the plain entry points.

use crate::config::{Backend, ReadoutSolver, ResponseKernel, RunConfig, TaskKind, ValidConfig};
use crate::device::factory::{DeviceInfo, KernelsRef, build_device, build_device_for};
use crate::device::{Device, DeviceWrap};
use crate::protocol::local::run_local_keeping;
use crate::protocol::schedule::Schedule;
use crate::protocol::stream::task_encoder;
use crate::protocol::trainer::{Fit, Lstsq};
use crate::protocol::{Protocol, Task};
use crate::reservoir::Reservoir;
use crate::reservoir::features::FeatureKind;
use crate::reservoir::mask::MaskValues;
use crate::tasks::capacity::{self, IpcOptions, MemoryCapacityOptions, StepBlock};
use crate::tasks::{metrics, narma};
use crate::{Error, Result};
use nalgebra::DMatrix;
use serde::Serialize;
use std::collections::BTreeMap;

/// An input series from outside (`swrc run --input`) in place of the generated one.
#[derive(Debug, Clone, PartialEq)]
pub struct InputSeries {
    /// One value per input step.
    pub values: Vec<f64>,
    /// Where the values come from (the file), for messages.
    pub source: String,
}

impl InputSeries {
    /// The first `needed` values, which a run of `task` uses (`what` says why that many).
    ///
    /// # Errors
    /// [`Error::Format`] naming the source when it has fewer values.
    pub fn first(&self, needed: usize, task: &str, what: &str) -> Result<&[f64]> {
        let n = self.values.len();
        if n < needed {
            return Err(Error::format(
                &format!("input {}", self.source),
                format!("{n} values: expected at least {needed} for {task} ({what})"),
            ));
        }
        if n > needed {
            crate::progress::notice(&format!(
                "input {}: {n} values; {task} uses the first {needed} ({what})",
                self.source
            ));
        }
        Ok(&self.values[..needed])
    }
}

/// What a run does beyond its figures; the default changes nothing.
#[derive(Default)]
pub struct RunOptions {
    /// Drive the run with this series instead of the generated input (narma10, mc, ipc).
    pub input: Option<InputSeries>,
    /// Applied in order to each device the run builds, with the device's index in the run
    /// (0, 1, ...: Lorenz builds one per trajectory).
    pub wraps: Vec<Box<DeviceWrap>>,
    /// Return the run's inputs, targets and feature rows ([`RunFeatures`]).
    pub keep_features: bool,
}

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("input", &self.input.as_ref().map(|i| &i.source))
            .field("wraps", &self.wraps.len())
            .field("keep_features", &self.keep_features)
            .finish()
    }
}

impl RunOptions {
    /// `device`, the run's `index`-th, through every wrapper in order.
    ///
    /// # Errors
    /// The first wrapper's error.
    pub fn wrap(&self, index: usize, device: Box<dyn Device>) -> Result<Box<dyn Device>> {
        self.wraps.iter().try_fold(device, |d, wrap| wrap(index, d))
    }
}

/// A run's inputs, targets and features, one row per input step (`swrc run --features`).
#[derive(Debug, Clone, PartialEq)]
pub struct RunFeatures {
    /// The input of each step: one column (narma10, mc, ipc) or three (lorenz: the truth
    /// A(t) the protocol is given; in the free run the device is driven by the fed-back
    /// prediction instead).
    pub u: DMatrix<f64>,
    /// The target of each step where the task has one (narma10: Y_{n+1}; lorenz:
    /// A_{n+1}); MC and IPC have none of their own: their targets are delays of `u`.
    pub y: Option<DMatrix<f64>>,
    /// The feature row of each step as the readout sees it (layout:
    /// [`crate::reservoir::features`]); a step the device was never driven for (the rest of
    /// a Lorenz episode whose free run diverged) is a row of NaN.
    pub x: DMatrix<f64>,
    /// lorenz: the trajectory of each row (several trajectories are stacked in order).
    pub trajectory: Option<Vec<usize>>,
}

/// `rows` (by step) as a `steps x n_features` matrix, NaN where a step has no row.
pub(crate) fn feature_matrix(
    steps: usize,
    n_features: usize,
    rows: &BTreeMap<u64, Vec<f64>>,
) -> DMatrix<f64> {
    let mut x = DMatrix::from_element(steps, n_features, f64::NAN);
    for (&n, row) in rows.range(..steps as u64) {
        x.row_mut(n as usize).copy_from_slice(row);
    }
    x
}

/// What every report carries: the settings that produced the figures.
#[derive(Debug, Clone, Serialize)]
pub struct RunHeader {
    /// The task's name (`narma10`, `mc`, `ipc`, `lorenz`).
    pub task: String,
    /// Device model.
    pub backend: Backend,
    /// Response function.
    pub kernel: ResponseKernel,
    /// Whether G_ij = 0 for i != j (Fig. 4c).
    pub isolated: bool,
    /// Physical nodes (contacts) Np.
    pub np: usize,
    /// Virtual nodes per input step Nv.
    pub nv: usize,
    /// Slot duration theta, s.
    pub theta: f64,
    /// Gilbert damping.
    pub alpha: f64,
    /// Radius of the contact circle R0, m.
    pub r0: f64,
    /// Gaussian kernel speed, m/s; reported for every kernel.
    pub speed: f64,
    /// Gaussian kernel width, s; reported for every kernel.
    pub width: f64,
    /// Readout features.
    pub readout: FeatureKind,
    /// Seed of the masks and inputs.
    pub seed: u64,
    /// Kernel history kept, in slots.
    pub history_slots: usize,
    /// Estimated L1 mass of the kernel beyond the history, relative to the whole.
    pub kernel_tail_rel_l1: f64,
    /// The bound on `kernel_tail_rel_l1` that every response run meets (a kernel that
    /// would drop more is refused); null for the kernel backend, whose tail is the
    /// calibration's measured cut, reported as it is.
    pub kernel_tail_bound: Option<f64>,
    /// True when the history hit its cap before the cut-off (the tail estimate then matters).
    pub history_capped: bool,
    /// kernel backend: the kernel file and its content hash (null for other backends).
    pub kernels: Option<KernelsRef>,
}

/// The report header of `task` run with `cfg` on a device described by `info`.
pub(crate) fn header_for(cfg: &RunConfig, task: &str, info: &DeviceInfo) -> RunHeader {
    RunHeader {
        task: task.into(),
        backend: cfg.backend,
        kernel: cfg.kernel,
        isolated: cfg.isolated,
        np: cfg.np,
        nv: cfg.nv,
        theta: cfg.theta,
        alpha: cfg.alpha,
        r0: cfg.r0,
        speed: cfg.speed_or_default(),
        width: cfg.width,
        readout: cfg.readout,
        seed: cfg.seed,
        history_slots: info.history_slots,
        kernel_tail_rel_l1: info.tail_rel_l1,
        kernel_tail_bound: (cfg.backend != Backend::Kernel)
            .then_some(crate::response::kernels::MAX_TAIL_REL_L1),
        history_capped: info.capped,
        kernels: info.kernels.clone(),
    }
}

/// Seed of the input series derived from the run seed (the masks use the seed itself).
pub fn input_seed(seed: u64, redraw: u64) -> u64 {
    seed ^ 0x5eed_0000_0000_0000 ^ redraw.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// Builds the reservoir with `n_masks` masks drawn from `cfg.seed` (streams 0, 1, ...),
/// its device planned for `task`'s run and passed through `opts`' wrappers.
///
/// # Errors
/// Invalid config, device construction or wrapper failure.
pub(crate) fn build_reservoir(
    cfg: &ValidConfig,
    values: MaskValues,
    n_masks: usize,
    task: TaskKind,
    opts: &RunOptions,
) -> Result<(Reservoir, DeviceInfo)> {
    let (device, info) = build_device_for(cfg, task)?;
    let device = opts.wrap(0, device)?;
    let encoder = task_encoder(cfg, values, n_masks)?;
    let res = Reservoir::new(device, encoder, cfg.readout)?;
    Ok((res, info))
}

/// The i.i.d. Uniform(0, 0.5) input of MC, IPC and NARMA10 for this config's seed.
pub fn uniform_series(cfg: &RunConfig, redraw: u64) -> Vec<f64> {
    narma::uniform_input(
        cfg.total_steps() + 1,
        0.0,
        0.5,
        input_seed(cfg.seed, redraw),
    )
}

/// Features of a scalar input run, split into the protocol's blocks.
struct Blocks {
    train: DMatrix<f64>,
    test: DMatrix<f64>,
    /// Every step's features, when `opts.keep_features` asked for them.
    all: Option<DMatrix<f64>>,
    n_features: usize,
    info: DeviceInfo,
}

/// Drives a fresh {0,1}-masked reservoir with `u` (burn-in, train and, if `with_test`, test
/// steps) and returns the train and test feature blocks.
///
/// With `exact_streaming` the device takes no open-loop fast path, so the features equal a
/// live run streamed one step per message bit for bit (the NARMA10 pipeline's check).
fn drive(
    cfg: &ValidConfig,
    u: &[f64],
    with_test: bool,
    exact_streaming: bool,
    opts: &RunOptions,
) -> Result<Blocks> {
    // Without the test block it is IPC's run (burn-in and training steps only).
    let task = if with_test {
        TaskKind::Mc
    } else {
        TaskKind::Ipc
    };
    let (mut res, info) = build_reservoir(cfg, MaskValues::ZeroOne, 1, task, opts)?;
    res.device_mut().set_fast_paths(!exact_streaming);
    let schedule = Schedule::blocks(cfg);
    let (train, test) = (schedule.train_range(), schedule.test_range());
    let end = if with_test { test.end } else { train.end };
    let x = res.run_scalar(&u[..end])?;
    if let Some(note) = res.device().cost_report() {
        crate::progress::notice(&note);
    }
    Ok(Blocks {
        train: x.rows(train.start, train.len()).into_owned(),
        test: x.rows(train.end, end - train.end).into_owned(),
        all: opts.keep_features.then_some(x),
        n_features: res.n_features(),
        info,
    })
}

/// The features of a scalar task without targets of its own (MC, IPC): `u` and `x` per step.
fn scalar_features(u: &[f64], x: Option<DMatrix<f64>>) -> Option<RunFeatures> {
    x.map(|x| RunFeatures {
        u: DMatrix::from_column_slice(x.nrows(), 1, &u[..x.nrows()]),
        y: None,
        x,
        trajectory: None,
    })
}

/// NARMA10 figures.
#[derive(Debug, Clone, Serialize)]
pub struct NarmaReport {
    /// The settings of the run.
    #[serde(flatten)]
    pub header: RunHeader,
    /// sqrt(sum err^2 / sum (y - mean y)^2) on the test block.
    pub nrmse: f64,
    /// The paper's printed form sqrt(sum err^2 / sum y^2), without mean subtraction.
    pub nrmse_paper: f64,
    /// `nrmse` of the fit on the training block (in sample).
    pub train_nrmse: f64,
    /// Rank of the standardised training features.
    pub rank: usize,
    /// Relative singular-value cut-off of the fit.
    pub rcond: f64,
    /// Inputs redrawn because the NARMA10 recursion diverged (|Y| > 10) for earlier draws.
    pub input_redraws: u64,
    /// Features per step the readout is fitted on.
    pub n_features: usize,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Test-block prediction (for plots).
    #[serde(skip)]
    pub test_prediction: Vec<f64>,
    /// Test-block target (for plots).
    #[serde(skip)]
    pub test_target: Vec<f64>,
}

/// NARMA10: the readout at step n (after U_n) is trained on Y_{n+1}; the run is the readout
/// node's protocol ([`run_local`](crate::protocol::local::run_local)) on the configured
/// device ([`build_device`]).
///
/// # Errors
/// Invalid config, device or solver failure.
pub fn run_narma10(cfg: &ValidConfig) -> Result<NarmaReport> {
    run_narma10_with_options(cfg, &RunOptions::default()).map(|(report, _)| report)
}

/// [`run_narma10`] with `opts`: the input U_n from `opts.input` (at least burn_in + train +
/// test values; the targets follow from it by the NARMA10 recursion), the device through
/// `opts`' wrappers, and the run's `u`, `y` (Y_{n+1}) and `X` when asked for.
///
/// # Errors
/// As [`run_narma10`]; an input that is too short or on which NARMA10 diverges (named).
pub fn run_narma10_with_options(
    cfg: &ValidConfig,
    opts: &RunOptions,
) -> Result<(NarmaReport, Option<RunFeatures>)> {
    cfg.check_task(crate::config::TaskKind::Narma10)?;
    let t0 = std::time::Instant::now();
    let series = match &opts.input {
        None => narma_series(cfg)?,
        Some(input) => narma_series_of(cfg, input)?,
    };
    let (device, info) = build_device(cfg)?;
    let mut device = opts.wrap(0, device)?;
    narma10_on(cfg, device.as_mut(), &info, series, t0, opts.keep_features)
}

/// NARMA10 as [`run_narma10`] on a device the caller built: any [`Device`] with `cfg.np`
/// contacts. `cfg` sets everything else (masks, Nv, input current, readout features,
/// schedule, `rcond`); the backend keys are not read, and the report's header describes
/// `cfg`, with no kernel history (0 slots).
///
/// # Errors
/// [`Error::Shape`] when the device does not have `cfg.np` contacts; invalid config,
/// device or solver failure.
pub fn run_narma10_with(cfg: &ValidConfig, device: &mut dyn Device) -> Result<NarmaReport> {
    cfg.check_task(crate::config::TaskKind::Narma10)?;
    if device.n_contacts() != cfg.np {
        return Err(Error::shape(
            "device",
            format!("np = {} contacts", cfg.np),
            device.n_contacts(),
        ));
    }
    let t0 = std::time::Instant::now();
    let series = narma_series(cfg)?;
    let info = DeviceInfo {
        history_slots: 0,
        tail_rel_l1: 0.0,
        capped: false,
        kernels: None,
    };
    narma10_on(cfg, device, &info, series, t0, false).map(|(report, _)| report)
}

/// The NARMA10 run itself: input `u`, target `y` and the number of redraws on `device`;
/// with `keep_features`, also the run's [`RunFeatures`].
fn narma10_on(
    cfg: &ValidConfig,
    device: &mut dyn Device,
    info: &DeviceInfo,
    (u, y, redraws): (Vec<f64>, Vec<f64>, u64),
    t0: std::time::Instant,
    keep_features: bool,
) -> Result<(NarmaReport, Option<RunFeatures>)> {
    // The readout node's protocol on a device streamed one step per message.
    device.set_fast_paths(false);
    let mut run = Protocol::new(cfg, Task::Narma10, ReadoutSolver::Lstsq, 0.0, 1)?;
    // In the graph the device node goes on with the steps in flight while the readout
    // node fits; here the fit runs on its own thread for the same overlap.
    run.fit_in_background();
    let total = run.total_steps() as usize;
    let steps = (0..total).map(|n| (&u[n..n + 1], &y[n + 1..n + 2]));
    let mut rows = keep_features.then(BTreeMap::new);
    let r = run_local_keeping("narma10", &mut run, device, steps, rows.as_mut())?;
    if let Some(note) = device.cost_report() {
        crate::progress::notice(&note);
    }
    let (pred, truth) = run.test_scores();
    let figure = |v: Option<f64>, what: &str| {
        v.filter(|v| v.is_finite())
            .ok_or_else(|| Error::numerical("narma10", format!("no finite {what}")))
    };
    let features = rows.map(|rows| RunFeatures {
        u: DMatrix::from_column_slice(total, 1, &u[..total]),
        y: Some(DMatrix::from_column_slice(total, 1, &y[1..total + 1])),
        x: feature_matrix(total, r.n_features, &rows),
        trajectory: None,
    });
    let report = NarmaReport {
        header: header_for(cfg, "narma10", info),
        nrmse: figure(r.nrmse, "test NRMSE")?,
        nrmse_paper: figure(r.nrmse_paper, "test NRMSE (paper's form)")?,
        train_nrmse: figure(r.train_nrmse, "training NRMSE")?,
        rank: r.rank.unwrap_or(0),
        rcond: cfg.rcond,
        input_redraws: redraws,
        n_features: r.n_features,
        wall_s: t0.elapsed().as_secs_f64(),
        test_target: truth.to_vec(),
        test_prediction: pred.to_vec(),
    };
    Ok((report, features))
}

/// Input, NARMA10 target and the number of redraws; inputs whose recursion diverges are
/// redrawn (deterministically).
///
/// # Errors
/// [`Error::Numerical`] when 64 draws diverge.
pub fn narma_series(cfg: &RunConfig) -> Result<(Vec<f64>, Vec<f64>, u64)> {
    for redraw in 0..64 {
        let u = uniform_series(cfg, redraw);
        let y = narma::narma10(&u);
        if y.iter().all(|v| v.is_finite() && v.abs() <= 10.0) {
            return Ok((u, y, redraw));
        }
    }
    Err(Error::numerical(
        "narma10",
        "the recursion diverged for 64 input draws",
    ))
}

/// [`narma_series`] for a given input: its first burn_in + train + test values, the target
/// from the recursion, no redraws.
///
/// # Errors
/// [`Error::Format`] naming the input when it is too short or the recursion diverges.
fn narma_series_of(cfg: &RunConfig, input: &InputSeries) -> Result<(Vec<f64>, Vec<f64>, u64)> {
    let steps = cfg.total_steps();
    let mut u = input
        .first(steps, "narma10", "burn_in + train + test steps")?
        .to_vec();
    // The last step's target Y_{steps} needs the recursion one step further; Y_n depends on
    // U_0..U_{n-1} only, so the value appended never enters a target.
    u.push(0.0);
    let y = narma::narma10(&u);
    if let Some(n) = y.iter().position(|v| !(v.is_finite() && v.abs() <= 10.0)) {
        return Err(Error::format(
            &format!("input {}", input.source),
            format!(
                "NARMA10 diverges on this input (|Y_{n}| = {:.4} > 10): expected an input that \
                 keeps the recursion bounded, such as values in [0, 0.5]",
                y[n].abs()
            ),
        ));
    }
    Ok((u, y, 0))
}

/// Memory-capacity figures.
#[derive(Debug, Clone, Serialize)]
pub struct McReport {
    /// The settings of the run.
    #[serde(flatten)]
    pub header: RunHeader,
    /// sum_{k=1}^{k_max} MC_k, out of sample (trained on train, scored on test).
    pub mc: f64,
    /// MC_0, the capacity for the current input, reported apart from `mc`.
    pub mc_0: f64,
    /// Sum over the delays with MC_k >= 0.01.
    pub mc_thresholded: f64,
    /// MC_k for k = 0..=k_max.
    pub mc_curve: Vec<f64>,
    /// Rank of the standardised training features.
    pub rank: usize,
    /// Relative singular-value cut-off of the fits.
    pub rcond: f64,
    /// Features per step the readouts are fitted on.
    pub n_features: usize,
    /// Wall time of the run, s.
    pub wall_s: f64,
}

/// Memory capacity (k = 1..=mc_max_delay).
///
/// # Errors
/// Invalid config, device or solver failure.
pub fn run_mc(cfg: &ValidConfig) -> Result<McReport> {
    run_mc_with_options(cfg, &RunOptions::default()).map(|(report, _)| report)
}

/// [`run_mc`] with `opts`: the input from `opts.input` (at least burn_in + train + test
/// values; the MC targets are its delays), the device through `opts`' wrappers, and the
/// run's `u` and `X` when asked for.
///
/// # Errors
/// As [`run_mc`]; an input that is too short (named).
pub fn run_mc_with_options(
    cfg: &ValidConfig,
    opts: &RunOptions,
) -> Result<(McReport, Option<RunFeatures>)> {
    cfg.check_task(crate::config::TaskKind::Mc)?;
    let t0 = std::time::Instant::now();
    check_mc_burn_in(cfg)?;
    let u = match &opts.input {
        None => uniform_series(cfg, 0),
        Some(input) => input
            .first(cfg.total_steps(), "mc", "burn_in + train + test steps")?
            .to_vec(),
    };
    let x = drive(cfg, &u, true, false, opts)?;
    let mc = capacity_of_blocks(cfg, &u, &x.train, &x.test)?;
    let report = McReport {
        header: header_for(cfg, "mc", &x.info),
        mc: mc.mc,
        mc_0: mc.mc0,
        mc_thresholded: mc.mc_thresholded,
        mc_curve: mc.curve,
        rank: mc.rank,
        rcond: cfg.rcond,
        n_features: x.n_features,
        wall_s: t0.elapsed().as_secs_f64(),
    };
    Ok((report, scalar_features(&u, x.all)))
}

/// NARMA10 NRMSE (std-normalised, test block) and MC from one drive of the NARMA10 input
/// through the step-by-step path. The input is i.i.d. Uniform(0, 0.5) whatever its redraw,
/// so its delays are MC targets as well; where every device run is costly (direct LLG)
/// both figures then come from the same features.
///
/// # Errors
/// Invalid config (including `burn_in < mc_max_delay`), device or fit failures.
pub fn narma10_and_mc(cfg: &ValidConfig) -> Result<(f64, f64)> {
    cfg.check_task(crate::config::TaskKind::Mc)?;
    check_mc_burn_in(cfg)?;
    let (b, tr, te) = (cfg.burn_in, cfg.train, cfg.test);
    let (u, y, _) = narma_series(cfg)?;
    let x = drive(cfg, &u, true, true, &RunOptions::default())?;
    // The least-squares readout of the target Y_{n+1}.
    let target = DMatrix::from_column_slice(tr, 1, &y[b + 1..b + tr + 1]);
    let readout = Lstsq { rcond: cfg.rcond }.fit(&x.train, &target)?.readout;
    let pred: Vec<f64> = readout
        .predict(&x.test)?
        .column(0)
        .iter()
        .copied()
        .collect();
    let nrmse = metrics::nrmse(&pred, &y[b + tr + 1..b + tr + te + 1])?;
    Ok((nrmse, capacity_of_blocks(cfg, &u, &x.train, &x.test)?.mc))
}

/// MC needs `mc_max_delay` steps of history before the first training row.
pub(crate) fn check_mc_burn_in(cfg: &RunConfig) -> Result<()> {
    if cfg.burn_in < cfg.mc_max_delay {
        return Err(Error::invalid(
            "burn_in",
            cfg.burn_in,
            &format!("at least mc_max_delay = {}", cfg.mc_max_delay),
        ));
    }
    Ok(())
}

/// Memory capacity of the training and test feature blocks (their rows the states after
/// the inputs from `burn_in` and from `burn_in + train` on) against the input `u`.
pub(crate) fn capacity_of_blocks(
    cfg: &RunConfig,
    u: &[f64],
    train: &DMatrix<f64>,
    test: &DMatrix<f64>,
) -> Result<capacity::MemoryCapacity> {
    let (b, tr) = (cfg.burn_in, cfg.train);
    capacity::memory_capacity(
        u,
        StepBlock::new(train, b),
        StepBlock::new(test, b + tr),
        &MemoryCapacityOptions {
            k_max: cfg.mc_max_delay,
            rcond: cfg.rcond,
            ..Default::default()
        },
    )
}

/// Memory capacity of the reservoir driven by the input `u` (burn_in + train + test
/// steps), through the device's step-by-step path: the features a device node streams.
///
/// # Errors
/// Invalid config, a short input or a failed fit.
pub fn memory_capacity_for_input(cfg: &ValidConfig, u: &[f64]) -> Result<capacity::MemoryCapacity> {
    check_mc_burn_in(cfg)?;
    let x = drive(cfg, u, true, true, &RunOptions::default())?;
    capacity_of_blocks(cfg, u, &x.train, &x.test)
}

/// IPC figures (degree 2 unless named otherwise).
#[derive(Debug, Clone, Serialize)]
pub struct IpcReport {
    /// The settings of the run.
    #[serde(flatten)]
    pub header: RunHeader,
    /// Degree-2 IPC over delays 0..K-1, capacities below the threshold set to 0.
    pub ipc: f64,
    /// The same without the threshold (inflated by ~ rank / T per target).
    pub ipc_raw: f64,
    /// chi2_ppf(1 - p, rank) / T.
    pub ipc_threshold: f64,
    /// Significance level p of the threshold.
    pub ipc_p: f64,
    /// Degree-2 IPC over delays 0..19 (saturation check).
    pub ipc_delays_lt20: f64,
    /// Degree-1 IPC (delays 0..100, in sample, thresholded).
    pub ipc1: f64,
    /// Delays K of the degree-2 targets.
    pub ipc_delays: usize,
    /// Rank of the standardised features (of n_features).
    pub rank: usize,
    /// Relative singular-value cut-off of the basis.
    pub rcond: f64,
    /// Features per step.
    pub n_features: usize,
    /// Rows used (the training block).
    pub n_samples: usize,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Degree-1 capacity per delay (plots).
    #[serde(skip)]
    pub ipc1_curve: Vec<f64>,
    /// Degree-2 capacity summed per larger delay (plots).
    #[serde(skip)]
    pub ipc2_by_delay: Vec<f64>,
}

/// IPC of degree 2 on the training block (in sample, Dambre et al.).
///
/// # Errors
/// Invalid config, device or solver failure.
pub fn run_ipc(cfg: &ValidConfig) -> Result<IpcReport> {
    run_ipc_with_options(cfg, &RunOptions::default()).map(|(report, _)| report)
}

/// [`run_ipc`] with `opts`: the input from `opts.input` (at least burn_in + train values:
/// IPC is measured in sample; its Legendre basis assumes inputs spread over [0, 0.5] as the
/// generated ones are), the device through `opts`' wrappers, and the run's `u` and `X`
/// when asked for.
///
/// # Errors
/// As [`run_ipc`]; an input that is too short (named).
pub fn run_ipc_with_options(
    cfg: &ValidConfig,
    opts: &RunOptions,
) -> Result<(IpcReport, Option<RunFeatures>)> {
    cfg.check_task(crate::config::TaskKind::Ipc)?;
    let t0 = std::time::Instant::now();
    let b = cfg.burn_in;
    if b + 1 < cfg.ipc_delays {
        return Err(Error::invalid(
            "burn_in",
            b,
            &format!(
                "at least ipc_delays - 1 = {}, so every IPC target has its input history",
                cfg.ipc_delays - 1
            ),
        ));
    }
    let u = match &opts.input {
        None => uniform_series(cfg, 0),
        Some(input) => input
            .first(cfg.burn_in + cfg.train, "ipc", "burn_in + train steps")?
            .to_vec(),
    };
    let x = drive(cfg, &u, false, false, opts)?;
    let ipc_opts = IpcOptions {
        k1_max: cfg.mc_max_delay.min(b),
        k2_window: cfg.ipc_delays,
        short_window: 20.min(cfg.ipc_delays),
        p: cfg.ipc_p,
        rcond: cfg.rcond,
        ..Default::default()
    };
    let ipc = capacity::ipc2(&u, StepBlock::new(&x.train, b), &ipc_opts)?;
    let mut ipc2_by_delay = vec![0.0; cfg.ipc_delays];
    for t in &ipc.ipc2_terms {
        if let Some(v) = ipc2_by_delay.get_mut(t.k2) {
            *v += t.capacity;
        }
    }
    let report = IpcReport {
        header: header_for(cfg, "ipc", &x.info),
        ipc: ipc.ipc2,
        ipc_raw: ipc.ipc2_raw,
        ipc_threshold: ipc.threshold,
        ipc_p: ipc.p,
        ipc_delays_lt20: ipc.ipc2_short,
        ipc1: ipc.ipc1,
        ipc_delays: cfg.ipc_delays,
        rank: ipc.rank,
        rcond: cfg.rcond,
        n_features: x.n_features,
        n_samples: ipc.n_samples,
        wall_s: t0.elapsed().as_secs_f64(),
        ipc1_curve: ipc.ipc1_curve.clone(),
        ipc2_by_delay,
    };
    Ok((report, scalar_features(&u, x.all)))
}
