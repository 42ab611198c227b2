//! `swrc bench`: wall time of the full NARMA10 protocol (kernel set-up, 11,000 input steps
//! through the device, training and scoring), median of repeated runs, and peak memory.

use crate::Result;
use crate::config::RunConfig;

/// What to time.
#[derive(clap::ValueEnum, Debug, Clone, Copy, Default)]
pub enum BenchTarget {
    /// The full NARMA10 protocol with the configured device.
    #[default]
    Narma10,
    /// One demag field evaluation of the paper's 200 x 200 x 1 film vs the FFTs alone.
    Llg,
}

/// Flags of `swrc bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// What to time.
    #[arg(value_enum, default_value_t = BenchTarget::Narma10)]
    pub target: BenchTarget,
    /// Repetitions; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    #[command(flatten)]
    pub device: crate::cli::DeviceArgs,
    /// Print one JSON object on the last line.
    #[arg(long)]
    pub json: bool,
}

/// Runs the benchmark and prints its table.
///
/// # Errors
/// Invalid config or run failure.
pub fn run_bench(args: &BenchArgs) -> Result<()> {
    if let BenchTarget::Llg = args.target {
        let t = crate::validation::demag_timing(200, args.runs.max(1) * 4)?;
        println!(
            "| benchmark | cells | median field eval (ms) | median FFTs alone (ms) | ratio | threads |"
        );
        println!("|---|---|---|---|---|---|");
        println!(
            "| demag field, 200 x 200 x 1 film | {} | {:.3} | {:.3} | {:.2} | {} |",
            t.cells,
            t.field_eval_s * 1e3,
            t.fft_only_s * 1e3,
            t.ratio,
            t.threads
        );
        if args.json {
            println!(
                "{}",
                serde_json::to_string(&t).map_err(|e| crate::Error::numerical("json", e))?
            );
        }
        return Ok(());
    }
    let cfg: RunConfig = args.device.resolve()?;
    let runs = args.runs.max(1);
    let mut times = Vec::with_capacity(runs);
    let mut nrmse = 0.0;
    for _ in 0..runs {
        let t0 = std::time::Instant::now();
        let r = crate::tasks::experiment::run_narma10(&cfg)?;
        times.push(t0.elapsed().as_secs_f64());
        nrmse = r.nrmse;
    }
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[runs / 2];
    let peak_rss_mb = peak_rss_bytes().map(|b| b as f64 / 1e6);
    let steps = cfg.burn_in + cfg.train + cfg.test;
    println!("| benchmark | steps | median wall (s) | min (s) | max (s) | peak RSS (MB) | NRMSE |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| narma10 protocol, {} kernel, Np {} Nv {} | {steps} | {median:.4} | {:.4} | {:.4} | {} | {nrmse:.4} |",
        cfg.kernel,
        cfg.np,
        cfg.nv,
        sorted[0],
        sorted[runs - 1],
        peak_rss_mb.map_or("n/a".into(), |m| format!("{m:.1}"))
    );
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "bench": "narma10_protocol", "steps": steps, "runs": runs, "median_s": median,
                "times_s": times, "peak_rss_mb": peak_rss_mb, "nrmse": nrmse,
                "kernel": cfg.kernel, "np": cfg.np, "nv": cfg.nv, "threads": 1
            })
        );
    }
    Ok(())
}

/// Peak resident set size of this process (Linux `VmHWM`), if available.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
