//! The device a run config names: the response-function model, the micromagnetic film
//! or the film's measured kernels ([`build_device`]).

use crate::Result;
use crate::config::{Backend, ValidConfig};
use crate::device::Device;
use crate::kernel::device::{KernelDevice, KernelSpec};
use crate::micromag::LlgDevice;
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

/// Builds the configured device: the response-function model, the micromagnetic film
/// (relaxed; history fields of [`DeviceInfo`] are 0 then) or the film's kernels.
///
/// # Errors
/// Invalid config or kernel quadrature failure.
pub fn build_device(cfg: &ValidConfig) -> Result<(Box<dyn Device>, DeviceInfo)> {
    match cfg.backend {
        Backend::Llg => {
            let dev = LlgDevice::new(cfg.llg_spec_unchecked()?)?;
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
