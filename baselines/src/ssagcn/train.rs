//! The original training schedule (`train.py`, `train.sh`, `args.pkl`) and a manual train step.
//!
//! How the original maps onto Burn 0.22:
//!
//! - `optim.SGD(lr=0.01)` (no momentum, no weight decay) → `SgdConfig::new()` stepped with the
//!   scheduler's rate; both update `p ← p − lr·g`.
//! - `StepLR(step_size=150, gamma=0.2)` stepped once per *epoch* → Burn's `StepLrScheduler`
//!   counts *optimiser steps*, so its `step_size` is `150 · steps_per_epoch`, which gives the same
//!   rate `0.01 · 0.2^⌊epoch/150⌋` for every step of an epoch.
//! - The "batch of 64": one optimiser step per 64 scenes in a fixed order; the step's loss is
//!   the sum of the first 63 per-scene losses divided by 64 (and likewise for the last, partial
//!   batch). With scenes batched 64 at a time in file order and
//!   [`SsagcnConfig::batch_quirk`](super::SsagcnConfig::batch_quirk) `= Some(64)`, each Burn step
//!   is exactly one original step. Steps per epoch: `⌈n / 64⌉`.
//! - Model selection by the lowest validation loss (the quirk applies to validation as well).

use burn::optim::{GradientsParams, ModuleOptimizer, SgdConfig};
use burn::prelude::*;
use sswnp::{Predictor, SceneBatch};

use super::error::SsagcnError;
use super::model::Ssagcn;

/// The original's training settings. Defaults are `train.sh` + `args.pkl`.
#[derive(Config, Debug)]
pub struct SsagcnTrainingConfig {
    /// Epochs (`--num_epochs 500`).
    #[config(default = 500)]
    pub epochs: usize,
    /// Scenes per optimiser step (`--batch_size 64`).
    #[config(default = 64)]
    pub batch_size: usize,
    /// Initial SGD learning rate (`--lr 0.01`; `train.py`'s default 0.05 is not what was run).
    #[config(default = 0.01)]
    pub lr: f64,
    /// StepLR period in epochs (`--lr_sh_rate 150`).
    #[config(default = 150)]
    pub lr_step_epochs: usize,
    /// StepLR factor (hard-coded 0.2).
    #[config(default = 0.2)]
    pub lr_gamma: f64,
    /// The original never shuffles (the `.pt` files are iterated in order).
    #[config(default = false)]
    pub shuffle: bool,
    /// Reproduce the 63/64 batch quirk (on for `reproduce`; off by default).
    #[config(default = false)]
    pub batch_quirk: bool,
}

impl SsagcnTrainingConfig {
    /// The settings of `cargo xtask reproduce`: the original's, quirk included.
    pub fn reproduce() -> Self {
        Self::new().with_batch_quirk(true)
    }

    /// Checks the values.
    pub fn validate(&self) -> Result<(), SsagcnError> {
        if self.epochs == 0 || self.batch_size == 0 || self.lr_step_epochs == 0 {
            return Err(SsagcnError::Config(
                "epochs, batch_size and lr_step_epochs must be positive".into(),
            ));
        }
        if !(self.lr.is_finite()
            && self.lr > 0.0
            && self.lr_gamma.is_finite()
            && self.lr_gamma > 0.0)
        {
            return Err(SsagcnError::Config(
                "lr and lr_gamma must be finite and positive".into(),
            ));
        }
        Ok(())
    }

    /// What the model's loss must do for these settings.
    pub fn model_batch_quirk(&self) -> Option<usize> {
        self.batch_quirk.then_some(self.batch_size)
    }

    /// Optimiser steps per epoch for `scenes` training scenes.
    pub fn steps_per_epoch(&self, scenes: usize) -> usize {
        scenes.div_ceil(self.batch_size)
    }

    /// Learning rate during `epoch` (0-based), as PyTorch's `StepLR` stepped after each epoch.
    pub fn lr_at_epoch(&self, epoch: usize) -> f64 {
        self.lr * self.lr_gamma.powi((epoch / self.lr_step_epochs) as i32)
    }

    /// Burn's per-step scheduler equivalent to the per-epoch `StepLR`.
    pub fn scheduler(&self, scenes: usize) -> burn::lr_scheduler::step::StepLrSchedulerConfig {
        burn::lr_scheduler::step::StepLrSchedulerConfig::new(
            self.lr,
            self.lr_step_epochs * self.steps_per_epoch(scenes).max(1),
        )
        .with_gamma(self.lr_gamma)
    }

    /// The core training loop's settings for this schedule (`sswnp::train::fit`): plain SGD,
    /// per-epoch StepLR, fixed order, no clipping, no early stopping (the original trains all
    /// epochs and keeps the lowest validation loss, which `fit` returns), no sampled validation
    /// metrics (the original computes none during training).
    pub fn core(&self, seed: u64) -> sswnp::train::TrainingConfig {
        sswnp::train::TrainingConfig::plain_sgd(
            self.epochs,
            self.batch_size,
            self.lr,
            self.lr_step_epochs,
            self.lr_gamma,
            self.shuffle,
            seed,
        )
    }

    /// Plain SGD as the original's.
    pub fn optimizer(&self) -> ModuleOptimizer {
        SgdConfig::new().init()
    }
}

/// One original optimiser step on a batch (forward, NLL, backward, SGD), on an autodiff device.
/// Returns the updated model and the loss. For benches and tests; real runs use the core loop.
pub fn train_step(
    model: Ssagcn,
    optimizer: &mut ModuleOptimizer,
    batch: &SceneBatch,
    lr: f64,
) -> (Ssagcn, f64) {
    let features = model.encode(&batch.observed);
    let loss = model.loss(&features, &batch.target);
    let value = loss.clone().into_scalar::<f32>() as f64;
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    (optimizer.step(lr, model, grads), value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_lr_per_epoch_equals_burn_per_step() {
        let c = SsagcnTrainingConfig::new();
        assert_eq!(c.steps_per_epoch(1000), 16);
        assert_eq!(c.steps_per_epoch(1024), 16);
        let mut s = c.scheduler(1000).init().unwrap();
        for epoch in 0..320 {
            for _ in 0..16 {
                let lr = s.step().base();
                assert!(
                    (lr - c.lr_at_epoch(epoch)).abs() < 1e-15,
                    "epoch {epoch}: {lr}"
                );
            }
        }
        assert!((c.lr_at_epoch(149) - 0.01).abs() < 1e-15);
        assert!((c.lr_at_epoch(150) - 0.002).abs() < 1e-15);
        assert!((c.lr_at_epoch(300) - 0.0004).abs() < 1e-15);
    }

    #[test]
    fn quirk_only_when_asked() {
        assert_eq!(SsagcnTrainingConfig::new().model_batch_quirk(), None);
        assert_eq!(
            SsagcnTrainingConfig::reproduce().model_batch_quirk(),
            Some(64)
        );
        assert!(SsagcnTrainingConfig::new().with_lr(0.0).validate().is_err());
        let core = SsagcnTrainingConfig::reproduce().core(7);
        assert!(core.validate().is_ok());
        assert!(!core.shuffle && core.batch_size == 64 && core.epochs == 500);
    }
}
