//! `swrc replay`: republishes a recording on its topics, at the recorded pace (scaled by
//! `--rate`) or as fast as the graph takes it (`--max`).
//!
//! The recording is opened strictly and every selected message is decoded before anything
//! is published, so a damaged file or payload stops the replay with the reader's error and
//! nothing half-sent. Messages go out in `log_time` order (a stable sort of the file order),
//! each on a typed publisher of its topic (ros2-client publishers are serde-typed), with its
//! content, headers included, exactly as recorded. A file already in `log_time` order (as
//! the recorder writes it) is read a second time, a chunk at a time, as it is published, so
//! memory stays bounded whatever its size; only a file out of order is held decoded.
//!
//! Paced replay publishes message i at `t0 + (log_time_i - log_time_0) / rate`: a thread
//! sleep to shortly before the due time, then a spin, and it reports how late each publish
//! started (p50 / p99 / max) and how far each interval between publishes was from the
//! recorded one. `--max` honours the readout's flow-control credit as the signal source
//! does: when a `readout_status` publisher exists in the namespace of a replayed `signal`
//! topic, step n of that namespace's `signal` and `target` goes out only below its
//! `accept_until` (FLOW_WINDOW steps before the first status arrives). Other topics, and
//! every topic without such a readout, rely on the reliable writers' back-pressure.

mod plan;

use plan::{ReplayPlan, parse_remap};

use crate::launch::ros_args::RosArgs;
use crate::recording::{AnyMessage, MessageType, Recording};
use crate::ros::node::{RosNode, runtime, shutdown_signal, status_qos, stream_qos};
use crate::ros::pairing::{Credit, Verdict, gid_text};
use crate::wire::FLOW_WINDOW;
use crate::wire::msgs::{
    ContactReadout, CurrentWaveform, DeviceStatus, ReadoutStatus, RecorderStatus, Signal,
};
use crate::{Error, Result};
use futures::StreamExt;
use ros2_client::qos::WhenFull;
use ros2_client::{Publisher, QosProfile, WriteError};
use serde::Serialize;
use std::collections::BTreeMap;
use std::future::Future;
use std::path::PathBuf;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What to replay and how (the flags of `swrc replay`, whose names the errors use).
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Pace: 1.0 replays at the recorded pace, 2.0 twice as fast (ignored with `max`).
    pub rate: f64,
    /// As fast as the graph takes it, without loss.
    pub max: bool,
    /// Replay only these topics (as recorded, e.g. /spinwave/signal); empty: all.
    pub topics: Vec<String>,
    /// Publish a recorded topic under another name, `from:=to`.
    pub remap: Vec<String>,
    /// Seconds to wait for a subscriber on every replayed data topic before publishing
    /// (0: publish without waiting).
    pub wait: f64,
}

/// How long the publishing thread spins before a due time instead of sleeping.
const SPIN: Duration = Duration::from_micros(300);

/// Longest single sleep, so SIGINT / SIGTERM is noticed promptly.
const SLEEP_SLICE: Duration = Duration::from_millis(20);

/// How long a reliable publish may block before the loop checks for a shutdown and retries.
const PUBLISH_BLOCK: Duration = Duration::from_millis(100);

/// Time after the last publish for the reliable writers to deliver what is in flight.
const LINGER: Duration = Duration::from_millis(500);

/// Time for readers found by discovery to match the writers, as the source node allows.
const SETTLE: Duration = Duration::from_millis(300);

/// A stall on a credit longer than this is reported once on stderr.
const STALL_NOTICE: Duration = Duration::from_secs(5);

/// Quantile `q` (nearest rank) of `v`, which must be sorted; `None` when empty.
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (q * sorted.len() as f64).ceil().max(1.0) as usize;
    Some(sorted[rank.min(sorted.len()) - 1])
}

/// What `swrc replay` prints.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReplayReport {
    /// The recording replayed.
    pub file: String,
    /// Messages published.
    pub messages: u64,
    /// Messages published per topic (published names).
    pub topics: BTreeMap<String, u64>,
    /// Remaps applied, `from -> to`.
    pub remaps: BTreeMap<String, String>,
    /// From the first publish to the end of the last.
    pub wall_s: f64,
    /// Messages published per second of `wall_s`.
    pub messages_per_s: f64,
    /// Recorded time between the first and last message.
    pub recorded_s: f64,
    /// The pace (`None` with `--max`).
    pub rate: Option<f64>,
    /// Whether the replay ran as fast as credit allowed (`--max`).
    pub max: bool,
    /// Status topics whose credit paced `signal` / `target` (`--max`).
    pub flow_control: Vec<String>,
    /// Steps that waited for credit.
    pub credit_waits: u64,
    /// Publishes that found the reliable writer's window full and retried.
    pub blocked: u64,
    /// How late each publish started after its due time (paced replay).
    pub timing_error_p50_s: Option<f64>,
    /// 99th percentile of the start delay, s.
    pub timing_error_p99_s: Option<f64>,
    /// Largest start delay, s.
    pub timing_error_max_s: Option<f64>,
    /// |actual interval between publishes - recorded interval / rate| (paced replay).
    pub interval_error_p50_s: Option<f64>,
    /// 99th percentile of the interval error, s.
    pub interval_error_p99_s: Option<f64>,
    /// Largest interval error, s.
    pub interval_error_max_s: Option<f64>,
    /// Ended early by SIGINT / SIGTERM.
    pub interrupted: bool,
}

impl std::fmt::Display for ReplayReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let per_topic: Vec<String> = self
            .topics
            .iter()
            .map(|(t, n)| format!("{t} {n}"))
            .collect();
        write!(
            f,
            "replayed {} messages ({}) in {:.3} s ({:.0} messages/s, {})",
            self.messages,
            per_topic.join(", "),
            self.wall_s,
            self.messages_per_s,
            match self.rate {
                Some(r) => format!("rate {r}, recorded {:.3} s", self.recorded_s),
                None => "as fast as the graph takes it".into(),
            }
        )?;
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |s| format!("{:.3}", s * 1e3));
        if self.rate.is_some() {
            write!(
                f,
                "; timing error p50 {} / p99 {} / max {} ms, interval error p50 {} / p99 {} / max {} ms",
                ms(self.timing_error_p50_s),
                ms(self.timing_error_p99_s),
                ms(self.timing_error_max_s),
                ms(self.interval_error_p50_s),
                ms(self.interval_error_p99_s),
                ms(self.interval_error_max_s),
            )?;
        }
        if !self.flow_control.is_empty() {
            write!(
                f,
                "; credit from {} ({} steps waited)",
                self.flow_control.join(", "),
                self.credit_waits
            )?;
        }
        if self.blocked > 0 {
            write!(f, "; {} publishes blocked on a full writer", self.blocked)?;
        }
        if self.interrupted {
            write!(f, "; interrupted")?;
        }
        Ok(())
    }
}

/// Stream topics block a little at a time so a shutdown is noticed; the rest as the graph.
fn qos_for(ty: MessageType) -> QosProfile {
    if ty.is_data() {
        stream_qos().reliability_reliable(WhenFull::Wait(PUBLISH_BLOCK))
    } else {
        status_qos()
    }
}

type WaitFuture<'a> = Pin<Box<dyn Future<Output = ()> + Send + 'a>>;

macro_rules! typed_publishers {
    ($($t:ident),*) => {
        /// A typed publisher of one replayed topic.
        enum Out {
            $($t(Publisher<$t>),)*
        }

        impl Out {
            fn create(node: &mut RosNode, topic: &str, ty: MessageType) -> Result<Self> {
                Ok(match ty {
                    $(MessageType::$t => Out::$t(node.publisher::<$t>(topic, qos_for(ty))?),)*
                })
            }

            /// Publishes `m`; gives it back when the writer's window stayed full.
            fn try_publish(&self, m: AnyMessage) -> Result<Option<AnyMessage>> {
                match (self, m) {
                    $((Out::$t(p), AnyMessage::$t(m)) => match p.publish(m) {
                        Ok(()) => Ok(None),
                        Err(WriteError::WouldBlock { data }) => Ok(Some(AnyMessage::$t(data))),
                        Err(e) => Err(Error::middleware("publish", e.to_string())),
                    },)*
                    (_, m) => Err(Error::format(
                        "replay",
                        format!("a {} message reached another type's publisher", m.message_type().schema_name()),
                    )),
                }
            }

            fn wait_for_subscription<'a>(&'a self, node: &'a ros2_client::Node) -> WaitFuture<'a> {
                match self {
                    $(Out::$t(p) => Box::pin(p.wait_for_subscription(node)),)*
                }
            }
        }
    };
}

typed_publishers!(
    CurrentWaveform,
    ContactReadout,
    Signal,
    DeviceStatus,
    ReadoutStatus,
    RecorderStatus
);

/// The credit of one namespace's readout: only from the readout the replay pairs with
/// (the first writer of that status), never more than [`FLOW_WINDOW`] steps past the inputs
/// it has taken.
struct Gate {
    status_topic: String,
    credit: Arc<Credit>,
    /// A status arrived (or a publisher of it was discovered): follow the credit.
    active: Arc<AtomicBool>,
}

/// Sleeps until `due` (thread sleep, then a spin for the last [`SPIN`]); false when a
/// shutdown was asked for meanwhile.
fn sleep_until(due: Instant, stop: &AtomicBool) -> bool {
    loop {
        if stop.load(Ordering::Relaxed) {
            return false;
        }
        let now = Instant::now();
        if now >= due {
            return true;
        }
        let left = due - now;
        if left > SPIN {
            std::thread::sleep((left - SPIN).min(SLEEP_SLICE));
        } else {
            std::hint::spin_loop();
        }
    }
}

/// Replays the recording and reports what was published.
///
/// # Errors
/// A damaged recording, bad options or middleware failure.
pub fn run(args: &ReplayOptions) -> Result<ReplayReport> {
    let rate = (!args.max).then_some(args.rate);
    if rate.is_some_and(|r| !(r.is_finite() && r > 0.0)) {
        return Err(Error::invalid(
            "--rate",
            args.rate,
            "a finite factor > 0 (1.0: the recorded pace), or --max",
        ));
    }
    if !(args.wait.is_finite() && (0.0..=86_400.0).contains(&args.wait)) {
        return Err(Error::invalid(
            "--wait",
            args.wait,
            "0 ..= 86400 seconds (0: publish without waiting for subscribers)",
        ));
    }
    let remaps = args
        .remap
        .iter()
        .map(|r| parse_remap(r))
        .collect::<Result<Vec<_>>>()?;
    let rec = Recording::open(&args.file)?;
    let plan = ReplayPlan::survey(&rec, &args.topics, &remaps)?;
    if plan.count == 0 {
        let topics: Vec<&str> = plan.topics.iter().map(|t| t.topic.as_str()).collect();
        let on = if topics.is_empty() {
            "any topic".to_string()
        } else {
            topics.join(", ")
        };
        return Err(Error::format(
            &format!("recording {}", args.file.display()),
            format!("no messages to replay on {on}"),
        ));
    }
    // The due time of the last message must be representable.
    if let Some(r) = rate {
        let span = plan.recorded_s() / r;
        if !(span.is_finite() && span < 1e9) {
            return Err(Error::invalid(
                "--rate",
                r,
                &format!(
                    "a factor that replays the recorded {:.3} s in under 1e9 s",
                    plan.recorded_s()
                ),
            ));
        }
    }
    let rt = runtime()?;
    let _guard = rt.enter();
    replay(&rt, plan, rec, rate, args)
}

fn replay(
    rt: &tokio::runtime::Runtime,
    mut plan: ReplayPlan,
    rec: Recording,
    rate: Option<f64>,
    args: &ReplayOptions,
) -> Result<ReplayReport> {
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        rt.spawn(async move {
            shutdown_signal().await;
            stop.store(true, Ordering::SeqCst);
        });
    }
    let mut node = RosNode::new("replay", RosArgs::default(), &[])?;
    let mut outs = Vec::with_capacity(plan.topics.len());
    for t in &plan.topics {
        outs.push(Out::create(&mut node, &t.topic, t.message_type)?);
    }
    // Credit gates (--max): the readout's status in the namespace of each replayed signal.
    let mut gates: Vec<Gate> = Vec::new();
    let mut gate_of: Vec<Option<usize>> = vec![None; plan.topics.len()];
    if rate.is_none() {
        for (status_topic, gated) in plan.credit_gates() {
            let sub = node.subscription::<ReadoutStatus>(&status_topic, status_qos())?;
            let gate = Gate {
                status_topic: status_topic.clone(),
                credit: Credit::new(FLOW_WINDOW),
                active: Arc::new(AtomicBool::new(false)),
            };
            let (credit, active) = (gate.credit.clone(), gate.active.clone());
            rt.spawn(async move {
                let mut stream = Box::pin(sub.async_stream());
                while let Some(item) = stream.next().await {
                    let Ok((s, info)) = item else { continue };
                    let gid = info.publisher_gid();
                    let verdict = credit.offer(gid, s.accept_until, s.signals, FLOW_WINDOW);
                    if let Verdict::Foreign { first: true } = verdict {
                        eprintln!(
                            "[replay] ignoring credit from another writer of {status_topic}: {} (accept_until {}); only the paired readout's counts",
                            gid_text(&gid),
                            s.accept_until
                        );
                    }
                    if verdict.usable() {
                        active.store(true, Ordering::SeqCst);
                    }
                }
            });
            for i in gated {
                gate_of[i] = Some(gates.len());
            }
            gates.push(gate);
        }
    }

    // Subscribers of every data topic with messages, within --wait (the stream profile is
    // volatile: what goes out before a subscriber matches is lost).
    let waiting: Vec<usize> = plan
        .topics
        .iter()
        .enumerate()
        .filter(|(_, t)| t.message_type.is_data() && t.messages > 0)
        .map(|(i, _)| i)
        .collect();
    if args.wait > 0.0 && !waiting.is_empty() {
        let limit = Duration::from_secs_f64(args.wait);
        let names: Vec<&str> = waiting
            .iter()
            .map(|&i| plan.topics[i].topic.as_str())
            .collect();
        node.log(&format!(
            "{} messages from {}; waiting up to {} s for subscribers on {}",
            plan.count,
            args.file.display(),
            args.wait,
            names.join(", ")
        ));
        let found: Option<Vec<bool>> = rt.block_on(async {
            let waits = waiting.iter().map(|&i| {
                let w = outs[i].wait_for_subscription(&node.node);
                async move { tokio::time::timeout(limit, w).await.is_ok() }
            });
            tokio::select! {
                r = futures::future::join_all(waits) => Some(r),
                _ = stopped(&stop) => None,
            }
        });
        let Some(found) = found else {
            return Ok(empty_report(&plan, rate, args));
        };
        let missing: Vec<&str> = names
            .iter()
            .zip(&found)
            .filter_map(|(n, f)| (!f).then_some(*n))
            .collect();
        if !missing.is_empty() {
            return Err(Error::middleware(
                "replay",
                format!(
                    "no subscriber on {} after {} s (domain {}): start the nodes that take {}, replay other topics (--topics), or publish anyway with --wait 0",
                    missing.join(", "),
                    args.wait,
                    node.node.domain_id(),
                    if missing.len() == 1 { "it" } else { "them" },
                ),
            ));
        }
        std::thread::sleep(SETTLE);
    }
    for g in &gates {
        if node.node.publisher_count(&g.status_topic) > 0 {
            g.active.store(true, Ordering::SeqCst);
        }
    }
    let flow_control: Vec<String> = gates
        .iter()
        .filter(|g| g.active.load(Ordering::SeqCst))
        .map(|g| g.status_topic.clone())
        .collect();
    node.log(&format!(
        "replaying {} messages {}{}",
        plan.count,
        match rate {
            Some(r) => format!("at rate {r}"),
            None => "as fast as the graph takes them".into(),
        },
        if flow_control.is_empty() {
            String::new()
        } else {
            format!(", within the credit of {}", flow_control.join(", "))
        }
    ));

    let mut counts = vec![0u64; plan.topics.len()];
    let mut timing =
        Vec::with_capacity(rate.map_or(0, |_| usize::try_from(plan.count).unwrap_or(0)));
    let mut intervals = Vec::with_capacity(timing.capacity());
    let (mut credit_waits, mut blocked) = (0u64, 0u64);
    let mut interrupted = false;
    let lt0 = plan.log_times.map_or(0, |(a, _)| a);
    let mut previous: Option<(Instant, u64)> = None;
    let t0 = Instant::now();
    let mut t_end = t0;
    for pm in plan.messages_from(rec) {
        let pm = pm?;
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let due = match rate {
            Some(r) => {
                let offset = Duration::try_from_secs_f64((pm.log_time - lt0) as f64 * 1e-9 / r)
                    .map_err(|e| Error::invalid("--rate", r, &format!("a usable pace ({e})")))?;
                let due = t0.checked_add(offset).ok_or_else(|| {
                    Error::invalid("--rate", r, "a pace whose due times fit the clock")
                })?;
                if !sleep_until(due, &stop) {
                    interrupted = true;
                    break;
                }
                Some(due)
            }
            None => None,
        };
        if let (Some(g), Some(step)) = (gate_of[pm.topic], pm.message.step()) {
            let g = &gates[g];
            if g.active.load(Ordering::Relaxed) && step >= g.credit.get() {
                credit_waits += 1;
                let since = Instant::now();
                let mut noticed = false;
                while g.active.load(Ordering::Relaxed) && step >= g.credit.get() {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    if !noticed && since.elapsed() > STALL_NOTICE {
                        noticed = true;
                        node.log(&format!(
                            "step {step} waits for credit on {} (accept_until {}): is its readout running and fed by a device?",
                            g.status_topic,
                            g.credit.get()
                        ));
                    }
                    std::thread::sleep(Duration::from_micros(100));
                }
                if stop.load(Ordering::Relaxed) {
                    interrupted = true;
                    break;
                }
            }
        }
        let sent = Instant::now();
        let mut message = Some(pm.message);
        while let Some(m) = message.take() {
            message = outs[pm.topic].try_publish(m)?;
            if message.is_some() {
                blocked += 1;
                if stop.load(Ordering::Relaxed) {
                    break;
                }
            }
        }
        if message.is_some() {
            interrupted = true;
            break;
        }
        t_end = Instant::now();
        counts[pm.topic] += 1;
        if let Some(due) = due {
            timing.push(sent.saturating_duration_since(due).as_secs_f64());
            if let (Some((prev, prev_lt)), Some(r)) = (previous, rate) {
                let recorded = (pm.log_time - prev_lt) as f64 * 1e-9 / r;
                intervals.push(((sent - prev).as_secs_f64() - recorded).abs());
            }
            previous = Some((sent, pm.log_time));
        }
    }
    let wall = (t_end - t0).as_secs_f64();
    // Let the reliable writers deliver (and resend) what is still in flight.
    std::thread::sleep(LINGER);
    timing.sort_by(f64::total_cmp);
    intervals.sort_by(f64::total_cmp);
    let messages: u64 = counts.iter().sum();
    let mut report = ReplayReport {
        messages,
        wall_s: wall,
        messages_per_s: if wall > 0.0 {
            messages as f64 / wall
        } else {
            0.0
        },
        flow_control,
        credit_waits,
        blocked,
        timing_error_p50_s: quantile(&timing, 0.5),
        timing_error_p99_s: quantile(&timing, 0.99),
        timing_error_max_s: timing.last().copied(),
        interval_error_p50_s: quantile(&intervals, 0.5),
        interval_error_p99_s: quantile(&intervals, 0.99),
        interval_error_max_s: intervals.last().copied(),
        interrupted,
        ..empty_report(&plan, rate, args)
    };
    // Remaps may merge recorded topics into one published topic.
    for (t, n) in plan.topics.iter().zip(&counts) {
        *report.topics.entry(t.topic.clone()).or_insert(0) += n;
    }
    Ok(report)
}

/// Resolves once a shutdown was asked for.
async fn stopped(stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        tokio::time::sleep(SLEEP_SLICE).await;
    }
}

/// The report of a replay stopped before it published anything (what a finished one
/// starts from).
fn empty_report(plan: &ReplayPlan, rate: Option<f64>, args: &ReplayOptions) -> ReplayReport {
    ReplayReport {
        file: args.file.display().to_string(),
        topics: plan.topics.iter().map(|t| (t.topic.clone(), 0)).collect(),
        remaps: plan.remaps.clone(),
        recorded_s: plan.recorded_s(),
        rate,
        max: rate.is_none(),
        interrupted: true,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::writer::OfferedQos;
    use crate::recording::{McapRecorder, RecordOptions};
    use crate::wire::msgs::{Header, Time, to_cdr};
    use plan::PlannedMessage;

    fn signal(step: u64) -> Signal {
        Signal {
            header: Header {
                stamp: Time::from_nanos(1_700_000_000_000_000_000 + step),
                frame_id: "src".into(),
            },
            step,
            values: vec![step as f64 * 0.25],
        }
    }

    /// A recording with /a/signal and /a/target (steps 0..n) and one /a/readout_status,
    /// written with log_times slightly out of order.
    fn write(path: &std::path::Path, n: u64) {
        let mut w = McapRecorder::create(path, &RecordOptions::default()).unwrap();
        let [sig, tgt, st] = [
            ("/a/signal", MessageType::Signal, OfferedQos::stream()),
            ("/a/target", MessageType::Signal, OfferedQos::stream()),
            (
                "/a/readout_status",
                MessageType::ReadoutStatus,
                OfferedQos::status(),
            ),
        ]
        .map(|(topic, ty, qos)| w.channel(topic, ty, qos).unwrap());
        for k in 0..n {
            let lt = 1_000 + k * 1_000;
            // The target of step k is logged just before its signal, but written after it.
            w.write(sig, lt, lt, &to_cdr(&signal(k)).unwrap()).unwrap();
            w.write(tgt, lt - 1, lt, &to_cdr(&signal(k + 100)).unwrap())
                .unwrap();
        }
        let status = ReadoutStatus {
            accept_until: 7,
            ..Default::default()
        };
        w.write(st, 1_500, 1_500, &to_cdr(&status).unwrap())
            .unwrap();
        w.finish().unwrap();
    }

    #[test]
    fn a_survey_holds_nothing_for_a_file_in_order_and_streams_the_same_messages() {
        let p = tmp("survey.mcap");
        write(&p, 5);
        let rec = Recording::open(&p).unwrap();
        // Targets are recorded after the signals they precede in log_time: out of order,
        // so the survey holds them, sorted, as build does.
        assert_eq!(
            ReplayPlan::survey(&rec, &[], &[]).unwrap(),
            ReplayPlan::build(&rec, &[], &[]).unwrap()
        );
        let sel = vec!["/a/signal".to_string()];
        let held = ReplayPlan::build(&rec, &sel, &[]).unwrap();
        let mut plan = ReplayPlan::survey(&rec, &sel, &[]).unwrap();
        assert!(plan.messages.is_empty());
        assert_eq!((plan.count, plan.log_times), (held.count, held.log_times));
        assert_eq!(plan.topics, held.topics);
        assert_eq!(plan.recorded_s(), held.recorded_s());
        let streamed: Vec<PlannedMessage> = plan
            .messages_from(Recording::open(&p).unwrap())
            .collect::<Result<_>>()
            .unwrap();
        assert_eq!(streamed, held.messages);
        drop(rec);
        remove(&[&p]);
    }

    /// A file in a directory of this test process (each test removes its files).
    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swrc-replay-unit-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    fn remove(paths: &[&std::path::Path]) {
        for p in paths {
            let _ = std::fs::remove_file(p);
        }
    }

    #[test]
    fn remap_rules_are_checked() {
        assert_eq!(
            parse_remap("/a/signal:=/b/signal").unwrap(),
            ("/a/signal".into(), "/b/signal".into())
        );
        for bad in [
            "/a/signal",
            "/a/signal:=b/signal",
            "a:=/b",
            "/a:=/b c",
            "/a:=",
            ":=/b",
        ] {
            let e = parse_remap(bad).unwrap_err().to_string();
            assert!(e.contains("--remap"), "{bad}: {e}");
        }
        assert!(
            parse_remap("/a/signal=/b/signal")
                .unwrap_err()
                .to_string()
                .contains("from:=to")
        );
    }

    #[test]
    fn plan_selects_remaps_sorts_and_decodes() {
        let p = tmp("plan.mcap");
        write(&p, 5);
        let rec = Recording::open(&p).unwrap();
        let all = ReplayPlan::build(&rec, &[], &[]).unwrap();
        assert_eq!(all.topics.len(), 3);
        assert_eq!(all.messages.len(), 11);
        // log_time order, ties in file order: target k (lt - 1) before signal k.
        let lts: Vec<u64> = all.messages.iter().map(|m| m.log_time).collect();
        assert!(lts.windows(2).all(|w| w[0] <= w[1]), "{lts:?}");
        let first = &all.messages[0];
        assert_eq!(all.topics[first.topic].topic, "/a/target");
        assert_eq!(first.message, AnyMessage::Signal(signal(100)));
        // Replaying the readout's status too: no credit to follow.
        assert!(all.credit_gates().is_empty());

        let sel = vec!["/a/signal".to_string(), "/a/target".to_string()];
        let remaps = vec![
            parse_remap("/a/signal:=/b/signal").unwrap(),
            parse_remap("/a/target:=/b/target").unwrap(),
        ];
        let plan = ReplayPlan::build(&rec, &sel, &remaps).unwrap();
        let names: Vec<&str> = plan.topics.iter().map(|t| t.topic.as_str()).collect();
        assert_eq!(names, ["/b/signal", "/b/target"]);
        assert_eq!(plan.topics[0].messages, 5);
        assert_eq!(plan.remaps["/a/signal"], "/b/signal");
        assert_eq!(
            plan.credit_gates(),
            vec![("/b/readout_status".to_string(), vec![0, 1])]
        );
        let steps: Vec<u64> = plan
            .messages
            .iter()
            .filter(|m| m.topic == 0)
            .filter_map(|m| m.message.step())
            .collect();
        assert_eq!(steps, [0, 1, 2, 3, 4]);
        assert!((plan.recorded_s() - 4_001e-9).abs() < 1e-15);
        drop(rec);
        remove(&[&p]);
    }

    #[test]
    fn plan_errors_name_what_is_recorded() {
        let p = tmp("errors.mcap");
        write(&p, 2);
        let rec = Recording::open(&p).unwrap();
        let remaps =
            |rules: &[&str]| -> Vec<_> { rules.iter().map(|r| parse_remap(r).unwrap()).collect() };
        for (selected, rules, fragments) in [
            (
                &["/a/signals"][..],
                &[][..],
                &["/a/signals", "/a/signal, /a/target"][..],
            ),
            (&[], &["/x:=/y"], &["/x:=/y", "/a/readout_status"]),
            (
                &[],
                &["/a/signal:=/b/signal", "/a/signal:=/c/signal"],
                &["twice"],
            ),
            // Two types on one topic.
            (
                &[],
                &["/a/readout_status:=/a/signal"],
                &["ReadoutStatus", "/a/signal"],
            ),
        ] {
            let selected: Vec<String> = selected.iter().map(|t| t.to_string()).collect();
            let e = ReplayPlan::build(&rec, &selected, &remaps(rules))
                .unwrap_err()
                .to_string();
            assert!(fragments.iter().all(|f| e.contains(f)), "{e}");
        }
        // Two topics of one type may merge.
        let plan = ReplayPlan::build(&rec, &[], &remaps(&["/a/target:=/a/signal"])).unwrap();
        let sig = plan.topics.iter().find(|t| t.topic == "/a/signal").unwrap();
        assert_eq!(sig.recorded, ["/a/signal", "/a/target"]);
        assert_eq!(sig.messages, 4);
        drop(rec);
        remove(&[&p]);
    }

    #[test]
    fn damaged_files_and_bad_flags_give_errors() {
        let p = tmp("cut.mcap");
        write(&p, 50);
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let args = |file: PathBuf| ReplayOptions {
            file,
            rate: 1.0,
            max: false,
            topics: vec![],
            remap: vec![],
            wait: 1.0,
        };
        let e = run(&args(p.clone())).unwrap_err().to_string();
        assert!(e.contains("cut.mcap"), "{e}");
        let e = run(&args(tmp("missing.mcap"))).unwrap_err().to_string();
        assert!(e.contains("missing.mcap"), "{e}");
        let good = tmp("good.mcap");
        write(&good, 2);
        for (rate, wait) in [(0.0, 1.0), (f64::NAN, 1.0), (-1.0, 1.0), (1.0, -1.0)] {
            let mut a = args(good.clone());
            a.rate = rate;
            a.wait = wait;
            assert!(run(&a).is_err());
        }
        let mut a = args(good.clone());
        a.rate = 1e-300;
        let e = run(&a).unwrap_err().to_string();
        assert!(e.contains("--rate"), "{e}");
        let mut a = args(good.clone());
        a.remap = vec!["nope".into()];
        assert!(run(&a).unwrap_err().to_string().contains("from:=to"));
        remove(&[&p, &good]);
    }

    #[test]
    fn a_payload_that_does_not_decode_is_named() {
        let p = tmp("payload.mcap");
        let mut w = McapRecorder::create(&p, &RecordOptions::default()).unwrap();
        let sig = w
            .channel("/a/signal", MessageType::Signal, OfferedQos::stream())
            .unwrap();
        w.write(sig, 10, 10, &to_cdr(&signal(0)).unwrap()).unwrap();
        w.write(sig, 20, 20, &[0, 1, 0, 0, 9]).unwrap();
        w.finish().unwrap();
        let rec = Recording::open(&p).unwrap();
        let e = ReplayPlan::build(&rec, &[], &[]).unwrap_err().to_string();
        assert!(
            e.contains("/a/signal") && e.contains("message 2") && e.contains("log_time 20"),
            "{e}"
        );
        drop(rec);
        remove(&[&p]);
    }

    #[test]
    fn quantiles_use_the_nearest_rank() {
        assert_eq!(quantile(&[], 0.5), None);
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), Some(50.0));
        assert_eq!(quantile(&v, 0.99), Some(99.0));
        assert_eq!(quantile(&v, 1.0), Some(100.0));
        assert_eq!(quantile(&[3.0], 0.99), Some(3.0));
    }
}
