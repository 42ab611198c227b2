//! PNG figures: line plots, heat maps with a colour bar, and attractor panels.
//!
//! Rendering uses plotters' bitmap backend with an embedded font (DejaVu Sans,
//! `assets/DejaVuSans.ttf`, registered once as `"sans-serif"`), so figures need no
//! system fonts at run time. Every figure is first drawn into memory and only
//! written to its path when drawing succeeded, so a failed call leaves no
//! half-drawn file behind.
//!
//! Inputs are validated at the boundary: lengths must match and series must not
//! be empty. Non-finite points (and non-positive ones on a log axis) are skipped;
//! lines break where a point is skipped. Every rendering failure becomes
//! [`Error::Plot`] with the path and plotters' message.
//!
//! ```no_run
//! use swrc::plot::{line_plot, Series};
//! let s = Series::new("MC_k", vec![1.0, 2.0, 3.0], vec![0.9, 0.7, 0.2]);
//! line_plot("mc.png".as_ref(), "Memory function", "delay k", "MC_k", &[s], false)?;
//! # Ok::<(), swrc::Error>(())
//! ```

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::tasks::lorenz::LorenzTrajectory;
use crate::{Error, Result};
use axis::{Axis, finite_range, format_sig};

/// Pixel size (width, height) of [`line_plot`] figures.
pub const LINE_PLOT_SIZE: (u32, u32) = (1024, 720);
/// Pixel size (width, height) of [`heat_map`] figures.
pub const HEAT_MAP_SIZE: (u32, u32) = (1100, 800);
/// Pixel size (width, height) of [`attractor_plot`] figures.
pub const ATTRACTOR_PLOT_SIZE: (u32, u32) = (1400, 680);

/// Largest grid (per axis) for which [`heat_map`] prints each cell's value and
/// puts a tick at every grid value.
pub const HEAT_MAP_ANNOTATE_MAX: usize = 12;

/// The embedded font (DejaVu Sans; licence in `assets/DejaVuSans-LICENSE.txt`).
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// Family name the font is registered under; plotters' defaults use it too.
const FONT: &str = "sans-serif";

const TITLE_SIZE: u32 = 28;
const DESC_SIZE: u32 = 20;
const TICK_SIZE: u32 = 16;
const LEGEND_SIZE: u32 = 17;
const CELL_TEXT_SIZE: u32 = 14;

/// One labelled curve: `y[i]` against `x[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, one per abscissa.
    pub y: Vec<f64>,
}

impl Series {
    /// A series from its label and coordinates (lengths are checked when plotted).
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            x,
            y,
        }
    }
}

/// Lines with point markers and a legend, one colour per series.
///
/// With `log_x` the x axis is logarithmic (decade ticks; 1-2-5 ticks when the
/// range spans less than two decades) and points with `x <= 0` are skipped. The
/// y range is padded by 5 %; the legend goes into the emptiest corner.
///
/// # Errors
///
/// [`Error::InvalidParameter`] for a path not ending in `.png`, no series, or a
/// series with no drawable point; [`Error::Shape`] for a series with `x` and `y`
/// of different lengths or no points; [`Error::Plot`] when rendering or writing
/// the file fails.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_x: bool,
) -> Result<()> {
    check_png_path(path)?;
    let panel = Panel {
        title: title.to_string(),
        x_label: x_label.to_string(),
        y_label: y_label.to_string(),
        series: series.to_vec(),
        log_x,
    };
    let runs = panel_runs(&panel)?;
    render(path, LINE_PLOT_SIZE, |root| {
        root.fill(&WHITE)?;
        draw_panel(root, &panel, &runs, TITLE_SIZE)
    })
}

/// One chart of [`panel_plot`]: its title, axis labels and series.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title drawn above the chart.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The lines drawn in the chart.
    pub series: Vec<Series>,
    /// Whether the x axis is logarithmic (as `log_x` of [`line_plot`]).
    pub log_x: bool,
}

/// Line charts side by side in `columns` columns under one title, each as [`line_plot`].
///
/// # Errors
/// As [`line_plot`], for each panel; [`Error::InvalidParameter`] for no panels or 0
/// columns.
pub fn panel_plot(path: &Path, title: &str, panels: &[Panel], columns: usize) -> Result<()> {
    check_png_path(path)?;
    if panels.is_empty() || columns == 0 {
        return Err(Error::invalid(
            "panels",
            panels.len(),
            "at least one panel and one column",
        ));
    }
    let runs = panels.iter().map(panel_runs).collect::<Result<Vec<_>>>()?;
    let rows = panels.len().div_ceil(columns);
    let size = (700 * columns as u32, 500 * rows as u32 + 50);
    render(path, size, |root| {
        root.fill(&WHITE)?;
        let body = root.titled(title, (FONT, TITLE_SIZE))?;
        let areas = body.split_evenly((rows, columns));
        for ((area, panel), r) in areas.iter().zip(panels).zip(&runs) {
            draw_panel(area, panel, r, DESC_SIZE + 2)?;
        }
        Ok(())
    })
}

/// The runs of consecutive drawable points of one series.
type Runs = Vec<Vec<(f64, f64)>>;

fn panel_runs(panel: &Panel) -> Result<Vec<Runs>> {
    if panel.series.is_empty() {
        return Err(Error::invalid("series", 0, "at least one series"));
    }
    panel
        .series
        .iter()
        .map(|s| drawable_runs(s, panel.log_x, false))
        .collect()
}

/// Series with more points than this are drawn as lines without markers.
const MARKER_MAX_POINTS: usize = 60;

fn draw_panel(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
    runs_per_series: &[Runs],
    title_size: u32,
) -> DrawResult {
    let all = || runs_per_series.iter().flatten().flatten();
    let x_axis = Axis::fit(all().map(|p| p.0), panel.log_x, 0.02);
    let y_axis = Axis::fit(all().map(|p| p.1), false, 0.05);
    let mut chart = ChartBuilder::on(root)
        .caption(&panel.title, (FONT, title_size))
        .margin(20)
        .x_label_area_size(65)
        .y_label_area_size(95)
        .build_cartesian_2d(x_axis.clone(), y_axis.clone())?;
    configure_mesh(&mut chart, &panel.x_label, &panel.y_label, true)?;
    for (i, (s, runs)) in panel.series.iter().zip(runs_per_series).enumerate() {
        let markers = s.x.len() <= MARKER_MAX_POINTS;
        draw_runs(&mut chart, runs, &s.label, palette(i), 2, markers)?;
    }
    let corner = emptiest_corner(&x_axis, &y_axis, all().copied());
    draw_legend(&mut chart, corner, 12, 0.9)
}

fn draw_legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
    margin: u32,
    opacity: f64,
) -> DrawResult {
    chart
        .configure_series_labels()
        .position(position)
        .margin(margin)
        .legend_area_size(30)
        .label_font((FONT, LEGEND_SIZE))
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK.mix(0.6))
        .draw()?;
    Ok(())
}

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<Axis, Axis>>;

/// Draws `runs` as lines `width` wide (and point markers), named `label` in the legend.
fn draw_runs<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    runs: &[Vec<(f64, f64)>],
    label: &str,
    color: RGBColor,
    width: u32,
    markers: bool,
) -> DrawResult {
    let mut drawn = None;
    for run in runs {
        drawn = Some(chart.draw_series(LineSeries::new(
            run.iter().copied(),
            color.stroke_width(width),
        ))?);
    }
    if markers {
        let dots = runs
            .iter()
            .flatten()
            .map(|&p| Circle::new(p, 4, color.filled()));
        drawn = Some(chart.draw_series(dots)?);
    }
    let dot = if markers { 4 } else { 0 };
    if let Some(d) = drawn {
        d.label(label).legend(move |(x, y)| {
            EmptyElement::at((x, y))
                + PathElement::new(vec![(-12, 0), (12, 0)], color.stroke_width(width))
                + Circle::new((0, 0), dot, color.filled())
        });
    }
    Ok(())
}

/// A colour-coded grid `z[iy][ix]` over (`x_values[ix]`, `y_values[iy]`), with a
/// colour bar and an optional overlay line.
///
/// Each grid point gets one cell; cell edges lie half-way between neighbouring
/// grid values (in log space on a log axis), and the outer cells extend by half
/// their inner neighbour's spacing, so non-uniform grids tile without gaps. The
/// colour scale (viridis) spans the finite values of `z`; non-finite cells are
/// drawn grey. When the grid has at most [`HEAT_MAP_ANNOTATE_MAX`] values per axis,
/// each cell shows its value and each grid value gets a tick. The `overlay`
/// (e.g. a fitted ridge line) is drawn on top in red and named in a legend.
///
/// # Errors
///
/// [`Error::InvalidParameter`] for a path not ending in `.png`, grid values that
/// are not finite and strictly increasing (or not positive on a log axis), a
/// `z` with no finite value, or an overlay with no drawable point;
/// [`Error::Shape`] when `z` is not `y_values.len()` rows of `x_values.len()`
/// values, an axis is empty, or the overlay's lengths differ; [`Error::Plot`]
/// when rendering or writing the file fails.
#[allow(clippy::too_many_arguments)]
pub fn heat_map(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    x_values: &[f64],
    y_values: &[f64],
    z: &[Vec<f64>],
    log_x: bool,
    log_y: bool,
    overlay: Option<&Series>,
) -> Result<()> {
    check_png_path(path)?;
    check_grid("x_values", x_values, log_x)?;
    check_grid("y_values", y_values, log_y)?;
    if z.len() != y_values.len() {
        return Err(Error::shape(
            "z rows",
            format!("{} (one per y value)", y_values.len()),
            z.len(),
        ));
    }
    if let Some((iy, row)) = z.iter().enumerate().find(|r| r.1.len() != x_values.len()) {
        return Err(Error::shape(
            &format!("z[{iy}]"),
            format!("{} (one per x value)", x_values.len()),
            row.len(),
        ));
    }
    let (z_min, z_max) = finite_range(z.iter().flatten().copied())
        .ok_or_else(|| Error::invalid("z", "no finite value", "at least one finite value"))?;
    let overlay_runs = overlay
        .map(|s| drawable_runs(s, log_x, log_y).map(|runs| (s, runs)))
        .transpose()?;
    let x_edges = cell_edges(x_values, log_x);
    let y_edges = cell_edges(y_values, log_y);
    let annotate =
        x_values.len() <= HEAT_MAP_ANNOTATE_MAX && y_values.len() <= HEAT_MAP_ANNOTATE_MAX;
    let mut x_axis = Axis::new(x_edges[0], x_edges[x_values.len()], log_x);
    let mut y_axis = Axis::new(y_edges[0], y_edges[y_values.len()], log_y);
    x_axis.fixed_ticks = annotate.then(|| x_values.to_vec());
    y_axis.fixed_ticks = annotate.then(|| y_values.to_vec());
    let bar_axis = Axis::fit([z_min, z_max].into_iter(), false, 0.0);
    let (bar_lo, bar_hi) = (bar_axis.lo, bar_axis.hi);
    // Non-finite cells have no colour of the scale.
    let cell_colour = |v: f64| v.is_finite().then(|| viridis(normalise(v, bar_lo, bar_hi)));
    let top_margin = 20;
    let x_area = 65;

    render(path, HEAT_MAP_SIZE, |root| {
        root.fill(&WHITE)?;
        let body = root.margin(10, 0, 0, 0).titled(title, (FONT, TITLE_SIZE))?;
        let (w, _) = body.dim_in_pixel();
        let (main, bar) = body.split_horizontally(w.saturating_sub(160));

        let mut chart = ChartBuilder::on(&main)
            .margin(top_margin)
            .margin_right(10)
            .x_label_area_size(x_area)
            .y_label_area_size(95)
            .build_cartesian_2d(x_axis.clone(), y_axis.clone())?;
        let xe = &x_edges;
        chart.draw_series(z.iter().enumerate().flat_map(|(iy, row)| {
            let (y0, y1) = (y_edges[iy], y_edges[iy + 1]);
            row.iter().enumerate().map(move |(ix, &v)| {
                let color = cell_colour(v).unwrap_or(RGBColor(190, 190, 190));
                Rectangle::new([(xe[ix], y0), (xe[ix + 1], y1)], color.filled())
            })
        }))?;
        configure_mesh(&mut chart, x_label, y_label, false)?;
        if annotate {
            for (iy, row) in z.iter().enumerate() {
                let yc = y_axis.centre(y_edges[iy], y_edges[iy + 1]);
                for (ix, &v) in row.iter().enumerate() {
                    let xc = x_axis.centre(x_edges[ix], x_edges[ix + 1]);
                    let (text, color) = match cell_colour(v) {
                        Some(c) if luminance(c) > 0.5 => (format_sig(v, 3), BLACK),
                        Some(_) => (format_sig(v, 3), WHITE),
                        None => ("n/a".to_string(), BLACK),
                    };
                    let style = TextStyle::from((FONT, CELL_TEXT_SIZE))
                        .color(&color)
                        .pos(Pos::new(HPos::Center, VPos::Center));
                    chart.draw_series(std::iter::once(Text::new(text, (xc, yc), style)))?;
                }
            }
        }
        if let Some((s, runs)) = &overlay_runs {
            draw_runs(&mut chart, runs, &s.label, RGBColor(230, 30, 30), 3, true)?;
            draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 10, 0.85)?;
        }

        // Colour bar: same vertical extent as the plotting area on the left.
        let mut bar_chart = ChartBuilder::on(&bar)
            .margin_top(top_margin)
            .margin_bottom(top_margin)
            .margin_left(10)
            .margin_right(10)
            .x_label_area_size(x_area)
            .right_y_label_area_size(85)
            .build_cartesian_2d(0.0..1.0, bar_axis.clone())?;
        let steps = 256;
        bar_chart.draw_series((0..steps).map(|k| {
            let t0 = k as f64 / steps as f64;
            let t1 = (k + 1) as f64 / steps as f64;
            let v0 = bar_lo + t0 * (bar_hi - bar_lo);
            let v1 = bar_lo + t1 * (bar_hi - bar_lo);
            Rectangle::new([(0.0, v0), (1.0, v1)], viridis(0.5 * (t0 + t1)).filled())
        }))?;
        bar_chart
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(8)
            .label_style((FONT, TICK_SIZE))
            .axis_style(BLACK.mix(0.8))
            .draw()?;
        bar_chart.draw_series(std::iter::once(Rectangle::new(
            [(0.0, bar_lo), (1.0, bar_hi)],
            BLACK.mix(0.8).stroke_width(1),
        )))?;
        Ok(())
    })
}

/// Two panels side by side, the true trajectory (left) and the free-running
/// prediction (right), as thin lines in the same plane and with the same axis
/// ranges, so the two attractors can be compared by eye.
///
/// The ranges cover the truth and the free run, but extend at most one truth-width
/// beyond the truth on each side: a diverged free run is clipped (its panel title
/// then says so) instead of shrinking the truth to a dot.
///
/// # Errors
///
/// [`Error::InvalidParameter`] for a path not ending in `.png` or a trajectory
/// with no finite point; [`Error::Shape`] for an empty trajectory;
/// [`Error::Plot`] when rendering or writing the file fails.
pub fn attractor_plot(
    path: &Path,
    title: &str,
    truth: &[(f64, f64)],
    free_run: &[(f64, f64)],
    x_label: &str,
    y_label: &str,
) -> Result<()> {
    check_png_path(path)?;
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let runs = |what, pts| runs_of(what, pts, finite, "no finite point", ONE_FINITE);
    let truth_runs = runs("truth", truth)?;
    let free_runs = runs("free_run", free_run)?;
    let capped = |sel: fn(&(f64, f64)) -> f64| {
        // finite_range is Some: both trajectories have a finite point.
        let (lo, hi) = finite_range(truth_runs.iter().flatten().map(sel)).unwrap_or((0.0, 1.0));
        let (flo, fhi) = finite_range(free_runs.iter().flatten().map(sel)).unwrap_or((lo, hi));
        let width = (hi - lo).max(f64::MIN_POSITIVE);
        let (cap_lo, cap_hi) = (lo - width, hi + width);
        let clipped = flo < cap_lo || fhi > cap_hi;
        ((lo.min(flo).max(cap_lo), hi.max(fhi).min(cap_hi)), clipped)
    };
    let ((x_lo, x_hi), x_clip) = capped(|p| p.0);
    let ((y_lo, y_hi), y_clip) = capped(|p| p.1);
    let x_axis = Axis::fit([x_lo, x_hi].into_iter(), false, 0.04);
    let y_axis = Axis::fit([y_lo, y_hi].into_iter(), false, 0.04);
    let free_title = if x_clip || y_clip {
        "free run (clipped to the range)"
    } else {
        "free run"
    };
    render(path, ATTRACTOR_PLOT_SIZE, |root| {
        root.fill(&WHITE)?;
        let body = root.margin(10, 0, 0, 0).titled(title, (FONT, TITLE_SIZE))?;
        let panels = body.split_evenly((1, 2));
        let parts = [
            ("truth", &truth_runs, RGBColor(20, 60, 170)),
            (free_title, &free_runs, RGBColor(200, 40, 30)),
        ];
        for (panel, (name, runs, color)) in panels.iter().zip(parts) {
            let mut chart = ChartBuilder::on(panel)
                .caption(name, (FONT, DESC_SIZE + 2))
                .margin(15)
                .x_label_area_size(60)
                .y_label_area_size(80)
                .build_cartesian_2d(x_axis.clone(), y_axis.clone())?;
            configure_mesh(&mut chart, x_label, y_label, true)?;
            for run in runs.iter() {
                chart.draw_series(LineSeries::new(run.iter().copied(), color.stroke_width(1)))?;
            }
        }
        Ok(())
    })
}

// ---------------------------------------------------------------------------
// Rendering plumbing.

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Registers the embedded font once; later calls return the first outcome.
fn ensure_font() -> std::result::Result<(), String> {
    static REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "the embedded font assets/DejaVuSans.ttf is not a valid font".into())
        })
        .clone()
}

/// Draws into an in-memory RGB buffer with `draw`, then writes the PNG to `path`.
fn render<F>(path: &Path, (w, h): (u32, u32), draw: F) -> Result<()>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
{
    let plot_err = |detail: String| Error::Plot {
        path: path.display().to_string(),
        detail,
    };
    ensure_font().map_err(plot_err)?;
    let mut buffer = vec![255u8; 3 * w as usize * h as usize];
    {
        let backend = BitMapBackend::with_buffer_and_format(&mut buffer, (w, h))
            .map_err(|e| plot_err(e.to_string()))?;
        let root = backend.into_drawing_area();
        draw(&root).map_err(|e| plot_err(e.to_string()))?;
        root.present().map_err(|e| plot_err(e.to_string()))?;
    }
    let mut file = BitMapBackend::new(path, (w, h));
    file.blit_bitmap((0, 0), (w, h), &buffer)
        .map_err(|e| plot_err(e.to_string()))?;
    file.present()
        .map_err(|e| plot_err(format!("cannot write the PNG: {e}")))
}

/// Axis styling shared by all charts.
fn configure_mesh(
    chart: &mut Chart<'_, '_>,
    x_label: &str,
    y_label: &str,
    grid: bool,
) -> DrawResult {
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_label)
        .y_desc(y_label)
        .x_labels(10)
        .y_labels(10)
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .axis_style(BLACK.mix(0.8))
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.12));
    if !grid {
        mesh.disable_mesh();
    }
    mesh.draw()?;
    Ok(())
}

fn check_png_path(path: &Path) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => Ok(()),
        _ => Err(Error::invalid(
            "plot path",
            path.display(),
            "a file name ending in .png",
        )),
    }
}

/// Splits a series into runs of consecutive drawable points (finite, and positive
/// on log axes).
fn drawable_runs(s: &Series, log_x: bool, log_y: bool) -> Result<Runs> {
    let what = format!("series '{}'", s.label);
    if s.x.len() != s.y.len() {
        return Err(Error::shape(
            &format!("{what} y"),
            format!("{} values (length of x)", s.x.len()),
            s.y.len(),
        ));
    }
    let ok = |v: f64, log: bool| v.is_finite() && (!log || v > 0.0);
    let allowed = if log_x || log_y {
        "at least one finite point, positive on log axes"
    } else {
        ONE_FINITE
    };
    let pts: Vec<_> = s.x.iter().copied().zip(s.y.iter().copied()).collect();
    let keep = |p: &(f64, f64)| ok(p.0, log_x) && ok(p.1, log_y);
    runs_of(&what, &pts, keep, "no drawable point", allowed)
}

const ONE_FINITE: &str = "at least one finite point";

/// The non-empty runs of consecutive points that `keep` accepts; `what` names the points
/// and `none` the value when there are points but none is kept.
fn runs_of(
    what: &str,
    pts: &[(f64, f64)],
    keep: impl Fn(&(f64, f64)) -> bool,
    none: &str,
    allowed: &str,
) -> Result<Runs> {
    if pts.is_empty() {
        return Err(Error::shape(what, "at least 1 point", 0));
    }
    let runs: Runs = pts
        .split(|p| !keep(p))
        .filter(|run| !run.is_empty())
        .map(<[_]>::to_vec)
        .collect();
    if runs.is_empty() {
        return Err(Error::invalid(what, none, allowed));
    }
    Ok(runs)
}

fn check_grid(what: &str, v: &[f64], log: bool) -> Result<()> {
    if v.is_empty() {
        return Err(Error::shape(what, "at least 1 value", 0));
    }
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !x.is_finite() || (log && **x <= 0.0))
    {
        let allowed = if log {
            "finite and positive values (log axis)"
        } else {
            "finite values"
        };
        return Err(Error::invalid(&format!("{what}[{i}]"), x, allowed));
    }
    if let Some(i) = v.windows(2).position(|w| w[1] <= w[0]) {
        return Err(Error::invalid(
            &format!("{what}[{}]", i + 1),
            v[i + 1],
            &format!("strictly increasing values (previous is {})", v[i]),
        ));
    }
    Ok(())
}

/// Cell edges (value space) for grid values: midpoints in (log) space, outer
/// edges half a spacing out; a single value gets a cell of width 1 (one decade).
fn cell_edges(values: &[f64], log: bool) -> Vec<f64> {
    let t: Vec<f64> = values
        .iter()
        .map(|&v| if log { v.log10() } else { v })
        .collect();
    let n = t.len();
    let mut e = Vec::with_capacity(n + 1);
    if n == 1 {
        let half = if log { 0.5 } else { 0.5 * t[0].abs().max(1.0) };
        e.extend([t[0] - half, t[0] + half]);
    } else {
        e.push(t[0] - 0.5 * (t[1] - t[0]));
        e.extend(t.windows(2).map(|w| 0.5 * (w[0] + w[1])));
        e.push(t[n - 1] + 0.5 * (t[n - 1] - t[n - 2]));
    }
    if log {
        e.iter().map(|x| 10f64.powf(*x)).collect()
    } else {
        e
    }
}

fn normalise(v: f64, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    }
}

/// Picks the legend corner with the fewest data points near it.
fn emptiest_corner(
    x: &Axis,
    y: &Axis,
    pts: impl Iterator<Item = (f64, f64)>,
) -> SeriesLabelPosition {
    // counts for [upper right, upper left, lower right, lower left]
    let mut counts = [0usize; 4];
    for (px, py) in pts {
        let (u, v) = (x.fraction(px), y.fraction(py));
        let column = [u > 0.55, u < 0.45].iter().position(|&c| c);
        let row = [v > 0.6, v < 0.4].iter().position(|&c| c);
        if let (Some(c), Some(r)) = (column, row) {
            counts[2 * r + c] += 1;
        }
    }
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ][best]
        .clone()
}

/// Distinct colours (Tableau 10) for the series of a line plot.
fn palette(i: usize) -> RGBColor {
    const COLORS: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = COLORS[i % COLORS.len()];
    RGBColor(r, g, b)
}

/// The viridis colour map at `t` in [0, 1] (ten samples of matplotlib's map,
/// linearly interpolated).
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 10] = [
        (0x44, 0x01, 0x54),
        (0x48, 0x28, 0x78),
        (0x3e, 0x4a, 0x89),
        (0x31, 0x68, 0x8e),
        (0x26, 0x82, 0x8e),
        (0x1f, 0x9e, 0x89),
        (0x35, 0xb7, 0x79),
        (0x6d, 0xcd, 0x59),
        (0xb4, 0xde, 0x2c),
        (0xfd, 0xe7, 0x25),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (STOPS.len() - 1) as f64;
    let i = (s.floor() as usize).min(STOPS.len() - 2);
    let f = s - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn luminance(c: RGBColor) -> f64 {
    (0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64) / 255.0
}

/// Writes the A1-A3 plane of the truth and the free run of the median-VPT trajectory of a
/// Lorenz run.
///
/// # Errors
/// [`Error::Plot`] when the file cannot be written.
pub fn lorenz_attractor(trajectories: &[LorenzTrajectory], path: &Path) -> Result<()> {
    // The trajectory whose VPT is the median one represents the run.
    let mut sorted: Vec<&LorenzTrajectory> = trajectories.iter().collect();
    sorted.sort_by(|a, b| a.vpt_lyapunov.total_cmp(&b.vpt_lyapunov));
    let Some(t) = sorted.get(sorted.len() / 2) else {
        return Err(Error::invalid("lorenz_trajectories", 0, "at least 1"));
    };
    let truth: Vec<(f64, f64)> = t.truth.iter().map(|a| (a[0], a[2])).collect();
    let free: Vec<(f64, f64)> = t.free_run.iter().map(|a| (a[0], a[2])).collect();
    attractor_plot(
        path,
        &format!(
            "Lorenz-63, t in (0, 75]: truth | closed-loop reservoir (VPT {:.2} Lyapunov times)",
            t.vpt_lyapunov
        ),
        &truth,
        &free,
        "A1",
        "A3",
    )
}

mod axis;

#[cfg(test)]
mod tests {
    use super::axis::{format_tick, linear_ticks};
    use super::*;

    #[test]
    fn ticks_and_labels() {
        assert_eq!(
            linear_ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        assert_eq!(format_tick(0.6000000000000001), "0.6");
        assert_eq!(format_tick(3.0000000000000004e-11), "3e-11");
        assert_eq!(format_tick(100.0), "100");
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_sig(0.123456, 3), "0.123");
        assert_eq!(format_sig(59.87, 3), "59.9");
        assert_eq!(format_sig(1.5e-6, 3), "1.50e-6");
        // Decade ticks over many decades, 1-2-5 within one.
        let a = Axis::new(1e-3, 1e2, true);
        assert_eq!(a.ticks(10).len(), 6);
        let b = Axis::new(0.15, 0.9, true);
        let t = b.ticks(10);
        let want = [0.2, 0.3, 0.4, 0.5, 0.6, 0.8];
        assert_eq!(t.len(), want.len());
        assert!(
            t.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{t:?}"
        );
        assert_eq!(b.ticks(3), vec![0.25, 0.5, 0.75]);
        // Cell edges: geometric midpoints on a log axis.
        let e = cell_edges(&[1.0, 100.0], true);
        assert!((e[1] - 10.0).abs() < 1e-12 && (e[0] - 0.1).abs() < 1e-12);
        assert_eq!(
            cell_edges(&[0.0, 1.0, 3.0], false),
            vec![-0.5, 0.5, 2.0, 4.0]
        );
    }
}
