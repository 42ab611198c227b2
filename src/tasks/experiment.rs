//! The paper's protocol end to end (DESIGN §3): build the device from a [`RunConfig`],
//! drive it with the seeded input through seeded masks, train the readout and score.
//! Each task returns its figures as a struct that serialises to the CLI's JSON.

use crate::config::{Backend, ReadoutSolver, ResponseKernel, RunConfig, ValidConfig};
use crate::device::Device;
use crate::device::factory::{DeviceInfo, KernelsRef, build_device};
use crate::protocol::local::run_local;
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

/// Builds the reservoir with `n_masks` masks drawn from `cfg.seed` (streams 0, 1, ...).
///
/// # Errors
/// Invalid config or device construction failure.
pub(crate) fn build_reservoir(
    cfg: &ValidConfig,
    values: MaskValues,
    n_masks: usize,
) -> Result<(Reservoir, DeviceInfo)> {
    let (device, info) = build_device(cfg)?;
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
    n_features: usize,
    info: DeviceInfo,
}

/// Drives a fresh {0,1}-masked reservoir with `u` (burn-in, train and, if `with_test`, test
/// steps) and returns the train and test feature blocks.
///
/// With `exact_streaming` the device takes no open-loop fast path, so the features equal a
/// live run streamed one step per message bit for bit (the NARMA10 pipeline's check).
fn drive(cfg: &ValidConfig, u: &[f64], with_test: bool, exact_streaming: bool) -> Result<Blocks> {
    let (mut res, info) = build_reservoir(cfg, MaskValues::ZeroOne, 1)?;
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
        n_features: res.n_features(),
        info,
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
/// node's protocol ([`run_local`]) on the configured device ([`build_device`]).
///
/// # Errors
/// Invalid config, device or solver failure.
pub fn run_narma10(cfg: &ValidConfig) -> Result<NarmaReport> {
    cfg.check_task(crate::config::TaskKind::Narma10)?;
    let t0 = std::time::Instant::now();
    let series = narma_series(cfg)?;
    let (mut device, info) = build_device(cfg)?;
    narma10_on(cfg, device.as_mut(), &info, series, t0)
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
    narma10_on(cfg, device, &info, series, t0)
}

/// The NARMA10 run itself: input `u`, target `y` and the number of redraws on `device`.
fn narma10_on(
    cfg: &ValidConfig,
    device: &mut dyn Device,
    info: &DeviceInfo,
    (u, y, redraws): (Vec<f64>, Vec<f64>, u64),
    t0: std::time::Instant,
) -> Result<NarmaReport> {
    // The readout node's protocol on a device streamed one step per message.
    device.set_fast_paths(false);
    let mut run = Protocol::new(cfg, Task::Narma10, ReadoutSolver::Lstsq, 0.0, 1)?;
    let total = run.total_steps() as usize;
    let steps = (0..total).map(|n| (&u[n..n + 1], &y[n + 1..n + 2]));
    let r = run_local("narma10", &mut run, device, steps)?;
    if let Some(note) = device.cost_report() {
        crate::progress::notice(&note);
    }
    let (pred, truth) = run.test_scores();
    let figure = |v: Option<f64>, what: &str| {
        v.filter(|v| v.is_finite())
            .ok_or_else(|| Error::numerical("narma10", format!("no finite {what}")))
    };
    Ok(NarmaReport {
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
    })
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
    cfg.check_task(crate::config::TaskKind::Mc)?;
    let t0 = std::time::Instant::now();
    check_mc_burn_in(cfg)?;
    let u = uniform_series(cfg, 0);
    let x = drive(cfg, &u, true, false)?;
    let mc = capacity_of_blocks(cfg, &u, &x.train, &x.test)?;
    Ok(McReport {
        header: header_for(cfg, "mc", &x.info),
        mc: mc.mc,
        mc_0: mc.mc0,
        mc_thresholded: mc.mc_thresholded,
        mc_curve: mc.curve,
        rank: mc.rank,
        rcond: cfg.rcond,
        n_features: x.n_features,
        wall_s: t0.elapsed().as_secs_f64(),
    })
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
    let x = drive(cfg, &u, true, true)?;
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
    let x = drive(cfg, u, true, true)?;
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
    let u = uniform_series(cfg, 0);
    let x = drive(cfg, &u, false, false)?;
    let opts = IpcOptions {
        k1_max: cfg.mc_max_delay.min(b),
        k2_window: cfg.ipc_delays,
        short_window: 20.min(cfg.ipc_delays),
        p: cfg.ipc_p,
        rcond: cfg.rcond,
        ..Default::default()
    };
    let ipc = capacity::ipc2(&u, StepBlock::new(&x.train, b), &opts)?;
    let mut ipc2_by_delay = vec![0.0; cfg.ipc_delays];
    for t in &ipc.ipc2_terms {
        if let Some(v) = ipc2_by_delay.get_mut(t.k2) {
            *v += t.capacity;
        }
    }
    Ok(IpcReport {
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
    })
}
