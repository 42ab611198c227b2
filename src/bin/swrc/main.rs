//! The `swrc` command line: run the paper's tasks, sweep parameters, benchmark.

mod bench;
mod cli;
mod eval;
mod outputs;
mod progress_bar;
mod record;
mod sweep;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;
use swrc::config::TaskKind;
use swrc::launch::ros_args::ParamValue;
use swrc::plot::{Series, line_plot};
use swrc::validation::kernel_check::{CheckOptions, CheckSetup, kernel_check};
use swrc::{Error, Result};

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
    Sweep(sweep::SweepArgs),
    /// Time the full NARMA10 protocol (median of repeated runs); `bench llg` times the
    /// micromagnetic field evaluation, `bench pipeline` the ROS 2 graph, `bench record`
    /// the graph with and without the recorder.
    Bench(bench::BenchArgs),
    /// Validation cases of the micromagnetic solver.
    Physics(PhysicsArgs),
    /// Measure the llg film's step responses, one source contact at a time, into a kernel
    /// file for `--backend kernel` (restartable: finished sources are kept in FILE.parts/).
    Calibrate(CalibrateArgs),
    /// Run one ROS 2 node: device, readout, source or recorder. Takes the standard `--ros-args`
    /// (`-r __node:=`, `-r __ns:=`, `-r from:=to`, `-p name:=value`, `--params-file`).
    Node(NodeArgs),
    /// Run a ROS 2 YAML launch file (`name:=value` sets its args).
    Launch(LaunchArgs),
    /// Record topics of a running graph to MCAP (ROS 2 profile) until SIGINT / SIGTERM.
    Record(record::RecordArgs),
    /// Topics, types, message counts, time range and compression of a recording.
    Info(InfoArgs),
    /// Republish a recording on its topics, at its pace, scaled, or as fast as the graph
    /// takes it.
    Replay(record::ReplayArgs),
    /// Retrain and score from a recording's readout, signal and target streams (no device).
    Eval(eval::EvalArgs),
    /// Copy every message of the complete chunks of a damaged recording into a new file,
    /// reading on after each damaged stretch. Exit status 0: nothing lost; 3: a complete
    /// file was written, but damaged parts of the input were lost (listed); 1: error or
    /// nothing recoverable.
    Recover(RecoverArgs),
}

#[derive(Args)]
struct CalibrateArgs {
    /// The film: run flags as for `swrc run --backend llg` (--mesh, --cell, --alpha, --r0,
    /// --np, --config ...).
    #[command(flatten)]
    device: cli::DeviceArgs,
    /// The kernel file to write (.npz).
    #[arg(short, long)]
    output: PathBuf,
    /// RK45 tolerance of the calibration (its floor must sit far below the response).
    #[arg(long, default_value = "1e-8", allow_hyphen_values = true)]
    max_err: f64,
    /// Sampling interval of the step responses, s (kernels exist for every multiple).
    #[arg(long, default_value = "2.5e-11", allow_hyphen_values = true)]
    sample_dt: f64,
    /// Step current in units of jc.
    #[arg(long, default_value_t = 0.25, allow_hyphen_values = true)]
    amplitude: f64,
    /// Operating point: settle the film under this constant current at every contact
    /// (units of jc) and linearise about that state. The NARMA10 / MC / IPC protocol's mean
    /// current is 0.25 jc. A bias breaks the C2 symmetry: all Np sources are driven.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    bias: f64,
    /// A source stops when its kernel's L1 mass in the last window falls below this share
    /// of its largest window.
    #[arg(long, default_value_t = 1e-3, allow_hyphen_values = true)]
    settle: f64,
    /// Settling window, s.
    #[arg(long, default_value = "2.5e-9", allow_hyphen_values = true)]
    window: f64,
    /// Longest response measured, s.
    #[arg(long, default_value = "6e-8", allow_hyphen_values = true)]
    max_duration: f64,
    /// Window of the symmetry and linearity checks, s (0: none).
    #[arg(long, default_value = "2.5e-9", allow_hyphen_values = true)]
    check_window: f64,
    /// Step amplitudes of the linearity check, in jc.
    #[arg(long, value_delimiter = ',', default_values_t = [0.125, 0.5, 1.0], allow_hyphen_values = true)]
    linearity: Vec<f64>,
    /// Worker threads, one source each (default: up to 2).
    #[arg(long, allow_hyphen_values = true)]
    threads: Option<usize>,
    /// Replace the output file if it exists.
    #[arg(long)]
    overwrite: bool,
    /// Print the calibration record as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct InfoArgs {
    /// The MCAP recording.
    file: PathBuf,
    /// Print the figures as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct RecoverArgs {
    /// The damaged recording.
    input: PathBuf,
    /// The complete file to write (never the input; an existing file only with --overwrite).
    output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    overwrite: bool,
    /// Print the figures as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum NodeKind {
    /// spinwave_device: `current` in, `readout` and `device_status` out.
    Device,
    /// reservoir_readout: `signal`, `target`, `readout` in; `current`, `prediction`,
    /// `readout_status` out.
    Readout,
    /// signal_source: `signal` and `target` of narma10, lorenz or uniform.
    Source,
    /// recorder: every topic of the graph to MCAP (`-p output:=FILE`).
    Recorder,
}

#[derive(Args)]
struct NodeArgs {
    #[arg(value_enum)]
    kind: NodeKind,
    /// `--ros-args ...` (every run-config key is a parameter, e.g. `-p theta:=1e-10`).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    ros_args: Vec<String>,
}

#[derive(Args)]
struct LaunchArgs {
    /// The launch file (ROS 2 YAML schema), e.g. launch_configs/narma10.yaml.
    file: PathBuf,
    /// Launch arguments, `name:=value`.
    overrides: Vec<String>,
}

#[derive(Clone, Copy, ValueEnum)]
enum PhysicsCase {
    /// Demag tensor of a cube, thin-film limit, FFT against brute force.
    Demag,
    /// muMAG standard problem 4, field 1, 5 nm cells, against the OOMMF trace.
    Sp4,
    /// Propagation: one contact driven by a narrow-band pulse of peak jc, the packet's
    /// arrival delays at two detector contacts against the group velocity.
    Contacts,
    /// Forward-volume dispersion f(k) from a line excitation and a space-time transform.
    Dispersion,
    /// The kernel backend against direct LLG on a reduced film (calibrated first): m_x
    /// traces of the masked NARMA10 input at 1x, 0.5x and 2x current, MC and NARMA10
    /// NRMSE from a reduced schedule. Tens of minutes; --quick: the small CI version.
    KernelCheck,
}

#[derive(Args)]
struct PhysicsArgs {
    #[arg(value_enum)]
    case: PhysicsCase,
    /// kernel-check: the small version (16 x 16 film, alpha 5e-2, short series).
    #[arg(long)]
    quick: bool,
    /// kernel-check: reuse this calibration of the check's film instead of measuring one.
    #[arg(long)]
    kernels: Option<PathBuf>,
    /// kernel-check: keep the calibration it measures in this file.
    #[arg(long)]
    write_kernels: Option<PathBuf>,
    /// kernel-check: calibrate about this operating point (units of jc; see `swrc
    /// calibrate --bias`).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    bias: f64,
    /// kernel-check: keep the direct LLG results in this .npz file and reuse them when
    /// every setting they depend on matches (another calibration of the same film is then
    /// checked in seconds).
    #[arg(long)]
    llg_cache: Option<PathBuf>,
    /// Print the figures as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct RunArgs {
    /// Task to run.
    #[arg(value_parser = PossibleValuesParser::new(TaskKind::NAMES).try_map(|s| TaskKind::parse(&s)))]
    task: TaskKind,
    #[command(flatten)]
    device: cli::DeviceArgs,
    /// Print the figures as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
    /// Write a PNG: NARMA10 prediction vs target, the MC_k curve, IPC by delay, or the
    /// Lorenz A1-A3 attractor of truth and free run.
    #[arg(long)]
    plot: Option<PathBuf>,
    #[command(flatten)]
    outputs: outputs::OutputArgs,
}

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`swrc info f.mcap | head`), as command-line tools do.
    // SAFETY: setting a signal's disposition to the default before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    progress_bar::install();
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
        Command::Sweep(args) => sweep::run_sweep(&args),
        Command::Bench(args) => bench::run_bench(&args),
        Command::Physics(args) => physics(args),
        Command::Calibrate(args) => calibrate(args),
        Command::Node(args) => node(args),
        Command::Record(args) => record::run_cli(&args),
        Command::Info(args) => info(&args),
        Command::Replay(args) => record::replay(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Recover(args) => {
            use swrc::recording::reader::{RECOVER_LOSSY, recover};
            let overwrite = if args.overwrite {
                swrc::recording::writer::Overwrite::Yes
            } else {
                swrc::recording::writer::Overwrite::No
            };
            let r = recover(&args.input, &args.output, overwrite)?;
            println!("{}", r.summary(&args.output));
            print_json(args.json, &r)?;
            if !r.lossless {
                std::process::exit(RECOVER_LOSSY);
            }
            Ok(())
        }
        Command::Launch(args) => {
            let code = swrc::launch::run::launch(&args.file, &args.overrides)?.code;
            if code != 0 {
                std::process::exit(code);
            }
            Ok(())
        }
    }
}

fn node(args: NodeArgs) -> Result<()> {
    let (rest, mut ros) = swrc::launch::ros_args::split_ros_args(&args.ros_args)?;
    // `--rate HZ` (source) is shorthand for `-p rate:=HZ`, given before --ros-args.
    let mut rest = rest.into_iter();
    while let Some(a) = rest.next() {
        let rate = match (a.as_str(), args.kind) {
            ("--rate", NodeKind::Source) => rest.next(),
            (s, NodeKind::Source) if s.starts_with("--rate=") => {
                Some(s["--rate=".len()..].to_string())
            }
            _ => {
                return Err(Error::invalid(
                    "node argument",
                    a,
                    "--ros-args ... (parameters are set with -p name:=value); the source also takes --rate HZ",
                ));
            }
        };
        let text = rate.ok_or_else(|| Error::invalid("--rate", "(missing)", "a rate in Hz"))?;
        let hz: f64 = text.parse().map_err(|_| {
            Error::invalid(
                "--rate",
                &text,
                "a rate in Hz (0: as fast as the graph takes it)",
            )
        })?;
        ros.params
            .insert(0, ("rate".into(), ParamValue::Double(hz)));
    }
    match args.kind {
        NodeKind::Device => swrc::ros::device_node::run(ros),
        NodeKind::Readout => swrc::ros::readout_node::run(ros),
        NodeKind::Source => swrc::ros::source_node::run(ros),
        NodeKind::Recorder => swrc::ros::recorder_node::run(ros),
    }
}

fn info(args: &InfoArgs) -> Result<()> {
    let rec = swrc::recording::Recording::open_lenient(&args.file)?;
    let info = rec.info();
    print!("{info}");
    print_json(args.json, &info)?;
    rec.check()
}

fn calibrate(args: CalibrateArgs) -> Result<()> {
    if args.output.exists() && !args.overwrite {
        return Err(Error::invalid(
            "output",
            args.output.display(),
            "a path that does not exist (or pass --overwrite)",
        ));
    }
    let mut device = args.device.clone();
    if device.backend.as_deref().is_some_and(|b| b != "llg") {
        return Err(Error::invalid(
            "backend",
            device.backend.as_deref().unwrap_or(""),
            "llg (a calibration measures the llg film)",
        ));
    }
    device.backend = Some("llg".into());
    let mut cfg = device.resolve()?.into_inner();
    cfg.llg_max_err = args.max_err;
    let mut opts = swrc::kernel::calibrate::CalibrateOptions::new(cfg.llg_spec()?);
    opts.sample_dt = args.sample_dt;
    opts.amplitude_jc = args.amplitude;
    opts.bias_jc = args.bias;
    opts.settle = args.settle;
    opts.window = args.window;
    opts.max_duration = args.max_duration;
    opts.check_window = args.check_window;
    opts.linearity_amplitudes = args.linearity.clone();
    if let Some(t) = args.threads {
        opts.threads = t;
    }
    let mut parts = args.output.clone().into_os_string();
    parts.push(".parts");
    let parts = PathBuf::from(parts);
    opts.parts_dir = Some(parts.clone());
    let f = swrc::kernel::calibrate::calibrate(&opts)?;
    f.save(&args.output)?;
    let _ = std::fs::remove_dir_all(&parts);
    let c = &f.calibration;
    println!(
        "calibrated {} x {} film of {:e} m cells, alpha {:e}, Np {}, operating point {} jc: sources {:?} measured ({} symmetry), {} samples of {:e} s, durations {:?} ns, tail estimate {:.2e}; {:.0} s with {} threads; wrote {} ({})",
        f.film.mesh,
        f.film.mesh,
        f.film.cell,
        f.film.alpha,
        f.film.np,
        c.bias_jc,
        c.sources_measured,
        c.symmetry,
        c.n_samples,
        c.sample_dt,
        c.duration_s
            .iter()
            .map(|d| (d * 1e10).round() / 10.0)
            .collect::<Vec<_>>(),
        c.tail_rel_l1,
        c.wall_s,
        c.threads,
        args.output.display(),
        f.content_hash
    );
    if let Some(s) = &c.symmetry_check {
        println!(
            "symmetry check: source {} measured vs mapped from source {} over {:.1} ns: relative RMS {:.2e}",
            s.source,
            s.mapped_from,
            s.window_s * 1e9,
            s.rel_rms
        );
    }
    for l in &c.linearity {
        println!(
            "linearity: step of {} jc vs {} jc at source 0 over {:.1} ns, per unit jc: relative RMS {:.2e}",
            l.amplitude_jc,
            c.amplitude_jc,
            l.window_s * 1e9,
            l.rel_rms
        );
    }
    print_json(args.json, c)
}

fn print_json<T: serde::Serialize>(json: bool, v: &T) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(v)?);
    }
    Ok(())
}

fn physics(args: PhysicsArgs) -> Result<()> {
    match args.case {
        PhysicsCase::KernelCheck => {
            let setup = if args.quick {
                CheckSetup::quick()
            } else {
                CheckSetup::full()
            };
            let c = kernel_check(
                &setup,
                &CheckOptions {
                    kernels: args.kernels.clone(),
                    bias_jc: args.bias,
                    write_kernels: args.write_kernels.clone(),
                    llg_cache: args.llg_cache.clone(),
                    progress: true,
                },
            )?;
            println!(
                "kernel-check: {} x {} film of {:e} m cells (r0 {:.0} nm), alpha {:e}, RK45 max_err {:e}; kernels {} ({}), operating point {} jc; direct LLG {}",
                setup.mesh,
                setup.mesh,
                setup.cell,
                c.r0 * 1e9,
                setup.alpha,
                setup.max_err,
                c.kernels,
                c.kernels_hash,
                c.bias_jc,
                if c.llg_cached {
                    "read from the cache"
                } else {
                    "run now"
                }
            );
            println!(
                "m_x trace, masked NARMA10 input, {} steps (first {} not scored), relative RMS kernel vs llg: {:.4} at 1x current (bar 0.05: {}), {:.4} at 0.5x, {:.4} at 2x",
                setup.trace_steps,
                setup.skip,
                c.trace_rel_rms,
                if c.trace_pass { "pass" } else { "FAIL" },
                c.trace_rel_rms_half,
                c.trace_rel_rms_double
            );
            println!(
                "schedule {} / {} / {}: MC llg {:.3} kernel {:.3} ({:.1}% apart); NARMA10 NRMSE llg {:.4} kernel {:.4} ({:.1}% apart); bar 10%: {}; llg {:.0} s, kernel {:.1} s, calibration {:.0} s",
                setup.burn_in,
                setup.train,
                setup.test,
                c.mc_llg,
                c.mc_kernel,
                100.0 * c.mc_rel_diff,
                c.nrmse_llg,
                c.nrmse_kernel,
                100.0 * c.nrmse_rel_diff,
                if c.scores_pass { "pass" } else { "FAIL" },
                c.llg_wall_s,
                c.kernel_wall_s,
                c.calibration_wall_s
            );
            print_json(args.json, &c)?;
        }
        PhysicsCase::Sp4 => {
            let c = swrc::validation::sp4_check(100)?;
            println!(
                "sp4 field 1 ({:.1} nm cells, RK45): s-state <m> = ({:.5}, {:.5}, {:.5}); RMS difference to OOMMF (mx, my, mz) = ({:.4}, {:.4}, {:.4}) (pass < 0.01), max |diff| = ({:.4}, {:.4}, {:.4}); first <mx> zero crossing {:.4} ns vs reference {:.4} ns (pass within 0.005 ns); <m>(1 ns) = ({:.5}, {:.5}, {:.5}); {} steps, {} rejected; {:.1} s",
                c.cell_m * 1e9,
                c.s_state[0],
                c.s_state[1],
                c.s_state[2],
                c.rms_mx,
                c.rms_my,
                c.rms_mz,
                c.max_diff[0],
                c.max_diff[1],
                c.max_diff[2],
                c.crossing_ns,
                c.ref_crossing_ns,
                c.m_final[0],
                c.m_final[1],
                c.m_final[2],
                c.steps,
                c.rejected,
                c.wall_s
            );
            print_json(args.json, &c)?;
        }
        PhysicsCase::Contacts => {
            let setup = swrc::validation::ContactsSetup::default();
            let c = swrc::validation::contacts_check(&setup)?;
            println!("{c}");
            if let Ok(path) = std::env::var("SWRC_CONTACTS_TRACE") {
                let text: String = c
                    .trace
                    .iter()
                    .map(|r| format!("{:e} {:e} {:e}\n", r[0], r[1], r[2]))
                    .collect();
                std::fs::write(&path, text).map_err(|source| Error::Io {
                    path: path.clone().into(),
                    source,
                })?;
            }
            print_json(args.json, &c)?;
        }
        PhysicsCase::Dispersion => {
            let setup = swrc::validation::DispersionSetup::default();
            let c = swrc::validation::dispersion_check(&setup)?;
            println!(
                "dispersion: {} x {} x 1 strip of {:.0} nm cells ({:.2} x {:.2} um), absorbing edges {:.0} nm; sinc line excitation (k < {:.3} nm^-1) at t = 0, RK4 dt = {} ps, {} ns, m_x sampled every {} ps",
                setup.nx,
                setup.ny,
                setup.cell * 1e9,
                setup.nx as f64 * setup.cell * 1e6,
                setup.ny as f64 * setup.cell * 1e6,
                setup.absorbing * 1e9,
                setup.k_cut * 1e-9,
                setup.dt * 1e12,
                setup.duration * 1e9,
                setup.sample * 1e12
            );
            println!(
                "| k (nm^-1) | f simulated (GHz) | f analytic, FD exchange (GHz) | rel. error |"
            );
            println!("|---|---|---|---|");
            for p in &c.points {
                println!(
                    "| {:.3} | {:.4} | {:.4} | {:+.2}% |",
                    p.k_per_nm,
                    p.f_ghz,
                    p.f_theory_ghz,
                    100.0 * p.rel_err
                );
            }
            println!(
                "max relative error over k <= 0.05 nm^-1: {:.2}% (target 3%); v_g from a quadratic fit over k in [{}, {}] nm^-1: {:.0} m/s (the same fit to the analytic curve: {:.0} m/s; v_g(0) = {:.0} m/s, target within 10%); fitted f(0) = {:.3} GHz; wall {:.1} s",
                100.0 * c.max_rel_err,
                c.k_fit_per_nm[0],
                c.k_fit_per_nm[1],
                c.vg_m_per_s,
                c.vg_fit_of_theory_m_per_s,
                c.vg_theory_m_per_s,
                c.f0_fit_ghz,
                c.wall_s
            );
            print_json(args.json, &c)?;
        }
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
            print_json(args.json, &c)?;
        }
    }
    Ok(())
}

fn run(args: RunArgs) -> Result<()> {
    let cfg = args.device.resolve_for(Some(args.task))?;
    let (opts, outputs) = args.outputs.prepare(&cfg, args.task)?;
    let (json, features) = match args.task {
        TaskKind::Narma10 => {
            let (r, features) = swrc::tasks::experiment::run_narma10_with_options(&cfg, &opts)?;
            println!(
                "narma10: NRMSE {:.4} (std-normalised), {:.4} (paper's printed form, sqrt(sum err^2 / sum y^2)); rank {} of {} features (cut-off {:e}); {:.3} s",
                r.nrmse, r.nrmse_paper, r.rank, r.n_features, r.rcond, r.wall_s
            );
            if let Some(p) = &args.plot {
                let n = r.test_target.len().min(300);
                let steps: Vec<f64> = (0..n).map(|k| k as f64).collect();
                line_plot(
                    p,
                    &format!("NARMA10, first {n} test steps: NRMSE {:.3}", r.nrmse),
                    "test step",
                    "Y",
                    &[
                        Series::new("target", steps.clone(), r.test_target[..n].to_vec()),
                        Series::new("reservoir", steps, r.test_prediction[..n].to_vec()),
                    ],
                    false,
                )?;
            }
            (serde_json::to_value(&r), features)
        }
        TaskKind::Mc => {
            let (r, features) = swrc::tasks::experiment::run_mc_with_options(&cfg, &opts)?;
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
                line_plot(
                    p,
                    &format!("Memory curve, MC = {:.2}", r.mc),
                    "delay k",
                    "MC_k",
                    &[Series::new("MC_k", k, r.mc_curve[1..].to_vec())],
                    false,
                )?;
            }
            (serde_json::to_value(&r), features)
        }
        TaskKind::Ipc => {
            let (r, features) = swrc::tasks::experiment::run_ipc_with_options(&cfg, &opts)?;
            println!(
                "ipc: IPC2 {:.3} (delays < {}, capacities < {:.4} set to 0, p = {:e}), raw {:.3}, delays < 20: {:.3}; IPC1 {:.3}; rank {} of {} features (cut-off {:e}); {:.3} s",
                r.ipc,
                r.ipc_delays,
                r.ipc_threshold,
                r.ipc_p,
                r.ipc_raw,
                r.ipc_delays_lt20,
                r.ipc1,
                r.rank,
                r.n_features,
                r.rcond,
                r.wall_s
            );
            if let Some(p) = &args.plot {
                let k2: Vec<f64> = (0..r.ipc2_by_delay.len()).map(|k| k as f64).collect();
                let k1: Vec<f64> = (0..r.ipc1_curve.len().min(r.ipc2_by_delay.len()))
                    .map(|k| k as f64)
                    .collect();
                line_plot(
                    p,
                    &format!("Capacities by delay: IPC1 {:.1}, IPC2 {:.1}", r.ipc1, r.ipc),
                    "delay (degree 2: larger delay k2)",
                    "capacity",
                    &[
                        Series::new("degree 1", k1.clone(), r.ipc1_curve[..k1.len()].to_vec()),
                        Series::new(
                            "degree 2, summed over k1 <= k2",
                            k2,
                            r.ipc2_by_delay.clone(),
                        ),
                    ],
                    false,
                )?;
            }
            (serde_json::to_value(&r), features)
        }
        TaskKind::Lorenz => {
            let (r, features) = swrc::tasks::lorenz::run_lorenz_with_options(&cfg, &opts)?;
            println!(
                "lorenz: median VPT {:.3} Lyapunov times over {} trajectories ({}), threshold {}; rank {} of {} features; {:.3} s",
                r.vpt_lyapunov,
                r.vpt_each.len(),
                r.vpt_each
                    .iter()
                    .map(|v| format!("{v:.2}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                r.threshold,
                r.rank,
                r.n_features,
                r.wall_s
            );
            if let Some(p) = &args.plot {
                swrc::plot::lorenz_attractor(&r.trajectories, p)?;
            }
            (serde_json::to_value(&r), features)
        }
    };
    let json = json?;
    if let Some(p) = &args.plot {
        println!("wrote {}", p.display());
    }
    outputs.finish(features.as_ref())?;
    if args.json {
        println!("{json}");
    }
    Ok(())
}
