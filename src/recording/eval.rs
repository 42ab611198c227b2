//! `swrc eval FILE --task narma10|mc|lorenz`: retrains and scores from a recording's
//! `readout`, `signal` and `target` streams, without a device.
//!
//! narma10 and lorenz replay the streams through the readout node's own logic
//! ([`ReadoutCore`]) in the order the live graph allowed (inputs only below the readout's
//! credit, each readout after the input it answers), so the score equals the live run's.
//! Along the way every current the core encodes is compared with the recorded `current`
//! stream and every prediction with the recorded `prediction` stream: a recording made
//! with other settings than the ones given is reported, not scored silently.
//! mc computes the memory capacity of the recorded features against the recorded input.

use crate::config::{ReadoutSolver, RunConfig, TaskKind, ValidConfig};
use crate::device::ContactStates;
use crate::error::RecordingError;
use crate::protocol::messages::{Output, ReadoutCore, ReadoutReport, Task};
use crate::protocol::schedule::Schedule;
use crate::recording::types::{AnyMessage, MessageType};
use crate::recording::{RUN_METADATA, Recording};
use crate::tasks::capacity::MemoryCapacity;
use crate::tasks::experiment;
use crate::wire::msgs::{ContactReadout, CurrentWaveform, ReadoutStatus, Signal};
use crate::{Error, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What `swrc eval` scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum EvalTask {
    /// NARMA10 prediction, retrained from the recorded streams.
    Narma10,
    /// Memory capacity of the recorded features.
    Mc,
    /// Lorenz-63 closed-loop prediction, retrained from the recorded streams.
    Lorenz,
}

impl EvalTask {
    /// The run task this evaluates (whose keys the config must satisfy).
    pub fn kind(self) -> TaskKind {
        match self {
            EvalTask::Narma10 => TaskKind::Narma10,
            EvalTask::Mc => TaskKind::Mc,
            EvalTask::Lorenz => TaskKind::Lorenz,
        }
    }
}

/// What `swrc eval` does with a recording that misses steps of the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum OnGap {
    /// Refuse to score it, listing the missing steps (exit status 1).
    #[default]
    Refuse,
    /// Leave the missing steps out of every stream and score the rest; the result is
    /// marked partial and lists them.
    Skip,
}

/// Settings of [`evaluate`]; unset fields take the recorded run's values.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Task to score.
    pub task: EvalTask,
    /// Readout training, lstsq or rls (default: the recorded run's).
    pub solver: Option<String>,
    /// A run config (TOML) to use instead of the one recorded with the run.
    pub config: Option<PathBuf>,
    /// Namespace of the streams (default: the recorded run's, or the only one with a
    /// `readout` topic).
    pub namespace: Option<String>,
    /// Relaxation steps of the schedule.
    pub burn_in: Option<usize>,
    /// Training steps of the schedule.
    pub train: Option<usize>,
    /// Test steps of the schedule.
    pub test: Option<usize>,
    /// A recording missing steps of the schedule is refused or scored without them.
    pub on_gap: OnGap,
}

impl EvalOptions {
    /// Scores `task` with the recorded run's settings, refusing recordings with gaps.
    pub fn new(task: EvalTask) -> Self {
        EvalOptions {
            task,
            solver: None,
            config: None,
            namespace: None,
            burn_in: None,
            train: None,
            test: None,
            on_gap: OnGap::Refuse,
        }
    }
}

/// The recorded streams of one namespace, by step.
#[derive(Debug, Default)]
struct Streams {
    namespace: String,
    signal: BTreeMap<u64, Signal>,
    target: BTreeMap<u64, Signal>,
    readout: BTreeMap<u64, ContactReadout>,
    current: BTreeMap<u64, CurrentWaveform>,
    prediction: BTreeMap<u64, Signal>,
    /// The last readout status the recording holds (the live run's final figures).
    last_status: Option<ReadoutStatus>,
    /// Data messages whose step was already taken (kept: the first).
    repeated: u64,
}

/// Reads the streams of `namespace` (or the only namespace with a `readout` topic).
///
/// # Errors
/// A damaged recording, no readout stream, or a payload that does not decode.
fn read_streams(rec: &Recording, namespace: Option<&str>) -> Result<Streams> {
    let path = || rec.path.clone();
    let ns = match namespace {
        Some(n) => n.trim_end_matches('/').to_string(),
        None => {
            let found: Vec<String> = rec
                .scan
                .channels
                .values()
                .filter(|c| c.topic.ends_with("/readout"))
                .map(|c| c.topic.trim_end_matches("/readout").to_string())
                .collect();
            match found.as_slice() {
                [one] => one.clone(),
                [] => {
                    return Err(RecordingError::NoReadoutTopic {
                        path: path(),
                        recorded: rec
                            .scan
                            .channels
                            .values()
                            .map(|c| c.topic.clone())
                            .collect(),
                    }
                    .into());
                }
                many => {
                    return Err(RecordingError::SeveralNamespaces {
                        path: path(),
                        namespaces: many.to_vec(),
                    }
                    .into());
                }
            }
        }
    };
    let mut s = Streams {
        namespace: ns.clone(),
        ..Default::default()
    };
    /// Keeps the first message of each step: false for one whose step was already taken.
    fn put<M>(map: &mut BTreeMap<u64, M>, step: u64, m: M) -> bool {
        let std::collections::btree_map::Entry::Vacant(v) = map.entry(step) else {
            return false;
        };
        v.insert(m);
        true
    }
    rec.for_each(|m| {
        let Some(base) = m.channel.topic.strip_prefix(&ns) else {
            return Ok(());
        };
        let Some(ty) = m.message_type else {
            return Ok(());
        };
        let want = match base {
            "/signal" | "/target" | "/prediction" => MessageType::Signal,
            "/readout" => MessageType::ContactReadout,
            "/current" => MessageType::CurrentWaveform,
            "/readout_status" => MessageType::ReadoutStatus,
            _ => return Ok(()),
        };
        if ty != want {
            return Err(RecordingError::WrongType {
                path: path(),
                topic: m.channel.topic.clone(),
                holds: ty.schema_name(),
                expected: want.schema_name(),
            }
            .into());
        }
        let decoded = ty.decode(m.data).map_err(|e| RecordingError::Undecoded {
            path: path(),
            topic: m.channel.topic.clone(),
            sequence: u64::from(m.sequence),
            detail: e.to_string(),
        })?;
        let kept = match (base, decoded) {
            ("/signal", AnyMessage::Signal(x)) => put(&mut s.signal, x.step, x),
            ("/target", AnyMessage::Signal(x)) => put(&mut s.target, x.step, x),
            ("/prediction", AnyMessage::Signal(x)) => put(&mut s.prediction, x.step, x),
            ("/readout", AnyMessage::ContactReadout(x)) => put(&mut s.readout, x.step, x),
            ("/current", AnyMessage::CurrentWaveform(x)) => put(&mut s.current, x.step, x),
            ("/readout_status", AnyMessage::ReadoutStatus(x)) => {
                s.last_status = Some(x);
                true
            }
            _ => true,
        };
        s.repeated += u64::from(!kept);
        Ok(())
    })?;
    for (stream, empty) in [
        ("readout", s.readout.is_empty()),
        ("signal", s.signal.is_empty()),
    ] {
        if empty {
            return Err(RecordingError::NoMessages {
                path: path(),
                topic: format!("{ns}/{stream}"),
            }
            .into());
        }
    }
    Ok(s)
}

/// How the recorded run was set up, from its metadata record.
#[derive(Debug, Clone)]
pub struct RunSetup {
    /// The run config: recorded or `--config`, with the schedule flags applied.
    pub config: ValidConfig,
    /// The recorded run's task, if its metadata names one.
    pub task: Option<String>,
    /// Readout training: `--solver`, else the recorded one, else `lstsq`.
    pub solver: ReadoutSolver,
    /// Prior of the RLS trainer, P0 = I / delta (recorded, else 1e-20).
    pub rls_delta: f64,
    /// Namespace of the streams: `--namespace`, else the recorded one.
    pub namespace: Option<String>,
    /// Whether the config came from the recording.
    pub recorded: bool,
}

/// The run setup: the recording's metadata, replaced by `--config` and the flags.
///
/// # Errors
/// A metadata record or config file that does not parse or validate.
pub fn run_setup(rec: &Recording, args: &EvalOptions) -> Result<RunSetup> {
    let md = rec.metadata(RUN_METADATA);
    let metadata_error = |detail: String| -> Error {
        RecordingError::Metadata {
            path: rec.path.clone(),
            key: RUN_METADATA.to_string(),
            detail,
        }
        .into()
    };
    let mut config = match (&args.config, md.and_then(|m| m.get("config"))) {
        (Some(p), _) => RunConfig::parse_toml_file(p)?.0,
        (None, Some(json)) => RunConfig::from_json(json)
            .map_err(|e| metadata_error(format!("config does not parse: {e}")))?,
        (None, None) => RunConfig::default(),
    };
    config.burn_in = args.burn_in.unwrap_or(config.burn_in);
    config.train = args.train.unwrap_or(config.train);
    config.test = args.test.unwrap_or(config.test);
    let config = config.validated_for(args.task.kind())?;
    let get = |k: &str| md.and_then(|m| m.get(k)).cloned();
    let rls_delta = match get("rls_delta") {
        Some(v) => v
            .parse()
            .map_err(|_| metadata_error(format!("rls_delta = {v} is not a number")))?,
        None => 1e-20,
    };
    Ok(RunSetup {
        config,
        task: get("task"),
        solver: ReadoutSolver::parse(
            args.solver
                .clone()
                .or_else(|| get("solver"))
                .as_deref()
                .unwrap_or("lstsq"),
        )?,
        rls_delta,
        namespace: args.namespace.clone().or_else(|| get("namespace")),
        recorded: md.is_some() && args.config.is_none(),
    })
}

/// How the recomputed run agrees with what was recorded.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Agreement {
    /// Currents encoded here and found in the recording, and how many were bit-identical.
    pub currents_checked: u64,
    /// Of those, currents bit-identical to the recorded ones.
    pub currents_equal: u64,
    /// Predictions made here and found in the recording, and the largest difference.
    pub predictions_checked: u64,
    /// Largest |difference| between a prediction made here and the recorded one.
    pub predictions_max_abs_diff: f64,
    /// The live run's final score from its last `readout_status`, if recorded.
    pub live_nrmse: Option<f64>,
    /// The live run's final VPT from its last `readout_status`, if recorded.
    pub live_vpt: Option<f64>,
}

/// What `swrc eval` prints; [`EvalReport::to_json`] gives its JSON object.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EvalReport {
    /// The recording.
    pub file: String,
    /// The task scored.
    pub task: String,
    /// Namespace of the streams scored.
    pub namespace: String,
    /// Whether the config came from the recording's metadata.
    pub config_from_recording: bool,
    /// Readout messages recorded in the namespace.
    #[serde(rename = "recorded_readouts")]
    pub steps: u64,
    /// Data messages whose step had already been recorded (the first one is used).
    pub repeated_messages: u64,
    /// Steps of the schedule the recording misses, by stream (signal, target, readout).
    pub missing_steps: BTreeMap<String, MissingSteps>,
    /// Whether steps were left out (`--on-gap skip`): the score is from the rest.
    pub partial: bool,
    /// The readout's figures, merged into the top level of the JSON object.
    #[serde(skip)]
    pub readout: Option<ReadoutReport>,
    /// mc: memory capacity, sum of MC_k over k >= 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc: Option<f64>,
    /// mc: MC_0, the capacity for the current input.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc_0: Option<f64>,
    /// mc: MC_k for k = 0..=k_max.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mc_curve: Vec<f64>,
    /// mc: rank of the standardised features.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc_rank: Option<usize>,
    /// How the recomputed run agrees with the recorded one.
    pub agreement: Agreement,
    /// Wall time of the scoring, s.
    pub wall_s: f64,
}

impl EvalReport {
    /// The report as one JSON object: its own fields and the readout's figures, each key
    /// once (`task`, in both, agrees by construction; anything else is an error).
    ///
    /// # Errors
    /// A key of the readout's figures that the report already holds with another value.
    pub fn to_json(&self) -> Result<serde_json::Value> {
        let mut v = serde_json::to_value(self)?;
        if let Some(r) = &self.readout {
            let rv = serde_json::to_value(r)?;
            let (Some(obj), Some(add)) = (v.as_object_mut(), rv.as_object()) else {
                return Err(Error::format("json", "the report is not a JSON object"));
            };
            for (k, x) in add {
                match obj.get(k) {
                    Some(y) if y == x => {}
                    Some(y) => {
                        return Err(Error::format(
                            "json",
                            format!(
                                "key {k} is {y} in the report and {x} in the readout's figures"
                            ),
                        ));
                    }
                    None => {
                        obj.insert(k.clone(), x.clone());
                    }
                }
            }
        }
        Ok(v)
    }
}

/// Steps of one stream that the schedule needs and the recording misses.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MissingSteps {
    /// Steps missing.
    pub count: u64,
    /// The first [`LISTED_GAPS`] of them.
    pub listed: Vec<u64>,
}

/// Missing steps listed per stream (the count is always complete).
pub const LISTED_GAPS: usize = 100;

impl MissingSteps {
    fn add(&mut self, from: u64, to: u64) {
        self.count += to - from;
        let room = LISTED_GAPS.saturating_sub(self.listed.len()) as u64;
        self.listed.extend(from..to.min(from.saturating_add(room)));
    }
}

/// The holes of `map`'s keys in `from..end` (walking the keys, not the range, so a
/// hostile step number costs nothing).
fn holes<M>(map: &BTreeMap<u64, M>, from: u64, end: u64) -> MissingSteps {
    let mut m = MissingSteps::default();
    let mut next = from;
    for &k in map.range(from..end).map(|(k, _)| k) {
        if k > next {
            m.add(next, k);
        }
        next = k + 1;
    }
    if end > next {
        m.add(next, end);
    }
    m
}

/// Which streams the schedule needs at each step: `(signal, target from, readout)`,
/// where Lorenz readouts are expected only for the steps whose current was recorded (an
/// episode whose free run diverged is cut short on purpose), when currents were.
struct Expected {
    end: u64,
    target_from: Option<u64>,
    readout_by_current: bool,
}

fn expected(s: &Streams, total: u64, task: EvalTask) -> Option<Expected> {
    let last = [
        s.signal.keys().next_back(),
        s.target.keys().next_back(),
        s.readout.keys().next_back(),
    ]
    .into_iter()
    .flatten()
    .max()
    .copied()?;
    let target_from = if task == EvalTask::Mc || s.target.is_empty() {
        None
    } else if task == EvalTask::Lorenz {
        s.target.keys().next().copied()
    } else {
        Some(0)
    };
    Some(Expected {
        end: total.min(last.saturating_add(1)),
        target_from,
        readout_by_current: task == EvalTask::Lorenz && !s.current.is_empty(),
    })
}

/// The steps of the schedule (`0..total`) each stream misses, up to the last step any of
/// them recorded (a recording that simply ends early is reported as such, not as gaps).
fn schedule_gaps(s: &Streams, total: u64, task: EvalTask) -> BTreeMap<String, MissingSteps> {
    let Some(x) = expected(s, total, task) else {
        return BTreeMap::new();
    };
    let mut out = BTreeMap::new();
    let mut put = |name: &str, m: MissingSteps| {
        if m.count > 0 {
            out.insert(name.to_string(), m);
        }
    };
    put("signal", holes(&s.signal, 0, x.end));
    if let Some(from) = x.target_from {
        put("target", holes(&s.target, from, x.end));
    }
    if x.readout_by_current {
        let mut m = MissingSteps::default();
        for &k in s.current.range(0..x.end).map(|(k, _)| k) {
            if !s.readout.contains_key(&k) {
                m.add(k, k + 1);
            }
        }
        put("readout", m);
    } else {
        put("readout", holes(&s.readout, 0, x.end));
    }
    out
}

/// Keeps, in every stream, only the steps the schedule has complete (so the readout core
/// sees one clean gap per left-out step, never a readout without its input or a row
/// without its target).
fn drop_incomplete_steps(s: &mut Streams, total: u64, task: EvalTask) {
    let Some(x) = expected(s, total, task) else {
        return;
    };
    let complete = |k: u64, s: &Streams| {
        k >= x.end
            || (s.signal.contains_key(&k)
                && x.target_from
                    .is_none_or(|f| k < f || s.target.contains_key(&k))
                && (s.readout.contains_key(&k)
                    || (x.readout_by_current && !s.current.contains_key(&k))))
    };
    let keep: std::collections::BTreeSet<u64> = s
        .signal
        .keys()
        .chain(s.target.keys())
        .chain(s.readout.keys())
        .chain(s.current.keys())
        .chain(s.prediction.keys())
        .copied()
        .filter(|&k| complete(k, s))
        .collect();
    s.signal.retain(|k, _| keep.contains(k));
    s.target.retain(|k, _| keep.contains(k));
    s.readout.retain(|k, _| keep.contains(k));
    s.current.retain(|k, _| keep.contains(k));
    s.prediction.retain(|k, _| keep.contains(k));
}

/// "readout step 312; target steps 3, 7": the missing steps, the first of each stream.
pub fn describe_gaps(g: &BTreeMap<String, MissingSteps>) -> String {
    let parts: Vec<String> = g
        .iter()
        .map(|(stream, m)| {
            let shown: Vec<String> = m.listed.iter().take(20).map(u64::to_string).collect();
            format!(
                "{stream} step{} {}{}",
                if m.count == 1 { "" } else { "s" },
                shown.join(", "),
                if m.count > shown.len() as u64 {
                    format!(" and {} more", m.count - shown.len() as u64)
                } else {
                    String::new()
                }
            )
        })
        .collect();
    parts.join("; ")
}

/// Scores a recording.
///
/// # Errors
/// A damaged recording, streams that do not fit the settings, or a failed fit.
pub fn evaluate(path: &Path, args: &EvalOptions) -> Result<EvalReport> {
    let t0 = std::time::Instant::now();
    let rec = Recording::open(path)?;
    let setup = run_setup(&rec, args)?;
    let mut streams = read_streams(&rec, setup.namespace.as_deref())?;
    let task_name = args.task.kind().name();
    if let Some(t) = &setup.task
        && args.task != EvalTask::Mc
        && t != task_name
    {
        return Err(Error::invalid(
            "--task",
            task_name,
            &format!("{t}, the task this recording ran (mc works on any recording)"),
        ));
    }
    let first = streams.readout.values().next().map(|r| r.contacts as usize);
    if let Some(np) = first
        && np != setup.config.np
    {
        return Err(streams_error(
            path,
            format!(
                "readouts have {np} contacts, the config {} (np); pass --config with the run's settings",
                setup.config.np
            ),
        ));
    }
    let total = match args.task {
        EvalTask::Narma10 | EvalTask::Mc => Schedule::blocks(&setup.config),
        EvalTask::Lorenz => Schedule::episodes(&setup.config),
    }
    .total_steps();
    let gaps = schedule_gaps(&streams, total, args.task);
    let recorded_readouts = streams.readout.len() as u64;
    if !gaps.is_empty() {
        if args.on_gap == OnGap::Refuse || args.task == EvalTask::Mc {
            return Err(streams_error(
                path,
                format!(
                    "{recorded_readouts} readouts recorded for a schedule of {total} steps, and steps are missing: {}; {}",
                    describe_gaps(&gaps),
                    if args.task == EvalTask::Mc {
                        "mc needs every step (its delays span them), so it cannot skip any"
                    } else {
                        "refused; pass --on-gap skip to score without them (the result is marked partial)"
                    }
                ),
            ));
        }
        drop_incomplete_steps(&mut streams, total, args.task);
    }
    let live = |figure: fn(&ReadoutStatus) -> f64| {
        streams
            .last_status
            .as_ref()
            .map(figure)
            .filter(|v| v.is_finite())
    };
    let mut report = EvalReport {
        file: path.display().to_string(),
        task: task_name.into(),
        namespace: streams.namespace.clone(),
        config_from_recording: setup.recorded,
        steps: recorded_readouts,
        repeated_messages: streams.repeated,
        partial: !gaps.is_empty(),
        missing_steps: gaps,
        agreement: Agreement {
            live_nrmse: live(|s| s.nrmse),
            live_vpt: live(|s| s.vpt),
            ..Default::default()
        },
        ..Default::default()
    };
    match args.task {
        EvalTask::Mc => {
            let mc = memory_capacity(&streams, &setup.config, path)?;
            report.mc = Some(mc.mc);
            report.mc_0 = Some(mc.mc0);
            report.mc_rank = Some(mc.rank);
            report.mc_curve = mc.curve;
        }
        EvalTask::Narma10 | EvalTask::Lorenz => {
            let task = if args.task == EvalTask::Narma10 {
                Task::Narma10
            } else {
                Task::Lorenz
            };
            let to_the_end = report.partial
                && expected(&streams, total, args.task).is_some_and(|x| x.end == total);
            let (r, agreement) = replay_core(&streams, &setup, task, path, to_the_end)?;
            if r.gaps > 0 && !report.partial {
                return Err(streams_error(
                    path,
                    format!(
                        "the readout counted {} gaps in the recorded streams: refused; pass --on-gap skip to score without them",
                        r.gaps
                    ),
                ));
            }
            report.agreement = Agreement {
                live_nrmse: report.agreement.live_nrmse,
                live_vpt: report.agreement.live_vpt,
                ..agreement
            };
            report.readout = Some(r);
        }
    }
    report.wall_s = t0.elapsed().as_secs_f64();
    Ok(report)
}

/// Feeds the recorded streams to a readout core as the live graph did.
fn replay_core(
    s: &Streams,
    setup: &RunSetup,
    task: Task,
    path: &Path,
    skipped_to_the_end: bool,
) -> Result<(ReadoutReport, Agreement)> {
    let mut core = ReadoutCore::new(
        &setup.config,
        task,
        setup.solver,
        setup.rls_delta,
        crate::wire::FLOW_WINDOW,
    )?;
    let mut agree = Agreement::default();
    let check = |outs: Vec<Output>, agree: &mut Agreement| -> Result<()> {
        for o in outs {
            match o {
                Output::Current(c) => {
                    if let Some(r) = s.current.get(&c.step) {
                        agree.currents_checked += 1;
                        if r.current_density == c.current_density && r.reset == c.reset {
                            agree.currents_equal += 1;
                        } else if agree.currents_checked == agree.currents_equal + 1 {
                            return Err(streams_error(
                                path,
                                format!(
                                    "the current this config encodes for step {} differs from the recorded one: the run used other settings (seed, np, nv, theta, masks); pass --config with the run's settings",
                                    c.step
                                ),
                            ));
                        }
                    }
                }
                Output::Prediction(p) => {
                    if let Some(r) = s.prediction.get(&p.step) {
                        agree.predictions_checked += 1;
                        for (a, b) in p.values.iter().zip(&r.values) {
                            agree.predictions_max_abs_diff =
                                agree.predictions_max_abs_diff.max((a - b).abs());
                        }
                    }
                }
            }
        }
        Ok(())
    };
    let mut signals = s.signal.values().peekable();
    for r in s.readout.values() {
        // Inputs go in only below the credit, as the live source sent them.
        while let Some(sig) = signals.peek() {
            if sig.step >= core.accept_until() {
                break;
            }
            if let Some(t) = s.target.get(&sig.step) {
                check(core.on_target(t)?, &mut agree)?;
            }
            check(core.on_signal(sig)?, &mut agree)?;
            signals.next();
        }
        check(core.on_readout(r)?, &mut agree)?;
        if core.is_done() {
            break;
        }
    }
    if !core.is_done() && skipped_to_the_end {
        // Steps were left out (--on-gap skip) and the streams reach the schedule's end: the
        // core waits for steps that will not come, so score what there is.
        core.finish();
    }
    if !core.is_done() {
        return Err(streams_error(
            path,
            format!(
                "the recording ends before the schedule: {} readouts processed, the schedule has {} steps{} (burn_in {} + train {} + test {}{}); pass --burn-in / --train / --test or --config with the run's settings",
                core.status.received,
                core.total_steps(),
                match core.status.gaps {
                    0 => String::new(),
                    g => format!(", {g} of them gaps"),
                },
                setup.config.burn_in,
                setup.config.train,
                setup.config.test,
                if task == Task::Lorenz {
                    format!(", per trajectory, x {}", setup.config.lorenz_trajectories)
                } else {
                    String::new()
                }
            ),
        ));
    }
    if core.status.rejected > 0 {
        return Err(streams_error(
            path,
            format!(
                "{} recorded messages were rejected by the readout: {}",
                core.status.rejected, core.status.last_rejection
            ),
        ));
    }
    Ok((core.report(), agree))
}

/// The error for recorded streams that do not fit the settings.
fn streams_error(path: &Path, detail: impl std::fmt::Display) -> Error {
    RecordingError::Streams {
        path: path.to_path_buf(),
        detail: detail.to_string(),
    }
    .into()
}

/// Memory capacity of the recorded features against the recorded input.
fn memory_capacity(s: &Streams, cfg: &RunConfig, path: &Path) -> Result<MemoryCapacity> {
    let (b, tr, te) = (cfg.burn_in, cfg.train, cfg.test);
    let n = b + tr + te;
    experiment::check_mc_burn_in(cfg)?;
    let features = cfg.readout;
    let nf = features.count(cfg.np, cfg.nv);
    let mut u = Vec::with_capacity(n);
    let mut x = nalgebra::DMatrix::<f64>::zeros(tr + te, nf);
    let mut states = ContactStates::new(cfg.np);
    let mut row = vec![0.0; nf];
    for k in 0..n as u64 {
        let sig = s.signal.get(&k).ok_or_else(|| {
            streams_error(
                path,
                format!("signal step {k} is missing (mc needs steps 0..{n} without gaps)"),
            )
        })?;
        u.push(sig.values.first().copied().unwrap_or(f64::NAN));
        if (k as usize) < b {
            continue;
        }
        let r = s.readout.get(&k).ok_or_else(|| {
            streams_error(
                path,
                format!("readout step {k} is missing (mc needs steps {b}..{n} without gaps)"),
            )
        })?;
        let m = cfg.np * cfg.nv;
        if r.m_x.len() != m || r.m_y.len() != m || r.m_z.len() != m {
            return Err(streams_error(
                path,
                format!(
                    "readout step {k} has {} values per component, np x nv = {m}",
                    r.m_x.len()
                ),
            ));
        }
        states.mx.clone_from(&r.m_x);
        states.my.clone_from(&r.m_y);
        states.mz.clone_from(&r.m_z);
        features.extract(&states, &mut row)?;
        x.row_mut(k as usize - b).copy_from_slice(&row);
    }
    let (xtr, xte) = (x.rows(0, tr).into_owned(), x.rows(tr, te).into_owned());
    experiment::capacity_of_blocks(cfg, &u, &xtr, &xte)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holes_are_counted_without_walking_the_range() {
        let map: BTreeMap<u64, ()> = [0, 1, 5, 6, u64::MAX - 1]
            .into_iter()
            .map(|k| (k, ()))
            .collect();
        let m = holes(&map, 0, u64::MAX);
        // 2..5, 7..u64::MAX-1
        assert_eq!(m.count, 3 + (u64::MAX - 1 - 7));
        assert_eq!(m.listed.len(), LISTED_GAPS);
        assert_eq!(&m.listed[..4], &[2, 3, 4, 7]);
        let m = holes(&map, 0, 7);
        assert_eq!((m.count, m.listed), (3, vec![2, 3, 4]));
        assert_eq!(holes(&map, 5, 7).count, 0);
        let g = BTreeMap::from([("readout".to_string(), holes(&map, 0, 7))]);
        assert_eq!(describe_gaps(&g), "readout steps 2, 3, 4");
    }
}
