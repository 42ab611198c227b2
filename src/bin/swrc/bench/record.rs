//! `swrc bench record`: the throughput graph (launch_configs/throughput.yaml) without and
//! with the recorder (alternated, medians), each recording opened and counted against what
//! the graph sent, with the CPU each process used while it streamed; the MCAP writer alone;
//! and the recorder's peak memory for a recording 10 times as long as another.

use super::BenchArgs;
use super::pipeline::{RunProfile, run_graph};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;
use swrc::recording::writer::{ChunkCompression, OfferedQos, WriteSummary};
use swrc::wire::msgs::{DeviceStatus, ReadoutStatus};
use swrc::{Error, Result};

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
    /// CPU seconds per step over the streaming window (the profile's cores over the
    /// run's steps/s): the recorder's, and the three node processes' together.
    pub recorder_cpu_per_step_s: Option<f64>,
    pub graph_cpu_per_step_s: Option<f64>,
    /// recorder / graph, both measured in this run.
    pub cpu_ratio: Option<f64>,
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
    /// Medians over the `on` runs of the per-run figures of the same names; the goal for
    /// the ratio is <= 0.25.
    pub recorder_cpu_per_step_s: Option<f64>,
    pub graph_cpu_per_step_s: Option<f64>,
    pub cpu_ratio: Option<f64>,
    pub cpu_ratio_goal: f64,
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
fn check_recording(path: &Path, steps: u64, predictions: u64) -> RecordingCheck {
    let file_bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    let rec = match swrc::recording::Recording::open(path) {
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
    record: Option<&Path>,
    opts: &BenchArgs,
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
    let (recorder_cpu_per_step_s, graph_cpu_per_step_s) = cpu_per_step(&profile, r.steps_per_s);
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
        recorder_cpu_per_step_s,
        graph_cpu_per_step_s,
        cpu_ratio: recorder_cpu_per_step_s
            .zip(graph_cpu_per_step_s)
            .map(|(a, b)| a / b),
        profile,
    })
}

/// CPU seconds per step of the recorder and of the graph's three nodes (source, readout,
/// device), from the cores each used in the streaming window at `steps_per_s`; `None`
/// where the profile has no such process or no rate.
fn cpu_per_step(p: &RunProfile, steps_per_s: f64) -> (Option<f64>, Option<f64>) {
    if !(steps_per_s.is_finite() && steps_per_s > 0.0) {
        return (None, None);
    }
    let cores = |k: &str| p.cpu_cores.iter().find(|(n, _)| n == k).map(|c| c.1);
    let graph = ["source", "readout", "device"]
        .into_iter()
        .map(cores)
        .sum::<Option<f64>>();
    (
        cores("recorder").map(|c| c / steps_per_s),
        graph.map(|c| c / steps_per_s),
    )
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
    use rand::{RngExt, SeedableRng};
    use swrc::wire::msgs::{ContactReadout, CurrentWaveform, Header, Signal, Time, to_cdr};
    let cfg = swrc::config::RunConfig::default().validated()?;
    let (np, nv) = (cfg.np, cfg.nv);
    let (mut device, _) = swrc::device::factory::build_device(&cfg)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mask: Vec<f64> = (0..np * nv)
        .map(|_| if rng.random::<bool>() { 1.0 } else { -1.0 })
        .collect();
    let mut states = swrc::device::ContactStates::new(np);
    let t0 = swrc::ros::node::now_ns();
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
    dir: &Path,
    compression: ChunkCompression,
    chunk_size: u64,
    steps: u64,
    p: &Payloads,
) -> Result<(f64, WriteSummary)> {
    use swrc::recording::{McapRecorder, RecordOptions};
    let path = dir.join(format!("write_{compression:?}.mcap"));
    // Each run writes afresh (the writer never replaces an existing file).
    let _ = std::fs::remove_file(&path);
    let opts = RecordOptions {
        compression,
        chunk_size,
    };
    let t = Instant::now();
    let mut w = McapRecorder::create(&path, &opts)?;
    let mut ch = std::collections::BTreeMap::new();
    for (name, ty) in swrc::ros::recorder_node::GRAPH_TOPICS {
        let id = w.channel(&format!("/bench/{name}"), ty, OfferedQos::for_type(ty))?;
        ch.insert(name, id);
    }
    let data = [ch["signal"], ch["current"], ch["readout"], ch["prediction"]];
    let (dev, ro) = (ch["device_status"], ch["readout_status"]);
    let t0 = swrc::ros::node::now_ns();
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
fn write_rates(dir: &Path, opts: &BenchArgs) -> Result<Vec<WriteRate>> {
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
pub fn run_record(opts: &BenchArgs) -> Result<()> {
    ChunkCompression::parse(&opts.compression)?;
    swrc::recording::RecordOptions {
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
    let started = Instant::now();
    let load_start = swrc::sys::load_average();
    let dir = std::env::temp_dir().join(format!("swrc_bench_record_{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let out = record_bench_in(&dir, opts, started, load_start);
    let _ = std::fs::remove_dir_all(&dir);
    let out = out?;
    print_record(&out);
    crate::print_json(opts.json, &out)
}

fn record_bench_in(
    dir: &Path,
    opts: &BenchArgs,
    started: Instant,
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
            let (calib, ..) = run_graph(&ns(), 10_000, 0.0, "calibration", &[], false)?;
            ((opts.seconds.unwrap_or(10.0) * calib.steps_per_s) as u64).max(2_000)
        }
    };
    let mut runs = Vec::new();
    for i in 0..opts.pairs.max(1) {
        runs.push(record_run(&ns(), steps, "off", None, opts)?);
        let path = dir.join(format!("on_{i}.mcap"));
        runs.push(record_run(&ns(), steps, "on", Some(&path), opts)?);
    }
    // The recorder's memory grows for the first ~200 000 steps before it levels off, so a
    // shorter S compares warm-up with steady state.
    let (short, long) = (opts.memory_steps, opts.memory_steps * 10);
    let path = dir.join("memory.mcap");
    runs.push(record_run(&ns(), short, "memory S", Some(&path), opts)?);
    // The recorder never replaces an existing file.
    let _ = std::fs::remove_file(&path);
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
    let on_median = |f: fn(&RecordRun) -> Option<f64>| {
        let v: Vec<f64> = runs
            .iter()
            .filter(|r| r.mode == "on")
            .filter_map(f)
            .collect();
        (!v.is_empty()).then(|| median(&v))
    };
    let recorder_cpu = on_median(|r| r.recorder_cpu_per_step_s);
    let graph_cpu = on_median(|r| r.graph_cpu_per_step_s);
    let cpu_ratio = on_median(|r| r.cpu_ratio);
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
        recorder_cpu_per_step_s: recorder_cpu,
        graph_cpu_per_step_s: graph_cpu,
        cpu_ratio,
        cpu_ratio_goal: 0.25,
        write,
        memory_short_steps: short,
        memory_long_steps: long,
        recorder_rss_short_mb: rs,
        recorder_rss_long_mb: rl,
        recorder_rss_growth: rs.zip(rl).map(|(a, b)| (b - a) / a),
        cpus: std::thread::available_parallelism().map_or(0, |n| n.get()),
        load_avg_1min_start: load_start,
        load_avg_1min_end: swrc::sys::load_average(),
        total_s: started.elapsed().as_secs_f64(),
        runs,
    })
}

/// `graph / recorder (ratio)` in us per step, `-` where a figure is missing.
fn per_step(graph: Option<f64>, recorder: Option<f64>, ratio: Option<f64>) -> String {
    match (graph, recorder, ratio) {
        (Some(g), Some(r), Some(x)) => format!("{:.1} / {:.1} ({x:.3})", g * 1e6, r * 1e6),
        (Some(g), None, _) => format!("{:.1} / -", g * 1e6),
        _ => "-".into(),
    }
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
        "| run | steps | steps/s | latency p50 / p99 ms | lost | rejected | recorded signal / current / readout / prediction | complete | file MB | recorder peak RSS MB | CPU cores: source / readout / device / recorder (machine busy) | CPU us per step: graph / recorder (ratio) | recorder credit tighter |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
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
        let counts = ["signal", "current", "readout", "prediction"].map(count);
        println!(
            "| {} | {} | {:.0} | {:.1} / {:.1} | {} | {} | {} | {} | {} | {} | {} ({:.0} %) | {} | {} |",
            r.mode,
            r.steps,
            r.steps_per_s,
            r.latency_p50_s * 1e3,
            r.latency_p99_s * 1e3,
            r.lost,
            r.rejected,
            c.map_or("-".into(), |_| counts.join(" / ")),
            c.map_or("-".into(), |c| {
                if c.complete {
                    "yes".to_string()
                } else {
                    format!("NO: {}", c.problem.clone().unwrap_or_default())
                }
            }),
            c.map_or("-".into(), |c| format!("{:.1}", c.file_bytes as f64 / 1e6)),
            opt(r.recorder_peak_rss_mb, 1),
            ["source", "readout", "device", "recorder"]
                .map(cpu)
                .join(" / "),
            r.profile.machine_busy * 100.0,
            per_step(
                r.graph_cpu_per_step_s,
                r.recorder_cpu_per_step_s,
                r.cpu_ratio
            ),
            r.profile
                .recorder_credit_tighter
                .map_or("-".into(), |x| format!("{:.0} %", x * 100.0)),
        );
    }
    println!();
    println!("| figure | value | goal |");
    println!("|---|---|---|");
    for (mode, median) in [
        ("off", b.off_steps_per_s_median),
        ("on", b.on_steps_per_s_median),
    ] {
        let n = b.runs.iter().filter(|r| r.mode == mode).count();
        println!("| steps/s, recording {mode} (median of {n}) | {median:.0} | |");
    }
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
        "| CPU per recorded step, us: graph (3 nodes) / recorder (ratio; median of the on runs) | {} | ratio <= {:.2}{} |",
        per_step(
            b.graph_cpu_per_step_s,
            b.recorder_cpu_per_step_s,
            b.cpu_ratio
        ),
        b.cpu_ratio_goal,
        if b.cpu_ratio.is_some_and(|r| r <= b.cpu_ratio_goal) {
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
        let rss = &r.profile.recorder_rss_mb;
        let join = |f: fn(&(f64, f64)) -> String| rss.iter().map(f).collect::<Vec<_>>().join(" / ");
        if !rss.is_empty() {
            println!(
                "| recorder RSS in the {} run ({} steps) at {} of its streaming, MB | {} | |",
                r.mode,
                r.steps,
                join(|p| format!("{:.0} %", p.0 * 100.0)),
                join(|p| format!("{:.1}", p.1))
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
    use swrc::recording::{McapRecorder, MessageType, RecordOptions};
    use swrc::ros::recorder_node::GRAPH_TOPICS;

    #[test]
    fn cpu_per_step_divides_each_part_by_the_rate() {
        let cores = |v: &[(&str, f64)]| RunProfile {
            cpu_cores: v.iter().map(|(k, c)| (k.to_string(), *c)).collect(),
            ..Default::default()
        };
        let on = cores(&[
            ("device", 0.8),
            ("readout", 0.6),
            ("recorder", 0.3),
            ("source", 0.1),
        ]);
        let (rec, graph) = cpu_per_step(&on, 10_000.0);
        assert!((rec.unwrap() - 30e-6).abs() < 1e-15, "{rec:?}");
        assert!((graph.unwrap() - 150e-6).abs() < 1e-15, "{graph:?}");
        let off = cores(&[("device", 0.8), ("readout", 0.6), ("source", 0.1)]);
        assert_eq!(cpu_per_step(&off, 10_000.0).0, None);
        // A graph missing a node, or no rate, gives no figure rather than a wrong one.
        assert_eq!(cpu_per_step(&cores(&[("device", 0.8)]), 1e4).1, None);
        assert_eq!(cpu_per_step(&on, 0.0), (None, None));
    }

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
