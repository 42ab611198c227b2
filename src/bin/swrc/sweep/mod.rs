//! `swrc sweep`: one- and two-parameter studies of MC, IPC and NARMA10 (Fig. 3(b), 5(c,d)).
//!
//! Grid points run on a small thread pool (one per core). Each finished point is written
//! at once to `--out/points/` ([`store`]), so that a killed run resumes where it stopped;
//! then `sweep.csv`, `sweep.json` and the PNGs are written from those files ([`outputs`]).
//! On a cluster, `--shard K/N` (or a scheduler's array index) runs one of N slices
//! balanced by cost ([`shard`]) and writes only the point files; `swrc sweep merge`
//! checks that the slices cover the grid once and writes the same files ([`merge`]).

mod merge;
mod outputs;
mod shard;
mod store;

use clap::builder::PossibleValuesParser;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use swrc::config::{TaskKind, ValidConfig};
use swrc::error::Si;
use swrc::tasks::experiment::{run_ipc, run_mc, run_narma10};
use swrc::{Error, Result};

use store::{Manifest, PointFile, Settings};

const CLUSTER_HELP: &str = "\
Clusters: `--shard K/N` runs the K-th (0-based) of N disjoint slices of the grid, balanced by
each point's expected cost, and writes only --out/points/ and --out/shards/K-of-N.json;
`swrc sweep merge DIR...` then writes sweep.csv, sweep.json and the PNGs. Without --shard
the index comes from SLURM_ARRAY_TASK_ID (count SLURM_ARRAY_TASK_COUNT; submit with
--array=0-(N-1)) or JOB_COMPLETION_INDEX (Kubernetes Indexed Jobs; count from --shard-count
or SWRC_SHARD_COUNT). A rerun, sharded or not, computes only the points not yet on disk.";

/// Flags of `swrc sweep` (or, with `merge`, of `swrc sweep merge`).
#[derive(clap::Args, Debug, Clone)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = CLUSTER_HELP
)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Tasks, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        value_parser = PossibleValuesParser::new(SWEEP_TASKS)
    )]
    pub task: Vec<String>,
    /// First parameter: any numeric run-config key (theta, alpha, r0, np, nv, speed, width...).
    #[arg(long, required = true)]
    pub param: Option<String>,
    /// Values of the first parameter, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_hyphen_values = true
    )]
    pub values: Vec<f64>,
    /// Optional second parameter.
    #[arg(long)]
    pub param2: Option<String>,
    /// Values of the second parameter.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub values2: Vec<f64>,
    /// Output folder (also holds the finished points, points/, that a rerun keeps).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Fit and draw the ridge (best first-parameter value per second-parameter value) of
    /// each heat map in log-log, as for the r0 x speed study of Fig. 5.
    #[arg(long)]
    pub fit_ridge: bool,
    /// Worker threads (default: the number of cores).
    #[arg(long, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Run only slice K (0-based) of N of the grid, and write only its point files;
    /// `swrc sweep merge` writes the results. Wins over the scheduler's variables.
    #[arg(long, value_name = "K/N", allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Number of shards N when the index comes from JOB_COMPLETION_INDEX (default:
    /// SWRC_SHARD_COUNT).
    #[arg(
        long,
        value_name = "N",
        conflicts_with = "shard",
        allow_hyphen_values = true
    )]
    pub shard_count: Option<String>,
    /// Print the summary (sweep.json's content) as one JSON object on the last line of
    /// stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: crate::cli::DeviceArgs,
}

/// Subcommands of `swrc sweep`.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum SweepCommand {
    /// Check that shard folders cover the grid exactly once with the same settings, and
    /// write sweep.csv, sweep.json and the PNGs as an unsharded run does.
    Merge(merge::MergeArgs),
}

/// Most grid points of one sweep.
pub const MAX_POINTS: usize = 10_000;

/// The tasks a sweep runs.
const SWEEP_TASKS: [&str; 3] = ["mc", "ipc", "narma10"];

const TASKS: &str = "a comma-separated list of mc, ipc, narma10";

/// One grid point's figures (`None` where the task was not run or the point failed).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SweepPoint {
    pub x: f64,
    pub y: Option<f64>,
    pub mc: Option<f64>,
    pub mc_rank: Option<usize>,
    pub ipc: Option<f64>,
    pub ipc_rank: Option<usize>,
    pub nrmse: Option<f64>,
    pub nrmse_paper: Option<f64>,
    pub narma10_rank: Option<usize>,
    /// Why the point failed, if it did.
    pub error: Option<String>,
}

/// Runs `swrc sweep`: the sweep (or a shard of it), or a merge.
///
/// # Errors
/// Invalid flags or shard variables (named), run failures, I/O and plot errors.
pub fn run_sweep(args: &SweepArgs) -> Result<()> {
    if let Some(SweepCommand::Merge(m)) = &args.command {
        return merge::run(m);
    }
    let (settings, grid) = build_grid(args)?;
    let shard = shard::resolve(args.shard.as_deref(), args.shard_count.as_deref(), |v| {
        std::env::var(v).ok()
    })?;
    let out = required(&args.out, "out")?;
    let (index, count) = shard.map_or((0, 1), |s| (s.index, s.count));
    let mine: Vec<usize> = shard_owners(&settings, &grid, count)
        .into_iter()
        .enumerate()
        .filter_map(|(i, s)| (s == index).then_some(i))
        .collect();
    let sha = settings.sha256();
    check_other_shards(out, &settings, &sha)?;
    store::create_dir(&out.join(store::POINTS_DIR))?;
    store::create_dir(&out.join(store::SHARDS_DIR))?;
    let mut todo = Vec::new();
    let mut kept = Vec::new();
    for &i in &mine {
        let path = PointFile::path(out, i);
        if path.exists() {
            PointFile::read_checked(&path, i, &settings, &sha)?;
            kept.push(i);
        } else {
            todo.push(i);
        }
    }
    // Written before any point: a shard killed early still names what it owed.
    store::write_atomic(
        &Manifest::path(out, index, count),
        &Manifest {
            shard: index,
            shards: count,
            points: mine.clone(),
            fit_ridge: args.fit_ridge,
            settings_sha256: sha.clone(),
            settings: settings.clone(),
        },
    )?;
    compute(args, out, &settings, &sha, &grid, &todo)?;
    // ` (#0 #3 ...)`: which points, so that a resumed run shows what it redid.
    let list = |v: &[usize]| {
        let mut s: Vec<String> = v.iter().take(12).map(|i| format!("#{i}")).collect();
        if v.len() > 12 {
            s.push(format!("and {} more", v.len() - 12));
        }
        if s.is_empty() {
            String::new()
        } else {
            format!(" ({})", s.join(" "))
        }
    };
    println!(
        "{}{} of {} grid points: {} computed{}, {} already in {}{}",
        shard.map_or(String::new(), |s| format!(
            "shard {}/{}: ",
            s.index, s.count
        )),
        mine.len(),
        settings.len(),
        todo.len(),
        list(&todo),
        kept.len(),
        out.join(store::POINTS_DIR).display(),
        list(&kept)
    );
    match shard {
        // The whole grid is on disk: the files come from it exactly as a merge's do.
        None => merge::merge_dirs(&[out.to_path_buf()], out, args.fit_ridge, args.json),
        Some(s) => {
            println!(
                "when all {} shards are done: swrc sweep merge {} (and the other shards' --out \
                 folders, if they differ)",
                s.count,
                out.display()
            );
            Ok(())
        }
    }
}

fn required<'a, T>(v: &'a Option<T>, field: &str) -> Result<&'a T> {
    v.as_ref()
        .ok_or_else(|| Error::invalid(field, "(none)", "a value"))
}

/// Checks the flags and every grid point's config before any time is spent; returns the
/// settings fingerprint and the grid's configs (first parameter fastest).
fn build_grid(args: &SweepArgs) -> Result<(Settings, Vec<ValidConfig>)> {
    let base = args.device.resolve()?.into_inner();
    let param = required(&args.param, "param")?;
    for t in &args.task {
        if !SWEEP_TASKS.contains(&t.as_str()) {
            return Err(Error::invalid("task", t, TASKS));
        }
    }
    if args.param2.is_none() && !args.values2.is_empty() {
        return Err(Error::invalid(
            "values2",
            format!("{:?}", args.values2),
            "values only together with --param2",
        ));
    }
    if args.param2.as_deref() == Some(param.as_str()) {
        return Err(Error::invalid(
            "param2",
            param,
            "a parameter other than --param",
        ));
    }
    if args.values.is_empty() {
        return Err(Error::invalid("values", "(none)", "at least one value"));
    }
    for (name, v) in [("values", &args.values), ("values2", &args.values2)] {
        if v.windows(2).any(|w| !(w[0] < w[1])) {
            return Err(Error::invalid(
                name,
                format!("{v:?}"),
                "strictly increasing values",
            ));
        }
    }
    let ys: Vec<Option<f64>> = match &args.param2 {
        Some(_) if args.values2.is_empty() => {
            return Err(Error::invalid(
                "values2",
                "(none)",
                "at least one value for --param2",
            ));
        }
        Some(_) => args.values2.iter().map(|&v| Some(v)).collect(),
        None => vec![None],
    };
    // Bounded before the grid is built: every point is a full run.
    let points = args
        .values
        .len()
        .checked_mul(ys.len())
        .filter(|&n| n <= MAX_POINTS)
        .ok_or_else(|| {
            Error::invalid(
                "values x values2",
                format!("{} x {}", args.values.len(), ys.len()),
                &format!("at most {MAX_POINTS} grid points"),
            )
        })?;
    let settings = Settings::new(
        &args.task,
        param,
        &args.values,
        args.param2.as_deref(),
        &args.values2,
        &base,
    )?;
    debug_assert_eq!(settings.len(), points);
    let grid = grid_configs(&settings)?;
    Ok((settings, grid))
}

/// The validated config of every grid point of `settings`, in grid order.
///
/// # Errors
/// The first point whose config is invalid, naming the key.
fn grid_configs(settings: &Settings) -> Result<Vec<ValidConfig>> {
    let base = settings.base()?;
    (0..settings.len())
        .map(|i| {
            let (x, y) = settings.at(i);
            let mut cfg = base.clone();
            cfg.set_number(&settings.param, x)?;
            if let (Some(p2), Some(y)) = (&settings.param2, y) {
                cfg.set_number(p2, y)?;
            }
            let mut cfg = cfg.validated()?;
            for t in &settings.tasks {
                cfg = cfg.for_task(TaskKind::parse(t)?)?;
            }
            Ok(cfg)
        })
        .collect()
}

/// The shard of each point of `grid` (the configs of `settings`' grid) when the sweep
/// runs in `count` shards.
fn shard_owners(settings: &Settings, grid: &[ValidConfig], count: usize) -> Vec<usize> {
    let costs: Vec<u128> = grid
        .iter()
        .map(|cfg| shard::point_cost(cfg, &settings.tasks))
        .collect();
    shard::assign(&costs, count)
}

/// Refuses an `--out` that holds shards of another sweep, before any time is spent.
///
/// # Errors
/// A manifest of other settings, naming it and what differs.
fn check_other_shards(out: &Path, settings: &Settings, sha: &str) -> Result<()> {
    let dir = out.join(store::SHARDS_DIR);
    for (_, path) in store::list(&dir, |n| n.ends_with(".json").then_some(()))? {
        let m = Manifest::read(&path)?;
        if m.settings_sha256 != sha {
            return Err(Error::Format {
                what: path.display().to_string(),
                detail: format!(
                    "a shard of another sweep in this --out ({}); use another --out, or remove \
                     {} and {} to start over",
                    m.settings.differences(settings).join("; "),
                    dir.display(),
                    out.join(store::POINTS_DIR).display()
                ),
            });
        }
    }
    Ok(())
}

/// Runs the points `todo` of `grid` on the thread pool, each written to its file as soon
/// as it is done.
fn compute(
    args: &SweepArgs,
    out: &Path,
    settings: &Settings,
    sha: &str,
    grid: &[ValidConfig],
    todo: &[usize],
) -> Result<()> {
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} points, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let next = AtomicUsize::new(0);
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, 64);
    let worker = || -> Result<()> {
        loop {
            let Some(&i) = todo.get(next.fetch_add(1, Ordering::Relaxed)) else {
                return Ok(());
            };
            let (x, y) = settings.at(i);
            let r = run_point(x, y, &grid[i], &settings.tasks).unwrap_or_else(|e| {
                // A failed point is recorded with its reason; the sweep goes on.
                let at = match (&settings.param2, y) {
                    (Some(p2), Some(y)) => format!(", {p2} = {}", Si(y)),
                    _ => String::new(),
                };
                bar.println(format!("point {} = {}{at}: {e}", settings.param, Si(x)));
                SweepPoint {
                    x,
                    y,
                    error: Some(e.to_string()),
                    ..Default::default()
                }
            });
            if let Err(e) =
                store::write_atomic(&PointFile::path(out, i), &PointFile::new(sha, i, &r))
            {
                // Stop the other workers too: nothing more could be kept.
                next.store(todo.len(), Ordering::Relaxed);
                return Err(e);
            }
            bar.inc(1);
        }
    };
    let results: Vec<Result<()>> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads).map(|_| s.spawn(worker)).collect();
        workers
            .into_iter()
            .map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    bar.finish_and_clear();
    results.into_iter().collect()
}

fn run_point(x: f64, y: Option<f64>, cfg: &ValidConfig, tasks: &[String]) -> Result<SweepPoint> {
    let mut p = SweepPoint {
        x,
        y,
        ..Default::default()
    };
    for t in tasks {
        match t.as_str() {
            "mc" => {
                let r = run_mc(cfg)?;
                p.mc = Some(r.mc);
                p.mc_rank = Some(r.rank);
            }
            "ipc" => {
                let r = run_ipc(cfg)?;
                p.ipc = Some(r.ipc);
                p.ipc_rank = Some(r.rank);
            }
            "narma10" => {
                let r = run_narma10(cfg)?;
                p.nrmse = Some(r.nrmse);
                p.nrmse_paper = Some(r.nrmse_paper);
                p.narma10_rank = Some(r.rank);
            }
            other => return Err(Error::invalid("task", other, TASKS)),
        }
    }
    Ok(p)
}
