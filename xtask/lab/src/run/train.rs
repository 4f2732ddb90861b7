//! `train`: a resolved experiment into a run directory (locked while it trains), fitted,
//! tested with the model's own protocol, `summary.json` written.

use super::*;

/// Options of one `train`.
pub struct TrainArgs<'a, R> {
    pub exp: &'a Experiment<R>,
    pub data_dir: &'a Path,
    pub run_dir: &'a Path,
    pub resume: bool,
    pub device: &'a Device,
    /// Label of the per-epoch lines (off a terminal).
    pub label: String,
    /// Force one line per epoch even on a terminal (reproduce runs many trainings).
    pub lines: bool,
    /// Exit the process right after this epoch's line, as an interruption would.
    pub kill_after_epoch: Option<usize>,
}

/// Fails when `exp` may not be trained in `run_dir` because the directory's `config.ron` says
/// another config: on `--resume` always, otherwise when the directory holds results (a summary
/// or a checkpoint) that training would overwrite, e.g. after a default changed. The error
/// names the lines that differ.
pub(super) fn refuse_other_config<R: Registry>(
    run_dir: &Path,
    exp: &Experiment<R>,
    resume: bool,
) -> Result<()> {
    let ron_path = run_dir.join("config.ron");
    let has_results =
        run_dir.join("summary.json").exists() || sswnp::train::last_checkpoint(run_dir).is_some();
    if !ron_path.exists() || !(resume || has_results) {
        return Ok(());
    }
    let old = match crate::experiment::load::<R>(&ron_path) {
        // Resolved again: a field added since it was written takes the value it then meant.
        Ok(old) if old.clone().resolved().is_ok_and(|old| old == *exp) => return Ok(()),
        Ok(old) => crate::experiment::to_ron(&old),
        Err(e) if resume => return Err(e),
        Err(e) => format!("(unreadable: {e:#})"),
    };
    let new = crate::experiment::to_ron(exp);
    let (o, n): (Vec<&str>, Vec<&str>) = (old.lines().collect(), new.lines().collect());
    let diff: Vec<String> = if o.len() == n.len() {
        o.iter()
            .zip(&n)
            .filter(|(a, b)| a != b)
            .map(|(a, b)| format!("  was {}\n  now {}", a.trim(), b.trim()))
            .collect()
    } else {
        vec![format!("  was:\n{old}\n  now:\n{new}")]
    };
    if resume {
        bail!(
            "{}: --resume with a different config than the run was started with; use another \
             --run-dir or the same config. Differences:\n{}",
            ron_path.display(),
            diff.join("\n")
        )
    }
    bail!(
        "{} holds a run of another config than this one; training here would overwrite its \
         results. Move the directory away (or train with the config it was started with, e.g. \
         the build that started it). Differences:\n{}",
        run_dir.display(),
        diff.join("\n")
    )
}

/// `train`: writes the resolved config, trains, evaluates on the test part with the model's
/// own protocol and writes `summary.json`. A run that diverges (non-finite loss with the
/// default policy) writes a summary saying where and returns the error.
pub fn train<R: Registry>(a: TrainArgs<'_, R>) -> Result<TrainSummary> {
    let exp = a.exp.clone().resolved()?;
    std::fs::create_dir_all(a.run_dir)
        .with_context(|| format!("creating {}", a.run_dir.display()))?;
    // Held until this function returns: a second process on the same directory (e.g.
    // `reproduce` started twice) would interleave its epochs and checkpoints with ours.
    let _lock = lock_run_dir(a.run_dir)?;
    let ron_path = a.run_dir.join("config.ron");
    refuse_other_config(a.run_dir, &exp, a.resume)?;
    // A stale summary must not describe this run if it is interrupted.
    let _ = std::fs::remove_file(a.run_dir.join("summary.json"));
    write_atomic(&ron_path, &crate::experiment::to_ron(&exp))?;
    write_atomic(
        &a.run_dir.join("config.json"),
        &serde_json::to_string_pretty(&exp)?,
    )?;
    let data = datasource::load(&exp.data, a.data_dir)?;
    tracing::info!(
        model = exp.model.name(),
        train = data.train.len(),
        valid = data.valid.len(),
        test = data.test.len(),
        "scenes"
    );
    exp.model.visit(TrainVisit {
        exp: &exp,
        data,
        a: &a,
    })
}

/// The file whose exclusive lock marks a run directory as being trained.
pub const LOCK_FILE: &str = "train.lock";

/// Takes the run directory's training lock, or fails naming the directory when another
/// process holds it. The operating system releases it when the file is closed or the process
/// ends, so a killed run never leaves a stale lock behind.
pub fn lock_run_dir(run_dir: &Path) -> Result<std::fs::File> {
    let path = run_dir.join(LOCK_FILE);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => bail!(
            "{}: another process is training this run directory (it holds {}); wait for it \
             to finish or stop it, then run again",
            run_dir.display(),
            path.display()
        ),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("locking {}", path.display()))
        }
    }
}

/// One line of `<run dir>/epoch-times.csv`: the wall time of one epoch, training and
/// validation, as the process that trained it measured it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpochTime {
    /// 1-based epoch.
    pub epoch: usize,
    /// Seconds since the previous epoch ended in this process (or since the process began
    /// training, for its first epoch).
    pub seconds: f64,
    /// The first epoch of its process: its time includes the start-up (data, checkpoint).
    pub first_in_process: bool,
}

pub(super) const EPOCH_TIMES: &str = "epoch-times.csv";

/// Appends one line to `epoch-times.csv` per finished epoch. Appending (never rewriting) keeps
/// earlier sessions' lines; an epoch trained again after an interruption gets a second line,
/// and the newest wins when read.
pub(super) struct EpochTimer {
    pub(super) path: PathBuf,
    pub(super) last: Instant,
    pub(super) first: bool,
}

impl EpochTimer {
    fn new(run_dir: &Path) -> Self {
        Self {
            path: run_dir.join(EPOCH_TIMES),
            last: Instant::now(),
            first: true,
        }
    }

    fn epoch_done(&mut self, epoch: usize) {
        use std::io::Write;
        let seconds = self.last.elapsed().as_secs_f64();
        self.last = Instant::now();
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let new = !self.path.exists();
        let line = format!("{epoch},{seconds:.3},{},{unix}\n", u8::from(self.first));
        self.first = false;
        let written = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .and_then(|mut f| {
                if new {
                    f.write_all(b"epoch,seconds,first_in_process,unix_time\n")?;
                }
                f.write_all(line.as_bytes())
            });
        // A timing line is not worth stopping a training for.
        if let Err(e) = written {
            tracing::warn!(path = %self.path.display(), error = %e, "epoch time not written");
        }
    }
}

/// The epoch times of a run directory, one per epoch (the newest line of an epoch wins),
/// in epoch order; lines that do not parse are skipped.
pub fn read_epoch_times(run_dir: &Path) -> Vec<EpochTime> {
    let Ok(text) = std::fs::read_to_string(run_dir.join(EPOCH_TIMES)) else {
        return Vec::new();
    };
    let mut by_epoch = std::collections::BTreeMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let (Some(e), Some(s), Some(first)) = (f.first(), f.get(1), f.get(2)) else {
            continue;
        };
        let (Ok(epoch), Ok(seconds)) = (e.parse::<usize>(), s.parse::<f64>()) else {
            continue;
        };
        if seconds.is_finite() {
            by_epoch.insert(
                epoch,
                EpochTime {
                    epoch,
                    seconds,
                    first_in_process: *first == "1",
                },
            );
        }
    }
    by_epoch.into_values().collect()
}

pub(super) struct TrainVisit<'a, R> {
    pub(super) exp: &'a Experiment<R>,
    pub(super) data: Splits,
    pub(super) a: &'a TrainArgs<'a, R>,
}

impl<R: Registry> ModelVisitor for TrainVisit<'_, R> {
    type Output = Result<TrainSummary>;
    fn visit<M: Model>(self, spec: &M::Spec) -> Result<TrainSummary> {
        let TrainVisit { exp, data, a } = self;
        let source = data.source.clone();
        let training = exp.training();
        let ad = a.device.clone().autodiff();
        let model = training.seeded(&ad, |ad| -> Result<_> {
            let p = M::build(spec, data.shape, ad)?;
            Ok(exp.sswnp_config()?.init(p, data.shape.t_obs, ad)?)
        })?;
        let renderer: Option<Box<dyn burn::train::renderer::MetricsRenderer>> =
            if std::io::stdout().is_terminal() && !a.lines && a.kill_after_epoch.is_none() {
                None
            } else {
                let kill_after = a.kill_after_epoch;
                let mut timer = EpochTimer::new(a.run_dir);
                let r = EpochLogRenderer::new(Box::new(std::io::stdout()), a.label.clone())
                    .with_epoch_hook(Box::new(move |epoch| {
                        timer.epoch_done(epoch);
                        if kill_after == Some(epoch) {
                            eprintln!("--kill-after-epoch {epoch}: exiting now, as a kill would");
                            std::process::exit(137);
                        }
                    }));
                Some(Box::new(r))
            };
        let opts = FitOptions {
            dir: a.run_dir.to_path_buf(),
            resume: a.resume,
            renderer,
        };
        let start = Instant::now();
        let first_epoch = if a.resume {
            sswnp::train::last_checkpoint(a.run_dir).unwrap_or(0)
        } else {
            0
        };
        let fitted = fit(
            model,
            Arc::new(data.train),
            Arc::new(data.valid),
            &training,
            opts,
            a.device,
        );
        let train_s = start.elapsed().as_secs_f64();
        let (best, report) = match fitted {
            Ok(x) => x,
            Err(TrainError::NonFinite(event)) => {
                let s = TrainSummary {
                    fit: None,
                    diverged: Some(event.clone()),
                    test: None,
                    wall_s: train_s,
                    epoch_s: 0.0,
                    data: source,
                    test_by: Vec::new(),
                };
                write_atomic(
                    &a.run_dir.join("summary.json"),
                    &serde_json::to_string_pretty(&s)?,
                )?;
                return Err(TrainError::NonFinite(event)).with_context(|| a.label.clone());
            }
            Err(e) => return Err(e).with_context(|| format!("training {}", a.label)),
        };
        let epochs_here = report.last_epoch.saturating_sub(first_epoch).max(1);
        let timed: Vec<EpochTime> = read_epoch_times(a.run_dir)
            .into_iter()
            .filter(|t| t.epoch <= report.last_epoch)
            .collect();
        let epoch_s = if timed.is_empty() {
            train_s / epochs_here as f64
        } else {
            timed.iter().map(|t| t.seconds).sum::<f64>() / timed.len() as f64
        };
        let req = eval_request::<M, _>(exp, training.seed);
        let test = M::evaluate(&best, &data.test, &req, a.device)?.named(
            M::NAME,
            exp.data.dataset(),
            &format!("{}/test", exp.data.split()),
        );
        let mut test_by = Vec::new();
        for other in report
            .best_by
            .iter()
            .filter(|b| b.selection != report.selection)
        {
            let t = if other.epoch == report.best_epoch {
                test.clone()
            } else {
                let m = sswnp::train::load_module_checked(best.clone(), &other.model)?;
                M::evaluate(&m, &data.test, &req, a.device)?.named(
                    M::NAME,
                    exp.data.dataset(),
                    &format!("{}/test", exp.data.split()),
                )
            };
            test_by.push(SelectedTest {
                selection: other.selection,
                epoch: other.epoch,
                test: t,
            });
        }
        let s = TrainSummary {
            fit: Some(report.clone()),
            diverged: None,
            test: Some(test.clone()),
            wall_s: start.elapsed().as_secs_f64(),
            epoch_s,
            data: source,
            test_by,
        };
        write_atomic(
            &a.run_dir.join("summary.json"),
            &serde_json::to_string_pretty(&s)?,
        )?;
        println!(
            "[{}] done in {:.1}s: best epoch {}/{} (valid loss {:.4}{}); test {}",
            a.label,
            s.wall_s,
            report.best_epoch,
            report.last_epoch,
            report.best_valid_loss,
            if report.skipped_steps > 0 {
                format!(", {} non-finite steps skipped", report.skipped_steps)
            } else {
                String::new()
            },
            test.table().replace('\n', "\n    ")
        );
        println!("[{}] run directory: {}", a.label, a.run_dir.display());
        Ok(s)
    }
}
