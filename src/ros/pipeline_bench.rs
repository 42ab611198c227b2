//! `swrc bench pipeline`: the graph of `launch_configs/throughput.yaml` (source, readout,
//! device as separate processes over DDS on loopback), run as fast as it goes and then
//! paced at 1 kHz, each for a given wall time. A monitor node in this process records
//! what `device_status` shows while it runs (real-time factor, lag, queue depth), and the
//! launcher records each process's peak memory.

use crate::ros::launch_file::load_launch_file;
use crate::ros::launcher::run_plan;
use crate::ros::msgs::DeviceStatus;
use crate::ros::node::{RosNode, status_qos};
use crate::{Error, Result};
use futures::StreamExt;
use serde::Serialize;
use std::sync::{Arc, Mutex};

/// One run of the graph.
#[derive(Debug, Clone, Serialize)]
pub struct PipelineRun {
    pub mode: String,
    pub steps: u64,
    pub rate_hz: f64,
    pub wall_s: f64,
    pub steps_per_s: f64,
    pub latency_p50_s: f64,
    pub latency_p99_s: f64,
    pub latency_max_s: f64,
    pub gaps: u64,
    pub rejected: u64,
    /// From `device_status` as the monitor saw it.
    pub device_processed: u64,
    pub device_gaps: u64,
    pub device_rejected: u64,
    pub real_time_factor_median: f64,
    pub max_lag_s: f64,
    pub max_queue_depth: u32,
    pub status_messages: u64,
    /// Peak resident memory of the three processes together, and per process.
    pub peak_rss_total_mb: f64,
    pub peak_rss_mb: Vec<(String, f64)>,
}

#[derive(Default)]
struct Seen {
    last: Option<DeviceStatus>,
    rtf: Vec<f64>,
    max_queue: u32,
    count: u64,
}

/// Runs the throughput launch file with `steps` steps at `rate` Hz (0: unpaced).
///
/// # Errors
/// Launch or middleware failures, or a run that does not end with a result.
pub fn run_once(namespace: &str, steps: u64, rate: f64, mode: &str) -> Result<PipelineRun> {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs/throughput.yaml");
    let path = if path.exists() {
        path
    } else {
        std::path::PathBuf::from("launch_configs/throughput.yaml")
    };
    let overrides = vec![
        ("namespace".to_string(), namespace.to_string()),
        ("steps".to_string(), steps.to_string()),
        ("rate".to_string(), format!("{rate:?}")),
        ("status_period".to_string(), "0.25".to_string()),
    ];
    let plan = load_launch_file(&path, &overrides)?;

    let seen = Arc::new(Mutex::new(Seen::default()));
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let monitor = {
        let (seen, stop, ns) = (seen.clone(), stop.clone(), namespace.to_string());
        std::thread::spawn(move || -> Result<()> {
            let rt = crate::ros::node::runtime()?;
            rt.block_on(async move {
                let args = crate::ros::args::RosArgs {
                    namespace: Some(ns),
                    ..Default::default()
                };
                let mut node = RosNode::new("bench_monitor", args, &[])?;
                let sub = node.subscription::<DeviceStatus>("device_status", status_qos())?;
                let mut stream = Box::pin(sub.async_stream());
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    let next =
                        tokio::time::timeout(std::time::Duration::from_millis(100), stream.next());
                    if let Ok(Some(Ok((s, _)))) = next.await
                        && let Ok(mut g) = seen.lock()
                    {
                        if s.processed > 0 && s.real_time_factor > 0.0 {
                            g.rtf.push(s.real_time_factor);
                        }
                        g.max_queue = g.max_queue.max(s.queue_depth);
                        g.count += 1;
                        g.last = Some(s);
                    }
                }
                Ok(())
            })
        })
    };
    // Let the monitor be discovered before the graph starts.
    std::thread::sleep(std::time::Duration::from_millis(500));
    let outcome = run_plan(&plan);
    std::thread::sleep(std::time::Duration::from_millis(300));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = monitor.join();
    let outcome = outcome?;
    let line = outcome
        .result
        .clone()
        .ok_or_else(|| Error::format("bench pipeline", "the readout printed no result"))?;
    let r: serde_json::Value =
        serde_json::from_str(&line).map_err(|e| Error::format("readout result", e))?;
    let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    let u = |k: &str| r[k].as_u64().unwrap_or(0);
    let g = seen
        .lock()
        .map_err(|_| Error::format("bench pipeline", "monitor state poisoned"))?;
    let mut rtf = g.rtf.clone();
    rtf.sort_by(f64::total_cmp);
    let last = g.last.clone().unwrap_or_default();
    Ok(PipelineRun {
        mode: mode.to_string(),
        steps: u("steps"),
        rate_hz: rate,
        wall_s: f("streaming_s"),
        steps_per_s: f("steps_per_s"),
        latency_p50_s: f("latency_p50_s"),
        latency_p99_s: f("latency_p99_s"),
        latency_max_s: f("latency_max_s"),
        gaps: u("gaps"),
        rejected: u("rejected"),
        device_processed: last.processed,
        device_gaps: last.gaps,
        device_rejected: last.rejected,
        real_time_factor_median: rtf.get(rtf.len() / 2).copied().unwrap_or(f64::NAN),
        max_lag_s: last.max_lag,
        max_queue_depth: g.max_queue,
        status_messages: g.count,
        peak_rss_total_mb: outcome.total_peak_rss() as f64 / 1e6,
        peak_rss_mb: outcome
            .peak_rss
            .iter()
            .map(|(l, b)| (l.clone(), *b as f64 / 1e6))
            .collect(),
    })
}

/// The benchmark: a short calibration, then `seconds` unpaced and `seconds` at 1 kHz.
///
/// # Errors
/// As [`run_once`].
pub fn run(seconds: f64, json: bool) -> Result<Vec<PipelineRun>> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(Error::invalid(
            "--seconds",
            seconds,
            "a positive number of seconds",
        ));
    }
    let ns = format!("/swrc_bench_{}", std::process::id());
    let calib = run_once(&ns, 20_000, 0.0, "calibration")?;
    let unpaced_steps = ((seconds * calib.steps_per_s) as u64).max(2_000);
    let runs = vec![
        run_once(&ns, unpaced_steps, 0.0, "unpaced")?,
        run_once(&ns, (seconds * 1000.0) as u64, 1000.0, "1 kHz")?,
    ];
    println!(
        "| mode | steps | wall s | steps/s | latency p50 ms | p99 ms | max ms | lost (gaps) | rejected | device RTF (median) | device max lag ms | max queue | peak RSS MB (3 processes) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &runs {
        println!(
            "| {} | {} | {:.1} | {:.0} | {:.3} | {:.3} | {:.1} | {} | {} | {:.3e} | {:.1} | {} | {:.1} |",
            r.mode,
            r.steps,
            r.wall_s,
            r.steps_per_s,
            r.latency_p50_s * 1e3,
            r.latency_p99_s * 1e3,
            r.latency_max_s * 1e3,
            r.gaps + r.device_gaps,
            r.rejected + r.device_rejected,
            r.real_time_factor_median,
            r.max_lag_s * 1e3,
            r.max_queue_depth,
            r.peak_rss_total_mb
        );
    }
    if json {
        println!(
            "{}",
            serde_json::to_string(&runs).map_err(|e| Error::format("json", e))?
        );
    }
    Ok(runs)
}
