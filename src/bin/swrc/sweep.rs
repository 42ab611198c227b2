//! `swrc sweep`: one- and two-parameter studies of MC, IPC and NARMA10 (Fig. 3(b), 5(c,d)).
//!
//! Grid points run on a small thread pool (one per core); results go to `sweep.csv`,
//! `sweep.json` and one PNG per task (a line plot for one parameter, a heat map for two).
//! For two parameters the ridge of each task's figure (the best first-parameter value for
//! every value of the second) is fitted in log-log and drawn on the heat map.

use clap::builder::PossibleValuesParser;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use swrc::config::{RunConfig, TaskKind, ValidConfig};
use swrc::error::Si;
use swrc::plot::{Series, heat_map, line_plot};
use swrc::tasks::experiment::{run_ipc, run_mc, run_narma10};
use swrc::{Error, Result};

/// Flags of `swrc sweep`.
#[derive(clap::Args, Debug, Clone)]
pub struct SweepArgs {
    /// Tasks, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        value_parser = PossibleValuesParser::new(SWEEP_TASKS)
    )]
    pub task: Vec<String>,
    /// First parameter: any numeric run-config key (theta, alpha, r0, np, nv, speed, width...).
    #[arg(long)]
    pub param: String,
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
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Fit and draw the ridge (best first-parameter value per second-parameter value) of
    /// each heat map in log-log, as for the r0 x speed study of Fig. 5.
    #[arg(long)]
    pub fit_ridge: bool,
    /// Worker threads (default: the number of cores).
    #[arg(long, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Print the summary (sweep.json's content) as one JSON object on the last line of
    /// stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: crate::cli::DeviceArgs,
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

/// Runs the sweep and writes its files.
///
/// # Errors
/// Invalid flags (named), run failures, I/O and plot errors.
pub fn run_sweep(args: &SweepArgs) -> Result<()> {
    let base = args.device.resolve()?.into_inner();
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
    if args.param2.as_deref() == Some(args.param.as_str()) {
        return Err(Error::invalid(
            "param2",
            &args.param,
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
    // Validate every grid point before spending time on any.
    let mut grid = Vec::with_capacity(points);
    for y in &ys {
        for &x in &args.values {
            let mut cfg = base.clone();
            cfg.set_number(&args.param, x)?;
            if let (Some(p2), Some(y)) = (&args.param2, y) {
                cfg.set_number(p2, *y)?;
            }
            let mut cfg = cfg.validated()?;
            for t in &args.task {
                cfg = cfg.for_task(TaskKind::parse(t)?)?;
            }
            grid.push((x, *y, cfg));
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|source| Error::Io {
        path: args.out.to_path_buf(),
        source,
    })?;
    let bar = ProgressBar::new(grid.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} points, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let next = AtomicUsize::new(0);
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, 64);
    let worker = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some((x, y, cfg)) = grid.get(i) else {
                return done;
            };
            let r = run_point(*x, *y, cfg, &args.task).unwrap_or_else(|e| {
                // A failed point is recorded with its reason; the sweep goes on.
                let at = match (&args.param2, y) {
                    (Some(p2), Some(y)) => format!(", {p2} = {}", Si(*y)),
                    _ => String::new(),
                };
                bar.println(format!("point {} = {}{at}: {e}", args.param, Si(*x)));
                SweepPoint {
                    x: *x,
                    y: *y,
                    error: Some(e.to_string()),
                    ..Default::default()
                }
            });
            done.push((i, r));
            bar.inc(1);
        }
    };
    let mut points: Vec<(usize, SweepPoint)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads).map(|_| s.spawn(worker)).collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    bar.finish_and_clear();
    // Workers finish points in any order; the files list them as the grid does.
    points.sort_by_key(|p| p.0);
    let points: Vec<SweepPoint> = points.into_iter().map(|p| p.1).collect();
    write_outputs(args, &base, &points)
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

fn opt(v: Option<impl std::fmt::Display>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

fn write_outputs(args: &SweepArgs, base: &RunConfig, points: &[SweepPoint]) -> Result<()> {
    let write = |path: &std::path::Path, text: String| {
        std::fs::write(path, text).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    let p2 = args.param2.as_deref().filter(|p| !p.is_empty());
    let mut csv = format!(
        "{},{},mc,mc_rank,ipc,ipc_rank,nrmse,nrmse_paper,narma10_rank,error\n",
        args.param,
        p2.unwrap_or("-")
    );
    for p in points {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            p.x,
            opt(p.y),
            opt(p.mc),
            opt(p.mc_rank),
            opt(p.ipc),
            opt(p.ipc_rank),
            opt(p.nrmse),
            opt(p.nrmse_paper),
            opt(p.narma10_rank),
            p.error
                .as_deref()
                .map_or(String::new(), |e| format!("\"{}\"", e.replace('"', "'")))
        ));
    }
    let csv_path = args.out.join("sweep.csv");
    write(&csv_path, csv)?;
    let mut summary = serde_json::json!({
        "param": args.param, "values": args.values, "param2": args.param2, "values2": args.values2,
        "tasks": args.task, "base": base, "points": points,
    });
    let figures: [(&str, &str, fn(&SweepPoint) -> Option<f64>, bool); 3] = [
        ("mc", "MC", |p| p.mc, true),
        ("ipc", "IPC2", |p| p.ipc, true),
        ("narma10", "NARMA10 NRMSE", |p| p.nrmse, false),
    ];
    let log_of = |name: &str, values: &[f64]| {
        ["theta", "alpha", "r0", "speed", "width"].contains(&name)
            && values.iter().all(|&v| v > 0.0)
    };
    let mut files = Vec::new();
    for (task, label, get, higher_is_better) in figures {
        if !args.task.iter().any(|t| t == task) {
            continue;
        }
        let png = args.out.join(format!("{task}.png"));
        match &args.param2 {
            None => {
                let ys: Vec<f64> = points.iter().map(|p| get(p).unwrap_or(f64::NAN)).collect();
                line_plot(
                    &png,
                    &format!("{label} vs {}", args.param),
                    &args.param,
                    label,
                    &[Series::new(label, args.values.clone(), ys)],
                    log_of(&args.param, &args.values),
                )?;
            }
            Some(p2) => {
                let nx = args.values.len();
                let z: Vec<Vec<f64>> = (0..args.values2.len())
                    .map(|iy| {
                        (0..nx)
                            .map(|ix| get(&points[iy * nx + ix]).unwrap_or(f64::NAN))
                            .collect()
                    })
                    .collect();
                let logx = log_of(&args.param, &args.values);
                let logy = log_of(p2, &args.values2);
                let ridge = if args.fit_ridge {
                    ridge_fit(&args.values, &args.values2, &z, higher_is_better)
                } else {
                    None
                };
                let overlay = ridge.as_ref().map(|r| r.line.clone());
                let title = match &ridge {
                    Some(r) => format!("{label}: ridge {} ~ {}^{:.2}", args.param, p2, r.slope),
                    None => format!("{label} over {} x {p2}", args.param),
                };
                heat_map(
                    &png,
                    &title,
                    &args.param,
                    p2,
                    &args.values,
                    &args.values2,
                    &z,
                    logx,
                    logy,
                    overlay.as_ref(),
                )?;
                if let Some(r) = ridge {
                    // The values are strictly increasing: the edges are the first and last.
                    let edges = [args.values[0], args.values[nx - 1]];
                    let at_edge = r.best_x.iter().filter(|x| edges.contains(x)).count();
                    println!(
                        "{label}: ridge slope d log({}) / d log({}) = {:.3} (best {} per {}: {:?}; {at_edge} of {} at the grid edge{})",
                        args.param,
                        p2,
                        r.slope,
                        args.param,
                        p2,
                        r.best_x,
                        r.best_x.len(),
                        if at_edge > 0 { ": widen the grid" } else { "" }
                    );
                    summary[format!("{task}_ridge_at_edge")] = serde_json::json!(at_edge);
                    summary[format!("{task}_ridge_slope")] = serde_json::json!(r.slope);
                    summary[format!("{task}_ridge_best_x")] = serde_json::json!(r.best_x);
                }
            }
        }
        files.push(png.display().to_string());
    }
    let json_path = args.out.join("sweep.json");
    write(&json_path, serde_json::to_string_pretty(&summary)?)?;
    print!("{}", summary_table(args, points));
    println!(
        "wrote {}, {} and {}",
        csv_path.display(),
        json_path.display(),
        files.join(", ")
    );
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    }
    Ok(())
}

/// The points as an aligned table: the swept values, then each task's figures in the
/// precision `swrc run` prints them (`-` where a point failed), then why a point failed.
fn summary_table(args: &SweepArgs, points: &[SweepPoint]) -> String {
    type Column = (
        &'static str,
        &'static str,
        fn(&SweepPoint) -> Option<String>,
    );
    fn fixed(v: Option<f64>, digits: usize) -> Option<String> {
        v.map(|v| format!("{v:.digits$}"))
    }
    fn count(v: Option<usize>) -> Option<String> {
        v.map(|v| v.to_string())
    }
    let figures: [Column; 7] = [
        ("mc", "MC", |p| fixed(p.mc, 3)),
        ("mc", "MC rank", |p| count(p.mc_rank)),
        ("ipc", "IPC2", |p| fixed(p.ipc, 3)),
        ("ipc", "IPC2 rank", |p| count(p.ipc_rank)),
        ("narma10", "NRMSE", |p| fixed(p.nrmse, 4)),
        ("narma10", "NRMSE paper", |p| fixed(p.nrmse_paper, 4)),
        ("narma10", "NARMA10 rank", |p| count(p.narma10_rank)),
    ];
    let mut header = vec![args.param.clone()];
    header.extend(args.param2.clone());
    let mut rows: Vec<Vec<String>> = points
        .iter()
        .map(|p| {
            let mut row = vec![Si(p.x).to_string()];
            row.extend(
                args.param2
                    .as_ref()
                    .map(|_| p.y.map_or("-".into(), |y| Si(y).to_string())),
            );
            row
        })
        .collect();
    for (task, label, get) in figures {
        if args.task.iter().any(|t| t == task) {
            header.push(label.to_string());
            for (row, p) in rows.iter_mut().zip(points) {
                row.push(get(p).unwrap_or_else(|| "-".into()));
            }
        }
    }
    let widths: Vec<usize> = (0..header.len())
        .map(|c| {
            rows.iter()
                .map(|r| r[c].len())
                .chain([header[c].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let failed = points.iter().any(|p| p.error.is_some());
    let line = |cells: &[String], last: Option<&str>| {
        let mut l = cells
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:>w$}"))
            .collect::<Vec<_>>()
            .join("  ");
        if let Some(last) = last.filter(|_| failed) {
            l.push_str("  ");
            l.push_str(last);
        }
        l.trim_end().to_string() + "\n"
    };
    let mut text = line(&header, Some("error"));
    for (row, p) in rows.iter().zip(points) {
        text.push_str(&line(row, Some(p.error.as_deref().unwrap_or(""))));
    }
    text
}

/// The ridge of a heat map: best x for every y, fitted as log x* = slope log y + c.
pub struct Ridge {
    pub slope: f64,
    pub best_x: Vec<f64>,
    pub line: Series,
}

/// Fits the ridge when all values are positive and there are at least 2 rows; `None` else.
pub fn ridge_fit(xs: &[f64], ys: &[f64], z: &[Vec<f64>], higher_is_better: bool) -> Option<Ridge> {
    if ys.len() < 2 || xs.len() < 2 || xs.iter().chain(ys).any(|&v| !(v > 0.0)) {
        return None;
    }
    let better = |v: f64, b: f64| {
        v.is_finite() && (!b.is_finite() || if higher_is_better { v > b } else { v < b })
    };
    let best_x: Vec<f64> = z
        .iter()
        .map(|row| {
            let best = (0..row.len()).fold(0, |b, i| if better(row[i], row[b]) { i } else { b });
            xs[best]
        })
        .collect();
    let lx: Vec<f64> = ys.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = best_x.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxx: f64 = lx.iter().map(|a| (a - mx).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let slope = sxy / sxx;
    let c = my - slope * mx;
    let line_x: Vec<f64> = lx.iter().map(|a| (slope * a + c).exp()).collect();
    Some(Ridge {
        slope,
        best_x,
        line: Series::new(format!("ridge fit, slope {slope:.2}"), line_x, ys.to_vec()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ridge_of_a_diagonal_has_slope_one() {
        let xs = [1.0, 2.0, 4.0, 8.0];
        let ys = [1.0, 2.0, 4.0, 8.0];
        let z: Vec<Vec<f64>> = ys
            .iter()
            .map(|y| xs.iter().map(|x| -((x / y) as f64).ln().abs()).collect())
            .collect();
        let r = ridge_fit(&xs, &ys, &z, true).unwrap();
        assert!((r.slope - 1.0).abs() < 1e-12);
        assert_eq!(r.best_x, vec![1.0, 2.0, 4.0, 8.0]);
    }

    #[test]
    fn unknown_parameters_are_named() {
        let mut c = swrc::config::RunConfig::default();
        let e = |r: Result<()>| r.unwrap_err().to_string();
        assert!(e(c.set_key("beta", &1.0.to_string())).contains("beta"));
        assert!(e(c.set_key("np", &2.5.to_string())).contains("np = 2.5"));
        c.set_key("speed", &300.0.to_string()).unwrap();
        assert_eq!(c.speed, Some(300.0));
    }
}
