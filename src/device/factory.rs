//! The device a run config names: the response-function model, the micromagnetic film
//! or the film's measured kernels ([`build_device`], [`build_device_for`]).
//!
//! The film learns the run's planned input steps ([`planned_steps`]), so that its
//! progress is one task over the whole run, however the steps arrive (one per call in
//! the streaming tasks).

use crate::Result;
use crate::config::{Backend, TaskKind, ValidConfig};
use crate::device::Device;
use crate::kernel::device::{KernelDevice, KernelSpec};
use crate::micromag::LlgDevice;
use crate::progress::RunPlan;
use crate::protocol::schedule::EPISODE_STEPS;
use crate::response::device::ResponseDevice;
use serde::Serialize;

/// The kernel file a run used.
#[derive(Debug, Clone, Serialize)]
pub struct KernelsRef {
    /// Path of the kernel file.
    pub file: String,
    /// Content hash: `sha256:` and 64 hex digits.
    pub hash: String,
    /// Cells per side of the calibration's film.
    pub mesh: usize,
    /// Cell size of the calibration's film, m.
    pub cell: f64,
}

/// What a run reports about the device it built.
#[derive(Debug, Clone, Default)]
pub struct DeviceInfo {
    /// Kernel history kept, in slots.
    pub history_slots: usize,
    /// Estimated relative L1 mass of the dropped kernel tail.
    pub tail_rel_l1: f64,
    /// Whether the history hit its cap before the cut-off.
    pub capped: bool,
    /// kernel backend: the file used.
    pub kernels: Option<KernelsRef>,
}

/// The input steps a run of `task` plans on its devices, and how many devices it builds
/// one after another to do them: the blocks' burn_in + train + test (IPC: burn_in + train,
/// it scores no test block), or for Lorenz one episode per trajectory, each on a fresh
/// device.
pub fn planned_steps(cfg: &ValidConfig, task: Option<TaskKind>) -> RunPlan {
    let blocks = cfg.total_steps() as u64;
    match task {
        Some(TaskKind::Lorenz) => {
            let n = cfg.lorenz_trajectories.max(1) as u64;
            RunPlan {
                steps: (EPISODE_STEPS as u64).saturating_mul(n),
                parts: n,
            }
        }
        Some(TaskKind::Ipc) => RunPlan::single(cfg.burn_in.saturating_add(cfg.train) as u64),
        Some(TaskKind::Narma10 | TaskKind::Mc) | None => RunPlan::single(blocks),
    }
}

/// Builds the configured device: the response-function model, the micromagnetic film
/// (relaxed; history fields of [`DeviceInfo`] are 0 then) or the film's kernels. The
/// film's progress plans the blocks' steps (burn_in + train + test); a task whose run
/// differs uses [`build_device_for`].
///
/// # Errors
/// Invalid config or kernel quadrature failure.
pub fn build_device(cfg: &ValidConfig) -> Result<(Box<dyn Device>, DeviceInfo)> {
    build_planned(cfg, planned_steps(cfg, None))
}

/// [`build_device`] for a run of `task`: the film's progress counts that task's plan
/// ([`planned_steps`]; Lorenz: every trajectory's device continues one task).
///
/// # Errors
/// As [`build_device`].
pub fn build_device_for(
    cfg: &ValidConfig,
    task: TaskKind,
) -> Result<(Box<dyn Device>, DeviceInfo)> {
    build_planned(cfg, planned_steps(cfg, Some(task)))
}

/// [`build_device`] with the film's progress plan.
fn build_planned(cfg: &ValidConfig, plan: RunPlan) -> Result<(Box<dyn Device>, DeviceInfo)> {
    match cfg.backend {
        Backend::Llg => {
            let mut spec = cfg.llg_spec_unchecked()?;
            spec.progress_plan = plan;
            let dev = LlgDevice::new(spec)?;
            Ok((Box::new(dev), DeviceInfo::default()))
        }
        Backend::Kernel => {
            let film = crate::kernel::file::FilmSpec::of(&cfg.film_llg_spec_unchecked()?);
            let (path, file) = crate::kernel::resolve(&film, cfg.kernels.as_deref())?;
            let kernels = KernelsRef {
                file: path.display().to_string(),
                hash: file.content_hash.clone(),
                mesh: file.film.mesh,
                cell: file.film.cell,
            };
            let tail = file.calibration.tail_rel_l1;
            let dev = KernelDevice::new(KernelSpec {
                file,
                theta: cfg.theta,
                isolated: cfg.isolated,
            })?;
            let info = DeviceInfo {
                history_slots: dev.history_slots(),
                tail_rel_l1: tail,
                capped: false,
                kernels: Some(kernels),
            };
            Ok((Box::new(dev), info))
        }
        Backend::Response => {
            let dev = ResponseDevice::new(cfg.response_spec_unchecked()?)?;
            let info = DeviceInfo {
                history_slots: dev.history_slots(),
                tail_rel_l1: dev.tail_rel_l1(),
                capped: dev.history_capped(),
                kernels: None,
            };
            if info.capped {
                crate::progress::notice(&format!(
                    "warning: the kernel history hit its cap of {} slots before decaying to the \
                     cut-off; estimated dropped L1 mass {:.2e} (raise theta or alpha to shorten it)",
                    info.history_slots, info.tail_rel_l1
                ));
            }
            Ok((Box::new(dev), info))
        }
    }
}
