//! The readout node's logic without DDS: encodes input steps into masked current
//! waveforms, turns device readouts into feature rows, trains while targets arrive,
//! predicts, closes the loop and scores. The node feeds it messages in arrival order and
//! publishes what it returns, so the same code runs in tests without a network.
//!
//! Schedules (`mode = auto`) follow the offline protocol step for step (DESIGN §3):
//! * narma10 / generic: steps `[0, burn_in)` relax the device, `[burn_in, burn_in + train)`
//!   train on the targets (target at step n = the value to predict after input n), then
//!   the readout is solved and `test` steps are predicted and scored.
//! * lorenz: episodes of relax + train + predict steps (one per trajectory, the device
//!   reset at each start); teacher forcing, then the prediction is fed back as the next input
//!   and the valid prediction time is measured against the target stream.
//!
//! `mode = train | predict | closed_loop` overrides the schedule while running.

use crate::config::RunConfig;
use crate::device::ContactStates;
use crate::linalg::{LinearReadout, LstsqBasis};
use crate::reservoir::features::FeatureKind;
use crate::reservoir::mask::{Mask, MaskValues};
use crate::reservoir::readout::QrRls;
use crate::tasks::lorenz::{LAMBDA_MAX, LorenzTrajectory, lorenz_readout};
use crate::tasks::{lorenz, metrics};
use crate::wire::msgs::{ContactReadout, CurrentWaveform, Header, ReadoutStatus, Signal};
use crate::{Error, Result};
use nalgebra::DMatrix;
use serde::Serialize;
use std::collections::BTreeMap;

/// What the readout is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    Narma10,
    Lorenz,
}

impl Task {
    /// Parses `narma10` or `lorenz`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `task`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "narma10" => Ok(Task::Narma10),
            "lorenz" => Ok(Task::Lorenz),
            _ => Err(Error::invalid("task", s, "narma10 or lorenz")),
        }
    }

    /// Input (and target) dimension.
    pub fn dims(self) -> usize {
        match self {
            Task::Narma10 => 1,
            Task::Lorenz => 3,
        }
    }
}

/// Operating mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Auto,
    Train,
    Predict,
    ClosedLoop,
}

impl Mode {
    /// Parses `auto`, `train`, `predict` or `closed_loop`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `mode`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Mode::Auto),
            "train" => Ok(Mode::Train),
            "predict" => Ok(Mode::Predict),
            "closed_loop" => Ok(Mode::ClosedLoop),
            _ => Err(Error::invalid(
                "mode",
                s,
                "auto, train, predict or closed_loop",
            )),
        }
    }

    /// The name as a parameter value.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Auto => "auto",
            Mode::Train => "train",
            Mode::Predict => "predict",
            Mode::ClosedLoop => "closed_loop",
        }
    }
}

/// What the run does when a step sent to the device is never answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnGap {
    /// End the run with an error naming the step (the default).
    Fail,
    /// Go on without the step and mark the result partial (where the schedule allows it).
    Skip,
}

impl OnGap {
    /// Parses `fail` or `skip`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `on_gap`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "fail" => Ok(OnGap::Fail),
            "skip" => Ok(OnGap::Skip),
            _ => Err(Error::invalid("on_gap", s, "fail or skip")),
        }
    }
}

/// Lost step ranges kept one by one in the report; later ones are only counted.
const MAX_LOST_RANGES: usize = 32;

/// How the readout is trained.
#[derive(Debug, Clone)]
enum Trainer {
    /// Rows kept until the readout is solved with [`LstsqBasis`] (the offline solver).
    Lstsq { rows: Vec<f64>, targets: Vec<f64> },
    /// Online recursive least squares in square-root form (constant memory) on features
    /// standardised with the
    /// mean and spread of the rows seen before training starts (the burn-in), so that the
    /// prior `P0 = I / delta` weighs every feature alike.
    Rls(Box<QrRls>, Box<Standardiser>),
}

/// Per-feature mean and standard deviation (Welford), frozen when training starts.
#[derive(Debug, Clone)]
pub struct Standardiser {
    count: usize,
    mean: Vec<f64>,
    m2: Vec<f64>,
    frozen: Option<(Vec<f64>, Vec<f64>)>,
    scratch: Vec<f64>,
}

impl Standardiser {
    fn new(n: usize) -> Self {
        Standardiser {
            count: 0,
            mean: vec![0.0; n],
            m2: vec![0.0; n],
            frozen: None,
            scratch: vec![0.0; n],
        }
    }

    fn observe(&mut self, row: &[f64]) {
        if self.frozen.is_some() {
            return;
        }
        self.count += 1;
        let k = self.count as f64;
        for ((m, q), &x) in self.mean.iter_mut().zip(self.m2.iter_mut()).zip(row) {
            let d = x - *m;
            *m += d / k;
            *q += d * (x - *m);
        }
    }

    /// Freezes the mean and inverse spread (1 for constant or unseen features).
    fn freeze(&mut self) {
        if self.frozen.is_some() {
            return;
        }
        let n = self.count.max(1) as f64;
        let inv: Vec<f64> = self
            .m2
            .iter()
            .map(|q| {
                let sd = (q / n).sqrt();
                if sd > 0.0 && sd.is_finite() {
                    1.0 / sd
                } else {
                    1.0
                }
            })
            .collect();
        let mean = if self.count > 0 {
            self.mean.clone()
        } else {
            vec![0.0; self.mean.len()]
        };
        self.frozen = Some((mean, inv));
    }

    fn apply(&mut self, row: &[f64]) -> &[f64] {
        self.freeze();
        if let Some((mean, inv)) = &self.frozen {
            for (j, v) in self.scratch.iter_mut().enumerate() {
                *v = (row[j] - mean[j]) * inv[j];
            }
        }
        &self.scratch
    }

    /// `readout` (on standardised features) in raw feature units.
    fn unscale(&mut self, mut readout: LinearReadout) -> LinearReadout {
        self.freeze();
        let Some((mean, inv)) = &self.frozen else {
            return readout;
        };
        for c in 0..readout.weights.ncols() {
            let mut shift = 0.0;
            for j in 0..readout.weights.nrows() {
                readout.weights[(j, c)] *= inv[j];
                shift += readout.weights[(j, c)] * mean[j];
            }
            readout.intercept[c] -= shift;
        }
        readout
    }
}

/// What the core asks the node to publish.
#[derive(Debug, Clone)]
pub enum Output {
    Current(CurrentWaveform),
    Prediction(Signal),
}

/// The final figures of a scheduled run.
#[derive(Debug, Clone, Serialize)]
pub struct ReadoutReport {
    pub task: String,
    pub solver: String,
    pub seed: u64,
    pub np: usize,
    pub nv: usize,
    pub theta: f64,
    pub n_features: usize,
    /// narma10: test NRMSE (mean-subtracted), the paper's form and the in-sample NRMSE.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nrmse: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nrmse_paper: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub train_nrmse: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rank: Option<usize>,
    /// lorenz: median and per-trajectory valid prediction time, Lyapunov times.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vpt_lyapunov: Option<f64>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub vpt_each: Vec<f64>,
    pub steps: u64,
    pub predictions: u64,
    pub rejected: u64,
    pub gaps: u64,
    /// Steps whose readout never came and were skipped (`on_gap = skip`), as
    /// `[first, last]` ranges; the score is then over the steps that remain.
    pub partial: bool,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub lost_steps: Vec<[u64; 2]>,
    /// Why the run ended early (a lost step under `on_gap = fail`, a restarted device).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(skip)]
    pub trajectories: Vec<LorenzTrajectory>,
}

/// Per-episode state of the Lorenz schedule.
#[derive(Debug, Clone, Default)]
struct Episode {
    lo: f64,
    scale: f64,
    readout: Option<LinearReadout>,
    rank: usize,
    sigma: [f64; 3],
    vpt_steps: Option<usize>,
    truth: Vec<[f64; 3]>,
    free_run: Vec<[f64; 3]>,
    train_nrmse: [f64; 3],
    /// Set when the free run left the finite range: the rest of the episode is skipped.
    aborted: bool,
}

/// The readout's state machine.
pub struct ReadoutCore {
    cfg: RunConfig,
    task: Task,
    mode: Mode,
    masks: Vec<Mask>,
    features: FeatureKind,
    current_per_input: f64,
    n_features: usize,
    window: u64,
    solver_name: String,
    trainer: Trainer,
    readout: Option<LinearReadout>,
    rank: Option<usize>,
    signals: BTreeMap<u64, Vec<f64>>,
    targets: BTreeMap<u64, Vec<f64>>,
    /// Feature rows whose step still waits for its target or for the readout.
    rows: BTreeMap<u64, Vec<f64>>,
    /// Predictions waiting for their target (narma10 scoring).
    pending_scores: BTreeMap<u64, f64>,
    next_encode: u64,
    next_readout: u64,
    /// Input steps never received (the stream moved past them), so never encoded.
    skipped: std::collections::BTreeSet<u64>,
    last_signal: Option<u64>,
    last_target: Option<u64>,
    /// The prediction fed back as the next input (closed loop).
    feedback: Option<(u64, Vec<f64>)>,
    test_pred: Vec<f64>,
    test_truth: Vec<f64>,
    fit: Vec<(f64, f64)>,
    episode: Episode,
    /// First step of the Lorenz episode whose rescaling is fixed.
    episode_start: Option<u64>,
    episodes_done: Vec<LorenzTrajectory>,
    episode_rank: usize,
    pub status: ReadoutStatus,
    states: ContactStates,
    done: bool,
    on_gap: OnGap,
    /// Test steps that will never be scored (lost readouts or inputs).
    test_lost: usize,
    lost_ranges: Vec<[u64; 2]>,
    failure: Option<String>,
}

impl ReadoutCore {
    /// A core for `task` with the run config `cfg`, solver `lstsq` or `rls` and at most
    /// `window` steps in flight between encoding and readout.
    ///
    /// # Errors
    /// Invalid task settings or solver name.
    pub fn new(
        cfg: &RunConfig,
        task: Task,
        solver: &str,
        rls_delta: f64,
        window: u64,
    ) -> Result<Self> {
        cfg.validate()?;
        let (values, n_masks) = match task {
            Task::Narma10 => (MaskValues::ZeroOne, 1),
            Task::Lorenz => (MaskValues::PlusMinusOne, 3),
        };
        let masks = (0..n_masks as u64)
            .map(|s| Mask::random(cfg.np, cfg.nv, values, cfg.seed, s))
            .collect::<Result<Vec<_>>>()?;
        let features = cfg.features()?;
        let n_features = features.count(cfg.np, cfg.nv);
        let trainer = match solver {
            "lstsq" => Trainer::Lstsq {
                rows: Vec::new(),
                targets: Vec::new(),
            },
            "rls" => {
                if task == Task::Lorenz {
                    return Err(Error::invalid("solver", solver, "lstsq for task lorenz"));
                }
                Trainer::Rls(
                    Box::new(QrRls::new(n_features, task.dims(), rls_delta, 1.0)?),
                    Box::new(Standardiser::new(n_features)),
                )
            }
            _ => return Err(Error::invalid("solver", solver, "lstsq or rls")),
        };
        if window == 0 {
            return Err(Error::invalid("window", window, "at least 1 step"));
        }
        Ok(ReadoutCore {
            cfg: cfg.clone(),
            task,
            mode: Mode::Auto,
            masks,
            features,
            current_per_input: cfg.current_per_input(),
            n_features,
            window,
            solver_name: solver.to_string(),
            trainer,
            readout: None,
            rank: None,
            signals: BTreeMap::new(),
            targets: BTreeMap::new(),
            rows: BTreeMap::new(),
            pending_scores: BTreeMap::new(),
            next_encode: 0,
            next_readout: 0,
            skipped: Default::default(),
            last_signal: None,
            last_target: None,
            feedback: None,
            test_pred: Vec::new(),
            test_truth: Vec::new(),
            fit: Vec::new(),
            episode: Episode::default(),
            episode_start: None,
            episodes_done: Vec::new(),
            episode_rank: 0,
            status: ReadoutStatus {
                mode: "auto".into(),
                nrmse: f64::NAN,
                vpt: f64::NAN,
                ..Default::default()
            },
            states: ContactStates::new(cfg.np),
            done: false,
            on_gap: OnGap::Fail,
            test_lost: 0,
            lost_ranges: Vec::new(),
            failure: None,
        })
    }

    /// Steps of one scheduled run (narma10) or one episode (lorenz).
    fn period(&self) -> u64 {
        match self.task {
            Task::Narma10 => (self.cfg.burn_in + self.cfg.train + self.cfg.test) as u64,
            Task::Lorenz => lorenz::EPISODE_STEPS as u64,
        }
    }

    /// Steps of the whole schedule.
    pub fn total_steps(&self) -> u64 {
        match self.task {
            Task::Narma10 => self.period(),
            Task::Lorenz => self.period() * self.cfg.lorenz_trajectories as u64,
        }
    }

    /// Whether the schedule has finished.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The flow-control credit: a source may publish input steps below this. It keeps at
    /// most `window` samples in flight (so no reliable writer overwrites an unread one) and
    /// at most the lookahead the schedule needs buffered here (the Lorenz rescaling reads
    /// an episode's whole teacher window before the first step is encoded).
    pub fn accept_until(&self) -> u64 {
        let lookahead = match self.task {
            Task::Narma10 => self.window,
            Task::Lorenz => self.window + lorenz::TEACHER_STEPS as u64 + 1,
        };
        let next_signal = self.last_signal.map_or(0, |l| l + 1);
        (self.next_encode + lookahead).min(next_signal + self.window)
    }

    /// Ends the run now (a step budget ran out): scores what there is and reports done.
    pub fn finish(&mut self) {
        if !self.test_truth.is_empty() {
            self.status.nrmse =
                metrics::nrmse(&self.test_pred, &self.test_truth).unwrap_or(f64::NAN);
        }
        self.done = true;
        self.status.done = true;
    }

    /// Sets what a lost step does.
    pub fn set_on_gap(&mut self, on_gap: OnGap) {
        self.on_gap = on_gap;
    }

    /// The oldest step sent to the device and not answered yet.
    pub fn awaited(&self) -> Option<u64> {
        (self.next_readout < self.next_encode).then_some(self.next_readout)
    }

    /// Ends the run now with `reason` (reported in the status and the final JSON).
    pub fn fail(&mut self, reason: String) {
        if self.failure.is_none() {
            self.status.last_rejection.clone_from(&reason);
            self.failure = Some(reason);
        }
        self.done = true;
        self.status.done = true;
    }

    /// Why the run failed, if it did.
    pub fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    /// Whether the schedule can go on without step `n`'s readout: not in a free run, whose
    /// next input is the prediction of this step.
    fn can_skip(&self, n: u64) -> bool {
        match (self.task, self.mode) {
            (_, Mode::ClosedLoop) => false,
            (Task::Lorenz, Mode::Auto) => (n % self.period()) < lorenz::TEACHER_STEPS as u64,
            _ => true,
        }
    }

    /// The readouts of steps `from..to` (sent, before `next_encode`) will not come: `why`
    /// says how that was found. Counted as gaps; under [`OnGap::Fail`], or where the schedule
    /// cannot go on without them, the run fails; otherwise it goes on, partial.
    pub fn lose_readouts(&mut self, from: u64, to: u64, why: &str) -> Result<Vec<Output>> {
        let to = to.min(self.next_encode);
        if from >= to || from < self.next_readout {
            return Ok(Vec::new());
        }
        self.status.gaps += to - from;
        let what = if to - from == 1 {
            format!("step {from}")
        } else {
            format!("steps {from}..={}", to - 1)
        };
        if self.on_gap == OnGap::Fail {
            self.fail(format!(
                "{what}: no readout ({why}); the run fails (on_gap:=skip goes on without it and marks the result partial)"
            ));
            return Ok(Vec::new());
        }
        if let Some(n) = (from..to).find(|&n| !self.can_skip(n)) {
            self.fail(format!(
                "{what}: no readout ({why}); step {n} feeds the closed loop, which cannot skip a step"
            ));
            return Ok(Vec::new());
        }
        eprintln!("[reservoir_readout] gap: {what} skipped ({why})");
        self.status.last_rejection = format!("gap: {what} skipped ({why})");
        self.record_lost(from, to);
        self.next_readout = to;
        self.pump()
    }

    /// Books steps `from..to` as never scored: their targets are dropped and the test
    /// count shrinks.
    fn record_lost(&mut self, from: u64, to: u64) {
        for n in from..to {
            self.targets.remove(&n);
        }
        if self.task == Task::Narma10 && self.mode == Mode::Auto {
            let lo = (self.cfg.burn_in + self.cfg.train) as u64;
            let hi = lo + self.cfg.test as u64;
            let (a, b) = (from.max(lo), to.min(hi));
            if a < b {
                self.test_lost += (b - a) as usize;
            }
        }
        let full = self.lost_ranges.len() >= MAX_LOST_RANGES;
        match self.lost_ranges.last_mut() {
            Some(r) if r[1] + 1 == from => r[1] = to - 1,
            _ if !full => self.lost_ranges.push([from, to - 1]),
            _ => {}
        }
        self.score_narma();
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Switches the mode (a parameter change while running).
    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
        self.status.mode = mode.name().into();
    }

    fn reject(&mut self, reason: String) {
        eprintln!("[reservoir_readout] rejected: {reason}");
        self.status.rejected += 1;
        self.status.last_rejection = reason;
    }

    fn check_signal(&mut self, what: &str, msg: &Signal, last: Option<u64>) -> bool {
        if msg.values.len() != self.task.dims() {
            self.reject(format!(
                "{what} step {}: {} values, expected {}",
                msg.step,
                msg.values.len(),
                self.task.dims()
            ));
            return false;
        }
        if let Some(i) = msg.values.iter().position(|v| !v.is_finite()) {
            self.reject(format!(
                "{what} step {}: values[{i}] = {} is not finite",
                msg.step, msg.values[i]
            ));
            return false;
        }
        if let Some(l) = last
            && msg.step <= l
        {
            self.reject(format!(
                "{what} step {} repeated or out of order (after {l})",
                msg.step
            ));
            return false;
        }
        if let Some(l) = last
            && msg.step > l + 1
        {
            self.status.gaps += msg.step - l - 1;
        }
        true
    }

    /// An input sample arrived.
    pub fn on_signal(&mut self, msg: &Signal) -> Result<Vec<Output>> {
        if !self.check_signal("signal", msg, self.last_signal) {
            return Ok(Vec::new());
        }
        self.last_signal = Some(msg.step);
        self.status.signals += 1;
        self.signals.insert(msg.step, msg.values.clone());
        self.pump()
    }

    /// A target sample arrived.
    pub fn on_target(&mut self, msg: &Signal) -> Result<Vec<Output>> {
        if !self.check_signal("target", msg, self.last_target) {
            return Ok(Vec::new());
        }
        self.last_target = Some(msg.step);
        self.targets.insert(msg.step, msg.values.clone());
        self.pump()
    }

    /// A device readout arrived.
    pub fn on_readout(&mut self, msg: &ContactReadout) -> Result<Vec<Output>> {
        if self.failure.is_some() {
            return Ok(Vec::new());
        }
        let n = self.cfg.np * self.cfg.nv;
        if msg.contacts as usize != self.cfg.np
            || msg.m_x.len() != n
            || msg.m_y.len() != n
            || msg.m_z.len() != n
        {
            self.reject(format!(
                "readout step {}: contacts {} with {}/{}/{} values, expected {} contacts x {} slots",
                msg.step,
                msg.contacts,
                msg.m_x.len(),
                msg.m_y.len(),
                msg.m_z.len(),
                self.cfg.np,
                self.cfg.nv
            ));
            return Ok(Vec::new());
        }
        if msg.step < self.next_readout {
            self.reject(format!(
                "readout step {} repeated or out of order (expected {})",
                msg.step, self.next_readout
            ));
            return Ok(Vec::new());
        }
        if msg.step >= self.next_encode {
            self.reject(format!(
                "readout step {} was never sent to the device",
                msg.step
            ));
            return Ok(Vec::new());
        }
        // Steps before this one that were sent and not answered are lost (a reliable
        // stream that moved on will not deliver them); inputs that never came were counted
        // as gaps when the signal stream moved past them.
        let mut lost: Vec<u64> = Vec::new();
        for s in self.next_readout..msg.step {
            if !self.skipped.remove(&s) {
                lost.push(s);
            }
        }
        let mut early = Vec::new();
        for s in lost {
            let r = self.lose_readouts(
                s,
                s + 1,
                &format!("readout step {} arrived first", msg.step),
            )?;
            early.extend(r);
            if self.failure.is_some() {
                return Ok(early);
            }
        }
        self.next_readout = msg.step + 1;
        self.status.received += 1;
        self.states.mx.clone_from(&msg.m_x);
        self.states.my.clone_from(&msg.m_y);
        self.states.mz.clone_from(&msg.m_z);
        let mut row = vec![0.0; self.n_features];
        self.features.extract(&self.states, &mut row)?;
        self.rows.insert(msg.step, row);
        early.extend(self.pump()?);
        Ok(early)
    }

    /// Advances encoding and readout processing as far as the data allow.
    fn pump(&mut self) -> Result<Vec<Output>> {
        let mut out = Vec::new();
        loop {
            let a = self.process_rows(&mut out)?;
            let b = self.encode(&mut out)?;
            if !a && !b {
                break;
            }
        }
        Ok(out)
    }

    /// Whether step `n`'s input is the previous prediction.
    fn feeds_back(&self, n: u64) -> bool {
        match self.mode {
            Mode::ClosedLoop => true,
            Mode::Auto => {
                self.task == Task::Lorenz && (n % self.period()) > lorenz::TEACHER_STEPS as u64
            }
            _ => false,
        }
    }

    /// The input of step `n`, if it is known yet.
    fn input_for(&mut self, n: u64) -> Option<(Vec<f64>, bool)> {
        if self.feeds_back(n) {
            let (s, v) = self.feedback.as_ref()?;
            if *s + 1 != n {
                return None;
            }
            return Some((v.clone(), true));
        }
        self.signals.get(&n).map(|v| (v.clone(), false))
    }

    fn encode(&mut self, out: &mut Vec<Output>) -> Result<bool> {
        let mut progressed = false;
        while !self.done && self.next_encode - self.next_readout < self.window {
            let n = self.next_encode;
            if self.mode == Mode::Auto && n >= self.total_steps() {
                break;
            }
            if self.task == Task::Lorenz && self.mode == Mode::Auto {
                let local = n % self.period();
                // A new episode starts once the previous one is scored and its teacher
                // window has arrived.
                let episode = (n / self.period()) as usize;
                if local == 0 && (self.episodes_done.len() < episode || !self.start_episode(n)) {
                    break;
                }
                if self.episode.aborted {
                    // Skip the rest of an episode whose free run diverged.
                    self.next_encode = n - local + self.period();
                    self.next_readout = self.next_encode;
                    self.targets = self.targets.split_off(&self.next_encode);
                    self.signals = self.signals.split_off(&self.next_encode);
                    self.finish_episode();
                    progressed = true;
                    continue;
                }
            }
            let Some((values, _fed_back)) = self.input_for(n) else {
                // A step the signal stream moved past will not come: skip it (the gap was
                // counted on arrival) instead of waiting forever.
                let later = self.signals.range(n + 1..).next().map(|(k, _)| *k);
                match later {
                    Some(k) if !self.feeds_back(n) => {
                        self.skipped.extend(n..k);
                        self.record_lost(n, k);
                        self.next_encode = k;
                        progressed = true;
                        continue;
                    }
                    _ => break,
                }
            };

            let np = self.cfg.np;
            let nv = self.cfg.nv;
            let mut j = vec![0.0; np * nv];
            let (lo, scale) = if self.task == Task::Lorenz {
                (self.episode.lo, self.episode.scale)
            } else {
                (0.0, 1.0)
            };
            for k in 0..nv {
                for i in 0..np {
                    let m: f64 = self
                        .masks
                        .iter()
                        .zip(&values)
                        .map(|(mask, u)| mask.get(k, i) * u)
                        .sum();
                    let u_tilde = if self.task == Task::Lorenz {
                        (m - lo) * scale
                    } else {
                        m
                    };
                    j[k * np + i] = u_tilde * self.current_per_input;
                }
            }
            let reset =
                self.task == Task::Lorenz && self.mode == Mode::Auto && n % self.period() == 0;
            out.push(Output::Current(CurrentWaveform {
                header: Header::now("reservoir_readout"),
                step: n,
                reset,
                slot_duration: self.cfg.theta,
                contacts: np as u32,
                current_density: j,
            }));
            self.signals.remove(&n);
            self.next_encode += 1;
            self.status.encoded += 1;
            progressed = true;
        }
        Ok(progressed)
    }

    /// Fixes the Lorenz rescaling of the episode starting at `n` from its teacher window;
    /// false while that window has not fully arrived.
    fn start_episode(&mut self, n: u64) -> bool {
        if self.episode_start == Some(n) {
            return true;
        }
        let end = n + lorenz::TEACHER_STEPS as u64;
        if !(n..=end).all(|s| self.signals.contains_key(&s)) {
            return false;
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in n..=end {
            let a = &self.signals[&s];
            for k in 0..self.cfg.nv {
                for i in 0..self.cfg.np {
                    let v: f64 = self.masks.iter().zip(a).map(|(m, u)| m.get(k, i) * u).sum();
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
        let scale = if hi > lo { 0.5 / (hi - lo) } else { 0.0 };
        self.episode = Episode {
            lo,
            scale,
            ..Default::default()
        };
        self.episode_start = Some(n);
        if let Trainer::Lstsq { rows, targets } = &mut self.trainer {
            rows.clear();
            targets.clear();
        }
        true
    }

    fn process_rows(&mut self, out: &mut Vec<Output>) -> Result<bool> {
        let mut progressed = false;
        while let Some((&n, _)) = self.rows.iter().next() {
            let used = match (self.task, self.mode) {
                (Task::Narma10, Mode::Auto) => self.narma_row(n, out)?,
                (Task::Lorenz, Mode::Auto) => self.lorenz_row(n, out)?,
                (_, Mode::Train) => self.train_row(n)?,
                (_, Mode::Predict) | (_, Mode::ClosedLoop) => self.predict_row(n, out)?,
            };
            if !used {
                break;
            }
            self.rows.remove(&n);
            progressed = true;
        }
        Ok(progressed)
    }

    /// Trains on row `n` once its target is there; false while waiting.
    fn train_row(&mut self, n: u64) -> Result<bool> {
        let Some(y) = self.targets.remove(&n) else {
            return Ok(false);
        };
        let row = &self.rows[&n];
        match &mut self.trainer {
            Trainer::Lstsq { rows, targets } => {
                rows.extend_from_slice(row);
                targets.extend_from_slice(&y);
            }
            Trainer::Rls(rls, scale) => rls.update(scale.apply(row), &y)?,
        }
        self.readout = None;
        self.status.trained += 1;
        Ok(true)
    }

    fn solve(&mut self) -> Result<()> {
        if self.readout.is_some() {
            return Ok(());
        }
        let dims = self.task.dims();
        let readout = match &mut self.trainer {
            Trainer::Lstsq { rows, targets } => {
                let t = rows.len() / self.n_features;
                let x = DMatrix::from_row_slice(t, self.n_features, rows);
                let y = DMatrix::from_row_slice(t, dims, targets);
                let basis = LstsqBasis::new(&x, self.cfg.rcond)?;
                self.rank = Some(basis.rank());
                let r = basis.solve(&y)?;
                let fit = r.predict(&x)?;
                self.fit = (0..t).map(|i| (fit[(i, 0)], y[(i, 0)])).collect();
                r
            }
            Trainer::Rls(rls, scale) => scale.unscale(rls.readout_truncated(self.cfg.rcond)?),
        };
        self.readout = Some(readout);
        Ok(())
    }

    fn predict_one(&mut self, n: u64, out: &mut Vec<Output>) -> Result<Vec<f64>> {
        self.solve()?;
        let dims = self.task.dims();
        let mut pred = vec![0.0; dims];
        if let Some(r) = &self.readout {
            r.predict_row(&self.rows[&n], &mut pred)?;
        }
        out.push(Output::Prediction(Signal {
            header: Header::now("reservoir_readout"),
            step: n,
            values: pred.clone(),
        }));
        self.status.predicted += 1;
        Ok(pred)
    }

    /// Manual predict / closed-loop modes.
    fn predict_row(&mut self, n: u64, out: &mut Vec<Output>) -> Result<bool> {
        let pred = self.predict_one(n, out)?;
        if self.mode == Mode::ClosedLoop {
            self.feedback = Some((n, pred.iter().map(|v| v.clamp(-1e3, 1e3)).collect()));
        }
        Ok(true)
    }

    fn narma_row(&mut self, n: u64, out: &mut Vec<Output>) -> Result<bool> {
        let (b, tr, te) = (
            self.cfg.burn_in as u64,
            self.cfg.train as u64,
            self.cfg.test as u64,
        );
        if n < b {
            if let Trainer::Rls(_, scale) = &mut self.trainer {
                scale.observe(&self.rows[&n]);
            }
            self.targets.remove(&n);
            return Ok(true);
        }
        if n < b + tr {
            return self.train_row(n);
        }
        if n < b + tr + te {
            let pred = self.predict_one(n, out)?;
            self.pending_scores.insert(n, pred[0]);
        }
        self.score_narma();
        Ok(true)
    }

    fn score_narma(&mut self) {
        while let Some((&n, &p)) = self.pending_scores.iter().next() {
            let Some(y) = self.targets.remove(&n) else {
                break;
            };
            self.pending_scores.remove(&n);
            self.test_pred.push(p);
            self.test_truth.push(y[0]);
        }
        if self.test_truth.len() + self.test_lost >= self.cfg.test {
            self.status.nrmse =
                metrics::nrmse(&self.test_pred, &self.test_truth).unwrap_or(f64::NAN);
            self.done = true;
            self.status.done = true;
        }
    }

    fn lorenz_row(&mut self, n: u64, out: &mut Vec<Output>) -> Result<bool> {
        let local = (n % self.period()) as usize;
        let (relax, teacher) = (lorenz::RELAX_STEPS, lorenz::TEACHER_STEPS);
        if local < relax {
            self.targets.remove(&n);
            return Ok(true);
        }
        if local < teacher {
            return self.train_row(n);
        }
        let Some(truth) = self.targets.get(&n).cloned() else {
            return Ok(false);
        };
        self.targets.remove(&n);
        if local == teacher {
            self.solve_episode()?;
        }
        let pred = self.predict_one(n, out)?;
        let k = local - teacher + 1;
        let ep = &mut self.episode;
        let p3 = [pred[0], pred[1], pred[2]];
        if !p3.iter().all(|v| v.is_finite()) {
            ep.vpt_steps.get_or_insert(k);
            ep.aborted = true;
            return Ok(true);
        }
        ep.free_run.push(p3);
        ep.truth.push([truth[0], truth[1], truth[2]]);
        let err = ((0..3)
            .map(|v| ((p3[v] - truth[v]) / ep.sigma[v]).powi(2))
            .sum::<f64>()
            / 3.0)
            .sqrt();
        if err > self.cfg.lorenz_threshold && ep.vpt_steps.is_none() {
            ep.vpt_steps = Some(k);
        }
        if local + 1 < self.period() as usize {
            self.feedback = Some((n, p3.iter().map(|v| v.clamp(-1e3, 1e3)).collect()));
        } else {
            self.finish_episode();
        }
        Ok(true)
    }

    fn solve_episode(&mut self) -> Result<()> {
        let Trainer::Lstsq { rows, targets } = &self.trainer else {
            return Err(Error::invalid("solver", "rls", "lstsq for task lorenz"));
        };
        let t = rows.len() / self.n_features;
        let x = DMatrix::from_row_slice(t, self.n_features, rows);
        let y = DMatrix::from_row_slice(t, 3, targets);
        let (readout, rank) = lorenz_readout(&x, &y, &self.cfg)?;
        let fit = readout.predict(&x)?;
        for v in 0..3 {
            let col: Vec<f64> = y.column(v).iter().copied().collect();
            let mean = col.iter().sum::<f64>() / col.len() as f64;
            self.episode.sigma[v] =
                (col.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / col.len() as f64).sqrt();
            let pred: Vec<f64> = fit.column(v).iter().copied().collect();
            self.episode.train_nrmse[v] = metrics::nrmse(&pred, &col).unwrap_or(f64::NAN);
        }
        self.episode.readout = Some(readout.clone());
        self.episode.rank = rank;
        self.episode_rank = rank;
        self.readout = Some(readout);
        Ok(())
    }

    fn finish_episode(&mut self) {
        let ep = std::mem::take(&mut self.episode);
        let steps = ep.vpt_steps.unwrap_or(lorenz::PREDICT_STEPS);
        self.episodes_done.push(LorenzTrajectory {
            vpt_lyapunov: steps as f64 * lorenz::DT * LAMBDA_MAX,
            truth: ep.truth,
            free_run: ep.free_run,
            train_nrmse: ep.train_nrmse,
        });
        self.readout = None;
        self.feedback = None;
        if self.episodes_done.len() == self.cfg.lorenz_trajectories {
            self.status.vpt = median(self.episodes_done.iter().map(|t| t.vpt_lyapunov).collect());
            self.done = true;
            self.status.done = true;
        }
    }

    /// The figures of the finished (or current) run.
    pub fn report(&self) -> ReadoutReport {
        let narma = self.task == Task::Narma10;
        let fit_pred: Vec<f64> = self.fit.iter().map(|f| f.0).collect();
        let fit_truth: Vec<f64> = self.fit.iter().map(|f| f.1).collect();
        ReadoutReport {
            task: match self.task {
                Task::Narma10 => "narma10".into(),
                Task::Lorenz => "lorenz".into(),
            },
            solver: self.solver_name.clone(),
            seed: self.cfg.seed,
            np: self.cfg.np,
            nv: self.cfg.nv,
            theta: self.cfg.theta,
            n_features: self.n_features,
            nrmse: narma.then_some(self.status.nrmse),
            nrmse_paper: (narma && !self.test_truth.is_empty()).then(|| {
                metrics::nrmse_paper(&self.test_pred, &self.test_truth).unwrap_or(f64::NAN)
            }),
            train_nrmse: (narma && !self.fit.is_empty())
                .then(|| metrics::nrmse(&fit_pred, &fit_truth).unwrap_or(f64::NAN)),
            rank: if narma {
                self.rank
            } else {
                Some(self.episode_rank)
            },
            vpt_lyapunov: (!narma).then_some(self.status.vpt),
            vpt_each: self.episodes_done.iter().map(|t| t.vpt_lyapunov).collect(),
            steps: self.status.received,
            predictions: self.status.predicted,
            rejected: self.status.rejected,
            gaps: self.status.gaps,
            partial: !self.lost_ranges.is_empty(),
            lost_steps: self.lost_ranges.clone(),
            error: self.failure.clone(),
            trajectories: self.episodes_done.clone(),
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::source_node::task_series;
    use crate::tasks::experiment::{build_device, run_narma10};

    /// Runs the core against an in-process device, messages in the order a graph delivers
    /// them (all signals and targets first, then each readout as it comes back).
    /// The device's answer to step `step`: m at every contact after it.
    fn readout_of(step: u64, states: &ContactStates) -> ContactReadout {
        ContactReadout {
            step,
            contacts: states.n_contacts as u32,
            m_x: states.mx.clone(),
            m_y: states.my.clone(),
            m_z: states.mz.clone(),
            ..Default::default()
        }
    }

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

    fn drive_core(cfg: &RunConfig, task: Task, solver: &str) -> ReadoutCore {
        let (mut device, _) = build_device(cfg).unwrap();
        let mut core = ReadoutCore::new(cfg, task, solver, 1e-20, 64).unwrap();
        let name = if task == Task::Narma10 {
            "narma10"
        } else {
            "lorenz"
        };
        let series = task_series(cfg, name, 0).unwrap();
        let mut queue = feed_series(&mut core, &series);
        let mut states = ContactStates::new(cfg.np);
        while let Some(o) = queue.pop_front() {
            if let Output::Current(c) = o {
                if c.reset {
                    device.reset();
                }
                device.process(&c.current_density, &mut states).unwrap();
                let r = readout_of(c.step, &states);
                queue.extend(core.on_readout(&r).unwrap());
            }
        }
        core
    }

    /// Like [`drive_core`] for narma10, with the device's answers to the steps in `drop`
    /// lost: the next readout reveals the loss (even steps in `drop`), or the node's deadline
    /// does (`lose_readouts` at once, odd ones).
    fn drive_core_losing(cfg: &RunConfig, on_gap: OnGap, drop: &[u64]) -> ReadoutCore {
        let (mut device, _) = build_device(cfg).unwrap();
        let mut core = ReadoutCore::new(cfg, Task::Narma10, "lstsq", 1e-20, 64).unwrap();
        core.set_on_gap(on_gap);
        let series = task_series(cfg, "narma10", 0).unwrap();
        let mut queue = feed_series(&mut core, &series);
        let mut states = ContactStates::new(cfg.np);
        while let Some(o) = queue.pop_front() {
            let Output::Current(c) = o else { continue };
            device.process(&c.current_density, &mut states).unwrap();
            if drop.contains(&c.step) {
                if c.step % 2 == 1 {
                    queue.extend(core.lose_readouts(c.step, c.step + 1, "deadline").unwrap());
                }
                continue;
            }
            let r = readout_of(c.step, &states);
            queue.extend(core.on_readout(&r).unwrap());
        }
        core
    }

    #[test]
    fn a_lost_readout_fails_the_run_unless_skipping_is_asked_for() {
        let cfg = small();
        let core = drive_core_losing(&cfg, OnGap::Fail, &[700]);
        assert!(core.is_done(), "a failed run ends, it does not wait");
        let e = core.failure().unwrap();
        assert!(e.contains("step 700") && e.contains("on_gap"), "{e}");
        assert_eq!(core.report().error.as_deref(), Some(e));

        // Two test steps lost (one seen by the next readout, one by the deadline) and one
        // training step: the run ends, scored over the test steps that remain.
        let core = drive_core_losing(&cfg, OnGap::Skip, &[100, 700, 801]);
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
        let mut core = ReadoutCore::new(&cfg, Task::Narma10, "lstsq", 1e-20, 8).unwrap();
        core.set_on_gap(OnGap::Skip);
        core.set_mode(Mode::ClosedLoop);
        core.next_encode = 3;
        core.lose_readouts(0, 1, "deadline").unwrap();
        assert!(core.failure().unwrap().contains("closed loop"));
    }

    fn small() -> RunConfig {
        RunConfig {
            burn_in: 50,
            train: 600,
            test: 300,
            ..Default::default()
        }
    }

    #[test]
    fn streamed_narma10_equals_the_offline_run() {
        let cfg = small();
        let offline = run_narma10(&cfg).unwrap();
        let core = drive_core(&cfg, Task::Narma10, "lstsq");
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

    #[test]
    fn rls_is_close_to_the_offline_solver() {
        let cfg = small();
        let offline = run_narma10(&cfg).unwrap();
        let live = drive_core(&cfg, Task::Narma10, "rls")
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
        };
        let offline = crate::tasks::lorenz::run_lorenz(&cfg).unwrap();
        let core = drive_core(&cfg, Task::Lorenz, "lstsq");
        assert!(core.is_done());
        let r = core.report();
        assert_eq!(
            r.vpt_each, offline.vpt_each,
            "live {:?} offline {:?}",
            r.vpt_each, offline.vpt_each
        );
    }
}
