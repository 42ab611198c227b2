//! The time integrator: one small [`Stepper`] interface, two steppers ([`Rk4`],
//! [`Rk45`]) and the [`Solver`], which owns m, the LLG right-hand side ([`Llg`]),
//! the scratch buffers, the time and the step counts, and runs mumax3's step
//! controller (`engine/run.go`).
//!
//! # Step control (adaptive methods)
//! A trial step of size h gives an error estimate err (max |dm| difference between
//! the embedded solutions). It is accepted when `err < max_err` (default 1e-5) or
//! `h <= min_dt`; the next step size is `h * clamp(headroom (max_err / err)^(1/5),
//! 1/2, 2)` after an accepted step and with the exponent 1/6 after a rejected one
//! (headroom 0.8), then clamped to `[min_dt, max_dt]`. A trial step that produces a
//! non-finite m or an |m| drift above the limit is rejected like a step with a large
//! error (dt halves); at `min_dt` it is an error.
//!
//! # Landing on boundaries
//! [`Solver::advance`] never steps past the end of the interval: the last step is
//! shortened to land exactly on it (the theta-slot boundary of the reservoir, where
//! the piecewise-constant current changes). A shortened accepted step does not
//! shrink the controller's dt.
//!
//! # Normalisation and checks
//! After every accepted step |m| is renormalised to 1. Before that the solver checks
//! the step: a NaN or infinite component, or a drift `max_i ||m_i| - 1| >
//! `[`MAX_NORM_DRIFT`] (1e-3), returns [`Error::NonFinite`] or [`Error::Numerical`]
//! (fixed-step methods) — the run stops, it does not continue with garbage.
//!
//! The step loop allocates nothing: all stages live in the stepper, the trial
//! solution in the solver, the field scratch in [`Llg`]. The vector updates
//! ([`lincomb_on`](super::stepper::lincomb_on), the error norm, the drift check and the renormalisation) run on the
//! right-hand side's threads ([`Llg::set_threads`]) with per-cell arithmetic identical to
//! one thread.

use super::mesh::VectorField;
use super::parallel::{Threads, max_over, split3};
use super::rk4::Rk4;
use super::rk45::Rk45;
use super::stepper::Stepper;
use super::torque::Llg;
use crate::{Error, Result};

/// The largest |m| drift, `max_i ||m_i| - 1|` before renormalisation, that a step may
/// produce.
pub const MAX_NORM_DRIFT: f64 = 1e-3;

/// `max_i ||m_i| - 1|` over `threads` (NaN when a component is NaN), as
/// [`VectorField::max_norm_deviation`].
fn max_norm_deviation_on(threads: &Threads, m: &VectorField) -> f64 {
    max_over(threads, m.len(), |cells| {
        let mut worst = 0.0_f64;
        for i in cells {
            let n = (m.x[i] * m.x[i] + m.y[i] * m.y[i] + m.z[i] * m.z[i]).sqrt();
            let d = (n - 1.0).abs();
            if d.is_nan() {
                return f64::NAN;
            }
            worst = worst.max(d);
        }
        worst
    })
}

/// Scales every vector to unit length over `threads`, as [`VectorField::normalise`];
/// on a non-finite or zero vector it leaves the field to that function's error.
fn normalise_on(threads: &Threads, m: &mut VectorField) -> Result<()> {
    let n = m.len();
    let mut ok = [true; super::parallel::MAX_THREADS];
    let t = threads.count();
    let parts = split3(m.components_mut(), 1, n, t).zip(ok.iter_mut());
    threads.for_each(parts, |((_, [x, y, z]), ok)| {
        for i in 0..x.len() {
            let n2 = x[i] * x[i] + y[i] * y[i] + z[i] * z[i];
            if !(n2.is_finite() && n2 > 0.0) {
                *ok = false;
                return;
            }
            let s = 1.0 / n2.sqrt();
            x[i] *= s;
            y[i] *= s;
            z[i] *= s;
        }
    });
    if ok[..t].iter().all(|&o| o) {
        Ok(())
    } else {
        m.normalise()
    }
}

/// Settings of the adaptive step controller (mumax3's MaxErr, Headroom, MinDt, MaxDt).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveSettings {
    /// Largest accepted error per step, max |dm| (default 1e-5, mumax3's MaxErr).
    pub max_err: f64,
    /// Safety factor on the step-size correction (default 0.8).
    pub headroom: f64,
    /// First trial step in s (default 1e-14; the controller grows it by up to 2x per step).
    pub initial_dt: f64,
    /// Smallest step in s (default 1e-18): a step this small is accepted whatever its error.
    pub min_dt: f64,
    /// Largest step in s, `None` for no limit (the default, as mumax3).
    pub max_dt: Option<f64>,
}

impl Default for AdaptiveSettings {
    fn default() -> Self {
        AdaptiveSettings {
            max_err: 1e-5,
            headroom: 0.8,
            initial_dt: 1e-14,
            min_dt: 1e-18,
            max_dt: None,
        }
    }
}

/// Which integrator the solver runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Integrator {
    /// Fixed-step RK4 with step `dt` in s (stable below ~1 ps at 5 nm cells).
    Rk4 {
        /// The step in s.
        dt: f64,
    },
    /// Adaptive Dormand-Prince RK45 (mumax3's default).
    Rk45(AdaptiveSettings),
}

impl Integrator {
    /// Dormand-Prince with the default settings.
    pub fn rk45() -> Self {
        Integrator::Rk45(AdaptiveSettings::default())
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `dt`, `max_err`, `headroom`, `initial_dt`,
    /// `min_dt` or `max_dt` when not finite and positive (headroom: in (0, 1]; max_dt
    /// >= min_dt).
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(name, v, "a finite value > 0"))
            }
        };
        match *self {
            Integrator::Rk4 { dt } => pos("dt", dt),
            Integrator::Rk45(s) => {
                pos("max_err", s.max_err)?;
                pos("initial_dt", s.initial_dt)?;
                pos("min_dt", s.min_dt)?;
                if !(s.headroom.is_finite() && s.headroom > 0.0 && s.headroom <= 1.0) {
                    return Err(Error::invalid("headroom", s.headroom, "0 < headroom <= 1"));
                }
                if let Some(max) = s.max_dt
                    && !(max.is_finite() && max >= s.min_dt)
                {
                    return Err(Error::invalid(
                        "max_dt",
                        max,
                        &format!("a finite value >= min_dt ({:e} s)", s.min_dt),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// Counters of a solver's work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepCounts {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected trial steps (adaptive methods).
    pub rejected: u64,
    /// Torque (effective-field) evaluations.
    pub evaluations: u64,
}

/// What a solver carries from one step to the next, beyond its settings: with it a
/// solver built from the same right-hand side and integrator continues bit for bit
/// ([`Solver::state`], [`Solver::restore`]). The trial buffer and the stages other than
/// the cached one are scratch, written before they are read in every step.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverState {
    /// The magnetisation, exactly as held (unit vectors).
    pub m: VectorField,
    /// Simulated time in s.
    pub time: f64,
    /// The controller's step in s.
    pub dt: f64,
    /// Error estimate of the last accepted step.
    pub last_err: f64,
    /// Accepted steps so far.
    pub accepted: u64,
    /// Rejected trial steps so far.
    pub rejected: u64,
    /// Torque evaluations so far.
    pub evaluations: u64,
    /// The stepper's cached first stage ([`Stepper::cached_stage`]), when valid.
    pub cached_stage: Option<VectorField>,
}

/// The LLG time integrator: owns m, the right-hand side, the stepper and its scratch.
pub struct Solver {
    llg: Llg,
    m: VectorField,
    trial: VectorField,
    stepper: Box<dyn Stepper>,
    integrator: Integrator,
    /// The controller's current step (the fixed dt for RK4).
    dt: f64,
    time: f64,
    accepted: u64,
    rejected: u64,
    last_err: f64,
    /// Added to the right-hand side's evaluation count, so that a restored solver
    /// reports the saved one's count.
    evaluations_offset: u64,
}

impl std::fmt::Debug for Solver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Solver")
            .field("llg", &self.llg)
            .field("integrator", &self.integrator)
            .field("time", &self.time)
            .field("dt", &self.dt)
            .finish_non_exhaustive()
    }
}

impl Solver {
    /// A solver of `llg` from the magnetisation `m0` (normalised here) at t = 0.
    ///
    /// # Errors
    /// [`Error::Shape`] when `m0` does not have one vector per cell, the
    /// normalisation's errors for NaN or zero vectors, and [`Integrator::validate`]'s.
    pub fn new(llg: Llg, m0: VectorField, integrator: Integrator) -> Result<Self> {
        integrator.validate()?;
        let n = llg.mesh().len();
        if m0.len() != n {
            return Err(Error::shape("m0", n, m0.len()));
        }
        let mut m = m0;
        m.normalise()?;
        let (stepper, dt): (Box<dyn Stepper>, f64) = match integrator {
            Integrator::Rk4 { dt } => (Box::new(Rk4::new(n)), dt),
            Integrator::Rk45(s) => (Box::new(Rk45::new(n)), clamp_dt(s.initial_dt, &s)),
        };
        Ok(Solver {
            llg,
            m,
            trial: VectorField::zeros(n),
            stepper,
            integrator,
            dt,
            time: 0.0,
            accepted: 0,
            rejected: 0,
            last_err: 0.0,
            evaluations_offset: 0,
        })
    }

    /// The magnetisation (unit vectors).
    pub fn m(&self) -> &VectorField {
        &self.m
    }

    /// Replaces the magnetisation (normalised here).
    ///
    /// # Errors
    /// As [`Solver::new`] for `m0`.
    pub fn set_m(&mut self, m: &VectorField) -> Result<()> {
        if m.len() != self.m.len() {
            return Err(Error::shape("m", self.m.len(), m.len()));
        }
        self.trial.copy_from(m);
        self.trial.normalise()?;
        std::mem::swap(&mut self.m, &mut self.trial);
        self.stepper.reset();
        Ok(())
    }

    /// The right-hand side.
    pub fn llg(&self) -> &Llg {
        &self.llg
    }

    /// The right-hand side, mutable: to set the current density, the damping or the
    /// field. Cached stages are discarded.
    pub fn llg_mut(&mut self) -> &mut Llg {
        self.stepper.reset();
        &mut self.llg
    }

    /// The integrator settings.
    pub fn integrator(&self) -> &Integrator {
        &self.integrator
    }

    /// The stepper's name.
    pub fn method(&self) -> &'static str {
        self.stepper.name()
    }

    /// Simulated time in s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Sets the simulated time (e.g. to 0 after a relaxation stage).
    pub fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    /// The controller's current step in s (the fixed dt for RK4).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Error estimate of the last accepted step (0 for fixed-step methods).
    pub fn last_error(&self) -> f64 {
        self.last_err
    }

    /// Steps and evaluations so far.
    pub fn counts(&self) -> StepCounts {
        StepCounts {
            accepted: self.accepted,
            rejected: self.rejected,
            evaluations: self.llg.evaluations().wrapping_add(self.evaluations_offset),
        }
    }

    /// The state a checkpoint keeps ([`SolverState`]).
    pub fn state(&self) -> SolverState {
        SolverState {
            m: self.m.clone(),
            time: self.time,
            dt: self.dt,
            last_err: self.last_err,
            accepted: self.accepted,
            rejected: self.rejected,
            evaluations: self.counts().evaluations,
            cached_stage: self.stepper.cached_stage().cloned(),
        }
    }

    /// Takes back a [`Solver::state`] of a solver with the same right-hand side and
    /// integrator; m is taken as it is (not renormalised), so the steps that follow are
    /// the saved solver's. Set the right-hand side (the current density) first:
    /// [`Solver::llg_mut`] discards the cached stage.
    ///
    /// # Errors
    /// [`Error::Shape`] when a field does not have one vector per cell;
    /// [`Error::NonFinite`] for a non-finite m, time or step; [`Error::InvalidParameter`]
    /// for a step that is not positive. The solver is unchanged then.
    pub fn restore(&mut self, state: &SolverState) -> Result<()> {
        let n = self.m.len();
        let fields = std::iter::once(("m", &state.m))
            .chain(state.cached_stage.as_ref().map(|k| ("cached stage", k)));
        for (what, f) in fields {
            for len in [f.x.len(), f.y.len(), f.z.len()] {
                if len != n {
                    return Err(Error::shape(what, n, len));
                }
            }
        }
        if let Some(i) = (0..n).find(|&i| state.m.get(i).iter().any(|v| !v.is_finite())) {
            return Err(Error::NonFinite {
                what: "magnetisation".into(),
                index: format!("cell {i}"),
                value: state
                    .m
                    .get(i)
                    .into_iter()
                    .find(|v| !v.is_finite())
                    .unwrap_or(f64::NAN),
            });
        }
        for (what, v) in [
            ("time", state.time),
            ("dt", state.dt),
            ("last error", state.last_err),
        ] {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what: format!("solver {what}"),
                    index: "state".into(),
                    value: v,
                });
            }
        }
        if state.dt <= 0.0 {
            return Err(Error::invalid("dt", state.dt, "a step > 0 s"));
        }
        self.m.copy_from(&state.m);
        self.time = state.time;
        self.dt = state.dt;
        self.last_err = state.last_err;
        self.accepted = state.accepted;
        self.rejected = state.rejected;
        self.evaluations_offset = state.evaluations.wrapping_sub(self.llg.evaluations());
        self.stepper
            .restore_cached_stage(state.cached_stage.as_ref());
        Ok(())
    }

    /// Largest |dm/dt| over the cells at the current m, in rad/s (one torque
    /// evaluation; uses the trial buffer, no allocation).
    pub fn max_torque(&mut self) -> f64 {
        self.llg.torque(&self.m, &mut self.trial);
        self.trial.max_norm()
    }

    /// Advances by `duration` seconds, landing exactly on `time + duration`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a negative or non-finite duration, and the step
    /// errors of the module docs (non-finite m, |m| drift, dt at min_dt and still
    /// failing). After an error m is the last good state and the time is its time.
    pub fn advance(&mut self, duration: f64) -> Result<()> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(Error::invalid(
                "duration",
                duration,
                "a finite value >= 0 s",
            ));
        }
        let end = self.time + duration;
        while self.time < end {
            let remaining = end - self.time;
            let last = self.dt >= remaining;
            let h = if last { remaining } else { self.dt };
            if self.step_with(h, last)? && last {
                self.time = end;
            }
        }
        Ok(())
    }

    /// One trial step of size `h`; returns whether it was accepted. `shortened`: h is
    /// below the controller's dt to land on a boundary.
    fn step_with(&mut self, h: f64, shortened: bool) -> Result<bool> {
        let err = self
            .stepper
            .try_step(&mut self.llg, &self.m, h, &mut self.trial);
        let drift = max_norm_deviation_on(self.llg.threads(), &self.trial);
        let bad = drift.is_nan() || drift > MAX_NORM_DRIFT;
        match (self.integrator, err) {
            (Integrator::Rk45(s), Some(err)) => {
                let order = self.stepper.error_order().unwrap_or(5) as f64;
                let at_min = h <= s.min_dt;
                if bad || !err.is_finite() {
                    if at_min {
                        return Err(self.step_error(drift, h));
                    }
                    self.rejected += 1;
                    self.dt = clamp_dt(0.5 * h, &s);
                    return Ok(false);
                }
                let corr = if err == 0.0 {
                    2.0
                } else {
                    (s.headroom
                        * (s.max_err / err)
                            .powf(1.0 / if err < s.max_err { order } else { order + 1.0 }))
                    .clamp(0.5, 2.0)
                };
                if err < s.max_err || at_min {
                    self.commit(h)?;
                    self.last_err = err;
                    let next = clamp_dt(h * corr, &s);
                    self.dt = if shortened { next.max(self.dt) } else { next };
                    Ok(true)
                } else {
                    self.rejected += 1;
                    self.dt = clamp_dt(h * corr, &s);
                    Ok(false)
                }
            }
            _ => {
                if bad {
                    return Err(self.step_error(drift, h));
                }
                self.commit(h)?;
                Ok(true)
            }
        }
    }

    fn commit(&mut self, h: f64) -> Result<()> {
        normalise_on(self.llg.threads(), &mut self.trial)?;
        std::mem::swap(&mut self.m, &mut self.trial);
        self.stepper.accept();
        self.time += h;
        self.accepted += 1;
        Ok(())
    }

    fn step_error(&mut self, drift: f64, h: f64) -> Error {
        if drift.is_nan() {
            // Find the offending cell for the message.
            let i = (0..self.trial.len())
                .find(|&i| self.trial.get(i).iter().any(|v| !v.is_finite()))
                .unwrap_or(0);
            let value = self
                .trial
                .get(i)
                .into_iter()
                .find(|v| !v.is_finite())
                .unwrap_or(f64::NAN);
            Error::NonFinite {
                what: format!(
                    "magnetisation after a step of {h:e} s at t = {:e} s",
                    self.time
                ),
                index: format!("cell {i}"),
                value,
            }
        } else {
            Error::numerical(
                "llg step",
                format!(
                    "|m| drifted by {drift:e} (expected at most {MAX_NORM_DRIFT:e}) in a step of {h:e} s at t = {:e} s: the step is too large or the parameters are not sensible",
                    self.time
                ),
            )
        }
    }

    /// Relaxes towards equilibrium: advances in chunks of `interval` s until the
    /// largest |dm/dt| is below `max_torque` (rad/s) or `max_duration` s have passed.
    /// Returns the final largest |dm/dt|. Use a high damping for speed
    /// ([`super::CellParams::set_uniform_alpha`]); the time advances.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for non-positive arguments, and
    /// [`Solver::advance`]'s.
    pub fn relax(&mut self, max_torque: f64, interval: f64, max_duration: f64) -> Result<f64> {
        for (name, v) in [
            ("max_torque", max_torque),
            ("interval", interval),
            ("max_duration", max_duration),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(name, v, "a finite value > 0"));
            }
        }
        let start = self.time;
        loop {
            let t = self.max_torque();
            if t < max_torque || self.time - start >= max_duration {
                return Ok(t);
            }
            self.advance(interval.min(max_duration - (self.time - start)))?;
        }
    }
}

fn clamp_dt(dt: f64, s: &AdaptiveSettings) -> f64 {
    let dt = dt.max(s.min_dt);
    match s.max_dt {
        Some(max) => dt.min(max),
        None => dt,
    }
}

// Solvers move to worker threads.
const _: fn() = || {
    fn assert_send<T: Send>() {}
    assert_send::<Solver>();
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::micromag::{EffectiveField, Mesh, ParamsSpec, ZeemanSpec};
    use crate::physics::GAMMA_LL;
    use std::f64::consts::PI;

    const B: f64 = 0.1; // T along z

    fn macrospin(alpha: f64, m0: [f64; 3], integrator: Integrator) -> Solver {
        let mesh = Mesh::new(1, 1, 1, 5e-9, 5e-9, 5e-9).unwrap();
        let mut f = EffectiveField::new(&mesh);
        f.push(Box::new(
            ZeemanSpec {
                mu0_h: [0.0, 0.0, B],
            }
            .build(&mesh)
            .unwrap(),
        ));
        let params = ParamsSpec::uniform(8e5, alpha, GAMMA_LL)
            .build(&mesh)
            .unwrap();
        let llg = Llg::new(f, params, None).unwrap();
        Solver::new(llg, VectorField::uniform(1, m0), integrator).unwrap()
    }

    /// The exact macrospin in B e_z from polar angle theta0, phi0 = 0.
    fn exact(alpha: f64, theta0: f64, t: f64) -> [f64; 3] {
        let w = GAMMA_LL * B / (1.0 + alpha * alpha);
        let th = 2.0 * ((0.5 * theta0).tan() * (-alpha * w * t).exp()).atan();
        let ph = w * t;
        [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]
    }

    fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    #[test]
    fn rk4_macrospin_precesses_at_gamma_b_counter_clockwise() {
        let theta0: f64 = 0.3;
        let f = GAMMA_LL * B / (2.0 * PI);
        let period = 1.0 / f;
        let mut s = macrospin(
            0.0,
            [theta0.sin(), 0.0, theta0.cos()],
            Integrator::Rk4 { dt: period / 400.0 },
        );
        // Unwrapped phase over 10 periods, sampled 40 times per period.
        let mut phase = 0.0;
        let mut last = 0.0_f64;
        for _ in 0..400 {
            s.advance(period / 40.0).unwrap();
            let m = s.m().get(0);
            let p = m[1].atan2(m[0]);
            let mut d = p - last;
            if d < -PI {
                d += 2.0 * PI;
            }
            if d > PI {
                d -= 2.0 * PI;
            }
            assert!(d > 0.0, "counter-clockwise about +z");
            phase += d;
            last = p;
        }
        let f_meas = phase / (2.0 * PI * s.time());
        let rel = (f_meas - f).abs() / f;
        eprintln!(
            "macrospin rk4: f = {f_meas:.9e} Hz, analytic {f:.9e} Hz, relative error {rel:.2e}"
        );
        assert!(rel < 1e-6, "precession frequency error {rel:e}");
        assert!(
            (s.time() / (10.0 * period) - 1.0).abs() < 1e-12,
            "lands on the end"
        );
        assert!(
            (s.m().get(0)[2] - theta0.cos()).abs() < 1e-9,
            "no damping: theta is kept"
        );
    }

    #[test]
    fn rk4_macrospin_relaxes_at_alpha_omega() {
        let (alpha, theta0) = (0.05, 0.2_f64);
        let w = GAMMA_LL * B / (1.0 + alpha * alpha);
        let t_end = 3.0 / (alpha * w); // three decay times
        let mut s = macrospin(
            alpha,
            [theta0.sin(), 0.0, theta0.cos()],
            Integrator::Rk4 { dt: 0.1e-12 },
        );
        let mut worst = 0.0_f64;
        for k in 1..=50 {
            s.advance(t_end / 50.0).unwrap();
            let want = exact(alpha, theta0, t_end * k as f64 / 50.0);
            worst = worst.max(dist(s.m().get(0), want) / (want[0].hypot(want[1])));
        }
        eprintln!("macrospin rk4 with damping: max relative error {worst:.2e}");
        assert!(worst < 1e-6, "relative error of the transverse m {worst:e}");
        // The small-angle decay rate alpha omega: the transverse amplitude fell by e^-3.
        let m = s.m().get(0);
        let amp = m[0].hypot(m[1]);
        let rate = (theta0.sin() / amp).ln() / t_end;
        assert!(
            (rate / (alpha * w) - 1.0).abs() < 0.01,
            "decay rate {rate:e} vs {:e}",
            alpha * w
        );
    }

    #[test]
    fn rk4_converges_with_order_four() {
        let (alpha, theta0) = (0.1, 0.5_f64);
        let t_end = 0.2e-9;
        let want = exact(alpha, theta0, t_end);
        let errs: Vec<f64> = [4e-12, 2e-12, 1e-12]
            .iter()
            .map(|&dt| {
                let mut s = macrospin(
                    alpha,
                    [theta0.sin(), 0.0, theta0.cos()],
                    Integrator::Rk4 { dt },
                );
                s.advance(t_end).unwrap();
                dist(s.m().get(0), want)
            })
            .collect();
        let o1 = (errs[0] / errs[1]).log2();
        let o2 = (errs[1] / errs[2]).log2();
        eprintln!("rk4 convergence orders {o1:.3} {o2:.3}, errors {errs:?}");
        assert!(
            (3.7..4.3).contains(&o1) && (3.7..4.3).contains(&o2),
            "orders {o1} {o2}, errors {errs:?}"
        );
    }

    #[test]
    fn rk45_meets_its_tolerance_and_lands_on_boundaries() {
        let (alpha, theta0) = (0.02, 0.4_f64);
        let mut s = macrospin(alpha, [theta0.sin(), 0.0, theta0.cos()], Integrator::rk45());
        let slot = 0.2e-9;
        for k in 1..=10 {
            s.advance(slot).unwrap();
            assert!((s.time() - slot * k as f64).abs() < 1e-22);
            assert!(s.last_error() < 1e-5);
            let err = dist(s.m().get(0), exact(alpha, theta0, s.time()));
            // Local errors below 1e-5 per step, a few hundred steps: the global error
            // stays well below 1e-3.
            assert!(err < 1e-4, "global error {err:e} at {}", s.time());
        }
        let c = s.counts();
        assert!(c.accepted > 10 && c.accepted < 5000, "{c:?}");
        // FSAL: six evaluations per trial step plus the first.
        assert!(
            c.evaluations <= 6 * (c.accepted + c.rejected) + 1 + 10,
            "{c:?}"
        );
        // Tighter tolerance, smaller error.
        let mut tight = macrospin(
            alpha,
            [theta0.sin(), 0.0, theta0.cos()],
            Integrator::Rk45(AdaptiveSettings {
                max_err: 1e-8,
                ..Default::default()
            }),
        );
        tight.advance(2e-9).unwrap();
        let e_tight = dist(tight.m().get(0), exact(alpha, theta0, 2e-9));
        let e_loose = dist(s.m().get(0), exact(alpha, theta0, 2e-9));
        eprintln!(
            "rk45 macrospin at 2 ns: error {e_loose:.2e} (max_err 1e-5), {e_tight:.2e} (1e-8); {:?}",
            s.counts()
        );
        assert!(
            e_tight < e_loose && e_tight < 1e-6,
            "{e_tight:e} vs {e_loose:e}"
        );
    }

    #[test]
    fn spin_torque_macrospin_starts_at_the_hand_value() {
        use crate::micromag::SpinTorqueSpec;
        use crate::physics::{HBAR, QE};
        // No field, spin torque only, m near e_z, J > 0, p = e_x, d = 4 nm.
        let mesh = Mesh::new(1, 1, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let (ms, alpha, j) = (1e6, 0.1, 1e11);
        let params = ParamsSpec::uniform(ms, alpha, GAMMA_LL)
            .build(&mesh)
            .unwrap();
        let stt = SpinTorqueSpec::default().build(&mesh).unwrap();
        let mut llg = Llg::new(EffectiveField::new(&mesh), params, Some(stt)).unwrap();
        llg.current_density_mut().unwrap()[0] = j;
        let n = (0.02_f64 * 0.02 + 0.01 * 0.01 + 1.0).sqrt();
        let m0 = [0.02 / n, -0.01 / n, 1.0 / n];
        let mut s = Solver::new(
            llg,
            VectorField::uniform(1, m0),
            Integrator::Rk4 { dt: 1e-16 },
        )
        .unwrap();
        let dt = 1e-14;
        s.advance(dt).unwrap();
        let m1 = s.m().get(0);
        // By hand: epsilon = 1/2, beta = hbar J / (e Ms d),
        // dm/dt = gamma/(1+alpha^2) beta/2 [(p - (m.p) m) - alpha p x m], p x m = (0, -mz, my).
        let g = GAMMA_LL / (1.0 + alpha * alpha) * HBAR * j / (QE * ms * 4e-9) * 0.5;
        let mp = m0[0];
        let want = [
            g * (1.0 - mp * m0[0]),
            g * (-mp * m0[1] + alpha * m0[2]),
            g * (-mp * m0[2] - alpha * m0[1]),
        ];
        for c in 0..3 {
            let got = (m1[c] - m0[c]) / dt;
            assert!(
                (got - want[c]).abs() < 1e-4 * g,
                "component {c}: {got:e} vs {want:e}",
                want = want[c]
            );
        }
        assert!(
            want[0] > 0.0 && want[1] > 0.0,
            "towards +x, and +y from the alpha term"
        );
    }

    #[test]
    fn blow_up_and_bad_settings_are_errors() {
        // dt far beyond stability: |m| drifts, the run stops with an error.
        let mut s = macrospin(0.0, [1.0, 0.0, 0.0], Integrator::Rk4 { dt: 1e-9 });
        let e = s.advance(1e-9).unwrap_err().to_string();
        assert!(e.contains("drift") || e.contains("non-finite"), "{e}");
        assert_eq!(s.time(), 0.0);
        assert!(Integrator::Rk4 { dt: -1.0 }.validate().is_err());
        assert!(
            Integrator::Rk45(AdaptiveSettings {
                headroom: 2.0,
                ..Default::default()
            })
            .validate()
            .is_err()
        );
        let mut s = macrospin(0.0, [1.0, 0.0, 0.0], Integrator::rk45());
        assert!(s.advance(f64::NAN).is_err());
        assert!(s.advance(-1.0).is_err());
        s.advance(0.0).unwrap();
        assert_eq!(s.counts().accepted, 0);
    }

    #[test]
    fn two_threads_step_the_film_bit_for_bit_like_one() {
        use crate::micromag::{AbsorbingEdges, Region, SpinTorqueSpec};
        let mesh = Mesh::new(24, 20, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let run = |threads: usize, integrator: Integrator| {
            let field =
                EffectiveField::zeeman_exchange_demag(&mesh, [0.0, 0.02, 1.5], 23.5e-12).unwrap();
            let mut spec = ParamsSpec::uniform(1e6, 0.01, GAMMA_LL);
            spec.absorbing_edges = Some(AbsorbingEdges {
                width: 20e-9,
                alpha_max: 0.5,
            });
            let params = spec.build(&mesh).unwrap();
            let stt = SpinTorqueSpec::default().build(&mesh).unwrap();
            let mut llg = Llg::new(field, params, Some(stt)).unwrap();
            llg.set_threads(threads).unwrap();
            let contact = Region::cylinder(&mesh, (10e-9, 0.0), 15e-9).unwrap();
            contact.fill(llg.current_density_mut().unwrap(), 3e11);
            let m0 = VectorField::from_fn(mesh.len(), |i| {
                let p = i as f64 * 0.37;
                [0.1 * p.cos(), 0.1 * p.sin(), 1.0]
            });
            let mut s = Solver::new(llg, m0, integrator).unwrap();
            s.advance(20e-12).unwrap();
            assert_eq!(s.llg().threads().count(), threads);
            (s.m().clone(), s.counts())
        };
        for integrator in [Integrator::Rk4 { dt: 0.2e-12 }, Integrator::rk45()] {
            let (one, c1) = run(1, integrator);
            for t in [2, 3] {
                let (many, c2) = run(t, integrator);
                assert_eq!(c1, c2, "{integrator:?}");
                assert_eq!(many, one, "{integrator:?} on {t} threads");
            }
        }
    }
}
