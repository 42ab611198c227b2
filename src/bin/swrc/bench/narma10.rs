//! `swrc bench` (narma10): the full NARMA10 protocol, median of repeated runs, and peak
//! memory; with the kernel backend, the response backend timed in the same runs; the
//! protocol with a 1-thread kernel set-up and, given a Python with ReservoirPy, the
//! 64-node ESN baseline, both timed in the same runs, interleaved.

use super::{BenchArgs, checked_runs};
use std::path::{Path, PathBuf};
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
    let mut times_1t = Vec::with_capacity(runs);
    let esn = esn_command(args);
    let mut esn_times = Vec::with_capacity(runs);
    let mut esn_nrmse = f64::NAN;
    let setup_threads = swrc::response::kernels::setup_threads();
    for run in 0..runs {
        for (k, c) in configs.iter().enumerate() {
            let t0 = std::time::Instant::now();
            let r = swrc::tasks::experiment::run_narma10(c)?;
            times[k].push(t0.elapsed().as_secs_f64());
            nrmse[k] = r.nrmse;
        }
        // The same protocol with the kernel set-up on one thread (the rest is serial).
        swrc::response::kernels::set_setup_threads(1);
        let t0 = std::time::Instant::now();
        let r = swrc::tasks::experiment::run_narma10(&configs[0]);
        times_1t.push(t0.elapsed().as_secs_f64());
        swrc::response::kernels::set_setup_threads(0);
        r?;
        if let Some((python, script)) = &esn {
            let (wall, n) = run_esn(python, script, cfg.seed + run as u64)?;
            esn_times.push(wall);
            esn_nrmse = n;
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
    let median_1t = stats(&times_1t).0;
    println!(
        "same protocol, kernel set-up on 1 thread (default {setup_threads}; the rest runs on 1): median {median_1t:.4} s"
    );
    let baseline = (configs.len() > 1).then(|| stats(&times[1]).0);
    if let Some(b) = baseline {
        println!("kernel / response median wall: {:.2}x", median / b);
    }
    let esn_median = (!esn_times.is_empty()).then(|| stats(&esn_times).0);
    match esn_median {
        Some(e) => println!(
            "ReservoirPy 64-node ESN, same protocol (benches/esn_narma10.py, seeds {}..={}): median {e:.4} s, NRMSE {esn_nrmse:.4}; ours / ESN: {:.2}x ({:.2}x with a 1-thread set-up)",
            cfg.seed,
            cfg.seed + runs as u64 - 1,
            median / e,
            median_1t / e
        ),
        None => println!(
            "ESN baseline skipped: pass --esn-python PATH or set SWRC_ESN_PYTHON to a Python with reservoirpy, numpy and scipy"
        ),
    }
    let json = serde_json::json!({
        "bench": "narma10_protocol", "steps": steps, "runs": runs, "median_s": median,
        "times_s": times[0], "peak_rss_mb": peak_rss_mb, "nrmse": nrmse[0],
        "backend": cfg.backend, "kernel": cfg.kernel, "np": cfg.np, "nv": cfg.nv,
        "threads": setup_threads, "threads_note": "kernel set-up on `threads` threads, the rest on 1",
        "median_1t_s": median_1t, "times_1t_s": times_1t,
        "esn_median_s": esn_median, "esn_times_s": esn_times,
        "esn_nrmse": esn_median.map(|_| esn_nrmse),
        "ratio_to_esn": esn_median.map(|e| median / e),
        "ratio_to_esn_1t": esn_median.map(|e| median_1t / e),
        "response_median_s": baseline,
        "response_times_s": times.get(1),
        "ratio_to_response": baseline.map(|b| median / b),
    });
    crate::print_json(args.json, &json)
}

/// The Python and script of the ESN baseline: `--esn-python`, else `$SWRC_ESN_PYTHON`;
/// `None` when neither is set.
fn esn_command(args: &BenchArgs) -> Option<(PathBuf, PathBuf)> {
    let python = args
        .esn_python
        .clone()
        .or_else(|| std::env::var_os("SWRC_ESN_PYTHON").map(PathBuf::from))?;
    let script = args.esn_script.clone().unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/esn_narma10.py")
    });
    Some((python, script))
}

/// One protocol of the ESN baseline with `seed`: its wall time (timed inside the script,
/// imports excluded) and NRMSE.
///
/// # Errors
/// The script cannot be started, fails, or prints no JSON with `wall_s`.
fn run_esn(python: &Path, script: &Path, seed: u64) -> Result<(f64, f64)> {
    let out = std::process::Command::new(python)
        .arg(script)
        .args(["--once", "--json", "--seed", &seed.to_string()])
        .output()
        .map_err(|e| {
            swrc::Error::invalid(
                "--esn-python",
                python.display(),
                &format!("a Python that can run {} ({e})", script.display()),
            )
        })?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let parsed = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str::<serde_json::Value>(l).ok());
    let field = |v: &serde_json::Value, k: &str| v.get(k).and_then(serde_json::Value::as_f64);
    match parsed {
        Some(v) if out.status.success() && field(&v, "wall_s").is_some() => Ok((
            field(&v, "wall_s").unwrap_or(f64::NAN),
            field(&v, "nrmse").unwrap_or(f64::NAN),
        )),
        _ => Err(swrc::Error::invalid(
            "--esn-python",
            python.display(),
            &format!(
                "a Python with reservoirpy, numpy and scipy for {} (exit {}: {})",
                script.display(),
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        )),
    }
}
