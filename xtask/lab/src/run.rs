//! `train` and `eval`: everything between a config file and a run directory, for any model of
//! the registry.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::eval::{EvalOptions, PredictionWriter, evaluate};
use sswnp::train::{
    EpochLogRenderer, FitOptions, FitReport, NonFiniteEvent, Selection, TrainError, fit,
};
use sswnp::{Scene, Sswnp};

use crate::datasource::{self, Splits};
use crate::experiment::Experiment;
use crate::registry::{DataShape, EvalRequest, Model, ModelVisitor, Registry};
use crate::report::EvalJson;

/// What `train` leaves in `summary.json`; `reproduce` builds its tables from these.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainSummary {
    /// The fit (absent when the run diverged).
    pub fit: Option<FitReport>,
    /// Where the run diverged, when it stopped on a non-finite value.
    #[serde(default)]
    pub diverged: Option<NonFiniteEvent>,
    /// The test evaluation with the model's own protocol (absent when the run diverged).
    pub test: Option<EvalJson>,
    /// Wall time of training and evaluation in this process (s).
    pub wall_s: f64,
    /// Mean wall time of one epoch (s), training and validation: over the epochs of
    /// `epoch-times.csv` (every process that trained the run, across resumes), else over this
    /// process's epochs.
    #[serde(default)]
    pub epoch_s: f64,
    /// Where the scenes came from (e.g. `eth-ucy/zara1`, `socialvae-rebound`).
    #[serde(default)]
    pub data: String,
    /// The same test evaluation of the model the other selection rule keeps
    /// (`FitReport::best_by`), so a table can be rebuilt under either rule.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub test_by: Vec<SelectedTest>,
}

/// The test evaluation of one selection rule's model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SelectedTest {
    pub selection: Selection,
    pub epoch: usize,
    pub test: EvalJson,
}

impl TrainSummary {
    /// The test numbers of the model that `selection` keeps (`None`: the run's own rule).
    pub fn test_under(&self, selection: Option<Selection>) -> Option<&EvalJson> {
        let own = self.fit.as_ref().map(|f| f.selection);
        match selection {
            None => self.test.as_ref(),
            Some(s) if Some(s) == own => self.test.as_ref(),
            Some(s) => self
                .test_by
                .iter()
                .find(|t| t.selection == s)
                .map(|t| &t.test),
        }
    }

    /// The best epoch under `selection` (`None`: the run's own rule).
    pub fn best_epoch_under(&self, selection: Option<Selection>) -> Option<usize> {
        let fit = self.fit.as_ref()?;
        match selection {
            None => Some(fit.best_epoch),
            Some(s) => fit
                .best_by
                .iter()
                .find(|b| b.selection == s)
                .map(|b| b.epoch),
        }
    }
}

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

/// Reads `summary.json` of a run directory, if the run has finished.
pub fn read_summary(run_dir: &Path) -> Option<TrainSummary> {
    let text = std::fs::read_to_string(run_dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// Fails when `exp` may not be trained in `run_dir` because the directory's `config.ron` says
/// another config: on `--resume` always, otherwise when the directory holds results (a summary
/// or a checkpoint) that training would overwrite, e.g. after a default changed. The error
/// names the lines that differ.
fn refuse_other_config<R: Registry>(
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
        Ok(old) if old == *exp => return Ok(()),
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

const EPOCH_TIMES: &str = "epoch-times.csv";

/// Appends one line to `epoch-times.csv` per finished epoch. Appending (never rewriting) keeps
/// earlier sessions' lines; an epoch trained again after an interruption gets a second line,
/// and the newest wins when read.
struct EpochTimer {
    path: PathBuf,
    last: Instant,
    first: bool,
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

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

struct TrainVisit<'a, R> {
    exp: &'a Experiment<R>,
    data: Splits,
    a: &'a TrainArgs<'a, R>,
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

/// `--selection`: `loss` or `min-ade`.
pub fn parse_selection(s: &str) -> Result<Selection, String> {
    match s {
        "loss" => Ok(Selection::ValidLoss),
        "min-ade" => Ok(Selection::ValidMinAde),
        _ => Err(format!("`{s}`: expected loss or min-ade")),
    }
}

/// The evaluation `train` and `reproduce` run at the end: the model's protocol, the
/// experiment's `eval` section.
fn eval_request<M: Model, R>(exp: &Experiment<R>, seed: u64) -> EvalRequest {
    let e = &exp.eval;
    EvalRequest {
        k: e.k.unwrap_or(M::K),
        protocol: e.protocol.clone(),
        repeats: e.repeats,
        seed,
        ..Default::default()
    }
}

/// `--protocol decode`: for every model, the core's i.i.d. best-of-K over `Predictor::decode`
/// samples (per-agent minimum), which also scores TrajNet++ collisions where scenes have
/// neighbours.
pub const DECODE_PROTOCOL: &str = "decode";
const DECODE_LABEL: &str = "decode (the core's i.i.d. samples of Predictor::decode)";

/// Where `eval` reads its model from.
pub enum EvalSource {
    /// A run directory written by `train` (its `config.ron` and `best.bpk`).
    Run(PathBuf),
    /// A run directory's checkpoint after `epoch` (`checkpoint/model-<epoch>.bpk`).
    RunEpoch { dir: PathBuf, epoch: usize },
    /// The model a run directory keeps under a selection rule (`best-valid-loss.bpk`,
    /// `best-valid-min-ade.bpk`).
    RunSelected { dir: PathBuf, selection: Selection },
    /// Official weights of a registered model on a data split.
    Checkpoint {
        model: String,
        checkpoint: PathBuf,
        split: String,
    },
}

/// Options of `eval`.
pub struct EvalArgs {
    pub source: EvalSource,
    /// `train`, `valid` or `test`.
    pub part: String,
    pub req: EvalRequest,
    /// Test-noise levels (0: the clean environment); one result per level.
    pub test_noise: Vec<f64>,
    pub save_predictions: Option<PathBuf>,
    pub data_dir: PathBuf,
}

/// A run directory's weights: its `best.bpk`, or the checkpoint after `epoch`.
fn run_weights(dir: &Path, epoch: Option<usize>) -> Result<PathBuf> {
    let Some(epoch) = epoch else {
        let best = dir.join("best.bpk");
        if !best.exists() {
            bail!("{}: no best.bpk; has the run finished?", best.display());
        }
        return Ok(best);
    };
    let w = dir.join(format!("checkpoint/model-{epoch}.bpk"));
    if !w.exists() {
        let kept = sswnp::train::complete_checkpoint_epochs(dir);
        bail!(
            "{}: no checkpoint after epoch {epoch}; the run keeps epochs {kept:?}",
            w.display()
        );
    }
    Ok(w)
}

/// `eval`: one result per test-noise level.
pub fn eval<R: Registry>(a: &EvalArgs, device: &Device) -> Result<Vec<EvalJson>> {
    let (model_spec, exp_data, weights, official, sswnp) = match &a.source {
        EvalSource::Run(dir)
        | EvalSource::RunEpoch { dir, .. }
        | EvalSource::RunSelected { dir, .. } => {
            let exp = crate::experiment::load::<R>(&dir.join("config.ron"))?;
            let weights = match &a.source {
                EvalSource::RunEpoch { epoch, .. } => run_weights(dir, Some(*epoch))?,
                EvalSource::RunSelected { selection, .. } => {
                    let w = dir.join(selection.file_name());
                    if !w.exists() {
                        bail!(
                            "{}: no such file; runs trained before both rules' models were kept, \
                             or with valid_k 0 (no minADE rule), have only best.bpk",
                            w.display()
                        );
                    }
                    w
                }
                _ => run_weights(dir, None)?,
            };
            let sswnp = exp.sswnp_config()?;
            (exp.model, exp.data, weights, false, sswnp)
        }
        EvalSource::Checkpoint {
            model,
            checkpoint,
            split,
        } => {
            let spec = R::named(model)?;
            // The official weights of the registered ETH-UCY baselines; a model trained on
            // another benchmark would name its data here.
            let data = crate::datasource::DataSpec::EthUcy(crate::datasource::EthUcySpec {
                split: split.clone(),
                max_windows: None,
            });
            let baseline = sswnp::SswnpConfig::baseline();
            (spec, data, checkpoint.clone(), true, baseline)
        }
    };
    let data = datasource::load(&exp_data, &a.data_dir)?;
    let shape = data.shape;
    let scenes = data.part(&a.part)?;
    model_spec.visit(EvalVisit {
        a,
        scenes: &scenes,
        shape,
        weights: &weights,
        official,
        sswnp,
        dataset: exp_data.dataset(),
        split: format!("{}/{}", exp_data.split(), a.part),
        device,
    })
}

struct EvalVisit<'a> {
    a: &'a EvalArgs,
    scenes: &'a [Scene],
    shape: DataShape,
    weights: &'a Path,
    official: bool,
    sswnp: sswnp::SswnpConfig,
    dataset: &'static str,
    split: String,
    device: &'a Device,
}

impl ModelVisitor for EvalVisit<'_> {
    type Output = Result<Vec<EvalJson>>;
    fn visit<M: Model>(self, spec: &M::Spec) -> Result<Vec<EvalJson>> {
        let d = self.device;
        let model: Sswnp<M::P> = if self.official {
            let p = M::load_official(spec, self.weights, d)?;
            sswnp::SswnpConfig::baseline().init(p, self.shape.t_obs, d)?
        } else {
            let p = M::build(spec, self.shape, d)?;
            let m = self.sswnp.init(p, self.shape.t_obs, d)?;
            sswnp::train::load_module_checked(m, self.weights)?
        };
        let mut req = self.a.req.clone();
        if req.k == 0 {
            req.k = M::K;
        }
        let mut out = Vec::new();
        for &omega in &self.a.test_noise {
            // The core's noisy test environment, applied to the scenes so that every protocol
            // (including a model's own sampler) sees the same noisy observations.
            let scenes: Vec<Scene> = self
                .scenes
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    sswnp::eval::noisy_scene(
                        s,
                        omega,
                        sswnp::eval::test_noise_seed(self.a.req.seed, i),
                    )
                })
                .collect();
            let r = if req.protocol.as_deref() == Some(DECODE_PROTOCOL) {
                // Any model: the core's i.i.d. samples of `Predictor::decode`, with collisions.
                let generic = EvalRequest {
                    protocol: None,
                    ..req.clone()
                };
                let mut r = crate::registry::generic_evaluate(&model, &scenes, &generic, d)?;
                r.protocol = DECODE_LABEL.into();
                r
            } else {
                M::evaluate(&model, &scenes, &req, d)?
            };
            let mut r = r.named(M::NAME, self.dataset, &self.split);
            r.test_noise = omega;
            out.push(r);
        }
        if let Some(path) = &self.a.save_predictions {
            for &omega in &self.a.test_noise {
                // One file per level; with several levels each name says its level.
                let path = if self.a.test_noise.len() == 1 {
                    path.clone()
                } else {
                    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
                    let ext = path
                        .extension()
                        .map(|e| format!(".{}", e.to_string_lossy()));
                    path.with_file_name(format!("{stem}-noise{omega}{}", ext.unwrap_or_default()))
                };
                save_predictions(
                    &model,
                    self.scenes,
                    &req,
                    omega,
                    (M::NAME, self.dataset, &self.split),
                    &path,
                    d,
                )?;
            }
        }
        Ok(out)
    }
}

/// Writes the K i.i.d. samples of `Predictor::decode` for every agent-window of the part
/// (format `sswnp-predictions` v1, see `sswnp::eval`; with `test_noise > 0` each record also
/// holds the noisy observation the model saw), through a temporary file so an interrupted run
/// never leaves a truncated file in place of a complete one.
fn save_predictions<P: sswnp::Predictor>(
    model: &Sswnp<P>,
    scenes: &[Scene],
    req: &EvalRequest,
    test_noise: f64,
    (model_name, dataset, split): (&str, &str, &str),
    path: &Path,
    device: &Device,
) -> Result<()> {
    let first = scenes.first().context("no scenes to save predictions of")?;
    let tmp = path.with_extension("partial");
    let f = std::io::BufWriter::new(
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?,
    );
    let mut w = PredictionWriter::new(
        f,
        req.k,
        first.t_obs,
        first.t_pred,
        first.dt,
        model_name,
        dataset,
        split,
        req.seed,
    )?;
    let opts = EvalOptions {
        k: req.k,
        reduction: req.reduction.unwrap_or_default(),
        horizons: vec![],
        batch_size: 64,
        seed: req.seed,
        test_noise,
        ..Default::default()
    };
    let r = evaluate(model, scenes, &opts, device, Some(&mut w))?;
    w.finish()?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {} ({} agent-windows, {} i.i.d. samples each from the model's decoder; their minADE/minFDE {:.4}/{:.4})",
        path.display(),
        r.overall.agents,
        req.k,
        r.overall.min_ade(),
        r.overall.min_fde()
    );
    Ok(())
}

/// Parses `--min-reduction`.
pub fn parse_reduction(s: &str) -> Result<sswnp::metrics::MinReduction, String> {
    s.parse()
}

/// One row per test-noise level: both runs' minADE/minFDE and their relative difference.
pub fn robustness_table(names: &[String; 2], a: &[EvalJson], b: &[EvalJson]) -> String {
    let mut s = format!(
        "{:<11} {:>12} {:>12} {:>12} {:>12} {:>9} {:>9}\n",
        "test noise",
        format!("{} ADE", names[0]),
        format!("{} FDE", names[0]),
        format!("{} ADE", names[1]),
        format!("{} FDE", names[1]),
        "RD ADE",
        "RD FDE"
    );
    for (x, y) in a.iter().zip(b) {
        s += &format!(
            "{:<11} {:>12.4} {:>12.4} {:>12.4} {:>12.4} {:>8.1}% {:>8.1}%\n",
            x.test_noise,
            x.min_ade,
            x.min_fde,
            y.min_ade,
            y.min_fde,
            crate::paper::rel_pct(y.min_ade, x.min_ade),
            crate::paper::rel_pct(y.min_fde, x.min_fde)
        );
    }
    s
}

/// minADE and minFDE against the test-noise level, for both runs.
pub fn robustness_plot(
    out: &Path,
    names: &[String; 2],
    a: &[EvalJson],
    b: &[EvalJson],
) -> Result<()> {
    let series = |r: &[EvalJson], name: &str, color: usize| {
        [
            crate::plot::Series {
                label: format!("{name} minADE"),
                color,
                points: r.iter().map(|e| (e.test_noise, e.min_ade)).collect(),
            },
            crate::plot::Series {
                label: format!("{name} minFDE"),
                color: color + 2,
                points: r.iter().map(|e| (e.test_noise, e.min_fde)).collect(),
            },
        ]
    };
    let mut all = Vec::new();
    all.extend(series(a, &names[0], 0));
    all.extend(series(b, &names[1], 1));
    let first = &a[0];
    crate::plot::lines(
        out,
        &format!(
            "{} on {}: error against test-time noise",
            first.model, first.split
        ),
        "test noise std (data units)",
        "best-of-K error",
        &all,
    )
}

#[cfg(test)]
pub(crate) mod test_runs {
    use super::*;
    use crate::testing::ModelSpec;

    /// A one-epoch run of the synthetic GRU config (32 training scenes), in `dir`.
    pub(crate) fn tiny_run(dir: &Path, device: &Device) {
        tiny_train(dir, device, "synthetic-gru-sswnp.ron", 1);
    }

    /// `epochs` epochs of a synthetic config of `configs/` on 32 training scenes, in `dir`.
    fn tiny_train(dir: &Path, device: &Device, config: &str, epochs: usize) -> TrainSummary {
        tiny_train_with(dir, device, config, epochs, |_| {})
    }

    /// [`tiny_train`] with the training section changed by `tweak`.
    fn tiny_train_with(
        dir: &Path,
        device: &Device,
        config: &str,
        epochs: usize,
        tweak: impl FnOnce(&mut sswnp::train::TrainingConfig),
    ) -> TrainSummary {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../configs")
                .join(config),
        )
        .unwrap();
        let mut exp = crate::experiment::parse::<ModelSpec>(&text, config).unwrap();
        if let crate::datasource::DataSpec::Synthetic(s) = &mut exp.data {
            s.train = 32;
            s.valid = 8;
            s.test = 6;
        }
        exp.training.as_mut().unwrap().epochs = epochs;
        tweak(exp.training.as_mut().unwrap());
        train(TrainArgs {
            exp: &exp,
            data_dir: dir,
            run_dir: dir,
            resume: false,
            device,
            label: "test-run".into(),
            lines: true,
            kill_after_epoch: None,
        })
        .unwrap()
    }

    /// `train` of `exp` in a run directory that already holds a run (its own data folder).
    fn train_again(
        run: &Path,
        exp: &Experiment<ModelSpec>,
        resume: bool,
        device: &Device,
    ) -> Result<TrainSummary> {
        train(TrainArgs {
            exp,
            data_dir: run,
            run_dir: run,
            resume,
            device,
            label: "test-run".into(),
            lines: true,
            kill_after_epoch: None,
        })
    }

    /// Two epochs of the synthetic GRU in a temporary directory (kept alive by the guard).
    fn two_epoch_run() -> (Device, tempfile::TempDir, PathBuf, TrainSummary) {
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let summary = tiny_train(&run, &device, "synthetic-gru.ron", 2);
        (device, tmp, run, summary)
    }

    /// `eval --epoch N` reads `checkpoint/model-N.bpk`; an epoch the run does not keep is an
    /// error naming the file and the epochs kept.
    #[test]
    fn a_run_is_evaluated_at_a_kept_epoch_and_refused_at_another() {
        let (device, _tmp, run, summary) = two_epoch_run();
        let args = |source| EvalArgs {
            source,
            part: "test".into(),
            req: EvalRequest::default(),
            test_noise: vec![0.0],
            save_predictions: None,
            data_dir: run.clone(),
        };
        let at = |epoch| {
            eval::<ModelSpec>(
                &args(EvalSource::RunEpoch {
                    dir: run.clone(),
                    epoch,
                }),
                &device,
            )
        };
        let best = eval::<ModelSpec>(&args(EvalSource::Run(run.clone())), &device).unwrap();
        let best_epoch = summary.fit.unwrap().best_epoch;
        let (e1, e2) = (at(1).unwrap(), at(2).unwrap());
        assert_ne!(e1[0].min_ade, e2[0].min_ade, "two epochs, two models");
        let same = if best_epoch == 1 { &e1 } else { &e2 };
        assert_eq!(same[0].min_ade, best[0].min_ade);
        let msg = format!("{:#}", at(7).unwrap_err());
        assert!(
            msg.contains("model-7.bpk") && msg.contains("[1, 2]"),
            "{msg}"
        );
    }

    /// Both selection rules' models are kept and tested: each rule's epoch is the minimum of
    /// its own validation curve, `best.bpk` is the training rule's model, and the summary's
    /// other-rule test numbers are that model's.
    #[test]
    fn both_selection_rules_are_kept_and_each_picks_its_curves_minimum() {
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let summary = tiny_train_with(&run, &device, "synthetic-gru.ron", 4, |t| {
            t.selection = Selection::ValidMinAde;
            t.valid_k = 5;
        });
        let fit = summary.fit.clone().unwrap();
        assert_eq!(fit.selection, Selection::ValidMinAde);
        let curves = sswnp::train::read_curves(&run);
        let argmin = |metric: &str| {
            let c = curves
                .iter()
                .find(|c| c.split == "valid" && c.metric == metric)
                .unwrap_or_else(|| panic!("no valid {metric} curve"));
            c.points
                .iter()
                .min_by(|a, b| a.value.total_cmp(&b.value))
                .unwrap()
                .epoch
        };
        let by = |sel| fit.best_by.iter().find(|b| b.selection == sel).unwrap();
        assert_eq!(by(Selection::ValidLoss).epoch, argmin("Loss"));
        assert_eq!(by(Selection::ValidMinAde).epoch, argmin("minADE@5"));
        assert_eq!(fit.best_epoch, by(Selection::ValidMinAde).epoch);
        // best.bpk is the minADE rule's model; the loss rule's is its own file, tested at
        // its own epoch. (Files, not sampled numbers: tests running beside this one draw from
        // the same process-wide RNG, so two evaluations here need not draw alike.)
        let bytes = |f: &str| std::fs::read(run.join(f)).unwrap();
        assert_eq!(bytes("best.bpk"), bytes(Selection::ValidMinAde.file_name()));
        let loss = by(Selection::ValidLoss);
        let ck = |e: usize| bytes(&format!("checkpoint/model-{e}.bpk"));
        if run
            .join(format!("checkpoint/model-{}.bpk", loss.epoch))
            .exists()
        {
            assert_eq!(bytes(Selection::ValidLoss.file_name()), ck(loss.epoch));
        }
        let other = &summary.test_by;
        assert_eq!(other.len(), 1, "the loss rule's test");
        assert_eq!(
            (other[0].selection, other[0].epoch),
            (Selection::ValidLoss, loss.epoch)
        );
        assert_eq!(
            summary.best_epoch_under(Some(Selection::ValidLoss)),
            Some(loss.epoch)
        );
        assert_eq!(
            summary
                .test_under(Some(Selection::ValidLoss))
                .map(|t| t.min_ade),
            Some(other[0].test.min_ade)
        );
        if loss.epoch == fit.best_epoch {
            assert_eq!(
                other[0].test.min_ade,
                summary.test.as_ref().unwrap().min_ade
            );
        }
        // `eval --selection` reads each rule's file.
        let args = |selection| EvalArgs {
            source: EvalSource::RunSelected {
                dir: run.clone(),
                selection,
            },
            part: "test".into(),
            req: EvalRequest::default(),
            test_noise: vec![0.0],
            save_predictions: None,
            data_dir: run.clone(),
        };
        for sel in [Selection::ValidLoss, Selection::ValidMinAde] {
            assert!(eval::<ModelSpec>(&args(sel), &device).is_ok());
        }
        std::fs::remove_file(run.join(Selection::ValidLoss.file_name())).unwrap();
        let e = format!(
            "{:#}",
            eval::<ModelSpec>(&args(Selection::ValidLoss), &device).unwrap_err()
        );
        assert!(e.contains("best-valid-loss.bpk: no such file"), "{e}");
        // Without the metric there is no minADE rule to select by.
        let mut bad = sswnp::train::TrainingConfig {
            selection: Selection::ValidMinAde,
            valid_k: 0,
            ..Default::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("selection")
        );
        bad.valid_k = 20;
        assert!(bad.validate().is_ok());
    }

    /// Each epoch leaves a line in `epoch-times.csv`, and the summary's epoch time is their mean.
    #[test]
    fn epochs_are_timed_into_the_run_directory() {
        let (_, _tmp, run, summary) = two_epoch_run();
        let times = read_epoch_times(&run);
        assert_eq!(times.iter().map(|t| t.epoch).collect::<Vec<_>>(), [1, 2]);
        assert_eq!(
            times.iter().map(|t| t.first_in_process).collect::<Vec<_>>(),
            [true, false]
        );
        assert!(times.iter().all(|t| t.seconds > 0.0), "{times:?}");
        let mean = (times[0].seconds + times[1].seconds) / 2.0;
        assert!(
            (summary.epoch_s - mean).abs() < 1e-9,
            "{} vs {mean}",
            summary.epoch_s
        );
    }

    /// While one process trains a run directory, a second `train` on it is refused with an
    /// error naming the directory, and the first run's files are left as they were.
    #[test]
    fn a_run_directory_is_trained_by_one_process_at_a_time() {
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        tiny_run(&run, &device);
        let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
        let exp = crate::experiment::load::<ModelSpec>(&run.join("config.ron")).unwrap();
        // The lock of a training in progress (another process's, as far as `train` can tell:
        // the lock is per open file).
        let held = lock_run_dir(&run).unwrap();
        let e = train_again(&run, &exp, true, &device).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("another process is training") && msg.contains(&run.display().to_string()),
            "{msg}"
        );
        assert_eq!(
            std::fs::read_to_string(run.join("summary.json")).unwrap(),
            summary
        );
        drop(held);
        assert!(lock_run_dir(&run).is_ok(), "released with its file");
    }

    /// A run directory with results of one config is never trained over with another.
    #[test]
    fn a_run_of_another_config_is_not_overwritten() {
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        tiny_run(&run, &device);
        let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
        let mut other = crate::experiment::load::<ModelSpec>(&run.join("config.ron")).unwrap();
        other.training.as_mut().unwrap().batch_size += 1;
        let e = train_again(&run, &other, false, &device).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("another config"), "{msg}");
        assert!(msg.contains("batch_size"), "{msg}");
        let resumed = train(TrainArgs {
            exp: &other,
            data_dir: &run,
            run_dir: &run,
            resume: true,
            device: &device,
            label: "test-run".into(),
            lines: true,
            kill_after_epoch: None,
        })
        .unwrap_err();
        let msg = format!("{resumed:#}");
        assert!(
            msg.contains("--resume") && msg.contains("batch_size"),
            "{msg}"
        );
        assert_eq!(
            std::fs::read_to_string(run.join("summary.json")).unwrap(),
            summary
        );
    }

    #[test]
    fn the_decode_protocol_scores_collisions_and_matches_the_generic_numbers() {
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        tiny_run(&run, &device);
        let eval_with = |protocol: Option<&str>| {
            eval::<ModelSpec>(
                &EvalArgs {
                    source: EvalSource::Run(run.clone()),
                    part: "test".into(),
                    req: EvalRequest {
                        protocol: protocol.map(str::to_string),
                        ..Default::default()
                    },
                    test_noise: vec![0.0],
                    save_predictions: None,
                    data_dir: tmp.path().to_path_buf(),
                },
                &device,
            )
            .unwrap()
            .pop()
            .unwrap()
        };
        let decode = eval_with(Some(DECODE_PROTOCOL));
        let own = eval_with(None);
        // The GRU's own protocol is the generic one: the same numbers, now with collisions.
        assert_eq!((decode.min_ade, decode.min_fde), (own.min_ade, own.min_fde));
        let c = decode.collisions.expect("synthetic scenes have neighbours");
        assert!(c.primaries > 0 && (0.0..=100.0).contains(&c.col_i_percent));
        assert!(decode.protocol.starts_with("decode"));
    }
}
