//! `swrc bench` (narma10): the full NARMA10 protocol, median of repeated runs, and peak
//! memory; with the kernel backend, the response backend timed in the same runs.

use super::{BenchArgs, checked_runs};
use swrc::Result;
use swrc::config::{Backend, RunConfig};
use swrc::sys::peak_rss_bytes;

/// Runs the NARMA10 protocol benchmark and prints its table.
///
/// # Errors
/// Invalid config or run failure.
pub fn run_narma10_bench(args: &BenchArgs) -> Result<()> {
    let narma10 = swrc::config::TaskKind::Narma10;
    let cfg = args.device.resolve_for(Some(narma10))?;
    let runs = checked_runs(args.runs)?;
    // The kernel backend is timed against the response backend in the same process, runs
    // interleaved, so that the ratio is not skewed by load that comes and goes.
    let mut configs = vec![cfg.clone()];
    if cfg.backend == Backend::Kernel {
        let response = RunConfig {
            backend: Backend::Response,
            ..(*cfg).clone()
        };
        configs.push(response.validated_for(narma10)?);
    }
    let mut times = vec![Vec::with_capacity(runs); configs.len()];
    let mut nrmse = vec![0.0; configs.len()];
    for _ in 0..runs {
        for (k, c) in configs.iter().enumerate() {
            let t0 = std::time::Instant::now();
            let r = swrc::tasks::experiment::run_narma10(c)?;
            times[k].push(t0.elapsed().as_secs_f64());
            nrmse[k] = r.nrmse;
        }
    }
    let stats = |t: &[f64]| {
        let mut sorted = t.to_vec();
        sorted.sort_by(f64::total_cmp);
        (sorted[runs / 2], sorted[0], sorted[runs - 1])
    };
    let peak_rss_mb = peak_rss_bytes().map(|b| b as f64 / 1e6);
    let steps = cfg.total_steps();
    println!("| benchmark | steps | median wall (s) | min (s) | max (s) | peak RSS (MB) | NRMSE |");
    println!("|---|---|---|---|---|---|---|");
    for (k, c) in configs.iter().enumerate() {
        let (median, min, max) = stats(&times[k]);
        let model = match c.backend {
            Backend::Response => format!("{} kernel", c.kernel),
            other => format!("{other} backend"),
        };
        println!(
            "| narma10 protocol, {model}, Np {} Nv {}, theta {:e} s | {steps} | {median:.4} | {min:.4} | {max:.4} | {} | {:.4} |",
            c.np,
            c.nv,
            c.theta,
            peak_rss_mb.map_or("n/a".into(), |m| format!("{m:.1}")),
            nrmse[k]
        );
    }
    let median = stats(&times[0]).0;
    let baseline = (configs.len() > 1).then(|| stats(&times[1]).0);
    if let Some(b) = baseline {
        println!("kernel / response median wall: {:.2}x", median / b);
    }
    let json = serde_json::json!({
        "bench": "narma10_protocol", "steps": steps, "runs": runs, "median_s": median,
        "times_s": times[0], "peak_rss_mb": peak_rss_mb, "nrmse": nrmse[0],
        "backend": cfg.backend, "kernel": cfg.kernel, "np": cfg.np, "nv": cfg.nv,
        "threads": 1,
        "response_median_s": baseline,
        "response_times_s": times.get(1),
        "ratio_to_response": baseline.map(|b| median / b),
    });
    crate::print_json(args.json, &json)
}
