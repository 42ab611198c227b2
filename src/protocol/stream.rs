//! The streaming protocol as a state machine: input steps and targets in, device states in
//! (in any order the transport allows), currents for the device and predictions out.
//! It encodes each step once its input is known (the data, or the previous prediction in a
//! closed loop), turns each device state into a feature row, trains while targets arrive,
//! solves, predicts and scores, following the [`Schedule`] in `mode = auto`.
//!
//! `mode = train | predict | closed_loop` overrides the schedule while running.

use crate::config::{ReadoutSolver, RunConfig, ValidConfig};
use crate::device::ContactStates;
use crate::linalg::LinearReadout;
use crate::protocol::data::{Mode, OnGap, Output, ReadoutReport, Status, Task};
use crate::protocol::schedule::{Phase, Schedule, TEACHER_STEPS};
use crate::protocol::scoring::{self, FreeRun, FreeRunStep, LorenzTrajectory};
use crate::protocol::trainer::{
    Batch, BatchFit, Lstsq, PartialFit, Rls, StandardisedRidge, few_rows_warning,
};
use crate::reservoir::encoder::{Encoder, InputScale};
use crate::reservoir::features::FeatureKind;
use crate::reservoir::mask::MaskValues;
use crate::tasks::metrics;
use crate::{Error, Result};
use std::collections::{BTreeMap, BTreeSet};

/// Lost step ranges kept one by one in the report; later ones are only counted.
const MAX_LOST_RANGES: usize = 32;

/// Width of the range the Lorenz input is scaled onto.
pub const LORENZ_INPUT_WIDTH: f64 = 0.5;

/// The encoder of `task`: one {0,1} mask (NARMA10) or three {-1,1} masks (Lorenz) from
/// `cfg.seed`.
///
/// # Errors
/// Invalid mask sizes.
pub(crate) fn task_encoder(cfg: &RunConfig, values: MaskValues, n_masks: usize) -> Result<Encoder> {
    Encoder::seeded(
        cfg.np,
        cfg.nv,
        values,
        cfg.seed,
        n_masks,
        cfg.current_per_input(),
    )
}

/// Per-episode state of the Lorenz schedule.
#[derive(Debug, Clone, Default)]
struct Episode {
    scale: Option<InputScale>,
    run: FreeRun,
    train_nrmse: [f64; 3],
    /// Set when the free run left the finite range: the rest of the episode is skipped.
    aborted: bool,
}

/// The protocol's state machine.
pub struct Protocol {
    cfg: RunConfig,
    task: Task,
    mode: Mode,
    schedule: Schedule,
    encoder: Encoder,
    features: FeatureKind,
    n_features: usize,
    window: u64,
    solver: ReadoutSolver,
    trainer: Box<dyn PartialFit + Send>,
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
    skipped: BTreeSet<u64>,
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
    /// Running counts; drivers may add the gaps and rejections they find themselves.
    pub status: Status,
    states: ContactStates,
    on_gap: OnGap,
    /// Test steps that will never be scored (lost readouts or inputs).
    test_lost: usize,
    lost_ranges: Vec<[u64; 2]>,
    failure: Option<String>,
    /// Whether a fit on fewer rows than features is warned about here.
    fit_warnings: bool,
    /// Whether the batch readout of the test phase is fitted on its own thread while the
    /// device streams on ([`Protocol::fit_in_background`]).
    background_fit: bool,
    /// The batch fit in progress on its own thread.
    fitting: Option<std::thread::JoinHandle<Result<BatchFit>>>,
}

impl Protocol {
    /// A protocol for `task` with the run config `cfg`, solver `lstsq` or `rls` and at most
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
        let (encoder, schedule) = match task {
            Task::Narma10 => (
                task_encoder(cfg, MaskValues::ZeroOne, 1)?,
                Schedule::blocks(cfg),
            ),
            Task::Lorenz => (
                task_encoder(cfg, MaskValues::PlusMinusOne, 3)?,
                Schedule::episodes(cfg),
            ),
        };
        let features = cfg.readout;
        let n_features = features.count(cfg.np, cfg.nv);
        let trainer: Box<dyn PartialFit + Send> = match solver {
            ReadoutSolver::Lstsq => Box::new(Batch::new(
                std::sync::Arc::new(Lstsq { rcond: cfg.rcond }),
                n_features,
                task.dims(),
            )),
            ReadoutSolver::Rls => {
                if task == Task::Lorenz {
                    return Err(Error::invalid("solver", solver, "lstsq for task lorenz"));
                }
                Box::new(Rls::new(n_features, task.dims(), rls_delta, cfg.rcond)?)
            }
        };
        if window == 0 {
            return Err(Error::invalid("window", window, "at least 1 step"));
        }
        Ok(Protocol {
            cfg: (**cfg).clone(),
            task,
            mode: Mode::Auto,
            schedule,
            encoder,
            features,
            n_features,
            window,
            solver,
            trainer,
            readout: None,
            rank: None,
            signals: BTreeMap::new(),
            targets: BTreeMap::new(),
            rows: BTreeMap::new(),
            pending_scores: BTreeMap::new(),
            next_encode: 0,
            next_readout: 0,
            skipped: BTreeSet::new(),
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
            status: Status {
                mode: "auto".into(),
                nrmse: f64::NAN,
                vpt: f64::NAN,
                ..Default::default()
            },
            states: ContactStates::new(cfg.np),
            on_gap: OnGap::Fail,
            test_lost: 0,
            lost_ranges: Vec::new(),
            failure: None,
            fit_warnings: true,
            background_fit: false,
            fitting: None,
        })
    }

    /// The scored test steps so far (blocks): predictions and targets, in step order.
    pub(crate) fn test_scores(&self) -> (&[f64], &[f64]) {
        (&self.test_pred, &self.test_truth)
    }

    /// The input encoder.
    pub fn encoder(&self) -> &Encoder {
        &self.encoder
    }

    /// The run config.
    pub fn config(&self) -> &RunConfig {
        &self.cfg
    }

    /// Steps of the whole schedule.
    pub fn total_steps(&self) -> u64 {
        self.schedule.total_steps()
    }

    /// Whether the schedule has finished.
    pub fn is_done(&self) -> bool {
        self.status.done
    }

    /// The flow-control credit: a source may publish input steps below this. It keeps at
    /// most `window` samples in flight (so no reliable writer overwrites an unread one) and
    /// at most the lookahead the schedule needs buffered here (the Lorenz rescaling reads
    /// an episode's whole teacher window before the first step is encoded).
    pub fn accept_until(&self) -> u64 {
        let lookahead = match self.task {
            Task::Narma10 => self.window,
            Task::Lorenz => self.window + TEACHER_STEPS as u64 + 1,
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
        if !self.status.done && self.status.nrmse > 1.0 {
            crate::progress::notice(&format!(
                "warning: {} test NRMSE {:.4} > 1: the readout predicts worse than the \
                 target's mean would",
                self.task.name(),
                self.status.nrmse
            ));
        }
        self.status.done = true;
    }

    /// Leaves the warning about a fit on fewer rows than features to another protocol of
    /// the same run (runs of several Lorenz trajectories, one protocol each, give it once).
    pub fn mute_fit_warnings(&mut self) {
        self.fit_warnings = false;
    }

    /// Fits the test phase's batch readout on its own thread once training ends: test
    /// rows wait for it while steps are still in flight, so a driver that keeps streaming
    /// (the offline runner) overlaps the fit with the device. The readout and every
    /// figure are the same as with the fit in line.
    pub fn fit_in_background(&mut self) {
        self.background_fit = true;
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
        self.status.done = true;
    }

    /// Why the run failed, if it did.
    pub fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    /// Whether the schedule can go on without step `n`'s readout: not in a free run, whose
    /// next input is the prediction of this step.
    fn can_skip(&self, n: u64) -> bool {
        match self.mode {
            Mode::ClosedLoop => false,
            Mode::Auto => self.schedule.can_skip(n),
            _ => true,
        }
    }

    /// The readouts of steps `from..to` (sent, before `next_encode`) will not come: `why`
    /// says how that was found. Counted as gaps; under [`OnGap::Fail`], or where the schedule
    /// cannot go on without them, the run fails; otherwise it goes on, partial.
    ///
    /// # Errors
    /// Solver failures while catching up.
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
        let gap = format!("gap: {what} skipped ({why})");
        crate::progress::notice(&format!("[reservoir_readout] {gap}"));
        self.status.last_rejection = gap;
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
            let test = self.schedule.test_range();
            let (a, b) = (from.max(test.start as u64), to.min(test.end as u64));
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

    /// Switches the mode (a parameter change while running).
    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
        self.status.mode = mode.name().into();
    }

    fn reject(&mut self, reason: String) {
        crate::progress::notice(&format!("[reservoir_readout] rejected: {reason}"));
        self.status.rejected += 1;
        self.status.last_rejection = reason;
    }

    fn check_signal(&mut self, what: &str, step: u64, values: &[f64], last: Option<u64>) -> bool {
        if values.len() != self.task.dims() {
            self.reject(format!(
                "{what} step {step}: {} values, expected {}",
                values.len(),
                self.task.dims()
            ));
            return false;
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            self.reject(format!(
                "{what} step {step}: values[{i}] = {} is not finite",
                values[i]
            ));
            return false;
        }
        if let Some(l) = last {
            if step <= l {
                self.reject(format!(
                    "{what} step {step} repeated or out of order (after {l})"
                ));
                return false;
            }
            self.status.gaps += step - l - 1;
        }
        true
    }

    /// Input step `step` arrived.
    ///
    /// # Errors
    /// Solver failures while catching up.
    pub fn on_signal(&mut self, step: u64, values: &[f64]) -> Result<Vec<Output>> {
        if !self.check_signal("signal", step, values, self.last_signal) {
            return Ok(Vec::new());
        }
        self.last_signal = Some(step);
        self.status.signals += 1;
        self.signals.insert(step, values.to_vec());
        self.pump()
    }

    /// The target of step `step` arrived.
    ///
    /// # Errors
    /// Solver failures while catching up.
    pub fn on_target(&mut self, step: u64, values: &[f64]) -> Result<Vec<Output>> {
        if !self.check_signal("target", step, values, self.last_target) {
            return Ok(Vec::new());
        }
        self.last_target = Some(step);
        self.targets.insert(step, values.to_vec());
        self.pump()
    }

    /// The device's state after step `step` arrived: m at each contact at the end of each
    /// slot (`[slot][contact]`), from `contacts` contacts.
    ///
    /// # Errors
    /// Feature or solver failures.
    pub fn on_readout(&mut self, step: u64, contacts: u32, m: [&[f64]; 3]) -> Result<Vec<Output>> {
        if self.failure.is_some() {
            return Ok(Vec::new());
        }
        let n = self.cfg.np * self.cfg.nv;
        let [m_x, m_y, m_z] = m;
        if contacts as usize != self.cfg.np || m_x.len() != n || m_y.len() != n || m_z.len() != n {
            self.reject(format!(
                "readout step {step}: contacts {contacts} with {}/{}/{} values, expected {} contacts x {} slots",
                m_x.len(),
                m_y.len(),
                m_z.len(),
                self.cfg.np,
                self.cfg.nv
            ));
            return Ok(Vec::new());
        }
        if step < self.next_readout {
            self.reject(format!(
                "readout step {step} repeated or out of order (expected {})",
                self.next_readout
            ));
            return Ok(Vec::new());
        }
        if step >= self.next_encode {
            self.reject(format!("readout step {step} was never sent to the device"));
            return Ok(Vec::new());
        }
        // Steps before this one that were sent and not answered are lost (a reliable
        // stream that moved on will not deliver them); inputs that never came were counted
        // as gaps when the signal stream moved past them.
        let lost: Vec<u64> = (self.next_readout..step)
            .filter(|s| !self.skipped.remove(s))
            .collect();
        let mut early = Vec::new();
        for s in lost {
            let r = self.lose_readouts(s, s + 1, &format!("readout step {step} arrived first"))?;
            early.extend(r);
            if self.failure.is_some() {
                return Ok(early);
            }
        }
        self.next_readout = step + 1;
        self.status.received += 1;
        for (dst, src) in [
            (&mut self.states.mx, m_x),
            (&mut self.states.my, m_y),
            (&mut self.states.mz, m_z),
        ] {
            dst.clear();
            dst.extend_from_slice(src);
        }
        let mut row = vec![0.0; self.n_features];
        self.features.extract(&self.states, &mut row)?;
        self.rows.insert(step, row);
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
            Mode::Auto => self.schedule.feeds_back(n),
            _ => false,
        }
    }

    /// The input of step `n`, if it is known yet.
    fn input_for(&self, n: u64) -> Option<Vec<f64>> {
        if self.feeds_back(n) {
            let (s, v) = self.feedback.as_ref()?;
            return (*s + 1 == n).then(|| v.clone());
        }
        self.signals.get(&n).cloned()
    }

    fn encode(&mut self, out: &mut Vec<Output>) -> Result<bool> {
        let mut progressed = false;
        let episodes = matches!(self.schedule, Schedule::Episodes { .. });
        while !self.status.done && self.next_encode - self.next_readout < self.window {
            let n = self.next_encode;
            if self.mode == Mode::Auto && n >= self.total_steps() {
                break;
            }
            if episodes && self.mode == Mode::Auto {
                let period = self.schedule.period();
                let local = self.schedule.local(n);
                // A new episode starts once the previous one is scored and its teacher
                // window has arrived.
                let episode = (n / period) as usize;
                if local == 0 && (self.episodes_done.len() < episode || !self.start_episode(n)) {
                    break;
                }
                if self.episode.aborted {
                    // Skip the rest of an episode whose free run diverged.
                    self.next_encode = n - local + period;
                    self.next_readout = self.next_encode;
                    self.targets = self.targets.split_off(&self.next_encode);
                    self.signals = self.signals.split_off(&self.next_encode);
                    self.finish_episode();
                    progressed = true;
                    continue;
                }
            }
            let Some(values) = self.input_for(n) else {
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
            let scale = match self.task {
                Task::Lorenz => self.episode.scale.unwrap_or(InputScale {
                    lo: 0.0,
                    scale: 0.0,
                }),
                Task::Narma10 => InputScale::IDENTITY,
            };
            let mut current_density = vec![0.0; self.cfg.np * self.cfg.nv];
            self.encoder.encode(&values, scale, &mut current_density)?;
            out.push(Output::Current {
                step: n,
                reset: self.mode == Mode::Auto && self.schedule.resets_at(n),
                current_density,
            });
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
        let end = n + TEACHER_STEPS as u64;
        if !(n..=end).all(|s| self.signals.contains_key(&s)) {
            return false;
        }
        let window = (n..=end).map(|s| self.signals[&s].as_slice());
        let scale = self.encoder.range_scale(window, LORENZ_INPUT_WIDTH);
        self.episode = Episode {
            scale: Some(scale),
            ..Default::default()
        };
        self.episode_start = Some(n);
        self.trainer.clear();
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
        self.trainer.partial_fit(&self.rows[&n], &y)?;
        self.readout = None;
        self.status.trained += 1;
        Ok(true)
    }

    fn warn_few_rows(&self) {
        let rows = self.trainer.rows().filter(|_| self.fit_warnings);
        if let Some(w) = rows.and_then(|r| few_rows_warning(r, self.n_features, Some("train"))) {
            crate::progress::notice(&w);
        }
    }

    /// Starts the batch fit on its own thread, where [`Protocol::fit_in_background`] asks
    /// for it and none is fitted or running.
    fn start_fit(&mut self) {
        if !self.background_fit || self.readout.is_some() || self.fitting.is_some() {
            return;
        }
        let Some(batch) = self.trainer.as_batch() else {
            return;
        };
        // Where no thread can be had, the readout is fitted in line when first needed.
        let spawned = std::thread::Builder::new()
            .name("readout-fit".into())
            .spawn(batch.fit_job());
        if let Ok(handle) = spawned {
            self.warn_few_rows();
            self.fitting = Some(handle);
        }
    }

    /// Whether the readout can be had now: fitted, or fitted on its own thread and done,
    /// or `wait` (nothing else left to do), or to be fitted in line.
    fn readout_ready(&self, wait: bool) -> bool {
        self.readout.is_some() || wait || self.fitting.as_ref().is_none_or(|h| h.is_finished())
    }

    /// Whether the device still has steps to do: one in flight, or one that can be sent.
    fn streaming(&self) -> bool {
        self.next_encode > self.next_readout
            || (self.next_encode < self.total_steps()
                && !self.status.done
                && self.input_for(self.next_encode).is_some())
    }

    fn solve(&mut self) -> Result<()> {
        if self.readout.is_some() {
            return Ok(());
        }
        let solved = match self.fitting.take() {
            Some(handle) => handle
                .join()
                .map_err(|_| Error::numerical("readout fit", "the fit thread panicked"))??,
            None => {
                self.warn_few_rows();
                match self.trainer.as_batch() {
                    Some(batch) => batch.fit_job()()?,
                    None => BatchFit {
                        fitted: self.trainer.readout()?,
                        in_sample: Vec::new(),
                    },
                }
            }
        };
        if self.trainer.as_batch().is_some() {
            self.rank = solved.fitted.rank;
            self.fit = solved.in_sample;
        }
        self.readout = Some(solved.fitted.readout);
        Ok(())
    }

    fn predict_one(&mut self, n: u64, out: &mut Vec<Output>) -> Result<Vec<f64>> {
        self.solve()?;
        let mut pred = vec![0.0; self.task.dims()];
        if let Some(r) = &self.readout {
            r.predict_row(&self.rows[&n], &mut pred)?;
        }
        out.push(Output::Prediction {
            step: n,
            values: pred.clone(),
        });
        self.status.predicted += 1;
        Ok(pred)
    }

    /// Manual predict / closed-loop modes.
    fn predict_row(&mut self, n: u64, out: &mut Vec<Output>) -> Result<bool> {
        let pred = self.predict_one(n, out)?;
        if self.mode == Mode::ClosedLoop {
            self.feedback = Some((n, scoring::feedback(&pred)));
        }
        Ok(true)
    }

    fn narma_row(&mut self, n: u64, out: &mut Vec<Output>) -> Result<bool> {
        match self.schedule.phase(n) {
            Phase::Relax => {
                self.trainer.observe(&self.rows[&n]);
                self.targets.remove(&n);
                return Ok(true);
            }
            Phase::Train => return self.train_row(n),
            Phase::Test => {
                self.start_fit();
                if !self.readout_ready(!self.streaming()) {
                    return Ok(false);
                }
                let pred = self.predict_one(n, out)?;
                self.pending_scores.insert(n, pred[0]);
            }
            _ => {}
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
            self.finish();
        }
    }

    fn lorenz_row(&mut self, n: u64, out: &mut Vec<Output>) -> Result<bool> {
        let k = match self.schedule.phase(n) {
            Phase::Relax => {
                self.targets.remove(&n);
                return Ok(true);
            }
            Phase::Train => return self.train_row(n),
            Phase::FreeRun(k) => k,
            // Episodes have neither.
            Phase::Test | Phase::Done => return Ok(true),
        };
        let Some(truth) = self.targets.remove(&n) else {
            return Ok(false);
        };
        if k == 1 {
            self.solve_episode()?;
        }
        let pred = self.predict_one(n, out)?;
        let p3 = [pred[0], pred[1], pred[2]];
        let ep = &mut self.episode;
        if ep.run.score(k, p3, [truth[0], truth[1], truth[2]]) == FreeRunStep::Diverged {
            ep.aborted = true;
            return Ok(true);
        }
        if self.schedule.local(n) + 1 < self.schedule.period() {
            self.feedback = Some((n, scoring::feedback(&p3)));
        } else {
            self.finish_episode();
        }
        Ok(true)
    }

    fn solve_episode(&mut self) -> Result<()> {
        let Some(batch) = self.trainer.as_batch() else {
            return Err(Error::invalid("solver", "rls", "lstsq for task lorenz"));
        };
        let fitted = batch.fit_with(&StandardisedRidge {
            rcond: self.cfg.rcond,
            ridge: self.cfg.lorenz_ridge,
        })?;
        let (x, y) = batch.matrices();
        // Every episode trains on as many rows: one warning for the run.
        if self.fit_warnings
            && self.episodes_done.is_empty()
            && let Some(w) = few_rows_warning(x.nrows(), x.ncols(), None)
        {
            crate::progress::notice(&w);
        }
        let fit = fitted.readout.predict(&x)?;
        let (sigma, train_nrmse) = scoring::teacher_fit(&y, &fit);
        self.episode.run = FreeRun::new(sigma, self.cfg.lorenz_threshold);
        self.episode.train_nrmse = train_nrmse.map(|r| r.unwrap_or(f64::NAN));
        self.episode_rank = fitted.rank.unwrap_or(0);
        self.readout = Some(fitted.readout);
        Ok(())
    }

    fn finish_episode(&mut self) {
        let ep = std::mem::take(&mut self.episode);
        self.episodes_done.push(ep.run.finish(ep.train_nrmse));
        self.readout = None;
        self.feedback = None;
        if self.episodes_done.len() == self.cfg.lorenz_trajectories {
            self.status.vpt =
                metrics::median(self.episodes_done.iter().map(|t| t.vpt_lyapunov).collect());
            self.status.done = true;
        }
    }

    /// The figures of the finished (or current) run.
    pub fn report(&self) -> ReadoutReport {
        let narma = self.task == Task::Narma10;
        let (fit_pred, fit_truth): (Vec<f64>, Vec<f64>) = self.fit.iter().copied().unzip();
        ReadoutReport {
            task: self.task.name().into(),
            solver: self.solver.name().to_string(),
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

    #[cfg(test)]
    pub(crate) fn set_next_encode(&mut self, n: u64) {
        self.next_encode = n;
    }
}
