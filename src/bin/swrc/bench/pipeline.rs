//! `swrc bench pipeline`: the graph of `launch_configs/throughput.yaml` (source, readout,
//! device as separate processes over DDS on loopback), run as fast as it goes and then
//! paced at 1 kHz, each for a given wall time. A monitor node in this process records
//! what `device_status` shows while it runs (real-time factor, lag, queue depth), and the
//! launcher records each process's peak memory.

use futures::StreamExt;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use swrc::launch::run::run_plan;
use swrc::launch::schema::load_launch_file;
use swrc::ros::node::{RosNode, status_qos};
use swrc::wire::latency::{HistogramJson, LatencyHistogram};
use swrc::wire::msgs::{DeviceStatus, ReadoutStatus, RecorderStatus};
use swrc::{Error, Result};

/// One run of the graph.
#[derive(Debug, Clone, Serialize)]
pub struct PipelineRun {
    pub mode: String,
    /// Source rate, Hz (0: unpaced).
    pub rate: f64,
    pub steps: u64,
    pub rate_hz: f64,
    pub wall_s: f64,
    pub steps_per_s: f64,
    pub latency_p50_s: f64,
    pub latency_p99_s: f64,
    pub latency_p999_s: f64,
    pub latency_max_s: f64,
    /// The two legs of the step latency, split at the device's readout stamp: current
    /// published -> device done (DDS to the device, its queue and compute), and device
    /// done -> readout received (DDS back).
    pub to_device_p50_s: f64,
    pub to_device_p99_s: f64,
    pub to_device_max_s: f64,
    pub from_device_p50_s: f64,
    pub from_device_p99_s: f64,
    pub from_device_max_s: f64,
    /// Steps lost: gaps seen by the readout plus those seen by the device.
    pub lost: u64,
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
    /// Load average (1 min) when the run ended: the machine may be shared.
    pub load_average: f64,
    /// The readout's step-latency histogram (plotted, not printed).
    #[serde(skip)]
    pub histogram: Option<LatencyHistogram>,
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
    by_kind: BTreeMap<String, f64>,
    /// Resident memory (VmRSS) by kind, MB.
    rss_mb: BTreeMap<String, f64>,
    machine: Option<(u64, u64)>,
}

fn children_of_self() -> Vec<u32> {
    let me = std::process::id();
    let dir = |p: &str| std::fs::read_dir(p).into_iter().flatten().flatten();
    let mut out: Vec<u32> = dir("/proc/self/task")
        .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
        .flat_map(|c| {
            let pids = c.split_whitespace().filter_map(|p| p.parse::<u32>().ok());
            pids.collect::<Vec<_>>()
        })
        .collect();
    if out.is_empty() {
        // Kernels without the `children` file: scan for processes whose parent is this one.
        let parent = |pid| proc_stat_fields(pid).and_then(|f| f.get(1)?.parse::<u32>().ok());
        out = dir("/proc")
            .filter_map(|p| p.file_name().to_str()?.parse::<u32>().ok())
            .filter(|&pid| parent(pid) == Some(me))
            .collect();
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
    let mut by_kind = BTreeMap::new();
    let mut rss_mb = BTreeMap::new();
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

/// Runs the throughput launch file with `steps` steps at `rate` Hz (0: unpaced) and the
/// `extra` launch arguments, with `profile` also the CPU per process and the credits while
/// it streams; hands back its figures, its profile and the readout's result line.
///
/// # Errors
/// Launch or middleware failures, or a run that does not end with a result.
pub fn run_graph(
    namespace: &str,
    steps: u64,
    rate: f64,
    mode: &str,
    extra: &[(String, String)],
    profile: bool,
) -> Result<(PipelineRun, RunProfile, serde_json::Value)> {
    const FILE: &str = "launch_configs/throughput.yaml";
    let path = Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(FILE))
        .filter(|p| p.exists())
        .unwrap_or_else(|| FILE.into());
    let mut overrides = vec![
        ("namespace".to_string(), namespace.to_string()),
        ("steps".to_string(), steps.to_string()),
        ("rate".to_string(), format!("{rate:?}")),
        ("status_period".to_string(), "0.25".to_string()),
    ];
    overrides.extend(extra.iter().cloned());
    let plan = load_launch_file(&path, &overrides)?;

    let seen = Arc::new(Mutex::new(Seen::default()));
    let stop = Arc::new(AtomicBool::new(false));
    let t0 = Instant::now();
    let monitor = {
        let (seen, stop, ns) = (seen.clone(), stop.clone(), namespace.to_string());
        std::thread::spawn(move || -> Result<()> {
            let rt = swrc::ros::node::runtime()?;
            rt.block_on(async move {
                let args = swrc::launch::ros_args::RosArgs {
                    namespace: Some(ns),
                    ..Default::default()
                };
                let mut node = RosNode::new("bench_monitor", args, &[])?;
                let sub = node.subscription::<DeviceStatus>("device_status", status_qos())?;
                if profile {
                    return monitor_profiled(&mut node, &sub, &seen, &stop, t0).await;
                }
                let mut stream = Box::pin(sub.async_stream());
                while !stop.load(Ordering::Relaxed) {
                    let next = tokio::time::timeout(Duration::from_millis(100), stream.next());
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
            while !stop.load(Ordering::Relaxed) {
                samples.push(cpu_sample(t0.elapsed().as_secs_f64(), tick));
                std::thread::sleep(Duration::from_millis(100));
            }
            samples
        })
    });
    // Let the monitor be discovered before the graph starts.
    std::thread::sleep(Duration::from_millis(500));
    let outcome = run_plan(&plan);
    std::thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::Relaxed);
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
    let histogram = serde_json::from_value::<HistogramJson>(r["latency_hist"].clone())
        .ok()
        .and_then(|j| LatencyHistogram::from_json(&j));
    let run = PipelineRun {
        mode: mode.to_string(),
        rate,
        steps: u("steps"),
        rate_hz: rate,
        wall_s: f("streaming_s"),
        steps_per_s: f("steps_per_s"),
        latency_p50_s: f("latency_p50_s"),
        latency_p99_s: f("latency_p99_s"),
        latency_p999_s: f("latency_p999_s"),
        latency_max_s: f("latency_max_s"),
        to_device_p50_s: f("to_device_p50_s"),
        to_device_p99_s: f("to_device_p99_s"),
        to_device_max_s: f("to_device_max_s"),
        from_device_p50_s: f("from_device_p50_s"),
        from_device_p99_s: f("from_device_p99_s"),
        from_device_max_s: f("from_device_max_s"),
        lost: u("gaps") + last.gaps,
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
        load_average: swrc::sys::load_average().unwrap_or(f64::NAN),
        histogram,
    };
    Ok((run, prof, r))
}

fn on_device_status(g: &mut Seen, s: DeviceStatus, t0: Instant) {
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

/// The monitor of a profiled run: `device_status` as in [`run_graph`], and the credits of
/// `readout_status` and `recorder_status`, compared every 5 ms while steps flow.
async fn monitor_profiled(
    node: &mut RosNode,
    device: &ros2_client::Subscription<DeviceStatus>,
    seen: &Mutex<Seen>,
    stop: &AtomicBool,
    t0: Instant,
) -> Result<()> {
    let mut device = Box::pin(device.async_stream());
    let ro = node.subscription::<ReadoutStatus>("readout_status", status_qos())?;
    let rec = node.subscription::<RecorderStatus>("recorder_status", status_qos())?;
    let mut ro = Box::pin(ro.async_stream());
    let mut rec = Box::pin(rec.async_stream());
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    while !stop.load(Ordering::Relaxed) {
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

/// What `swrc bench pipeline` runs.
#[derive(Debug, Clone)]
pub struct PipelineOptions {
    /// Wall time of each run, s.
    pub seconds: f64,
    /// Source rates, Hz (0: unpaced); empty: unpaced, 100 Hz, 1 kHz and 10 kHz.
    pub rates: Vec<f64>,
    /// Folder of the latency histogram PNG.
    pub out: std::path::PathBuf,
    /// SCHED_FIFO priority of the source, the readout and the device in paced runs (0: off).
    pub realtime_priority: u64,
    /// One JSON line per run.
    pub json: bool,
}

/// Rates run when none is given.
pub const DEFAULT_RATES: [f64; 4] = [0.0, 100.0, 1000.0, 10_000.0];

/// A rate's label: "unpaced", "100 Hz", "1 kHz", "10 kHz".
fn rate_label(rate: f64) -> String {
    match rate {
        r if r == 0.0 => "unpaced".into(),
        r if r >= 1000.0 && (r / 1000.0).fract() == 0.0 => format!("{} kHz", r / 1000.0),
        r => format!("{r} Hz"),
    }
}

/// Checks the options: a finite positive run length, rates finite and >= 0, a priority
/// in 0..=99.
///
/// # Errors
/// [`Error::invalid`] naming the flag.
pub fn check_options(o: &PipelineOptions) -> Result<()> {
    if !(o.seconds.is_finite() && o.seconds > 0.0 && o.seconds <= 86_400.0) {
        return Err(Error::invalid(
            "--seconds",
            o.seconds,
            "seconds in (0, 86400]",
        ));
    }
    if let Some(r) = o
        .rates
        .iter()
        .find(|r| !(r.is_finite() && **r >= 0.0 && **r <= 1e6))
    {
        return Err(Error::invalid("--rate", r, "Hz in [0, 1e6] (0: unpaced)"));
    }
    if o.realtime_priority > 99 {
        return Err(Error::invalid(
            "--realtime-priority",
            o.realtime_priority,
            "0 (off) or 1..=99",
        ));
    }
    Ok(())
}

/// The benchmark: for an unpaced run a short calibration sets the step count of
/// `seconds`; each rate then runs `seconds`. Prints a table (p50 / p99 / p99.9 / max per
/// rate), with `json` one JSON line per run, and writes the latency histogram PNG to
/// `out`; `extra` launch arguments pick the device (`backend`, `kernels`).
///
/// # Errors
/// Bad options, or as [`run_graph`].
pub fn run(o: &PipelineOptions, extra: &[(String, String)]) -> Result<()> {
    check_options(o)?;
    let ns = format!("/swrc_bench_{}", std::process::id());
    let rates = if o.rates.is_empty() {
        DEFAULT_RATES.to_vec()
    } else {
        o.rates.clone()
    };
    let mut runs = Vec::new();
    let mut calibrated: Option<f64> = None;
    for &rate in &rates {
        let mut args = extra.to_vec();
        // A paced node sleeps between steps; unpaced, SCHED_FIFO would take both cores
        // from everything else on the host.
        if rate > 0.0 && o.realtime_priority > 0 {
            args.push(("realtime_priority".into(), o.realtime_priority.to_string()));
        }
        let steps = if rate > 0.0 {
            ((o.seconds * rate) as u64).max(1)
        } else {
            let per_s = match calibrated {
                Some(v) => v,
                None => {
                    let c = run_graph(&ns, 20_000, 0.0, "calibration", &args, false)?.0;
                    *calibrated.insert(c.steps_per_s)
                }
            };
            ((o.seconds * per_s) as u64).max(2_000)
        };
        let r = run_graph(&ns, steps, rate, &rate_label(rate), &args, false)?.0;
        if o.json {
            println!("{}", serde_json::to_string(&r)?);
        }
        runs.push(r);
    }
    let backend = extra
        .iter()
        .find(|(k, _)| k == "backend")
        .map_or("response", |(_, v)| v.as_str());
    println!(
        "device backend: {backend}; load average (1 min) at the end: {:.2}",
        swrc::sys::load_average().unwrap_or(f64::NAN)
    );
    println!(
        "| mode | steps | wall s | steps/s | latency p50 ms | p99 ms | p99.9 ms | max ms | to device p99 ms | from device p99 ms | lost | rejected | device max lag ms | max queue | peak RSS MB (3 processes) | load avg |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &runs {
        println!(
            "| {} | {} | {:.1} | {:.0} | {:.3} | {:.3} | {:.3} | {:.1} | {:.3} | {:.3} | {} | {} | {:.1} | {} | {:.1} | {:.2} |",
            r.mode,
            r.steps,
            r.wall_s,
            r.steps_per_s,
            r.latency_p50_s * 1e3,
            r.latency_p99_s * 1e3,
            r.latency_p999_s * 1e3,
            r.latency_max_s * 1e3,
            r.to_device_p99_s * 1e3,
            r.from_device_p99_s * 1e3,
            r.lost,
            r.rejected + r.device_rejected,
            r.max_lag_s * 1e3,
            r.max_queue_depth,
            r.peak_rss_total_mb,
            r.load_average
        );
    }
    let png = o.out.join("latency_histogram.png");
    match latency_plot(&runs, &png) {
        Ok(()) => println!("latency histogram: {}", png.display()),
        Err(e) => eprintln!("latency histogram not written: {e}"),
    }
    Ok(())
}

/// One series per run: the share of its steps per histogram bin (merged 4 at a time,
/// 8% wide, so that sparse tails stay visible) against latency on a log axis.
///
/// # Errors
/// The folder cannot be made or the plot fails.
fn latency_plot(runs: &[PipelineRun], png: &std::path::Path) -> Result<()> {
    const MERGE: usize = 4;
    let series: Vec<swrc::plot::Series> = runs
        .iter()
        .filter_map(|r| {
            let h = r.histogram.as_ref()?;
            let mut merged: BTreeMap<usize, u64> = BTreeMap::new();
            for (i, c) in h.nonempty() {
                *merged.entry(i / MERGE).or_insert(0) += c;
            }
            let total = h.count.max(1) as f64;
            let (x, y) = merged
                .into_iter()
                .map(|(j, c)| {
                    let lo = LatencyHistogram::lower_edge(j * MERGE);
                    let hi = LatencyHistogram::lower_edge((j + 1) * MERGE);
                    ((lo * hi).sqrt() * 1e3, c as f64 / total)
                })
                .unzip();
            Some(swrc::plot::Series::new(r.mode.clone(), x, y))
        })
        .collect();
    if series.is_empty() {
        return Err(Error::format(
            "bench pipeline",
            "no run reported a histogram",
        ));
    }
    if let Some(dir) = png.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::format(&dir.display().to_string(), e))?;
    }
    swrc::plot::line_plot(
        png,
        "Step latency (current published -> readout received)",
        "latency, ms (log)",
        "share of steps per 8% bin",
        &series,
        true,
    )
}
