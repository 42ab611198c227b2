//! `reservoir_readout`: subscribes `signal`, `target` and `readout`, publishes `current`,
//! `prediction` and `readout_status`. The logic lives in [`ReadoutCore`]; this file wires
//! it to DDS, applies `mode` changes made while running, and reports when the schedule ends.

use crate::Result;
use crate::config::ReadoutSolver;
use crate::launch::ros_args::{ParamValue, RosArgs};
use crate::protocol::messages::{Mode, OnGap, Output, ReadoutCore, Task};
use crate::ros::node::{RosNode, now_ns, shutdown_signal, status_qos, stream_qos};
use crate::ros::pairing::{Partner, Verdict, gid_text, participant_of};
use crate::ros::params::NodeParams;
use crate::wire::FLOW_WINDOW;
use crate::wire::latency::LatencyHistogram;
use crate::wire::msgs::{
    ContactReadout, CurrentWaveform, DeviceStatus, Header, ReadoutStatus, Signal,
};
use futures::StreamExt;
use std::time::{Duration, Instant};

/// The node's own parameters (besides the run config's keys).
pub fn own_parameters() -> Vec<(&'static str, ParamValue)> {
    vec![
        ("task", ParamValue::Str("narma10".into())),
        ("mode", ParamValue::Str("auto".into())),
        ("solver", ParamValue::Str("lstsq".into())),
        // Far below the rank cutoff squared: the cutoff, not the prior, regularises, as offline.
        ("rls_delta", ParamValue::Double(1e-20)),
        ("window", ParamValue::Int(FLOW_WINDOW as i64)),
        ("status_period", ParamValue::Double(0.5)),
        ("exit_when_done", ParamValue::Bool(false)),
        ("plot", ParamValue::Str(String::new())),
        // Ends the run after this many readouts (0: the task's schedule decides).
        ("stop_after", ParamValue::Int(0)),
        // Seconds a sent step may wait for its readout once the device has nothing older
        // to answer (0: from the backend, see `default_deadline`).
        ("step_deadline", ParamValue::Double(0.0)),
        // What a step that missed its deadline (or that the stream skipped) does: fail or skip.
        ("on_gap", ParamValue::Str("fail".into())),
        // SCHED_FIFO priority of the process (0: the default scheduler), see
        // `set_realtime_priority`.
        (crate::ros::node::REALTIME_PRIORITY, ParamValue::Int(0)),
    ]
}

/// The step deadline when `step_deadline` is 0: generous multiples of a step's expected
/// wall time (the response backend answers in microseconds; an llg step integrates a
/// mesh for `nv` slots and can take seconds).
pub fn default_deadline(cfg: &crate::config::RunConfig) -> Duration {
    match cfg.backend {
        crate::config::Backend::Llg => Duration::from_secs(300),
        _ => Duration::from_secs(10),
    }
}

enum Event {
    Signal(Signal),
    Target(Signal),
    Readout(ContactReadout, ros2_client::Gid),
    Device(DeviceStatus, ros2_client::Gid),
}

/// Runs the readout node until its schedule is done (with `exit_when_done`) or SIGINT.
///
/// # Errors
/// Bad parameters or middleware failure.
pub fn run(args: RosArgs) -> Result<()> {
    crate::ros::node::data_path_runtime("reservoir_readout", &args, &own_parameters())?
        .block_on(serve(args))
}

fn forward<M: crate::wire::msgs::SpinwaveMessage>(
    sub: ros2_client::Subscription<M>,
    tx: tokio::sync::mpsc::UnboundedSender<Event>,
    wrap: fn(M, ros2_client::Gid) -> Event,
) {
    tokio::spawn(async move {
        let mut stream = Box::pin(sub.async_stream());
        while let Some(item) = stream.next().await {
            match item {
                Ok((m, info)) => {
                    if tx.send(wrap(m, info.publisher_gid())).is_err() {
                        break;
                    }
                }
                Err(e) => eprintln!("[reservoir_readout] read error: {e:?}"),
            }
        }
    });
}

async fn serve(args: RosArgs) -> Result<()> {
    let params = NodeParams::parse(&args.params, &own_parameters())?;
    let task = Task::parse(&params.str("task"))?;
    let mut core = ReadoutCore::new(
        &params.config,
        task,
        ReadoutSolver::parse(&params.str("solver"))?,
        params.f64("rls_delta"),
        params.u64("window"),
    )?;
    let mut mode = Mode::parse(&params.str("mode"))?;
    core.set_mode(mode);
    core.set_on_gap(OnGap::parse(&params.str("on_gap"))?);
    let deadline = match params.f64("step_deadline") {
        d if d == 0.0 => default_deadline(&params.config),
        d if d.is_finite() && d > 0.0 && d <= 86_400.0 => Duration::from_secs_f64(d),
        d => {
            return Err(crate::Error::invalid(
                "step_deadline",
                d,
                "seconds in (0, 86400], or 0 for the backend's default",
            ));
        }
    };
    let check: crate::ros::node::ParameterCheck = Box::new(|name, value| match (name, value) {
        ("mode", ros2_client::ParameterValue::String(m)) => {
            Mode::parse(m).err().map(|e| e.to_string())
        }
        ("mode", other) => Some(format!("mode must be a string, got {other:?}")),
        // Everything else is fixed when the node starts.
        (n, _) => Some(format!(
            "{n} is read at start-up; restart the node to change it"
        )),
    });
    let mut node =
        RosNode::with_validator("reservoir_readout", args, &params.declared, Some(check))?;
    let current_pub = node.publisher::<CurrentWaveform>("current", stream_qos())?;
    let prediction_pub = node.publisher::<Signal>("prediction", stream_qos())?;
    let status_pub = node.publisher::<ReadoutStatus>("readout_status", status_qos())?;
    let readout_sub = node.subscription::<ContactReadout>("readout", stream_qos())?;
    // Currents sent before the device listens would be lost (volatile QoS): wait for it.
    node.log(&format!(
        "waiting for a device on {} / {}",
        node.resolve("current")?,
        node.resolve("readout")?
    ));
    let shutdown = shutdown_signal();
    tokio::pin!(shutdown);
    tokio::select! {
        _ = &mut shutdown => return Ok(()),
        r = async {
            node.wait_for_subscriber("current").await?;
            node.wait_for_publisher("readout").await?;
            tokio::time::sleep(Duration::from_millis(300)).await;
            Ok::<(), crate::Error>(())
        } => r?,
    }
    let signal_sub = node.subscription::<Signal>("signal", stream_qos())?;
    let target_sub = node.subscription::<Signal>("target", stream_qos())?;
    let device_sub = node.subscription::<DeviceStatus>("device_status", status_qos())?;
    node.log(&format!(
        "device found; {} mode, {} steps scheduled, solver {}, step deadline {} s, on_gap {}",
        mode.name(),
        core.total_steps(),
        params.str("solver"),
        deadline.as_secs_f64(),
        params.str("on_gap")
    ));

    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<Event>();
    forward(signal_sub, tx.clone(), |m, _| Event::Signal(m));
    forward(target_sub, tx.clone(), |m, _| Event::Target(m));
    forward(device_sub, tx.clone(), Event::Device);
    forward(readout_sub, tx, Event::Readout);

    let period = Duration::from_secs_f64(params.f64("status_period").clamp(0.01, 60.0));
    let mut ticker = tokio::time::interval(period);
    let mut param_poll = tokio::time::interval(Duration::from_millis(100));
    let started = Instant::now();
    // The device this run pairs with: the writer of the first readout. Readouts from any
    // other writer are counted, named in the log and the final JSON, and never used.
    let mut devices = Partner::default();
    // What each device process last said about itself (by DDS participant).
    let mut device_settings: std::collections::BTreeMap<[u8; 12], String> = Default::default();
    let mut last_partner_readout = Instant::now();
    // The last readout of the paired device, and the first foreign one after it.
    let mut partner_last: Option<(u64, f64)> = None;
    let mut foreign_since: Option<(String, u64, f64)> = None;
    let mut last_grant = 0u64;
    let credit_step = (params.u64("window") / 4).max(1);
    // Step, monotonic and wall-clock time of each current in flight (allocated once: the
    // credit window bounds how many are).
    let mut sent_at: std::collections::VecDeque<(u64, Instant, u64)> =
        std::collections::VecDeque::with_capacity(params.u64("window").min(1 << 16) as usize + 1);
    let mut latencies = LatencyHistogram::default();
    // The two legs of a step, split at the device's readout stamp (taken after its
    // compute; same host, same wall clock): current out -> device done, and device done
    // -> readout in.
    let mut to_device = LatencyHistogram::default();
    let mut from_device = LatencyHistogram::default();
    let stop_after = params.u64("stop_after");
    let mut first_encode: Option<Instant> = None;
    loop {
        let outputs = tokio::select! {
            _ = &mut shutdown => break,
            _ = ticker.tick() => {
                publish_status(&status_pub, &core).await;
                continue;
            }
            _ = param_poll.tick() => {
                if let Some(ros2_client::ParameterValue::String(m)) = node.node.get_parameter("mode")
                    && m != mode.name()
                {
                    match Mode::parse(&m) {
                        Ok(new) => {
                            node.log(&format!("mode {} -> {}", mode.name(), new.name()));
                            mode = new;
                            core.set_mode(new);
                        }
                        Err(e) => node.log(&format!("ignored mode change: {e}")),
                    }
                }
                let Some(n) = core.awaited() else { continue };
                // Waiting since the step went out or the device last answered, whichever
                // is later: a slow device answering in order is not late.
                let sent = sent_at.iter().find(|(s, ..)| *s == n).map(|p| p.1);
                let since = sent.map_or(last_partner_readout, |t| t.max(last_partner_readout));
                if since.elapsed() <= deadline {
                    continue;
                }
                let why = format!(
                    "not answered within the step deadline of {} s",
                    deadline.as_secs_f64()
                );
                node.log(&format!("step {n}: {why}"));
                if let Some((g, step, sim)) = &foreign_since {
                    // The step is lost whatever the policy: count it before failing.
                    core.status.gaps += 1;
                    core.fail(format!(
                        "step {n}: {why}; the paired device {} last answered step {} but writer {g} answers since step {step} with sim_time {sim} s: a restarted or replaced device ends the run",
                        devices.partner().map(|p| gid_text(&p)).unwrap_or_else(|| "(none)".into()),
                        partner_last.map_or_else(|| "(none)".into(), |p| p.0.to_string()),
                    ));
                    Ok(Vec::new())
                } else {
                    while sent_at.front().is_some_and(|(s, ..)| *s <= n) {
                        sent_at.pop_front();
                    }
                    // The next step's wait starts now.
                    last_partner_readout = Instant::now();
                    core.lose_readouts(n, n + 1, &why)
                }
            }
            ev = rx.recv() => {
                let Some(ev) = ev else { break };
                match ev {
                    Event::Signal(m) => core.on_signal(&m),
                    Event::Target(m) => core.on_target(&m),
                    Event::Device(d, gid) => {
                        device_settings.insert(
                            participant_of(&gid),
                            format!(
                                "{} backend, {} contacts, theta {} s, {} processed",
                                d.backend, d.contacts, d.slot_duration, d.processed
                            ),
                        );
                        continue;
                    }
                    Event::Readout(m, gid) => {
                        let describe = || {
                            format!(
                                "step {} sim_time {} s, frame_id {:?}{}",
                                m.step,
                                m.sim_time,
                                m.header.frame_id,
                                device_settings
                                    .get(&participant_of(&gid))
                                    .map(|d| format!(", {d}"))
                                    .unwrap_or_default()
                            )
                        };
                        match devices.check(gid, describe) {
                            Verdict::Paired => {
                                node.log(&format!("paired with the device writing readouts as {}", gid_text(&gid)));
                            }
                            Verdict::Partner => {}
                            Verdict::Foreign { first } => {
                                core.status.rejected += 1;
                                core.status.last_rejection = format!(
                                    "readout step {} from a second device {}, not used",
                                    m.step,
                                    gid_text(&gid)
                                );
                                if first {
                                    let f = devices.foreign();
                                    let info = f.iter().find(|f| f.guid == gid_text(&gid)).map(|f| f.first.clone()).unwrap_or_default();
                                    node.log(&format!(
                                        "second device on {}: writer {} ({info}); its readouts are counted and never used, and the run will end non-zero",
                                        node.resolve("readout").unwrap_or_default(),
                                        gid_text(&gid)
                                    ));
                                }
                                if foreign_since.is_none() {
                                    foreign_since = Some((gid_text(&gid), m.step, m.sim_time));
                                }
                                continue;
                            }
                        }
                        last_partner_readout = Instant::now();
                        partner_last = Some((m.step, m.sim_time));
                        foreign_since = None;
                        while let Some(&(s, t, wall)) = sent_at.front() {
                            if s > m.step { break; }
                            sent_at.pop_front();
                            if s == m.step {
                                latencies.add(t.elapsed().as_secs_f64());
                                let done = m.header.stamp.as_nanos();
                                if done > 0 {
                                    to_device.add(done.saturating_sub(wall) as f64 * 1e-9);
                                    from_device.add(now_ns().saturating_sub(done) as f64 * 1e-9);
                                }
                            }
                        }
                        core.on_readout(&m)
                    }
                }
            }
        };
        let outputs = match outputs {
            Ok(o) => o,
            Err(e) => {
                node.log(&format!("error: {e}"));
                continue;
            }
        };
        for o in outputs {
            match o {
                Output::Current(c) => {
                    let now = Instant::now();
                    first_encode.get_or_insert(now);
                    sent_at.push_back((c.step, now, now_ns()));
                    if let Err(e) = current_pub.async_publish(c).await {
                        node.log(&format!("current publish failed: {e:?}"));
                    }
                }
                Output::Prediction(p) => {
                    if let Err(e) = prediction_pub.async_publish(p).await {
                        node.log(&format!("prediction publish failed: {e:?}"));
                    }
                }
            }
        }
        // Status doubles as the source's flow-control credit: send it as the credit grows.
        let grant = core.accept_until();
        if grant >= last_grant + credit_step {
            last_grant = grant;
            publish_status(&status_pub, &core).await;
        }
        if stop_after > 0 && core.status.received >= stop_after {
            core.finish();
        }
        if core.is_done() {
            publish_status(&status_pub, &core).await;
            let done = core.report();
            let mut report = serde_json::to_value(&done).unwrap_or_default();
            let streaming = first_encode.map_or(0.0, |t| t.elapsed().as_secs_f64());
            let extra = serde_json::json!({
                "latency_hist": latencies.to_json(),
                "wall_s": started.elapsed().as_secs_f64(),
                "streaming_s": streaming,
                "steps_per_s": core.status.received as f64 / streaming.max(1e-9),
                "device": devices.partner().map(|g| gid_text(&g)).unwrap_or_default(),
                "foreign_readouts": devices.foreign_samples(),
                "second_devices": devices.foreign(),
            });
            if let (Some(obj), serde_json::Value::Object(extra)) = (report.as_object_mut(), extra) {
                obj.extend(extra);
                let legs = [
                    ("latency", &latencies),
                    ("to_device", &to_device),
                    ("from_device", &from_device),
                ];
                obj.extend(legs.into_iter().flat_map(|(name, h)| h.summary(name)));
            }
            let plot = params.str("plot");
            if !plot.is_empty() && task == Task::Lorenz {
                crate::plot::lorenz_attractor(&done.trajectories, std::path::Path::new(&plot))?;
                node.log(&format!("attractor written to {plot}"));
            }
            println!("{report}");
            let failure = match (core.failure(), devices.foreign().first()) {
                (Some(f), _) => Some(f.to_string()),
                (None, Some(d)) => Some(format!(
                    "a second device wrote readouts during the run: {} ({}, {} readouts); the score uses only {}'s",
                    d.guid,
                    d.first,
                    d.samples,
                    devices.partner().map(|g| gid_text(&g)).unwrap_or_default()
                )),
                (None, None) => None,
            };
            if let Some(f) = failure {
                node.log(&format!("run failed: {f}"));
                tokio::time::sleep(Duration::from_millis(300)).await;
                return Err(crate::Error::format("reservoir_readout", f));
            }
            if params.bool("exit_when_done") {
                // Let reliable writers deliver the last samples before the process exits.
                tokio::time::sleep(Duration::from_millis(300)).await;
                return Ok(());
            }
            // Stay up for status queries; a finished schedule only stops encoding.
            loop {
                tokio::select! {
                    _ = &mut shutdown => return Ok(()),
                    _ = ticker.tick() => publish_status(&status_pub, &core).await,
                }
            }
        }
    }
    Ok(())
}

async fn publish_status(publisher: &ros2_client::Publisher<ReadoutStatus>, core: &ReadoutCore) {
    let mut s = core.status_message();
    s.header = Header::now("reservoir_readout");
    s.accept_until = core.accept_until();
    if let Err(e) = publisher.async_publish(s).await {
        eprintln!("[reservoir_readout] status publish failed: {e:?}");
    }
}
