//! `spinwave_device`: the emulated chip on the graph. Subscribes `current`
//! (CurrentWaveform), runs each step through the configured backend and publishes
//! `readout` (ContactReadout) and `device_status` (DeviceStatus).
//!
//! Messages are drained from DDS into an in-process queue at once, so the reader cache never
//! overflows however slow the backend is; the queue length is the reported queue depth.
//! Malformed messages are rejected with a reason and counted; the node goes on.

use crate::Result;
use crate::device::ContactStates;
use crate::device::factory::build_device;
use crate::launch::ros_args::{ParamValue, RosArgs};
use crate::ros::node::{RosNode, now_ns, shutdown_signal, status_qos, stream_qos};
use crate::ros::params::NodeParams;
use crate::wire::FLOW_WINDOW;
use crate::wire::msgs::{ContactReadout, CurrentWaveform, DeviceStatus, Header};
use futures::StreamExt;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The node's own parameters (besides the run config's keys).
pub fn own_parameters() -> Vec<(&'static str, ParamValue)> {
    vec![
        // SCHED_FIFO priority of the process (0: the default scheduler), see
        // `set_realtime_priority`.
        (crate::ros::node::REALTIME_PRIORITY, ParamValue::Int(0)),
        ("status_period", ParamValue::Double(0.5)),
        // Largest serialized CurrentWaveform taken, bytes (0: from np x nv, see
        // `default_max_message_bytes`); larger ones are refused and counted.
        ("max_message_bytes", ParamValue::Int(0)),
    ]
}

/// Twice the serialized size of a waveform of `np x nv` values, plus 64 KiB for the
/// header and frame id: any waveform this device can use fits, a far larger one does not.
pub fn default_max_message_bytes(np: usize, nv: usize) -> usize {
    np.saturating_mul(nv)
        .saturating_mul(16)
        .saturating_add(64 * 1024)
}

/// Waveforms held between DDS and the backend. The readout keeps at most its credit
/// window in flight, so this never fills in a well-formed graph; past it the drain waits
/// and the reliable writer is held back (DDS history), so memory stays bounded.
pub const INPUT_QUEUE: usize = FLOW_WINDOW as usize;

/// Why a waveform was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// `current_density` does not hold slots x contacts values.
    Length,
    /// A current density is NaN or infinite (or the device failed on the waveform).
    NonFinite,
    /// A step repeated or older than the last one admitted, without `reset`.
    Order,
    /// The waveform's contact count differs from the device's.
    Contacts,
    /// The waveform's `slot_duration` differs from the device's theta.
    SlotDuration,
}

/// Step bookkeeping and validation of incoming waveforms, independent of DDS.
#[derive(Debug, Clone, Default)]
pub struct Intake {
    /// The status the node publishes: counts of processed and rejected waveforms, the last
    /// rejection and step.
    pub status: DeviceStatus,
    next_step: Option<u64>,
    n_values: usize,
}

impl Intake {
    /// Expects `nv * np` values per step of `theta` seconds for `np` contacts.
    pub fn new(np: usize, nv: usize, theta: f64, backend: &str) -> Self {
        Intake {
            status: DeviceStatus {
                backend: backend.to_string(),
                contacts: np as u32,
                slot_duration: theta,
                ..Default::default()
            },
            next_step: None,
            n_values: np * nv,
        }
    }

    /// Checks `msg`; on success records its step (and any gap before it).
    ///
    /// # Errors
    /// The rejection kind and a reason naming the field and value.
    pub fn admit(&mut self, msg: &CurrentWaveform) -> std::result::Result<(), (Rejection, String)> {
        let reject = |k, r: String| Err((k, r));
        let (contacts, theta) = (self.status.contacts, self.status.slot_duration);
        if msg.contacts != contacts {
            return reject(
                Rejection::Contacts,
                format!(
                    "step {}: contacts = {}, this device has {contacts}",
                    msg.step, msg.contacts
                ),
            );
        }
        if msg.current_density.len() != self.n_values {
            return reject(
                Rejection::Length,
                format!(
                    "step {}: current_density has {} values, expected {} (slots x contacts)",
                    msg.step,
                    msg.current_density.len(),
                    self.n_values
                ),
            );
        }
        if let Some(i) = msg.current_density.iter().position(|v| !v.is_finite()) {
            return reject(
                Rejection::NonFinite,
                format!(
                    "step {}: current_density[{i}] = {} (slot {}, contact {}) is not finite",
                    msg.step,
                    msg.current_density[i],
                    i / contacts.max(1) as usize,
                    i % contacts.max(1) as usize
                ),
            );
        }
        if (msg.slot_duration - theta).abs() > 1e-9 * theta {
            return reject(
                Rejection::SlotDuration,
                format!(
                    "step {}: slot_duration = {} s, this device runs theta = {theta} s",
                    msg.step, msg.slot_duration
                ),
            );
        }
        if !msg.reset
            && let Some(next) = self.next_step
        {
            if msg.step < next {
                return reject(
                    Rejection::Order,
                    format!(
                        "step {} repeated or out of order (expected {next} or later)",
                        msg.step
                    ),
                );
            }
            self.status.gaps += msg.step - next;
        }
        self.next_step = Some(msg.step + 1);
        self.status.last_step = msg.step;
        Ok(())
    }

    /// Counts a rejection.
    pub fn count(&mut self, kind: Rejection, reason: String) {
        let s = &mut self.status;
        s.rejected += 1;
        match kind {
            Rejection::Length => s.rejected_length += 1,
            Rejection::NonFinite => s.rejected_non_finite += 1,
            Rejection::Order => s.rejected_order += 1,
            Rejection::Contacts => s.rejected_contacts += 1,
            Rejection::SlotDuration => s.rejected_slot_duration += 1,
        }
        s.last_rejection = reason;
    }
}

/// Runs the device node until SIGINT / SIGTERM.
///
/// # Errors
/// Bad parameters, device construction or middleware failure.
pub fn run(args: RosArgs) -> Result<()> {
    crate::ros::node::data_path_runtime("spinwave_device", &args, &own_parameters())?
        .block_on(serve(args))
}

async fn serve(args: RosArgs) -> Result<()> {
    let params = NodeParams::parse(&args.params, &own_parameters())?;
    let cfg = params.config.clone();
    let (mut device, _) = build_device(&cfg)?;
    let mut node = RosNode::new("spinwave_device", args, &params.declared)?;
    let max_bytes = match params.u64("max_message_bytes") {
        0 => default_max_message_bytes(cfg.np, cfg.nv),
        n if n >= 1024 && n <= 1 << 32 => n as usize,
        n => {
            return Err(crate::Error::invalid(
                "max_message_bytes",
                n,
                "bytes in [1024, 2^32], or 0 for the default from np x nv",
            ));
        }
    };
    let (sub, oversize) =
        node.capped_subscription::<CurrentWaveform>("current", stream_qos(), max_bytes)?;
    let readout_pub = node.publisher::<ContactReadout>("readout", stream_qos())?;
    let status_pub = node.publisher::<DeviceStatus>("device_status", status_qos())?;
    node.log(&format!(
        "{} backend, {} contacts, {} slots of {} s per step; listening on {} (waveforms up to {} bytes)",
        device.backend(),
        cfg.np,
        cfg.nv,
        crate::error::Si(cfg.theta),
        node.resolve("current")?,
        max_bytes
    ));

    let depth = Arc::new(AtomicUsize::new(0));
    let undecodable = Arc::new(AtomicU64::new(0));
    let (tx, mut rx) = tokio::sync::mpsc::channel::<CurrentWaveform>(INPUT_QUEUE);
    let (drain_depth, drain_undecodable) = (depth.clone(), undecodable.clone());
    tokio::spawn(async move {
        let mut stream = Box::pin(sub.async_stream());
        while let Some(item) = stream.next().await {
            match item {
                Ok((msg, _info)) => {
                    drain_depth.fetch_add(1, Ordering::Relaxed);
                    if tx.send(msg).await.is_err() {
                        break;
                    }
                }
                Err(e) => {
                    drain_undecodable.fetch_add(1, Ordering::Relaxed);
                    eprintln!("[spinwave_device] undecodable sample on current: {e:?}");
                }
            }
        }
    });
    let counters = Counters {
        depth,
        undecodable,
        oversize,
    };

    let mut intake = Intake::new(cfg.np, cfg.nv, cfg.theta, device.backend());
    let mut states = ContactStates::new(cfg.np);
    let period = Duration::from_secs_f64(params.f64("status_period").clamp(0.01, 60.0));
    let mut ticker = tokio::time::interval(period);
    let mut window = (Instant::now(), device.simulated_time());
    let shutdown = shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = ticker.tick() => {
                let (t0, s0) = window;
                let wall = t0.elapsed().as_secs_f64();
                // An idle window keeps the last figure rather than reporting 0.
                let simulated = device.simulated_time() - s0;
                if wall > 0.0 && simulated > 0.0 {
                    intake.status.real_time_factor = simulated / wall;
                }
                window = (Instant::now(), device.simulated_time());
                publish_status(&status_pub, &mut intake, &counters).await;
            }
            msg = rx.recv() => {
                let Some(msg) = msg else { break };
                counters.depth.fetch_sub(1, Ordering::Relaxed);
                if let Err((kind, reason)) = intake.admit(&msg) {
                    eprintln!("[spinwave_device] rejected: {reason}");
                    intake.count(kind, reason);
                    publish_status(&status_pub, &mut intake, &counters).await;
                    continue;
                }
                if msg.reset {
                    device.reset();
                }
                if let Err(e) = device.process(&msg.current_density, &mut states) {
                    // The solver refused the step (e.g. |m| drift): report, never publish it.
                    eprintln!("[spinwave_device] step {} failed: {e}", msg.step);
                    intake.count(Rejection::NonFinite, format!("step {}: device failure: {e}", msg.step));
                    publish_status(&status_pub, &mut intake, &counters).await;
                    continue;
                }
                let out = ContactReadout {
                    header: Header::now("spinwave_device"),
                    step: msg.step,
                    sim_time: device.simulated_time(),
                    contacts: cfg.np as u32,
                    m_x: states.mx.clone(),
                    m_y: states.my.clone(),
                    m_z: states.mz.clone(),
                };
                let lag = (now_ns().saturating_sub(msg.header.stamp.as_nanos())) as f64 * 1e-9;
                if msg.header.stamp.as_nanos() > 0 {
                    intake.status.lag = lag;
                    intake.status.max_lag = intake.status.max_lag.max(lag);
                }
                if let Err(e) = readout_pub.async_publish(out).await {
                    eprintln!("[spinwave_device] publish failed at step {}: {e:?}", msg.step);
                }
                intake.status.processed += 1;
            }
        }
    }
    publish_status(&status_pub, &mut intake, &counters).await;
    Ok(())
}

/// What the DDS side counts for the status: queue length and samples refused before the
/// intake saw them.
struct Counters {
    depth: Arc<AtomicUsize>,
    undecodable: Arc<AtomicU64>,
    oversize: Arc<ros2_client::dds::rustdds::sample_limit::SampleLimit>,
}

impl Counters {
    /// Folds the DDS-side refusals into `status` (totals and last reason).
    fn apply(&self, status: &mut DeviceStatus) {
        let oversize = self.oversize.rejected();
        let undecodable = self.undecodable.load(Ordering::Relaxed);
        if oversize > status.rejected_oversize {
            status.rejected += oversize - status.rejected_oversize;
            status.last_rejection = format!(
                "a waveform of {} bytes is over max_message_bytes = {}: refused",
                self.oversize.last_size(),
                self.oversize.max_bytes()
            );
            status.rejected_oversize = oversize;
        }
        if undecodable > status.rejected_undecodable {
            status.rejected += undecodable - status.rejected_undecodable;
            status.last_rejection = "a sample on current does not decode as CurrentWaveform".into();
            status.rejected_undecodable = undecodable;
        }
        status.queue_depth = self.depth.load(Ordering::Relaxed) as u32;
    }
}

async fn publish_status(
    publisher: &ros2_client::Publisher<DeviceStatus>,
    intake: &mut Intake,
    counters: &Counters,
) {
    intake.status.header = Header::now("spinwave_device");
    counters.apply(&mut intake.status);
    if let Err(e) = publisher.async_publish(intake.status.clone()).await {
        eprintln!("[spinwave_device] status publish failed: {e:?}");
    }
}
