//! PNG figures drawn in Rust with plotters (bitmap backend, DejaVu Sans embedded, so no
//! system font is needed): per run the time series, C(ℓ) on a log scale and the contact-network
//! snapshot (paper Fig. 2); across runs Figs. 3, 4, 5 and the N_c map of Fig. 1.

use std::path::{Path, PathBuf};
use std::sync::Once;

use grainflow_format::PartialFile;
use plotters::prelude::*;
use plotters::style::FontStyle;
use polars::prelude::DataFrame;

use crate::error::{AnalysisError, Result};
use crate::observables::{collisions, forces, stress, temperature};
use crate::registry::names;
use crate::report::AnalysisReport;
use crate::run::RunResult;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as "sans-serif" for plotters (once per process); every figure
/// drawn in this workspace calls it first.
pub fn register_font() {
    REGISTER.call_once(|| {
        // The font is embedded and valid; a failure would only lose the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const SIZE: (u32, u32) = (900, 600);

/// The error of drawing the figure at `path`, from a plotters message.
pub fn fig_err(path: &Path) -> impl Fn(String) -> AnalysisError + '_ {
    move |what| AnalysisError::Figure {
        path: path.to_owned(),
        what,
    }
}

/// A named series of points.
pub type Line = (String, Vec<(f64, f64)>);

/// The standard errors of a [`Line`]'s points (`None`: no error known), drawn as error bars.
pub type Errors = Vec<Option<f64>>;

/// The plotted coordinates of a point: (x, y), or (x, log₁₀ y) on a log axis; `None` for a
/// point that cannot be drawn (not finite, or y ≤ 0 on a log axis).
fn plotted((x, y): (f64, f64), log_y: bool) -> Option<(f64, f64)> {
    let y = if log_y {
        if y > 0.0 { y.log10() } else { return None }
    } else {
        y
    };
    (x.is_finite() && y.is_finite()).then_some((x, y))
}

/// The axis range of values `lo..=hi`, padded so that points on the extremes are drawn whole
/// (5 % of the span each side) and at least `min_span` wide, so that a near-constant series
/// still gets distinct tick labels.
fn padded(lo: f64, hi: f64, min_span: f64) -> (f64, f64) {
    let span = (hi - lo).max(min_span);
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * span * 1.1;
    (mid - half, mid + half)
}

/// The ends of the error bar of point `p` with standard error `err`, in plotted coordinates; on
/// a log axis a lower end at or below zero is left out.
fn bar_ends((x, y): (f64, f64), err: f64, log_y: bool) -> Vec<(f64, f64)> {
    if !(err.is_finite() && err > 0.0) {
        return Vec::new();
    }
    [(x, y - err), (x, y + err)]
        .into_iter()
        .filter_map(|p| plotted(p, log_y))
        .collect()
}

/// The standard error of point `k` of line `l`, if given.
fn error_of(errors: &[Errors], l: usize, k: usize) -> Option<f64> {
    errors.get(l).and_then(|e| e.get(k).copied().flatten())
}

/// Plot ranges in plotted coordinates ([`plotted`]), error bars included.
fn bounds(lines: &[Line], errors: &[Errors], log_y: bool) -> Option<((f64, f64), (f64, f64))> {
    let mut pts: Vec<(f64, f64)> = lines
        .iter()
        .flat_map(|l| l.1.iter().filter_map(|&p| plotted(p, log_y)))
        .collect();
    if pts.is_empty() {
        return None;
    }
    for (l, line) in lines.iter().enumerate() {
        for (k, &p) in line.1.iter().enumerate() {
            if plotted(p, log_y).is_some()
                && let Some(err) = error_of(errors, l, k)
            {
                pts.extend(bar_ends(p, err, log_y));
            }
        }
    }
    if pts.is_empty() {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let x_min_span = if x1 > x0 {
        0.0
    } else {
        1e-3 * x0.abs().max(1.0)
    };
    // Linear y: at least 0.2 % of the value, so ±10⁻¹² noise on a constant does not become
    // ten identical tick labels; log y: at least half a decade.
    let y_min_span = if log_y {
        0.5
    } else {
        2e-3 * y0.abs().max(y1.abs()).max(1e-300)
    };
    Some((padded(x0, x1, x_min_span), padded(y0, y1, y_min_span)))
}

/// A tick label for `v` on an axis spanning `span`: as many decimals as the span needs
/// (a tenth of it resolved), scientific notation for very large or small magnitudes.
fn tick_label(v: f64, span: f64) -> String {
    let step = (span / 10.0).abs().max(f64::MIN_POSITIVE);
    let a = v.abs();
    if v == 0.0 || a < 0.5 * step {
        return "0".to_owned();
    }
    if !(1e-3..1e5).contains(&a) {
        // Significant digits: enough to tell neighbours one step apart.
        let digits = ((a / step).log10().ceil().max(0.0) as usize).min(6);
        return format!("{v:.digits$e}");
    }
    let decimals = (-step.log10()).ceil().max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// A tick label of a log axis at plotted value `v` (= log₁₀ of the value).
fn log_tick_label(v: f64) -> String {
    let value = 10f64.powf(v);
    let a = value.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{value:.1e}");
    }
    // Three significant digits, trailing zeros dropped.
    let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{value:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// What a line chart shows besides its data.
#[derive(Clone, Copy, Debug)]
pub struct Axes<'a> {
    /// Caption.
    pub title: &'a str,
    /// x axis title (with its unit).
    pub xlabel: &'a str,
    /// y axis title (with its unit).
    pub ylabel: &'a str,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Markers at the points.
    pub points: bool,
}

/// What [`draw_lines`] drew: the plot rectangle in pixels and the tick labels of each axis
/// (for the figure checks).
#[derive(Debug, Default)]
pub struct Drawn {
    /// Pixel ranges (x, y) of the plotting area.
    pub plot: (std::ops::Range<i32>, std::ops::Range<i32>),
    /// Pixel ranges (x, y) of the legend, beside the plot so that it hides no data.
    pub legend: (std::ops::Range<i32>, std::ops::Range<i32>),
    /// The x tick labels drawn.
    pub x_labels: Vec<String>,
    /// The y tick labels drawn.
    pub y_labels: Vec<String>,
}

/// Pixel height of one legend row.
const LEGEND_ROW: i32 = 20;

/// Width in pixels of the legend column for `lines`: the swatch and the longest label (DejaVu
/// Sans at 14 px averages under 8 px per character), at most a third of the figure.
fn legend_width(lines: &[Line], figure_width: u32) -> u32 {
    let chars = lines.iter().map(|l| l.0.chars().count()).max().unwrap_or(0) as u32;
    (48 + 8 * chars).min(figure_width / 3)
}

/// The legend of `lines` in its own column: a swatch (with a marker when `points`) and the name
/// of each line, from the top of the plot down.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    lines: &[Line],
    points: bool,
    top: i32,
) -> std::result::Result<(), String> {
    let err = |x: &dyn std::fmt::Display| x.to_string();
    for (k, (name, _)) in lines.iter().enumerate() {
        let y = top + LEGEND_ROW / 2 + k as i32 * LEGEND_ROW;
        let color = Palette99::pick(k).to_rgba();
        area.draw(&PathElement::new(
            vec![(6, y), (30, y)],
            color.stroke_width(2),
        ))
        .map_err(|x| err(&x))?;
        if points {
            area.draw(&Circle::new((18, y), 4, color.filled()))
                .map_err(|x| err(&x))?;
        }
        area.draw(&Text::new(
            name.as_str(),
            (38, y - 8),
            ("sans-serif", 14).into_font(),
        ))
        .map_err(|x| err(&x))?;
    }
    Ok(())
}

/// Draws lines (with markers when `points`) on `root`, their legend in a column to the right of
/// the plot (inside it, it hid the points at the largest ν of the cross-run figures). On a log
/// y axis the values are plotted as log₁₀ y with labels in y. Lines are 1 px wide: wider lines
/// escape the plot area in plotters 0.3 (its issue #549). `None` when there is nothing to draw.
pub fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    axes: &Axes<'_>,
    lines: &[Line],
    errors: &[Errors],
) -> std::result::Result<Option<Drawn>, String> {
    let Axes {
        title,
        xlabel,
        ylabel,
        log_y,
        points,
    } = *axes;
    register_font();
    let Some(((x0, x1), (y0, y1))) = bounds(lines, errors, log_y) else {
        return Ok(None);
    };
    let err = |x: &dyn std::fmt::Display| x.to_string();
    root.fill(&WHITE).map_err(|x| err(&x))?;
    let x_labels = std::cell::RefCell::new(Vec::new());
    let y_labels = std::cell::RefCell::new(Vec::new());
    let below_title = root
        .titled(title, ("sans-serif", 22))
        .map_err(|x| err(&x))?;
    let width = below_title.dim_in_pixel().0;
    let (plot_area, legend_area) =
        below_title.split_horizontally(width - legend_width(lines, width));
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| err(&x))?;
    let (xspan, yspan) = (x1 - x0, y1 - y0);
    let fx = |v: &f64| {
        let l = tick_label(*v, xspan);
        x_labels.borrow_mut().push(l.clone());
        l
    };
    let fy = |v: &f64| {
        let l = if log_y {
            log_tick_label(*v)
        } else {
            tick_label(*v, yspan)
        };
        y_labels.borrow_mut().push(l.clone());
        l
    };
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(if log_y && !ylabel.is_empty() {
            format!("{ylabel} (log scale)")
        } else {
            ylabel.to_owned()
        })
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_labels(8)
        .y_labels(8)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|x| err(&x))?;
    for (k, (_, pts)) in lines.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts: Vec<(f64, f64)> = pts.iter().filter_map(|&p| plotted(p, log_y)).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(1)))
            .map_err(|x| err(&x))?;
        if points {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(|x| err(&x))?;
        }
        // Error bars (± one standard error) of the points that have one.
        let bars: Vec<Vec<(f64, f64)>> = lines[k]
            .1
            .iter()
            .enumerate()
            .filter(|&(_, &p)| plotted(p, log_y).is_some())
            .filter_map(|(j, &p)| {
                let ends = bar_ends(p, error_of(errors, k, j)?, log_y);
                let (x, y) = plotted(p, log_y)?;
                // A lower end below zero on a log axis: the bar starts at the point.
                match ends.as_slice() {
                    [a, b] => Some(vec![*a, *b]),
                    [b] => Some(vec![(x, y), *b]),
                    _ => None,
                }
            })
            .collect();
        chart
            .draw_series(
                bars.into_iter()
                    .map(|b| PathElement::new(b, color.stroke_width(1))),
            )
            .map_err(|x| err(&x))?;
    }
    let plot = chart.plotting_area().get_pixel_range();
    drop(chart);
    let legend_top = plot.1.start - legend_area.get_base_pixel().1;
    draw_legend(&legend_area, lines, points, legend_top)?;
    let legend = legend_area.get_pixel_range();
    Ok(Some(Drawn {
        plot,
        legend,
        x_labels: x_labels.into_inner(),
        y_labels: y_labels.into_inner(),
    }))
}

/// Draws lines (with markers when `points`) into a PNG ([`draw_lines`]); nothing is written for
/// empty data. The file appears atomically ([`PartialFile`]).
pub fn line_chart(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    lines: &[Line],
    log_y: bool,
    points: bool,
) -> Result<bool> {
    let axes = Axes {
        title,
        xlabel,
        ylabel,
        log_y,
        points,
    };
    chart_with_errors(path, &axes, lines, &[])
}

/// [`line_chart`] with error bars: `errors[l][k]` is the standard error of point k of line l.
pub fn chart_with_errors(
    path: &Path,
    axes: &Axes<'_>,
    lines: &[Line],
    errors: &[Errors],
) -> Result<bool> {
    png(path, SIZE, |root| {
        let drawn = draw_lines(root, axes, lines, errors).map_err(fig_err(path))?;
        Ok(drawn.is_some())
    })
}

/// Draws a PNG of `size` pixels at `path` with `draw`, which paints the drawing area and says
/// whether it drew anything. A drawn figure is saved under the temporary name and published
/// ([`PartialFile`]); on an error, or when nothing was drawn, nothing appears at `path`.
/// Every PNG of the workspace is written through it.
pub fn png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<bool>,
) -> Result<bool> {
    let partial = PartialFile::new(path);
    // Owned, so that the drawing area borrows it and not `partial`, which publish consumes.
    let tmp = partial.path().to_owned();
    let root = BitMapBackend::new(&tmp, size).into_drawing_area();
    if !draw(&root)? {
        return Ok(false);
    }
    root.present().map_err(|x| fig_err(path)(x.to_string()))?;
    drop(root);
    partial.publish().map_err(AnalysisError::io(path))?;
    Ok(true)
}

/// [`crate::report::f64_column`], empty for a missing column (nothing is drawn for it).
fn column(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
    crate::report::f64_column(df, name).unwrap_or_default()
}

fn xy(df: &DataFrame, x: &str, y: &str) -> Vec<(f64, f64)> {
    column(df, x)
        .into_iter()
        .zip(column(df, y))
        .filter_map(|(a, b)| Some((a?, b?)))
        .collect()
}

/// Per-run figures: `timeseries.png`, `temperature.png`, `force_corr.png`, `network.png`.
pub fn run_figures(run: &RunResult, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let ts = &run.timeseries;
    let sheared = run.scene.shear_rate != 0.0;
    let xname = if sheared { "strain" } else { "time" };
    let xlabel = if sheared { "strain" } else { "time" };
    let p = dir.join("timeseries.png");
    let lines: Vec<Line> = [
        (stress::P_S.spec.name, "p^s static"),
        (stress::P_BC.spec.name, "p^bc collisional"),
        (stress::P_K.spec.name, "p^k kinetic"),
    ]
    .iter()
    .map(|(c, l)| ((*l).to_owned(), xy(ts, xname, c)))
    .collect();
    if line_chart(
        &p,
        &format!("{}: pressures", run.name),
        xlabel,
        "pressure (m/t²)",
        &lines,
        false,
        false,
    )? {
        out.push(p);
    }
    let p = dir.join("temperature.png");
    let lines: Vec<Line> = vec![
        (
            "δv² (σ²/t²)".to_owned(),
            xy(ts, xname, temperature::DV2.spec.name),
        ),
        (
            "ω (1/t)".to_owned(),
            xy(ts, xname, collisions::OMEGA.spec.name),
        ),
    ];
    if line_chart(
        &p,
        &format!("{}: temperature and collision frequency", run.name),
        xlabel,
        "",
        &lines,
        true,
        false,
    )? {
        out.push(p);
    }
    if let Some(fc) = run.table("force_corr") {
        let c = xy(fc, "ell", "c");
        let pos: Vec<(f64, f64)> = c.iter().filter(|p| p.1 > 0.0).copied().collect();
        let neg: Vec<(f64, f64)> = c
            .iter()
            .filter(|p| p.1 < 0.0)
            .map(|&(x, y)| (x, -y))
            .collect();
        let p = dir.join("force_corr.png");
        let title = format!(
            "{}: force correlation, ⟨ℓ⟩ = {}",
            run.name,
            run.value(forces::MEAN_L)
                .map_or("—".to_owned(), |l| format!("{l:.3} σ"))
        );
        if line_chart(
            &p,
            &title,
            "ℓ (σ)",
            "|C(ℓ)|",
            &[("C > 0".into(), pos), ("−C (C < 0)".into(), neg)],
            true,
            true,
        )? {
            out.push(p);
        }
    }
    if let Some(snap) = run.table("network_snapshot") {
        let p = dir.join("network.png");
        network_png(&p, run, snap)?;
        out.push(p);
    }
    Ok(out)
}

/// The size in pixels of the network snapshot of a `lx` × `ly` cell: 900 wide, the height
/// keeping the cell's aspect, plus the caption.
fn network_size(lx: f64, ly: f64) -> (u32, u32) {
    let w = 900u32;
    (w, ((f64::from(w) * ly / lx) as u32).clamp(200, 1800) + 40)
}

fn network_png(path: &Path, run: &RunResult, snap: &DataFrame) -> Result<()> {
    let (lx, ly) = (run.scene.box_x, run.scene.box_y);
    let largest = run.scene.diameter.iter().copied().fold(0.0, f64::max);
    png(path, network_size(lx, ly), |root| {
        draw_network(root, &run.name, (lx, ly), largest, snap).map_err(fig_err(path))?;
        Ok(true)
    })
    .map(|_| ())
}

/// Draws the collision-episode networks of the snapshot `snap` (columns `x`, `y`, `diameter`,
/// `component`, `window_steps`, `step`) of run `name` in a `lx` × `ly` cell whose largest
/// grain has diameter `largest`: disks to scale, one colour per network, grey for grains in
/// none. The cell is padded by the largest radius (and 2 pixels) so that no disk reaches the
/// caption or leaves the plot. Returns the pixel ranges (x, y) of the plotting area.
fn draw_network<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    name: &str,
    (lx, ly): (f64, f64),
    largest: f64,
    snap: &DataFrame,
) -> std::result::Result<(std::ops::Range<i32>, std::ops::Range<i32>), String> {
    register_font();
    let err = |x: &dyn std::fmt::Display| x.to_string();
    root.fill(&WHITE).map_err(|x| err(&x))?;
    let first = |c: &str| column(snap, c).first().copied().flatten().unwrap_or(0.0);
    let (window, step) = (first("window_steps"), first("step"));
    // The largest radius plus 2 pixels (disks are drawn with whole-pixel radii, and a disk on
    // the cell's edge reached one pixel past the plot).
    let (w, h) = root.dim_in_pixel();
    let rough_scale = (f64::from(w.saturating_sub(10)) / (lx + largest))
        .min(f64::from(h.saturating_sub(40)) / (ly + largest))
        .max(1e-9);
    let pad = 0.5 * largest + 2.0 / rough_scale;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{name}: collision-episode networks over {window} step(s) ending at step {step} \
                 (grey: in no episode)"
            ),
            ("sans-serif", 18),
        )
        .margin(5)
        .build_cartesian_2d(-pad..lx + pad, -pad..ly + pad)
        .map_err(|x| err(&x))?;
    let plot = chart.plotting_area().get_pixel_range();
    // Pixels per σ: the smaller of the two axes' scales, so that a disk stays inside the cell.
    let scale = (f64::from(plot.0.end - plot.0.start) / (lx + 2.0 * pad))
        .min(f64::from(plot.1.end - plot.1.start) / (ly + 2.0 * pad));
    let (x, y, d, c) = (
        column(snap, "x"),
        column(snap, "y"),
        column(snap, "diameter"),
        column(snap, "component"),
    );
    let items: Vec<_> = (0..x.len())
        .filter_map(|k| {
            let (x, y, d, c) = (x[k]?, y[k]?, d[k]?, c[k]?);
            let r = ((0.5 * d * scale) as i32).max(1);
            let style = if c < 0.0 {
                RGBColor(200, 200, 200).filled()
            } else {
                Palette99::pick(c as usize).filled()
            };
            Some(Circle::new((x, y), r, style))
        })
        .collect();
    chart.draw_series(items).map_err(|x| err(&x))?;
    Ok(plot)
}

/// One run as the cross-run figures see it: its grid point and its summary values, from an
/// [`AnalysisReport`] or from summary tables ([`crate::combine`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunPoint {
    /// Packing fraction ν.
    pub packing_fraction: f64,
    /// Restitution e.
    pub restitution: f64,
    /// Summary values by name: (value, standard error).
    pub values: std::collections::HashMap<String, (Option<f64>, Option<f64>)>,
}

impl RunPoint {
    /// The value and error of `name`, if the run has a value.
    fn estimate(&self, name: &str) -> Option<(f64, Option<f64>)> {
        let (v, e) = self.values.get(name)?;
        Some(((*v)?, *e))
    }
}

/// The runs of a report as [`RunPoint`]s.
pub fn points_of_report(report: &AnalysisReport) -> Vec<RunPoint> {
    report
        .runs
        .iter()
        .map(|r| RunPoint {
            packing_fraction: r.scene.packing_fraction,
            restitution: r.scene.restitution,
            values: r
                .estimates
                .iter()
                .map(|e| (e.name.clone(), (e.value, e.error)))
                .collect(),
        })
        .collect()
}

/// The runs of one restitution e: (e, points (ν, value), their standard errors).
type ByE = (f64, Vec<(f64, f64)>, Errors);

/// Per restitution e, the points (ν, value of `name`) of the runs, sorted by ν, with their
/// standard errors.
fn by_e(runs: &[RunPoint], name: &str) -> Vec<ByE> {
    let mut es: Vec<f64> = runs.iter().map(|r| r.restitution).collect();
    es.sort_by(f64::total_cmp);
    es.dedup();
    es.into_iter()
        .map(|e| {
            let mut pts: Vec<(f64, f64, Option<f64>)> = runs
                .iter()
                .filter(|r| r.restitution == e)
                .filter_map(|r| {
                    let (v, err) = r.estimate(name)?;
                    Some((r.packing_fraction, v, err))
                })
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let errors = pts.iter().map(|p| p.2).collect();
            (e, pts.into_iter().map(|p| (p.0, p.1)).collect(), errors)
        })
        .collect()
}

/// Cross-run figures: `fig3_ratios.png`, `fig4_pressures.png`, `fig4_vcorr.png`,
/// `fig5_nc.png`, `fig1_nc_map.png`.
pub fn cross_run_figures(report: &AnalysisReport, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = figures_of_points(&points_of_report(report), dir)?;
    let curves: Vec<CorrCurve> = report
        .runs
        .iter()
        .filter_map(|r| {
            let table = r.table("force_corr")?;
            Some(CorrCurve::of_table(
                r.scene.packing_fraction,
                r.scene.restitution,
                table,
            ))
        })
        .collect::<Result<_>>()?;
    out.extend(fig5_corr(&curves, dir)?);
    Ok(out)
}

/// The force correlation C(ℓ) of one run (its `force_corr` table), for the inset of Fig. 5.
#[derive(Clone, Debug)]
pub struct CorrCurve {
    /// Packing fraction ν of the run.
    pub packing_fraction: f64,
    /// Restitution e of the run.
    pub restitution: f64,
    /// Bin centres ℓ (σ).
    pub ell: Vec<f64>,
    /// C(ℓ), normalised by ⟨|F|²⟩ (docs/observables.md).
    pub c: Vec<f64>,
}

impl CorrCurve {
    /// The curve of a run's `force_corr` table (columns `ell`, `c`; bins without a value left
    /// out), for a run at (ν, e); an error naming a missing column.
    pub fn of_table(packing_fraction: f64, restitution: f64, table: &DataFrame) -> Result<Self> {
        let (ell, c) = (
            crate::report::f64_column(table, "ell")?,
            crate::report::f64_column(table, "c")?,
        );
        let (ell, c) = ell
            .into_iter()
            .zip(c)
            .filter_map(|(l, c)| Some((l?, c?)))
            .unzip();
        Ok(CorrCurve {
            packing_fraction,
            restitution,
            ell,
            c,
        })
    }
}

/// The packing fractions of the inset of the paper's Fig. 5 (|C(ℓ)| at e = 0).
pub const FIG5_INSET_PACKING_FRACTIONS: [f64; 3] = [0.7, 0.77, 0.81];

/// How far (in ν) a run may lie from a packing fraction of the paper's inset to stand for it.
const FIG5_INSET_SLACK: f64 = 0.03;

/// `fig5_corr.png`, the inset of Fig. 5: |C(ℓ)| on a log scale at the smallest restitution of
/// `curves` (the paper: e = 0) for the packing fractions nearest to
/// [`FIG5_INSET_PACKING_FRACTIONS`] (each within 0.03, each used once). Replicas of one
/// (ν, e) with the same bins are averaged (C, then |C|). Nothing is written without a curve.
pub fn fig5_corr(curves: &[CorrCurve], dir: &Path) -> Result<Option<PathBuf>> {
    let Some((e_min, lines)) = fig5_inset_lines(curves) else {
        return Ok(None);
    };
    let p = dir.join("fig5_corr.png");
    let title = format!("Fig. 5 inset: force correlation |C(ℓ)| at e = {e_min}");
    Ok(line_chart(&p, &title, "ℓ (σ)", "|C(ℓ)| / ⟨|F|²⟩", &lines, true, false)?.then_some(p))
}

/// The restitution and the lines of [`fig5_corr`]; None without a curve.
fn fig5_inset_lines(curves: &[CorrCurve]) -> Option<(f64, Vec<Line>)> {
    let e_min = curves
        .iter()
        .map(|c| c.restitution)
        .min_by(f64::total_cmp)?;
    let mut nus: Vec<f64> = curves
        .iter()
        .filter(|c| c.restitution == e_min)
        .map(|c| c.packing_fraction)
        .collect();
    nus.sort_by(f64::total_cmp);
    nus.dedup();
    let mut chosen: Vec<f64> = Vec::new();
    for target in FIG5_INSET_PACKING_FRACTIONS {
        let best = nus
            .iter()
            .copied()
            .filter(|nu| !chosen.contains(nu) && (nu - target).abs() <= FIG5_INSET_SLACK)
            .min_by(|a, b| (a - target).abs().total_cmp(&(b - target).abs()));
        chosen.extend(best);
    }
    let mut lines: Vec<Line> = Vec::new();
    for nu in chosen {
        let reps: Vec<&CorrCurve> = curves
            .iter()
            .filter(|c| c.restitution == e_min && c.packing_fraction == nu)
            .collect();
        let first = reps[0];
        let same: Vec<&CorrCurve> = reps
            .iter()
            .copied()
            .filter(|c| c.ell == first.ell)
            .collect();
        let k = same.len() as f64;
        let points: Vec<(f64, f64)> = first
            .ell
            .iter()
            .enumerate()
            .map(|(i, &l)| (l, (same.iter().map(|c| c.c[i]).sum::<f64>() / k).abs()))
            .filter(|p| p.1 > 0.0 && p.1.is_finite())
            .collect();
        // The realised ν of a run is the nominal one to rounding (0.6999999999999997).
        let shown = format!("{nu:.3}");
        let shown = shown.trim_end_matches('0').trim_end_matches('.');
        lines.push((
            format!(
                "ν = {shown}{}",
                if same.len() > 1 {
                    format!(" ({} runs)", same.len())
                } else {
                    String::new()
                }
            ),
            points,
        ));
    }
    (!lines.is_empty()).then_some((e_min, lines))
}

/// [`cross_run_figures`] of runs given as [`RunPoint`]s (e.g. read back from summary tables).
pub fn figures_of_points(report: &[RunPoint], dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let (mut lines, mut errors): (Vec<Line>, Vec<Errors>) = (Vec::new(), Vec::new());
    for (e, pts, err) in by_e(report, names::P_S_OVER_P_BC) {
        lines.push((format!("p^s/p^bc, e = {e}"), pts));
        errors.push(err);
    }
    for (e, pts, err) in by_e(report, names::S_S_OVER_S_BC) {
        lines.push((format!("s^s/s^bc, e = {e}"), pts));
        errors.push(err);
    }
    let p = dir.join("fig3_ratios.png");
    if chart_with_errors(
        &p,
        &Axes {
            title: "Fig. 3: static over collisional stress",
            xlabel: "packing fraction ν",
            ylabel: "ratio",
            // From ≈ 1 in collisional flow to ≫ 100 near jamming.
            log_y: true,
            points: true,
        },
        &lines,
        &errors,
    )? {
        out.push(p);
    }
    let (mut lines, mut errors): (Vec<Line>, Vec<Errors>) = (Vec::new(), Vec::new());
    for (name, label) in [
        (names::P_S_OVER_P_STAR, "p^s/p*"),
        (names::P_BC_OVER_P_STAR, "p^bc/p*"),
        (names::P_KT_OVER_P_STAR, "p^kt/p*"),
    ] {
        for (e, pts, err) in by_e(report, name) {
            lines.push((format!("{label}, e = {e}"), pts));
            errors.push(err);
        }
    }
    let p = dir.join("fig4_pressures.png");
    if chart_with_errors(
        &p,
        &Axes {
            title: "Fig. 4: pressures over p*",
            xlabel: "packing fraction ν",
            ylabel: "p / p*",
            log_y: true,
            points: true,
        },
        &lines,
        &errors,
    )? {
        out.push(p);
    }
    let (lines, errors): (Vec<Line>, Vec<Errors>) = by_e(report, names::VCORR)
        .into_iter()
        .map(|(e, pts, err)| ((format!("e = {e}"), pts), err))
        .unzip();
    let p = dir.join("fig4_vcorr.png");
    if chart_with_errors(
        &p,
        &Axes {
            title: "Fig. 4 insets: ⟨δv₁δv₂⟩/δv²",
            xlabel: "packing fraction ν",
            ylabel: "velocity correlation",
            log_y: false,
            points: true,
        },
        &lines,
        &errors,
    )? {
        out.push(p);
    }
    let (lines, errors): (Vec<Line>, Vec<Errors>) = by_e(report, crate::report::N_C)
        .into_iter()
        .map(|(e, pts, err)| ((format!("e = {e}"), pts), err))
        .unzip();
    let p = dir.join("fig5_nc.png");
    if chart_with_errors(
        &p,
        &Axes {
            title: "Fig. 5: cluster size N_c",
            xlabel: "packing fraction ν",
            ylabel: "N_c",
            log_y: false,
            points: true,
        },
        &lines,
        &errors,
    )? {
        out.push(p);
    }
    let p = dir.join("fig1_nc_map.png");
    if nc_map(&p, report)? {
        out.push(p);
    }
    Ok(out)
}

/// Band boundaries for a colour map of values in `[lo, hi]` (lo > 0): the "nice" numbers
/// 1, 1.5, 2, 3, 5, 7 × 10^k inside the range, or six equal bands when that gives fewer
/// than three boundaries.
pub fn contour_levels(lo: f64, hi: f64) -> Vec<f64> {
    let mut levels = Vec::new();
    if lo > 0.0 && hi > lo {
        let mut decade = 10f64.powf(lo.log10().floor());
        while decade <= hi {
            for m in [1.0, 1.5, 2.0, 3.0, 5.0, 7.0] {
                let v = m * decade;
                if v > lo && v < hi {
                    levels.push(v);
                }
            }
            decade *= 10.0;
        }
    }
    if levels.len() < 3 && hi > lo {
        levels = (1..6)
            .map(|k| lo + (hi - lo) * f64::from(k) / 6.0)
            .collect();
    }
    levels
}

/// Three significant digits, without a trailing exponent for the usual N_c range.
fn sig3(v: f64) -> String {
    let digits = if v.abs() >= 100.0 {
        0
    } else if v.abs() >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$}")
}

/// Inverse-distance-weighted (power 2) interpolation of `pts` (x, y, value) at (x, y), in
/// coordinates scaled by `(sx, sy)`; exact at the data points.
pub fn idw(pts: &[(f64, f64, f64)], x: f64, y: f64, sx: f64, sy: f64) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for &(px, py, v) in pts {
        let d2 = ((x - px) / sx).powi(2) + ((y - py) / sy).powi(2);
        if d2 < 1e-24 {
            return v;
        }
        num += v / d2;
        den += 1.0 / d2;
    }
    num / den
}

/// Convex hull (counter-clockwise, Andrew's monotone chain) of points given as (x, y).
fn convex_hull(mut p: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h: Vec<(f64, f64)> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = h.len();
        let it: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in it {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// Whether (x, y) lies in the convex polygon `hull` (counter-clockwise), with a relative
/// tolerance; a degenerate hull (fewer than 3 corners, collinear data) contains everything.
fn in_hull(hull: &[(f64, f64)], x: f64, y: f64, sx: f64, sy: f64) -> bool {
    if hull.len() < 3 {
        return true;
    }
    (0..hull.len()).all(|k| {
        let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
        ((b.0 - a.0) / sx) * ((y - a.1) / sy) - ((b.1 - a.1) / sy) * ((x - a.0) / sx) >= -1e-9
    })
}

/// Colour of band `k` of `n` (blue → green → yellow → red).
fn band_colour(k: usize, n: usize) -> RGBColor {
    let t = if n > 1 {
        k as f64 / (n - 1) as f64
    } else {
        0.5
    };
    let stops = [
        (0.0, (49.0, 54.0, 149.0)),
        (0.25, (69.0, 117.0, 180.0)),
        (0.5, (171.0, 221.0, 164.0)),
        (0.75, (253.0, 174.0, 97.0)),
        (1.0, (215.0, 48.0, 39.0)),
    ];
    let i = stops
        .iter()
        .rposition(|s| s.0 <= t)
        .unwrap_or(0)
        .min(stops.len() - 2);
    let (t0, c0) = stops[i];
    let (t1, c1) = stops[i + 1];
    let u = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    let mix = |a: f64, b: f64| (a + (b - a) * u).round() as u8;
    RGBColor(mix(c0.0, c1.0), mix(c0.1, c1.1), mix(c0.2, c1.2))
}

/// Pixels a value label of Fig. 1 takes horizontally (four characters of 14 px DejaVu Sans).
const LABEL_WIDTH: i32 = 36;

/// Fig. 1: filled contours of N_c over (ν, 1 − e), interpolated on a grid by inverse-distance
/// weighting of log N_c (axes scaled to the data range) inside the convex hull of the runs,
/// with band boundaries drawn as contour lines, the runs overlaid as labelled points and a
/// colour bar. With a single run only the point is drawn.
fn nc_map(path: &Path, runs: &[RunPoint]) -> Result<bool> {
    register_font();
    let pts: Vec<(f64, f64, f64)> = runs
        .iter()
        .filter_map(|r| {
            let (v, _) = r.estimate(crate::report::N_C)?;
            (v > 0.0).then_some((r.packing_fraction, 1.0 - r.restitution, v))
        })
        .collect();
    if pts.is_empty() {
        return Ok(false);
    }
    png(path, SIZE, |root| {
        draw_nc_map(root, &pts).map_err(fig_err(path))?;
        Ok(true)
    })
}

/// Draws Fig. 1 ([`nc_map`]) of the points (ν, 1 − e, N_c > 0) on `root`.
fn draw_nc_map<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    pts: &[(f64, f64, f64)],
) -> std::result::Result<Drawn, String> {
    register_font();
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let (mut c0, mut c1) = (f64::MAX, f64::MIN);
    for &(x, y, c) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
        c0 = c0.min(c);
        c1 = c1.max(c);
    }
    let (px, py) = (((x1 - x0) * 0.08).max(0.01), ((y1 - y0) * 0.08).max(0.02));
    let (sx, sy) = ((x1 - x0).max(0.01), (y1 - y0).max(0.02));
    let levels = contour_levels(c0, c1);
    let nb = levels.len() + 1;
    let band = |v: f64| levels.iter().filter(|&&l| v >= l).count();
    let hull = convex_hull(pts.iter().map(|p| (p.0, p.1)).collect());
    let log_pts: Vec<(f64, f64, f64)> = pts.iter().map(|&(x, y, c)| (x, y, c.ln())).collect();

    {
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let (left, right) = root.split_horizontally(SIZE.0 - 120);
        let mut chart = ChartBuilder::on(&left)
            .caption(
                "Fig. 1: contours of N_c over (ν, 1 − e) (IDW of log N_c; points: runs)",
                ("sans-serif", 18),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
            .map_err(|x| e(&x))?;
        let (x_labels, y_labels) = (
            std::cell::RefCell::new(Vec::new()),
            std::cell::RefCell::new(Vec::new()),
        );
        let (xspan, yspan) = (x1 - x0 + 2.0 * px, y1 - y0 + 2.0 * py);
        let fx = |v: &f64| {
            let l = tick_label(*v, xspan);
            x_labels.borrow_mut().push(l.clone());
            l
        };
        let fy = |v: &f64| {
            let l = tick_label(*v, yspan);
            y_labels.borrow_mut().push(l.clone());
            l
        };
        chart
            .configure_mesh()
            .x_desc("packing fraction ν")
            .y_desc("1 − e")
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|x| e(&x))?;
        let plot = chart.plotting_area().get_pixel_range();
        if pts.len() >= 2 && !levels.is_empty() {
            let (gx, gy) = (160usize, 110usize);
            let (hx, hy) = ((x1 - x0) / gx as f64, (y1 - y0) / gy as f64);
            let (hx, hy) = (hx.max(1e-6), hy.max(1e-6));
            let cell = |i: usize, j: usize| -> Option<usize> {
                let (x, y) = (x0 + (i as f64 + 0.5) * hx, y0 + (j as f64 + 0.5) * hy);
                in_hull(&hull, x, y, sx, sy).then(|| band(idw(&log_pts, x, y, sx, sy).exp()))
            };
            let grid: Vec<Vec<Option<usize>>> = (0..gx)
                .map(|i| (0..gy).map(|j| cell(i, j)).collect())
                .collect();
            let mut rects = Vec::new();
            let mut edges = Vec::new();
            for i in 0..gx {
                for j in 0..gy {
                    let Some(b) = grid[i][j] else { continue };
                    let (xa, ya) = (x0 + i as f64 * hx, y0 + j as f64 * hy);
                    rects.push(Rectangle::new(
                        [(xa, ya), (xa + hx, ya + hy)],
                        band_colour(b, nb).filled(),
                    ));
                    if i + 1 < gx && grid[i + 1][j].is_some_and(|o| o != b) {
                        edges.push(vec![(xa + hx, ya), (xa + hx, ya + hy)]);
                    }
                    if j + 1 < gy && grid[i][j + 1].is_some_and(|o| o != b) {
                        edges.push(vec![(xa, ya + hy), (xa + hx, ya + hy)]);
                    }
                }
            }
            chart.draw_series(rects).map_err(|x| e(&x))?;
            chart
                .draw_series(
                    edges
                        .into_iter()
                        .map(|seg| PathElement::new(seg, BLACK.stroke_width(1))),
                )
                .map_err(|x| e(&x))?;
        }
        chart
            .draw_series(
                pts.iter()
                    .map(|&(x, y, c)| Circle::new((x, y), 6, band_colour(band(c), nb).filled())),
            )
            .map_err(|x| e(&x))?;
        chart
            .draw_series(
                pts.iter()
                    .map(|&(x, y, _)| Circle::new((x, y), 6, BLACK.stroke_width(2))),
            )
            .map_err(|x| e(&x))?;
        // Value labels, largest N_c first, skipping a point whose label would overlap one
        // already drawn (dense grids near jamming put runs a few pixels apart; the colour
        // still tells the band).
        let mut by_value: Vec<(f64, f64, f64)> = pts.to_vec();
        by_value.sort_by(|a, b| b.2.total_cmp(&a.2));
        let mut placed: Vec<(i32, i32)> = Vec::new();
        let labelled: Vec<(f64, f64, f64)> = by_value
            .into_iter()
            .filter(|&(x, y, _)| {
                let (px, py) = chart.backend_coord(&(x, y));
                let clear = placed
                    .iter()
                    .all(|&(qx, qy)| (px - qx).abs() >= LABEL_WIDTH || (py - qy).abs() >= 16);
                if clear {
                    placed.push((px, py));
                }
                clear
            })
            .collect();
        chart
            .draw_series(labelled.iter().map(|&(x, y, c)| {
                EmptyElement::at((x, y))
                    + Text::new(sig3(c), (8, -18), ("sans-serif", 14).into_font())
            }))
            .map_err(|x| e(&x))?;
        // Colour bar: one box per band with its range.
        let bar = right.margin(60, 60, 10, 10);
        let (_, bh) = bar.dim_in_pixel();
        let step = (bh as i32 / nb as i32).max(12);
        for k in 0..nb {
            let top = (bh as i32) - (k as i32 + 1) * step;
            bar.draw(&Rectangle::new(
                [(0, top), (24, top + step)],
                band_colour(k, nb).filled(),
            ))
            .map_err(|x| e(&x))?;
            let label = match (k.checked_sub(1).map(|i| levels[i]), levels.get(k)) {
                (None, Some(h)) => format!("< {}", sig3(*h)),
                (Some(l), Some(h)) => format!("{}–{}", sig3(l), sig3(*h)),
                (Some(l), None) => format!("≥ {}", sig3(l)),
                (None, None) => "all".to_owned(),
            };
            bar.draw(&Text::new(
                label,
                (30, top + step / 2 - 7),
                ("sans-serif", 13).into_font(),
            ))
            .map_err(|x| e(&x))?;
        }
        right
            .draw(&Text::new("N_c", (10, 30), ("sans-serif", 16).into_font()))
            .map_err(|x| e(&x))?;
        Ok(Drawn {
            plot,
            legend: right.get_pixel_range(),
            x_labels: x_labels.into_inner(),
            y_labels: y_labels.into_inner(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contour_levels_are_nice_numbers_inside_the_range() {
        assert_eq!(
            contour_levels(1.8, 40.0),
            vec![2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0]
        );
        // A narrow range: six equal bands.
        let l = contour_levels(2.0, 2.6);
        assert_eq!(l.len(), 5);
        assert!((l[0] - 2.1).abs() < 1e-12 && (l[4] - 2.5).abs() < 1e-12);
        assert!(contour_levels(2.0, 2.0).is_empty());
    }

    #[test]
    fn inverse_distance_weighting_is_exact_at_the_data_and_bounded_between() {
        let pts = [
            (0.5, 0.0, 2.0),
            (0.8, 0.0, 40.0),
            (0.5, 1.0, 4.0),
            (0.8, 1.0, 100.0),
        ];
        for &(x, y, v) in &pts {
            assert_eq!(idw(&pts, x, y, 0.3, 1.0), v);
        }
        let mid = idw(&pts, 0.65, 0.5, 0.3, 1.0);
        // Equidistant from all four: their mean.
        assert!((mid - 36.5).abs() < 1e-12, "{mid}");
    }

    #[test]
    fn hull_contains_its_inside_only() {
        let h = convex_hull(vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
        ]);
        assert_eq!(h.len(), 4);
        assert!(in_hull(&h, 0.5, 0.5, 1.0, 1.0));
        assert!(in_hull(&h, 1.0, 0.5, 1.0, 1.0));
        assert!(!in_hull(&h, 1.1, 0.5, 1.0, 1.0));
    }
}

#[cfg(test)]
mod figure_checks {
    //! Every line-figure kind drawn on synthetic data into a buffer: no pixel of a series colour
    //! outside the plot rectangle (plotters' wide lines escaped it: issue #549), and at least
    //! three distinct tick labels on each axis, at any range — wild oscillations, a constant with
    //! 10⁻¹² noise, many decades on a log axis, a single point.
    use super::*;

    fn check(name: &str, lines: &[Line], errors: &[Errors], log_y: bool, points: bool) {
        let (w, h) = SIZE;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        let drawn = {
            let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
            let axes = Axes {
                title: name,
                xlabel: "x",
                ylabel: "y",
                log_y,
                points,
            };
            let d = draw_lines(&root, &axes, lines, errors).unwrap().unwrap();
            root.present().unwrap();
            d
        };
        let colours: Vec<(u8, u8, u8)> = (0..lines.len())
            .map(|k| Palette99::pick(k).to_rgba().rgb())
            .collect();
        let (xr, yr) = &drawn.plot;
        let (lx, ly) = &drawn.legend;
        assert!(
            lx.start >= xr.end,
            "{name}: the legend {lx:?} overlaps the plot {xr:?}"
        );
        let mut outside = 0;
        for py in 0..h as i32 {
            for px in 0..w as i32 {
                if (xr.contains(&px) && yr.contains(&py)) || (lx.contains(&px) && ly.contains(&py))
                {
                    continue;
                }
                let i = ((py as u32 * w + px as u32) * 3) as usize;
                let c = (buf[i], buf[i + 1], buf[i + 2]);
                if colours.contains(&c) {
                    outside += 1;
                }
            }
        }
        assert_eq!(
            outside, 0,
            "{name}: {outside} series pixels outside the plot"
        );
        for (axis, labels) in [("x", &drawn.x_labels), ("y", &drawn.y_labels)] {
            let mut distinct = labels.clone();
            distinct.sort();
            distinct.dedup();
            assert!(
                distinct.len() >= 3,
                "{name}: {axis} ticks {labels:?} (fewer than three distinct labels)"
            );
            for l in labels {
                assert!(l.len() <= 9, "{name}: {axis} tick label {l:?} too long");
            }
        }
    }

    fn series(n: usize, f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
        (0..n)
            .map(|k| {
                let x = 0.5 + 1.5 * k as f64 / (n - 1) as f64;
                (x, f(x))
            })
            .collect()
    }

    #[test]
    fn line_figures_stay_in_their_plot_and_have_legible_ticks() {
        // The time series: wild oscillations and spikes, three lines.
        // Random values, so that neighbouring segments meet at acute angles (where the joins
        // of wide lines overshoot).
        let mut rng = crate::synthetic::Rng::new(7);
        let random: Vec<f64> = (0..1500).map(|_| 200.0 * rng.uniform().powi(4)).collect();
        let spikes: Vec<Line> = vec![
            (
                "a".into(),
                series(1500, |x| {
                    random[((x - 0.5) / 1.5 * 1499.0).round() as usize]
                }),
            ),
            ("b".into(), series(1500, |x| 2.0 + (50.0 * x).cos())),
            ("c".into(), series(1500, |_| 0.0)),
        ];
        check("spikes", &spikes, &[], false, false);
        // A constant with 10⁻¹² noise (fig. 4's velocity correlation of one run).
        let flat: Vec<Line> = vec![("v".into(), series(5, |x| 0.19128 + 1e-12 * (7.0 * x).sin()))];
        check("near-constant", &flat, &[], false, true);
        // Many decades on a log axis (temperature and C(ℓ)), with non-positive values dropped.
        let decades: Vec<Line> = vec![
            ("up".into(), series(300, |x| 10f64.powf(4.0 * x - 3.0))),
            (
                "down".into(),
                series(300, |x| 1e-5 * (1.0 + (9.0 * x).sin())),
            ),
        ];
        check("decades", &decades, &[], true, true);
        // A single point per series (one run in a cross-run figure), on both kinds of axis.
        let single: Vec<Line> = vec![
            ("one".into(), vec![(0.8, 42.0)]),
            ("two".into(), vec![(0.8, 3.0)]),
        ];
        check("single point", &single, &[], false, true);
        check("single point, log", &single, &[], true, true);
        // Error bars, some larger than the values (on a log axis the lower end falls below
        // zero), on a cross-run figure's few points.
        let runs: Vec<Line> = vec![
            ("e = 0".into(), vec![(0.6, 2.0), (0.7, 5.0), (0.8, 40.0)]),
            ("e = 0.9".into(), vec![(0.6, 1.0), (0.7, 1.5), (0.8, 3.0)]),
        ];
        let errors: Vec<Errors> = vec![
            vec![Some(0.5), None, Some(30.0)],
            vec![Some(2.0), Some(0.1), Some(0.2)],
        ];
        check("error bars", &runs, &errors, false, true);
        check("error bars, log", &runs, &errors, true, true);
    }

    /// Pixels of any of `colours` in `buf` (`w` wide) outside all of the pixel rectangles
    /// `inside`.
    fn stray_pixels(
        buf: &[u8],
        (w, h): (u32, u32),
        colours: &[(u8, u8, u8)],
        inside: &[&(std::ops::Range<i32>, std::ops::Range<i32>)],
    ) -> usize {
        let mut n = 0;
        for py in 0..h as i32 {
            for px in 0..w as i32 {
                if inside
                    .iter()
                    .any(|(xr, yr)| xr.contains(&px) && yr.contains(&py))
                {
                    continue;
                }
                let i = ((py as u32 * w + px as u32) * 3) as usize;
                if colours.contains(&(buf[i], buf[i + 1], buf[i + 2])) {
                    n += 1;
                }
            }
        }
        n
    }

    /// The network snapshot: grains touching every side of the cell (and the largest one in a
    /// corner) are drawn whole inside the plot, none over the caption, in cells of either aspect.
    #[test]
    fn network_disks_stay_below_the_caption_and_inside_the_image() {
        for (lx, ly) in [(30.0, 30.0), (60.0, 20.0), (20.0, 50.0)] {
            let mut rng = crate::synthetic::Rng::new(3);
            let (mut x, mut y, mut d, mut c) = (vec![], vec![], vec![], vec![]);
            for k in 0..400 {
                x.push(lx * rng.uniform());
                y.push(ly * rng.uniform());
                d.push(if k % 2 == 0 { 1.0 } else { 1.4 });
                c.push(f64::from(k % 7));
            }
            // On the edges and corners of the cell.
            for (px, py) in [(0.0, 0.0), (lx, ly), (0.0, ly), (lx, 0.0), (0.5 * lx, ly)] {
                x.push(px);
                y.push(py);
                d.push(1.4);
                c.push(1.0);
            }
            let n = x.len();
            let snap = DataFrame::new(
                n,
                vec![
                    polars::prelude::Column::new("x".into(), x),
                    polars::prelude::Column::new("y".into(), y),
                    polars::prelude::Column::new("diameter".into(), d),
                    polars::prelude::Column::new("component".into(), c),
                    polars::prelude::Column::new("window_steps".into(), vec![10u64; n]),
                    polars::prelude::Column::new("step".into(), vec![500u64; n]),
                ],
            )
            .unwrap();
            let size = network_size(lx, ly);
            let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
            let plot = {
                let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
                let plot = draw_network(&root, "check", (lx, ly), 1.4, &snap).unwrap();
                root.present().unwrap();
                plot
            };
            let colours: Vec<(u8, u8, u8)> =
                (0..7).map(|k| Palette99::pick(k).to_rgba().rgb()).collect();
            let stray = stray_pixels(&buf, size, &colours, &[&plot]);
            assert_eq!(stray, 0, "{lx}×{ly}: {stray} disk pixels outside the plot");
            assert!(
                plot.1.start >= 20,
                "{lx}×{ly}: the plot {plot:?} reaches the caption"
            );
        }
    }

    /// Fig. 1: bands and points inside the plot, the colour bar beside it, legible ticks, for a
    /// grid of runs and for the narrow ranges of two runs.
    #[test]
    fn nc_map_stays_in_its_plot_and_has_legible_ticks() {
        let grid: Vec<(f64, f64, f64)> = [0.6, 0.7, 0.78, 0.8, 0.82]
            .iter()
            .flat_map(|&nu| {
                [0.08, 0.5, 1.0]
                    .into_iter()
                    .map(move |y| (nu, y, 2.0 + 300.0 * (nu - 0.6f64).powi(2) * (1.0 + y)))
            })
            .collect();
        let two = vec![(0.8, 0.5, 4.0), (0.8001, 0.5, 40.0)];
        for (name, pts) in [("grid", grid), ("two runs", two)] {
            let mut buf = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
            let drawn = {
                let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
                let d = draw_nc_map(&root, &pts).unwrap();
                root.present().unwrap();
                d
            };
            let c1 = pts.iter().map(|p| p.2).fold(f64::MIN, f64::max);
            let c0 = pts.iter().map(|p| p.2).fold(f64::MAX, f64::min);
            let nb = contour_levels(c0, c1).len() + 1;
            let colours: Vec<(u8, u8, u8)> = (0..nb)
                .map(|k| {
                    let RGBColor(r, g, b) = band_colour(k, nb);
                    (r, g, b)
                })
                .collect();
            let stray = stray_pixels(&buf, SIZE, &colours, &[&drawn.plot, &drawn.legend]);
            assert_eq!(
                stray, 0,
                "{name}: {stray} band pixels outside the plot and bar"
            );
            assert!(
                drawn.legend.0.start >= drawn.plot.0.end,
                "{name}: bar over the plot"
            );
            for (axis, labels) in [("x", &drawn.x_labels), ("y", &drawn.y_labels)] {
                let mut distinct = labels.clone();
                distinct.sort();
                distinct.dedup();
                assert!(distinct.len() >= 3, "{name}: {axis} ticks {labels:?}");
            }
        }
    }

    #[test]
    fn tick_labels_resolve_their_axis() {
        assert_eq!(tick_label(0.19128, 1e-3), "0.1913");
        assert_eq!(tick_label(200.0, 200.0), "200");
        assert_eq!(tick_label(0.0, 5.0), "0");
        assert_eq!(log_tick_label(-5.0), "1.0e-5");
        assert_eq!(log_tick_label(1.0), "10");
        assert_eq!(log_tick_label(0.5), "3.16");
        assert_eq!(log_tick_label(-1.0), "0.1");
    }

    #[test]
    fn fig5_inset_takes_the_paper_packing_fractions_at_the_smallest_e() {
        let curve = |nu: f64, e: f64, c: [f64; 3]| CorrCurve {
            packing_fraction: nu,
            restitution: e,
            ell: vec![1.0, 2.0, 3.0],
            c: c.to_vec(),
        };
        let curves = [
            curve(0.6, 0.0, [1.0, 0.5, 0.2]),
            curve(0.6999999999999997, 0.0, [1.0, 0.5, 0.2]),
            curve(0.78, 0.0, [1.0, -0.4, 0.3]),
            curve(0.78, 0.0, [1.0, -0.6, 0.0]),
            curve(0.81, 0.0, [1.0, 0.7, 0.6]),
            curve(0.7, 0.5, [1.0, 0.1, 0.0]),
        ];
        let (e, lines) = fig5_inset_lines(&curves).unwrap();
        assert_eq!(e, 0.0);
        let labels: Vec<&str> = lines.iter().map(|l| l.0.as_str()).collect();
        // 0.6 is not near any of 0.7, 0.77, 0.81; 0.78 stands for 0.77 (two replicas).
        assert_eq!(labels, ["ν = 0.7", "ν = 0.78 (2 runs)", "ν = 0.81"]);
        // Replicas averaged before |·|: C(2) = −0.5 → 0.5; C(3) = 0.15.
        assert_eq!(lines[1].1, [(1.0, 1.0), (2.0, 0.5), (3.0, 0.15)]);
        // No run near the paper's packing fractions: no inset.
        assert!(fig5_inset_lines(&[curve(0.3, 0.0, [1.0, 0.5, 0.2])]).is_none());
        let dir = tempfile::tempdir().unwrap();
        let p = fig5_corr(&curves, dir.path()).unwrap().unwrap();
        assert!(p.exists());
    }
}
