//! `swrc sweep merge DIR...`: combines the point files of shard folders into the files of
//! the whole sweep, refusing folders of other settings, missing points and points present
//! twice (each named by its grid index and parameter values).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use swrc::{Error, Result};

use super::outputs::{Report, write_outputs};
use super::store::{self, Manifest, PointFile, Settings};

/// Flags of `swrc sweep merge`.
#[derive(clap::Args, Debug, Clone)]
pub struct MergeArgs {
    /// The shards' --out folders (one folder when the shards shared it).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where to write sweep.csv, sweep.json and the PNGs (default: the first DIR).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Fit and draw the ridge of each heat map (also on when the shards were run with it).
    #[arg(long)]
    pub fit_ridge: bool,
    /// Print the summary (sweep.json's content) as one JSON object on the last line of
    /// stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `swrc sweep merge`.
///
/// # Errors
/// As [`merge_dirs`].
pub fn run(args: &MergeArgs) -> Result<()> {
    let out = args.out.as_ref().unwrap_or(&args.dirs[0]);
    merge_dirs(&args.dirs, out, args.fit_ridge, args.json)
}

fn refuse(detail: String) -> Error {
    Error::Format {
        what: "sweep merge".into(),
        detail,
    }
}

/// At most this many points are listed in a message; the rest are counted.
const LISTED: usize = 20;

fn listed(items: Vec<String>) -> String {
    let more = items.len().saturating_sub(LISTED);
    let mut text = items
        .into_iter()
        .take(LISTED)
        .collect::<Vec<_>>()
        .join("; ");
    if more > 0 {
        text.push_str(&format!("; and {more} more"));
    }
    text
}

/// Checks that the folders `dirs` hold every grid point of one sweep exactly once, with
/// the same settings, and writes the sweep's files into `out`.
///
/// # Errors
/// A folder without a shard manifest, manifests of different settings (what differs,
/// with the files), a point file of other settings, missing points or points present
/// in two folders (named), I/O and plot errors.
pub fn merge_dirs(dirs: &[PathBuf], out: &Path, fit_ridge: bool, json: bool) -> Result<()> {
    let mut first: Option<(PathBuf, Manifest)> = None;
    let mut counts = BTreeSet::new();
    let mut ridge = fit_ridge;
    for dir in dirs {
        let manifests = store::list(&dir.join(store::SHARDS_DIR), |n| {
            n.ends_with(".json").then(|| n.to_string())
        })?;
        if manifests.is_empty() {
            return Err(refuse(format!(
                "{} holds no shard manifest ({}/*.json): not the --out of a sweep",
                dir.display(),
                dir.join(store::SHARDS_DIR).display()
            )));
        }
        for (_, path) in manifests {
            let m = Manifest::read(&path)?;
            counts.insert(m.shards);
            ridge |= m.fit_ridge;
            match &first {
                None => first = Some((path, m)),
                Some((p0, m0)) if m0.settings_sha256 != m.settings_sha256 => {
                    return Err(refuse(format!(
                        "{} and {} are shards of different sweeps: {}",
                        p0.display(),
                        path.display(),
                        m0.settings.differences(&m.settings).join("; ")
                    )));
                }
                Some(_) => {}
            }
        }
    }
    let Some((_, manifest)) = first else {
        return Err(refuse("no shard folders given".into()));
    };
    let settings = &manifest.settings;
    let sha = &manifest.settings_sha256;
    // Where each grid point was found.
    let mut found: Vec<Vec<&Path>> = vec![Vec::new(); settings.len()];
    let mut points = vec![None; settings.len()];
    for dir in dirs {
        let files = store::list(&dir.join(store::POINTS_DIR), PointFile::index_of)?;
        for (i, path) in files {
            if i >= settings.len() {
                return Err(refuse(format!(
                    "{}: point #{i} is outside the grid of {} points",
                    path.display(),
                    settings.len()
                )));
            }
            points[i] = Some(PointFile::read_checked(&path, i, settings, sha)?.point());
            found[i].push(dir);
        }
    }
    let describe = |i: usize| settings.describe(i);
    let twice: Vec<String> = (0..settings.len())
        .filter(|&i| found[i].len() > 1)
        .map(|i| {
            let dirs: Vec<String> = found[i].iter().map(|d| d.display().to_string()).collect();
            format!("{} in {}", describe(i), dirs.join(" and "))
        })
        .collect();
    if !twice.is_empty() {
        return Err(refuse(format!(
            "{} points are present more than once (give each shard's folder once): {}",
            twice.len(),
            listed(twice)
        )));
    }
    let missing: Vec<usize> = (0..settings.len())
        .filter(|&i| found[i].is_empty())
        .collect();
    if !missing.is_empty() {
        // With one shard count, say which shard owes each point, so it can be rerun.
        let owner = match (counts.len(), counts.first()) {
            (1, Some(&n)) => {
                let grid = super::grid_configs(settings)?;
                Some((super::shard_owners(settings, &grid, n), n))
            }
            _ => None,
        };
        let named: Vec<String> = missing
            .iter()
            .map(|&i| match &owner {
                Some((owners, n)) => format!("{} of shard {}/{n}", describe(i), owners[i]),
                None => describe(i),
            })
            .collect();
        return Err(refuse(format!(
            "{} of {} points are missing (rerun their shards): {}",
            missing.len(),
            settings.len(),
            listed(named)
        )));
    }
    let points: Vec<_> = points.into_iter().flatten().collect();
    write_report(settings, out, ridge, json, &points)
}

fn write_report(
    settings: &Settings,
    out: &Path,
    fit_ridge: bool,
    json: bool,
    points: &[super::SweepPoint],
) -> Result<()> {
    store::create_dir(out)?;
    let (xs, ys) = (settings.xs(), settings.ys());
    let report = Report {
        tasks: &settings.tasks,
        param: &settings.param,
        values: &xs,
        param2: settings.param2.as_deref(),
        values2: &ys,
        out,
        fit_ridge,
        json,
    };
    write_outputs(&report, &settings.base()?, points)
}
