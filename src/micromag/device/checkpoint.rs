//! The device's dynamical state as bytes, for checkpoints.
//!
//! Layout (version 1, little-endian): the magic `SWRC-LLG`, the version (u32), a SHA-256
//! of the settings that shape the dynamics (material, contacts, theta, mesh, cell,
//! absorbing edges, integrator, relaxation), the mesh's nx and ny and the contact count
//! (u64), the integrator (u8: 0 RK4, 1 RK45); the device's slots since the last reset,
//! input steps reported to the progress task, wall time in `process` (f64) and torque
//! evaluations there; the last slot's current densities (Np f64); the solver's time, dt
//! and last error (f64), accepted and rejected steps and evaluations (u64); m, the relaxed
//! m (3 x N f64 each, all x, then y, then z), the current density (N f64), and the RK45
//! cached first stage (u8 flag, then 3 x N f64); last a CRC32 of everything before it.
//! The thread count is not part of the state: results do not depend on it.

use super::LlgDevice;
use crate::device::checkpoint::{ByteReader, ByteWriter};
use crate::micromag::mesh::VectorField;
use crate::micromag::solver::{Integrator, SolverState};
use crate::{Error, Result};
use sha2::{Digest, Sha256};

const MAGIC: &[u8; 8] = b"SWRC-LLG";
const VERSION: u32 = 1;
/// What the errors of [`LlgDevice::decode_state`] name.
const WHAT: &str = "llg device state";

/// The integrator's tag in the state.
fn integrator_tag(i: &Integrator) -> u8 {
    match i {
        Integrator::Rk4 { .. } => 0,
        Integrator::Rk45(_) => 1,
    }
}

impl LlgDevice {
    /// SHA-256 of the settings that shape the film's dynamics.
    fn settings_digest(&self) -> [u8; 32] {
        let s = &self.spec;
        // Debug prints f64 in shortest round-trip form: equal text, equal settings.
        let text = format!(
            "{:?}",
            (
                &s.material,
                &s.ring,
                s.theta,
                s.mesh,
                s.cell,
                &s.absorbing,
                &s.integrator,
                s.relax_time,
                s.relax_alpha,
            )
        );
        Sha256::digest(text.as_bytes()).into()
    }

    /// The state [`crate::device::Device::save_state`] returns.
    pub(super) fn encode_state(&self) -> Vec<u8> {
        let solver = self.solver.state();
        let mesh = self.solver.llg().mesh();
        let n = mesh.len();
        let mut w = ByteWriter::with_capacity(160 + 8 * (13 * n + self.last_row.len()));
        w.bytes(MAGIC);
        w.u32(VERSION);
        w.bytes(&self.settings_digest());
        w.u64(mesh.nx() as u64);
        w.u64(mesh.ny() as u64);
        w.u64(self.last_row.len() as u64);
        w.u8(integrator_tag(&self.spec.integrator));
        w.u64(self.slots_done);
        w.u64(self.progress_steps);
        w.f64(self.wall_s);
        w.u64(self.evaluations);
        w.f64s(&self.last_row);
        w.f64(solver.time);
        w.f64(solver.dt);
        w.f64(solver.last_err);
        w.u64(solver.accepted);
        w.u64(solver.rejected);
        w.u64(solver.evaluations);
        for f in [&solver.m, &self.relaxed] {
            write_field(&mut w, f);
        }
        let empty = [];
        let j = self
            .solver
            .llg()
            .spin_torque()
            .map_or(&empty[..], |s| s.current_density());
        w.f64s(j);
        match &solver.cached_stage {
            Some(k) => {
                w.u8(1);
                write_field(&mut w, k);
            }
            None => w.u8(0),
        }
        w.finish_with_crc()
    }

    /// Takes back a state of [`LlgDevice::encode_state`] from a device of the same
    /// settings; on an error the device is unchanged.
    pub(super) fn decode_state(&mut self, state: &[u8]) -> Result<()> {
        let mut r = ByteReader::open(state, WHAT, MAGIC, "an llg device state")?;
        let version = r.u32("version")?;
        if version != VERSION {
            return Err(r.error(format!(
                "version {version}: expected {VERSION} (written by another swrc)"
            )));
        }
        if r.bytes(32, "settings digest")? != self.settings_digest() {
            return Err(r.error(
                "is of a film with other settings (material, contacts, theta, mesh, cell, \
                 absorbing edges, integrator or relaxation)",
            ));
        }
        let mesh = self.solver.llg().mesh();
        let (nx, ny, n) = (mesh.nx() as u64, mesh.ny() as u64, mesh.len());
        let np = self.last_row.len();
        let dims = [r.u64("nx")?, r.u64("ny")?, r.u64("contacts")?];
        if dims != [nx, ny, np as u64] {
            return Err(r.error(format!(
                "is of a {} x {} film with {} contacts: expected {nx} x {ny} with {np}",
                dims[0], dims[1], dims[2]
            )));
        }
        let tag = r.u8("integrator")?;
        if tag != integrator_tag(&self.spec.integrator) {
            return Err(r.error(format!(
                "integrator tag {tag}: expected {} ({})",
                integrator_tag(&self.spec.integrator),
                self.solver.method()
            )));
        }
        let slots_done = r.u64("slots done")?;
        let progress_steps = r.u64("progress steps")?;
        let wall_s = r.f64("wall time")?;
        let evaluations = r.u64("evaluations")?;
        let last_row = r.f64s(np, "last currents")?;
        let time = r.f64("solver time")?;
        let dt = r.f64("solver dt")?;
        let last_err = r.f64("solver last error")?;
        let accepted = r.u64("accepted steps")?;
        let rejected = r.u64("rejected steps")?;
        let solver_evaluations = r.u64("solver evaluations")?;
        let m = read_field(&mut r, n, "magnetisation")?;
        let relaxed = read_field(&mut r, n, "relaxed magnetisation")?;
        let has_stt = self.solver.llg().spin_torque().is_some();
        let j = r.f64s(if has_stt { n } else { 0 }, "current density")?;
        let cached_stage = match r.u8("cached stage flag")? {
            0 => None,
            1 => Some(read_field(&mut r, n, "cached stage")?),
            f => return Err(r.error(format!("cached stage flag {f}: expected 0 or 1"))),
        };
        r.end()?;
        let finite = |what: &str, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(Error::NonFinite {
                what: format!("{WHAT}: {what}"),
                index: format!("value {i}"),
                value: v[i],
            }),
            None => Ok(()),
        };
        finite("last currents", &last_row)?;
        finite("current density", &j)?;
        finite("solver time, dt, last error", &[time, dt, last_err, wall_s])?;
        for (what, f) in [("magnetisation", &m), ("relaxed magnetisation", &relaxed)]
            .into_iter()
            .chain(cached_stage.as_ref().map(|k| ("cached stage", k)))
        {
            for c in f.components() {
                finite(what, c)?;
            }
        }
        if dt <= 0.0 {
            return Err(Error::format(
                WHAT,
                format!("solver dt {dt:e}: expected > 0 s"),
            ));
        }
        let solver = SolverState {
            m,
            time,
            dt,
            last_err,
            accepted,
            rejected,
            evaluations: solver_evaluations,
            cached_stage,
        };
        // Every check is done: nothing below can fail, so the device is never half restored.
        if let Some(cur) = self.solver.llg_mut().current_density_mut() {
            cur.copy_from_slice(&j);
        }
        self.solver.restore(&solver)?;
        self.relaxed = relaxed;
        self.last_row = last_row;
        self.slots_done = slots_done;
        self.progress_steps = progress_steps;
        self.wall_s = wall_s;
        self.evaluations = evaluations;
        Ok(())
    }
}

fn write_field(w: &mut ByteWriter, f: &VectorField) {
    for c in f.components() {
        w.f64s(c);
    }
}

fn read_field(r: &mut ByteReader<'_>, n: usize, what: &str) -> Result<VectorField> {
    Ok(VectorField {
        x: r.f64s(n, what)?,
        y: r.f64s(n, what)?,
        z: r.f64s(n, what)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::{ContactStates, Device};
    use crate::geometry::ContactRing;
    use crate::micromag::LlgSpec;
    use crate::physics::reference_current_density;

    /// A 16 x 16 film of 10 nm cells with 2 contacts, 5 ps slots.
    fn spec(integrator: Integrator) -> LlgSpec {
        let ring = ContactRing::new(2, 40e-9, 15e-9).unwrap();
        let mut spec = LlgSpec::new(ring, 5e-12);
        spec.mesh = 16;
        spec.cell = 10e-9;
        spec.absorbing.width = 20e-9;
        spec.relax_time = 0.05e-9;
        spec.integrator = integrator;
        spec
    }

    /// Currents that change every other slot, so that RK45's cached stage both survives
    /// (unchanged rows) and is discarded (new rows) across the save.
    fn currents(slots: usize, phase: usize) -> Vec<f64> {
        let jc = reference_current_density(15e-9);
        (0..slots)
            .flat_map(|s| {
                let k = (s + phase) / 2;
                [
                    jc * (0.2 + 0.1 * (k % 3) as f64),
                    -0.1 * jc * (k % 2) as f64,
                ]
            })
            .collect()
    }

    fn outputs(d: &mut dyn Device, currents: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut out = ContactStates::new(2);
        d.process(currents, &mut out).unwrap();
        (out.mx, out.my, out.mz)
    }

    #[test]
    fn a_restored_device_continues_bit_for_bit() {
        for integrator in [Integrator::rk45(), Integrator::Rk4 { dt: 0.5e-12 }] {
            let mut a = LlgDevice::new(spec(integrator)).unwrap();
            outputs(&mut a, &currents(5, 0));
            let state = a.save_state().unwrap();
            let mut b = LlgDevice::new(spec(integrator)).unwrap();
            b.restore_state(&state).unwrap();
            assert_eq!(b.save_state().unwrap(), state, "{integrator:?}");
            let next = currents(6, 5);
            assert_eq!(
                outputs(&mut a, &next),
                outputs(&mut b, &next),
                "{integrator:?}"
            );
            assert_eq!(a.simulated_time(), b.simulated_time());
            assert_eq!(a.solver().counts(), b.solver().counts());
            assert_eq!(a.solver().dt(), b.solver().dt());
            // The relaxed state comes along: reset returns to the same film.
            a.reset();
            b.reset();
            assert_eq!(
                outputs(&mut a, &next),
                outputs(&mut b, &next),
                "{integrator:?}"
            );
        }
    }

    #[test]
    fn the_cached_stage_is_kept_because_recomputing_it_changes_bits() {
        // The FSAL stage is the derivative at the step's solution before renormalisation:
        // recomputed at the renormalised m it differs, so the state must carry it.
        let mut a = LlgDevice::new(spec(Integrator::rk45())).unwrap();
        let row = currents(1, 0);
        outputs(&mut a, &row);
        let saved = a.solver.state();
        let cached = saved.cached_stage.clone().unwrap();
        let mut fresh = VectorField::zeros(cached.len());
        a.solver.llg_mut().torque(&saved.m, &mut fresh);
        assert_ne!(fresh, cached);
    }

    #[test]
    fn one_progress_task_counts_every_call_and_survives_a_restore() {
        let mut s = spec(Integrator::rk45());
        s.slots_per_step = 2;
        s.progress = true;
        s.progress_plan = crate::progress::RunPlan::single(10);
        let mut a = LlgDevice::new(s.clone()).unwrap();
        for call in 0..3 {
            outputs(&mut a, &currents(2, call));
        }
        let position = |d: &LlgDevice| d.progress.as_ref().map(|t| t.position());
        assert_eq!(position(&a), Some(3));
        let mut b = LlgDevice::new(s).unwrap();
        b.restore_state(&a.save_state().unwrap()).unwrap();
        assert_eq!(position(&b), None, "opened at the first call");
        outputs(&mut b, &currents(2, 3));
        assert_eq!(position(&b), Some(4));
    }

    #[test]
    fn foreign_truncated_and_corrupted_states_are_refused() {
        let mut a = LlgDevice::new(spec(Integrator::rk45())).unwrap();
        outputs(&mut a, &currents(3, 0));
        let state = a.save_state().unwrap();
        let mut b = LlgDevice::new(spec(Integrator::rk45())).unwrap();
        let before = b.save_state().unwrap();
        let err = |b: &mut LlgDevice, s: &[u8]| b.restore_state(s).unwrap_err().to_string();
        let e = err(&mut b, &state[..state.len() - 9]);
        assert!(e.contains(WHAT) && e.contains("CRC"), "{e}");
        let e = err(&mut b, &state[..5]);
        assert!(e.contains(WHAT) && e.contains("bytes"), "{e}");
        let mut flipped = state.clone();
        flipped[200] ^= 0x10;
        let e = err(&mut b, &flipped);
        assert!(e.contains("CRC"), "{e}");
        let mut other = spec(Integrator::rk45());
        other.theta = 6e-12;
        let mut c = LlgDevice::new(other).unwrap();
        let e = err(&mut c, &state);
        assert!(e.contains("other settings"), "{e}");
        let mut d = LlgDevice::new(spec(Integrator::Rk4 { dt: 0.5e-12 })).unwrap();
        let e = err(&mut d, &state);
        assert!(e.contains("other settings"), "{e}");
        // A state whose CRC matches but whose content is not finite.
        let mut nan = state[..state.len() - 4].to_vec();
        let at = nan.len() - 8;
        nan[at..].copy_from_slice(&f64::NAN.to_le_bytes());
        let crc = crc32fast::hash(&nan);
        nan.extend_from_slice(&crc.to_le_bytes());
        let e = err(&mut b, &nan);
        assert!(e.contains("non-finite"), "{e}");
        assert_eq!(b.save_state().unwrap(), before, "unchanged after refusals");
    }
}
