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
    /// The paper's 200 x 200 x 1 film: one demag field evaluation vs the FFTs alone, one
    /// RK4 step of the full device, simulated ns per wall second with RK4 and RK45.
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
        let s = crate::validation::step_timing(args.runs.max(1) * 4, 3)?;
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
        println!();
        println!("| full device, 200 x 200 x 1, all terms, STT at 8 contacts | value | threads |");
        println!("|---|---|---|");
        println!(
            "| RK4 step (4 field evaluations), median | {:.3} ms | {} |",
            s.rk4_step_s * 1e3,
            s.threads
        );
        println!(
            "| RK4, dt = 0.5 ps | {:.4} simulated ns / wall s | {} |",
            s.sim_ns_per_wall_s_rk4, s.threads
        );
        println!(
            "| RK45, max_err 1e-5, random currents, theta = 0.2 ns | {:.4} simulated ns / wall s ({:.0} steps/ns, {} rejected over {:.1} ns) | {} |",
            s.sim_ns_per_wall_s_rk45,
            s.rk45_steps_per_ns,
            s.rk45_rejected,
            s.rk45_timed_ns,
            s.threads
        );
        if args.json {
            let mut v = serde_json::to_value(&t).map_err(|e| crate::Error::numerical("json", e))?;
            let w = serde_json::to_value(&s).map_err(|e| crate::Error::numerical("json", e))?;
            if let (Some(a), Some(b)) = (v.as_object_mut(), w.as_object()) {
                for (k, x) in b {
                    a.insert(k.clone(), x.clone());
                }
            }
            println!("{v}");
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
