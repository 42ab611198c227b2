//! `swrc bench`: wall time of the full NARMA10 protocol (kernel set-up, 11,000 input steps
//! through the device, training and scoring), median of repeated runs, and peak memory.

mod narma10;
mod pipeline;
mod record;

use swrc::Result;
use swrc::sys::load_average;

/// What to time.
#[derive(clap::ValueEnum, Debug, Clone, Copy, Default)]
pub enum BenchTarget {
    /// The full NARMA10 protocol with the configured device.
    #[default]
    Narma10,
    /// The paper's 200 x 200 x 1 film on 1 and 2 threads: one demag field evaluation vs
    /// the FFTs alone, one effective-field and torque evaluation, one RK4 step of the full
    /// device, simulated ns per wall second with RK4 and RK45.
    Llg,
    /// Source + readout + device over DDS on loopback (launch_configs/throughput.yaml):
    /// `--seconds` at each `--rate` (default: as fast as the graph goes, then paced at
    /// 100 Hz, 1 kHz and 10 kHz); steps/s, step latency p50 / p99 / p99.9 / max and its
    /// histogram (PNG in `--out`), lost and rejected steps, device_status and peak memory.
    Pipeline,
    /// The recorder: the throughput graph's steps/s with recording off vs on (alternated,
    /// `--pairs` of each, `--seconds` each; medians and their ratio), lost steps and the
    /// recording's counts against what the graph sent; the MCAP writer alone (zstd, lz4,
    /// none) in messages/s and MB/s; the recorder's peak RSS for `--memory-steps` vs 10x
    /// as many steps.
    Record,
}

/// Flags of `swrc bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// What to time.
    #[arg(value_enum, default_value_t = BenchTarget::Narma10)]
    pub target: BenchTarget,
    /// Repetitions; the median is reported.
    #[arg(long, default_value_t = 5, allow_hyphen_values = true)]
    pub runs: usize,
    #[command(flatten)]
    pub device: crate::cli::DeviceArgs,
    /// pipeline: wall time of each of its two runs, s (default 60). record: wall time of
    /// each throughput run without recording, s (default 10; sets the step count).
    #[arg(long, allow_hyphen_values = true)]
    pub seconds: Option<f64>,
    /// record: throughput steps per run (default: --seconds at the rate of a calibration).
    #[arg(long, allow_hyphen_values = true)]
    pub steps: Option<u64>,
    /// record: off / on pairs of throughput runs.
    #[arg(long, default_value_t = 3, allow_hyphen_values = true)]
    pub pairs: usize,
    /// record: steps per run of the writer alone (4 messages a step).
    #[arg(long, default_value_t = 100_000, allow_hyphen_values = true)]
    pub write_steps: u64,
    /// record: runs of the writer alone per compression.
    #[arg(long, default_value_t = 3, allow_hyphen_values = true)]
    pub write_runs: usize,
    /// record: steps of the short memory recording; the long one has 10x as many.
    #[arg(long, default_value_t = 200_000, allow_hyphen_values = true)]
    pub memory_steps: u64,
    /// record: the recorder's chunk compression in the graph runs (zstd, lz4, none).
    #[arg(long, default_value = "zstd", value_parser = ["zstd", "lz4", "none"])]
    pub compression: String,
    /// record: the recorder's uncompressed bytes per chunk in the graph runs.
    #[arg(long, default_value_t = 1 << 20, allow_hyphen_values = true)]
    pub chunk_size: u64,
    /// Print one JSON object on the last line.
    #[arg(long)]
    pub json: bool,
    // --- pipeline: rates, histogram folder, real-time scheduling ---
    /// pipeline: source rate in Hz (0: unpaced), repeatable or comma separated; default
    /// unpaced, 100, 1000 and 10000 in turn. With --json, one JSON line per run.
    #[arg(long = "rate", value_delimiter = ',', allow_hyphen_values = true)]
    pub pipeline_rates: Vec<f64>,
    /// pipeline: folder of the step-latency histogram PNG.
    #[arg(long = "out", default_value = "bench-pipeline")]
    pub pipeline_out: std::path::PathBuf,
    /// pipeline: SCHED_FIFO priority (1-99) of the source, the readout and the device in
    /// paced runs (0: the default scheduler).
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    pub realtime_priority: u64,
    // narma10: the ESN baseline timed in the same runs (benches/esn_narma10.py).
    /// narma10: the Python (with reservoirpy, numpy, scipy) that runs the 64-node ESN
    /// baseline once per run, interleaved with ours (default: $SWRC_ESN_PYTHON; neither:
    /// the baseline is skipped with a note).
    #[arg(long)]
    pub esn_python: Option<std::path::PathBuf>,
    /// narma10: the ESN baseline script (default: benches/esn_narma10.py of the source tree).
    #[arg(long)]
    pub esn_script: Option<std::path::PathBuf>,
}

/// Runs the benchmark and prints its table.
///
/// # Errors
/// Invalid config or run failure.
pub fn run_bench(args: &BenchArgs) -> Result<()> {
    check_counts(args)?;
    match args.target {
        BenchTarget::Narma10 => {}
        BenchTarget::Llg => return bench_llg(args),
        BenchTarget::Record => return record::run_record(args),
        BenchTarget::Pipeline => {
            let d = &args.device;
            let extra: Vec<_> = [("backend", &d.backend), ("kernels", &d.kernels)]
                .into_iter()
                .filter_map(|(k, v)| Some((k.to_string(), v.clone()?)))
                .collect();
            let o = pipeline::PipelineOptions {
                seconds: args.seconds.unwrap_or(60.0),
                rates: args.pipeline_rates.clone(),
                out: args.pipeline_out.clone(),
                realtime_priority: args.realtime_priority,
                json: args.json,
            };
            return pipeline::run(&o, &extra);
        }
    }
    narma10::run_narma10_bench(args)
}

/// Most repetitions of one benchmark.
pub const MAX_RUNS: usize = 1000;

/// `runs` (0 counts as 1), at most [`MAX_RUNS`].
///
/// # Errors
/// [`swrc::Error::InvalidParameter`] naming `--runs`.
pub fn checked_runs(runs: usize) -> Result<usize> {
    if runs > MAX_RUNS {
        return Err(swrc::Error::invalid(
            "--runs",
            runs,
            &format!("1 <= runs <= {MAX_RUNS}"),
        ));
    }
    Ok(runs.max(1))
}

/// Bounds every count and duration of `args` before anything is sized from them.
fn check_counts(args: &BenchArgs) -> Result<()> {
    checked_runs(args.runs)?;
    let too_many = |flag: &str, v: u64, max: u64| -> Result<()> {
        if v > max {
            return Err(swrc::Error::invalid(flag, v, &format!("at most {max}")));
        }
        Ok(())
    };
    too_many("--pairs", args.pairs as u64, 100)?;
    too_many("--write-runs", args.write_runs as u64, 100)?;
    too_many("--write-steps", args.write_steps, 100_000_000)?;
    too_many("--memory-steps", args.memory_steps, 100_000_000)?;
    too_many("--chunk-size", args.chunk_size, 1 << 30)?;
    if let Some(steps) = args.steps {
        too_many("--steps", steps, 1_000_000_000)?;
    }
    if let Some(s) = args.seconds
        && !(s.is_finite() && s > 0.0 && s <= 3600.0)
    {
        return Err(swrc::Error::invalid(
            "--seconds",
            s,
            "a number of seconds with 0 < seconds <= 3600",
        ));
    }
    Ok(())
}

/// Thread counts of `swrc bench llg`.
pub const LLG_THREADS: [usize; 2] = [1, 2];

/// `swrc bench llg`: every figure on each of [`LLG_THREADS`], one table row per thread
/// count. The JSON keeps the 1-thread figures under their plain keys, repeats the others
/// with a `_<n>t` suffix, and lists everything in `by_threads`.
fn bench_llg(args: &BenchArgs) -> Result<()> {
    let runs = checked_runs(args.runs)? * 4;
    let load_start = load_average();
    let demag = swrc::validation::demag_timing(200, runs, &LLG_THREADS)?;
    let steps = swrc::validation::step_timing(runs, 3, &LLG_THREADS)?;
    let mut rows = Vec::new();
    for (t, s) in demag.into_iter().zip(steps) {
        let mut v = serde_json::to_value(&t)?;
        let w = serde_json::to_value(&s)?;
        if let (Some(a), Some(b)) = (v.as_object_mut(), w.as_object()) {
            a.extend(b.iter().map(|(k, x)| (k.clone(), x.clone())));
        }
        rows.push((t, s, v));
    }
    let load_end = load_average();
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!(
        "paper's film, 200 x 200 x 1 cells of 5 nm (demag grid 400 x 400); full device: all terms, absorbing edges, STT at 8 contacts; {cpus} CPUs, 1-min load average {} at the start, {} at the end",
        load_start.map_or("n/a".into(), |l| format!("{l:.2}")),
        load_end.map_or("n/a".into(), |l| format!("{l:.2}"))
    );
    println!(
        "medians of {runs} runs (minimum in brackets), thread counts interleaved run by run (RK45: slot by slot) so that they share the machine's load"
    );
    println!(
        "| threads | demag field eval (ms) | FFTs alone (ms) | ratio | effective field eval (ms) | torque eval (ms) | RK4 step (ms) | RK4 dt = 0.5 ps (sim ns / wall s) | RK45 max_err 1e-5 (sim ns / wall s) | RK45 steps / ns (rejected, timed ns) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (t, s, _) in &rows {
        println!(
            "| {} | {:.3} ({:.3}) | {:.3} ({:.3}) | {:.2} | {:.3} | {:.3} | {:.3} ({:.3}) | {:.4} | {:.4} | {:.0} ({}, {:.1}) |",
            t.threads,
            t.field_eval_s * 1e3,
            t.field_eval_min_s * 1e3,
            t.fft_only_s * 1e3,
            t.fft_only_min_s * 1e3,
            t.ratio,
            t.effective_field_eval_s * 1e3,
            s.torque_eval_s * 1e3,
            s.rk4_step_s * 1e3,
            s.rk4_step_min_s * 1e3,
            s.sim_ns_per_wall_s_rk4,
            s.sim_ns_per_wall_s_rk45,
            s.rk45_steps_per_ns,
            s.rk45_rejected,
            s.rk45_timed_ns
        );
    }
    if let [(t1, s1, _), (tn, sn, _)] = &rows[..] {
        println!(
            "speed-up on {} threads: field eval {:.2}x, RK4 step {:.2}x, RK45 {:.2}x (target: field eval <= 1.5x the FFTs alone)",
            tn.threads,
            t1.field_eval_s / tn.field_eval_s,
            s1.rk4_step_s / sn.rk4_step_s,
            sn.sim_ns_per_wall_s_rk45 / s1.sim_ns_per_wall_s_rk45
        );
    }
    if args.json {
        let mut out = rows[0].2.clone();
        if let Some(o) = out.as_object_mut() {
            for (_, _, v) in &rows[1..] {
                let n = v["threads"].as_u64().unwrap_or(0);
                for (k, x) in v.as_object().into_iter().flatten() {
                    if k != "threads" && k != "cells" {
                        o.insert(format!("{k}_{n}t"), x.clone());
                    }
                }
            }
            o.insert(
                "by_threads".into(),
                serde_json::Value::Array(rows.iter().map(|r| r.2.clone()).collect()),
            );
            o.insert("cpus".into(), cpus.into());
            o.insert("load_avg_1min_start".into(), load_start.into());
            o.insert("load_avg_1min_end".into(), load_end.into());
        }
        println!("{out}");
    }
    Ok(())
}
