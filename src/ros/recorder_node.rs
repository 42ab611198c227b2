//! `recorder`: logs the graph's topics to an MCAP file in the ROS 2 profile (DESIGN §6).
//!
//! It records the serialized bytes it receives, as rosbag2 does: one raw DDS reader per
//! topic (`crate::ros::raw`), never decoded into a message. A taker thread waits on the
//! readers' wake-ups and, while samples flow, takes from those that woke about once a
//! millisecond (one batch per pass, not one wake and one channel message per sample) and
//! hands the batch to a writer thread, which checks each payload only as far as it must
//! (size, encapsulation, a body that decodes; `raw::check_payload`), compresses chunks and
//! closes the open chunk every `flush_period`, so a recorder killed with SIGKILL leaves a
//! file readable up to its last complete chunk. A payload that fails the check is not written (as before, when the
//! typed subscription dropped a sample that did not decode) and is counted per topic and
//! reason in the closing report. On SIGINT / SIGTERM it keeps taking messages until the
//! graph has been quiet for `drain` seconds, then writes the summary and closes the file.
//!
//! `recorder_status` reports progress and a flow-control credit: a source started with
//! `wait_for_recorder` waits until the recorder has a publisher on every topic and never
//! runs more than `window` steps ahead of what has been written, so nothing is lost and the
//! writer's queue (its memory) stays bounded however long the run.

use crate::launch::ros_args::{ParamValue, RosArgs};
use crate::recording::writer::{ChunkCompression, MAX_MESSAGE_BYTES, OfferedQos, Overwrite};
use crate::recording::{McapRecorder, MessageType, RUN_METADATA, RecordOptions};
use crate::ros::node::{RosNode, now_ns, shutdown_signal, status_qos, stream_qos};
use crate::ros::params::NodeParams;
use crate::ros::raw::{Malformed, RawReader, check_payload, raw_subscription};
use crate::wire::FLOW_WINDOW;
use crate::wire::msgs::{Header, RecorderStatus};
use crate::{Error, Result};
use ros2_client::dds::rustdds::mio1;
use ros2_client::qos::History;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The graph's topics (relative to the recorder's namespace) and their types.
pub const GRAPH_TOPICS: [(&str, MessageType); 7] = [
    ("signal", MessageType::Signal),
    ("target", MessageType::Signal),
    ("current", MessageType::CurrentWaveform),
    ("readout", MessageType::ContactReadout),
    ("prediction", MessageType::Signal),
    ("device_status", MessageType::DeviceStatus),
    ("readout_status", MessageType::ReadoutStatus),
];

/// The node's own parameters (besides the run config's keys, kept as run metadata).
pub fn own_parameters() -> Vec<(&'static str, ParamValue)> {
    vec![
        ("output", ParamValue::Str(String::new())),
        // Replace an existing output file (never one another recorder holds locked).
        ("overwrite", ParamValue::Bool(false)),
        // Topics as `name` or `name:Type`; empty: the graph's topics.
        ("topics", ParamValue::StrArray(Vec::new())),
        ("compression", ParamValue::Str("zstd".into())),
        ("chunk_size", ParamValue::Int(1 << 20)),
        ("flush_period", ParamValue::Double(1.0)),
        ("status_period", ParamValue::Double(0.5)),
        ("window", ParamValue::Int(FLOW_WINDOW as i64)),
        ("drain", ParamValue::Double(0.5)),
        // The graph's readout settings, written as run metadata for `swrc eval`.
        ("task", ParamValue::Str(String::new())),
        ("solver", ParamValue::Str("lstsq".into())),
        ("rls_delta", ParamValue::Double(1e-20)),
    ]
}

/// Runs the recorder until SIGINT / SIGTERM.
///
/// # Errors
/// Bad parameters, a file that cannot be written, middleware failure.
pub fn run(args: RosArgs) -> Result<()> {
    crate::ros::node::runtime()?.block_on(serve(args))
}

/// One topic to record.
#[derive(Debug, Clone)]
struct TopicSpec {
    name: String,
    ty: MessageType,
}

/// Parses `name` or `name:Type`.
fn topic_spec(s: &str) -> Result<TopicSpec> {
    let (name, ty) = match s.rsplit_once(':') {
        Some((n, t)) => {
            let ty = MessageType::ALL
                .into_iter()
                .find(|m| m.short_name() == t)
                .ok_or_else(|| {
                    Error::invalid(
                        "topics",
                        s,
                        "name or name:Type with Type one of Signal, CurrentWaveform, ContactReadout, DeviceStatus, ReadoutStatus, RecorderStatus",
                    )
                })?;
            (n.to_string(), ty)
        }
        None => {
            let base = s.rsplit('/').next().unwrap_or(s);
            let ty = GRAPH_TOPICS
                .iter()
                .find(|(n, _)| *n == base)
                .map(|(_, t)| *t)
                .ok_or_else(|| {
                    Error::invalid(
                        "topics",
                        s,
                        "a graph topic (signal, target, current, readout, prediction, device_status, readout_status) or name:Type",
                    )
                })?;
            (s.to_string(), ty)
        }
    };
    if name.is_empty() {
        return Err(Error::invalid("topics", s, "a non-empty topic name"));
    }
    Ok(TopicSpec { name, ty })
}

/// A sample on its way to the writer thread, as received.
struct Received {
    topic: usize,
    /// When DDS received it, ns since the Unix epoch.
    log_time: u64,
    /// The sender's DDS source timestamp, if it gave one.
    source_ns: Option<u64>,
    /// Encapsulation header and body; empty for a sample RustDDS refused (an encapsulation
    /// other than CDR_LE / CDR_BE), which the writer's check counts as such.
    data: Vec<u8>,
}

/// What the writer thread is handed.
enum Item {
    /// Every sample one pass of the taker found, in the order taken per topic.
    Batch(Vec<Received>),
    Flush,
}

/// Pause between the taker's passes while samples flow: batches of about a millisecond
/// of traffic, for a delay nothing downstream of the recorder waits on.
const TAKE_PERIOD: Duration = Duration::from_millis(1);

/// Longest wait for a wake-up, so a `stop` is seen this soon when nothing arrives.
const IDLE_PERIOD: Duration = Duration::from_millis(5);

/// Most samples of one topic one pass takes, so a flood on one topic neither starves the
/// others nor makes one batch unbounded.
const MAX_PER_PASS: usize = 4096;

/// Keep-last depth of the recorder's data subscriptions. The credit keeps every data topic
/// within `window + DOWNSTREAM_SLACK` steps of what has been written, well inside this, so
/// no sample is overwritten before the recorder takes it however late it takes it.
pub const RECORDER_DEPTH: usize = 16 * 1024;

/// How far the topics downstream of the input (`current`, `readout`, `prediction`) may lag
/// the credit on top of `window`: the graph's own latency and the readout's lookahead (a
/// Lorenz episode reads its whole teacher window, 2401 steps, before encoding its first
/// step), so the recorder never holds a run back the readout itself would let through.
pub const DOWNSTREAM_SLACK: u64 = 4096;

/// A topic that has not delivered for this long has stopped (a mode change, the end of a
/// test block) and no longer holds the credit back.
const IDLE: Duration = Duration::from_millis(500);

/// Which part of the credit a topic takes part in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// `signal`, `target`: the steps the credit gates.
    Input,
    /// Other per-step data topics.
    Downstream,
    /// Status topics (no step).
    Status,
}

/// What the writer has done, shared with the status task.
#[derive(Debug, Clone)]
struct Progress {
    counts: Vec<u64>,
    roles: Vec<Role>,
    /// Last step written of each data topic, and when.
    last_step: Vec<Option<(u64, Instant)>>,
    messages: u64,
    /// Payloads refused per topic: oversize, bad encapsulation, undecodable body.
    malformed: Vec<[u64; 3]>,
    bytes: u64,
    chunks: u64,
    error: Option<String>,
}

impl Progress {
    fn new(roles: Vec<Role>) -> Self {
        Progress {
            counts: vec![0; roles.len()],
            last_step: vec![None; roles.len()],
            malformed: vec![[0; 3]; roles.len()],
            roles,
            messages: 0,
            bytes: 0,
            chunks: 0,
            error: None,
        }
    }

    /// Steps below this may be published: `window` past the slowest input topic written,
    /// and `window + DOWNSTREAM_SLACK` past the slowest downstream topic still flowing, so
    /// a writer that falls behind holds the source back before any subscription's history
    /// could overflow.
    fn accept_until(&self, window: u64, now: Instant) -> u64 {
        let mut credit = None::<u64>;
        for (role, last) in self.roles.iter().zip(&self.last_step) {
            let Some((step, at)) = *last else { continue };
            let c = match role {
                Role::Input => step + 1 + window,
                Role::Downstream if now.duration_since(at) < IDLE => {
                    step + 1 + window + DOWNSTREAM_SLACK
                }
                _ => continue,
            };
            credit = Some(credit.map_or(c, |x| x.min(c)));
        }
        credit.unwrap_or(window)
    }
}

/// The taker: waits for the readers' wake-ups and takes from those that woke (each one
/// drained before it is read, so a sample arriving after its take wakes it again), until
/// `stop`; what one pass found goes to the writer as one batch. It only moves bytes;
/// checking and writing are the writer thread's.
fn take_loop(
    readers: Vec<RawReader>,
    mut poll: mio1::Poll,
    tx: tokio::sync::mpsc::Sender<Item>,
    stop: Arc<AtomicBool>,
) {
    let mut events = mio1::Events::with_capacity(readers.len().max(1));
    // Samples received before registering raised no event: the first pass reads them all.
    let mut ready = vec![true; readers.len()];
    loop {
        // Read before the pass, so the pass after `stop` is set still takes everything
        // received up to then.
        let stopping = stop.load(Ordering::Acquire);
        let wait = if stopping || ready.contains(&true) {
            Duration::ZERO
        } else {
            IDLE_PERIOD
        };
        if let Err(e) = poll.poll(&mut events, Some(wait)) {
            // Interrupted by a signal, or (never seen) a failing poll: read every reader
            // after a pause, as a polling taker would, rather than lose a wake-up.
            if e.kind() != std::io::ErrorKind::Interrupted {
                std::thread::sleep(TAKE_PERIOD);
            }
            events.clear();
            ready.fill(true);
        }
        for ev in &events {
            if let Some(x) = ready.get_mut(ev.token().0) {
                *x = true;
            }
        }
        if stopping {
            ready.fill(true);
        }
        let mut batch = Vec::new();
        for (topic, r) in readers.iter().enumerate() {
            if !std::mem::take(&mut ready[topic]) {
                continue;
            }
            r.drain_notifications();
            let mut taken = 0;
            while taken < MAX_PER_PASS {
                let (data, source_ns, received) = match r.try_take() {
                    Ok(Some(t)) => (t.data, t.source_ns, t.received_ns),
                    Ok(None) => break,
                    Err(_) => (Vec::new(), None, None),
                };
                batch.push(Received {
                    topic,
                    log_time: received.unwrap_or_else(now_ns),
                    source_ns,
                    data,
                });
                taken += 1;
            }
            // Its wake-up was spent on this pass: what is left is read on the next.
            ready[topic] = taken == MAX_PER_PASS;
        }
        let idle = batch.is_empty();
        if !idle && tx.blocking_send(Item::Batch(batch)).is_err() {
            return;
        }
        if stopping {
            return;
        }
        if !idle {
            std::thread::sleep(TAKE_PERIOD);
        }
    }
}

/// Index of a [`Malformed`] reason in [`Progress::malformed`].
fn reason_index(m: Malformed) -> usize {
    match m {
        Malformed::Oversize => 0,
        Malformed::Encapsulation => 1,
        Malformed::Body => 2,
    }
}

async fn serve(args: RosArgs) -> Result<()> {
    let params = NodeParams::parse(&args.params, &own_parameters())?;
    let output = params.str("output");
    if output.is_empty() {
        return Err(Error::invalid(
            "output",
            "(empty)",
            "the MCAP file to write (-p output:=FILE, or swrc record -o FILE)",
        ));
    }
    let opts = RecordOptions {
        compression: ChunkCompression::parse(&params.str("compression"))?,
        chunk_size: params.u64("chunk_size"),
    };
    opts.validate()?;
    let period = |key: &str| -> Result<Duration> {
        let v = params.f64(key);
        if !(v.is_finite() && (0.01..=3600.0).contains(&v)) {
            return Err(Error::invalid(key, v, "0.01 ..= 3600 s"));
        }
        Ok(Duration::from_secs_f64(v))
    };
    let (flush_period, status_period, drain) = (
        period("flush_period")?,
        period("status_period")?,
        period("drain")?,
    );
    let window = params.u64("window").max(1);
    let specs: Vec<TopicSpec> = match params.own.get("topics") {
        Some(ParamValue::StrArray(t)) if !t.is_empty() => {
            t.iter().map(|s| topic_spec(s)).collect::<Result<_>>()?
        }
        Some(ParamValue::Str(s)) if !s.is_empty() => s
            .split(',')
            .map(|s| topic_spec(s.trim()))
            .collect::<Result<_>>()?,
        _ => GRAPH_TOPICS
            .iter()
            .map(|(n, t)| TopicSpec {
                name: n.to_string(),
                ty: *t,
            })
            .collect(),
    };
    // The file is created and locked before any participant exists, so a refused output
    // (it exists, or another recorder holds it) touches neither the file nor the network.
    let overwrite = if params.bool("overwrite") {
        Overwrite::Yes
    } else {
        Overwrite::No
    };
    let mut recorder = McapRecorder::create_with(std::path::Path::new(&output), &opts, overwrite)?;
    let mut node = RosNode::new("recorder", args, &params.declared)?;
    let fqns: Vec<String> = specs
        .iter()
        .map(|s| node.resolve(&s.name))
        .collect::<Result<_>>()?;

    let channels = specs
        .iter()
        .zip(&fqns)
        .map(|(s, fqn)| recorder.channel(fqn, s.ty, OfferedQos::for_type(s.ty)))
        .collect::<Result<Vec<_>>>()?;
    let task = params.str("task");
    if !task.is_empty() {
        let mut md = BTreeMap::new();
        md.insert("task".into(), task.clone());
        md.insert("solver".into(), params.str("solver"));
        md.insert("rls_delta".into(), format!("{:e}", params.f64("rls_delta")));
        md.insert("namespace".into(), node.namespace.clone());
        md.insert("config".into(), serde_json::to_string(&params.config)?);
        md.insert("swrc_version".into(), env!("CARGO_PKG_VERSION").into());
        recorder.write_metadata(RUN_METADATA, md)?;
    }
    recorder.flush()?;

    // Counted in batches; what they hold is bounded by the credit, which follows what has
    // been written.
    let (tx, mut rx) = tokio::sync::mpsc::channel::<Item>(4 * window as usize + 64);
    let is_input = |s: &TopicSpec| {
        let base = s.name.rsplit('/').next().unwrap_or(&s.name);
        s.ty == MessageType::Signal && (base == "signal" || base == "target")
    };
    let any_input = specs.iter().any(is_input);
    let roles: Vec<Role> = specs
        .iter()
        .map(|s| match s.ty {
            _ if is_input(s) => Role::Input,
            // Without the graph's input topics, every Signal topic is an input.
            MessageType::Signal if !any_input => Role::Input,
            ty if ty.is_data() => Role::Downstream,
            _ => Role::Status,
        })
        .collect();
    let progress = Arc::new(Mutex::new(Progress::new(roles)));
    let types: Vec<MessageType> = specs.iter().map(|s| s.ty).collect();
    // The writer thread: checks, compression and file I/O, apart from both the DDS
    // receive thread and the taker, so a chunk being compressed never delays a take.
    let writer = {
        let progress = progress.clone();
        std::thread::spawn(move || -> Result<crate::recording::writer::WriteSummary> {
            let mut since_flush = Instant::now();
            let n = types.len();
            // Kept here and published once per batch, not locked per message.
            let (mut counts, mut malformed) = (vec![0u64; n], vec![[0u64; 3]; n]);
            let mut last_step: Vec<Option<u64>> = vec![None; n];
            let mut messages = 0u64;
            while let Some(item) = rx.blocking_recv() {
                let r = match item {
                    Item::Batch(batch) => {
                        let mut touched = vec![false; n];
                        let mut r = Ok(());
                        for m in batch {
                            let checked = match check_payload(types[m.topic], &m.data) {
                                Ok(c) => c,
                                Err(why) => {
                                    malformed[m.topic][reason_index(why)] += 1;
                                    continue;
                                }
                            };
                            // The header stamp when DDS gives no source timestamp.
                            let publish_time = m.source_ns.unwrap_or(checked.stamp_ns);
                            r = recorder.write(
                                channels[m.topic],
                                m.log_time,
                                publish_time,
                                &m.data,
                            );
                            if r.is_err() {
                                break;
                            }
                            counts[m.topic] += 1;
                            messages += 1;
                            if let Some(step) = checked.step {
                                last_step[m.topic] = Some(step);
                                touched[m.topic] = true;
                            }
                        }
                        let now = Instant::now();
                        let mut p = progress.lock().unwrap_or_else(|e| e.into_inner());
                        p.counts.clone_from(&counts);
                        p.malformed.clone_from(&malformed);
                        p.messages = messages;
                        for (i, _) in touched.iter().enumerate().filter(|(_, t)| **t) {
                            p.last_step[i] = last_step[i].map(|s| (s, now));
                        }
                        r
                    }
                    Item::Flush => {
                        if since_flush.elapsed() < flush_period / 2 {
                            continue;
                        }
                        since_flush = Instant::now();
                        recorder.flush().map(|()| {
                            let mut p = progress.lock().unwrap_or_else(|e| e.into_inner());
                            p.bytes = recorder.file_bytes();
                            p.chunks = recorder.chunks();
                        })
                    }
                };
                if let Err(e) = r {
                    progress.lock().unwrap_or_else(|e| e.into_inner()).error = Some(e.to_string());
                    return Err(e);
                }
            }
            recorder.finish()
        })
    };

    let mut readers = Vec::new();
    let mut limits = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let qos = match OfferedQos::for_type(s.ty) {
            q if q == OfferedQos::stream() => stream_qos().history(History::KeepLast {
                depth: RECORDER_DEPTH,
            }),
            _ => status_qos(),
        };
        // A sample the writer would refuse is refused by the DDS reader before reassembly,
        // and counted, instead of ending the recording.
        let (reader, limit) =
            raw_subscription(&mut node, &s.name, s.ty, qos, MAX_MESSAGE_BYTES as usize)?;
        limits.push((fqns[i].clone(), limit));
        readers.push(reader);
    }
    let poll = mio1::Poll::new().map_err(|e| Error::middleware("recorder poll", e))?;
    for (i, r) in readers.iter_mut().enumerate() {
        r.register(poll.registry(), mio1::Token(i))?;
    }
    let stop_taking = Arc::new(AtomicBool::new(false));
    let taker = {
        let (tx, stop) = (tx.clone(), stop_taking.clone());
        std::thread::spawn(move || take_loop(readers, poll, tx, stop))
    };
    let status_pub = node.publisher::<RecorderStatus>("recorder_status", status_qos())?;
    node.log(&format!(
        "recording {} topics to {output} ({:?}, {} B chunks): {}",
        fqns.len(),
        opts.compression,
        opts.chunk_size,
        fqns.join(", ")
    ));

    let status_of = |p: &Progress, ready: bool, closed: bool| RecorderStatus {
        header: Header::now("recorder"),
        path: output.clone(),
        topics: fqns.clone(),
        counts: p.counts.clone(),
        messages: p.messages,
        bytes: p.bytes,
        chunks: p.chunks,
        accept_until: p.accept_until(window, Instant::now()),
        ready,
        closed,
    };
    let mut ready = false;
    let mut matched_at: Option<Instant> = None;
    let mut status_tick = tokio::time::interval(status_period);
    let mut flush_tick = tokio::time::interval(flush_period);
    let mut poll = tokio::time::interval(Duration::from_millis(5));
    let shutdown = shutdown_signal();
    tokio::pin!(shutdown);
    let mut last_grant = 0u64;
    let credit_step = (window / 4).max(1);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = status_tick.tick() => {}
            _ = flush_tick.tick() => {
                if tx.send(Item::Flush).await.is_err() {
                    break;
                }
                continue;
            }
            _ = poll.tick() => {
                if !ready {
                    let all = fqns.iter().all(|t| node.node.publisher_count(t) > 0);
                    match (all, matched_at) {
                        (true, None) => matched_at = Some(Instant::now()),
                        (false, _) => matched_at = None,
                        // Discovery saw every writer; give the readers a moment to match them.
                        (true, Some(t)) if t.elapsed() > Duration::from_millis(300) => {
                            ready = true;
                            node.log("every topic has a publisher: ready");
                        }
                        _ => {}
                    }
                }
                let p = progress.lock().unwrap_or_else(|e| e.into_inner()).clone();
                if let Some(e) = &p.error {
                    return Err(Error::format("recorder", e));
                }
                // Send the credit as it grows, as the readout does.
                let grant = p.accept_until(window, Instant::now());
                if !(ready && grant >= last_grant + credit_step) {
                    continue;
                }
                last_grant = grant;
            }
        }
        let p = progress.lock().unwrap_or_else(|e| e.into_inner()).clone();
        if let Err(e) = status_pub.async_publish(status_of(&p, ready, false)).await {
            eprintln!("[recorder] status publish failed: {e:?}");
        }
    }
    // Drain: the graph's last messages (the readout's final status) may still be in flight.
    let t_stop = Instant::now();
    let mut seen = u64::MAX;
    let mut quiet_since = Instant::now();
    while t_stop.elapsed() < Duration::from_secs(5) {
        tokio::time::sleep(Duration::from_millis(20)).await;
        let n = progress.lock().unwrap_or_else(|e| e.into_inner()).messages;
        if n != seen {
            seen = n;
            quiet_since = Instant::now();
        } else if quiet_since.elapsed() >= drain {
            break;
        }
    }
    stop_taking.store(true, Ordering::Release);
    // The taker blocks only on a full queue, which the writer keeps draining.
    let _ = tokio::task::spawn_blocking(move || taker.join()).await;
    drop(tx);
    let summary = writer
        .join()
        .map_err(|_| Error::format("recorder", "the writer thread panicked"))??;
    let mut p = progress.lock().unwrap_or_else(|e| e.into_inner()).clone();
    p.bytes = summary.file_bytes;
    p.chunks = summary.chunks;
    let _ = status_pub.async_publish(status_of(&p, ready, true)).await;
    node.log(&format!(
        "closed {output}: {} messages, {} bytes, {} chunks",
        summary.messages, summary.file_bytes, summary.chunks
    ));
    let mut oversize = BTreeMap::new();
    for (name, l) in limits.iter().filter(|(_, l)| l.rejected() > 0) {
        node.log(&format!(
            "{name}: {} samples over {MAX_MESSAGE_BYTES} bytes refused, not recorded (last announced {} bytes)",
            l.rejected(),
            l.last_size()
        ));
        oversize.insert(name.as_str(), l.rejected());
    }
    let mut malformed = BTreeMap::new();
    for (name, m) in fqns
        .iter()
        .zip(&p.malformed)
        .filter(|(_, m)| m.iter().sum::<u64>() > 0)
    {
        node.log(&format!(
            "{name}: samples refused, not recorded: {} over {MAX_MESSAGE_BYTES} bytes, {} with an encapsulation other than CDR_LE / CDR_BE, {} whose body does not decode",
            m[0], m[1], m[2]
        ));
        malformed.insert(
            name.as_str(),
            serde_json::json!({"oversize": m[0], "encapsulation": m[1], "body": m[2]}),
        );
    }
    let topics: BTreeMap<&str, u64> = fqns
        .iter()
        .map(String::as_str)
        .zip(p.counts.iter().copied())
        .collect();
    println!(
        "{}",
        serde_json::json!({
            "output": output,
            "messages": summary.messages,
            "payload_bytes": summary.payload_bytes,
            "file_bytes": summary.file_bytes,
            "chunks": summary.chunks,
            "topics": topics,
            "refused_oversize": oversize,
            "refused_malformed": malformed,
        })
    );
    // Let the final status reach its subscribers.
    tokio::time::sleep(Duration::from_millis(100)).await;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_specs() {
        let s = topic_spec("/ns/readout").unwrap();
        assert_eq!(
            (s.name.as_str(), s.ty),
            ("/ns/readout", MessageType::ContactReadout)
        );
        let s = topic_spec("other:Signal").unwrap();
        assert_eq!((s.name.as_str(), s.ty), ("other", MessageType::Signal));
        let err = |s| topic_spec(s).unwrap_err().to_string();
        assert!(err("other").contains("name:Type"));
        assert!(err("x:Nope").contains("Nope"));
        assert!(topic_spec(":Signal").is_err());
    }

    #[test]
    fn credit_follows_the_slowest_written_topic() {
        let mut p = Progress::new(vec![
            Role::Input,
            Role::Downstream,
            Role::Input,
            Role::Status,
        ]);
        let now = Instant::now();
        assert_eq!(p.accept_until(512, now), 512);
        p.last_step[0] = Some((100, now));
        assert_eq!(p.accept_until(512, now), 613);
        p.last_step[2] = Some((40, now));
        assert_eq!(p.accept_until(512, now), 553);
        // A downstream topic lagging by less than the slack does not hold the inputs back...
        p.last_step[1] = Some((0, now));
        assert_eq!(p.accept_until(512, now), 553);
        // ... one lagging by more does ...
        p.last_step[2] = Some((9000, now));
        p.last_step[0] = Some((9000, now));
        assert_eq!(p.accept_until(512, now), 1 + 512 + DOWNSTREAM_SLACK);
        // ... until it has stopped delivering.
        assert_eq!(p.accept_until(512, now + IDLE * 2), 9513);
        // Status topics never count.
        p.last_step[3] = Some((0, now));
        assert_eq!(p.accept_until(512, now + IDLE * 2), 9513);
    }
}
