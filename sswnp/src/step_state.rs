//! What the training and validation steps read off the module burn-train hands them, beside
//! the method's own settings: the samples of the validation metric, the gradient clipping and
//! the non-finite guard. `train::fit` sets them from its config on the copy it trains; they are
//! training state, not part of the method ([`SswnpSettings`](crate::wrapper::SswnpSettings)),
//! and never saved with the weights. They ride on [`Sswnp`] only because burn-train calls its
//! steps on the model itself; a wrapping module would prefix every parameter's record key and
//! so break every checkpoint already written.

mod guard;

use std::sync::Arc;

pub(crate) use guard::{MAX_NAMED_PARAMETERS, NonFiniteGuard};
pub use guard::{NonFiniteEvent, NonFinitePolicy, NonFiniteTerm};

use crate::predictor::Predictor;
use crate::wrapper::Sswnp;

/// The training side's settings on a module; the default (no metric, no clipping, no guard)
/// is a module that was never handed to `train::fit`.
#[derive(Clone, Debug, Default)]
pub(crate) struct StepState {
    /// Samples drawn in each validation step for the `minADE@K` metric (0: none).
    pub valid_k: usize,
    /// Global gradient-norm clipping applied by the training step (none: off).
    pub clip_global_norm: Option<f32>,
    /// Back-propagates the two halves of each batch at the same time (only for a loss that
    /// sums over scenes or is written as sums; see `TrainingConfig::concurrent_halves`).
    pub concurrent_halves: bool,
    /// Checks every training step for non-finite values (none: unchecked).
    pub guard: Option<Arc<NonFiniteGuard>>,
}

impl<P: Predictor> Sswnp<P> {
    /// The module with the training side's settings replaced.
    pub(crate) fn with_step_state(mut self, step: StepState) -> Self {
        self.step = step;
        self
    }

    /// The module whose [`TrainStep`](burn::train::TrainStep) back-propagates the two halves
    /// of each batch at the same time when `on` (what `TrainingConfig::concurrent_halves`
    /// sets in `train::fit`; this is for a training loop of one's own). Only a loss that sums
    /// over scenes or is written as sums ([`crate::Predictor::splits_loss`]) is split; any
    /// other model's step ignores it.
    pub fn with_concurrent_halves(mut self, on: bool) -> Self {
        self.step.concurrent_halves = on;
        self
    }

    /// The training side's settings.
    pub(crate) fn step_state(&self) -> &StepState {
        &self.step
    }
}
