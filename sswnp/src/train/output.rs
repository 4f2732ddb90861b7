//! What one training or validation step hands to burn-train's metrics.

use burn::prelude::*;
use burn::train::ItemLazy;
use burn::train::metric::{Adaptor, LossInput};

use crate::metrics::DisplacementSums;

/// The output of one step of `Sswnp<P>`.
#[derive(Clone, Debug)]
pub struct SswnpOutput {
    /// The optimised loss (`L_total` in training, clean `L_tp` in validation), `[1]`.
    pub loss: Tensor<1>,
    /// `L_sup`, `[1]`.
    pub sup: Tensor<1>,
    /// `L_tp` of the clean view, `[1]`.
    pub clean: Tensor<1>,
    /// `L_tp` of the noisy view, `[1]` (zero without SC).
    pub noisy: Tensor<1>,
    /// `L_ss`, `[1]`.
    pub ss: Tensor<1>,
    /// Best-of-K errors of this batch, when samples were drawn.
    pub displacement: Option<DisplacementSums>,
    /// Training: the largest L2 norm of one parameter's gradient, before clipping (what
    /// `grad_clip_norm` acts on), `[1]`.
    pub grad_norm: Option<Tensor<1>>,
    /// Scenes in the batch.
    pub scenes: usize,
}

impl ItemLazy for SswnpOutput {
    fn sync(self) -> Result<Self, burn_std::ExecutionError> {
        self.loss.device().flush()?;
        Ok(Self {
            loss: self.loss.without_autodiff(),
            sup: self.sup.without_autodiff(),
            clean: self.clean.without_autodiff(),
            noisy: self.noisy.without_autodiff(),
            ss: self.ss.without_autodiff(),
            grad_norm: self.grad_norm.map(|t| t.without_autodiff()),
            ..self
        })
    }
}

impl Adaptor<LossInput> for SswnpOutput {
    fn adapt(&self) -> LossInput {
        LossInput::new(self.loss.clone())
    }
}

/// Input of [`super::ScalarMetric`]: one named scalar of a step.
#[derive(Clone, Debug)]
pub struct ScalarInput {
    /// `L_sup`, `L_ss`, the clean and noisy views' `L_tp` of the step and, in training, the
    /// largest per-parameter gradient norm.
    pub values: Vec<(ScalarKind, Tensor<1>)>,
}

/// Which logged scalar a [`super::ScalarMetric`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarKind {
    /// `L_sup`.
    Sup,
    /// `L_ss`.
    Ss,
    /// `L_tp` of the clean view.
    Clean,
    /// `L_tp` of the noisy view (zero without SC).
    Noisy,
    /// The largest per-parameter gradient norm of a training step (before clipping).
    GradNorm,
}

impl Adaptor<ScalarInput> for SswnpOutput {
    fn adapt(&self) -> ScalarInput {
        let mut values = vec![
            (ScalarKind::Sup, self.sup.clone()),
            (ScalarKind::Ss, self.ss.clone()),
            (ScalarKind::Clean, self.clean.clone()),
            (ScalarKind::Noisy, self.noisy.clone()),
        ];
        values.extend(self.grad_norm.clone().map(|g| (ScalarKind::GradNorm, g)));
        ScalarInput { values }
    }
}

/// Input of [`super::DisplacementMetric`].
#[derive(Clone, Debug)]
pub struct DisplacementInput {
    /// Best-of-K sums of the batch.
    pub sums: Option<DisplacementSums>,
}

impl Adaptor<DisplacementInput> for SswnpOutput {
    fn adapt(&self) -> DisplacementInput {
        DisplacementInput {
            sums: self.displacement,
        }
    }
}
