//! The files of a finished sweep: `sweep.csv`, `sweep.json` and one PNG per task (a line
//! plot for one parameter, a heat map for two), and the summary table on stdout. For two
//! parameters the ridge of each task's figure (the best first-parameter value for every
//! value of the second) can be fitted in log-log and drawn on the heat map.

use std::path::Path;
use swrc::config::RunConfig;
use swrc::error::Si;
use swrc::plot::{Series, heat_map, line_plot};
use swrc::{Error, Result};

use super::SweepPoint;

/// What the files show and where they go. Built from the flags of a run or from the shard
/// manifests of a merge, so that both write the same bytes.
pub struct Report<'a> {
    pub tasks: &'a [String],
    pub param: &'a str,
    pub values: &'a [f64],
    pub param2: Option<&'a str>,
    pub values2: &'a [f64],
    pub out: &'a Path,
    pub fit_ridge: bool,
    /// Print the summary as one JSON object on the last line of stdout.
    pub json: bool,
}

fn opt(v: Option<impl std::fmt::Display>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

pub fn write_outputs(r: &Report, base: &RunConfig, points: &[SweepPoint]) -> Result<()> {
    let write = |path: &std::path::Path, text: String| {
        std::fs::write(path, text).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    let p2 = r.param2.filter(|p| !p.is_empty());
    let mut csv = format!(
        "{},{},mc,mc_rank,ipc,ipc_rank,nrmse,nrmse_paper,narma10_rank,error\n",
        r.param,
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
    let csv_path = r.out.join("sweep.csv");
    write(&csv_path, csv)?;
    let mut summary = serde_json::json!({
        "param": r.param, "values": r.values, "param2": r.param2, "values2": r.values2,
        "tasks": r.tasks, "base": base, "points": points,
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
        if !r.tasks.iter().any(|t| t == task) {
            continue;
        }
        let png = r.out.join(format!("{task}.png"));
        match r.param2 {
            None => {
                let ys: Vec<f64> = points.iter().map(|p| get(p).unwrap_or(f64::NAN)).collect();
                line_plot(
                    &png,
                    &format!("{label} vs {}", r.param),
                    r.param,
                    label,
                    &[Series::new(label, r.values.to_vec(), ys)],
                    log_of(r.param, r.values),
                )?;
            }
            Some(p2) => {
                let nx = r.values.len();
                let z: Vec<Vec<f64>> = (0..r.values2.len())
                    .map(|iy| {
                        (0..nx)
                            .map(|ix| get(&points[iy * nx + ix]).unwrap_or(f64::NAN))
                            .collect()
                    })
                    .collect();
                let logx = log_of(r.param, r.values);
                let logy = log_of(p2, r.values2);
                let ridge = if r.fit_ridge {
                    ridge_fit(r.values, r.values2, &z, higher_is_better)
                } else {
                    None
                };
                let overlay = ridge.as_ref().map(|rg| rg.line.clone());
                let title = match &ridge {
                    Some(rg) => format!("{label}: ridge {} ~ {}^{:.2}", r.param, p2, rg.slope),
                    None => format!("{label} over {} x {p2}", r.param),
                };
                heat_map(
                    &png,
                    &title,
                    r.param,
                    p2,
                    r.values,
                    r.values2,
                    &z,
                    logx,
                    logy,
                    overlay.as_ref(),
                )?;
                if let Some(rg) = ridge {
                    // The values are strictly increasing: the edges are the first and last.
                    let edges = [r.values[0], r.values[nx - 1]];
                    let at_edge = rg.best_x.iter().filter(|x| edges.contains(x)).count();
                    println!(
                        "{label}: ridge slope d log({}) / d log({}) = {:.3} (best {} per {}: {:?}; {at_edge} of {} at the grid edge{})",
                        r.param,
                        p2,
                        rg.slope,
                        r.param,
                        p2,
                        rg.best_x,
                        rg.best_x.len(),
                        if at_edge > 0 { ": widen the grid" } else { "" }
                    );
                    summary[format!("{task}_ridge_at_edge")] = serde_json::json!(at_edge);
                    summary[format!("{task}_ridge_slope")] = serde_json::json!(rg.slope);
                    summary[format!("{task}_ridge_best_x")] = serde_json::json!(rg.best_x);
                }
            }
        }
        files.push(png.display().to_string());
    }
    let json_path = r.out.join("sweep.json");
    write(&json_path, serde_json::to_string_pretty(&summary)?)?;
    print!("{}", summary_table(r, points));
    println!(
        "wrote {}, {} and {}",
        csv_path.display(),
        json_path.display(),
        files.join(", ")
    );
    if r.json {
        println!("{}", serde_json::to_string(&summary)?);
    }
    Ok(())
}

/// The points as an aligned table: the swept values, then each task's figures in the
/// precision `swrc run` prints them (`-` where a point failed), then why a point failed.
fn summary_table(r: &Report, points: &[SweepPoint]) -> String {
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
    let mut header = vec![r.param.to_string()];
    header.extend(r.param2.map(str::to_string));
    let mut rows: Vec<Vec<String>> = points
        .iter()
        .map(|p| {
            let mut row = vec![Si(p.x).to_string()];
            row.extend(
                r.param2
                    .map(|_| p.y.map_or("-".into(), |y| Si(y).to_string())),
            );
            row
        })
        .collect();
    for (task, label, get) in figures {
        if r.tasks.iter().any(|t| t == task) {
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
