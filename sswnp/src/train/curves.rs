//! Reading the learning curves burn-train's file logger leaves in a run directory.
//!
//! `<dir>/<split>/epoch-<N>/<metric>.log` has one `value,count` line per batch and, last, the
//! epoch aggregate `value,final`. A finished run also has `<dir>/curves.csv`, the epoch values
//! alone, which is what [`read_curves`] reads when the log folders are gone (a finished run
//! carried without its per-batch logs).

use std::path::Path;

/// One epoch's aggregate of one metric.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    /// 1-based epoch.
    pub epoch: usize,
    /// Epoch value.
    pub value: f64,
}

/// A metric's per-epoch values in one split.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// `train` or `valid`.
    pub split: String,
    /// Metric name (file stem).
    pub metric: String,
    /// Points in epoch order.
    pub points: Vec<CurvePoint>,
}

fn epoch_dirs(dir: &Path, split: &str) -> Vec<(usize, std::path::PathBuf)> {
    let mut v: Vec<_> = std::fs::read_dir(dir.join(split))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let n: usize = e
                .file_name()
                .to_str()?
                .strip_prefix("epoch-")?
                .parse()
                .ok()?;
            Some((n, e.path()))
        })
        .collect();
    v.sort();
    v
}

/// The epoch aggregate in one metric log: the `value,final` line, else the mean of the batch
/// lines (an epoch cut short has no final line).
fn epoch_value(text: &str) -> Option<f64> {
    let mut sum = 0.0;
    let mut n = 0usize;
    for line in text.lines() {
        let (v, tag) = line.split_once(',')?;
        let v: f64 = v.trim().parse().ok()?;
        if tag.trim() == "final" {
            return Some(v);
        }
        sum += v;
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

/// `(epoch, value)` of one metric in one split, in epoch order.
pub fn epoch_values(dir: &Path, split: &str, metric: &str) -> Vec<(usize, f64)> {
    epoch_dirs(dir, split)
        .into_iter()
        .filter_map(|(e, p)| {
            let text = std::fs::read_to_string(p.join(format!("{metric}.log"))).ok()?;
            Some((e, epoch_value(&text)?))
        })
        .collect()
}

/// The file of a run directory that keeps every curve's epoch values.
pub const CURVES_CSV: &str = "curves.csv";

/// Writes `<dir>/curves.csv` (`split,metric,epoch,value`, one line per epoch value) from the
/// run's logs.
pub fn write_curves_csv(dir: &Path) -> std::io::Result<()> {
    let mut text = String::from("split,metric,epoch,value\n");
    for c in read_log_curves(dir) {
        for p in &c.points {
            text += &format!("{},{},{},{}\n", c.split, c.metric, p.epoch, p.value);
        }
    }
    let tmp = dir.join("curves.csv.partial");
    std::fs::write(&tmp, text)?;
    std::fs::rename(tmp, dir.join(CURVES_CSV))
}

fn read_csv_curves(dir: &Path) -> Vec<Curve> {
    let Ok(text) = std::fs::read_to_string(dir.join(CURVES_CSV)) else {
        return Vec::new();
    };
    let mut out: Vec<Curve> = Vec::new();
    for line in text.lines().skip(1) {
        // The metric is the middle field and may itself hold commas.
        let Some((split, rest)) = line.split_once(',') else {
            continue;
        };
        let mut tail = rest.rsplitn(3, ',');
        let (Some(value), Some(epoch), Some(metric)) = (tail.next(), tail.next(), tail.next())
        else {
            continue;
        };
        let (Ok(epoch), Ok(value)) = (epoch.parse(), value.parse()) else {
            continue;
        };
        let point = CurvePoint { epoch, value };
        match out
            .iter_mut()
            .find(|c| c.split == split && c.metric == metric)
        {
            Some(c) => c.points.push(point),
            None => out.push(Curve {
                split: split.into(),
                metric: metric.into(),
                points: vec![point],
            }),
        }
    }
    out
}

/// Every curve of a run directory (both splits, every metric found): from its logs, else from
/// its `curves.csv`.
pub fn read_curves(dir: &Path) -> Vec<Curve> {
    let logs = read_log_curves(dir);
    if logs.is_empty() {
        read_csv_curves(dir)
    } else {
        logs
    }
}

fn read_log_curves(dir: &Path) -> Vec<Curve> {
    let mut out = Vec::new();
    for split in ["train", "valid"] {
        let mut metrics: Vec<String> = epoch_dirs(dir, split)
            .iter()
            .flat_map(|(_, p)| std::fs::read_dir(p).into_iter().flatten().flatten())
            .filter_map(|e| {
                e.file_name()
                    .to_str()?
                    .strip_suffix(".log")
                    .map(str::to_owned)
            })
            .collect();
        metrics.sort();
        metrics.dedup();
        for m in metrics {
            let points = epoch_values(dir, split, &m)
                .into_iter()
                .map(|(epoch, value)| CurvePoint { epoch, value })
                .collect();
            out.push(Curve {
                split: split.into(),
                metric: m,
                points,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn final_line_wins_and_partial_epochs_average() {
        assert_eq!(epoch_value("1.0,4\n3.0,4\n2.5,final\n"), Some(2.5));
        assert_eq!(epoch_value("1.0,4\n3.0,4\n"), Some(2.0));
        assert_eq!(epoch_value(""), None);
        assert_eq!(epoch_value("x,1\n"), None);
    }

    #[test]
    fn reads_a_run_directory() {
        let d = tempfile::tempdir().unwrap();
        for (e, v) in [(1, "0.5"), (2, "0.25"), (10, "0.125")] {
            let p = d.path().join("valid").join(format!("epoch-{e}"));
            std::fs::create_dir_all(&p).unwrap();
            std::fs::write(p.join("Loss.log"), format!("9,1\n{v},final\n")).unwrap();
        }
        assert_eq!(
            epoch_values(d.path(), "valid", "Loss"),
            vec![(1, 0.5), (2, 0.25), (10, 0.125)]
        );
        let c = read_curves(d.path());
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].metric, "Loss");
        assert_eq!(c[0].points.len(), 3);
        // Without the logs, the same curves come from curves.csv.
        write_curves_csv(d.path()).unwrap();
        std::fs::remove_dir_all(d.path().join("valid")).unwrap();
        assert_eq!(read_curves(d.path()), c);
        let csv = std::fs::read_to_string(d.path().join(CURVES_CSV)).unwrap();
        assert_eq!(
            csv,
            "split,metric,epoch,value\nvalid,Loss,1,0.5\nvalid,Loss,2,0.25\nvalid,Loss,10,0.125\n"
        );
    }
}
