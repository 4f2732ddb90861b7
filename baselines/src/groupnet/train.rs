//! The original training schedule (`train_hyper_nba.py` defaults = the README command).
//!
//! `optim.Adam(lr=1e-4)` with PyTorch's defaults (β = (0.9, 0.999), ε = 1e-8, no weight decay),
//! `StepLR(step_size=10, gamma=0.5)` stepped once per epoch, 100 epochs, batches of 32 shuffled
//! scenes (the last partial batch kept), no gradient clipping, no augmentation. The original has
//! no validation set and no model selection (it saves every 5 epochs); `sswnp::train::fit`
//! always validates and keeps the lowest validation loss, so a caller that wants the
//! original's "last epoch" reads the last checkpoint instead (deviation 6 in the module docs).

use sswnp::train::{LrSchedule, Optimizer, TrainingConfig};

/// Epochs (`--num_epochs 100`).
pub const EPOCHS: usize = 100;
/// Scenes per batch (`--batch_size 32`).
pub const BATCH_SIZE: usize = 32;
/// Adam learning rate (`--lr 1e-4`).
pub const LR: f64 = 1e-4;
/// StepLR period in epochs (`--decay_step 10`).
pub const LR_STEP_EPOCHS: usize = 10;
/// StepLR factor (`--decay_gamma 0.5`).
pub const LR_GAMMA: f64 = 0.5;
/// The original's seed (`--seed 1`).
pub const SEED: u64 = 1;

/// The original schedule as a [`TrainingConfig`], with `seed` (the original uses 1) and
/// `valid_k` samples for the validation metrics (20 = the evaluation's K; 0 = off).
pub fn training_config(seed: u64, valid_k: usize) -> TrainingConfig {
    TrainingConfig {
        epochs: EPOCHS,
        batch_size: BATCH_SIZE,
        optimizer: Optimizer::Adam {
            beta1: 0.9,
            beta2: 0.999,
            weight_decay: 0.0,
            // Burn's default, unchanged when `epsilon` became a field (PyTorch's is 1e-8).
            epsilon: 1e-5,
        },
        lr: LR,
        lr_schedule: LrSchedule::Step {
            every_epochs: LR_STEP_EPOCHS,
            gamma: LR_GAMMA,
        },
        grad_accumulation: 1,
        grad_clip_norm: None,
        early_stopping_patience: None,
        valid_k,
        shuffle: true,
        seed,
        ..TrainingConfig::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_original_schedule_validates() {
        let c = training_config(SEED, 20);
        c.validate().unwrap();
        assert_eq!((c.epochs, c.batch_size, c.lr), (100, 32, 1e-4));
        assert_eq!(
            c.lr_schedule,
            LrSchedule::Step {
                every_epochs: 10,
                gamma: 0.5
            }
        );
        assert!(c.grad_clip_norm.is_none() && c.shuffle);
    }
}
