//! `viz`: pictures of predictions from a run directory (`--run-dir`, evaluated on the fly) or a
//! `--save-predictions` file (format `sswnp-predictions` v1, see `sswnp::eval`): one PNG and one
//! SVG per window with every agent's observed past, ground truth and K samples, equal axes in
//! metres, a legend, a scale bar and the window's id; `--density` draws the predicted-future
//! density of chosen agents; `--compare` puts a second run's (or file's) predictions of the same
//! windows beside the first (e.g. B and B+SSWNP); `--test-noise ω` draws the noisy environment.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use sswnp::eval::PredictionRecord;

/// `cargo xtask viz`.
#[derive(Args, Debug, Clone)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["predictions", "run_dir"])))]
pub struct VizArgs {
    /// Prediction file written by `eval --save-predictions`.
    pub predictions: Option<PathBuf>,
    /// A run directory written by `train` or `reproduce`: its best model is evaluated on
    /// --part and the predictions are kept in RUN/viz/ (reused while newer than best.bpk).
    #[arg(long, conflicts_with = "predictions")]
    pub run_dir: Option<PathBuf>,
    /// A second run directory or prediction file of the same windows, drawn beside the first
    /// (same axes).
    #[arg(long, value_name = "RUN_B|FILE_B")]
    pub compare: Option<PathBuf>,
    /// With run directories: the part evaluated (train, valid, test).
    #[arg(long, default_value = "test")]
    pub part: String,
    /// With run directories: Gaussian test-time noise (metres) on the observed past, the
    /// paper's noisy environment; the pictures show the noisy observation the model saw.
    #[arg(long, default_value_t = 0.0)]
    pub test_noise: f64,
    /// Draw the density of the predicted futures (all K samples, all steps) of the chosen agents.
    #[arg(long)]
    pub density: bool,
    /// Agents (indices within the window) whose density is drawn (default: all).
    #[arg(long, value_delimiter = ',')]
    pub agents: Vec<usize>,
    /// Windows to draw, by index (default: the first --scenes windows).
    #[arg(long, value_delimiter = ',')]
    pub windows: Vec<usize>,
    /// How many windows to draw when --windows is not given.
    #[arg(long, default_value_t = 4)]
    pub scenes: usize,
    /// Draw at most this many samples per agent (default: all K).
    #[arg(long)]
    pub max_samples: Option<usize>,
    /// Output directory (default: <predictions file without extension>-viz/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Picture size in pixels, WIDTH,HEIGHT of one panel.
    #[arg(long, value_delimiter = ',', default_values_t = [800, 800])]
    pub size: Vec<u32>,
}

/// A prediction file: its header fields and its records grouped by window.
#[derive(Debug)]
pub struct Predictions {
    /// Model name from the header.
    pub model: String,
    /// Dataset / split from the header.
    pub dataset: String,
    /// Split from the header.
    pub split: String,
    /// Records per window index, in file order.
    pub windows: BTreeMap<usize, Vec<PredictionRecord>>,
}

/// Reads a prediction file; errors name the file and the line.
pub fn read_predictions(path: &Path) -> Result<Predictions> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: serde_json::Value = serde_json::from_str(lines.next().unwrap_or(""))
        .with_context(|| format!("{}:1: not a prediction file header", path.display()))?;
    if header["format"] != "sswnp-predictions" {
        bail!(
            "{}:1: format is {}, expected \"sswnp-predictions\"",
            path.display(),
            header["format"]
        );
    }
    if header["version"] != 1 {
        bail!(
            "{}:1: version {} is not supported (1 is)",
            path.display(),
            header["version"]
        );
    }
    let field = |k: &str| header[k].as_str().unwrap_or("").to_string();
    let mut windows: BTreeMap<usize, Vec<PredictionRecord>> = BTreeMap::new();
    for (i, l) in lines.enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        let r: PredictionRecord = serde_json::from_str(l)
            .with_context(|| format!("{}:{}: bad prediction record", path.display(), i + 2))?;
        let ok = r
            .past
            .iter()
            .chain(&r.future)
            .chain(r.samples.iter().flatten())
            .all(|p| p[0].is_finite() && p[1].is_finite());
        if !ok || r.past.is_empty() {
            bail!(
                "{}:{}: a record needs a non-empty past and finite points",
                path.display(),
                i + 2
            );
        }
        windows.entry(r.window).or_default().push(r);
    }
    if windows.is_empty() {
        bail!("{}: no prediction records", path.display());
    }
    Ok(Predictions {
        model: field("model"),
        dataset: field("dataset"),
        split: field("split"),
        windows,
    })
}

/// A rectangle in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extent {
    /// x range.
    pub x: (f64, f64),
    /// y range.
    pub y: (f64, f64),
}

impl Extent {
    fn of(records: &[&PredictionRecord]) -> Self {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for r in records {
            let noisy = r.noisy_past.iter().flatten();
            for p in r
                .past
                .iter()
                .chain(&r.future)
                .chain(r.samples.iter().flatten())
                .chain(noisy)
            {
                x0 = x0.min(p[0] as f64);
                x1 = x1.max(p[0] as f64);
                y0 = y0.min(p[1] as f64);
                y1 = y1.max(p[1] as f64);
            }
        }
        Self {
            x: (x0, x1),
            y: (y0, y1),
        }
    }

    /// Grown by a margin and widened along one axis so that a metre has the same length in
    /// pixels on both axes in a plotting area of `px` = (width, height) pixels.
    pub fn equal_axes(self, px: (u32, u32)) -> Self {
        let (w, h) = (px.0.max(1) as f64, px.1.max(1) as f64);
        let span = |r: (f64, f64)| (r.1 - r.0).max(1.0);
        let (cx, cy) = ((self.x.0 + self.x.1) / 2.0, (self.y.0 + self.y.1) / 2.0);
        // Metres per pixel: the larger of what each axis needs, plus a 8 % margin.
        let mpp = (span(self.x) / w).max(span(self.y) / h) * 1.08;
        Self {
            x: (cx - mpp * w / 2.0, cx + mpp * w / 2.0),
            y: (cy - mpp * h / 2.0, cy + mpp * h / 2.0),
        }
    }
}

/// A "nice" scale-bar length (1, 2, 5 × 10^n m) about a fifth of `span`.
pub fn scale_bar(span: f64) -> f64 {
    let target = span / 5.0;
    let p = 10f64.powf(target.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .rfind(|&l| l <= target)
        .unwrap_or(p)
}

const PAST: RGBColor = RGBColor(31, 90, 200);
const TRUTH: RGBColor = RGBColor(20, 150, 60);
const SAMPLE: RGBColor = RGBColor(220, 60, 30);
const NOISY: RGBColor = RGBColor(130, 130, 130);

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing: {e}")
}

/// Panel geometry (the chart's own margins and label areas), so the equal-axes extent can be
/// computed for the exact plotting area.
const MARGIN: u32 = 12;
const X_LABELS: u32 = 40;
const Y_LABELS: u32 = 55;
const TITLE: u32 = 34;

struct Panel<'a> {
    title: String,
    records: Vec<&'a PredictionRecord>,
}

#[allow(clippy::too_many_arguments)]
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    extent: Extent,
    density: Option<&[usize]>,
    max_samples: usize,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE).map_err(err)?;
    let (w, h) = area.dim_in_pixel();
    let plot_px = (
        w.saturating_sub(2 * MARGIN + Y_LABELS),
        h.saturating_sub(2 * MARGIN + X_LABELS + TITLE),
    );
    let e = extent.equal_axes(plot_px);
    let mut chart = ChartBuilder::on(area)
        // Roughly 0.5 em per character: long titles shrink to fit the panel.
        .caption(
            &panel.title,
            (
                "sans-serif",
                title_font(&panel.title, area.dim_in_pixel().0),
            ),
        )
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(e.x.0..e.x.1, e.y.0..e.y.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;

    if let Some(agents) = density {
        draw_density(&mut chart, &panel.records, agents, e)?;
    }
    let xy = |p: &[f32; 2]| (p[0] as f64, p[1] as f64);
    for (i, r) in panel.records.iter().enumerate() {
        let last = xy(r.past.last().expect("non-empty past"));
        for (j, s) in r.samples.iter().take(max_samples).enumerate() {
            let line: Vec<(f64, f64)> = std::iter::once(last).chain(s.iter().map(xy)).collect();
            let a = chart
                .draw_series(LineSeries::new(line, SAMPLE.mix(0.35).stroke_width(1)))
                .map_err(err)?;
            if i == 0 && j == 0 {
                a.label(format!("{} samples", r.samples.len().min(max_samples)))
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], SAMPLE.stroke_width(2))
                    });
            }
        }
        if let Some(n) = &r.noisy_past {
            let a = chart
                .draw_series(LineSeries::new(n.iter().map(xy), NOISY.stroke_width(1)))
                .map_err(err)?;
            if i == 0 {
                a.label("noisy input (test noise)").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], NOISY.stroke_width(2))
                });
            }
            chart
                .draw_series(
                    n.iter()
                        .map(|p| Cross::new(xy(p), 3, NOISY.stroke_width(1))),
                )
                .map_err(err)?;
        }
        let truth: Vec<(f64, f64)> = std::iter::once(last)
            .chain(r.future.iter().map(xy))
            .collect();
        let a = chart
            .draw_series(LineSeries::new(truth, TRUTH.stroke_width(2)))
            .map_err(err)?;
        if i == 0 {
            a.label("ground truth").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], TRUTH.stroke_width(2))
            });
        }
        let a = chart
            .draw_series(LineSeries::new(r.past.iter().map(xy), PAST.stroke_width(2)))
            .map_err(err)?;
        if i == 0 {
            a.label("observed past")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], PAST.stroke_width(2)));
        }
        chart
            .draw_series(r.past.iter().map(|p| Circle::new(xy(p), 2, PAST.filled())))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{}", r.agent),
                (last.0, last.1),
                ("sans-serif", 12).into_font().color(&BLACK),
            )))
            .map_err(err)?;
    }
    // Scale bar, bottom left, inside the plot.
    let len = scale_bar(e.x.1 - e.x.0);
    let (bx, by) = (
        e.x.0 + 0.05 * (e.x.1 - e.x.0),
        e.y.0 + 0.05 * (e.y.1 - e.y.0),
    );
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(bx, by), (bx + len, by)],
            BLACK.stroke_width(3),
        )))
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(Text::new(
            format!("{len} m"),
            (bx, by + 0.02 * (e.y.1 - e.y.0)),
            ("sans-serif", 13),
        )))
        .map_err(err)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Gaussian kernel density of the chosen agents' sample points on a grid over the panel.
fn draw_density<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    records: &[&PredictionRecord],
    agents: &[usize],
    e: Extent,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    const N: usize = 140;
    let chosen: Vec<&&PredictionRecord> = records
        .iter()
        .filter(|r| agents.is_empty() || agents.contains(&r.agent))
        .collect();
    let (dx, dy) = ((e.x.1 - e.x.0) / N as f64, (e.y.1 - e.y.0) / N as f64);
    let mut grid = vec![0f64; N * N];
    for r in chosen {
        let pts: Vec<(f64, f64)> = r
            .samples
            .iter()
            .flatten()
            .map(|p| (p[0] as f64, p[1] as f64))
            .collect();
        if pts.is_empty() {
            continue;
        }
        // Scott's rule on the pooled points, at least 5 cm.
        let n = pts.len() as f64;
        let sd = |f: &dyn Fn(&(f64, f64)) -> f64| {
            let m = pts.iter().map(f).sum::<f64>() / n;
            (pts.iter().map(|p| (f(p) - m).powi(2)).sum::<f64>() / n).sqrt()
        };
        let bw = ((sd(&|p| p.0) + sd(&|p| p.1)) / 2.0 * n.powf(-1.0 / 6.0)).max(0.05);
        let reach = (3.0 * bw / dx.min(dy)).ceil() as isize;
        for &(px, py) in &pts {
            let (ci, cj) = (((px - e.x.0) / dx) as isize, ((py - e.y.0) / dy) as isize);
            for i in (ci - reach).max(0)..(ci + reach + 1).min(N as isize) {
                for j in (cj - reach).max(0)..(cj + reach + 1).min(N as isize) {
                    let (gx, gy) = (e.x.0 + (i as f64 + 0.5) * dx, e.y.0 + (j as f64 + 0.5) * dy);
                    let d2 = ((gx - px).powi(2) + (gy - py).powi(2)) / (bw * bw);
                    grid[j as usize * N + i as usize] += (-0.5 * d2).exp() / n;
                }
            }
        }
    }
    let max = grid.iter().copied().fold(0.0, f64::max);
    if max <= 0.0 {
        return Ok(());
    }
    let color = |v: f64| -> RGBAColor {
        // White → yellow → orange → dark red, more opaque where denser.
        let t = (v / max).clamp(0.0, 1.0);
        let (r, g, b) = if t < 0.5 {
            (255.0, 255.0 - 90.0 * t * 2.0, 120.0 * (1.0 - t * 2.0))
        } else {
            (
                255.0 - 105.0 * (t - 0.5) * 2.0,
                165.0 * (1.0 - (t - 0.5) * 2.0),
                0.0,
            )
        };
        RGBAColor(r as u8, g as u8, b as u8, 0.25 + 0.65 * t)
    };
    let cells = (0..N * N).filter(|&c| grid[c] > 0.02 * max).map(|c| {
        let (i, j) = (c % N, c / N);
        let x0 = e.x.0 + i as f64 * dx;
        let y0 = e.y.0 + j as f64 * dy;
        Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], color(grid[c]).filled())
    });
    chart
        .draw_series(cells)
        .map_err(err)?
        .label("predicted density")
        .legend(|(x, y)| {
            Rectangle::new([(x, y - 5), (x + 18, y + 5)], RGBColor(230, 90, 0).filled())
        });
    Ok(())
}

fn window_title(p: &Predictions, file: &Path, w: usize, recs: &[PredictionRecord]) -> String {
    let r = &recs[0];
    // A file kept in RUN/viz/ is named after its run (B vs B+SSWNP in a comparison), any other
    // after itself.
    let parent = file.parent();
    let label = match parent.and_then(|d| d.file_name()) {
        Some(v) if v == "viz" => parent.and_then(Path::parent).and_then(Path::file_name),
        _ => file.file_stem(),
    }
    .map(|s| s.to_string_lossy().into_owned())
    .unwrap_or_default();
    let name = if p.model.is_empty() {
        label
    } else {
        format!("{} ({label})", p.model)
    };
    format!(
        "{name}: {} {} window {w} ({} frame {}, {} agents{})",
        p.dataset,
        p.split,
        r.source,
        r.start_frame,
        recs.len(),
        if r.noisy_past.is_some() {
            ", noisy observation"
        } else {
            ""
        }
    )
}

fn render(
    out: &Path,
    size: (u32, u32),
    panels: &[Panel],
    extent: Extent,
    density: Option<&[usize]>,
    max_samples: usize,
) -> Result<()> {
    let total = (size.0 * panels.len() as u32, size.1);
    match out.extension().and_then(|e| e.to_str()) {
        Some("svg") => {
            let root = SVGBackend::new(out, total).into_drawing_area();
            for (area, p) in root.split_evenly((1, panels.len())).iter().zip(panels) {
                draw_panel(area, p, extent, density, max_samples)?;
            }
            root.present().map_err(err)?;
        }
        _ => {
            let root = BitMapBackend::new(out, total).into_drawing_area();
            for (area, p) in root.split_evenly((1, panels.len())).iter().zip(panels) {
                draw_panel(area, p, extent, density, max_samples)?;
            }
            root.present().map_err(err)?;
        }
    }
    Ok(())
}

/// The prediction file of run `dir` on `part` at test noise `test_noise`: `dir/viz/` keeps it,
/// evaluated again (the model's decoder, K i.i.d. samples, seed 0) when absent or older than the
/// run's `best.bpk`.
pub fn run_predictions<R: crate::registry::Registry>(
    dir: &Path,
    part: &str,
    test_noise: f64,
    data_dir: &Path,
    device: &burn::prelude::Device,
) -> Result<PathBuf> {
    if !(test_noise.is_finite() && test_noise >= 0.0) {
        bail!("--test-noise: must be finite and >= 0, got {test_noise}");
    }
    let best = dir.join("best.bpk");
    let file = dir.join("viz").join(if test_noise > 0.0 {
        format!("predictions-{part}-noise{test_noise}.jsonl")
    } else {
        format!("predictions-{part}.jsonl")
    });
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let fresh = match (modified(&file), modified(&best)) {
        (Some(f), Some(b)) => f >= b,
        _ => false,
    };
    if !fresh {
        std::fs::create_dir_all(dir.join("viz"))
            .with_context(|| format!("creating {}", dir.join("viz").display()))?;
        crate::run::eval::<R>(
            &crate::run::EvalArgs {
                source: crate::run::EvalSource::Run(dir.to_path_buf()),
                part: part.to_string(),
                req: Default::default(),
                test_noise: vec![test_noise],
                save_predictions: Some(file.clone()),
                data_dir: data_dir.to_path_buf(),
            },
            device,
        )?;
    }
    Ok(file)
}

/// `viz` with run directories resolved to their prediction files (see [`run_predictions`]).
pub fn run_with_runs<R: crate::registry::Registry>(
    a: &VizArgs,
    data_dir: &Path,
    device: &burn::prelude::Device,
) -> Result<Vec<PathBuf>> {
    panel_size(a)?;
    let mut a = a.clone();
    if a.test_noise != 0.0 && a.run_dir.is_none() {
        bail!("--test-noise needs --run-dir (a prediction file already fixes its observations)");
    }
    if let Some(dir) = a.run_dir.take() {
        a.out.get_or_insert_with(|| dir.join("viz"));
        a.predictions = Some(run_predictions::<R>(
            &dir,
            &a.part,
            a.test_noise,
            data_dir,
            device,
        )?);
    }
    if let Some(b) = a.compare.take() {
        a.compare = Some(if b.is_dir() {
            run_predictions::<R>(&b, &a.part, a.test_noise, data_dir, device)?
        } else {
            b
        });
    }
    run(&a)
}

fn title_font(title: &str, width: u32) -> u32 {
    let fit = (width as f64 * 0.95 / (0.5 * title.chars().count().max(1) as f64)) as u32;
    fit.clamp(10, 17)
}

fn panel_size(a: &VizArgs) -> Result<(u32, u32)> {
    match a.size.as_slice() {
        [w, h] if *w >= 200 && *h >= 200 => Ok((*w, *h)),
        other => bail!("--size: expected WIDTH,HEIGHT of at least 200,200, got {other:?}"),
    }
}

/// Draws the pictures of prediction files; returns the files written.
pub fn run(a: &VizArgs) -> Result<Vec<PathBuf>> {
    let _ =
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    let size = panel_size(a)?;
    let predictions = a
        .predictions
        .as_deref()
        .context("viz: give a prediction file or --run-dir")?;
    let pa = read_predictions(predictions)?;
    let pb = a.compare.as_deref().map(read_predictions).transpose()?;
    let windows: Vec<usize> = if a.windows.is_empty() {
        pa.windows
            .keys()
            .copied()
            .filter(|w| pb.as_ref().is_none_or(|b| b.windows.contains_key(w)))
            .take(a.scenes)
            .collect()
    } else {
        a.windows.clone()
    };
    if windows.is_empty() {
        bail!("no windows to draw");
    }
    let out_dir = a.out.clone().unwrap_or_else(|| {
        let stem = predictions
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
        predictions.with_file_name(format!(
            "{}-viz",
            stem.unwrap_or_else(|| "predictions".into())
        ))
    });
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let max_samples = a.max_samples.unwrap_or(usize::MAX);
    let mut written = Vec::new();
    for w in windows {
        let ra = pa
            .windows
            .get(&w)
            .with_context(|| format!("{}: no window {w}", predictions.display()))?;
        let mut panels = vec![Panel {
            title: window_title(&pa, predictions, w, ra),
            records: ra.iter().collect(),
        }];
        if let (Some(pb), Some(fb)) = (&pb, &a.compare) {
            let rb = pb
                .windows
                .get(&w)
                .with_context(|| format!("{}: no window {w}", fb.display()))?;
            if (rb[0].source.as_str(), rb[0].start_frame)
                != (ra[0].source.as_str(), ra[0].start_frame)
            {
                bail!(
                    "window {w} is {} frame {} in {} but {} frame {} in {}",
                    ra[0].source,
                    ra[0].start_frame,
                    predictions.display(),
                    rb[0].source,
                    rb[0].start_frame,
                    fb.display()
                );
            }
            panels.push(Panel {
                title: window_title(pb, fb, w, rb),
                records: rb.iter().collect(),
            });
        }
        let all: Vec<&PredictionRecord> = panels
            .iter()
            .flat_map(|p| p.records.iter().copied())
            .collect();
        let extent = Extent::of(&all);
        let density = a.density.then_some(a.agents.as_slice());
        let stem = format!(
            "{}window-{w:04}{}{}",
            if pb.is_some() { "compare-" } else { "" },
            if a.test_noise > 0.0 {
                format!("-noise{}", a.test_noise)
            } else {
                String::new()
            },
            if a.density { "-density" } else { "" }
        );
        for ext in ["png", "svg"] {
            let out = out_dir.join(format!("{stem}.{ext}"));
            render(&out, size, &panels, extent, density, max_samples)?;
            written.push(out);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(window: usize, agent: usize, x0: f32, with_noise: bool) -> PredictionRecord {
        let past: Vec<[f32; 2]> = (0..8).map(|t| [x0 + 0.4 * t as f32, 1.0]).collect();
        PredictionRecord {
            window,
            dataset: "eth-ucy".into(),
            source: "biwi_eth".into(),
            start_frame: 780 + 10 * window as i64,
            agent,
            agent_id: Some(agent as i64),
            noisy_past: with_noise
                .then(|| past.iter().map(|p| [p[0] + 0.05, p[1] - 0.05]).collect()),
            past,
            future: (8..20).map(|t| [x0 + 0.4 * t as f32, 1.0]).collect(),
            samples: (0..5)
                .map(|k| {
                    (8..20)
                        .map(|t| [x0 + 0.4 * t as f32, 1.0 + 0.05 * k as f32 * (t - 7) as f32])
                        .collect()
                })
                .collect(),
        }
    }

    fn file(dir: &Path, name: &str, model: &str, noise: bool) -> PathBuf {
        let p = dir.join(name);
        let mut s = format!(
            "{{\"format\":\"sswnp-predictions\",\"version\":1,\"k\":5,\"t_obs\":8,\"t_pred\":12,\"dt\":0.4,\"unit\":\"m\",\"model\":\"{model}\",\"dataset\":\"eth-ucy\",\"split\":\"eth/test\",\"seed\":0}}\n"
        );
        for w in 0..3 {
            for a in 0..2 {
                s += &serde_json::to_string(&record(w, a, a as f32 * 3.0, noise)).unwrap();
                s.push('\n');
            }
        }
        std::fs::write(&p, s).unwrap();
        p
    }

    fn args(p: PathBuf, out: PathBuf) -> VizArgs {
        VizArgs {
            predictions: Some(p),
            run_dir: None,
            compare: None,
            part: "test".into(),
            test_noise: 0.0,
            density: false,
            agents: vec![],
            windows: vec![],
            scenes: 2,
            max_samples: None,
            out: Some(out),
            size: vec![400, 400],
        }
    }

    #[test]
    fn equal_axes_give_the_same_metres_per_pixel_on_both_axes() {
        let e = Extent {
            x: (0.0, 10.0),
            y: (0.0, 2.0),
        }
        .equal_axes((600, 300));
        let mx = (e.x.1 - e.x.0) / 600.0;
        let my = (e.y.1 - e.y.0) / 300.0;
        assert!((mx - my).abs() < 1e-12, "{mx} vs {my}");
        assert!(
            e.x.0 < 0.0 && e.x.1 > 10.0,
            "the data fit with a margin: {e:?}"
        );
        assert_eq!(scale_bar(10.0), 2.0);
        assert_eq!(scale_bar(3.0), 0.5);
        assert_eq!(scale_bar(60.0), 10.0);
    }

    #[test]
    fn writes_png_and_svg_per_window_with_legend_scale_and_id() {
        let tmp = tempfile::tempdir().unwrap();
        let p = file(tmp.path(), "a.jsonl", "gru", true);
        let out = tmp.path().join("viz");
        let files = run(&args(p.clone(), out.clone())).unwrap();
        assert_eq!(files.len(), 4, "{files:?}");
        for f in &files {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
        let svg = std::fs::read_to_string(out.join("window-0001.svg")).unwrap();
        for text in [
            "observed past",
            "ground truth",
            "5 samples",
            "noisy input",
            "window 1",
            "biwi_eth frame 790",
            " m\n</text>",
        ] {
            let texts: Vec<&str> = svg
                .split("<text")
                .skip(1)
                .map(|t| &t[..t.len().min(160)])
                .collect();
            assert!(
                svg.contains(text),
                "{text} missing from the SVG: {texts:#?}"
            );
        }
        // Density and compare.
        let mut a = args(p.clone(), out.clone());
        a.density = true;
        a.agents = vec![1];
        a.windows = vec![2];
        let files = run(&a).unwrap();
        assert!(files[0].ends_with("window-0002-density.png"));
        assert!(
            std::fs::read_to_string(&files[1])
                .unwrap()
                .contains("predicted density")
        );
        let b = file(tmp.path(), "b.jsonl", "gru+sswnp", false);
        let mut a = args(p, out);
        a.compare = Some(b);
        a.scenes = 1;
        let files = run(&a).unwrap();
        let svg = std::fs::read_to_string(&files[1]).unwrap();
        assert!(
            svg.contains("gru+sswnp (b):") && svg.contains("gru (a):"),
            "both panels are titled"
        );
    }

    #[test]
    fn bad_files_are_errors_naming_file_and_line() {
        let tmp = tempfile::tempdir().unwrap();
        let p = file(tmp.path(), "a.jsonl", "gru", false);
        let mut text = std::fs::read_to_string(&p).unwrap();
        text += "{\"window\": 9}\n";
        std::fs::write(&p, &text).unwrap();
        let e = format!("{:#}", read_predictions(&p).unwrap_err());
        assert!(e.contains("a.jsonl:8: bad prediction record"), "{e}");
        std::fs::write(&p, "{\"format\":\"other\"}\n").unwrap();
        let e = format!("{:#}", read_predictions(&p).unwrap_err());
        assert!(e.contains("a.jsonl:1: format"), "{e}");
    }
}

#[cfg(test)]
mod run_dir_tests {
    use super::*;
    use crate::testing::ModelSpec;

    #[test]
    fn a_run_directory_is_evaluated_once_and_drawn_clean_and_noisy() {
        let _rng = crate::device_rng_lock();
        let device = burn::prelude::Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let tmp = dir.path().to_path_buf();
        let run = tmp.join("run");
        crate::run::test_runs::tiny_run(&run, &device);
        let a = VizArgs {
            predictions: None,
            run_dir: Some(run.clone()),
            compare: Some(run.clone()),
            part: "test".into(),
            test_noise: 0.3,
            density: false,
            agents: vec![],
            windows: vec![],
            scenes: 2,
            max_samples: Some(3),
            out: None,
            size: vec![300, 300],
        };
        let files = run_with_runs::<ModelSpec>(&a, &tmp, &device).unwrap();
        assert_eq!(files.len(), 4, "{files:?}");
        assert!(files[0].ends_with("viz/compare-window-0000-noise0.3.png"));
        let kept = run.join("viz/predictions-test-noise0.3.jsonl");
        let p = read_predictions(&kept).unwrap();
        assert_eq!(p.windows.len(), 6);
        // The noisy environment: every record holds an observation that differs from the past.
        assert!(
            p.windows
                .values()
                .flatten()
                .all(|r| r.noisy_past.as_ref().is_some_and(|n| n != &r.past))
        );
        // The kept predictions are reused while newer than best.bpk.
        let before = std::fs::metadata(&kept).unwrap().modified().unwrap();
        run_with_runs::<ModelSpec>(&a, &tmp, &device).unwrap();
        assert_eq!(
            std::fs::metadata(&kept).unwrap().modified().unwrap(),
            before
        );
        // A clean picture has no noisy observation.
        let clean = VizArgs {
            compare: None,
            test_noise: 0.0,
            ..a.clone()
        };
        run_with_runs::<ModelSpec>(&clean, &tmp, &device).unwrap();
        let p = read_predictions(&run.join("viz/predictions-test.jsonl")).unwrap();
        assert!(p.windows.values().flatten().all(|r| r.noisy_past.is_none()));
        // Bad sizes are refused before anything is evaluated.
        let bad = VizArgs {
            size: vec![700],
            part: "valid".into(),
            ..a
        };
        let e = run_with_runs::<ModelSpec>(&bad, &tmp, &device)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--size"), "{e}");
        assert!(!run.join("viz/predictions-valid-noise0.3.jsonl").exists());
    }
}
