//! Divergence never goes unnoticed: every training step checks its loss terms and gradients.
//!
//! A non-finite value either stops the run with an error naming the epoch, the step and the
//! term that went non-finite first, or (when the config says so) the step is skipped, no
//! parameter moves, and the skip is counted in `report.json`.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use burn::train::Interrupter;
use serde::{Deserialize, Serialize};

/// What a training step does when a loss term or a gradient is NaN or infinite.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum NonFinitePolicy {
    /// Stop the run with `train::TrainError::NonFinite`.
    #[default]
    Stop,
    /// Leave the parameters unchanged for that step, count it, and go on.
    Skip,
}

/// Which quantity of a training step went non-finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NonFiniteTerm {
    /// `L_tp` of the clean view.
    CleanLoss,
    /// `L_tp` of the noisy view.
    NoisyLoss,
    /// The noise-prediction loss `L_ss`.
    NoiseLoss,
    /// The total loss, although each term was finite (an overflow of the sum).
    Total,
    /// A gradient, although every loss term was finite.
    Gradient,
}

impl std::fmt::Display for NonFiniteTerm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::CleanLoss => "L_tp (clean view)",
            Self::NoisyLoss => "L_tp (noisy view)",
            Self::NoiseLoss => "L_ss",
            Self::Total => "L_total",
            Self::Gradient => "a gradient",
        })
    }
}

/// Where a non-finite value first appeared.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NonFiniteEvent {
    /// 1-based epoch.
    pub epoch: usize,
    /// 1-based training step within the epoch.
    pub step: usize,
    /// The first term found non-finite (clean loss, then noisy loss, then `L_ss`).
    pub term: NonFiniteTerm,
    /// For [`NonFiniteTerm::Gradient`]: the parameters whose gradient holds a NaN or an
    /// infinity, as module paths (`trcnns.2.c_conv.weight`), at most
    /// [`MAX_NAMED_PARAMETERS`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameters: Vec<String>,
}

/// How many non-finite parameters a [`NonFiniteEvent`] names.
pub const MAX_NAMED_PARAMETERS: usize = 8;

impl NonFiniteEvent {
    /// `"a gradient (in trcnns.2.c_conv.weight, …)"`, or the term alone.
    pub fn what(&self) -> String {
        if self.parameters.is_empty() {
            self.term.to_string()
        } else {
            format!("{} (in {})", self.term, self.parameters.join(", "))
        }
    }
}

/// Shared between the model copies burn-train makes and `train::fit`, which reads it after
/// the last epoch.
pub struct NonFiniteGuard {
    policy: NonFinitePolicy,
    interrupter: Interrupter,
    skipped: AtomicUsize,
    first: Mutex<Option<NonFiniteEvent>>,
}

impl std::fmt::Debug for NonFiniteGuard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NonFiniteGuard")
            .field("policy", &self.policy)
            .field("skipped", &self.skipped())
            .field("first", &self.first())
            .finish()
    }
}

impl NonFiniteGuard {
    pub(crate) fn new(policy: NonFinitePolicy, interrupter: Interrupter) -> Self {
        Self {
            policy,
            interrupter,
            skipped: AtomicUsize::new(0),
            first: Mutex::new(None),
        }
    }

    /// Records a non-finite step. Returns true when the step must be skipped (its update
    /// dropped); with [`NonFinitePolicy::Stop`] it also asks burn-train to stop.
    pub(crate) fn report(&self, event: NonFiniteEvent) -> bool {
        let message = format!(
            "non-finite {} at epoch {}, step {}",
            event.what(),
            event.epoch,
            event.step
        );
        let mut first = self.first.lock().unwrap_or_else(|e| e.into_inner());
        if first.is_none() {
            *first = Some(event);
        }
        drop(first);
        self.skipped.fetch_add(1, Ordering::SeqCst);
        if self.policy == NonFinitePolicy::Stop {
            self.interrupter.stop(Some(&message));
        }
        true
    }

    /// Steps whose update was dropped.
    pub fn skipped(&self) -> usize {
        self.skipped.load(Ordering::SeqCst)
    }

    /// The first non-finite step, if any.
    pub fn first(&self) -> Option<NonFiniteEvent> {
        self.first.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}
