//! `swrc physics kernel-check`: the kernel backend against direct LLG on the same film and
//! the same input (docs/KERNELS.md, "Kernel vs direct LLG: results").
//!
//! A reduced film, calibrated (or given), is driven by the paper's masked NARMA10 input
//! (seed 1) through both models: the relative RMS error of m_x over every contact and slot
//! after the first 20 steps, at 1x, 0.5x and 2x the protocol's current; then NARMA10 NRMSE
//! and MC from a reduced schedule, same seeds, both models, both from one drive of the
//! NARMA10 input ([`experiment::narma10_and_mc`]). The direct LLG runs share the worker
//! threads; their results can be kept in an `.npz` file (`llg_cache`) tagged with every
//! setting they depend on, so other calibrations of the same film (another operating
//! point, sampling or amplitude) are compared without rerunning them.

use crate::config::{Backend, RunConfig, ValidConfig};
use crate::device::{ContactStates, Device};
use crate::kernel::calibrate::{CalibrateOptions, calibrate, run_queue};
use crate::kernel::file::FilmSpec;
use crate::kernel::npz::{self, Array};
use crate::micromag::LlgDevice;
use crate::reservoir::encoder::{Encoder, InputScale};
use crate::reservoir::features::FeatureKind;
use crate::reservoir::mask::MaskValues;
use crate::tasks::experiment::{self, narma_series};
use crate::{Error, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Settings of the check.
#[derive(Debug, Clone, Serialize)]
pub struct CheckSetup {
    /// Cells per side of the reduced film.
    pub mesh: usize,
    /// Cell size in x and y, m.
    pub cell: f64,
    /// Gilbert damping of the film.
    pub alpha: f64,
    /// RK45 tolerance of both the calibration and the direct run.
    pub max_err: f64,
    /// Input steps of the trace comparison; the first `skip` are not scored.
    pub trace_steps: usize,
    /// Leading trace steps left out of the score.
    pub skip: usize,
    /// Reduced schedule of MC and NARMA10.
    pub burn_in: usize,
    /// Training steps of the reduced schedule.
    pub train: usize,
    /// Test steps of the reduced schedule.
    pub test: usize,
    /// Largest delay of the MC task.
    pub mc_max_delay: usize,
    /// Readout features of both models.
    pub readout: FeatureKind,
    /// Seed of the masks and inputs.
    pub seed: u64,
    /// Calibration cap and window, s.
    pub max_duration: f64,
    /// Settling window of the calibration, s.
    pub window: f64,
    /// Worker threads the direct LLG runs share.
    pub threads: usize,
}

impl CheckSetup {
    /// The full check: a 640 nm film of 32 x 32 cells of 20 nm (the geometry scaled as for
    /// any reduced llg film), alpha 5e-4, 300 trace steps, schedule 100 / 1000 / 500 (the
    /// 128 quadratic features need ~10 training rows each for test scores that do not
    /// swing with round-off-sized differences).
    pub fn full() -> Self {
        CheckSetup {
            mesh: 32,
            cell: 20e-9,
            alpha: 5e-4,
            max_err: 1e-8,
            trace_steps: 300,
            skip: 20,
            burn_in: 100,
            train: 1000,
            test: 500,
            mc_max_delay: 100,
            readout: FeatureKind::Quadratic,
            seed: 1,
            max_duration: 60e-9,
            window: 2.5e-9,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get().min(2)),
        }
    }

    /// The small version CI runs: 16 x 16 cells of 20 nm, alpha 5e-2, max_err 1e-7, 60
    /// trace steps, linear readout (64 features), schedule 20 / 240 / 100.
    pub fn quick() -> Self {
        CheckSetup {
            mesh: 16,
            alpha: 5e-2,
            max_err: 1e-7,
            trace_steps: 60,
            burn_in: 20,
            train: 240,
            test: 100,
            mc_max_delay: 20,
            readout: FeatureKind::Linear,
            max_duration: 10e-9,
            window: 1e-9,
            ..Self::full()
        }
    }

    /// The run config of the check's film for `backend`.
    fn config(&self, backend: Backend) -> RunConfig {
        let mut c = RunConfig {
            backend,
            mesh: self.mesh,
            cell: self.cell,
            alpha: self.alpha,
            llg_max_err: self.max_err,
            burn_in: self.burn_in,
            train: self.train,
            test: self.test,
            mc_max_delay: self.mc_max_delay,
            readout: self.readout,
            seed: self.seed,
            ..RunConfig::default()
        };
        c.scale_llg_geometry(false, false);
        c
    }
}

/// Where the check's kernels and direct runs come from.
#[derive(Debug, Clone, Default)]
pub struct CheckOptions {
    /// A calibration of the check's film to reuse (its film is verified), else one is
    /// measured ...
    pub kernels: Option<PathBuf>,
    /// ... at this operating point (units of jc, [`CalibrateOptions::bias_jc`]) ...
    pub bias_jc: f64,
    /// ... and kept here (else in a temporary file).
    pub write_kernels: Option<PathBuf>,
    /// Direct LLG results: read from this file when its tag matches, else computed and
    /// written to it.
    pub llg_cache: Option<PathBuf>,
    /// Progress lines on stderr.
    pub progress: bool,
}

/// The figures of the check.
#[derive(Debug, Clone, Serialize)]
pub struct KernelCheck {
    /// The settings the figures come from.
    pub setup: CheckSetup,
    /// Path of the kernel file used.
    pub kernels: String,
    /// Content hash of the kernel file: `sha256:` and 64 hex digits.
    pub kernels_hash: String,
    /// The kernels' operating point, units of jc.
    pub bias_jc: f64,
    /// Whether the direct LLG results were read from `llg_cache`.
    pub llg_cached: bool,
    /// Radius of the contact circle of the reduced film, m.
    pub r0: f64,
    /// Relative RMS error of the kernel model's m_x against direct LLG at the protocol's current.
    pub trace_rel_rms: f64,
    /// The same at half the protocol's current.
    pub trace_rel_rms_half: f64,
    /// The same at twice the protocol's current.
    pub trace_rel_rms_double: f64,
    /// Memory capacity of direct LLG.
    pub mc_llg: f64,
    /// Memory capacity of the kernel model.
    pub mc_kernel: f64,
    /// NARMA10 test NRMSE of direct LLG.
    pub nrmse_llg: f64,
    /// NARMA10 test NRMSE of the kernel model.
    pub nrmse_kernel: f64,
    /// |kernel - llg| / llg of the memory capacity.
    pub mc_rel_diff: f64,
    /// |kernel - llg| / llg of the NARMA10 NRMSE.
    pub nrmse_rel_diff: f64,
    /// The bars: trace <= 5% at 1x, MC and NRMSE within 10%.
    pub trace_pass: bool,
    /// Whether MC and NRMSE agree within 10%.
    pub scores_pass: bool,
    /// Wall time of the calibration, s.
    pub calibration_wall_s: f64,
    /// Wall time of the direct LLG runs, s.
    pub llg_wall_s: f64,
    /// Wall time of the kernel model's runs, s.
    pub kernel_wall_s: f64,
}

/// m_x of `device` driven by the masked input `u` at `scale` x the protocol's current.
fn drive_mx(device: &mut dyn Device, cfg: &RunConfig, u: &[f64], scale: f64) -> Result<Vec<f64>> {
    let currents = drive_currents(cfg, u, scale)?;
    let mut out = ContactStates::new(cfg.np);
    device.process(&currents, &mut out)?;
    Ok(out.mx)
}

/// The currents of the masked input `u`, `[step][slot][contact]`: the protocol's encoder
/// (mask stream 0 of the seed) at `scale` x its current.
fn drive_currents(cfg: &RunConfig, u: &[f64], scale: f64) -> Result<Vec<f64>> {
    let encoder = Encoder::seeded(
        cfg.np,
        cfg.nv,
        MaskValues::ZeroOne,
        cfg.seed,
        1,
        cfg.current_per_input() * scale,
    )?;
    let slots = (encoder.n_contacts() * encoder.n_virtual()).max(1);
    let mut currents = vec![0.0; u.len() * slots];
    for (&un, step) in u.iter().zip(currents.chunks_exact_mut(slots)) {
        encoder.encode(&[un], InputScale::IDENTITY, step)?;
    }
    Ok(currents)
}

/// sqrt(sum (a - b)^2 / sum (b - b0)^2) over entries from `from`, b0 the rest state of
/// each contact (`m0x`, repeating every Np entries).
fn rel_rms(a: &[f64], b: &[f64], m0x: &[f64], from: usize) -> f64 {
    let np = m0x.len();
    let (mut num, mut den) = (0.0, 0.0);
    for k in from..a.len().min(b.len()) {
        num += (a[k] - b[k]).powi(2);
        den += (b[k] - m0x[k % np]).powi(2);
    }
    (num / den).sqrt()
}

/// The direct LLG results of the check: m_x traces at each scale, NARMA10 NRMSE and MC.
#[derive(Debug, Clone)]
struct DirectRuns {
    traces: Vec<Vec<f64>>,
    nrmse: f64,
    mc: f64,
    wall_s: f64,
}

/// Everything the direct runs depend on, as the cache file's tag.
fn cache_tag(setup: &CheckSetup, spec: &crate::micromag::device::LlgSpec) -> String {
    let (integ, max_err, dt) = crate::kernel::file::integrator_fields(&spec.integrator);
    format!(
        "{CACHE_FORMAT}|{}|{integ}|{max_err:?}|{dt:?}|{:e}|{:e}|{:e}|{}|{}|{}|{}|{}|{}|{}|{}",
        serde_json::to_string(&FilmSpec::of(spec)).unwrap_or_default(),
        spec.theta,
        spec.relax_time,
        spec.relax_alpha,
        spec.slots_per_step,
        setup.trace_steps,
        setup.burn_in,
        setup.train,
        setup.test,
        setup.mc_max_delay,
        setup.readout,
        setup.seed,
    )
}

/// Format tag that starts every cache file's tag.
const CACHE_FORMAT: &str = "swrc-kernel-check-llg/1";

/// The cached runs in `path` if its tag is `tag` and it holds `n_traces` traces of `len`.
fn load_cache(path: &Path, tag: &str, n_traces: usize, len: usize) -> Option<DirectRuns> {
    let mut arrays = npz::load_tagged(path, tag)?;
    let (shape, data) = arrays.remove("traces")?;
    let (_, f) = arrays.remove("figures")?;
    // `chunks` needs a non-zero length; a zero-length trace is never a usable cache.
    (len > 0 && shape == [n_traces, len] && f.len() == 3).then(|| DirectRuns {
        traces: data.chunks(len).map(<[f64]>::to_vec).collect(),
        nrmse: f[0],
        mc: f[1],
        wall_s: f[2],
    })
}

/// Refuses, before any costly run, a cache path that is not a cache file (it would be
/// overwritten) or cannot be written.
fn check_cache_path(path: &Path) -> Result<()> {
    let not_cache = || {
        Error::invalid(
            "llg_cache",
            path.display(),
            "a kernel-check cache file (.npz written by --llg-cache) or a new path; this file \
             is something else and would be overwritten",
        )
    };
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    if path.exists() {
        let bytes = std::fs::read(path).map_err(io)?;
        let members = npz::read(&bytes, "llg_cache").map_err(|_| not_cache())?;
        let ours = members.iter().any(|(name, a)| {
            name == "tag" && matches!(a, Array::Str(t) if t.starts_with(CACHE_FORMAT))
        });
        if !ours {
            return Err(not_cache());
        }
    }
    // Writable where the results will go.
    let mut probe = path.as_os_str().to_owned();
    probe.push(".probe");
    std::fs::write(&probe, b"").map_err(io)?;
    std::fs::remove_file(&probe).ok();
    Ok(())
}

fn save_cache(path: &Path, tag: &str, runs: &DirectRuns) -> Result<()> {
    let len = runs.traces.first().map_or(0, Vec::len);
    npz::save_tagged(
        path,
        tag,
        vec![
            ("traces", vec![runs.traces.len(), len], runs.traces.concat()),
            ("figures", vec![3], vec![runs.nrmse, runs.mc, runs.wall_s]),
        ],
    )
}

/// The direct LLG runs on the worker threads: the two tasks (job 0) and a trace at each
/// of `scales` (jobs 1 ..).
fn direct_runs(
    setup: &CheckSetup,
    spec: &crate::micromag::device::LlgSpec,
    llg_cfg: &ValidConfig,
    u_trace: &[f64],
    scales: &[f64],
) -> Result<DirectRuns> {
    let t1 = Instant::now();
    let runs = run_queue(setup.threads, 1 + scales.len(), |k| match k {
        0 => experiment::narma10_and_mc(llg_cfg).map(|(nrmse, mc)| vec![nrmse, mc]),
        _ => {
            let mut dev = LlgDevice::new(spec.clone())?;
            drive_mx(&mut dev, llg_cfg, u_trace, scales[k - 1])
        }
    })?;
    let missing = || Error::numerical("kernel-check", "a direct LLG run left no result");
    let mut runs = runs
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or_else(missing)?;
    let traces = runs.split_off(1);
    let [nrmse, mc] = runs[0][..] else {
        return Err(missing());
    };
    Ok(DirectRuns {
        traces,
        nrmse,
        mc,
        wall_s: t1.elapsed().as_secs_f64(),
    })
}

/// Runs the check (module docs, [`CheckOptions`]).
///
/// # Errors
/// Solver, calibration or file errors.
pub fn kernel_check(setup: &CheckSetup, o: &CheckOptions) -> Result<KernelCheck> {
    let llg_cfg = setup.config(Backend::Llg).validated()?;
    // Every setting is checked before the first costly run.
    llg_cfg.check_task(crate::config::TaskKind::Mc)?;
    let spec = llg_cfg.llg_spec_unchecked()?;
    if let Some(p) = &o.llg_cache {
        check_cache_path(p)?;
    }
    let t0 = Instant::now();
    let path: PathBuf = match &o.kernels {
        Some(p) => p.clone(),
        None => {
            let mut opts = CalibrateOptions::new(spec.clone());
            opts.max_duration = setup.max_duration;
            opts.window = setup.window;
            opts.check_window = 0.0;
            opts.bias_jc = o.bias_jc;
            opts.threads = setup.threads;
            opts.progress = o.progress;
            let file = calibrate(&opts)?;
            let p = o.write_kernels.clone().unwrap_or_else(|| {
                std::env::temp_dir().join(format!("swrc-kernel-check-{}.npz", std::process::id()))
            });
            file.save(&p)?;
            p
        }
    };
    let calibration_wall_s = t0.elapsed().as_secs_f64();
    let mut kernel_cfg = setup.config(Backend::Kernel);
    kernel_cfg.kernels = Some(path.display().to_string());
    let kernel_cfg = kernel_cfg.validated()?;
    let film = FilmSpec::of(&kernel_cfg.film_llg_spec_unchecked()?);
    let (_, file) = crate::kernel::resolve(&film, kernel_cfg.kernels.as_deref())?;
    // The relaxed film's m_x: the rest the errors are measured against, whatever the
    // kernels' operating point.
    let m0x: Vec<f64> = LlgDevice::new(spec.clone())?
        .contact_means()
        .iter()
        .map(|m| m[0])
        .collect();
    let (u, _, _) = narma_series(&llg_cfg)?;
    let u_trace = &u[..setup.trace_steps.min(u.len())];
    let skip = setup.skip * llg_cfg.nv * llg_cfg.np;

    let scales = [1.0, 0.5, 2.0];
    let tag = cache_tag(setup, &spec);
    let cached = o.llg_cache.as_deref().and_then(|p| {
        load_cache(
            p,
            &tag,
            scales.len(),
            u_trace.len() * llg_cfg.nv * llg_cfg.np,
        )
    });
    let llg_cached = cached.is_some();
    if let Some(p) = o.llg_cache.as_deref().filter(|p| !llg_cached && p.exists())
        && o.progress
    {
        crate::progress::notice(&format!(
            "kernel-check: {} holds direct runs of other settings; they are rerun and replace it",
            p.display()
        ));
    }
    let direct = match cached {
        Some(d) => d,
        None => {
            let d = direct_runs(setup, &spec, &llg_cfg, u_trace, &scales)?;
            if let Some(p) = &o.llg_cache {
                save_cache(p, &tag, &d)?;
            }
            d
        }
    };
    let t2 = Instant::now();
    let mut rel = [0.0; 3];
    for (i, &scale) in scales.iter().enumerate() {
        let (mut dev, _) = crate::device::factory::build_device(&kernel_cfg)?;
        let mx = drive_mx(dev.as_mut(), &kernel_cfg, u_trace, scale)?;
        rel[i] = rel_rms(&mx, &direct.traces[i], &m0x, skip);
    }
    let (nrmse_kernel, mc_kernel) = experiment::narma10_and_mc(&kernel_cfg)?;
    let kernel_wall_s = t2.elapsed().as_secs_f64();
    let (nrmse_llg, mc_llg, llg_wall_s) = (direct.nrmse, direct.mc, direct.wall_s);
    let mc_rel_diff = (mc_kernel - mc_llg).abs() / mc_llg.abs();
    let nrmse_rel_diff = (nrmse_kernel - nrmse_llg).abs() / nrmse_llg.abs();
    Ok(KernelCheck {
        setup: setup.clone(),
        kernels: path.display().to_string(),
        kernels_hash: file.content_hash.clone(),
        bias_jc: file.calibration.bias_jc,
        llg_cached,
        r0: llg_cfg.r0,
        trace_rel_rms: rel[0],
        trace_rel_rms_half: rel[1],
        trace_rel_rms_double: rel[2],
        mc_llg,
        mc_kernel,
        nrmse_llg,
        nrmse_kernel,
        mc_rel_diff,
        nrmse_rel_diff,
        trace_pass: rel[0] <= 0.05,
        scores_pass: mc_rel_diff <= 0.1 && nrmse_rel_diff <= 0.1,
        calibration_wall_s,
        llg_wall_s,
        kernel_wall_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reservoir::mask::Mask;

    #[test]
    fn drive_currents_are_mask_times_input_times_current() {
        let cfg = RunConfig {
            np: 3,
            nv: 2,
            seed: 9,
            ..RunConfig::default()
        };
        let u = [0.1, 0.37, 0.0, 0.49];
        let scale = 0.25;
        let got = drive_currents(&cfg, &u, scale).unwrap();
        // b * u * (2 jc * scale), slot-major per step, from the seed's first mask stream.
        let mask = Mask::random(3, 2, MaskValues::ZeroOne, 9, 0).unwrap();
        let j = cfg.current_per_input() * scale;
        let want: Vec<f64> = u
            .iter()
            .flat_map(|&un| mask.values().iter().map(move |b| b * un * j))
            .collect();
        assert_eq!(
            got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            want.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}
