//! Which step does what (DESIGN §3).
//!
//! * Blocks (NARMA10, MC, IPC): steps `[0, burn_in)` relax the device,
//!   `[burn_in, burn_in + train)` train the readout, the next `test` steps are predicted and
//!   scored.
//! * Episodes (Lorenz): one per trajectory, the device reset at each start:
//!   [`RELAX_STEPS`] relax it, [`TRAIN_STEPS`] train on the teacher-forced truth, the input at
//!   step [`TEACHER_STEPS`] (A(0)) is the last one from the truth, and from then on each
//!   prediction is the next input (closed loop) for [`PREDICT_STEPS`] steps.

use crate::config::RunConfig;
use std::ops::Range;

/// Largest Lyapunov exponent of Lorenz-63 used to express the VPT.
pub const LAMBDA_MAX: f64 = 0.9056;
/// Integration step of the Lorenz truth and the input step, model time units.
pub const DT: f64 = 0.025;
/// Steps that relax the device, [-60, -50].
pub const RELAX_STEPS: usize = 400;
/// Teacher-forced training steps, (-50, 0].
pub const TRAIN_STEPS: usize = 2000;
/// Closed-loop steps, (0, 75].
pub const PREDICT_STEPS: usize = 3000;
/// Relax plus training steps: the input at this step (A(0)) is the last one from the truth.
pub const TEACHER_STEPS: usize = RELAX_STEPS + TRAIN_STEPS;
/// Input steps of one trajectory.
pub const EPISODE_STEPS: usize = RELAX_STEPS + TRAIN_STEPS + PREDICT_STEPS;

/// What a step of the schedule is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The device relaxes; the step is not used.
    Relax,
    /// The step's features and target train the readout.
    Train,
    /// Blocks: the step is predicted and scored against its target.
    Test,
    /// Episodes: closed-loop step `k` (1-based) of the free run.
    FreeRun(usize),
    /// Blocks: after the schedule.
    Done,
}

/// The burn-in / train / test blocks, or the Lorenz episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schedule {
    /// One relax, train and test block each.
    Blocks {
        /// Steps that only relax the device.
        burn_in: usize,
        /// Steps the readout is fitted on.
        train: usize,
        /// Steps the readout is scored on.
        test: usize,
    },
    /// `trajectories` episodes of [`EPISODE_STEPS`] steps.
    Episodes {
        /// Number of Lorenz trajectories, one episode each.
        trajectories: usize,
    },
}

impl Schedule {
    /// The blocks of `cfg`.
    pub fn blocks(cfg: &RunConfig) -> Self {
        Schedule::Blocks {
            burn_in: cfg.burn_in,
            train: cfg.train,
            test: cfg.test,
        }
    }

    /// The Lorenz episodes of `cfg`.
    pub fn episodes(cfg: &RunConfig) -> Self {
        Schedule::Episodes {
            trajectories: cfg.lorenz_trajectories,
        }
    }

    /// Blocks: where the relax, train and test blocks end.
    fn block_ends(&self) -> Option<[usize; 3]> {
        match *self {
            Schedule::Blocks {
                burn_in,
                train,
                test,
            } => Some([burn_in, burn_in + train, burn_in + train + test]),
            Schedule::Episodes { .. } => None,
        }
    }

    /// Steps of one run of the blocks, or of one episode.
    pub fn period(&self) -> u64 {
        self.block_ends().map_or(EPISODE_STEPS, |[.., end]| end) as u64
    }

    /// Steps of the whole schedule.
    pub fn total_steps(&self) -> u64 {
        match *self {
            Schedule::Blocks { .. } => self.period(),
            Schedule::Episodes { trajectories } => self.period() * trajectories as u64,
        }
    }

    /// The step's position in its episode (in the blocks: the step itself).
    pub fn local(&self, n: u64) -> u64 {
        match self {
            Schedule::Blocks { .. } => n,
            Schedule::Episodes { .. } => n % self.period(),
        }
    }

    /// What step `n` is for.
    pub fn phase(&self, n: u64) -> Phase {
        if let Some(ends) = self.block_ends() {
            return [Phase::Relax, Phase::Train, Phase::Test]
                .into_iter()
                .zip(ends)
                .find(|&(_, end)| n < end as u64)
                .map_or(Phase::Done, |(phase, _)| phase);
        }
        // Episodes repeat: a step past the last one is placed in its episode as well.
        let local = self.local(n) as usize;
        if local < RELAX_STEPS {
            Phase::Relax
        } else if local < TEACHER_STEPS {
            Phase::Train
        } else {
            Phase::FreeRun(local - TEACHER_STEPS + 1)
        }
    }

    /// Whether step `n`'s input is the previous step's prediction (closed loop).
    pub fn feeds_back(&self, n: u64) -> bool {
        matches!(self, Schedule::Episodes { .. }) && self.local(n) > TEACHER_STEPS as u64
    }

    /// Whether the device is reset before step `n` (an episode starts).
    pub fn resets_at(&self, n: u64) -> bool {
        matches!(self, Schedule::Episodes { .. }) && self.local(n) == 0
    }

    /// Whether the schedule can go on without step `n`'s features: not in a free run, whose
    /// next input is this step's prediction.
    pub fn can_skip(&self, n: u64) -> bool {
        match self {
            Schedule::Blocks { .. } => true,
            Schedule::Episodes { .. } => self.local(n) < TEACHER_STEPS as u64,
        }
    }

    /// Blocks: the training steps (empty for episodes).
    pub fn train_range(&self) -> Range<usize> {
        self.block_ends()
            .map_or(0..0, |[relax, train, _]| relax..train)
    }

    /// Blocks: the test steps (empty for episodes).
    pub fn test_range(&self) -> Range<usize> {
        self.block_ends()
            .map_or(0..0, |[_, train, test]| train..test)
    }
}
