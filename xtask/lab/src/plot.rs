//! `plot curves RUN_DIR`: learning curves from a run directory's metric logs, as PNG or SVG.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use sswnp::train::{Curve, CurvePoint, read_curves};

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

/// The value range a panel shows, and how many values lie above it: every value, unless a few
/// epochs sit far above the rest (a blow-up that training survived, e.g. a 5e22 loss among
/// values of a few hundred), which would flatten every other epoch into one line. Then the
/// axis ends at the largest value within 20 spans of the 10th–90th percentile above the 90th.
fn shown_range(values: &[f64]) -> (f64, f64, usize) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if values.len() < 8 {
        return (lo, hi, 0);
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let (q10, q90) = (v[n / 10], v[(n * 9 / 10).min(n - 1)]);
    let limit = q90 + 20.0 * (q90 - q10).max(q90.abs().max(1.0) * 1e-9);
    if hi <= limit {
        return (lo, hi, 0);
    }
    let cap = v.iter().copied().filter(|&x| x <= limit).fold(lo, f64::max);
    (lo, cap, v.iter().filter(|&&x| x > cap).count())
}

/// Padding of a `[lo, hi]` value axis: 8 % of its span, and never so small against the
/// values that `lo - pad == lo` (a flat curve at 1e20 would give plotters an empty range).
fn axis_pad(lo: f64, hi: f64) -> f64 {
    ((hi - lo) * 0.08)
        .max(lo.abs().max(hi.abs()) * 1e-3)
        .max(1e-6)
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
        // An epoch whose mean overflowed (an inf gradient norm) is left out: plotters never
        // returns from an infinite axis.
        let finite: Vec<&CurvePoint> = series
            .iter()
            .flat_map(|c| c.points.iter())
            .filter(|p| p.value.is_finite())
            .collect();
        if finite.is_empty() {
            continue;
        }
        let x1 = finite.iter().map(|p| p.epoch).max().unwrap_or(1);
        let values: Vec<f64> = finite.iter().map(|p| p.value).collect();
        let (y0, y1, above) = shown_range(&values);
        let caption = if above == 0 {
            metric.clone()
        } else {
            let top = values.iter().copied().fold(f64::MIN, f64::max);
            format!("{metric} ({above} epoch(s) above the axis, drawn at its top; max {top:.3e})")
        };
        let pad = axis_pad(y0, y1);
        let mut chart = ChartBuilder::on(panel)
            .caption(caption, ("sans-serif", 18))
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
            let data: Vec<(f64, f64)> = c
                .points
                .iter()
                .filter(|p| p.value.is_finite())
                .map(|p| (p.epoch as f64, p.value.min(y1)))
                .collect();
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
    let ypad = axis_pad(y0, y1);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A run whose logs hold an inf (an overflowed gradient norm) and a flat curve at 1e20
    /// still plots.
    #[test]
    fn curves_with_an_inf_and_a_huge_flat_metric_still_plot() {
        let tmp = tempfile::tempdir().unwrap();
        for epoch in 1..=3 {
            let d = tmp.path().join("train").join(format!("epoch-{epoch}"));
            std::fs::create_dir_all(&d).unwrap();
            let norm = if epoch == 2 { "inf" } else { "197.2" };
            std::fs::write(d.join("grad_norm_max.log"), format!("{norm},1\n5.0,1\n")).unwrap();
            std::fs::write(d.join("Huge.log"), "1e20,1\n").unwrap();
            std::fs::write(d.join("Loss.log"), format!("{},1\n", 10.0 - epoch as f64)).unwrap();
        }
        // Before the fix this never returned (plotters looping over an infinite axis).
        let out = curves(tmp.path(), None).unwrap();
        assert!(std::fs::metadata(&out).unwrap().len() > 1000);
        assert!(axis_pad(1e20, 1e20) > 0.0 && 1e20 - axis_pad(1e20, 1e20) < 1e20);
        let series = [Series {
            label: "B".into(),
            color: 0,
            points: vec![(1.0, 1e20), (2.0, f64::INFINITY), (3.0, 1e20)],
        }];
        lines(&tmp.path().join("l.png"), "t", "epoch", "y", &series).unwrap();
    }

    /// A surviving blow-up is drawn at the top edge and counted; an ordinary fast fall (the
    /// Graph-TERN validation loss, 3,845 → −10.6) is shown whole.
    #[test]
    fn a_lone_spike_is_cut_from_the_axis_and_a_steep_fall_is_not() {
        let mut train: Vec<f64> = (0..31).map(|i| -100.0 - i as f64).collect();
        train.insert(4, 5.1e22);
        let (lo, hi, above) = shown_range(&train);
        assert_eq!((lo, hi, above), (-130.0, -100.0, 1));
        let valid = [
            3845.0, 2075.0, 1125.4, 639.6, 543.1, 433.2, 403.6, 371.0, 337.4, 256.7, 209.8, 288.5,
            223.1, 216.5, 169.5, 164.0, 127.5, 133.1, 96.2, 76.5, 54.2, 93.9, 34.3, 73.6, 44.9,
            31.6, 25.0, 3.3, 17.6, 4.7, 1.1, -10.6,
        ];
        assert_eq!(shown_range(&valid), (-10.6, 3845.0, 0));
        assert_eq!(shown_range(&[1.0, 1e30]), (1.0, 1e30, 0));
    }
}
