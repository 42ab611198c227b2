//! Run configuration: one struct of typed fields, set key by key from a TOML file
//! (`--config FILE.toml`), flags, ROS 2 parameters or a sweep ([`RunConfig::set_key`]),
//! then validated as a whole (DESIGN §8). Unknown keys are rejected.

pub mod keys;
pub mod names;

pub use keys::{KEYS, KeyValue};
pub use names::{Backend, IntegratorKind, ReadoutSolver, ResponseKernel, TaskKind};

use crate::geometry::ContactRing;
use crate::micromag::device::{LlgSpec, PAPER_CELL, PAPER_MESH};
use crate::micromag::{AbsorbingEdges, Integrator};
use crate::physics::{Material, reference_current_density};
use crate::reservoir::features::FeatureKind;
use crate::response::device::ResponseSpec;
use crate::response::kernels::KernelKind;
use crate::{Error, Result};
use serde::Serialize;

/// Every setting of a run. Defaults are the paper's (DESIGN §2, §3).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunConfig {
    /// Device model.
    pub backend: Backend,
    /// kernel: the kernel file (`swrc calibrate -o FILE`); unset: the shipped calibration
    /// of this film.
    pub kernels: Option<String>,
    /// Response function of the response backend.
    pub kernel: ResponseKernel,
    /// G_ij = 0 for i != j (Fig. 4c).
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
    /// Contact radius a, m.
    pub contact_radius: f64,
    /// Gaussian kernel speed v, m/s (default: the dipole group velocity gamma mu0 Ms d / 4).
    pub speed: Option<f64>,
    /// Gaussian kernel width w, s.
    pub width: f64,
    /// Readout features.
    pub readout: FeatureKind,
    /// Seed of the masks and the input series.
    pub seed: u64,
    /// Saturation magnetisation, A/m.
    pub ms: f64,
    /// Exchange stiffness, J/m.
    pub aex: f64,
    /// External field mu0 H0, T.
    pub mu0_h0: f64,
    /// Gyromagnetic ratio, rad/(s T).
    pub gamma: f64,
    /// Film thickness, m.
    pub thickness: f64,
    /// Kernel history cut-off on |K| relative to its largest slot integral.
    pub kernel_cutoff: f64,
    /// Burn-in steps.
    pub burn_in: usize,
    /// Training steps.
    pub train: usize,
    /// Test steps.
    pub test: usize,
    /// Relative singular-value cut-off of the least-squares readout.
    pub rcond: f64,
    /// Largest delay of the memory capacity.
    pub mc_max_delay: usize,
    /// IPC: delays 0..K-1 of the degree-2 targets.
    pub ipc_delays: usize,
    /// IPC: chi-square threshold p-value.
    pub ipc_p: f64,
    /// Lorenz: number of trajectories (the VPT is their median).
    pub lorenz_trajectories: usize,
    /// Lorenz: ridge penalty of the readout (0: pseudo-inverse with `rcond`).
    pub lorenz_ridge: f64,
    /// Lorenz: error threshold of the valid prediction time.
    pub lorenz_threshold: f64,
    /// llg: cells per side of the N x N x 1 film.
    pub mesh: usize,
    /// llg: cell size in x and y, m.
    pub cell: f64,
    /// llg: width of the absorbing layer at the film edges, m.
    pub absorbing_width: f64,
    /// llg: damping at the film edge.
    pub absorbing_alpha: f64,
    /// llg: integrator, adaptive `rk45` or `rk4` with the fixed step `llg_dt`.
    pub llg_integrator: IntegratorKind,
    /// llg: RK4 step, s.
    pub llg_dt: f64,
    /// llg: RK45 error tolerance (largest local error of m per step).
    pub llg_max_err: f64,
    /// llg: relaxation time before the first input, s (at uniform damping 0.5).
    pub llg_relax: f64,
    /// llg: largest estimated memory of the film's solver, bytes (docs/LIMITS.md).
    pub llg_max_memory: u64,
}

/// Most steps of one schedule, `burn_in + train + test` (and each of them).
pub const MAX_SCHEDULE_STEPS: usize = 10_000_000;

/// Keys only the response backend reads.
pub const RESPONSE_KEYS: &[&str] = &["kernel", "isolated", "speed", "width", "kernel_cutoff"];
/// Keys only the kernel backend reads.
pub const KERNEL_KEYS: &[&str] = &["kernels"];
/// The llg keys the kernel backend reads too: they name the film its file must match.
pub const FILM_KEYS: &[&str] = &["mesh", "cell", "absorbing_width", "absorbing_alpha"];
/// Cells per side of the kernel backend's default film: the shipped
/// calibrations' (the paper's 1000 nm film on 10 nm cells; docs/KERNELS.md, "File format").
pub const KERNEL_DEFAULT_MESH: usize = 100;
/// Cell size of the kernel backend's default film, m (see [`KERNEL_DEFAULT_MESH`]).
pub const KERNEL_DEFAULT_CELL: f64 = 10e-9;
/// Keys only the llg backend reads.
pub const LLG_KEYS: &[&str] = &[
    "mesh",
    "cell",
    "absorbing_width",
    "absorbing_alpha",
    "llg_integrator",
    "llg_dt",
    "llg_max_err",
    "llg_relax",
    "llg_max_memory",
];
/// Keys only some task reads.
pub const TASK_KEYS: &[&str] = &[
    "mc_max_delay",
    "ipc_delays",
    "ipc_p",
    "lorenz_trajectories",
    "lorenz_ridge",
    "lorenz_threshold",
];

impl Default for RunConfig {
    fn default() -> Self {
        let m = Material::default();
        RunConfig {
            backend: Backend::Response,
            kernels: None,
            kernel: ResponseKernel::Dipole,
            isolated: false,
            np: 8,
            nv: 8,
            theta: 0.2e-9,
            alpha: m.alpha,
            r0: 250e-9,
            contact_radius: 20e-9,
            speed: None,
            width: 0.2e-9,
            readout: FeatureKind::Quadratic,
            seed: 1,
            ms: m.ms,
            aex: m.aex,
            mu0_h0: m.mu0_h0,
            gamma: m.gamma,
            thickness: m.thickness,
            kernel_cutoff: 1e-9,
            burn_in: 1000,
            train: 5000,
            test: 5000,
            rcond: 1e-10,
            mc_max_delay: 100,
            ipc_delays: 30,
            ipc_p: 1e-4,
            lorenz_trajectories: 5,
            lorenz_ridge: 1e-6,
            lorenz_threshold: 0.4,
            mesh: PAPER_MESH,
            cell: PAPER_CELL,
            absorbing_width: AbsorbingEdges::default().width,
            absorbing_alpha: AbsorbingEdges::default().alpha_max,
            llg_integrator: IntegratorKind::Rk45,
            llg_dt: 0.5e-12,
            llg_max_err: crate::micromag::solver::AdaptiveSettings::default().max_err,
            llg_relax: 1e-9,
            llg_max_memory: crate::micromag::device::DEFAULT_LLG_MAX_MEMORY,
        }
    }
}

impl RunConfig {
    /// For the `llg` backend on a film whose side `mesh * cell` is not the paper's
    /// 1000 nm: scales `r0` (unless `r0_explicit`) and `absorbing_width` (unless
    /// `width_explicit`) from their defaults by `side / 1000 nm`, so that the contacts
    /// keep their place relative to the film and sit in the undamped interior. Returns a
    /// one-line note of what changed, `None` when nothing did.
    pub fn scale_llg_geometry(
        &mut self,
        r0_explicit: bool,
        width_explicit: bool,
    ) -> Option<String> {
        if self.backend == Backend::Response || !(self.cell.is_finite() && self.cell > 0.0) {
            return None;
        }
        let side = self.mesh as f64 * self.cell;
        let paper = PAPER_MESH as f64 * PAPER_CELL;
        let s = side / paper;
        if (s - 1.0).abs() < 1e-9 || (r0_explicit && width_explicit) {
            return None;
        }
        let d = RunConfig::default();
        let mut what = Vec::new();
        if !r0_explicit {
            self.r0 = d.r0 * s;
            what.push(format!(
                "r0 {:.0} nm -> {:.1} nm",
                d.r0 * 1e9,
                self.r0 * 1e9
            ));
        }
        if !width_explicit {
            self.absorbing_width = d.absorbing_width * s;
            what.push(format!(
                "absorbing_width {:.0} nm -> {:.1} nm",
                d.absorbing_width * 1e9,
                self.absorbing_width * 1e9
            ));
        }
        Some(format!(
            "llg: reduced film {:.0} nm ({} x {:e} m cells) instead of the paper's {:.0} nm: scaled {} \
             (x{s:.3}, film side / 1000 nm) so the contacts sit in the undamped region",
            side * 1e9,
            self.mesh,
            self.cell,
            paper * 1e9,
            what.join(" and ")
        ))
    }

    /// For the `kernel` backend with neither `mesh` nor `cell` set: the shipped
    /// calibrations' film ([`KERNEL_DEFAULT_MESH`] x [`KERNEL_DEFAULT_CELL`], the same
    /// 1000 nm side as the paper's 200 x 5 nm), so that the defaults find a kernel file.
    pub fn apply_kernel_film_default(&mut self, mesh_explicit: bool, cell_explicit: bool) {
        if self.backend == Backend::Kernel && !mesh_explicit && !cell_explicit {
            self.mesh = KERNEL_DEFAULT_MESH;
            self.cell = KERNEL_DEFAULT_CELL;
        }
    }

    /// The llg integrator `llg_integrator` with its step or tolerance.
    pub fn integrator(&self) -> Integrator {
        match self.llg_integrator {
            IntegratorKind::Rk45 => Integrator::Rk45(crate::micromag::solver::AdaptiveSettings {
                max_err: self.llg_max_err,
                ..Default::default()
            }),
            IntegratorKind::Rk4 => Integrator::Rk4 { dt: self.llg_dt },
        }
    }

    /// The micromagnetic-device spec.
    ///
    /// # Errors
    /// Any invalid field ([`LlgSpec::validate`]).
    pub fn llg_spec(&self) -> Result<LlgSpec> {
        let spec = self.llg_spec_unchecked()?;
        spec.validate().map(|()| spec)
    }

    /// The llg spec of the film a kernel file must match (theta, integrator and the
    /// relaxation are not part of the film).
    ///
    /// # Errors
    /// Any invalid film field.
    pub fn film_llg_spec(&self) -> Result<LlgSpec> {
        let spec = self.film_llg_spec_unchecked()?;
        spec.validate().map(|()| spec)
    }

    /// The film's llg spec of a config already validated ([`ValidConfig`]).
    pub(crate) fn film_llg_spec_unchecked(&self) -> Result<LlgSpec> {
        let mut spec = self.film_base()?;
        spec.max_memory = u64::MAX;
        Ok(spec)
    }

    /// Ring, material, mesh and absorbing edges; the rest at [`LlgSpec::new`]'s defaults.
    fn film_base(&self) -> Result<LlgSpec> {
        let ring = ContactRing::new(self.np, self.r0, self.contact_radius)?;
        let mut spec = LlgSpec::new(ring, self.theta);
        spec.material = self.material();
        spec.mesh = self.mesh;
        spec.cell = self.cell;
        spec.absorbing = AbsorbingEdges {
            width: self.absorbing_width,
            alpha_max: self.absorbing_alpha,
        };
        Ok(spec)
    }

    /// The llg spec, for a constructor that validates it ([`LlgDevice::new`](crate::micromag::device::LlgDevice::new)).
    pub(crate) fn llg_spec_unchecked(&self) -> Result<LlgSpec> {
        let mut spec = self.film_base()?;
        spec.integrator = self.integrator();
        spec.relax_time = self.llg_relax;
        spec.slots_per_step = self.nv.max(1);
        spec.progress = true;
        spec.max_memory = self.llg_max_memory;
        Ok(spec)
    }

    /// The material with this config's values.
    pub fn material(&self) -> Material {
        Material {
            ms: self.ms,
            aex: self.aex,
            alpha: self.alpha,
            mu0_h0: self.mu0_h0,
            gamma: self.gamma,
            thickness: self.thickness,
            ..Material::default()
        }
    }

    /// The response function `kernel` (with `speed`, `width` for the Gaussian).
    pub fn kernel_kind(&self) -> KernelKind {
        match self.kernel {
            ResponseKernel::Dipole => KernelKind::Dipole,
            ResponseKernel::Exchange => KernelKind::Exchange,
            ResponseKernel::Gaussian => KernelKind::Gaussian {
                speed: self.speed_or_default(),
                width: self.width,
            },
        }
    }

    /// The Gaussian kernel speed: `speed` or the dipole group velocity.
    pub fn speed_or_default(&self) -> f64 {
        self.speed
            .unwrap_or_else(|| self.material().group_velocity())
    }

    /// 2 jc: current density per unit masked input, A/m^2.
    pub fn current_per_input(&self) -> f64 {
        2.0 * reference_current_density(self.contact_radius)
    }

    /// The response-device spec.
    ///
    /// # Errors
    /// Any invalid field.
    pub fn response_spec(&self) -> Result<ResponseSpec> {
        let spec = self.response_spec_unchecked()?;
        spec.validate().map(|()| spec)
    }

    /// The response spec, for a constructor that validates it ([`ResponseDevice::new`](crate::response::device::ResponseDevice::new)).
    pub(crate) fn response_spec_unchecked(&self) -> Result<ResponseSpec> {
        let ring = ContactRing::new(self.np, self.r0, self.contact_radius)?;
        let mut spec = ResponseSpec::new(ring, self.theta, self.kernel_kind());
        spec.material = self.material();
        spec.isolated = self.isolated;
        spec.rel_cutoff = self.kernel_cutoff;
        Ok(spec)
    }

    /// `burn_in + train + test`, checked: each part and the sum at most
    /// [`MAX_SCHEDULE_STEPS`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the part that is too long, or the sum.
    pub fn schedule_steps(&self) -> Result<usize> {
        let cap = format!("at most {MAX_SCHEDULE_STEPS} steps");
        for (field, v) in [
            ("burn_in", self.burn_in),
            ("train", self.train),
            ("test", self.test),
        ] {
            if v > MAX_SCHEDULE_STEPS {
                return Err(Error::invalid(field, v, &cap));
            }
        }
        self.burn_in
            .checked_add(self.train)
            .and_then(|v| v.checked_add(self.test))
            .filter(|&v| v <= MAX_SCHEDULE_STEPS)
            .ok_or_else(|| {
                Error::invalid(
                    "burn_in + train + test",
                    format!("{} + {} + {}", self.burn_in, self.train, self.test),
                    &format!("at most {MAX_SCHEDULE_STEPS} steps in all"),
                )
            })
    }

    /// `burn_in + train + test` of a validated config (saturating, so never wrapping).
    pub fn total_steps(&self) -> usize {
        self.burn_in
            .saturating_add(self.train)
            .saturating_add(self.test)
    }

    /// The given keys that this config's backend, or `task` when given, does not read:
    /// they are not validated, and callers say so on stderr (docs/LIMITS.md).
    pub fn unused_keys<'k>(
        &self,
        keys: impl IntoIterator<Item = &'k str>,
        task: Option<TaskKind>,
    ) -> Vec<&'k str> {
        let unread = |k: &str| match self.backend {
            Backend::Llg => RESPONSE_KEYS.contains(&k) || KERNEL_KEYS.contains(&k),
            Backend::Kernel => {
                (RESPONSE_KEYS.contains(&k) && k != "isolated")
                    || (LLG_KEYS.contains(&k) && !FILM_KEYS.contains(&k))
            }
            Backend::Response => LLG_KEYS.contains(&k) || KERNEL_KEYS.contains(&k),
        };
        keys.into_iter()
            .filter(|k| {
                unread(k) || task.is_some_and(|t| TASK_KEYS.contains(k) && !t.keys().contains(k))
            })
            .collect()
    }

    /// The one-line note about `unused` keys, `None` when there are none.
    pub fn unused_note(&self, unused: &[&str], task: Option<TaskKind>) -> Option<String> {
        if unused.is_empty() {
            return None;
        }
        let by = match task {
            Some(t) => format!("the {} backend or the {} task", self.backend, t.name()),
            None => format!("the {} backend", self.backend),
        };
        Some(format!(
            "note: {} not used by {by}: ignored and not checked",
            unused.join(", ")
        ))
    }

    /// Checks every field the run's backend reads, the readout and the schedule; the
    /// error names the field, the value and the allowed range. Task keys are checked by
    /// [`RunConfig::validated_for`]; keys of the other backend are not checked.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for the first bad field.
    pub fn validate(&self) -> Result<()> {
        ContactRing::new(self.np, self.r0, self.contact_radius)?;
        let (nv, train, test, rcond) = (self.nv, self.train, self.test, self.rcond);
        ensure((1..=256).contains(&nv), "nv", nv, "1 <= nv <= 256")?;
        ensure(train >= 10, "train", train, "at least 10 steps")?;
        ensure(test >= 10, "test", test, "at least 10 steps")?;
        let rows = self.schedule_steps()?;
        // Feature matrix and IPC targets are held in memory: keep each under ~1.6 GB.
        let n_features = self.readout.count(self.np, self.nv) as f64;
        if rows as f64 * n_features > MAX_CELLS {
            return Err(Error::invalid(
                "np x nv x (burn_in + train + test)",
                format!("{} features x {} steps", n_features, rows),
                "at most 2e8 feature values (about 1.6 GB)",
            ));
        }
        ensure(rcond > 0.0 && rcond < 1.0, "rcond", rcond, "0 < rcond < 1")?;
        match self.backend {
            Backend::Llg => {
                self.llg_spec()?;
            }
            // The film (ring, material, mesh); the file is matched when the device is built.
            Backend::Kernel => {
                self.film_llg_spec()?;
            }
            Backend::Response => {
                if let Some(v) = self.speed {
                    ensure(positive(v), "speed", v, "a finite speed > 0 m/s")?;
                }
                let width = self.width;
                ensure(positive(width), "width", width, "a finite width > 0 s")?;
                // Ring, theta, material, kernel, cut-off.
                self.response_spec()?;
            }
        }
        Ok(())
    }

    /// The config, validated ([`RunConfig::validate`]) once: what builds devices and runs
    /// the protocol, which then check nothing again.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for the first bad field.
    pub fn validated(self) -> Result<ValidConfig> {
        self.validate()?;
        Ok(ValidConfig {
            cfg: self,
            tasks: Vec::new(),
        })
    }

    /// [`RunConfig::validated`], and the keys `task` reads checked too (so that running
    /// the task checks nothing again).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for the first bad field.
    pub fn validated_for(self, task: TaskKind) -> Result<ValidConfig> {
        self.validated()?.for_task(task)
    }

    /// The keys `task` reads ([`TaskKind::keys`]) and their relation to the schedule; the
    /// other tasks' keys are not looked at.
    fn check_task_keys(&self, task: TaskKind) -> Result<()> {
        if matches!(task, TaskKind::Mc | TaskKind::Ipc) {
            let (d, train) = (self.mc_max_delay, self.train);
            let allowed = "1 <= mc_max_delay < train";
            ensure(d > 0 && d < train, "mc_max_delay", d, allowed)?;
        }
        // The first training row's targets reach mc_max_delay inputs back (IPC caps its
        // degree-1 delays at burn_in instead).
        if task == TaskKind::Mc && self.burn_in < self.mc_max_delay {
            return Err(Error::invalid(
                "burn_in",
                self.burn_in,
                &format!("at least mc_max_delay = {}", self.mc_max_delay),
            ));
        }
        if task == TaskKind::Ipc {
            let (d, p) = (self.ipc_delays, self.ipc_p);
            let allowed = "2 <= ipc_delays <= 200";
            ensure((2..=200).contains(&d), "ipc_delays", d, allowed)?;
            if self.burn_in.saturating_add(1) < d {
                return Err(Error::invalid(
                    "burn_in",
                    self.burn_in,
                    &format!(
                        "at least ipc_delays - 1 = {}, so every IPC target has its input history",
                        d - 1
                    ),
                ));
            }
            let k = d as f64;
            if (k + k * (k - 1.0) / 2.0 + 101.0) * self.train as f64 > MAX_CELLS {
                return Err(Error::invalid(
                    "ipc_delays",
                    d,
                    &format!(
                        "a window whose IPC targets x train = {} steps stay under 2e8 values",
                        self.train
                    ),
                ));
            }
            ensure(p > 0.0 && p < 1.0, "ipc_p", p, "0 < ipc_p < 1")?;
        }
        if task == TaskKind::Lorenz {
            let n = self.lorenz_trajectories;
            let allowed = "1 <= lorenz_trajectories <= 100";
            ensure((1..=100).contains(&n), "lorenz_trajectories", n, allowed)?;
            let (ridge, threshold) = (self.lorenz_ridge, self.lorenz_threshold);
            let ok = ridge.is_finite() && ridge >= 0.0;
            ensure(ok, "lorenz_ridge", ridge, "a finite value >= 0")?;
            let ok = positive(threshold);
            ensure(ok, "lorenz_threshold", threshold, "a finite value > 0")?;
        }
        Ok(())
    }
}

/// `Ok` when `ok`, else [`Error::InvalidParameter`] for `field` = `value`.
fn ensure(ok: bool, field: &str, value: impl std::fmt::Display, allowed: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(field, value, allowed))
    }
}

/// A finite value > 0.
fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// Most values of the feature matrix (and of the IPC targets) one run holds.
const MAX_CELLS: f64 = 2e8;

/// A [`RunConfig`] that passed [`RunConfig::validate`] ([`RunConfig::validated`]); it
/// derefs to the config, and cannot be changed into an invalid one.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct ValidConfig {
    cfg: RunConfig,
    /// The tasks whose keys are checked too ([`ValidConfig::for_task`]).
    #[serde(skip)]
    tasks: Vec<TaskKind>,
}

impl ValidConfig {
    /// The keys `task` reads and their relation to the schedule (the rest is checked);
    /// nothing to do when the config was validated for `task`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for the first bad task key.
    pub fn check_task(&self, task: TaskKind) -> Result<()> {
        if self.tasks.contains(&task) {
            return Ok(());
        }
        self.cfg.check_task_keys(task)
    }

    /// The config with the keys of `task` checked too, so that running it checks nothing.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for the first bad task key.
    pub fn for_task(mut self, task: TaskKind) -> Result<Self> {
        self.check_task(task)?;
        self.tasks.push(task);
        Ok(self)
    }

    /// The same config for one Lorenz trajectory (a protocol runs one at a time).
    pub fn one_trajectory(&self) -> Self {
        ValidConfig {
            cfg: RunConfig {
                lorenz_trajectories: 1,
                ..self.cfg.clone()
            },
            tasks: self.tasks.clone(),
        }
    }

    /// The config itself.
    pub fn into_inner(self) -> RunConfig {
        self.cfg
    }
}

impl std::ops::Deref for ValidConfig {
    type Target = RunConfig;
    fn deref(&self) -> &RunConfig {
        &self.cfg
    }
}
