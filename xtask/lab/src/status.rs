//! `status`: where the run directories under a folder stand, finished or not: epochs with a
//! complete checkpoint against the config's maximum, validation loss so far, wall time per
//! epoch (from `epoch-times.csv`, so across sessions and machines), and an estimate of what is
//! left. Long trainings are resumed over several sessions; this says how far each one is
//! without starting it.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::run::{EpochTime, read_epoch_times, read_summary};

/// One run directory's state.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStatus {
    /// The directory, relative to the folder searched.
    pub dir: PathBuf,
    /// The config's maximum epochs (`None`: config unreadable).
    pub max_epochs: Option<usize>,
    /// The newest epoch with a complete checkpoint.
    pub checkpoint_epoch: Option<usize>,
    /// `(epoch, validation loss)` of the lowest validation loss logged.
    pub best_valid: Option<(usize, f64)>,
    /// `(epoch, validation loss)` of the newest epoch logged.
    pub last_valid: Option<(usize, f64)>,
    /// Timed epochs (one per epoch, the newest line wins).
    pub times: Vec<EpochTime>,
    /// `finished`, `diverged` or `in progress`.
    pub state: &'static str,
    /// Test minADE / minFDE of a finished run.
    pub test: Option<(f64, f64)>,
}

impl RunStatus {
    /// Mean seconds per timed epoch.
    pub fn mean_epoch_s(&self) -> Option<f64> {
        (!self.times.is_empty())
            .then(|| self.times.iter().map(|t| t.seconds).sum::<f64>() / self.times.len() as f64)
    }

    /// Seconds left if the run trains to its maximum epochs at the mean epoch time (early
    /// stopping may end it sooner).
    pub fn remaining_s(&self) -> Option<f64> {
        if self.state != "in progress" {
            return Some(0.0);
        }
        let left = self
            .max_epochs?
            .saturating_sub(self.checkpoint_epoch.unwrap_or(0));
        Some(left as f64 * self.mean_epoch_s()?)
    }
}

/// Reads one run directory (one holding a `config.ron`).
pub fn run_status<R: crate::registry::Registry>(root: &Path, dir: &Path) -> RunStatus {
    let max_epochs = crate::experiment::load::<R>(&dir.join("config.ron"))
        .ok()
        .map(|e| e.training().epochs);
    let valid: Vec<(usize, f64)> = sswnp::train::read_curves(dir)
        .into_iter()
        .find(|c| c.split == "valid" && c.metric == "Loss")
        .map(|c| c.points.iter().map(|p| (p.epoch, p.value)).collect())
        .unwrap_or_default();
    let best_valid = valid
        .iter()
        .copied()
        .filter(|(_, v)| v.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let summary = read_summary(dir);
    let (state, test) = match &summary {
        Some(s) if s.diverged.is_some() => ("diverged", None),
        Some(s) => ("finished", s.test.as_ref().map(|t| (t.min_ade, t.min_fde))),
        None => ("in progress", None),
    };
    RunStatus {
        dir: dir.strip_prefix(root).unwrap_or(dir).to_path_buf(),
        max_epochs,
        // A finished run carried without its epoch checkpoints still trained its epochs.
        checkpoint_epoch: sswnp::train::last_checkpoint(dir).or_else(|| {
            summary
                .as_ref()
                .and_then(|s| s.fit.as_ref())
                .map(|f| f.last_epoch)
        }),
        best_valid,
        last_valid: valid.last().copied(),
        times: read_epoch_times(dir),
        state,
        test,
    }
}

/// Every run directory under `root` (depth first, sorted), `root` itself included.
pub fn find_runs(root: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        if d.join("config.ron").is_file() {
            out.push(d);
            continue;
        }
        let entries = match std::fs::read_dir(&d) {
            Ok(e) => e,
            Err(e) if d == root => {
                return Err(e).with_context(|| format!("reading {}", root.display()));
            }
            Err(_) => continue,
        };
        for e in entries.flatten() {
            if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                stack.push(e.path());
            }
        }
    }
    out.sort();
    Ok(out)
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_else(|| "–".into())
}

fn loss(v: Option<(usize, f64)>) -> String {
    v.map(|(e, l)| format!("{l:.3} @{e}"))
        .unwrap_or_else(|| "–".into())
}

fn hours(s: Option<f64>) -> String {
    s.map(|s| format!("{:.1}", s / 3600.0))
        .unwrap_or_else(|| "–".into())
}

/// Writes the status table of every run under `root`.
pub fn write_status<R: crate::registry::Registry>(
    root: &Path,
    out: &mut dyn Write,
) -> Result<usize> {
    let runs: Vec<RunStatus> = find_runs(root)?
        .iter()
        .map(|d| run_status::<R>(root, d))
        .collect();
    let w = runs
        .iter()
        .map(|r| r.dir.display().to_string().chars().count())
        .max()
        .unwrap_or(0)
        .max(3);
    writeln!(
        out,
        "{:<w$} {:>11} {:>8} {:>16} {:>16} {:>12} {:>8} {:>17}",
        "run",
        "state",
        "epochs",
        "valid best",
        "valid last",
        "s/epoch (n)",
        "left h",
        "test ADE/FDE"
    )?;
    for r in &runs {
        let epochs = format!("{}/{}", opt(r.checkpoint_epoch), opt(r.max_epochs));
        let per_epoch = r
            .mean_epoch_s()
            .map(|s| format!("{s:.0} ({})", r.times.len()))
            .unwrap_or_else(|| "–".into());
        let test = r
            .test
            .map(|(a, f)| format!("{a:.3}/{f:.3}"))
            .unwrap_or_else(|| "–".into());
        writeln!(
            out,
            "{:<w$} {:>11} {:>8} {:>16} {:>16} {:>12} {:>8} {:>17}",
            r.dir.display(),
            r.state,
            epochs,
            loss(r.best_valid),
            loss(r.last_valid),
            per_epoch,
            hours(r.remaining_s()),
            test
        )?;
    }
    if runs
        .iter()
        .any(|r| r.times.iter().any(|t| t.first_in_process))
    {
        writeln!(
            out,
            "(s/epoch: mean over the epochs in each run's epoch-times.csv, whichever machine \
             trained them; the first epoch of each process includes its start-up. left h: the \
             epochs to the config's maximum at that mean; early stopping may end a run sooner)"
        )?;
    }
    Ok(runs.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::ModelSpec;

    /// A run directory as `train` leaves it part-way: config, two complete checkpoints, the
    /// validation curve and epoch times (epoch 2 timed twice: resumed after an interruption).
    fn fake_run(dir: &Path) {
        let exp = crate::experiment::load::<ModelSpec>(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/synthetic-gru.ron"
        )))
        .unwrap();
        std::fs::create_dir_all(dir.join("checkpoint")).unwrap();
        std::fs::write(dir.join("config.ron"), crate::experiment::to_ron(&exp)).unwrap();
        for e in 1..=2 {
            for f in ["model", "optim", "scheduler"] {
                std::fs::write(dir.join(format!("checkpoint/{f}-{e}.bpk")), b"x").unwrap();
            }
        }
        for (e, v) in [(1, 5.0), (2, 3.0), (3, 4.0)] {
            let d = dir.join(format!("valid/epoch-{e}"));
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("Loss.log"), format!("{v},final\n")).unwrap();
        }
        std::fs::write(
            dir.join("epoch-times.csv"),
            "epoch,seconds,first_in_process,unix_time\n1,100,1,10\n2,900,0,20\n2,300,1,30\n",
        )
        .unwrap();
    }

    #[test]
    fn reports_progress_best_loss_and_time_left() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("a/b/B-seed0");
        fake_run(&run);
        assert_eq!(find_runs(tmp.path()).unwrap(), vec![run.clone()]);
        let max = crate::experiment::load::<ModelSpec>(&run.join("config.ron"))
            .unwrap()
            .training()
            .epochs;
        let s = run_status::<ModelSpec>(tmp.path(), &run);
        assert_eq!(s.dir, Path::new("a/b/B-seed0"));
        assert_eq!(s.state, "in progress");
        assert_eq!(s.max_epochs, Some(max));
        assert_eq!(s.checkpoint_epoch, Some(2));
        assert_eq!(s.best_valid, Some((2, 3.0)));
        assert_eq!(s.last_valid, Some((3, 4.0)));
        // Epoch 2's newer line (300 s) replaces the interrupted try's.
        assert_eq!(s.mean_epoch_s(), Some(200.0));
        assert_eq!(s.remaining_s(), Some((max - 2) as f64 * 200.0));
        let mut text = Vec::new();
        assert_eq!(write_status::<ModelSpec>(tmp.path(), &mut text).unwrap(), 1);
        let text = String::from_utf8(text).unwrap();
        assert!(text.contains("a/b/B-seed0"), "{text}");
        assert!(text.contains(&format!("2/{max}")), "{text}");
        assert!(text.contains("3.000 @2"), "{text}");
    }

    #[test]
    fn a_missing_folder_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        let err = write_status::<ModelSpec>(&tmp.path().join("nope"), &mut Vec::new()).unwrap_err();
        assert!(format!("{err:#}").contains("nope"), "{err:#}");
    }
}
