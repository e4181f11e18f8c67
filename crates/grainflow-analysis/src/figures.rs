//! PNG figures drawn in Rust with plotters (bitmap backend, DejaVu Sans embedded, so no
//! system font is needed): per run the time series, C(ℓ) on a log scale and the contact-network
//! snapshot (paper Fig. 2); across runs Figs. 3, 4, 5 and the N_c map of Fig. 1.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;
use polars::prelude::DataFrame;

use crate::error::{AnalysisError, Result};
use crate::report::AnalysisReport;
use crate::run::RunResult;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn font() {
    REGISTER.call_once(|| {
        // The font is embedded and valid; a failure would only lose the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const SIZE: (u32, u32) = (900, 600);

fn fig_err(path: &Path) -> impl Fn(String) -> AnalysisError + '_ {
    move |what| AnalysisError::Figure {
        path: path.to_owned(),
        what,
    }
}

/// A named series of points.
pub type Line = (String, Vec<(f64, f64)>);

fn bounds(lines: &[Line], log_y: bool) -> Option<((f64, f64), (f64, f64))> {
    let pts: Vec<(f64, f64)> = lines
        .iter()
        .flat_map(|l| l.1.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_y || *y > 0.0))
        .collect();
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
    if x1 <= x0 {
        x0 -= 0.5;
        x1 += 0.5;
    }
    if log_y {
        y0 *= 0.8;
        y1 *= 1.25;
        if y1 <= y0 {
            y1 = y0 * 10.0;
        }
    } else {
        let pad = ((y1 - y0) * 0.05).max(1e-12 * y1.abs().max(1.0));
        y0 -= pad;
        y1 += pad;
    }
    Some(((x0, x1), (y0, y1)))
}

/// Draws lines (with markers when `points`) into a PNG; nothing is drawn for empty data.
pub fn line_chart(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    lines: &[Line],
    log_y: bool,
    points: bool,
) -> Result<bool> {
    font();
    let Some(((x0, x1), (y0, y1))) = bounds(lines, log_y) else {
        return Ok(false);
    };
    let e = fig_err(path);
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let mut b = ChartBuilder::on(&root);
    b.caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(xlabel)
                .y_desc(ylabel)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|x| e(x.to_string()))?;
            for (k, (name, pts)) in lines.iter().enumerate() {
                let color = Palette99::pick(k).to_rgba();
                let pts: Vec<(f64, f64)> = pts
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_y || *y > 0.0))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                    .map_err(|x| e(x.to_string()))?
                    .label(name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                if points {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                        .map_err(|x| e(x.to_string()))?;
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(|x| e(x.to_string()))?;
        }};
    }
    if log_y {
        draw!(
            b.build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(|x| e(x.to_string()))?
        );
    } else {
        draw!(
            b.build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|x| e(x.to_string()))?
        );
    }
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(true)
}

fn column(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
    df.column(name)
        .ok()
        .and_then(|c| c.cast(&polars::prelude::DataType::Float64).ok())
        .and_then(|c| c.f64().ok().map(|v| v.iter().collect()))
        .unwrap_or_default()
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
    let xlabel = if sheared { "strain γ̇t" } else { "time" };
    let p = dir.join("timeseries.png");
    let lines: Vec<Line> = [
        ("p_s", "p^s static"),
        ("p_bc", "p^bc collisional"),
        ("p_k", "p^k kinetic"),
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
        ("δv² (σ²/t²)".to_owned(), xy(ts, xname, "dv2")),
        ("ω (1/t)".to_owned(), xy(ts, xname, "omega")),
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
            run.value("mean_l")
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

fn network_png(path: &Path, run: &RunResult, snap: &DataFrame) -> Result<()> {
    font();
    let e = fig_err(path);
    let (lx, ly) = (run.scene.box_x, run.scene.box_y);
    let w = 900u32;
    let h = ((f64::from(w) * ly / lx) as u32).clamp(200, 1800) + 40;
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let window = column(snap, "window_steps")
        .first()
        .copied()
        .flatten()
        .unwrap_or(0.0);
    let step = column(snap, "step")
        .first()
        .copied()
        .flatten()
        .unwrap_or(0.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: contact networks over {window} steps ending at step {step} (grey: no contact)",
                run.name
            ),
            ("sans-serif", 18),
        )
        .margin(5)
        .build_cartesian_2d(0.0..lx, 0.0..ly)
        .map_err(|x| e(x.to_string()))?;
    let scale = f64::from(w - 10) / lx;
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
    chart.draw_series(items).map_err(|x| e(x.to_string()))?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}

/// Groups runs by restitution: (e, [(ν, value, run index)]).
fn by_e(report: &AnalysisReport, name: &str) -> Vec<(f64, Vec<(f64, f64)>)> {
    let mut es: Vec<f64> = report.runs.iter().map(|r| r.scene.restitution).collect();
    es.sort_by(f64::total_cmp);
    es.dedup();
    es.into_iter()
        .map(|e| {
            let mut pts: Vec<(f64, f64)> = report
                .runs
                .iter()
                .filter(|r| r.scene.restitution == e)
                .filter_map(|r| Some((r.scene.packing_fraction, r.value(name)?)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (e, pts)
        })
        .collect()
}

/// Cross-run figures: `fig3_ratios.png`, `fig4_pressures.png`, `fig4_vcorr.png`,
/// `fig5_nc.png`, `fig1_nc_map.png`.
pub fn cross_run_figures(report: &AnalysisReport, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut lines: Vec<Line> = Vec::new();
    for (e, pts) in by_e(report, "p_s_over_p_bc") {
        lines.push((format!("p^s/p^bc, e = {e}"), pts));
    }
    for (e, pts) in by_e(report, "s_s_over_s_bc") {
        lines.push((format!("s^s/s^bc, e = {e}"), pts));
    }
    let p = dir.join("fig3_ratios.png");
    if line_chart(
        &p,
        "Fig. 3: static over collisional stress",
        "packing fraction ν",
        "ratio",
        &lines,
        false,
        true,
    )? {
        out.push(p);
    }
    let mut lines: Vec<Line> = Vec::new();
    for (name, label) in [
        ("p_s_over_p_star", "p^s/p*"),
        ("p_bc_over_p_star", "p^bc/p*"),
        ("p_kt_over_p_star", "p^kt/p*"),
    ] {
        for (e, pts) in by_e(report, name) {
            lines.push((format!("{label}, e = {e}"), pts));
        }
    }
    let p = dir.join("fig4_pressures.png");
    if line_chart(
        &p,
        "Fig. 4: pressures over p*",
        "packing fraction ν",
        "p / p*",
        &lines,
        true,
        true,
    )? {
        out.push(p);
    }
    let lines: Vec<Line> = by_e(report, "vcorr")
        .into_iter()
        .map(|(e, pts)| (format!("e = {e}"), pts))
        .collect();
    let p = dir.join("fig4_vcorr.png");
    if line_chart(
        &p,
        "Fig. 4 insets: ⟨δv₁δv₂⟩/δv²",
        "packing fraction ν",
        "velocity correlation",
        &lines,
        false,
        true,
    )? {
        out.push(p);
    }
    let lines: Vec<Line> = by_e(report, "n_c")
        .into_iter()
        .map(|(e, pts)| (format!("e = {e}"), pts))
        .collect();
    let p = dir.join("fig5_nc.png");
    if line_chart(
        &p,
        "Fig. 5: cluster size N_c",
        "packing fraction ν",
        "N_c",
        &lines,
        false,
        true,
    )? {
        out.push(p);
    }
    let p = dir.join("fig1_nc_map.png");
    if nc_map(&p, report)? {
        out.push(p);
    }
    Ok(out)
}

/// N_c over (ν, 1 − e): one colour-coded cell per run (a map of the measured points, not
/// interpolated isolines).
fn nc_map(path: &Path, report: &AnalysisReport) -> Result<bool> {
    font();
    let pts: Vec<(f64, f64, f64)> = report
        .runs
        .iter()
        .filter_map(|r| {
            Some((
                r.scene.packing_fraction,
                1.0 - r.scene.restitution,
                r.value("n_c")?,
            ))
        })
        .collect();
    if pts.is_empty() {
        return Ok(false);
    }
    let e = fig_err(path);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let (mut c0, mut c1) = (f64::MAX, f64::MIN);
    for &(x, y, c) in &pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
        c0 = c0.min(c);
        c1 = c1.max(c);
    }
    let (px, py) = (((x1 - x0) * 0.1).max(0.01), ((y1 - y0) * 0.1).max(0.02));
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Fig. 1: N_c over (ν, 1 − e), colour from {c0:.2} (blue) to {c1:.2} (red)"),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
        .map_err(|x| e(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("packing fraction ν")
        .y_desc("1 − e")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|x| e(x.to_string()))?;
    chart
        .draw_series(pts.iter().map(|&(x, y, c)| {
            let t = if c1 > c0 { (c - c0) / (c1 - c0) } else { 0.5 };
            let col = RGBColor((255.0 * t) as u8, 60, (255.0 * (1.0 - t)) as u8);
            Circle::new((x, y), 12, col.filled())
        }))
        .map_err(|x| e(x.to_string()))?;
    chart
        .draw_series(
            pts.iter().map(|&(x, y, c)| {
                Text::new(format!("{c:.2}"), (x, y), ("sans-serif", 13).into_font())
            }),
        )
        .map_err(|x| e(x.to_string()))?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(true)
}
