//! `swrc bench pipeline`: the graph of `launch_configs/throughput.yaml` (source, readout,
//! device as separate processes over DDS on loopback), run as fast as it goes and then
//! paced at 1 kHz, each for a given wall time. A monitor node in this process records
//! what `device_status` shows while it runs (real-time factor, lag, queue depth), and the
//! launcher records each process's peak memory.
//!
//! `swrc bench record`: the same graph without and with the recorder (alternated, medians),
//! each recording opened and counted against what the graph sent, with the CPU each process
//! used while it streamed; the MCAP writer alone; and the recorder's peak memory for a
//! recording 10 times as long as another.

use crate::ros::launch_file::load_launch_file;
use crate::ros::launcher::run_plan;
use crate::ros::msgs::{DeviceStatus, ReadoutStatus, RecorderStatus};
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
    /// Since the monitor started: first `device_status` with steps processed, and the last
    /// one whose count had grown (the streaming window, to the status period).
    first_processed_s: Option<f64>,
    last_growth_s: Option<f64>,
    /// Latest credits seen on `readout_status` and `recorder_status` (profiled runs).
    readout_credit: Option<u64>,
    recorder_credit: Option<u64>,
    /// Samples (every 5 ms while both credits are known and steps flow) and how many of
    /// them had the recorder's credit below the readout's.
    credit_samples: u64,
    recorder_tighter: u64,
}

/// Where the CPU went while the graph streamed (profiled runs only).
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunProfile {
    /// Wall time between the first and the last `device_status` that showed steps
    /// processed, s: the window the figures below cover.
    pub window_s: f64,
    /// CPU time of each node process in the window over its length, in cores (1.0: one
    /// core busy all the time), by `swrc node` kind.
    pub cpu_cores: Vec<(String, f64)>,
    /// Share of the machine's CPU time (all cores) that was busy in the window.
    pub machine_busy: f64,
    /// With a recorder: share of the window in which its credit was below the readout's,
    /// i.e. the recorder, not the graph, set how far ahead the source could run.
    pub recorder_credit_tighter: Option<f64>,
    /// The recorder's resident memory (VmRSS, MB) at [`RSS_POINTS`] of the window.
    pub recorder_rss_mb: Vec<(f64, f64)>,
}

/// Fractions of the streaming window at which the recorder's memory is reported.
pub const RSS_POINTS: [f64; 5] = [0.1, 0.25, 0.5, 0.75, 1.0];

/// CPU time of this process's children, s, summed by `swrc node` kind, and the
/// machine's busy and total jiffies.
struct CpuSample {
    t: f64,
    by_kind: std::collections::BTreeMap<String, f64>,
    /// Resident memory (VmRSS) by kind, MB.
    rss_mb: std::collections::BTreeMap<String, f64>,
    machine: Option<(u64, u64)>,
}

fn children_of_self() -> Vec<u32> {
    let me = std::process::id();
    let mut out = Vec::new();
    if let Ok(tasks) = std::fs::read_dir("/proc/self/task") {
        for t in tasks.flatten() {
            if let Ok(c) = std::fs::read_to_string(t.path().join("children")) {
                out.extend(c.split_whitespace().filter_map(|p| p.parse::<u32>().ok()));
            }
        }
    }
    if out.is_empty() {
        // Kernels without the `children` file: scan for processes whose parent is this one.
        if let Ok(procs) = std::fs::read_dir("/proc") {
            for p in procs.flatten() {
                let Some(pid) = p.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else {
                    continue;
                };
                if proc_stat_fields(pid).and_then(|f| f.get(1)?.parse::<u32>().ok()) == Some(me) {
                    out.push(pid);
                }
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// `/proc/PID/stat` fields after the command name: state, ppid, ..., utime (index 11),
/// stime (12).
fn proc_stat_fields(pid: u32) -> Option<Vec<String>> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &s[s.rfind(')')? + 1..];
    Some(rest.split_whitespace().map(str::to_string).collect())
}

fn cpu_sample(t: f64, tick: f64) -> CpuSample {
    let mut by_kind = std::collections::BTreeMap::new();
    let mut rss_mb = std::collections::BTreeMap::new();
    for pid in children_of_self() {
        let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
            continue;
        };
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        let kind = match args.get(1..3) {
            Some([n, k]) if *n == b"node" => String::from_utf8_lossy(k).into_owned(),
            _ => continue,
        };
        let Some(f) = proc_stat_fields(pid) else {
            continue;
        };
        let j = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        *by_kind.entry(kind.clone()).or_insert(0.0) += (j(11) + j(12)) as f64 * tick;
        let rss_kb = std::fs::read_to_string(format!("/proc/{pid}/status"))
            .ok()
            .and_then(|s| {
                let l = s.lines().find(|l| l.starts_with("VmRSS:"))?;
                l.split_whitespace().nth(1)?.parse::<f64>().ok()
            });
        if let Some(kb) = rss_kb {
            *rss_mb.entry(kind).or_insert(0.0) += kb * 1024.0 / 1e6;
        }
    }
    let machine = std::fs::read_to_string("/proc/stat").ok().and_then(|s| {
        let l = s.lines().next()?;
        let v: Vec<u64> = l
            .split_whitespace()
            .skip(1)
            .filter_map(|x| x.parse().ok())
            .collect();
        // user nice system idle iowait irq softirq steal (guest time is inside user).
        let total: u64 = v.iter().take(8).sum();
        let idle = v.get(3).copied().unwrap_or(0) + v.get(4).copied().unwrap_or(0);
        Some((total - idle, total))
    });
    CpuSample {
        t,
        by_kind,
        rss_mb,
        machine,
    }
}

/// The sample nearest to `t`.
fn nearest(samples: &[CpuSample], t: f64) -> Option<&CpuSample> {
    samples
        .iter()
        .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
}

/// Runs the throughput launch file with `steps` steps at `rate` Hz (0: unpaced).
///
/// # Errors
/// Launch or middleware failures, or a run that does not end with a result.
pub fn run_once(namespace: &str, steps: u64, rate: f64, mode: &str) -> Result<PipelineRun> {
    run_graph(namespace, steps, rate, mode, &[], false).map(|r| r.0)
}

/// [`run_graph`]'s figures, its profile and the readout's result line.
type GraphRun = (PipelineRun, RunProfile, serde_json::Value);

/// [`run_once`] with further launch arguments (`record`, `compression`, ...), and with
/// `profile` the CPU per process and the credits while it streams; also hands back the
/// readout's result line.
///
/// # Errors
/// As [`run_once`].
pub fn run_graph(
    namespace: &str,
    steps: u64,
    rate: f64,
    mode: &str,
    extra: &[(String, String)],
    profile: bool,
) -> Result<GraphRun> {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs/throughput.yaml");
    let path = if path.exists() {
        path
    } else {
        std::path::PathBuf::from("launch_configs/throughput.yaml")
    };
    let mut overrides = vec![
        ("namespace".to_string(), namespace.to_string()),
        ("steps".to_string(), steps.to_string()),
        ("rate".to_string(), format!("{rate:?}")),
        ("status_period".to_string(), "0.25".to_string()),
    ];
    overrides.extend(extra.iter().cloned());
    let plan = load_launch_file(&path, &overrides)?;

    let seen = Arc::new(Mutex::new(Seen::default()));
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let t0 = std::time::Instant::now();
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
                if profile {
                    return monitor_profiled(&mut node, &sub, &seen, &stop, t0).await;
                }
                let mut stream = Box::pin(sub.async_stream());
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    let next =
                        tokio::time::timeout(std::time::Duration::from_millis(100), stream.next());
                    if let Ok(Some(Ok((s, _)))) = next.await
                        && let Ok(mut g) = seen.lock()
                    {
                        on_device_status(&mut g, s, t0);
                    }
                }
                Ok(())
            })
        })
    };
    let sampler = profile.then(|| {
        let stop = stop.clone();
        std::thread::spawn(move || {
            // SAFETY: sysconf has no memory effects.
            let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
            let tick = 1.0 / if hz > 0 { hz as f64 } else { 100.0 };
            let mut samples = Vec::new();
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                samples.push(cpu_sample(t0.elapsed().as_secs_f64(), tick));
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            samples
        })
    });
    // Let the monitor be discovered before the graph starts.
    std::thread::sleep(std::time::Duration::from_millis(500));
    let outcome = run_plan(&plan);
    std::thread::sleep(std::time::Duration::from_millis(300));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = monitor.join();
    let samples = sampler.and_then(|s| s.join().ok()).unwrap_or_default();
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
    let mut prof = RunProfile::default();
    if let (Some(a), Some(b)) = (g.first_processed_s, g.last_growth_s)
        && let (Some(sa), Some(sb)) = (nearest(&samples, a), nearest(&samples, b))
        && sb.t > sa.t
    {
        let w = sb.t - sa.t;
        prof.window_s = b - a;
        prof.cpu_cores = sb
            .by_kind
            .iter()
            .map(|(k, c)| {
                (
                    k.clone(),
                    (c - sa.by_kind.get(k).copied().unwrap_or(0.0)) / w,
                )
            })
            .collect();
        prof.recorder_rss_mb = RSS_POINTS
            .iter()
            .filter_map(|&x| {
                let s = nearest(&samples, a + x * (b - a))?;
                Some((x, *s.rss_mb.get("recorder")?))
            })
            .collect();
        if let (Some((ba, ta)), Some((bb, tb))) = (sa.machine, sb.machine)
            && tb > ta
        {
            prof.machine_busy = (bb - ba) as f64 / (tb - ta) as f64;
        }
    }
    if g.credit_samples > 0 {
        prof.recorder_credit_tighter = Some(g.recorder_tighter as f64 / g.credit_samples as f64);
    }
    let run = PipelineRun {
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
    };
    Ok((run, prof, r))
}

fn on_device_status(g: &mut Seen, s: DeviceStatus, t0: std::time::Instant) {
    let t = t0.elapsed().as_secs_f64();
    if s.processed > 0 {
        g.first_processed_s.get_or_insert(t);
        if g.last.as_ref().is_none_or(|l| s.processed > l.processed) {
            g.last_growth_s = Some(t);
        }
    }
    if s.processed > 0 && s.real_time_factor > 0.0 {
        g.rtf.push(s.real_time_factor);
    }
    g.max_queue = g.max_queue.max(s.queue_depth);
    g.count += 1;
    g.last = Some(s);
}

/// The monitor of a profiled run: `device_status` as in [`run_once`], and the credits of
/// `readout_status` and `recorder_status`, compared every 5 ms while steps flow.
async fn monitor_profiled(
    node: &mut RosNode,
    device: &ros2_client::Subscription<DeviceStatus>,
    seen: &Mutex<Seen>,
    stop: &std::sync::atomic::AtomicBool,
    t0: std::time::Instant,
) -> Result<()> {
    let mut device = Box::pin(device.async_stream());
    let ro = node.subscription::<ReadoutStatus>("readout_status", status_qos())?;
    let rec = node.subscription::<RecorderStatus>("recorder_status", status_qos())?;
    let mut ro = Box::pin(ro.async_stream());
    let mut rec = Box::pin(rec.async_stream());
    let mut tick = tokio::time::interval(std::time::Duration::from_millis(5));
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        tokio::select! {
            Some(Ok((s, _))) = device.next() => {
                if let Ok(mut g) = seen.lock() {
                    on_device_status(&mut g, s, t0);
                }
            }
            Some(Ok((s, _))) = ro.next() => {
                if let Ok(mut g) = seen.lock() {
                    g.readout_credit = Some(s.accept_until);
                }
            }
            Some(Ok((s, _))) = rec.next() => {
                if s.ready && !s.closed && let Ok(mut g) = seen.lock() {
                    g.recorder_credit = Some(s.accept_until);
                }
            }
            _ = tick.tick() => {
                if let Ok(mut g) = seen.lock()
                    && let (Some(a), Some(b)) = (g.readout_credit, g.recorder_credit)
                    && g.first_processed_s.is_some()
                    && g.last.as_ref().is_some_and(|l| l.processed < a)
                {
                    g.credit_samples += 1;
                    if b < a {
                        g.recorder_tighter += 1;
                    }
                }
            }
        }
    }
    Ok(())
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

// ---------------------------------------------------------------------------------------
// `swrc bench record`

/// Sizes of `swrc bench record`.
#[derive(Debug, Clone)]
pub struct RecordBenchOptions {
    /// Wall time of each throughput run without recording, s (sets the step count).
    pub seconds: f64,
    /// Throughput steps; `None`: `seconds` times the rate of a short calibration run.
    pub steps: Option<u64>,
    /// Off / on pairs of throughput runs (alternated; medians reported).
    pub pairs: usize,
    /// Steps of each write-rate run of the writer alone.
    pub write_steps: u64,
    /// Write-rate runs per compression (interleaved; medians reported).
    pub write_runs: usize,
    /// Steps of the short memory run; the long one records 10 times as many (the
    /// recorder's memory keeps growing for the first ~200 000 steps before it levels off,
    /// so a shorter one compares warm-up with steady state).
    pub memory_steps: u64,
    /// The recorder's chunk compression (zstd, lz4, none) and chunk size in the graph runs.
    pub compression: String,
    pub chunk_size: u64,
}

impl Default for RecordBenchOptions {
    fn default() -> Self {
        RecordBenchOptions {
            seconds: 10.0,
            steps: None,
            pairs: 3,
            write_steps: 100_000,
            write_runs: 3,
            memory_steps: 200_000,
            compression: "zstd".into(),
            chunk_size: 1 << 20,
        }
    }
}

/// What a recording of a graph run holds, against what the graph sent.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RecordingCheck {
    pub file_bytes: u64,
    pub messages: u64,
    /// Messages per topic (the topic's last name component).
    pub topics: Vec<(String, u64)>,
    /// Whether signal, current and readout hold one message per step, prediction the
    /// readout's predictions and target none (the uniform source sends none); the status
    /// topics are not checked.
    pub complete: bool,
    /// Why the file does not open, or which count differs.
    pub problem: Option<String>,
}

/// One graph run of `swrc bench record`.
#[derive(Debug, Clone, Serialize)]
pub struct RecordRun {
    /// `off`, `on`, `memory S`, `memory 10S`.
    pub mode: String,
    pub steps: u64,
    pub steps_per_s: f64,
    pub wall_s: f64,
    pub latency_p50_s: f64,
    pub latency_p99_s: f64,
    /// Gaps and rejections seen by the readout and the device.
    pub lost: u64,
    pub rejected: u64,
    /// Predictions the readout published (its result line).
    pub predictions: u64,
    pub recorder_peak_rss_mb: Option<f64>,
    pub peak_rss_mb: Vec<(String, f64)>,
    pub recording: Option<RecordingCheck>,
    pub profile: RunProfile,
}

/// The writer alone, one compression.
#[derive(Debug, Clone, Serialize)]
pub struct WriteRate {
    pub compression: String,
    pub steps: u64,
    pub messages: u64,
    pub payload_bytes: u64,
    pub file_bytes: u64,
    pub chunks: u64,
    /// Median wall time from create to a finished, synced file, and every run's.
    pub median_s: f64,
    pub times_s: Vec<f64>,
    pub messages_per_s: f64,
    pub steps_per_s: f64,
    pub payload_mb_per_s: f64,
    pub file_mb_per_s: f64,
}

/// `swrc bench record`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct RecordBench {
    pub bench: &'static str,
    pub compression: String,
    pub chunk_size: u64,
    pub steps: u64,
    pub runs: Vec<RecordRun>,
    pub off_steps_per_s_median: f64,
    pub on_steps_per_s_median: f64,
    /// on / off medians; the goal is >= 0.90.
    pub ratio: f64,
    pub ratio_goal: f64,
    /// Every run without a lost or rejected step, and every recording complete.
    pub lossless: bool,
    pub write: Vec<WriteRate>,
    pub memory_short_steps: u64,
    pub memory_long_steps: u64,
    pub recorder_rss_short_mb: Option<f64>,
    pub recorder_rss_long_mb: Option<f64>,
    /// (long - short) / short; the goal is < 0.10.
    pub recorder_rss_growth: Option<f64>,
    pub cpus: usize,
    pub load_avg_1min_start: Option<f64>,
    pub load_avg_1min_end: Option<f64>,
    pub total_s: f64,
}

fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Opens a graph run's recording and compares its counts with what the graph sent.
fn check_recording(path: &std::path::Path, steps: u64, predictions: u64) -> RecordingCheck {
    let file_bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    let rec = match crate::recording::Recording::open(path) {
        Ok(r) => r,
        Err(e) => {
            return RecordingCheck {
                file_bytes,
                problem: Some(e.to_string()),
                ..Default::default()
            };
        }
    };
    let topics: Vec<(String, u64)> = rec
        .scan
        .channels
        .values()
        .map(|c| {
            let base = c.topic.rsplit('/').next().unwrap_or(&c.topic);
            (base.to_string(), c.messages)
        })
        .collect();
    let count = |t: &str| topics.iter().find(|(n, _)| n == t).map(|p| p.1);
    let want = [
        ("signal", steps),
        ("target", 0),
        ("current", steps),
        ("readout", steps),
        ("prediction", predictions),
    ];
    let wrong: Vec<String> = want
        .iter()
        .filter(|(t, n)| count(t) != Some(*n))
        .map(|(t, n)| format!("{t}: {} recorded, {n} sent", count(t).unwrap_or(0)))
        .collect();
    RecordingCheck {
        file_bytes,
        messages: rec.scan.messages,
        topics,
        complete: wrong.is_empty(),
        problem: (!wrong.is_empty()).then(|| wrong.join(", ")),
    }
}

/// One graph run, recording to `record` (if given) and checking the file.
fn record_run(
    ns: &str,
    steps: u64,
    mode: &str,
    record: Option<&std::path::Path>,
    opts: &RecordBenchOptions,
) -> Result<RecordRun> {
    let mut extra = Vec::new();
    if let Some(p) = record {
        extra.push(("record".to_string(), p.display().to_string()));
        extra.push(("compression".to_string(), opts.compression.clone()));
        extra.push(("chunk_size".to_string(), opts.chunk_size.to_string()));
    }
    eprintln!("[bench record] {mode}: {steps} steps");
    let (r, profile, result) = run_graph(ns, steps, 0.0, mode, &extra, true)?;
    let predictions = result["predictions"].as_u64().unwrap_or(0);
    let recording = record.map(|p| {
        let c = check_recording(p, steps, predictions);
        let _ = std::fs::remove_file(p);
        c
    });
    Ok(RecordRun {
        mode: mode.to_string(),
        steps: r.steps,
        steps_per_s: r.steps_per_s,
        wall_s: r.wall_s,
        latency_p50_s: r.latency_p50_s,
        latency_p99_s: r.latency_p99_s,
        lost: r.gaps + r.device_gaps,
        rejected: r.rejected + r.device_rejected,
        predictions,
        recorder_peak_rss_mb: r
            .peak_rss_mb
            .iter()
            .find(|(l, _)| l.starts_with("recorder"))
            .map(|p| p.1),
        peak_rss_mb: r.peak_rss_mb.clone(),
        recording,
        profile,
    })
}

/// CDR payloads of the throughput graph's messages, `pool` steps of them: the readout's
/// currents (a random ±1 mask times a uniform input, as the readout encodes it), the
/// response device's answers to them, the input and a prediction, plus one
/// `device_status` and `readout_status` (sent every [`STATUS_EVERY`] steps).
struct Payloads {
    steps: Vec<[Vec<u8>; 4]>,
    device_status: Vec<u8>,
    readout_status: Vec<u8>,
}

/// Steps between status messages in the write-rate runs (the graph's 0.25 s status
/// period at a few thousand steps/s).
const STATUS_EVERY: u64 = 1000;

fn graph_payloads(pool: usize) -> Result<Payloads> {
    use crate::ros::msgs::{ContactReadout, CurrentWaveform, Header, Signal, Time, to_cdr};
    use rand::{RngExt, SeedableRng};
    let cfg = crate::config::RunConfig::default();
    let (np, nv) = (cfg.np, cfg.nv);
    let (mut device, _) = crate::tasks::experiment::build_device(&cfg)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mask: Vec<f64> = (0..np * nv)
        .map(|_| if rng.random::<bool>() { 1.0 } else { -1.0 })
        .collect();
    let mut states = crate::device::ContactStates::new(np);
    let t0 = crate::ros::node::now_ns();
    let stamp = |n: usize, frame: &str| Header {
        stamp: Time::from_nanos(t0 + n as u64 * 40_000),
        frame_id: frame.to_string(),
    };
    let mut steps = Vec::with_capacity(pool);
    for n in 0..pool {
        let u: f64 = 0.5 * rng.random::<f64>();
        let j: Vec<f64> = mask
            .iter()
            .map(|b| b * u * cfg.current_per_input())
            .collect();
        device.process(&j, &mut states)?;
        let step = n as u64;
        let signal = Signal {
            header: stamp(n, "signal_source"),
            step,
            values: vec![u],
        };
        let current = CurrentWaveform {
            header: stamp(n, "reservoir_readout"),
            step,
            reset: false,
            slot_duration: cfg.theta,
            contacts: np as u32,
            current_density: j,
        };
        let readout = ContactReadout {
            header: stamp(n, "spinwave_device"),
            step,
            sim_time: device.simulated_time(),
            contacts: np as u32,
            m_x: states.mx.clone(),
            m_y: states.my.clone(),
            m_z: states.mz.clone(),
        };
        let prediction = Signal {
            header: stamp(n, "reservoir_readout"),
            step,
            values: vec![states.mx.iter().sum::<f64>()],
        };
        steps.push([
            to_cdr(&signal)?,
            to_cdr(&current)?,
            to_cdr(&readout)?,
            to_cdr(&prediction)?,
        ]);
    }
    let device_status = to_cdr(&DeviceStatus {
        header: stamp(0, "spinwave_device"),
        backend: "response".into(),
        contacts: np as u32,
        slot_duration: cfg.theta,
        processed: 123_456,
        last_step: 123_455,
        real_time_factor: 3.2e-5,
        ..Default::default()
    })?;
    let readout_status = to_cdr(&ReadoutStatus {
        header: stamp(0, "reservoir_readout"),
        mode: "predict".into(),
        signals: 123_456,
        encoded: 123_456,
        received: 123_400,
        accept_until: 123_912,
        predicted: 123_400,
        nrmse: f64::NAN,
        vpt: f64::NAN,
        ..Default::default()
    })?;
    Ok(Payloads {
        steps,
        device_status,
        readout_status,
    })
}

/// The writer alone: `steps` steps of the graph's mix to a new file in `dir`, as fast as
/// it takes them; wall time from create to the finished, synced file.
fn write_once(
    dir: &std::path::Path,
    compression: crate::recording::writer::ChunkCompression,
    chunk_size: u64,
    steps: u64,
    p: &Payloads,
) -> Result<(f64, crate::recording::writer::WriteSummary)> {
    use crate::recording::writer::OfferedQos;
    use crate::recording::{McapRecorder, RecordOptions};
    let path = dir.join(format!("write_{compression:?}.mcap"));
    let opts = RecordOptions {
        compression,
        chunk_size,
    };
    let t = std::time::Instant::now();
    let mut w = McapRecorder::create(&path, &opts)?;
    let mut ch = std::collections::BTreeMap::new();
    for (name, ty) in crate::ros::recorder_node::GRAPH_TOPICS {
        let id = w.channel(&format!("/bench/{name}"), ty, OfferedQos::for_type(ty))?;
        ch.insert(name, id);
    }
    let data = [ch["signal"], ch["current"], ch["readout"], ch["prediction"]];
    let (dev, ro) = (ch["device_status"], ch["readout_status"]);
    let t0 = crate::ros::node::now_ns();
    for n in 0..steps {
        let msgs = &p.steps[n as usize % p.steps.len()];
        let log = t0 + n * 40_000;
        for (c, m) in data.iter().zip(msgs) {
            w.write(*c, log, log - 20_000, m)?;
        }
        if n % STATUS_EVERY == 0 {
            w.write(dev, log, log - 20_000, &p.device_status)?;
            w.write(ro, log, log - 20_000, &p.readout_status)?;
        }
    }
    let summary = w.finish()?;
    let secs = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&path);
    Ok((secs, summary))
}

/// The write-rate part: `runs` runs of each compression, interleaved.
fn write_rates(dir: &std::path::Path, opts: &RecordBenchOptions) -> Result<Vec<WriteRate>> {
    use crate::recording::writer::ChunkCompression;
    let p = graph_payloads(4096)?;
    let kinds = [
        ("zstd", ChunkCompression::Zstd),
        ("lz4", ChunkCompression::Lz4),
        ("none", ChunkCompression::None),
    ];
    let mut times = vec![Vec::new(); kinds.len()];
    let mut summaries = vec![None; kinds.len()];
    for _ in 0..opts.write_runs.max(1) {
        for (i, (name, c)) in kinds.iter().enumerate() {
            let (s, sum) = write_once(dir, *c, opts.chunk_size, opts.write_steps, &p)?;
            eprintln!(
                "[bench record] writer alone, {name}: {} messages in {s:.3} s",
                sum.messages
            );
            times[i].push(s);
            summaries[i] = Some(sum);
        }
    }
    Ok(kinds
        .iter()
        .zip(times)
        .zip(summaries)
        .map(|(((name, _), t), sum)| {
            let sum = sum.unwrap_or_default();
            let m = median(&t);
            WriteRate {
                compression: name.to_string(),
                steps: opts.write_steps,
                messages: sum.messages,
                payload_bytes: sum.payload_bytes,
                file_bytes: sum.file_bytes,
                chunks: sum.chunks,
                median_s: m,
                times_s: t,
                messages_per_s: sum.messages as f64 / m,
                steps_per_s: opts.write_steps as f64 / m,
                payload_mb_per_s: sum.payload_bytes as f64 / m / 1e6,
                file_mb_per_s: sum.file_bytes as f64 / m / 1e6,
            }
        })
        .collect())
}

/// `swrc bench record`: the writer alone (zstd, lz4, none), a calibration, `pairs` pairs
/// of throughput runs without and with the recorder (alternated), then recordings of S and
/// 10 S steps for the recorder's peak memory. Prints the tables (and the JSON object on
/// the last line with `json`).
///
/// # Errors
/// Bad sizes, launch or middleware failures, a file that cannot be written.
pub fn run_record(opts: &RecordBenchOptions, json: bool) -> Result<RecordBench> {
    if !(opts.seconds.is_finite() && opts.seconds > 0.0) {
        return Err(Error::invalid(
            "--seconds",
            opts.seconds,
            "a positive number of seconds",
        ));
    }
    crate::recording::writer::ChunkCompression::parse(&opts.compression)?;
    crate::recording::RecordOptions {
        chunk_size: opts.chunk_size,
        ..Default::default()
    }
    .validate()?;
    if opts.write_steps == 0 || opts.memory_steps < 100 {
        return Err(Error::invalid(
            "--write-steps / --memory-steps",
            format!("{} / {}", opts.write_steps, opts.memory_steps),
            "write steps > 0, memory steps >= 100",
        ));
    }
    let started = std::time::Instant::now();
    let load_start = crate::bench::load_average();
    let dir = std::env::temp_dir().join(format!("swrc_bench_record_{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.display().to_string(),
        source: e,
    })?;
    let out = record_bench_in(&dir, opts, started, load_start);
    let _ = std::fs::remove_dir_all(&dir);
    let out = out?;
    print_record(&out);
    if json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| Error::format("json", e))?
        );
    }
    Ok(out)
}

fn record_bench_in(
    dir: &std::path::Path,
    opts: &RecordBenchOptions,
    started: std::time::Instant,
    load_start: Option<f64>,
) -> Result<RecordBench> {
    let write = write_rates(dir, opts)?;
    let pid = std::process::id();
    let mut k = 0;
    let mut ns = || {
        k += 1;
        format!("/swrc_bench_rec_{pid}_{k}")
    };
    let steps = match opts.steps {
        Some(s) => s.max(100),
        None => {
            let calib = run_once(&ns(), 10_000, 0.0, "calibration")?;
            ((opts.seconds * calib.steps_per_s) as u64).max(2_000)
        }
    };
    let mut runs = Vec::new();
    for i in 0..opts.pairs.max(1) {
        runs.push(record_run(&ns(), steps, "off", None, opts)?);
        let path = dir.join(format!("on_{i}.mcap"));
        runs.push(record_run(&ns(), steps, "on", Some(&path), opts)?);
    }
    let (short, long) = (opts.memory_steps, opts.memory_steps * 10);
    let path = dir.join("memory.mcap");
    runs.push(record_run(&ns(), short, "memory S", Some(&path), opts)?);
    runs.push(record_run(&ns(), long, "memory 10S", Some(&path), opts)?);

    let rate = |m: &str| {
        median(
            &runs
                .iter()
                .filter(|r| r.mode == m)
                .map(|r| r.steps_per_s)
                .collect::<Vec<_>>(),
        )
    };
    let (off, on) = (rate("off"), rate("on"));
    let rss = |m: &str| {
        runs.iter()
            .find(|r| r.mode == m)
            .and_then(|r| r.recorder_peak_rss_mb)
    };
    let (rs, rl) = (rss("memory S"), rss("memory 10S"));
    let lossless = runs
        .iter()
        .all(|r| r.lost == 0 && r.rejected == 0 && r.recording.as_ref().is_none_or(|c| c.complete));
    Ok(RecordBench {
        bench: "record",
        compression: opts.compression.clone(),
        chunk_size: opts.chunk_size,
        steps,
        off_steps_per_s_median: off,
        on_steps_per_s_median: on,
        ratio: on / off,
        ratio_goal: 0.9,
        lossless,
        write,
        memory_short_steps: short,
        memory_long_steps: long,
        recorder_rss_short_mb: rs,
        recorder_rss_long_mb: rl,
        recorder_rss_growth: rs.zip(rl).map(|(a, b)| (b - a) / a),
        cpus: std::thread::available_parallelism().map_or(0, |n| n.get()),
        load_avg_1min_start: load_start,
        load_avg_1min_end: crate::bench::load_average(),
        total_s: started.elapsed().as_secs_f64(),
        runs,
    })
}

fn print_record(b: &RecordBench) {
    let opt = |x: Option<f64>, p: usize| x.map_or("n/a".into(), |v| format!("{v:.p$}"));
    println!(
        "throughput graph (launch_configs/throughput.yaml: source, readout, device, and the recorder when on), unpaced, off / on alternated; recorder: {} chunks of {} B; {} CPUs, 1-min load average {} at the start, {} at the end; {:.0} s in all",
        b.compression,
        b.chunk_size,
        b.cpus,
        opt(b.load_avg_1min_start, 2),
        opt(b.load_avg_1min_end, 2),
        b.total_s
    );
    println!();
    println!(
        "| run | steps | steps/s | latency p50 / p99 ms | lost | rejected | recorded signal / current / readout / prediction | complete | file MB | recorder peak RSS MB | CPU cores: source / readout / device / recorder (machine busy) | recorder credit tighter |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &b.runs {
        let c = r.recording.as_ref();
        let count = |t: &str| {
            c.and_then(|c| c.topics.iter().find(|(n, _)| n == t))
                .map_or("-".into(), |p| p.1.to_string())
        };
        let cpu = |k: &str| {
            r.profile
                .cpu_cores
                .iter()
                .find(|(n, _)| n == k)
                .map_or("-".into(), |p| format!("{:.2}", p.1))
        };
        println!(
            "| {} | {} | {:.0} | {:.1} / {:.1} | {} | {} | {} | {} | {} | {} | {} / {} / {} / {} ({:.0} %) | {} |",
            r.mode,
            r.steps,
            r.steps_per_s,
            r.latency_p50_s * 1e3,
            r.latency_p99_s * 1e3,
            r.lost,
            r.rejected,
            if c.is_some() {
                format!(
                    "{} / {} / {} / {}",
                    count("signal"),
                    count("current"),
                    count("readout"),
                    count("prediction")
                )
            } else {
                "-".into()
            },
            c.map_or("-".into(), |c| {
                if c.complete {
                    "yes".to_string()
                } else {
                    format!("NO: {}", c.problem.clone().unwrap_or_default())
                }
            }),
            c.map_or("-".into(), |c| format!("{:.1}", c.file_bytes as f64 / 1e6)),
            opt(r.recorder_peak_rss_mb, 1),
            cpu("source"),
            cpu("readout"),
            cpu("device"),
            cpu("recorder"),
            r.profile.machine_busy * 100.0,
            r.profile
                .recorder_credit_tighter
                .map_or("-".into(), |x| format!("{:.0} %", x * 100.0)),
        );
    }
    println!();
    println!("| figure | value | goal |");
    println!("|---|---|---|");
    println!(
        "| steps/s, recording off (median of {}) | {:.0} | |",
        b.runs.iter().filter(|r| r.mode == "off").count(),
        b.off_steps_per_s_median
    );
    println!(
        "| steps/s, recording on (median of {}) | {:.0} | |",
        b.runs.iter().filter(|r| r.mode == "on").count(),
        b.on_steps_per_s_median
    );
    println!(
        "| on / off | {:.3} | >= {:.2}{} |",
        b.ratio,
        b.ratio_goal,
        if b.ratio >= b.ratio_goal {
            ""
        } else {
            " (missed)"
        }
    );
    println!(
        "| lost + rejected steps, incomplete recordings | {} | 0 |",
        if b.lossless { "0" } else { "SOME (see above)" }
    );
    println!(
        "| recorder peak RSS, {} vs {} steps, MB | {} vs {} ({}) | < +10 % |",
        b.memory_short_steps,
        b.memory_long_steps,
        opt(b.recorder_rss_short_mb, 1),
        opt(b.recorder_rss_long_mb, 1),
        b.recorder_rss_growth
            .map_or("n/a".into(), |g| format!("{:+.1} %", g * 100.0))
    );
    for r in b.runs.iter().filter(|r| r.mode.starts_with("memory")) {
        if !r.profile.recorder_rss_mb.is_empty() {
            println!(
                "| recorder RSS in the {} run ({} steps) at {} of its streaming, MB | {} | |",
                r.mode,
                r.steps,
                r.profile
                    .recorder_rss_mb
                    .iter()
                    .map(|p| format!("{:.0} %", p.0 * 100.0))
                    .collect::<Vec<_>>()
                    .join(" / "),
                r.profile
                    .recorder_rss_mb
                    .iter()
                    .map(|p| format!("{:.1}", p.1))
                    .collect::<Vec<_>>()
                    .join(" / ")
            );
        }
    }
    println!();
    if let Some(w) = b.write.first() {
        println!(
            "writer alone (McapRecorder, no DDS): {} steps of the graph's mix (per step a Signal input, a CurrentWaveform and a ContactReadout of 8 contacts x 8 slots, a Signal prediction; device_status and readout_status every {STATUS_EVERY} steps: {} messages, {:.1} MB of payload), pre-encoded, to a file in the temp dir, create to synced close; medians of {}",
            w.steps,
            w.messages,
            w.payload_bytes as f64 / 1e6,
            w.times_s.len()
        );
    }
    println!(
        "| compression | s (min .. max) | messages/s | steps/s | payload MB/s | file MB/s | file / payload | chunks |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for w in &b.write {
        let (lo, hi) = w
            .times_s
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
        println!(
            "| {} | {:.3} ({:.3} .. {:.3}) | {:.0} | {:.0} | {:.0} | {:.0} | {:.3} | {} |",
            w.compression,
            w.median_s,
            lo,
            hi,
            w.messages_per_s,
            w.steps_per_s,
            w.payload_mb_per_s,
            w.file_mb_per_s,
            w.file_bytes as f64 / w.payload_bytes.max(1) as f64,
            w.chunks
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::writer::{ChunkCompression, OfferedQos};
    use crate::recording::{McapRecorder, MessageType, RecordOptions};
    use crate::ros::recorder_node::GRAPH_TOPICS;

    #[test]
    fn medians() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, f64::NAN, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
    }

    /// The payloads decode as their types, and a recording of them with one readout
    /// missing is found incomplete, naming the topic.
    #[test]
    fn recording_check_counts_each_topic() {
        let p = graph_payloads(8).unwrap();
        for (m, ty) in p.steps[3].iter().zip([
            MessageType::Signal,
            MessageType::CurrentWaveform,
            MessageType::ContactReadout,
            MessageType::Signal,
        ]) {
            assert_eq!(ty.decode(m).unwrap().step(), Some(3));
        }
        let dir = std::env::temp_dir().join(format!("swrc_rec_check_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, skip_readout: Option<u64>| {
            let path = dir.join(name);
            let opts = RecordOptions {
                compression: ChunkCompression::Lz4,
                chunk_size: 4096,
            };
            let mut w = McapRecorder::create(&path, &opts).unwrap();
            let ch: Vec<u16> = GRAPH_TOPICS
                .iter()
                .map(|(n, t)| w.channel(&format!("/x/{n}"), *t, OfferedQos::for_type(*t)))
                .collect::<Result<_>>()
                .unwrap();
            // signal, current, readout, prediction are GRAPH_TOPICS 0, 2, 3, 4.
            for n in 0..20u64 {
                for (k, c) in [ch[0], ch[2], ch[3], ch[4]].into_iter().enumerate() {
                    if k == 2 && skip_readout == Some(n) {
                        continue;
                    }
                    w.write(c, n + 1, n + 1, &p.steps[n as usize % 8][k])
                        .unwrap();
                }
            }
            w.write(ch[5], 30, 30, &p.device_status).unwrap();
            w.finish().unwrap();
            path
        };
        let ok = check_recording(&write("ok.mcap", None), 20, 20);
        assert!(ok.complete, "{ok:?}");
        assert_eq!(ok.messages, 81);
        let bad = check_recording(&write("bad.mcap", Some(7)), 20, 20);
        assert!(!bad.complete);
        assert_eq!(
            bad.problem.as_deref(),
            Some("readout: 19 recorded, 20 sent")
        );
        let short = check_recording(&dir.join("ok.mcap"), 21, 20);
        assert!(
            short
                .problem
                .unwrap()
                .contains("signal: 20 recorded, 21 sent")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
