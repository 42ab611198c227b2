//! `signal_source`: publishes the input `signal` and the `target` of a task, seeded as the
//! offline runs are (`swrc run`): narma10 (Uniform(0, 0.5) input and its NARMA10 target),
//! lorenz (one Lorenz-63 trajectory per episode) or uniform (input only).
//!
//! `rate` > 0 paces publishing in Hz; 0 publishes as fast as the graph takes it. Either way
//! the source publishes only below the readout's credit (`accept_until` in
//! `readout_status`; `window` steps before the first one arrives), so no reliable writer
//! overwrites an unacknowledged sample and the readout never buffers more than it needs.

use crate::config::RunConfig;
use crate::launch::ros_args::{ParamValue, RosArgs};
use crate::ros::node::{RosNode, shutdown_signal, status_qos, stream_qos};
use crate::ros::pairing::{Credit, Verdict, gid_text};
use crate::ros::params::NodeParams;
use crate::tasks::experiment::{input_seed, narma_series, uniform_series};
use crate::tasks::lorenz::{EPISODE_STEPS, lorenz_truth};
use crate::wire::STREAM_DEPTH;
use crate::wire::msgs::{Header, ReadoutStatus, RecorderStatus, Signal};
use crate::{Error, Result};
use futures::StreamExt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The node's own parameters (besides the run config's keys).
pub fn own_parameters() -> Vec<(&'static str, ParamValue)> {
    vec![
        ("task", ParamValue::Str("narma10".into())),
        ("rate", ParamValue::Double(0.0)),
        // Steps published before the readout's first credit arrives (0: no flow control).
        ("window", ParamValue::Int(crate::wire::FLOW_WINDOW as i64)),
        ("steps", ParamValue::Int(0)),
        ("exit_when_done", ParamValue::Bool(false)),
        // Wait for a recorder on `recorder_status` and stay within its credit too, so a
        // recording holds every step.
        ("wait_for_recorder", ParamValue::Bool(false)),
        // SCHED_FIFO priority of the process (0: the default scheduler), see
        // `set_realtime_priority`.
        (crate::ros::node::REALTIME_PRIORITY, ParamValue::Int(0)),
    ]
}

/// Steps of a source: a stored series, or the uniform input drawn as it is published (so
/// a long run takes no memory).
pub(crate) enum Series {
    /// Steps read in full: input and optional target per step.
    Stored(Vec<(Vec<f64>, Option<Vec<f64>>)>),
    /// Uniform inputs in [0, 0.5) drawn from `rng` as they are published, without targets.
    Uniform {
        /// The generator, seeded as the offline runs seed their input.
        rng: rand_chacha::ChaCha8Rng,
        /// Steps in the series.
        left: usize,
    },
}

impl Series {
    /// The series of `task` for `cfg` (`steps` > 0 truncates, or sets the uniform length).
    ///
    /// # Errors
    /// Unknown task or a diverging NARMA10 series.
    fn new(cfg: &RunConfig, task: &str, steps: usize) -> Result<Self> {
        if task == "uniform" {
            use rand::SeedableRng;
            return Ok(Series::Uniform {
                rng: rand_chacha::ChaCha8Rng::seed_from_u64(input_seed(cfg.seed, 0)),
                left: if steps > 0 { steps } else { cfg.total_steps() },
            });
        }
        let mut v = task_series(cfg, task, steps)?;
        if steps > 0 {
            v.truncate(steps);
        }
        Ok(Series::Stored(v))
    }

    /// Steps in the series.
    fn len(&self) -> usize {
        match self {
            Series::Stored(v) => v.len(),
            Series::Uniform { left, .. } => *left,
        }
    }

    /// Input and optional target of step `n` (steps are taken in order).
    fn step(&mut self, n: usize) -> Option<(Vec<f64>, Option<Vec<f64>>)> {
        match self {
            Series::Stored(v) => v.get(n).cloned(),
            Series::Uniform { rng, left } => {
                use rand::RngExt;
                if n >= *left {
                    return None;
                }
                let r: f64 = rng.random();
                Some((vec![0.5 * r], None))
            }
        }
    }
}

/// Input and target series of a task: `(signal[n], target[n])` per step.
///
/// # Errors
/// Unknown task or a diverging NARMA10 series.
pub fn task_series(
    cfg: &RunConfig,
    task: &str,
    steps: usize,
) -> Result<Vec<(Vec<f64>, Option<Vec<f64>>)>> {
    match task {
        "narma10" => {
            let (u, y, _) = narma_series(cfg)?;
            Ok((0..cfg.total_steps())
                .map(|i| (vec![u[i]], Some(vec![y[i + 1]])))
                .collect())
        }
        "lorenz" => Ok((0..cfg.lorenz_trajectories)
            .flat_map(|t| {
                let truth = lorenz_truth(cfg, t);
                (0..EPISODE_STEPS).map(move |s| (truth[s].to_vec(), Some(truth[s + 1].to_vec())))
            })
            .collect()),
        "uniform" => {
            let mut c = cfg.clone();
            let n = if steps > 0 { steps } else { cfg.total_steps() };
            c.burn_in = n;
            c.train = 0;
            c.test = 0;
            Ok(uniform_series(&c, 0)
                .into_iter()
                .take(n)
                .map(|u| (vec![u], None))
                .collect())
        }
        _ => Err(Error::invalid("task", task, "narma10, lorenz or uniform")),
    }
}

/// Runs the source until it has published everything and (with `exit_when_done`) the
/// readout reports done, or until SIGINT / SIGTERM.
///
/// # Errors
/// Bad parameters or middleware failure.
pub fn run(args: RosArgs) -> Result<()> {
    // A paced source woken late sends its late steps in a burst, and the burst queues at
    // the readout and the device: it takes a realtime_priority too.
    crate::ros::node::data_path_runtime("signal_source", &args, &own_parameters())?
        .block_on(serve(args))
}

async fn serve(args: RosArgs) -> Result<()> {
    let params = NodeParams::parse(&args.params, &own_parameters())?;
    let task = params.str("task");
    let mut series = Series::new(&params.config, &task, params.u64("steps") as usize)?;
    let rate = params.f64("rate");
    if !(rate.is_finite() && rate >= 0.0) {
        return Err(Error::invalid(
            "rate",
            rate,
            "a rate in Hz >= 0 (0: as fast as the graph takes it)",
        ));
    }
    let window = params.u64("window");
    let mut node = RosNode::new("signal_source", args, &params.declared)?;
    let signal_pub = node.publisher::<Signal>("signal", stream_qos())?;
    let target_pub = node.publisher::<Signal>("target", stream_qos())?;
    let status_sub = node.subscription::<ReadoutStatus>("readout_status", status_qos())?;
    let status_topic = node.resolve("readout_status")?;
    // Credit only from the readout this source pairs with (the first writer of its
    // status), never more than `window` steps past the inputs that readout has taken.
    let credit = Credit::new(window);
    let readout_done = Arc::new(AtomicBool::new(false));
    {
        let (credit, done) = (credit.clone(), readout_done.clone());
        tokio::spawn(async move {
            let mut stream = Box::pin(status_sub.async_stream());
            while let Some(item) = stream.next().await {
                let Ok((s, info)) = item else { continue };
                let gid = info.publisher_gid();
                let verdict = credit.offer(gid, s.accept_until, s.signals, window);
                match verdict {
                    Verdict::Paired => eprintln!(
                        "[signal_source] paired with the readout writing {status_topic} as {}",
                        gid_text(&gid)
                    ),
                    Verdict::Foreign { first: true } => eprintln!(
                        "[signal_source] ignoring credit from another writer of {status_topic}: {} (accept_until {}); only the paired readout's counts",
                        gid_text(&gid),
                        s.accept_until
                    ),
                    _ => {}
                }
                if verdict.usable() && s.done {
                    done.store(true, Ordering::Relaxed);
                }
            }
        });
    }
    let wait_for_recorder = params.bool("wait_for_recorder");
    // The recorder's credit (no limit without a recorder), once it is ready.
    let recorder_credit = Credit::new(if wait_for_recorder { 0 } else { u64::MAX });
    if wait_for_recorder {
        let sub = node.subscription::<RecorderStatus>("recorder_status", status_qos())?;
        let signal_topic = node.resolve("signal")?;
        let credit = recorder_credit.clone();
        tokio::spawn(async move {
            let mut stream = Box::pin(sub.async_stream());
            while let Some(item) = stream.next().await {
                let Ok((s, info)) = item else { continue };
                if !s.ready {
                    continue;
                }
                let written = s
                    .topics
                    .iter()
                    .position(|t| *t == signal_topic)
                    .and_then(|i| s.counts.get(i).copied())
                    .unwrap_or(0);
                let gid = info.publisher_gid();
                if let Verdict::Foreign { first: true } =
                    credit.offer(gid, s.accept_until, written, STREAM_DEPTH as u64)
                {
                    eprintln!(
                        "[signal_source] ignoring credit from another recorder: {} ({})",
                        gid_text(&gid),
                        s.path
                    );
                }
            }
        });
    }
    node.log(&format!(
        "{task}: {} steps on {}, waiting for a subscriber{}",
        series.len(),
        node.resolve("signal")?,
        if wait_for_recorder {
            " and a ready recorder"
        } else {
            ""
        }
    ));
    let shutdown = shutdown_signal();
    tokio::pin!(shutdown);
    tokio::select! {
        _ = &mut shutdown => return Ok(()),
        r = node.wait_for_subscriber("signal") => r?,
    }
    while recorder_credit.get() == 0 {
        tokio::select! {
            _ = &mut shutdown => return Ok(()),
            _ = tokio::time::sleep(Duration::from_millis(20)) => {}
        }
    }
    tokio::select! {
        _ = &mut shutdown => return Ok(()),
        _ = tokio::time::sleep(Duration::from_millis(300)) => {}
    }
    let t0 = Instant::now();
    // Paced mode: how many steps went out after their due time, and the worst delay.
    let (mut late, mut late_max) = (0u64, 0.0f64);
    let total = series.len();
    let mut published = 0usize;
    // Every wait below also watches for SIGINT / SIGTERM, so a paced source stops at once.
    let mut interrupted = false;
    'steps: for i in 0..total {
        let Some((u, y)) = series.step(i) else { break };
        let n = i as u64;
        if window > 0 {
            while n >= credit.get().min(recorder_credit.get()) {
                tokio::select! {
                    _ = &mut shutdown => { interrupted = true; break 'steps; }
                    _ = tokio::time::sleep(Duration::from_micros(200)) => {}
                }
            }
        }
        if rate > 0.0 {
            let due = t0 + Duration::from_secs_f64(n as f64 / rate);
            let now = Instant::now();
            if due > now {
                tokio::select! {
                    _ = &mut shutdown => { interrupted = true; break 'steps; }
                    _ = tokio::time::sleep_until(due.into()) => {}
                }
            } else {
                late += 1;
                late_max = late_max.max((now - due).as_secs_f64());
            }
        }
        let header = Header::now("signal_source");
        // The target of a step goes out before its signal.
        for (publisher, values, what) in [
            (&target_pub, y, "publish target"),
            (&signal_pub, Some(u), "publish signal"),
        ] {
            let Some(values) = values else { continue };
            let m = Signal {
                header: header.clone(),
                step: n,
                values,
            };
            tokio::select! {
                _ = &mut shutdown => { interrupted = true; break 'steps; }
                r = publisher.async_publish(m) => {
                    r.map_err(|e| Error::middleware(what, format!("{e:?}")))?;
                }
            }
        }
        published += 1;
    }
    let wall = t0.elapsed().as_secs_f64();
    let of_total = (published < total).then(|| format!(" of {total}"));
    let pace = (rate > 0.0).then(|| {
        format!(
            ", target {rate} Hz, {late} steps late (max {:.2} ms)",
            late_max * 1e3
        )
    });
    let foreign = credit
        .foreign_summary()
        .map(|f| format!("; credit ignored from {f}"));
    node.log(&format!(
        "published {published}{} steps in {wall:.3} s ({:.0} steps/s){}{}{}",
        of_total.unwrap_or_default(),
        published as f64 / wall.max(1e-9),
        pace.unwrap_or_default(),
        foreign.unwrap_or_default(),
        if interrupted {
            "; stopped by a signal"
        } else {
            ""
        }
    ));
    if interrupted {
        return Ok(());
    }
    let exit_when_done = params.bool("exit_when_done");
    loop {
        tokio::select! {
            _ = &mut shutdown => return Ok(()),
            _ = tokio::time::sleep(Duration::from_millis(50)) => {
                if exit_when_done && readout_done.load(Ordering::Relaxed) {
                    return Ok(());
                }
            }
        }
    }
}
