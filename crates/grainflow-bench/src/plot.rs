//! Log–log scatter and line plots of the reports (plotters, bitmap backend).

use std::path::Path;

use anyhow::Result;
use grainflow_analysis::figures;
use plotters::prelude::*;

/// One data set.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Join the points with a line (else markers only).
    pub line: bool,
    /// Markers drawn as rings instead of discs.
    pub hollow: bool,
    /// Palette index of the colour (None: the series' own index).
    pub colour: Option<usize>,
}

/// Draws `series` on log–log axes into a 1000 × 700 PNG (plus the legend below the chart, in
/// two columns).
pub fn loglog(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> Result<()> {
    loglog_columns(path, title, xlabel, ylabel, series, 2)
}

/// [`loglog`] with the legend in `columns` columns, filled row by row (series k in column
/// k % columns); 150 pixels wider per column beyond two.
pub fn loglog_columns(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    columns: usize,
) -> Result<()> {
    figures::register_font();
    let err = figures::fig_err(path);
    let h = 700 + legend_height(series.len(), columns);
    let w = 1000 + 150 * (columns.max(2) as u32 - 2);
    figures::png(path, (w, h), |root| {
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        panel(root, title, 22, xlabel, ylabel, series, columns).map_err(&err)?;
        Ok(true)
    })?;
    Ok(())
}

/// Several log–log panels side by side (each with its own title, axes and legend) in one PNG
/// of 750 pixels width per panel, under a common `title`.
pub fn loglog_panels(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    panels: &[(String, Vec<Series>)],
) -> Result<()> {
    figures::register_font();
    let err = figures::fig_err(path);
    let k = panels.len().max(1);
    let most = panels.iter().map(|p| p.1.len()).max().unwrap_or(0);
    let h = 690 + legend_height(most, 2);
    figures::png(path, (750 * k as u32, h), |canvas| {
        canvas.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let root = canvas
            .titled(title, ("sans-serif", 22))
            .map_err(|e| err(e.to_string()))?;
        for (area, (name, series)) in root.split_evenly((1, k)).iter().zip(panels) {
            panel(area, name, 18, xlabel, ylabel, series, 2).map_err(&err)?;
        }
        Ok(true)
    })?;
    Ok(())
}

/// Pixel rows of a legend of `n` entries in `columns` columns.
fn legend_height(n: usize, columns: usize) -> u32 {
    (n.div_ceil(columns.max(1)) as u32) * 22 + 24
}

/// A tick label: plain decimals between 10⁻³ and 10⁴, else scientific, at most 3 digits.
fn tick(v: f64) -> String {
    if v <= 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.log10().floor() as i32;
    if (-3..4).contains(&mag) {
        let decimals = (2 - mag).max(0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_owned()
        } else {
            s
        }
    } else {
        let m = v / 10f64.powi(mag);
        let ms = format!("{m:.2}");
        let ms = ms.trim_end_matches('0').trim_end_matches('.');
        if ms == "1" {
            format!("1e{mag}")
        } else {
            format!("{ms}e{mag}")
        }
    }
}

/// One log–log chart of `series` on `area`, its legend in `columns` columns below the chart
/// (never over the data; nothing drawn without a positive point).
fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    title_size: u32,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    columns: usize,
) -> std::result::Result<(), String> {
    let e = |e: plotters::drawing::DrawingAreaErrorKind<_>| e.to_string();
    let (w, h) = area.dim_in_pixel();
    let columns = columns.max(1);
    let (chart_area, legend_area) = area.split_vertically(h - legend_height(series.len(), columns));
    let pts = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0 > 0.0 && p.1 > 0.0)
    };
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for &(x, y) in pts() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x1 <= 0.0 {
        return Ok(());
    }
    let (x0, x1, y0, y1) = (x0 / 1.5, x1 * 1.5, y0 / 1.5, y1 * 1.5);
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(title, ("sans-serif", title_size))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .x_labels(8)
        .y_labels(10)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 14))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    let col_w = (w as i32 - 100) / columns as i32;
    for (k, s) in series.iter().enumerate() {
        let colour = Palette99::pick(s.colour.unwrap_or(k)).to_rgba();
        let p: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0 > 0.0 && p.1 > 0.0)
            .collect();
        // Width 1: wider lines escape the plot area (plotters issue #549).
        let marker = if s.hollow {
            colour.stroke_width(1)
        } else {
            colour.filled()
        };
        if s.line {
            chart
                .draw_series(LineSeries::new(p.iter().copied(), colour.stroke_width(1)))
                .map_err(e)?;
        }
        chart
            .draw_series(p.iter().map(|&q| Circle::new(q, 4, marker)))
            .map_err(e)?;
        // Legend entry: column k % columns, row k / columns.
        let (x, y) = (
            85 + col_w * (k % columns) as i32,
            8 + 22 * (k / columns) as i32,
        );
        if s.line {
            legend_area
                .draw(&PathElement::new(
                    vec![(x, y + 8), (x + 24, y + 8)],
                    colour.stroke_width(1),
                ))
                .map_err(e)?;
        }
        legend_area
            .draw(&Circle::new((x + 12, y + 8), 4, marker))
            .map_err(e)?;
        legend_area
            .draw(&Text::new(
                s.name.clone(),
                (x + 32, y),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))
            .map_err(e)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick(0.6000000000000001), "0.6");
        assert_eq!(tick(0.001), "0.001");
        assert_eq!(tick(1e-5), "1e-5");
        assert_eq!(tick(3e-5), "3e-5");
        assert_eq!(tick(20.0), "20");
        assert_eq!(tick(1.0), "1");
    }
}
