//! `signal_source`: publishes the input `signal` and the `target` of a task, seeded as the
//! offline runs are (`swrc run`): narma10 (Uniform(0, 0.5) input and its NARMA10 target),
//! lorenz (one Lorenz-63 trajectory per episode) or uniform (input only).
//!
//! `rate` > 0 paces publishing in Hz; 0 publishes as fast as the graph takes it. Either way
//! the source stays at most `window` steps ahead of the readout's `encoded` count (from
//! `readout_status`), so no reliable writer overwrites an unacknowledged sample.

use crate::config::RunConfig;
use crate::ros::args::{ParamValue, RosArgs};
use crate::ros::msgs::{Header, ReadoutStatus, Signal};
use crate::ros::node::{RosNode, shutdown_signal, status_qos, stream_qos};
use crate::ros::params::NodeParams;
use crate::tasks::experiment::{narma_series, uniform_series};
use crate::tasks::lorenz::{DT, EPISODE_STEPS};
use crate::tasks::lorenz_system::{LorenzParams, integrate, random_initial_condition};
use crate::{Error, Result};
use futures::StreamExt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The node's own parameters (besides the run config's keys).
pub fn own_parameters() -> Vec<(&'static str, ParamValue)> {
    vec![
        ("task", ParamValue::Str("narma10".into())),
        ("rate", ParamValue::Double(0.0)),
        ("window", ParamValue::Int(4096)),
        ("steps", ParamValue::Int(0)),
        ("exit_when_done", ParamValue::Bool(false)),
    ]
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
            let n = cfg.burn_in + cfg.train + cfg.test;
            Ok((0..n).map(|i| (vec![u[i]], Some(vec![y[i + 1]]))).collect())
        }
        "lorenz" => {
            let mut out = Vec::with_capacity(EPISODE_STEPS * cfg.lorenz_trajectories);
            for t in 0..cfg.lorenz_trajectories {
                let truth = integrate(
                    &LorenzParams::default(),
                    random_initial_condition(cfg.seed.wrapping_add(t as u64)),
                    DT,
                    EPISODE_STEPS,
                );
                for s in 0..EPISODE_STEPS {
                    out.push((truth[s].to_vec(), Some(truth[s + 1].to_vec())));
                }
            }
            Ok(out)
        }
        "uniform" => {
            let mut c = cfg.clone();
            let n = if steps > 0 {
                steps
            } else {
                cfg.burn_in + cfg.train + cfg.test
            };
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
    let rt = crate::ros::node::runtime()?;
    rt.block_on(serve(args))
}

async fn serve(args: RosArgs) -> Result<()> {
    let params = NodeParams::parse(&args.params, &own_parameters())?;
    let task = params.str("task");
    let mut series = task_series(&params.config, &task, params.u64("steps") as usize)?;
    let steps = params.u64("steps") as usize;
    if steps > 0 && task != "uniform" {
        series.truncate(steps);
    }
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
    let encoded = Arc::new(AtomicU64::new(0));
    let readout_done = Arc::new(AtomicBool::new(false));
    {
        let (encoded, done) = (encoded.clone(), readout_done.clone());
        tokio::spawn(async move {
            let mut stream = Box::pin(status_sub.async_stream());
            while let Some(Ok((s, _))) = stream.next().await {
                encoded.fetch_max(s.encoded, Ordering::Relaxed);
                if s.done {
                    done.store(true, Ordering::Relaxed);
                }
            }
        });
    }
    node.log(&format!(
        "{task}: {} steps on {}, waiting for a subscriber",
        series.len(),
        node.resolve("signal")?
    ));
    let shutdown = shutdown_signal();
    tokio::pin!(shutdown);
    tokio::select! {
        _ = &mut shutdown => return Ok(()),
        r = node.wait_for_subscriber("signal") => r?,
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let t0 = Instant::now();
    let mut late = Vec::new();
    for (n, (u, y)) in series.iter().enumerate() {
        let n = n as u64;
        if window > 0 {
            while n >= encoded.load(Ordering::Relaxed) + window {
                tokio::select! {
                    _ = &mut shutdown => return Ok(()),
                    _ = tokio::time::sleep(Duration::from_micros(200)) => {}
                }
            }
        }
        if rate > 0.0 {
            let due = t0 + Duration::from_secs_f64(n as f64 / rate);
            let now = Instant::now();
            if due > now {
                tokio::time::sleep_until(due.into()).await;
            } else {
                late.push((now - due).as_secs_f64());
            }
        }
        let header = Header::now("signal_source");
        if let Some(y) = y {
            let t = Signal {
                header: header.clone(),
                step: n,
                values: y.clone(),
            };
            target_pub
                .async_publish(t)
                .await
                .map_err(|e| Error::middleware("publish target", format!("{e:?}")))?;
        }
        let s = Signal {
            header,
            step: n,
            values: u.clone(),
        };
        signal_pub
            .async_publish(s)
            .await
            .map_err(|e| Error::middleware("publish signal", format!("{e:?}")))?;
    }
    let wall = t0.elapsed().as_secs_f64();
    node.log(&format!(
        "published {} steps in {wall:.3} s ({:.0} steps/s){}",
        series.len(),
        series.len() as f64 / wall.max(1e-9),
        if rate > 0.0 {
            format!(
                ", target {rate} Hz, {} steps late (max {:.2} ms)",
                late.len(),
                late.iter().cloned().fold(0.0, f64::max) * 1e3
            )
        } else {
            String::new()
        }
    ));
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
