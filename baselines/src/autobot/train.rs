//! The original training schedule (`train.py`, `process_args.py`, README TrajNet++ command) as
//! the core loop's [`TrainingConfig`], and a manual step for benches.
//!
//! * `optim.Adam(lr=7.5e-4, eps=1e-4)` → [`Optimizer::Adam`] with `epsilon = 1e-4` (Burn's
//!   Adam adds ε to `√v̂` as PyTorch does).
//! * `MultiStepLR(milestones=[10, 20, 30, 40, 50], gamma=0.5)` stepped after each epoch →
//!   [`LrSchedule::MultiStep`] (epochs, converted to optimiser steps by the loop).
//! * `clip_grad_norm_(parameters, 5)` → [`TrainingConfig::grad_clip_global_norm`] (one norm
//!   over all parameters, as PyTorch; Burn's own clipping is per tensor).
//! * 150 epochs, batch 64, shuffled, last partial batch kept, seed 1 (`--seed 1`).
//! * Model selection: the original keeps the epoch of the best validation scene-minADE
//!   (`best_models_ade.pth`) and, separately, of the best scene-minFDE; the core loop keeps the
//!   lowest validation loss (deviation 6 in the module docs).

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use sswnp::train::{LrSchedule, Optimizer, TrainingConfig};
use sswnp::{Predictor, SceneBatch};

use super::model::Autobot;

/// `--learning-rate 7.5e-4`.
pub const LEARNING_RATE: f64 = 7.5e-4;
/// `--adam-epsilon 1e-4`.
pub const ADAM_EPSILON: f32 = 1e-4;
/// `--learning-rate-sched 10 20 30 40 50`.
pub const LR_MILESTONES: [usize; 5] = [10, 20, 30, 40, 50];
/// MultiStepLR factor (hard-coded 0.5 in `train.py`).
pub const LR_GAMMA: f64 = 0.5;
/// `--num-epochs` default.
pub const EPOCHS: usize = 150;
/// `--batch-size 64`.
pub const BATCH_SIZE: usize = 64;
/// `--grad-clip-norm 5`.
pub const GRAD_CLIP_NORM: f32 = 5.0;
/// `--seed 1` in the README command.
pub const SEED: u64 = 1;

/// The original schedule for `sswnp::train::fit`, with `valid_k = 6` (the `c` modes) for the
/// validation `minADE@6` curves.
#[allow(clippy::needless_update)]
pub fn training_config(seed: u64) -> TrainingConfig {
    TrainingConfig {
        epochs: EPOCHS,
        batch_size: BATCH_SIZE,
        optimizer: Optimizer::Adam {
            beta1: 0.9,
            beta2: 0.999,
            weight_decay: 0.0,
            epsilon: ADAM_EPSILON,
        },
        lr: LEARNING_RATE,
        lr_schedule: LrSchedule::MultiStep {
            milestones: LR_MILESTONES.to_vec(),
            gamma: LR_GAMMA,
        },
        grad_accumulation: 1,
        grad_clip_norm: None,
        grad_clip_global_norm: Some(GRAD_CLIP_NORM),
        early_stopping_patience: None,
        valid_k: 6,
        shuffle: true,
        seed,
        ..TrainingConfig::default()
    }
}

/// Learning rate during `epoch` (0-based), as `MultiStepLR` stepped after each epoch.
pub fn lr_at_epoch(epoch: usize) -> f64 {
    let passed = LR_MILESTONES.iter().filter(|&&m| epoch >= m).count();
    LEARNING_RATE * LR_GAMMA.powi(passed as i32)
}

/// The original's Adam.
pub fn optimizer() -> ModuleOptimizer {
    AdamConfig::new().with_epsilon(ADAM_EPSILON).init()
}

/// One original optimiser step on a batch (forward, loss, backward, global-norm clip 5, Adam)
/// on an autodiff device. Returns the updated model and the loss. For benches and tests; real
/// runs use the core loop.
pub fn train_step(
    model: Autobot,
    optimizer: &mut ModuleOptimizer,
    batch: &SceneBatch,
    lr: f64,
) -> (Autobot, f64) {
    let f = model.encode(&batch.observed);
    let loss = model.loss(&f, &batch.target);
    let value = loss.clone().into_scalar::<f32>() as f64;
    let mut grads = GradientsParams::from_grads(loss.backward(), &model);
    sswnp::train::clip_grad_global_norm(&model, &mut grads, GRAD_CLIP_NORM);
    (optimizer.step(lr, model, grads), value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multistep_schedule() {
        assert_eq!(lr_at_epoch(0), 7.5e-4);
        assert_eq!(lr_at_epoch(9), 7.5e-4);
        assert_eq!(lr_at_epoch(10), 3.75e-4);
        assert!((lr_at_epoch(50) - 7.5e-4 / 32.0).abs() < 1e-15);
        assert!((lr_at_epoch(149) - 2.34375e-5).abs() < 1e-15);
        let c = training_config(SEED);
        c.validate().unwrap();
        assert_eq!(c.seed, 1);
    }
}
