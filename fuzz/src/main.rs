//! Seeded mutation fuzzing of swrc's input parsers (the harness is this crate's library).
//!
//! ```sh
//! cargo run --release -p swrc-fuzz -- --execs 1000000 --jobs 2 --json
//! ```
//! Exits 0 when no execution panicked, 1 when one did (the input is saved under
//! `--work-dir`), 2 on bad arguments; a hang aborts the process after saving its input.

use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;
use swrc_fuzz::{FuzzOptions, Target};

#[derive(Parser)]
#[command(about = "Seeded mutation fuzzing of swrc's parsers")]
struct Args {
    /// Comma-separated targets: all, cdr, config, launch, ros-args, mcap.
    #[arg(long, default_value = "all")]
    target: String,
    /// Executions per target.
    #[arg(long, default_value_t = 100_000)]
    execs: u64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Targets run side by side on this many threads.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Scratch files and saved failing inputs (default: under /dev/shm, else the temp dir).
    #[arg(long)]
    work_dir: Option<PathBuf>,
    /// One execution longer than this (s) counts as a hang.
    #[arg(long, default_value_t = 10.0)]
    hang_limit: f64,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn main() {
    let args = Args::parse();
    let targets = if args.target == "all" {
        Ok(Target::ALL.to_vec())
    } else {
        args.target.split(',').map(Target::parse).collect()
    };
    let targets = match targets {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    if !(args.hang_limit.is_finite() && args.hang_limit > 0.0 && args.hang_limit <= 3600.0) {
        eprintln!(
            "error: invalid --hang-limit = {}: expected 0 < s <= 3600",
            args.hang_limit
        );
        std::process::exit(2);
    }
    let opts = FuzzOptions {
        targets,
        execs: args.execs,
        seed: args.seed,
        work_dir: args.work_dir.unwrap_or_else(swrc_fuzz::default_work_dir),
        hang_limit: Duration::from_secs_f64(args.hang_limit),
        jobs: args.jobs,
    };
    let every = (args.execs / 10).max(10_000);
    let progress = |t: Target, n: u64| {
        if n % every == 0 {
            eprintln!("fuzz {}: {n} / {}", t.name(), args.execs);
        }
    };
    let reports = match swrc_fuzz::run(&opts, &progress) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let peak_rss_mb = swrc::sys::peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / 1048576.0);
    println!(
        "{:<9} {:>11} {:>11} {:>11} {:>7} {:>8} {:>12} {:>10}",
        "target", "execs", "accepted", "refused", "panics", "corpus", "slowest (s)", "execs/s"
    );
    for r in &reports {
        println!(
            "{:<9} {:>11} {:>11} {:>11} {:>7} {:>8} {:>12.4} {:>10.0}",
            r.target.name(),
            r.execs,
            r.accepted,
            r.refused,
            r.panics,
            r.corpus,
            r.slowest_exec_s,
            r.execs_per_s
        );
        if let Some((path, msg)) = &r.first_panic {
            println!("  first panic ({path}): {msg}");
        }
    }
    println!("peak RSS {peak_rss_mb:.1} MB");
    if args.json {
        let v = serde_json::json!({
            "seed": args.seed,
            "targets": reports,
            "peak_rss_mb": peak_rss_mb,
        });
        println!("{v}");
    }
    if reports.iter().any(|r| r.panics > 0) {
        std::process::exit(1);
    }
}
