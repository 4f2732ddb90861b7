//! `plot curves RUN_DIR`: learning curves from a run directory's metric logs, as PNG or SVG.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use sswnp::train::{Curve, read_curves};

fn register_font() {
    // ab_glyph needs a font in memory: the embedded DejaVu Sans works on any machine.
    let _ =
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
}

/// Draws one panel per metric (train and valid curves together) into `out` (`.png` or `.svg`).
pub fn curves(run_dir: &Path, out: Option<PathBuf>) -> Result<PathBuf> {
    let curves = read_curves(run_dir);
    if curves.iter().all(|c| c.points.is_empty()) {
        bail!(
            "{}: no learning curves found (expected train/epoch-N/*.log)",
            run_dir.display()
        );
    }
    let out = out.unwrap_or_else(|| run_dir.join("curves.png"));
    let mut metrics: Vec<String> = curves.iter().map(|c| c.metric.clone()).collect();
    metrics.sort();
    metrics.dedup();
    register_font();
    let cols = 2usize;
    let rows = metrics.len().div_ceil(cols);
    let size = (1100u32, 360 * rows as u32);
    let title = run_dir
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("run")
        .to_string();
    match out.extension().and_then(|e| e.to_str()) {
        Some("svg") => draw(
            SVGBackend::new(&out, size).into_drawing_area(),
            &curves,
            &metrics,
            rows,
            cols,
            &title,
        )?,
        Some("png") => draw(
            BitMapBackend::new(&out, size).into_drawing_area(),
            &curves,
            &metrics,
            rows,
            cols,
            &title,
        )?,
        _ => bail!("{}: the output must end in .png or .svg", out.display()),
    }
    Ok(out)
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    curves: &[Curve],
    metrics: &[String],
    rows: usize,
    cols: usize,
    title: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let panels = root.split_evenly((rows, cols));
    for (panel, metric) in panels.iter().zip(metrics) {
        let series: Vec<&Curve> = curves
            .iter()
            .filter(|c| &c.metric == metric && !c.points.is_empty())
            .collect();
        let pts = series.iter().flat_map(|c| c.points.iter());
        let (mut x1, mut y0, mut y1) = (1usize, f64::INFINITY, f64::NEG_INFINITY);
        for p in pts {
            x1 = x1.max(p.epoch);
            y0 = y0.min(p.value);
            y1 = y1.max(p.value);
        }
        if !y0.is_finite() {
            continue;
        }
        let pad = ((y1 - y0) * 0.08).max(1e-6);
        let mut chart = ChartBuilder::on(panel)
            .caption(metric, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(32)
            .y_label_area_size(60)
            .build_cartesian_2d(1f64..(x1.max(2)) as f64, (y0 - pad)..(y1 + pad))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        for c in series {
            let color = if c.split == "train" { BLUE } else { RED };
            let data: Vec<(f64, f64)> =
                c.points.iter().map(|p| (p.epoch as f64, p.value)).collect();
            chart
                .draw_series(LineSeries::new(data.clone(), color.stroke_width(2)))
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .label(c.split.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            chart
                .draw_series(data.into_iter().map(|p| Circle::new(p, 3, color.filled())))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("writing the plot: {e}"))?;
    Ok(())
}

/// One line of a [`lines`] chart.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Colour index (same index, same colour; e.g. one per variant).
    pub color: usize,
    /// Points `(x, y)`; non-finite values are left out.
    pub points: Vec<(f64, f64)>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// A line chart with markers and a legend, as PNG or SVG (by the extension of `out`): the
/// validation curves of several runs, robustness curves, sweep results.
pub fn lines(out: &Path, title: &str, x_desc: &str, y_desc: &str, series: &[Series]) -> Result<()> {
    register_font();
    let size = (900u32, 560u32);
    match out.extension().and_then(|e| e.to_str()) {
        Some("svg") => draw_lines(
            SVGBackend::new(out, size).into_drawing_area(),
            title,
            x_desc,
            y_desc,
            series,
        ),
        Some("png") => draw_lines(
            BitMapBackend::new(out, size).into_drawing_area(),
            title,
            x_desc,
            y_desc,
            series,
        ),
        _ => bail!("{}: the output must end in .png or .svg", out.display()),
    }
}

fn draw_lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("{e}");
    root.fill(&WHITE).map_err(e)?;
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().filter(finite).copied())
        .collect();
    if pts.is_empty() {
        bail!("{title}: nothing to plot (no finite points)");
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in &pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    let xpad = ((x1 - x0) * 0.04).max(1e-3);
    let ypad = ((y1 - y0) * 0.08).max(1e-6);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d((x0 - xpad)..(x1 + xpad), (y0 - ypad)..(y1 + ypad))
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    for s in series {
        let color = PALETTE[s.color % PALETTE.len()];
        let data: Vec<(f64, f64)> = s.points.iter().filter(finite).copied().collect();
        chart
            .draw_series(LineSeries::new(data.clone(), color.stroke_width(2)))
            .map_err(e)?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        chart
            .draw_series(data.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    root.present()
        .map_err(|x| anyhow::anyhow!("writing {title}: {x}"))?;
    Ok(())
}
