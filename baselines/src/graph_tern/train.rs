//! The optimisation semantics of `train.py`, and a plain training step on them.
//!
//! `train.py`: batch size 1 window, shuffled; `loss.backward()` per window, so gradients are
//! **summed** over 128 windows, then one plain SGD step (lr 1e-4, no momentum, no weight decay,
//! no clipping; the last partial group steps too); StepLR(step 128 epochs, γ 0.8) stepped once
//! per epoch (the checkpoints' `use_lrschd=True`); 512 epochs; the epoch with the lowest mean
//! validation loss is kept.
//!
//! With [`GraphTernLoss::total`](super::GraphTernLoss) being the sum of per-window losses, a
//! 128-window batch and SGD at lr 1e-4 on that sum is exactly one original optimiser step.

use burn::optim::{GradientsParams, ModuleOptimizer, SgdConfig};
use burn::prelude::*;
use sswnp::train::TrainingConfig;
use sswnp::{Predictor, Scene, SceneBatcher};

use super::model::GraphTern;

/// Training settings of the original (`train.py` + the checkpoints' `args.pkl`).
#[derive(Config, Debug)]
pub struct GraphTernTrainingConfig {
    /// SGD learning rate on the window-summed loss.
    #[config(default = 1e-4)]
    pub lr: f64,
    /// Windows per optimiser step (gradients summed over them).
    #[config(default = 128)]
    pub batch_windows: usize,
    /// Windows per backward pass in `to_sswnp`: each step sums the gradients of
    /// `batch_windows / pass_windows` passes (burn-train's gradient accumulation), the same
    /// optimiser step as one 128-window pass with a sixth of its peak memory.
    #[config(default = 16)]
    pub pass_windows: usize,
    /// StepLR period in epochs.
    #[config(default = 128)]
    pub lr_step_epochs: usize,
    /// StepLR factor.
    #[config(default = 0.8)]
    pub lr_gamma: f64,
    /// Epochs.
    #[config(default = 512)]
    pub epochs: usize,
    /// Training-time augmentation on.
    #[config(default = true)]
    pub augment: bool,
}

impl GraphTernTrainingConfig {
    /// Learning rate during `epoch` (0-based): `lr · γ^⌊epoch / step⌋`.
    pub fn lr_at_epoch(&self, epoch: usize) -> f64 {
        self.lr
            * self
                .lr_gamma
                .powi((epoch / self.lr_step_epochs.max(1)) as i32)
    }

    /// Optimiser steps per epoch on `windows` training windows (the last partial batch steps).
    pub fn steps_per_epoch(&self, windows: usize) -> usize {
        windows.div_ceil(self.batch_windows.max(1))
    }

    /// The StepLR period in optimiser iterations, for schedulers that count iterations
    /// (Burn's `StepLrSchedulerConfig::new(lr, step_size).with_gamma(γ)` steps per batch).
    pub fn lr_step_iterations(&self, windows: usize) -> usize {
        self.lr_step_epochs * self.steps_per_epoch(windows)
    }

    /// The optimiser: plain SGD.
    pub fn optimizer(&self) -> SgdConfig {
        SgdConfig::new()
    }

    /// The same settings for `sswnp::train::fit`: steps of 128 windows with the model's
    /// window-summed loss, in batches of `pass_windows` whose gradients are summed (a
    /// `pass_windows` that does not divide `batch_windows` falls back to one pass per step),
    /// plain SGD, StepLR counted in epochs, no clipping, no early stopping, model selection on
    /// the validation loss. `valid_k = 0`: the original selects on the loss only, and sampling
    /// metrics every epoch would cost time.
    pub fn to_sswnp(&self, seed: u64) -> TrainingConfig {
        let pass = match self.pass_windows {
            p if p > 0 && self.batch_windows % p == 0 => p,
            _ => self.batch_windows,
        };
        TrainingConfig {
            grad_accumulation: self.batch_windows / pass.max(1),
            ..TrainingConfig::plain_sgd(
                self.epochs,
                pass,
                self.lr,
                self.lr_step_epochs,
                self.lr_gamma,
                true,
                seed,
            )
        }
    }
}

/// One optimiser step on `scenes` (one original accumulation group): augment (when `augment`),
/// encode, the window-summed loss, backward, SGD at `lr`. Returns the updated model and the
/// loss value. `model` must live on an autodiff device.
pub fn train_step(
    model: GraphTern,
    optim: &mut ModuleOptimizer,
    scenes: &[Scene],
    lr: f64,
    augment: bool,
    device: &Device,
) -> (GraphTern, f32) {
    let batch = SceneBatcher::default().batch_scenes(scenes, device);
    let batch = if augment { model.augment(batch) } else { batch };
    let features = model.encode(&batch.observed);
    let loss = model.loss(&features, &batch.target);
    let value: f32 = loss.clone().into_scalar();
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    (optim.step(lr, model, grads), value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_matches_train_py() {
        let c = GraphTernTrainingConfig::new();
        assert_eq!(c.lr_at_epoch(0), 1e-4);
        assert!((c.lr_at_epoch(127) - 1e-4).abs() < 1e-15);
        assert!((c.lr_at_epoch(128) - 8e-5).abs() < 1e-15);
        assert!((c.lr_at_epoch(511) - 1e-4 * 0.8f64.powi(3)).abs() < 1e-15);
        // ETH's training part: 2785 windows -> 22 steps per epoch, the last one partial.
        assert_eq!(c.steps_per_epoch(2785), 22);
        assert_eq!(c.lr_step_iterations(2785), 128 * 22);
        let t = c.to_sswnp(3);
        // 8 passes of 16 windows summed per step: the same 22 optimiser steps an epoch.
        assert_eq!(
            (t.batch_size, t.epochs, t.grad_accumulation, t.seed),
            (16, 512, 8, 3)
        );
        assert_eq!(2785usize.div_ceil(t.batch_size).div_ceil(8), 22);
        let one_pass = c.clone().with_pass_windows(128).to_sswnp(3);
        assert_eq!((one_pass.batch_size, one_pass.grad_accumulation), (128, 1));
        let odd = c.clone().with_pass_windows(48).to_sswnp(3);
        assert_eq!((odd.batch_size, odd.grad_accumulation), (128, 1));
        assert_eq!(
            t.lr_schedule,
            sswnp::train::LrSchedule::Step {
                every_epochs: 128,
                gamma: 0.8
            }
        );
        assert!(t.validate().is_ok());
    }
}
