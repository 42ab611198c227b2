//! The micromagnetic device: the `llg` backend of [`Device`] (DESIGN §2, §4).
//!
//! An [`LlgDevice`] is the paper's film as a finite-difference micromagnetic model: an
//! `N x N x 1` mesh of `cell x cell x d` cells (d = the film thickness, one cell thick),
//! Zeeman (mu0 H0 along +z), exchange and demag fields, per-cell Gilbert damping with
//! [`AbsorbingEdges`], and mumax3's Slonczewski spin-transfer torque (P =
//! `material.polarization`, Lambda = 1, epsilon' = 0, fixed layer p = e_x; sign
//! convention in [`super::torque`]: J > 0 turns m towards +x) driven through
//! `Np` contact cylinders of radius a centred on the [`ContactRing`] positions.
//!
//! # Protocol of [`Device::process`]
//! The segment is checked at the boundary ([`validate_segment`]); then, slot by slot,
//! the current density of each contact is written into its cells (zero elsewhere), the
//! solver advances by theta (it never steps past the slot end: [`Solver::advance`]
//! lands on it), and the probe — m averaged over each contact's cells — is written for
//! that slot. A NaN in m, an |m| drift, or a probe that is not finite or longer than 1
//! stops the run with an error; no failed state is ever returned as data. After a
//! solver error the device state is *not* rolled back: the magnetisation is the last
//! good state of the solver, somewhere inside the failing slot. Call
//! [`Device::reset`] before using the device again.
//!
//! # Relaxation
//! The initial magnetisation is m = e_z. At construction the device relaxes it with
//! zero current for `relax_time` (default 1 ns) at a uniform damping `relax_alpha`
//! (default 0.5; the per-cell profile is restored afterwards), with the configured
//! integrator. At alpha = 0.5 the damping time 1 / (alpha omega) is ~50 ps, so 1 ns is
//! some 20 damping times: the small edge tilt the demag field causes is settled. (A few
//! ns at the bulk damping would be far slower and gain nothing.) The relaxed state is
//! stored: [`Device::reset`] restores it (the relaxation is deterministic, so this is
//! what relaxing again would give, and reset cannot fail). Only the RK45 controller's
//! step size carries over a reset. [`Device::simulated_time`] counts driven slots only,
//! not the relaxation.
//!
//! # Cost
//! Every slot costs `theta / dt` steps of one (RK4: four; RK45: about six, FSAL) field
//! evaluations of the padded FFT demag. [`LlgDevice::cost_report`] measures the run so
//! far and estimates the cost per input step of the paper's 200 x 200 film.

use super::field::EffectiveField;
use super::mesh::{Mesh, VectorField};
use super::parallel::MAX_THREADS;
use super::params::{AbsorbingEdges, ParamsSpec, Region};
use super::solver::{Integrator, Solver};
use super::torque::{Llg, SpinTorqueSpec};
use crate::device::{ContactStates, Device, validate_segment};
use crate::geometry::ContactRing;
use crate::physics::Material;
use crate::sys::physical_memory;
use crate::{Error, Result};
use std::time::Instant;

/// Saving and restoring the device's state (checkpoints).
mod checkpoint;
/// The film as tables and snapshots see it.
mod film;

/// Cells per side of the paper's film (1000 nm of 5 nm cells).
pub const PAPER_MESH: usize = 200;
/// Cell size of the paper's film, in m.
pub const PAPER_CELL: f64 = 5e-9;

/// Everything that defines an [`LlgDevice`], in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct LlgSpec {
    /// Film and drive (thickness = the one cell layer's thickness; polarization P).
    pub material: Material,
    /// Contacts: positions about the film centre and radius a.
    pub ring: ContactRing,
    /// Slot duration theta in s.
    pub theta: f64,
    /// Cells per side N (the film is N x N x 1).
    pub mesh: usize,
    /// Cell size in x and y, in m.
    pub cell: f64,
    /// Absorbing layer at the film edges (width, alpha_max).
    pub absorbing: AbsorbingEdges,
    /// Time integrator: RK4 with a fixed dt, or adaptive RK45.
    pub integrator: Integrator,
    /// Relaxation stage before the first slot, in s (0: none).
    pub relax_time: f64,
    /// Uniform damping during the relaxation stage.
    pub relax_alpha: f64,
    /// Slots per input step (Nv), for the progress bar and the cost report only.
    pub slots_per_step: usize,
    /// Report progress to the installed observer ([`crate::progress`]).
    pub progress: bool,
    /// The run's planned input steps on this film and the devices that share them, for
    /// one progress task over every call (default: unknown, one task per call of two or
    /// more input steps).
    pub progress_plan: crate::progress::RunPlan,
    /// Threads of the field and torque evaluation (default 1); the results do not
    /// depend on it.
    pub threads: usize,
    /// Largest [`LlgSpec::memory_estimate`] accepted, in bytes (config key
    /// `llg_max_memory`, default [`DEFAULT_LLG_MAX_MEMORY`]); never more than
    /// [`MEMORY_FRACTION`] of the machine's physical memory.
    pub max_memory: u64,
}

/// Default cap on the estimated memory of one llg device: 4 GiB (a 2,500 x 2,500 film).
pub const DEFAULT_LLG_MAX_MEMORY: u64 = 4 << 30;
/// Share of physical memory that no llg device may exceed, whatever `llg_max_memory` says.
pub const MEMORY_FRACTION: f64 = 0.8;

impl LlgSpec {
    /// The paper's film (200 x 200 x 1 cells of 5 nm, 100 nm absorbing edges to alpha
    /// 0.5, RK45, 1 ns relaxation) with the given ring and slot duration.
    pub fn new(ring: ContactRing, theta: f64) -> Self {
        LlgSpec {
            material: Material::default(),
            ring,
            theta,
            mesh: PAPER_MESH,
            cell: PAPER_CELL,
            absorbing: AbsorbingEdges::default(),
            integrator: Integrator::rk45(),
            relax_time: 1e-9,
            relax_alpha: 0.5,
            slots_per_step: 1,
            progress: false,
            progress_plan: crate::progress::RunPlan::default(),
            threads: 1,
            max_memory: DEFAULT_LLG_MAX_MEMORY,
        }
    }

    /// Bytes the device allocates for its film, from the sizes in the code: the demag
    /// kernel's spectra (4 real components of the padded grid, kept), the convolution's
    /// scratch (3 complex spectra and 3 complex row blocks, kept), the kernel's
    /// construction (the Newell tensor table and one complex spectrum and one real padded
    /// grid, freed after), and the per-cell fields (m, trial, H, 7 RK45 stages + 1,
    /// the relaxed copy: 12 vector fields; damping and current: 2 scalars). A few MB of
    /// process and FFT plans come on top. Saturates instead of overflowing.
    pub fn memory_estimate(&self) -> u64 {
        let n = self.mesh as u64;
        let px = super::demag::padded_len(self.mesh).max(2) as u64;
        let py = super::demag::padded_len(self.mesh) as u64;
        let kx = px / 2 + 1;
        let m = |a: u64, b: u64| a.saturating_mul(b);
        let cells = m(n, n);
        let spectrum = m(kx, py);
        let kernel = m(spectrum, 4 * 8);
        let scratch = m(spectrum, 3 * 16).saturating_add(m(m(n, kx), 3 * 16));
        let construction = m(cells, 48)
            .saturating_add(m(spectrum, 16))
            .saturating_add(m(m(px, py), 8));
        let fields = m(cells, 12 * 24 + 2 * 8);
        kernel
            .saturating_add(scratch)
            .saturating_add(construction)
            .saturating_add(fields)
    }

    /// The memory limit in force: `max_memory`, lowered to [`MEMORY_FRACTION`] of the
    /// physical memory where that is smaller.
    pub fn memory_limit(&self) -> u64 {
        match physical_memory() {
            Some(phys) => self.max_memory.min((phys as f64 * MEMORY_FRACTION) as u64),
            None => self.max_memory,
        }
    }

    /// Side of the film, `mesh * cell`, in m.
    pub fn film_side(&self) -> f64 {
        self.mesh as f64 * self.cell
    }

    /// The mesh of the film.
    ///
    /// # Errors
    /// As [`Mesh::new`].
    pub fn build_mesh(&self) -> Result<Mesh> {
        Mesh::new(
            self.mesh,
            self.mesh,
            1,
            self.cell,
            self.cell,
            self.material.thickness,
        )
    }

    /// Checks every field but the contact positions; the error names the field (its
    /// config key), its value and the allowed range.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `theta`, `mesh`, `cell`, `absorbing_width`,
    /// `absorbing_alpha`, `llg_dt`, `llg_relax`, `relax_alpha`, `slots_per_step`,
    /// `threads` or a material field.
    pub fn validate_settings(&self) -> Result<()> {
        self.material.validate()?;
        crate::device::validate_theta(self.theta)?;
        if !(8..=4096).contains(&self.mesh) {
            return Err(Error::invalid(
                "mesh",
                self.mesh,
                "8 <= mesh <= 4096 cells per side",
            ));
        }
        // Refused before anything is allocated: a film too large for memory would abort.
        let need = self.memory_estimate();
        let limit = self.memory_limit();
        if need > limit {
            return Err(Error::invalid(
                "mesh",
                self.mesh,
                &format!(
                    "a film whose estimated memory ({:.2} GB for {n} x {n} cells) is at most \
                     the limit of {:.2} GB (config key llg_max_memory = {} bytes, capped at \
                     {:.0}% of physical memory; docs/LIMITS.md)",
                    need as f64 / 1e9,
                    limit as f64 / 1e9,
                    self.max_memory,
                    MEMORY_FRACTION * 100.0,
                    n = self.mesh
                ),
            ));
        }
        if !(self.cell.is_finite() && self.cell >= 0.1e-9 && self.cell <= 100e-9) {
            return Err(Error::invalid(
                "cell",
                self.cell,
                "0.1e-9 m <= cell <= 100e-9 m",
            ));
        }
        let side = self.film_side();
        let w = self.absorbing.width;
        if !(w.is_finite() && w >= 0.0 && w < 0.5 * side) {
            return Err(Error::invalid(
                "absorbing_width",
                w,
                &format!(
                    "a finite width in m with 0 <= width < half the film side ({:e} m)",
                    0.5 * side
                ),
            ));
        }
        let amax = self.absorbing.alpha_max;
        if !(amax.is_finite() && amax >= self.material.alpha && amax <= 10.0) {
            return Err(Error::invalid(
                "absorbing_alpha",
                amax,
                &format!("alpha ({}) <= absorbing_alpha <= 10", self.material.alpha),
            ));
        }
        match self.integrator {
            Integrator::Rk4 { dt } => {
                if !(dt.is_finite() && dt > 0.0 && dt <= self.theta) {
                    return Err(Error::invalid(
                        "llg_dt",
                        dt,
                        &format!(
                            "a finite step with 0 < llg_dt <= theta ({:e} s)",
                            self.theta
                        ),
                    ));
                }
            }
            Integrator::Rk45(_) => self.integrator.validate()?,
        }
        if !(self.relax_time.is_finite() && (0.0..=1e-6).contains(&self.relax_time)) {
            return Err(Error::invalid(
                "llg_relax",
                self.relax_time,
                "0 s <= llg_relax <= 1e-6 s",
            ));
        }
        if !(self.relax_alpha.is_finite() && self.relax_alpha > 0.0 && self.relax_alpha <= 10.0) {
            return Err(Error::invalid(
                "relax_alpha",
                self.relax_alpha,
                "0 < relax_alpha <= 10",
            ));
        }
        if self.slots_per_step == 0 {
            return Err(Error::invalid("slots_per_step", 0, "at least 1"));
        }
        if !(1..=MAX_THREADS).contains(&self.threads) {
            return Err(Error::invalid(
                "threads",
                self.threads,
                &format!("1 <= threads <= {MAX_THREADS}"),
            ));
        }
        self.build_mesh()?;
        Ok(())
    }

    /// Checks every field as [`LlgSpec::validate_settings`], then that every contact
    /// lies in the undamped interior.
    ///
    /// # Errors
    /// [`LlgSpec::validate_settings`]'s, and [`Error::InvalidParameter`] naming `r0`
    /// (with `absorbing_width` in the message) when a contact's distance from the
    /// nearest film edge does not exceed the absorbing width plus the contact radius.
    pub fn validate(&self) -> Result<()> {
        self.validate_settings()?;
        let side = self.film_side();
        let w = self.absorbing.width;
        let half = 0.5 * side;
        let need = w + self.ring.radius;
        for i in 0..self.ring.n_contacts {
            let (x, y) = self.ring.position(i);
            let edge = (half - x.abs()).min(half - y.abs());
            if edge <= need {
                return Err(Error::invalid(
                    "r0",
                    self.ring.r0,
                    &format!(
                        "contacts in the undamped interior: contact {i} is {edge:e} m from the \
                         film edge (film side {side:e} m), which must exceed absorbing_width \
                         ({w:e} m) + contact_radius ({:e} m) = {need:e} m; lower r0 or \
                         absorbing_width, or enlarge the film (mesh x cell)",
                        self.ring.radius
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The micromagnetic device (module docs).
pub struct LlgDevice {
    spec: LlgSpec,
    solver: Solver,
    contacts: Vec<Region>,
    /// m after the relaxation stage, restored by `reset`.
    relaxed: VectorField,
    /// Current densities of the last slot, to skip rewriting unchanged drives.
    last_row: Vec<f64>,
    slots_done: u64,
    /// Wall time spent in `process`, and the torque evaluations there.
    wall_s: f64,
    evaluations: u64,
    relax_wall_s: f64,
    /// The run's progress task, open from the first call when the plan is known.
    progress: Option<crate::progress::RunTask>,
    /// Input steps reported to the progress task (kept by checkpoints).
    progress_steps: u64,
}

impl std::fmt::Debug for LlgDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LlgDevice")
            .field("spec", &self.spec)
            .field("slots_done", &self.slots_done)
            .finish_non_exhaustive()
    }
}

/// The LLG right-hand side of `spec`'s film on `mesh` (J = 0 everywhere).
fn build_llg(spec: &LlgSpec, mesh: &Mesh) -> Result<Llg> {
    let m = &spec.material;
    let field = EffectiveField::zeeman_exchange_demag(mesh, [0.0, 0.0, m.mu0_h0], m.aex)?;
    let params = ParamsSpec {
        ms: m.ms,
        alpha: m.alpha,
        gamma: m.gamma,
        absorbing_edges: (spec.absorbing.width > 0.0).then_some(spec.absorbing),
    }
    .build(mesh)
    .map_err(rename_edges)?;
    let stt = SpinTorqueSpec {
        polarization: m.polarization,
        lambda: 1.0,
        epsilon_prime: 0.0,
        fixed_layer: [1.0, 0.0, 0.0],
        free_layer_thickness: Some(m.thickness),
    }
    .build(mesh)?;
    let mut llg = Llg::new(field, params, Some(stt))?;
    llg.set_threads(spec.threads)?;
    Ok(llg)
}

/// Names the absorbing-edge errors by their config keys.
fn rename_edges(e: Error) -> Error {
    match e {
        Error::InvalidParameter {
            field,
            value,
            allowed,
        } => Error::InvalidParameter {
            field: match field.as_str() {
                "absorbing_edges.width" => "absorbing_width".into(),
                "absorbing_edges.alpha_max" => "absorbing_alpha".into(),
                _ => field,
            },
            value,
            allowed,
        },
        e => e,
    }
}

/// Largest per-cell change of m over a chunk at which `settle_under` stops.
const SETTLED: f64 = 1e-9;
/// Most chunks `settle_under` runs.
const SETTLE_CHUNKS: usize = 40;

impl LlgDevice {
    /// Builds the film, relaxes it (module docs) and returns the device at t = 0.
    ///
    /// # Errors
    /// [`LlgSpec::validate`]'s, and solver errors of the relaxation stage.
    pub fn new(spec: LlgSpec) -> Result<Self> {
        spec.validate()?;
        let mesh = spec.build_mesh()?;
        let llg = build_llg(&spec, &mesh)?;
        let contacts = (0..spec.ring.n_contacts)
            .map(|i| Region::cylinder(&mesh, spec.ring.position(i), spec.ring.radius))
            .collect::<Result<Vec<_>>>()?;
        let m0 = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
        let mut solver = Solver::new(llg, m0, spec.integrator)?;
        let t0 = Instant::now();
        if spec.relax_time > 0.0 {
            let alpha = solver.llg().params().alpha().to_vec();
            solver
                .llg_mut()
                .params_mut()
                .set_uniform_alpha(spec.relax_alpha)?;
            solver.advance(spec.relax_time)?;
            solver.llg_mut().params_mut().set_alpha(&alpha)?;
        }
        solver.set_time(0.0);
        let relaxed = solver.m().clone();
        let np = spec.ring.n_contacts;
        Ok(LlgDevice {
            spec,
            solver,
            contacts,
            relaxed,
            last_row: vec![0.0; np],
            slots_done: 0,
            wall_s: 0.0,
            evaluations: 0,
            relax_wall_s: t0.elapsed().as_secs_f64(),
            progress: None,
            progress_steps: 0,
        })
    }

    /// Moves the film to its steady state under the constant contact currents `row`
    /// (A/m^2, one per contact) and makes that the state at t = 0 and after `reset`; the
    /// currents stay on. Like the relaxation at construction it runs at the uniform damping
    /// `relax_alpha`, in chunks of `relax_time` until no cell moves by more than 1e-9 (or 10
    /// x the RK45 tolerance) over a chunk: the spin torque is in mumax3's Gilbert-consistent
    /// form, so the fixed points of the dynamics do not depend on alpha.
    ///
    /// # Errors
    /// A row of the wrong length or with a non-finite entry; solver errors.
    pub fn settle_under(&mut self, row: &[f64]) -> Result<()> {
        let np = self.spec.ring.n_contacts;
        if row.len() != np {
            return Err(Error::invalid(
                "currents",
                row.len(),
                &format!("one current per contact ({np})"),
            ));
        }
        validate_segment(row, np)?;
        self.set_currents(row)?;
        let alpha = self.solver.llg().params().alpha().to_vec();
        self.solver
            .llg_mut()
            .params_mut()
            .set_uniform_alpha(self.spec.relax_alpha)?;
        let settled = self.settle_chunks();
        self.solver.llg_mut().params_mut().set_alpha(&alpha)?;
        settled?;
        self.solver.set_time(0.0);
        self.relaxed = self.solver.m().clone();
        self.slots_done = 0;
        Ok(())
    }

    /// Advances in chunks of `relax_time` (at least 1 ps) until no cell's m moves by more
    /// than [`SETTLED`] (or 10 x the RK45 tolerance) over a chunk; at most
    /// [`SETTLE_CHUNKS`] chunks.
    fn settle_chunks(&mut self) -> Result<()> {
        let chunk = self.spec.relax_time.max(1e-12);
        // RK45 holds the local error near max_err, so m jitters at about that level even at
        // a fixed point.
        let settled = match self.spec.integrator {
            Integrator::Rk45(s) => SETTLED.max(10.0 * s.max_err),
            Integrator::Rk4 { .. } => SETTLED,
        };
        for _ in 0..SETTLE_CHUNKS {
            let before = self.solver.m().clone();
            self.solver.advance(chunk)?;
            let m = self.solver.m();
            let moved = (0..m.x.len())
                .map(|i| {
                    (m.x[i] - before.x[i])
                        .hypot(m.y[i] - before.y[i])
                        .hypot(m.z[i] - before.z[i])
                })
                .fold(0.0, f64::max);
            if moved < settled {
                return Ok(());
            }
        }
        Err(Error::numerical(
            "settle_under",
            format!(
                "no steady state within {SETTLE_CHUNKS} x {chunk:e} s at relax_alpha {}: the \
                 film keeps moving under this current (an auto-oscillation?)",
                self.spec.relax_alpha
            ),
        ))
    }

    /// m averaged over each contact now, in contact order.
    pub fn contact_means(&self) -> Vec<[f64; 3]> {
        let m = self.solver.m();
        self.contacts.iter().map(|c| c.average(m)).collect()
    }

    /// The spec the device was built from.
    pub fn spec(&self) -> &LlgSpec {
        &self.spec
    }

    /// The current magnetisation of every cell.
    pub fn magnetisation(&self) -> &VectorField {
        self.solver.m()
    }

    /// The contact regions (probes), in contact order.
    pub fn contacts(&self) -> &[Region] {
        &self.contacts
    }

    /// The solver (step counts, dt).
    pub fn solver(&self) -> &Solver {
        &self.solver
    }

    /// Wall time of the relaxation stage at construction, in s.
    pub fn relax_wall_s(&self) -> f64 {
        self.relax_wall_s
    }

    /// Measured cost of the driven slots so far and the estimated cost per input step
    /// of the paper's 200 x 200 x 1 film of 5 nm cells, as one human-readable line;
    /// `None` before the first slot.
    ///
    /// The estimate times torque evaluations of a freshly built 200 x 200 film with the
    /// same material (median of 5, after one warm-up) and multiplies by the
    /// evaluations per input step: exact for RK4 (4 per dt, the same dt); for RK45 the
    /// run's own evaluations per step (assumes the adaptive step at 5 nm cells is the
    /// same as in this film; the stiffer exchange of smaller cells can force shorter
    /// steps, so read it as a lower bound). The naive scaling of this run's wall time
    /// per step by the cell-count ratio is printed next to it.
    pub fn cost_report(&self) -> Option<String> {
        if self.slots_done == 0 {
            return None;
        }
        let nv = self.spec.slots_per_step as f64;
        let steps = self.slots_done as f64 / nv;
        let wall_per_step = self.wall_s / steps;
        let evals_per_step = self.evaluations as f64 / steps;
        let n_cells = (self.spec.mesh * self.spec.mesh) as f64;
        let full_cells = (PAPER_MESH * PAPER_MESH) as f64;
        let is_full = self.spec.mesh == PAPER_MESH && self.spec.cell == PAPER_CELL;
        let here = format!(
            "llg cost: {:.3} s wall per input step measured on this {}x{} film of {:e} m cells \
             ({:.0} field evaluations per step, {} integrator)",
            wall_per_step,
            self.spec.mesh,
            self.spec.mesh,
            self.spec.cell,
            evals_per_step,
            self.solver.method()
        );
        if is_full {
            return Some(format!("{here}; this is the paper's full-size film"));
        }
        let full_evals = match self.spec.integrator {
            Integrator::Rk4 { dt } => 4.0 * (self.spec.theta / dt).ceil() * nv,
            Integrator::Rk45(_) => evals_per_step,
        };
        let naive = wall_per_step * full_cells / n_cells;
        let measured = match full_size_eval_time(&self.spec) {
            Ok(t) => format!(
                "estimated full-size (200x200 x 5 nm) cost per input step: {:.1} s = {:.2} ms per \
                 field evaluation (measured now on a 200x200 film) x {:.0} evaluations per step ({})",
                t * full_evals,
                t * 1e3,
                full_evals,
                match self.spec.integrator {
                    Integrator::Rk4 { .. } => "exact for RK4 at this dt",
                    Integrator::Rk45(_) =>
                        "RK45: this run's count, a lower bound if 5 nm cells force shorter steps",
                }
            ),
            Err(e) => format!("full-size evaluation could not be timed: {e}"),
        };
        Some(format!(
            "{here}; {measured}; naive cell-count scaling of this run: {naive:.1} s per step"
        ))
    }

    fn set_currents(&mut self, row: &[f64]) -> Result<()> {
        if row == self.last_row.as_slice() {
            return Ok(());
        }
        let j = self
            .solver
            .llg_mut()
            .current_density_mut()
            .ok_or_else(|| Error::numerical("llg device", "no spin-torque term"))?;
        j.fill(0.0);
        for (region, &v) in self.contacts.iter().zip(row) {
            region.fill(j, v);
        }
        self.last_row.copy_from_slice(row);
        Ok(())
    }

    /// The progress task of a call of `n_slots` slots, when asked for: the run's task
    /// (opened at the first call, put back by `process`) when the plan is known, else a
    /// task of this call's `n_slots / slots_per_step` input steps when they are two or more.
    fn progress_task(&mut self, n_slots: usize) -> crate::progress::RunTask {
        use crate::progress::{RunPlan, RunTask, TaskSpec};
        if let Some(task) = self.progress.take() {
            return task;
        }
        let plan = self.spec.progress_plan;
        let steps = (n_slots / self.spec.slots_per_step) as u64;
        if !self.spec.progress || (!plan.is_known() && steps < 2) {
            return RunTask::hidden();
        }
        let mut spec = TaskSpec::new("llg", "input steps", steps);
        spec.quiet_when_piped = true;
        spec.lines_without_terminal = true;
        if plan.is_known() {
            RunTask::start(spec, plan, self.progress_steps)
        } else {
            RunTask::start(spec, RunPlan::single(steps), 0)
        }
    }
}

/// Median wall time of one torque evaluation of the paper's 200 x 200 x 1 film of
/// 5 nm cells with `spec`'s material, and current in a contact-sized patch.
fn full_size_eval_time(spec: &LlgSpec) -> Result<f64> {
    let full = LlgSpec {
        mesh: PAPER_MESH,
        cell: PAPER_CELL,
        ..spec.clone()
    };
    let mesh = full.build_mesh()?;
    let mut llg = build_llg(&full, &mesh)?;
    let region = Region::cylinder(&mesh, (0.0, 0.0), spec.ring.radius.max(PAPER_CELL))?;
    if let Some(j) = llg.current_density_mut() {
        region.fill(j, 1e11);
    }
    let m = VectorField::from_fn(mesh.len(), |i| {
        let phi = i as f64 * 1e-3;
        let s = 0.05;
        [s * phi.cos(), s * phi.sin(), (1.0 - s * s).sqrt()]
    });
    let mut dmdt = VectorField::for_mesh(&mesh);
    llg.torque(&m, &mut dmdt);
    let mut times: Vec<f64> = (0..5)
        .map(|_| {
            let t = Instant::now();
            llg.torque(&m, &mut dmdt);
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    Ok(times[2])
}

impl Device for LlgDevice {
    fn n_contacts(&self) -> usize {
        self.spec.ring.n_contacts
    }

    fn slot_duration(&self) -> f64 {
        self.spec.theta
    }

    fn backend(&self) -> &'static str {
        "llg"
    }

    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> Result<()> {
        let np = self.spec.ring.n_contacts;
        let n_slots = validate_segment(currents, np)?;
        out.n_contacts = np;
        out.resize(n_slots);
        let mut bar = self.progress_task(n_slots);
        let t0 = Instant::now();
        let e0 = self.solver.counts().evaluations;
        let result = (|| {
            for s in 0..n_slots {
                self.set_currents(&currents[s * np..(s + 1) * np])?;
                self.solver.advance(self.spec.theta)?;
                let m = self.solver.m();
                for (c, region) in self.contacts.iter().enumerate() {
                    let [x, y, z] = region.average(m);
                    let norm2 = x * x + y * y + z * z;
                    if !norm2.is_finite() {
                        return Err(Error::NonFinite {
                            what: "contact magnetisation".into(),
                            index: format!("slot {s}, contact {c}"),
                            value: norm2,
                        });
                    }
                    if norm2 > 1.0 + 1e-9 {
                        return Err(Error::numerical(
                            "llg device",
                            format!(
                                "|<m>| = {} > 1 at contact {c} in slot {s}: the magnetisation is not unit length",
                                norm2.sqrt()
                            ),
                        ));
                    }
                    let k = s * np + c;
                    out.mx[k] = x;
                    out.my[k] = y;
                    out.mz[k] = z;
                }
                self.slots_done += 1;
                // Counted on the device's own slots: callers may send one slot a call.
                if self
                    .slots_done
                    .is_multiple_of(self.spec.slots_per_step as u64)
                {
                    bar.inc(1);
                    self.progress_steps += 1;
                }
            }
            Ok(())
        })();
        if self.spec.progress_plan.is_known() {
            self.progress = Some(bar);
        }
        self.wall_s += t0.elapsed().as_secs_f64();
        self.evaluations += self.solver.counts().evaluations - e0;
        result
    }

    fn reset(&mut self) {
        // The stored relaxed state is unit-length and of the right size: set_m cannot fail.
        let _ = self.solver.set_m(&self.relaxed);
        if let Some(j) = self.solver.llg_mut().current_density_mut() {
            j.fill(0.0);
        }
        self.last_row.fill(0.0);
        self.solver.set_time(0.0);
        self.slots_done = 0;
    }

    fn simulated_time(&self) -> f64 {
        self.slots_done as f64 * self.spec.theta
    }

    fn cost_report(&self) -> Option<String> {
        LlgDevice::cost_report(self)
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        Some(self.encode_state())
    }

    fn restore_state(&mut self, state: &[u8]) -> Result<()> {
        self.decode_state(state)
    }

    fn film(&self) -> Option<crate::device::FilmView<'_>> {
        Some(self.film_view())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::reference_current_density;

    /// A 32 x 32 film of 10 nm cells with 2 contacts 80 nm from the centre.
    fn tiny(theta: f64) -> LlgDevice {
        let ring = ContactRing::new(2, 80e-9, 20e-9).unwrap();
        let mut spec = LlgSpec::new(ring, theta);
        spec.mesh = 32;
        spec.cell = 10e-9;
        spec.absorbing.width = 40e-9;
        spec.relax_time = 0.2e-9;
        LlgDevice::new(spec).unwrap()
    }

    /// The state `settle_under` leaves is a fixed point of the physical dynamics: driven on
    /// at the same currents and the film's own alpha, m barely moves, while the bias itself
    /// tilted the contact far more.
    #[test]
    fn settle_under_finds_the_steady_state_of_a_constant_current() {
        let ring = ContactRing::new(2, 80e-9, 20e-9).unwrap();
        let mut spec = LlgSpec::new(ring, 10e-12);
        spec.mesh = 32;
        spec.cell = 10e-9;
        spec.absorbing.width = 40e-9;
        spec.relax_time = 0.2e-9;
        spec.integrator = Integrator::Rk45(crate::micromag::solver::AdaptiveSettings {
            max_err: 1e-8,
            ..Default::default()
        });
        let mut dev = LlgDevice::new(spec).unwrap();
        let jc = reference_current_density(20e-9);
        let rest = dev.contact_means()[0];
        let row = [0.25 * jc, 0.0];
        dev.settle_under(&row).unwrap();
        assert_eq!(dev.simulated_time(), 0.0);
        let op = dev.contact_means()[0];
        let tilt = (op[0] - rest[0]).hypot(op[1] - rest[1]);
        let currents: Vec<f64> = row.iter().copied().cycle().take(2 * 200).collect();
        let mut out = ContactStates::new(2);
        dev.process(&currents, &mut out).unwrap();
        let drift = (0..out.n_slots())
            .map(|s| (out.mx[2 * s] - op[0]).hypot(out.my[2 * s] - op[1]))
            .fold(0.0, f64::max);
        assert!(tilt > 1e-3, "tilt {tilt}");
        assert!(drift < 1e-3 * tilt, "drift {drift} vs tilt {tilt}");
        // reset returns to the settled state.
        dev.reset();
        let again = dev.contact_means()[0];
        assert_eq!(again, op);
        let e = dev.settle_under(&[1.0]).unwrap_err().to_string();
        assert!(e.contains("currents"), "{e}");
    }

    #[test]
    fn spin_torque_tilts_the_driven_contact_towards_p() {
        let mut dev = tiny(10e-12);
        assert_eq!(dev.simulated_time(), 0.0);
        let jc = reference_current_density(20e-9);
        // Contact 0 driven at jc for 2 slots of 10 ps (less than a quarter of the
        // ~150 ps precession period), contact 1 at rest.
        let currents = [jc, 0.0, jc, 0.0];
        let mut out = ContactStates::new(2);
        dev.process(&currents, &mut out).unwrap();
        assert_eq!(out.n_slots(), 2);
        // J > 0 with p = e_x: dm/dt ~ gamma beta / 2 (1, alpha, 0) at m = e_z, then the
        // precession about +z turns the tilt counter-clockwise: m_x > 0 and m_y > 0.
        let beta = crate::physics::HBAR * jc / (crate::physics::QE * 1e6 * 4e-9);
        let tau = crate::physics::GAMMA_LL * beta / 2.0;
        for s in 0..2 {
            let (mx, my) = (out.mx[2 * s], out.my[2 * s]);
            let t = (s + 1) as f64 * 10e-12;
            assert!(
                mx > 0.1 * tau * t && mx < 1.5 * tau * t,
                "slot {s}: mx {mx} vs {}",
                tau * t
            );
            assert!(my > 0.0, "slot {s}: my {my}");
            // The undriven contact, 160 nm away, has not been reached yet.
            assert!(
                out.mx[2 * s + 1].abs() < 0.05 * mx,
                "far mx {}",
                out.mx[2 * s + 1]
            );
        }
        for k in 0..4 {
            let n = (out.mx[k].powi(2) + out.my[k].powi(2) + out.mz[k].powi(2)).sqrt();
            assert!(n <= 1.0 + 1e-12 && n > 0.99, "probe norm {n}");
        }
        assert!(dev.magnetisation().max_norm_deviation() < 1e-12);
        assert!((dev.simulated_time() - 20e-12).abs() < 1e-24);
        // Negative current pushes m away from p.
        dev.reset();
        assert_eq!(dev.simulated_time(), 0.0);
        dev.process(&[-jc, 0.0], &mut out).unwrap();
        assert!(out.mx[0] < 0.0, "mx {}", out.mx[0]);
        assert!(dev.cost_report().is_some());
    }

    #[test]
    fn two_threads_give_the_same_probes() {
        let jc = reference_current_density(20e-9);
        let currents = [jc, 0.0, 0.5 * jc, jc];
        let mut one = ContactStates::new(2);
        tiny(10e-12).process(&currents, &mut one).unwrap();
        let mut spec = tiny(10e-12).spec().clone();
        spec.threads = 2;
        let mut dev = LlgDevice::new(spec).unwrap();
        assert_eq!(dev.solver().llg().threads().count(), 2);
        let mut two = ContactStates::new(2);
        dev.process(&currents, &mut two).unwrap();
        assert_eq!((one.mx, one.my, one.mz), (two.mx, two.my, two.mz));
    }

    #[test]
    fn bad_segments_are_rejected() {
        let mut dev = tiny(10e-12);
        let mut out = ContactStates::new(2);
        assert!(matches!(
            dev.process(&[1.0, 2.0, 3.0], &mut out),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            dev.process(&[1.0, f64::NAN], &mut out),
            Err(Error::NonFinite { .. })
        ));
        assert_eq!(dev.simulated_time(), 0.0);
        dev.process(&[], &mut out).unwrap();
        assert_eq!(out.n_slots(), 0);
    }

    #[test]
    fn spec_errors_name_their_field() {
        let ring = ContactRing::new(8, 250e-9, 20e-9).unwrap();
        let base = || {
            let mut s = LlgSpec::new(ring.clone(), 0.2e-9);
            s.mesh = 64;
            s.cell = 10e-9;
            s.absorbing.width = 64e-9;
            s.progress = false;
            s
        };
        // 640 nm film, r0 250 nm: 70 nm from the edge < 64 + 20 nm.
        let e = base().validate().unwrap_err().to_string();
        assert!(e.contains("r0") && e.contains("absorbing_width"), "{e}");
        let mut s = base();
        s.ring = ContactRing::new(8, 160e-9, 20e-9).unwrap();
        s.validate().unwrap();
        type Case = (&'static str, Box<dyn Fn(&mut LlgSpec)>);
        let cases: Vec<Case> = vec![
            ("mesh", Box::new(|s| s.mesh = 2)),
            ("cell", Box::new(|s| s.cell = -1.0)),
            ("absorbing_width", Box::new(|s| s.absorbing.width = 400e-9)),
            (
                "absorbing_alpha",
                Box::new(|s| s.absorbing.alpha_max = 1e-5),
            ),
            (
                "llg_dt",
                Box::new(|s| s.integrator = Integrator::Rk4 { dt: 0.0 }),
            ),
            ("llg_relax", Box::new(|s| s.relax_time = -1.0)),
            ("theta", Box::new(|s| s.theta = 0.0)),
            ("threads", Box::new(|s| s.threads = 0)),
        ];
        for (field, f) in cases {
            let mut sp = s.clone();
            f(&mut sp);
            let e = sp.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{field}: {e}");
        }
    }
}
