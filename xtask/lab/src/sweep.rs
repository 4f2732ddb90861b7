//! `cargo xtask sweep`: a grid over ω and λ (and seeds) for one experiment config, every point
//! trained through `train` and scored on the validation part with the model's own protocol;
//! the point of lowest validation minADE is selected (the paper: ω's "determination could
//! involve the use of cross-validation"). Test numbers are reported for the selected point and
//! the baseline only: the other points' test numbers would invite choosing on test. Resumable:
//! a finished grid point is not retrained.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::prelude::*;

use crate::experiment::{Experiment, SswnpSection};
use crate::registry::{EvalRequest, Registry};
use crate::report::EvalJson;
use crate::run::{EvalArgs, EvalSource, TrainArgs, read_summary};

/// Options of one sweep.
pub struct Args {
    pub config: PathBuf,
    /// ETH-UCY configs: the split to sweep on instead of the config's.
    pub split: Option<String>,
    pub omegas: Vec<f64>,
    pub lambdas: Vec<f64>,
    pub seeds: u64,
    pub epochs: Option<usize>,
    pub run_dir: Option<PathBuf>,
    pub data_dir: PathBuf,
    pub device: Device,
}

/// One trained grid point (`sswnp: None` is the plain baseline, trained once per seed).
struct Point {
    omega: Option<f64>,
    lambda: Option<f64>,
    valid: EvalJson,
    test: EvalJson,
}

fn point_dir(root: &Path, omega: Option<f64>, lambda: Option<f64>, seed: u64) -> PathBuf {
    match (omega, lambda) {
        (Some(w), Some(l)) => root.join(format!("omega{w}-lambda{l}-seed{seed}")),
        _ => root.join(format!("B-seed{seed}")),
    }
}

/// Runs the sweep.
pub fn run<R: Registry>(a: Args) -> Result<()> {
    if a.omegas.is_empty() || a.lambdas.is_empty() || a.seeds == 0 {
        bail!("sweep: give at least one --omega, one --lambda and --seeds >= 1");
    }
    if a.omegas
        .iter()
        .chain(&a.lambdas)
        .any(|x| !(x.is_finite() && *x >= 0.0))
    {
        bail!("sweep: ω and λ must be finite and >= 0");
    }
    let mut base = crate::experiment::load::<R>(&a.config)?;
    if let Some(s) = &a.split {
        base.data
            .set_split(s)
            .with_context(|| format!("--split {s} with {}", a.config.display()))?;
        base.name = format!("{}-{s}", base.name);
    }
    let root = a
        .run_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-sweep", base.name)));
    std::fs::create_dir_all(&root).with_context(|| format!("creating {}", root.display()))?;
    let mut grid: Vec<(Option<f64>, Option<f64>)> = vec![(None, None)];
    for &w in &a.omegas {
        for &l in &a.lambdas {
            grid.push((Some(w), Some(l)));
        }
    }
    let mut points = Vec::new();
    for seed in 0..a.seeds {
        for &(omega, lambda) in &grid {
            let mut exp: Experiment<R> = base.clone();
            exp.sswnp = omega.map(|w| SswnpSection {
                omega: Some(w),
                lambda,
                ..base.sswnp.clone().unwrap_or_default()
            });
            let mut training = exp.training();
            training.seed = seed;
            if let Some(e) = a.epochs {
                training.epochs = e;
            }
            exp.training = Some(training);
            let resolved = exp.clone().resolved()?;
            let dir = point_dir(&root, omega, lambda, seed);
            let label = match omega {
                Some(w) => format!("sweep ω={w} λ={} seed {seed}", lambda.unwrap_or_default()),
                None => format!("sweep B seed {seed}"),
            };
            let same = crate::experiment::load::<R>(&dir.join("config.ron"))
                .ok()
                .and_then(|c| c.resolved().ok())
                .is_some_and(|c| c == resolved);
            let summary = match read_summary(&dir).filter(|_| same) {
                Some(s) => {
                    println!("[{label}] finished earlier: skipped");
                    s
                }
                None => crate::run::train(TrainArgs {
                    exp: &resolved,
                    data_dir: &a.data_dir,
                    run_dir: &dir,
                    resume: same && sswnp::train::last_checkpoint(&dir).is_some(),
                    device: &a.device,
                    label: label.clone(),
                    lines: true,
                    kill_after_epoch: None,
                })?,
            };
            let test = summary.test.context("a finished run has test numbers")?;
            let valid = crate::run::eval::<R>(
                &EvalArgs {
                    source: EvalSource::Run(dir.clone()),
                    part: "valid".into(),
                    req: EvalRequest {
                        k: test.k,
                        seed,
                        ..Default::default()
                    },
                    test_noise: vec![0.0],
                    save_predictions: None,
                    data_dir: a.data_dir.clone(),
                },
                &a.device,
            )?
            .remove(0);
            points.push(Point {
                omega,
                lambda,
                valid,
                test,
            });
            write(&root, &base, &points, &a)?;
        }
    }
    Ok(())
}

fn or_dash(s: String) -> String {
    if s.is_empty() { "–".into() } else { s }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// One grid point aggregated over its seeds.
struct Row {
    omega: Option<f64>,
    lambda: Option<f64>,
    seeds: usize,
    v_ade: f64,
    v_fde: f64,
    t_ade: f64,
    t_fde: f64,
}

/// The grid points' means over seeds, in grid order, and the selected one (lowest finite
/// validation minADE; the baseline can be it).
fn aggregate(points: &[Point]) -> (Vec<Row>, Option<usize>) {
    let mut keys: Vec<(Option<f64>, Option<f64>)> = Vec::new();
    for p in points {
        if !keys.contains(&(p.omega, p.lambda)) {
            keys.push((p.omega, p.lambda));
        }
    }
    let rows: Vec<Row> = keys
        .iter()
        .map(|&(omega, lambda)| {
            let ps: Vec<&Point> = points
                .iter()
                .filter(|p| p.omega == omega && p.lambda == lambda)
                .collect();
            Row {
                omega,
                lambda,
                seeds: ps.len(),
                v_ade: mean(ps.iter().map(|p| p.valid.min_ade)),
                v_fde: mean(ps.iter().map(|p| p.valid.min_fde)),
                t_ade: mean(ps.iter().map(|p| p.test.min_ade)),
                t_fde: mean(ps.iter().map(|p| p.test.min_fde)),
            }
        })
        .collect();
    let best = select(&rows);
    (rows, best)
}

/// The row of lowest finite validation minADE (the baseline can be it).
fn select(rows: &[Row]) -> Option<usize> {
    rows.iter()
        .enumerate()
        .filter(|(_, r)| r.v_ade.is_finite())
        .min_by(|a, b| a.1.v_ade.total_cmp(&b.1.v_ade))
        .map(|(i, _)| i)
}

/// The table's rows (Markdown) and the CSV: test numbers for the selected point and the
/// baseline only.
fn render(rows: &[Row], best: Option<usize>) -> Result<(String, String)> {
    let mut md = String::new();
    let mut csv =
        String::from("omega,lambda,seeds,valid_ade,valid_fde,test_ade,test_fde,selected\n");
    for (i, r) in rows.iter().enumerate() {
        let sel = if Some(i) == best { "**←**" } else { "" };
        let o = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_else(|| "B".into());
        let shown = Some(i) == best || r.omega.is_none();
        let t = |x: f64, digits: usize| {
            if shown {
                format!("{x:.digits$}")
            } else {
                String::new()
            }
        };
        writeln!(
            md,
            "| {} | {} | {} | {:.4} | {:.4} | {} | {} | {sel} |",
            o(r.omega),
            o(r.lambda),
            r.seeds,
            r.v_ade,
            r.v_fde,
            or_dash(t(r.t_ade, 4)),
            or_dash(t(r.t_fde, 4))
        )?;
        writeln!(
            csv,
            "{},{},{},{:.6},{:.6},{},{},{}",
            o(r.omega),
            o(r.lambda),
            r.seeds,
            r.v_ade,
            r.v_fde,
            t(r.t_ade, 6),
            t(r.t_fde, 6),
            Some(i) == best
        )?;
    }
    Ok((md, csv))
}

fn write<R: Registry>(root: &Path, base: &Experiment<R>, points: &[Point], a: &Args) -> Result<()> {
    let (rows, best) = aggregate(points);
    let first = &points[0].valid;
    let mut md = String::new();
    writeln!(
        md,
        "# ω/λ sweep: {} ({} on {})",
        base.name, first.model, first.split
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "- config `{}`, seeds 0..{}, epochs {}; every point trained by `train`, scored on the validation part ({}, K {}); selection: lowest mean validation minADE; test shown for the selected point and B only",
        a.config.display(),
        a.seeds,
        base.training().epochs.max(a.epochs.unwrap_or(0)),
        first.protocol,
        first.k
    )?;
    writeln!(
        md,
        "- `B`: the plain baseline (no SSWNP); ω = 0 is SSWNP with zero noise (consistency and the head on), not the baseline"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| ω | λ | seeds | valid minADE | valid minFDE | test minADE | test minFDE | selected |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    let (body, csv) = render(&rows, best)?;
    md.push_str(&body);
    for (name, text) in [("sweep.md", &md), ("sweep.csv", &csv)] {
        let path = root.join(name);
        let tmp = path.with_extension("partial");
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    }
    // Validation minADE against ω, one line per λ, the baseline as a flat reference line.
    let mut lambdas: Vec<f64> = rows.iter().filter_map(|r| r.lambda).collect();
    lambdas.sort_by(f64::total_cmp);
    lambdas.dedup();
    let mut series: Vec<crate::plot::Series> = lambdas
        .iter()
        .enumerate()
        .map(|(i, &l)| crate::plot::Series {
            label: format!("λ = {l}"),
            color: i + 1,
            points: rows
                .iter()
                .filter(|r| r.lambda == Some(l))
                .filter_map(|r| r.omega.map(|w| (w, r.v_ade)))
                .collect(),
        })
        .collect();
    if let Some(b) = rows.iter().find(|r| r.omega.is_none()) {
        let ws: Vec<f64> = rows.iter().filter_map(|r| r.omega).collect();
        let (lo, hi) = ws
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, c), &w| (a.min(w), c.max(w)));
        if lo <= hi {
            series.push(crate::plot::Series {
                label: "B (no SSWNP)".into(),
                color: 0,
                points: vec![(lo, b.v_ade), (hi, b.v_ade)],
            });
        }
    }
    println!("{md}");
    println!(
        "wrote {} and {}",
        root.join("sweep.md").display(),
        root.join("sweep.csv").display()
    );
    if series.iter().any(|s| !s.points.is_empty()) {
        crate::plot::lines(
            &root.join("sweep.png"),
            &format!("{}: validation minADE against ω", base.name),
            "ω",
            "validation minADE",
            &series,
        )?;
        println!("wrote {}", root.join("sweep.png").display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(omega: Option<f64>, v_ade: f64, t_ade: f64) -> Row {
        Row {
            omega,
            lambda: omega.map(|_| 0.1),
            seeds: 1,
            v_ade,
            v_fde: 2.0 * v_ade,
            t_ade,
            t_fde: 2.0 * t_ade,
        }
    }

    #[test]
    fn only_the_selected_point_and_the_baseline_show_test_numbers() {
        let _rng = crate::device_rng_lock();
        // The point with the lowest test error (ω 0.2) is not the validation's choice (ω 0.01):
        // its test number must not be printed, or a reader could choose on test.
        let rows = vec![
            row(None, 0.40, 0.50),
            row(Some(0.01), 0.35, 0.47),
            row(Some(0.2), 0.38, 0.41),
            row(Some(0.5), f64::NAN, 0.30),
        ];
        let best = select(&rows);
        assert_eq!(best, Some(1));
        let (md, csv) = render(&rows, best).unwrap();
        assert!(
            md.contains("| B | B | 1 | 0.4000 | 0.8000 | 0.5000 | 1.0000 |  |"),
            "{md}"
        );
        assert!(
            md.contains("| 0.01 | 0.1 | 1 | 0.3500 | 0.7000 | 0.4700 | 0.9400 | **←** |"),
            "{md}"
        );
        assert!(
            md.contains("| 0.2 | 0.1 | 1 | 0.3800 | 0.7600 | – | – |  |"),
            "{md}"
        );
        assert!(!md.contains("0.41") && !csv.contains("0.41"), "{md}\n{csv}");
        assert!(
            !md.contains("0.30") && !csv.contains("0.3000"),
            "{md}\n{csv}"
        );
        assert!(
            csv.contains("\n0.2,0.1,1,0.380000,0.760000,,,false\n"),
            "{csv}"
        );
    }
}
