//! The readout node's adapter over the streaming protocol ([`Protocol`], DESIGN §3):
//! messages in, a protocol step, messages out. The node feeds it messages in arrival order
//! and publishes what it returns, so the same code runs in tests without a network, and
//! `swrc eval` replays recordings through it.
//!
//! Everything else (task, mode, credit, report, status counts) is the protocol's own:
//! [`ReadoutCore`] dereferences to it.

use crate::Result;
use crate::config::{ReadoutSolver, ValidConfig};
use crate::protocol::{self, Protocol};
use crate::wire::msgs::{ContactReadout, CurrentWaveform, Header, ReadoutStatus, Signal};

pub use crate::protocol::{Mode, OnGap, ReadoutReport, Task};

/// The node that stamps what the core publishes.
const NODE: &str = "reservoir_readout";

/// What the core asks the node to publish.
#[derive(Debug, Clone)]
pub enum Output {
    /// A masked waveform for the device's next step.
    Current(CurrentWaveform),
    /// A prediction of the readout for one step.
    Prediction(Signal),
}

/// The protocol with message conversion.
pub struct ReadoutCore {
    protocol: Protocol,
}

impl std::ops::Deref for ReadoutCore {
    type Target = Protocol;
    fn deref(&self) -> &Protocol {
        &self.protocol
    }
}

impl std::ops::DerefMut for ReadoutCore {
    fn deref_mut(&mut self) -> &mut Protocol {
        &mut self.protocol
    }
}

impl ReadoutCore {
    /// A core for `task` with the run config `cfg`, solver `lstsq` or `rls` and at most
    /// `window` steps in flight between encoding and readout.
    ///
    /// # Errors
    /// Invalid task settings, or RLS for the Lorenz task.
    pub fn new(
        cfg: &ValidConfig,
        task: Task,
        solver: ReadoutSolver,
        rls_delta: f64,
        window: u64,
    ) -> Result<Self> {
        Ok(ReadoutCore {
            protocol: Protocol::new(cfg, task, solver, rls_delta, window)?,
        })
    }

    fn messages(&self, outs: Vec<protocol::Output>) -> Vec<Output> {
        let cfg = self.protocol.config();
        outs.into_iter()
            .map(|o| match o {
                protocol::Output::Current {
                    step,
                    reset,
                    current_density,
                } => Output::Current(CurrentWaveform {
                    header: Header::now(NODE),
                    step,
                    reset,
                    slot_duration: cfg.theta,
                    contacts: cfg.np as u32,
                    current_density,
                }),
                protocol::Output::Prediction { step, values } => Output::Prediction(Signal {
                    header: Header::now(NODE),
                    step,
                    values,
                }),
            })
            .collect()
    }

    /// An input sample arrived.
    ///
    /// # Errors
    /// Solver failures.
    pub fn on_signal(&mut self, msg: &Signal) -> Result<Vec<Output>> {
        let o = self.protocol.on_signal(msg.step, &msg.values)?;
        Ok(self.messages(o))
    }

    /// A target sample arrived.
    ///
    /// # Errors
    /// Solver failures.
    pub fn on_target(&mut self, msg: &Signal) -> Result<Vec<Output>> {
        let o = self.protocol.on_target(msg.step, &msg.values)?;
        Ok(self.messages(o))
    }

    /// A device readout arrived.
    ///
    /// # Errors
    /// Feature or solver failures.
    pub fn on_readout(&mut self, msg: &ContactReadout) -> Result<Vec<Output>> {
        let m = [msg.m_x.as_slice(), msg.m_y.as_slice(), msg.m_z.as_slice()];
        let o = self.protocol.on_readout(msg.step, msg.contacts, m)?;
        Ok(self.messages(o))
    }

    /// The readouts of steps `from..to` will not come ([`Protocol::lose_readouts`]).
    ///
    /// # Errors
    /// Solver failures.
    pub fn lose_readouts(&mut self, from: u64, to: u64, why: &str) -> Result<Vec<Output>> {
        let o = self.protocol.lose_readouts(from, to, why)?;
        Ok(self.messages(o))
    }

    /// The status message (counts and scores; the header and credit are the node's).
    pub fn status_message(&self) -> ReadoutStatus {
        let s = &self.protocol.status;
        ReadoutStatus {
            header: Header::default(),
            mode: s.mode.clone(),
            signals: s.signals,
            encoded: s.encoded,
            received: s.received,
            accept_until: 0,
            trained: s.trained,
            predicted: s.predicted,
            rejected: s.rejected,
            gaps: s.gaps,
            last_rejection: s.last_rejection.clone(),
            nrmse: s.nrmse,
            vpt: s.vpt,
            done: s.done,
        }
    }
}

// The tests drive the core with the source node's series.
#[cfg(all(test, feature = "ros"))]
mod tests {
    use super::*;
    use crate::config::RunConfig;
    use crate::device::ContactStates;
    use crate::device::factory::build_device;
    use crate::ros::source_node::task_series;
    use crate::tasks::experiment::run_narma10;

    /// Hands every input and target of `series` to `core`; returns what it sent out.
    fn feed_series(
        core: &mut ReadoutCore,
        series: &[(Vec<f64>, Option<Vec<f64>>)],
    ) -> std::collections::VecDeque<Output> {
        let mut queue = std::collections::VecDeque::new();
        for (n, (u, y)) in series.iter().enumerate() {
            let sig = Signal {
                step: n as u64,
                values: u.clone(),
                ..Default::default()
            };
            let tgt = Signal {
                step: n as u64,
                values: y.clone().unwrap(),
                ..Default::default()
            };
            queue.extend(core.on_target(&tgt).unwrap());
            queue.extend(core.on_signal(&sig).unwrap());
        }
        queue
    }

    /// Runs the core against an in-process device, messages in the order a graph delivers
    /// them (all signals and targets first, then each readout as it comes back), with the
    /// device's answers to the steps in `drop` lost: the next readout reveals the loss (even
    /// steps in `drop`), or the node's deadline does (`lose_readouts` at once, odd ones).
    fn drive_core(
        cfg: &ValidConfig,
        task: Task,
        solver: ReadoutSolver,
        on_gap: OnGap,
        drop: &[u64],
    ) -> ReadoutCore {
        drive_core_fitting(cfg, task, solver, on_gap, drop, false)
    }

    /// [`drive_core`], with the readout fitted on its own thread when `background`.
    fn drive_core_fitting(
        cfg: &ValidConfig,
        task: Task,
        solver: ReadoutSolver,
        on_gap: OnGap,
        drop: &[u64],
        background: bool,
    ) -> ReadoutCore {
        let (mut device, _) = build_device(cfg).unwrap();
        let mut core = ReadoutCore::new(cfg, task, solver, 1e-20, 64).unwrap();
        core.set_on_gap(on_gap);
        if background {
            core.fit_in_background();
        }
        let series = task_series(cfg, task.name(), 0).unwrap();
        let mut queue = feed_series(&mut core, &series);
        let mut states = ContactStates::new(cfg.np);
        while let Some(o) = queue.pop_front() {
            let Output::Current(c) = o else { continue };
            if c.reset {
                device.reset();
            }
            device.process(&c.current_density, &mut states).unwrap();
            if drop.contains(&c.step) {
                if c.step % 2 == 1 {
                    queue.extend(core.lose_readouts(c.step, c.step + 1, "deadline").unwrap());
                }
                continue;
            }
            // The device's answer: m at every contact after the step.
            let r = ContactReadout {
                step: c.step,
                contacts: states.n_contacts as u32,
                m_x: states.mx.clone(),
                m_y: states.my.clone(),
                m_z: states.mz.clone(),
                ..Default::default()
            };
            queue.extend(core.on_readout(&r).unwrap());
        }
        core
    }

    /// [`drive_core`] for narma10 with the offline solver.
    fn drive_narma10(cfg: &ValidConfig, on_gap: OnGap, drop: &[u64]) -> ReadoutCore {
        drive_core(cfg, Task::Narma10, ReadoutSolver::Lstsq, on_gap, drop)
    }

    #[test]
    fn a_lost_readout_fails_the_run_unless_skipping_is_asked_for() {
        let cfg = small();
        let core = drive_narma10(&cfg, OnGap::Fail, &[700]);
        assert!(core.is_done(), "a failed run ends, it does not wait");
        let e = core.failure().unwrap();
        assert!(e.contains("step 700") && e.contains("on_gap"), "{e}");
        assert_eq!(core.report().error.as_deref(), Some(e));

        // Two test steps lost (one seen by the next readout, one by the deadline) and one
        // training step: the run ends, scored over the test steps that remain.
        let core = drive_narma10(&cfg, OnGap::Skip, &[100, 700, 801]);
        assert!(core.is_done() && core.failure().is_none());
        let r = core.report();
        assert!(r.partial);
        assert_eq!(r.gaps, 3);
        assert_eq!(r.lost_steps, vec![[100, 100], [700, 700], [801, 801]]);
        assert_eq!(r.predictions, cfg.test as u64 - 2);
        assert!(r.nrmse.unwrap().is_finite());
    }

    #[test]
    fn a_closed_loop_cannot_skip_a_step() {
        let cfg = small();
        let mut core =
            ReadoutCore::new(&cfg, Task::Narma10, ReadoutSolver::Lstsq, 1e-20, 8).unwrap();
        core.set_on_gap(OnGap::Skip);
        core.set_mode(Mode::ClosedLoop);
        core.set_next_encode(3);
        core.lose_readouts(0, 1, "deadline").unwrap();
        assert!(core.failure().unwrap().contains("closed loop"));
    }

    fn small() -> ValidConfig {
        RunConfig {
            burn_in: 50,
            train: 600,
            test: 300,
            ..Default::default()
        }
        .validated()
        .unwrap()
    }

    #[test]
    fn streamed_narma10_equals_the_offline_run() {
        let cfg = small();
        let offline = run_narma10(&cfg).unwrap();
        let core = drive_narma10(&cfg, OnGap::Fail, &[]);
        assert!(core.is_done());
        let r = core.report();
        assert_eq!(r.predictions, cfg.test as u64);
        let live = r.nrmse.unwrap();
        assert!(
            (live - offline.nrmse).abs() < 1e-12,
            "live {live} offline {}",
            offline.nrmse
        );
        assert_eq!(r.rank, Some(offline.rank));
    }

    /// The fit on its own thread changes when predictions go out, not what they are: the
    /// same predictions to the bit, with 64 steps in flight and lost test readouts skipped.
    #[test]
    fn a_background_fit_gives_the_same_predictions_to_the_bit() {
        let cfg = small();
        let drop = [700, 801, 949];
        let fitted = |background| {
            let core = drive_core_fitting(
                &cfg,
                Task::Narma10,
                ReadoutSolver::Lstsq,
                OnGap::Skip,
                &drop,
                background,
            );
            assert!(core.is_done());
            let (pred, truth) = core.test_scores();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let r = core.report();
            (
                bits(pred),
                bits(truth),
                r.nrmse.map(f64::to_bits),
                r.rank,
                r.predictions,
            )
        };
        let (inline, background) = (fitted(false), fitted(true));
        assert_eq!(
            inline.4,
            (cfg.test - 3) as u64,
            "three test readouts were lost"
        );
        assert_eq!(inline, background);
    }

    #[test]
    fn rls_is_close_to_the_offline_solver() {
        let cfg = small();
        let offline = run_narma10(&cfg).unwrap();
        let live = drive_core(&cfg, Task::Narma10, ReadoutSolver::Rls, OnGap::Fail, &[])
            .report()
            .nrmse
            .unwrap();
        assert!(
            (live / offline.nrmse - 1.0).abs() < 0.01,
            "rls {live} offline {}",
            offline.nrmse
        );
    }

    #[test]
    fn streamed_lorenz_equals_the_offline_run() {
        let cfg = RunConfig {
            lorenz_trajectories: 2,
            ..Default::default()
        }
        .validated()
        .unwrap();
        let offline = crate::tasks::lorenz::run_lorenz(&cfg).unwrap();
        let core = drive_core(&cfg, Task::Lorenz, ReadoutSolver::Lstsq, OnGap::Fail, &[]);
        assert!(core.is_done());
        let r = core.report();
        assert_eq!(
            r.vpt_each, offline.vpt_each,
            "live {:?} offline {:?}",
            r.vpt_each, offline.vpt_each
        );
    }
}
