//! The `swrc` command line: run the paper's tasks, sweep parameters, benchmark.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;
use swrc::Result;
use swrc::config::RunConfig;

#[derive(Parser)]
#[command(
    name = "swrc",
    version,
    about = "Spin-wave reservoir computer emulator"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one benchmark task with the paper's protocol.
    Run(RunArgs),
    /// Sweep one or two parameters over tasks; writes CSV, JSON and PNG.
    Sweep(swrc::sweep::SweepArgs),
    /// Time the full NARMA10 protocol (median of repeated runs); `bench llg` times the
    /// micromagnetic field evaluation.
    Bench(swrc::bench::BenchArgs),
    /// Validation cases of the micromagnetic solver.
    Physics(PhysicsArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum PhysicsCase {
    /// Demag tensor of a cube, thin-film limit, FFT against brute force.
    Demag,
}

#[derive(Args)]
struct PhysicsArgs {
    #[arg(value_enum)]
    case: PhysicsCase,
    /// Print the figures as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum Task {
    Narma10,
    Mc,
    Ipc,
    Lorenz,
}

#[derive(Args)]
struct RunArgs {
    /// Task to run.
    #[arg(value_enum)]
    task: Task,
    #[command(flatten)]
    device: swrc::cli::DeviceArgs,
    /// Print the figures as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
    /// Write a PNG: NARMA10 prediction vs target, the MC_k curve, IPC by delay, or the
    /// Lorenz A1-A3 attractor of truth and free run.
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(args) => run(args),
        Command::Sweep(args) => swrc::sweep::run_sweep(&args),
        Command::Bench(args) => swrc::bench::run_bench(&args),
        Command::Physics(args) => physics(args),
    }
}

fn physics(args: PhysicsArgs) -> Result<()> {
    match args.case {
        PhysicsCase::Demag => {
            let c = swrc::validation::demag_check(200)?;
            println!(
                "demag: cube Nxx {:.9} Nyy {:.9} Nzz {:.9}; {n} x {n} x 1 film (5 nm cells, 4 nm thick) along +z: Hz/Ms at the centre {:.6}; FFT vs brute force on 16 x 16 x 1: {:.2e} relative",
                c.cube_nxx,
                c.cube_nyy,
                c.cube_nzz,
                c.film_center_hz_over_ms,
                c.fft_vs_brute_rel,
                n = c.film_cells
            );
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string(&c).map_err(|e| swrc::Error::numerical("json", e))?
                );
            }
        }
    }
    Ok(())
}

fn run(args: RunArgs) -> Result<()> {
    let cfg: RunConfig = args.device.resolve()?;
    let json = match args.task {
        Task::Narma10 => {
            let r = swrc::tasks::experiment::run_narma10(&cfg)?;
            println!(
                "narma10: NRMSE {:.4} (std-normalised), {:.4} (paper's printed form, sqrt(sum err^2 / sum y^2)); rank {} of {} features (cut-off {:e}); {:.3} s",
                r.nrmse, r.nrmse_paper, r.rank, r.n_features, r.rcond, r.wall_s
            );
            if let Some(p) = &args.plot {
                let n = r.test_target.len().min(300);
                let steps: Vec<f64> = (0..n).map(|k| k as f64).collect();
                swrc::plot::line_plot(
                    p,
                    &format!("NARMA10, first {n} test steps: NRMSE {:.3}", r.nrmse),
                    "test step",
                    "Y",
                    &[
                        swrc::plot::Series::new("target", steps.clone(), r.test_target[..n].to_vec()),
                        swrc::plot::Series::new("reservoir", steps, r.test_prediction[..n].to_vec()),
                    ],
                    false,
                )?;
                println!("wrote {}", p.display());
            }
            serde_json::to_value(&r)
        }
        Task::Mc => {
            let r = swrc::tasks::experiment::run_mc(&cfg)?;
            println!(
                "mc: MC {:.3} (k = 1..{}), MC_0 {:.3}; rank {} of {} features (cut-off {:e}); {:.3} s",
                r.mc,
                r.mc_curve.len() - 1,
                r.mc_0,
                r.rank,
                r.n_features,
                r.rcond,
                r.wall_s
            );
            if let Some(p) = &args.plot {
                let k: Vec<f64> = (1..r.mc_curve.len()).map(|k| k as f64).collect();
                swrc::plot::line_plot(
                    p,
                    &format!("Memory curve, MC = {:.2}", r.mc),
                    "delay k",
                    "MC_k",
                    &[swrc::plot::Series::new("MC_k", k, r.mc_curve[1..].to_vec())],
                    false,
                )?;
                println!("wrote {}", p.display());
            }
            serde_json::to_value(&r)
        }
        Task::Ipc => {
            let r = swrc::tasks::experiment::run_ipc(&cfg)?;
            println!(
                "ipc: IPC2 {:.3} (delays < {}, capacities < {:.4} set to 0, p = {:e}), raw {:.3}, delays < 20: {:.3}; IPC1 {:.3}; rank {} of {} features (cut-off {:e}); {:.3} s",
                r.ipc, r.ipc_delays, r.ipc_threshold, r.ipc_p, r.ipc_raw, r.ipc_delays_lt20, r.ipc1, r.rank, r.n_features, r.rcond, r.wall_s
            );
            if let Some(p) = &args.plot {
                let k2: Vec<f64> = (0..r.ipc2_by_delay.len()).map(|k| k as f64).collect();
                let k1: Vec<f64> = (0..r.ipc1_curve.len().min(r.ipc2_by_delay.len())).map(|k| k as f64).collect();
                swrc::plot::line_plot(
                    p,
                    &format!("Capacities by delay: IPC1 {:.1}, IPC2 {:.1}", r.ipc1, r.ipc),
                    "delay (degree 2: larger delay k2)",
                    "capacity",
                    &[
                        swrc::plot::Series::new("degree 1", k1.clone(), r.ipc1_curve[..k1.len()].to_vec()),
                        swrc::plot::Series::new("degree 2, summed over k1 <= k2", k2, r.ipc2_by_delay.clone()),
                    ],
                    false,
                )?;
                println!("wrote {}", p.display());
            }
            serde_json::to_value(&r)
        }
        Task::Lorenz => {
            let r = swrc::tasks::lorenz::run_lorenz(&cfg)?;
            println!(
                "lorenz: median VPT {:.3} Lyapunov times over {} trajectories ({}), threshold {}; rank {} of {} features; {:.3} s",
                r.vpt_lyapunov,
                r.vpt_each.len(),
                r.vpt_each.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>().join(", "),
                r.threshold,
                r.rank,
                r.n_features,
                r.wall_s
            );
            if let Some(p) = &args.plot {
                swrc::tasks::lorenz::plot_attractor(&r, p)?;
                println!("wrote {}", p.display());
            }
            serde_json::to_value(&r)
        }
    }
    .map_err(|e| swrc::Error::numerical("json", e))?;
    if args.json {
        println!("{json}");
    }
    Ok(())
}
