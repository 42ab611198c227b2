//! Plugging your own device into the NARMA10 task.
//!
//! Everything downstream of a device (masks, features, readout, schedule, scoring) sees
//! only the `swrc::device::Device` trait, so a new physical model needs nothing more than
//! an implementation of it. Here each contact is a leaky tanh node coupled to its two
//! neighbours on the ring, standing in for a spin-wave film.
//!
//! `cargo run --example custom_device` prints the test NRMSE of the library's NARMA10 run.

use swrc::config::RunConfig;
use swrc::device::{ContactStates, Device, validate_segment};
use swrc::tasks::experiment::run_narma10_with;

/// Np leaky nonlinear nodes on a ring; node i's state s_i plays m_x at contact i.
struct LeakyRing {
    state: Vec<f64>,
    next: Vec<f64>,
    theta: f64,
    /// Current density that drives a node by one unit (A/m^2).
    j_ref: f64,
    /// Fraction of the new drive taken per slot: the memory fades as (1 - leak)^slots, about
    /// 0.66 per input step of 8 slots (NARMA10 needs the last ten steps).
    leak: f64,
    /// Weight of the neighbours' mean state in each node's drive.
    coupling: f64,
    slots: u64,
}

impl LeakyRing {
    fn new(n_contacts: usize, theta: f64, j_ref: f64) -> Self {
        LeakyRing {
            state: vec![0.0; n_contacts],
            next: vec![0.0; n_contacts],
            theta,
            j_ref,
            leak: 0.05,
            coupling: 0.5,
            slots: 0,
        }
    }
}

impl Device for LeakyRing {
    fn n_contacts(&self) -> usize {
        self.state.len()
    }

    fn slot_duration(&self) -> f64 {
        self.theta
    }

    fn backend(&self) -> &'static str {
        "leaky-ring"
    }

    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> swrc::Result<()> {
        // The trait's contract: reject bad segments before touching the state.
        let np = self.state.len();
        let n_slots = validate_segment(currents, np)?;
        out.n_contacts = np;
        out.resize(n_slots);
        for (slot, j) in currents.chunks(np).enumerate() {
            for i in 0..np {
                let neighbours = 0.5 * (self.state[(i + np - 1) % np] + self.state[(i + 1) % np]);
                let drive = (j[i] / self.j_ref + self.coupling * neighbours - 0.5).tanh();
                self.next[i] = (1.0 - self.leak) * self.state[i] + self.leak * drive;
            }
            std::mem::swap(&mut self.state, &mut self.next);
            // Report s as m_x of a unit vector tilted from e_z in the x-z plane.
            for (i, &s) in self.state.iter().enumerate() {
                out.mx[slot * np + i] = s;
                out.my[slot * np + i] = 0.0;
                out.mz[slot * np + i] = (1.0 - s * s).sqrt();
            }
        }
        self.slots += n_slots as u64;
        Ok(())
    }

    fn reset(&mut self) {
        self.state.fill(0.0);
        self.slots = 0;
    }

    fn simulated_time(&self) -> f64 {
        self.slots as f64 * self.theta
    }
}

fn main() -> swrc::Result<()> {
    // The config sets the masks, Nv, features, schedule and readout; the backend keys
    // (kernel, film) are not read when the caller brings the device.
    let cfg = RunConfig {
        burn_in: 200,
        train: 2000,
        test: 1000,
        ..Default::default()
    }
    .validated()?;
    // A masked input of 1 (the largest NARMA10 input is 0.5) drives a node by 2 units.
    let j_ref = cfg.current_per_input() / 2.0;
    let mut device = LeakyRing::new(cfg.np, cfg.theta, j_ref);
    let report = run_narma10_with(&cfg, &mut device)?;
    println!(
        "NARMA10 on {} ({} contacts): test NRMSE {:.4}, training NRMSE {:.4}",
        device.backend(),
        cfg.np,
        report.nrmse,
        report.train_nrmse
    );
    Ok(())
}
