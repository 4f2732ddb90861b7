//! Training on burn-train: configuration, the epoch-aware loader, metrics, resume and
//! best-validation model selection.
//!
//! A run directory holds everything a run writes:
//! ```text
//! <dir>/train/epoch-<N>/<metric>.log   learning curves (one line per batch, last line = epoch)
//! <dir>/valid/epoch-<N>/<metric>.log
//! <dir>/checkpoint/{model,optim,scheduler}-<N>.bpk   every epoch (the last two + the best kept)
//! <dir>/best.bpk                        the selected model (`TrainingConfig::selection`)
//! <dir>/best-valid-loss.bpk             the lowest validation loss's model
//! <dir>/best-valid-min-ade.bpk          the lowest validation minADE@K's (when `valid_k > 0`)
//! <dir>/report.json                     FitReport
//! ```

mod checkpoint;
mod clip;
mod curves;
mod loader;
mod metric;
mod output;
mod renderer;
mod step;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use burn::optim::decay::WeightDecayConfig;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::momentum::MomentumConfig;
use burn::optim::{AdamConfig, SgdConfig};
use burn::prelude::*;
use burn::train::metric::LossMetric;
use burn::train::metric::store::{Aggregate, Direction, Split};
use burn::train::renderer::MetricsRenderer;
use burn::train::{Learner, MetricEarlyStoppingStrategy, StoppingCondition, SupervisedTraining};
use serde::{Deserialize, Serialize};

// What a user of `fit` calls or reads; the loop's own machinery (resume points, the
// non-finite guard, the metric adaptors) stays inside.
pub use crate::step_state::{NonFiniteEvent, NonFinitePolicy, NonFiniteTerm};
use checkpoint::{ResumePoint, drop_curves_after, resume_point};
pub use checkpoint::{SkippedCheckpoint, complete_checkpoint_epochs, load_module_checked};
pub use clip::clip_grad_global_norm;
pub use curves::{CURVES_CSV, Curve, CurvePoint, read_curves, write_curves_csv};
pub use loader::EpochLoader;
pub use metric::{DisplacementMetric, ScalarMetric};
pub use output::SswnpOutput;
pub use renderer::EpochLogRenderer;

use crate::metrics::MinReduction;
use crate::predictor::Predictor;
use crate::scene::Scene;
use crate::step_state::{NonFiniteGuard, StepState};
use crate::wrapper::Sswnp;

/// Optimiser and its settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Optimizer {
    /// Adam.
    Adam {
        /// β1.
        #[serde(default = "beta1")]
        beta1: f32,
        /// β2.
        #[serde(default = "beta2")]
        beta2: f32,
        /// L2 weight decay (0: none).
        #[serde(default)]
        weight_decay: f32,
        /// ε added to `√v̂` (Burn's and PyTorch's convention); default Burn's 1e-5.
        #[serde(default = "adam_epsilon")]
        epsilon: f32,
    },
    /// Stochastic gradient descent.
    Sgd {
        /// Momentum (0: none).
        #[serde(default)]
        momentum: f64,
        /// L2 weight decay (0: none).
        #[serde(default)]
        weight_decay: f32,
    },
}

fn beta1() -> f32 {
    0.9
}
fn beta2() -> f32 {
    0.999
}
fn adam_epsilon() -> f32 {
    1e-5
}

/// Learning-rate schedule. Steps are counted in epochs, as in PyTorch's `StepLR` called once per
/// epoch; the loop converts them to optimiser steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum LrSchedule {
    /// The same rate throughout.
    Constant,
    /// Multiply by `gamma` every `every_epochs` epochs.
    Step {
        /// Epochs between decays.
        every_epochs: usize,
        /// Decay factor.
        gamma: f64,
    },
    /// Multiply by `gamma` at each milestone epoch, as PyTorch's `MultiStepLR` stepped once per
    /// epoch: the rate during epoch `e` (0-based) is `lr · gamma^(milestones ≤ e)`.
    MultiStep {
        /// Strictly increasing epochs (≥ 1) at which the rate is multiplied by `gamma`.
        milestones: Vec<usize>,
        /// Decay factor.
        gamma: f64,
    },
}

impl LrSchedule {
    /// The rate during epoch `epoch` (0-based) for an initial rate `lr`.
    pub fn lr_at_epoch(&self, lr: f64, epoch: usize) -> f64 {
        match self {
            LrSchedule::Constant => lr,
            LrSchedule::Step {
                every_epochs,
                gamma,
            } => lr * gamma.powi((epoch / (*every_epochs).max(1)) as i32),
            LrSchedule::MultiStep { milestones, gamma } => {
                lr * gamma.powi(milestones.iter().filter(|&&m| epoch >= m).count() as i32)
            }
        }
    }
}

/// Which epoch's model a run keeps as `best.bpk`, and what early stopping watches.
///
/// Both rules' models are kept whichever is selected (`best-valid-loss.bpk`,
/// `best-valid-min-ade.bpk`, the latter when `valid_k > 0`), so a table can be rebuilt under
/// the other rule without retraining.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Selection {
    /// The lowest validation loss (`L_tp` of the clean view): the originals' rule.
    #[default]
    ValidLoss,
    /// The lowest validation `minADE@K`, `K = valid_k` (needs `valid_k > 0`).
    ValidMinAde,
}

impl Selection {
    /// The file in a run directory that holds this rule's model.
    pub fn file_name(self) -> &'static str {
        match self {
            Self::ValidLoss => "best-valid-loss.bpk",
            Self::ValidMinAde => "best-valid-min-ade.bpk",
        }
    }

    /// Short name for tables and flags (`loss`, `min-ade`).
    pub fn label(self) -> &'static str {
        match self {
            Self::ValidLoss => "loss",
            Self::ValidMinAde => "min-ade",
        }
    }
}

/// How a model is trained: everything but the model and the data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// Epochs to train.
    pub epochs: usize,
    /// Scenes per batch.
    pub batch_size: usize,
    /// Optimiser.
    pub optimizer: Optimizer,
    /// Initial learning rate.
    pub lr: f64,
    /// Learning-rate schedule.
    pub lr_schedule: LrSchedule,
    /// Batches whose gradients are accumulated before one optimiser step.
    pub grad_accumulation: usize,
    /// Clip each parameter tensor's gradient norm to this value (Burn's optimiser clipping;
    /// none: no clipping).
    pub grad_clip_norm: Option<f32>,
    /// Clip the global gradient norm (all parameters together, PyTorch's `clip_grad_norm_`)
    /// to this value before the optimiser step (none: no clipping).
    pub grad_clip_global_norm: Option<f32>,
    /// Stop when the selection metric ([`selection`](Self::selection)) has not improved for
    /// this many epochs (none: never).
    pub early_stopping_patience: Option<usize>,
    /// Which epoch is kept as `best.bpk` and watched by early stopping.
    pub selection: Selection,
    /// Samples per agent for the validation `minADE@K`/`minFDE@K` metrics (0: off).
    pub valid_k: usize,
    /// Shuffle the training scenes every epoch.
    pub shuffle: bool,
    /// Seed of everything random: initialisation, shuffles, noise, sampling.
    pub seed: u64,
    /// What a step with a NaN or infinite loss term or gradient does: stop the run (default)
    /// or skip the step and count it.
    pub non_finite: NonFinitePolicy,
    /// Back-propagate the two halves of each batch at the same time, each on its own copy of
    /// the model's graph and its own random stream (default off). The same gradients as one
    /// pass over the batch, up to float rounding, but other random draws than with it off;
    /// only for a model whose loss sums over scenes ([`crate::LossReduction::SumOverScenes`])
    /// or is written as a function of sums over scenes ([`crate::Predictor::loss_sums`]: the
    /// halves' sums are added before the loss is taken, GroupNet's mean and clamped KL).
    /// Faster where a step's operations are too small to keep every core busy (Graph-TERN:
    /// `results/benches/ports-vs-originals.md`); peak memory grows by one more pass's graph.
    pub concurrent_halves: bool,
}

impl Default for TrainingConfig {
    fn default() -> Self {
        Self {
            epochs: 20,
            batch_size: 32,
            optimizer: Optimizer::Adam {
                beta1: beta1(),
                beta2: beta2(),
                weight_decay: 0.0,
                epsilon: adam_epsilon(),
            },
            lr: 1e-3,
            lr_schedule: LrSchedule::Constant,
            grad_accumulation: 1,
            grad_clip_norm: None,
            grad_clip_global_norm: None,
            early_stopping_patience: None,
            selection: Selection::ValidLoss,
            valid_k: 20,
            shuffle: true,
            seed: 42,
            non_finite: NonFinitePolicy::Stop,
            concurrent_halves: false,
        }
    }
}

/// A training setting or run directory that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A field of [`TrainingConfig`] is out of range.
    #[error("training.{field}: {reason}")]
    Config {
        /// Field name.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// No scenes to train or validate on.
    #[error("the {0} split has no scenes")]
    EmptySplit(&'static str),
    /// File system trouble in the run directory.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A checkpoint could not be read or written.
    #[error("{path}: {message}")]
    Checkpoint {
        /// The path.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// burn-train stopped with an error.
    #[error("training failed: {0}")]
    Learner(String),
    /// A loss term or a gradient went NaN or infinite (policy [`NonFinitePolicy::Stop`]).
    #[error(
        "training diverged: {} became non-finite at epoch {}, step {} (set training.non_finite: Skip to skip such steps)",
        .0.what(), .0.epoch, .0.step
    )]
    NonFinite(NonFiniteEvent),
}

impl TrainingConfig {
    /// The schedule of the Social-STGCNN family of originals: plain SGD (no momentum, no weight
    /// decay, no clipping), a per-epoch StepLR, every epoch trained (no early stopping) and the
    /// lowest validation loss kept, no sampled validation metrics.
    #[allow(clippy::too_many_arguments)]
    pub fn plain_sgd(
        epochs: usize,
        batch_size: usize,
        lr: f64,
        step_epochs: usize,
        gamma: f64,
        shuffle: bool,
        seed: u64,
    ) -> Self {
        Self {
            epochs,
            batch_size,
            optimizer: Optimizer::Sgd {
                momentum: 0.0,
                weight_decay: 0.0,
            },
            lr,
            lr_schedule: LrSchedule::Step {
                every_epochs: step_epochs,
                gamma,
            },
            grad_accumulation: 1,
            grad_clip_norm: None,
            grad_clip_global_norm: None,
            early_stopping_patience: None,
            selection: Selection::ValidLoss,
            valid_k: 0,
            shuffle,
            seed,
            non_finite: NonFinitePolicy::Stop,
            concurrent_halves: false,
        }
    }

    /// Builds a model with the device seeded from [`seed`](Self::seed) first, so that the
    /// seed covers the initial weights too. Burn draws initial weights from the device's RNG
    /// when a module is built (and [`SswnpConfig::init`](crate::SswnpConfig::init)
    /// materialises them), so a model built before the device is seeded starts from other
    /// weights on every run; [`fit`] seeds the device again before the first step, which
    /// covers everything after.
    ///
    /// `device` is the device the model is built on (for training, the autodiff one).
    pub fn seeded<M>(&self, device: &Device, build: impl FnOnce(&Device) -> M) -> M {
        device.seed(self.seed);
        build(device)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |field, reason: &str| {
            Err(TrainError::Config {
                field,
                reason: reason.into(),
            })
        };
        if self.epochs == 0 {
            return bad("epochs", "must be >= 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be >= 1");
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", &format!("must be finite and > 0, got {}", self.lr));
        }
        if self.grad_accumulation == 0 {
            return bad("grad_accumulation", "must be >= 1");
        }
        if let LrSchedule::Step {
            every_epochs,
            gamma,
        } = self.lr_schedule
        {
            if every_epochs == 0 {
                return bad("lr_schedule.every_epochs", "must be >= 1");
            }
            if !(gamma.is_finite() && gamma > 0.0) {
                return bad(
                    "lr_schedule.gamma",
                    &format!("must be finite and > 0, got {gamma}"),
                );
            }
        }
        if let LrSchedule::MultiStep { milestones, gamma } = &self.lr_schedule {
            if milestones.first() == Some(&0) || milestones.windows(2).any(|w| w[1] <= w[0]) {
                return bad(
                    "lr_schedule.milestones",
                    "must be strictly increasing epochs >= 1",
                );
            }
            if !(gamma.is_finite() && *gamma > 0.0) {
                return bad(
                    "lr_schedule.gamma",
                    &format!("must be finite and > 0, got {gamma}"),
                );
            }
        }
        if let Some(c) = self.grad_clip_norm
            && !(c.is_finite() && c > 0.0)
        {
            return bad(
                "grad_clip_norm",
                &format!("must be finite and > 0, got {c}"),
            );
        }
        if let Some(c) = self.grad_clip_global_norm
            && !(c.is_finite() && c > 0.0)
        {
            return bad(
                "grad_clip_global_norm",
                &format!("must be finite and > 0, got {c}"),
            );
        }
        if self.grad_clip_global_norm.is_some() && self.grad_accumulation > 1 {
            // The step clips before burn-train sums the batches: it would bound each batch's
            // norm, not the optimiser step's.
            return bad(
                "grad_clip_global_norm",
                "cannot be combined with grad_accumulation > 1 (it would clip each batch, not the accumulated step); use grad_clip_norm or grad_accumulation = 1",
            );
        }
        if self.selection == Selection::ValidMinAde && self.valid_k == 0 {
            return bad(
                "selection",
                "ValidMinAde needs the validation minADE@K: set valid_k > 0",
            );
        }
        if self.early_stopping_patience == Some(0) {
            return bad("early_stopping_patience", "must be >= 1 when set");
        }
        Ok(())
    }
}

/// Burn's per-step scheduler for a per-epoch `MultiStepLR`: constant pieces at
/// `lr · gamma^i`, switching after `milestone · steps_per_epoch` optimiser steps.
pub fn multistep_scheduler(
    lr: f64,
    milestones: &[usize],
    gamma: f64,
    steps_per_epoch: usize,
) -> Result<burn::optim::lr_scheduler::module_lr_scheduler::ModuleLrScheduler, String> {
    use burn::optim::lr_scheduler::LrSchedulerConfig;
    use burn::optim::lr_scheduler::sequential::SequentialLrSchedulerConfig;
    if milestones.is_empty() {
        return Ok(lr.into());
    }
    let pieces = (0..=milestones.len())
        .map(|i| LrSchedulerConfig::Constant(lr * gamma.powi(i as i32)))
        .collect();
    let steps = milestones
        .iter()
        .map(|m| m * steps_per_epoch.max(1))
        .collect();
    SequentialLrSchedulerConfig::new(pieces, steps).init()
}

/// Where and how a run is executed.
pub struct FitOptions {
    /// Run directory (created if missing).
    pub dir: PathBuf,
    /// Continue from the last complete epoch's checkpoint in `dir`, if there is one.
    pub resume: bool,
    /// Renderer; `None`: burn-train's dashboard when standard output is a terminal, else one
    /// line per epoch on standard output ([`EpochLogRenderer`]; burn-train's own fallback
    /// prints hundreds of raw progress lines an epoch into a pipe).
    pub renderer: Option<Box<dyn MetricsRenderer>>,
}

/// What a finished run reports (also written to `<dir>/report.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// 1-based epoch of the selected model ([`TrainingConfig::selection`]).
    pub best_epoch: usize,
    /// The validation loss of that epoch.
    pub best_valid_loss: f64,
    /// The rule that chose `best_epoch`.
    #[serde(default)]
    pub selection: Selection,
    /// The best epoch under each rule and its value, whichever was selected (the minADE rule
    /// only when `valid_k > 0`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub best_by: Vec<BestBy>,
    /// Last epoch that completed.
    pub last_epoch: usize,
    /// The epoch the run resumed after, if it resumed.
    pub resumed_after: Option<usize>,
    /// Whether early stopping ended the run.
    pub stopped_early: bool,
    /// Path of the selected model (`best.bpk`).
    pub best_model: PathBuf,
    /// Training steps skipped because of a non-finite loss or gradient (policy `Skip`), in this
    /// process (a resumed run counts from its resumption).
    #[serde(default)]
    pub skipped_steps: usize,
    /// The first such step.
    #[serde(default)]
    pub first_non_finite: Option<NonFiniteEvent>,
    /// Epoch checkpoints that `resume` found damaged and passed over, newest first (the run
    /// continued after [`resumed_after`](Self::resumed_after) instead).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped_checkpoints: Vec<SkippedCheckpoint>,
}

/// The best epoch of a run under one [`Selection`] rule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BestBy {
    /// The rule.
    pub selection: Selection,
    /// 1-based epoch.
    pub epoch: usize,
    /// The rule's metric at that epoch (validation loss or minADE@K, metres).
    pub value: f64,
    /// Where that epoch's model was saved.
    pub model: PathBuf,
}

/// The name of the validation `minADE@K` curve that [`Selection::ValidMinAde`] reads.
pub fn valid_min_ade_metric(k: usize) -> String {
    format!("minADE@{k}")
}

/// The lowest finite value of a validation curve, with its epoch (ties: the earliest).
fn lowest(values: &[(usize, f64)]) -> Option<(usize, f64)> {
    values
        .iter()
        .copied()
        .filter(|(_, v)| v.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
}

/// The newest epoch that has a complete model + optimiser + scheduler checkpoint in `dir`
/// (by file name; [`resume_point`] also checks that the files are intact).
pub fn last_checkpoint(dir: &Path) -> Option<usize> {
    complete_checkpoint_epochs(dir).last().copied()
}

/// Trains `model` on `train`, validating on `valid` every epoch, and returns the selected
/// model ([`TrainingConfig::selection`]; on the inner, non-autodiff device) with its report.
///
/// `device` is the inner device (e.g. `Device::flex()`); training runs on its autodiff version.
/// Build `model` through [`TrainingConfig::seeded`] (or seed the device with `cfg.seed`
/// before building it) for the seed to cover its initial weights: `fit` cannot reseed weights
/// that were already drawn.
pub fn fit<P: Predictor>(
    model: Sswnp<P>,
    train: Arc<Vec<Scene>>,
    valid: Arc<Vec<Scene>>,
    cfg: &TrainingConfig,
    opts: FitOptions,
    device: &Device,
) -> Result<(Sswnp<P>, FitReport), TrainError> {
    cfg.validate()?;
    if cfg.concurrent_halves
        && model.predictor.loss_reduction() != crate::LossReduction::SumOverScenes
        && !model.predictor.splits_loss()
    {
        // Halves of a mean are not the batch's mean: the gradients would not add up.
        return Err(TrainError::Config {
            field: "concurrent_halves",
            reason: "needs a model whose loss sums over scenes (LossReduction::SumOverScenes) or is written as sums over scenes (Predictor::loss_sums); this one averages".into(),
        });
    }
    if train.is_empty() {
        return Err(TrainError::EmptySplit("train"));
    }
    if valid.is_empty() {
        return Err(TrainError::EmptySplit("valid"));
    }
    let dir = opts.dir.clone();
    std::fs::create_dir_all(&dir).map_err(|source| TrainError::Io {
        path: dir.clone(),
        source,
    })?;
    let resume = if opts.resume {
        resume_point(&dir, &model)
    } else {
        ResumePoint::default()
    };
    for s in &resume.skipped {
        tracing::warn!(
            epoch = s.epoch,
            file = %s.path.display(),
            reason = %s.reason,
            resume_after = ?resume.epoch,
            "damaged checkpoint skipped; resuming from the last intact epoch"
        );
    }
    let resume_from = resume.epoch;
    if !opts.resume {
        // A fresh run must not mix its curves or checkpoints with an older run's.
        for sub in ["train", "valid", "checkpoint"] {
            let p = dir.join(sub);
            if p.exists() {
                std::fs::remove_dir_all(&p).map_err(|source| TrainError::Io { path: p, source })?;
            }
        }
    } else {
        // Curves after the resume epoch (the interrupted one, and any whose checkpoint was
        // damaged) are rerun: drop them.
        drop_curves_after(&dir, resume_from.unwrap_or(0))?;
    }

    let ad = device.clone().autodiff();
    let interrupter = burn::train::Interrupter::new();
    let guard = Arc::new(NonFiniteGuard::new(cfg.non_finite, interrupter.clone()));
    let model = model.with_step_state(StepState {
        valid_k: cfg.valid_k,
        clip_global_norm: cfg.grad_clip_global_norm,
        concurrent_halves: cfg.concurrent_halves,
        guard: Some(guard.clone()),
    });
    // `to_device` would give an intermediary module that cannot be optimised: fork instead,
    // unless the model was already built on an autodiff device.
    let model = if model.devices().first().is_some_and(|d| d.is_autodiff()) {
        model
    } else {
        model.train().fork(&ad)
    };
    let first_epoch = resume_from.unwrap_or(0);
    let train_loader = Arc::new(EpochLoader::new(
        train.clone(),
        cfg.batch_size,
        cfg.seed,
        cfg.shuffle,
        first_epoch,
        &ad,
    ));
    // Validation batches get fixed seeds per epoch too, so the sampled metrics are repeatable.
    let valid_loader = Arc::new(EpochLoader::new(
        valid,
        cfg.batch_size,
        cfg.seed ^ 0x5eed_a11d,
        false,
        first_epoch,
        device,
    ));

    let steps_per_epoch = train
        .len()
        .div_ceil(cfg.batch_size)
        .div_ceil(cfg.grad_accumulation)
        .max(1);
    let lr_scheduler = match cfg.lr_schedule {
        LrSchedule::Constant => cfg.lr.into(),
        LrSchedule::MultiStep {
            ref milestones,
            gamma,
        } => multistep_scheduler(cfg.lr, milestones, gamma, steps_per_epoch).map_err(|reason| {
            TrainError::Config {
                field: "lr_schedule",
                reason,
            }
        })?,
        LrSchedule::Step {
            every_epochs,
            gamma,
        } => burn::optim::lr_scheduler::step::StepLrSchedulerConfig::new(
            cfg.lr,
            every_epochs * steps_per_epoch,
        )
        .with_gamma(gamma)
        .init()
        .map_err(|reason| TrainError::Config {
            field: "lr_schedule",
            reason,
        })?,
    };
    let clip = cfg.grad_clip_norm.map(GradientClippingConfig::Norm);
    let optim = match cfg.optimizer {
        Optimizer::Adam {
            beta1,
            beta2,
            weight_decay,
            epsilon,
        } => {
            let mut c = AdamConfig::new()
                .with_beta_1(beta1)
                .with_beta_2(beta2)
                .with_epsilon(epsilon)
                .with_grad_clipping(clip);
            if weight_decay > 0.0 {
                c = c.with_weight_decay(Some(WeightDecayConfig::new(weight_decay)));
            }
            c.init()
        }
        Optimizer::Sgd {
            momentum,
            weight_decay,
        } => {
            let mut c = SgdConfig::new().with_gradient_clipping(clip);
            if momentum > 0.0 {
                c = c.with_momentum(Some(MomentumConfig::new().with_momentum(momentum)));
            }
            if weight_decay > 0.0 {
                c = c.with_weight_decay(Some(WeightDecayConfig::new(weight_decay)));
            }
            c.init()
        }
    };

    let mut training = SupervisedTraining::new(&dir, train_loader, valid_loader)
        .metric_train_numeric(LossMetric::new())
        .metric_valid_numeric(LossMetric::new())
        .metric_train_numeric(ScalarMetric::sup())
        .metric_train_numeric(ScalarMetric::ss())
        .metric_train_numeric(ScalarMetric::clean())
        .metric_train_numeric(ScalarMetric::noisy())
        .metric_train_numeric(ScalarMetric::grad_norm())
        .with_default_checkpointers()
        .with_application_logger(None)
        .with_interrupter(interrupter)
        .num_epochs(cfg.epochs);
    let valid_ade = DisplacementMetric::ade(cfg.valid_k, MinReduction::PerAgent);
    if cfg.valid_k > 0 {
        training = training
            .metric_valid_numeric(valid_ade.clone())
            .metric_valid_numeric(DisplacementMetric::fde(cfg.valid_k, MinReduction::PerAgent));
    }
    // burn-train's default (the last two epochs and the lowest validation loss), plus the
    // lowest validation minADE@K, so that both rules' models are on disk at the end.
    let mut keep = burn::train::checkpoint::ComposedCheckpointingStrategy::builder()
        .add(burn::train::checkpoint::KeepLastNCheckpoints::new(2))
        .add(burn::train::checkpoint::MetricCheckpointingStrategy::new(
            &LossMetric::new(),
            Aggregate::Mean,
            Direction::Lowest,
            Split::Valid,
        ));
    if cfg.valid_k > 0 {
        keep = keep.add(burn::train::checkpoint::MetricCheckpointingStrategy::new(
            &valid_ade,
            Aggregate::Mean,
            Direction::Lowest,
            Split::Valid,
        ));
    }
    training = training.with_checkpointing_strategy(keep.build());
    if cfg.grad_accumulation > 1 {
        training = training.grads_accumulation(cfg.grad_accumulation);
    }
    if let Some(n) = cfg.early_stopping_patience {
        let condition = StoppingCondition::NoImprovementSince { n_epochs: n };
        let stop = match cfg.selection {
            Selection::ValidLoss => MetricEarlyStoppingStrategy::new(
                &LossMetric::new(),
                Aggregate::Mean,
                Direction::Lowest,
                Split::Valid,
                condition,
            ),
            Selection::ValidMinAde => MetricEarlyStoppingStrategy::new(
                &valid_ade,
                Aggregate::Mean,
                Direction::Lowest,
                Split::Valid,
                condition,
            ),
        };
        training = training.early_stopping(stop);
    }
    if let Some(e) = resume_from {
        training = training.checkpoint(e);
    }
    match opts.renderer {
        Some(r) => training = training.renderer(r),
        None if !std::io::IsTerminal::is_terminal(&std::io::stdout()) => {
            let label = dir
                .file_name()
                .map_or_else(|| "train".into(), |n| n.to_string_lossy().into_owned());
            training = training.renderer(Box::new(EpochLogRenderer::new(
                Box::new(std::io::stdout()),
                label,
            )));
        }
        None => {}
    }

    ad.seed(cfg.seed);
    let result = training.launch(Learner::new(model, optim, lr_scheduler));
    if let (NonFinitePolicy::Stop, Some(event)) = (cfg.non_finite, guard.first()) {
        return Err(TrainError::NonFinite(event));
    }
    if let Some(err) = result.error {
        return Err(TrainError::Learner(err.to_string()));
    }

    let losses = curves::epoch_values(&dir, "valid", "Loss");
    let last_epoch = losses.iter().map(|(e, _)| *e).max().unwrap_or(0);
    let mut rules = vec![(Selection::ValidLoss, losses.clone())];
    if cfg.valid_k > 0 {
        let ades = curves::epoch_values(&dir, "valid", &valid_min_ade_metric(cfg.valid_k));
        rules.push((Selection::ValidMinAde, ades));
    }
    let trained = result.model.to_device(device);
    let mut best_by = Vec::new();
    let mut best = None;
    for (rule, values) in rules {
        let Some((epoch, value)) = lowest(&values) else {
            if rule == cfg.selection {
                return Err(TrainError::Learner(format!(
                    "no finite validation {} was logged",
                    match rule {
                        Selection::ValidLoss => "loss".to_string(),
                        Selection::ValidMinAde => valid_min_ade_metric(cfg.valid_k),
                    }
                )));
            }
            continue;
        };
        let ck = dir.join("checkpoint").join(format!("model-{epoch}.bpk"));
        let model = load_module_checked(trained.clone(), &ck)?;
        let path = dir.join(rule.file_name());
        save_model(&model, &path)?;
        if rule == cfg.selection {
            save_model(&model, &dir.join("best.bpk"))?;
            best = Some((epoch, model));
        }
        best_by.push(BestBy {
            selection: rule,
            epoch,
            value,
            model: path,
        });
    }
    let (best_epoch, best) = best.expect("the selected rule was handled above");
    let best_valid_loss = losses
        .iter()
        .find(|(e, _)| *e == best_epoch)
        .map_or(f64::NAN, |(_, v)| *v);
    let best_model = dir.join("best.bpk");
    let report = FitReport {
        best_epoch,
        best_valid_loss,
        selection: cfg.selection,
        best_by,
        last_epoch,
        resumed_after: resume_from,
        stopped_early: last_epoch < cfg.epochs,
        best_model,
        skipped_steps: guard.skipped(),
        first_non_finite: guard.first(),
        skipped_checkpoints: resume.skipped,
    };
    curves::write_curves_csv(&dir).map_err(|source| TrainError::Io {
        path: dir.join(CURVES_CSV),
        source,
    })?;
    let path = dir.join("report.json");
    let json = serde_json::to_string_pretty(&report).expect("report serialises");
    std::fs::write(&path, json).map_err(|source| TrainError::Io { path, source })?;
    Ok((best, report))
}

fn save_model<M: Module>(model: &M, path: &Path) -> Result<(), TrainError> {
    model
        .clone()
        .save_file(path)
        .map_err(|e| TrainError::Checkpoint {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

#[cfg(test)]
mod schedule_tests {
    use super::*;

    #[test]
    fn older_configs_still_parse_with_the_old_defaults() {
        // A config written before `epsilon`, `MultiStep` and `grad_clip_global_norm` existed.
        let json = r#"{"epochs": 3, "optimizer": {"Adam": {"beta1": 0.9}}, "grad_clip_norm": 1.0}"#;
        let c: TrainingConfig = serde_json::from_str(json).unwrap();
        assert_eq!(
            c.optimizer,
            Optimizer::Adam {
                beta1: 0.9,
                beta2: 0.999,
                weight_decay: 0.0,
                epsilon: 1e-5,
            }
        );
        assert_eq!(c.grad_clip_global_norm, None);
        assert_eq!(c.grad_clip_norm, Some(1.0));
        let json =
            r#"{"epochs": 2, "lr_schedule": {"MultiStep": {"milestones": [1, 3], "gamma": 0.5}}}"#;
        let c: TrainingConfig = serde_json::from_str(json).unwrap();
        c.validate().unwrap();
        assert_eq!(c.lr_schedule.lr_at_epoch(1.0, 0), 1.0);
        assert_eq!(c.lr_schedule.lr_at_epoch(1.0, 1), 0.5);
        assert_eq!(c.lr_schedule.lr_at_epoch(1.0, 3), 0.25);
    }

    #[test]
    fn global_clipping_with_accumulation_is_rejected() {
        let c = TrainingConfig {
            grad_accumulation: 4,
            grad_clip_global_norm: Some(5.0),
            ..TrainingConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("grad_clip_global_norm"), "{e}");
        let per_parameter = TrainingConfig {
            grad_clip_global_norm: None,
            grad_clip_norm: Some(5.0),
            ..c
        };
        assert!(per_parameter.validate().is_ok());
    }

    #[test]
    fn bad_milestones_are_rejected() {
        for m in [vec![0, 2], vec![3, 3], vec![5, 2]] {
            let c = TrainingConfig {
                lr_schedule: LrSchedule::MultiStep {
                    milestones: m,
                    gamma: 0.5,
                },
                ..Default::default()
            };
            assert!(c.validate().is_err());
        }
    }

    #[test]
    fn multistep_per_step_equals_per_epoch() {
        let (lr, gamma, spe) = (7.5e-4, 0.5, 3);
        let milestones = vec![2, 4, 5];
        let sched = LrSchedule::MultiStep {
            milestones: milestones.clone(),
            gamma,
        };
        let mut s = multistep_scheduler(lr, &milestones, gamma, spe).unwrap();
        for epoch in 0..8 {
            for _ in 0..spe {
                let got = s.step().base();
                let want = sched.lr_at_epoch(lr, epoch);
                assert!((got - want).abs() < 1e-18, "epoch {epoch}: {got} vs {want}");
            }
        }
    }
}
