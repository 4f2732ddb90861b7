//! The plug-in point: what a trajectory model must provide to be trained with SSWNP.

use std::sync::Arc;

use burn::module::ModuleDisplay;
use burn::prelude::*;

use crate::scene::{Observed, SceneBatch, Target};

/// A trajectory predictor split into a feature extractor `Θ_fe` ([`encode`](Predictor::encode))
/// and a predictor head `Θ_sup` ([`decode`](Predictor::decode)), with its own trajectory loss
/// `L_tp` ([`loss`](Predictor::loss)).
///
/// [`crate::Sswnp`] wraps any `Predictor` and adds the noisy view, the consistency loss and the
/// noise-prediction head. Five methods are required (`feature_dim`, `encode`, `agent_features`,
/// `decode`, `loss`); the hooks have defaults that suit most models.
///
/// `encode` sees only the [`Observed`] past, never the future: that is how the "no value after
/// `t_obs` reaches a model input" invariant is kept by the types. A model that needs the
/// ground truth in training (a CVAE posterior, teacher forcing, guided samples) reads it in
/// [`loss`](Predictor::loss), which receives the [`Target`].
///
/// See the crate documentation for a complete worked example.
pub trait Predictor: Module + ModuleDisplay + core::fmt::Debug + Send + 'static {
    /// Output of `Θ_fe`: whatever `decode` and `loss` need (features, cached inputs, anchors).
    type Features: Clone;

    /// Size `D` of the per-agent feature vector returned by
    /// [`agent_features`](Predictor::agent_features); the noise head reads `D` values.
    fn feature_dim(&self) -> usize;

    /// `Θ_fe`: encodes the observed past.
    ///
    /// # Shapes
    /// - `observed.past`: `[scenes, agents, T_obs, 2]`, absolute positions.
    fn encode(&self, observed: &Observed) -> Self::Features;

    /// The per-agent feature vectors in `features` that the noise head reads.
    ///
    /// # Shapes
    /// - returns `[scenes, agents, D]` with `D = feature_dim()`.
    fn agent_features(&self, features: &Self::Features) -> Tensor<3>;

    /// `Θ_sup`: draws `k` future samples per agent, in absolute positions.
    ///
    /// # Shapes
    /// - returns `[scenes, agents, k, T_pred, 2]`.
    fn decode(&self, features: &Self::Features, k: usize) -> Tensor<5>;

    /// `L_tp`: the model's own training loss for one view, a scalar `[1]`.
    ///
    /// Called once for the clean view and, with consistency on, once for the noisy view, with
    /// the same (clean) target.
    fn loss(&self, features: &Self::Features, target: &Target) -> Tensor<1>;

    /// Training-time data augmentation applied to the whole batch (past and future) before the
    /// noisy view is built. Default: none.
    fn augment(&self, batch: SceneBatch) -> SceneBatch {
        batch
    }

    /// Which observed waypoints may be noised, `[scenes, agents, T_obs]` with 1 = may be noised.
    /// Default: every existing observed point (`observed.past_mask`); padding is never noised,
    /// whatever this returns, because the wrapper multiplies by `past_mask` again.
    fn noise_mask(&self, observed: &Observed) -> Tensor<3> {
        observed.past_mask.clone()
    }

    /// How `loss` reduces over the scenes of a batch; `L_ss` is reduced the same way so that λ
    /// keeps its meaning. Default: a mean. A model whose loss is a *sum* of per-window losses
    /// (to reproduce an original that summed gradients over single-window steps) returns
    /// [`LossReduction::SumOverScenes`].
    fn loss_reduction(&self) -> LossReduction {
        LossReduction::Mean
    }

    /// `L_tp` of one view as [`LossSums`]: quantities that add over scenes and the function of
    /// their batch totals that gives the loss, so that `loss(f, t)` equals
    /// `loss_sums(f, t).loss()` (a model implements `loss` through it). With it
    /// (and [`splits_loss`](Predictor::splits_loss) true), `concurrent_halves` splits the batch
    /// of a model whose loss is a mean, or a clamp of a batch mean, *exactly*: the step adds the
    /// two halves' sums before it takes the loss and its derivatives. Default: `None`.
    fn loss_sums(&self, features: &Self::Features, target: &Target) -> Option<LossSums> {
        let _ = (features, target);
        None
    }

    /// Whether [`loss_sums`](Predictor::loss_sums) returns `Some`; checked before training,
    /// when no features exist yet. Default: false.
    fn splits_loss(&self) -> bool {
        false
    }

    /// Encodes the clean and the noisy view, and says whether their autodiff graphs are apart
    /// ([`Views::apart`], the default: [`encode`](Predictor::encode) twice) or shared
    /// ([`Views::shared`]: both views in one batched pass, which an override may do when the
    /// model allows it). With graphs apart the training step back-propagates the clean view's
    /// loss before it builds the noisy one's, so only one view's loss graph is held at a time;
    /// with a shared graph it runs one backward pass (Burn cannot run a second one through a
    /// consumed graph).
    fn encode_views(&self, clean: &Observed, noisy: &Observed) -> Views<Self::Features> {
        Views::apart(self.encode(clean), self.encode(noisy))
    }

    /// Whether this model already scores its noisy view from the **clean** last observed
    /// position (its `encode_views` carries the clean anchor into the noisy features, so the
    /// noisy view's targets are the clean future displacements). The wrapper then refuses
    /// [`crate::NoisyAnchor::ShiftTarget`], which would shift the target a second time.
    /// Default: false.
    fn keeps_clean_anchor(&self) -> bool {
        false
    }
}

/// The two views' features from [`Predictor::encode_views`], and how they were built.
#[derive(Clone, Debug)]
pub struct Views<F> {
    /// `Θ_fe(X)`.
    pub clean: F,
    /// `Θ_fe(X~)`.
    pub noisy: F,
    /// Whether the two were built in autodiff graphs of their own.
    pub apart: bool,
}

impl<F> Views<F> {
    /// Two views encoded in graphs of their own (e.g. two calls of `encode`).
    pub fn apart(clean: F, noisy: F) -> Self {
        Self {
            clean,
            noisy,
            apart: true,
        }
    }

    /// Two views encoded in one pass, sharing their autodiff graph.
    pub fn shared(clean: F, noisy: F) -> Self {
        Self {
            clean,
            noisy,
            apart: false,
        }
    }

    /// `(clean, noisy)`.
    pub fn into_pair(self) -> (F, F) {
        (self.clean, self.noisy)
    }
}

/// How a predictor's `L_tp` reduces over the scenes of a batch (see
/// [`Predictor::loss_reduction`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LossReduction {
    /// A mean over the batch: `L_ss` is the MSE over all real agents of the batch.
    #[default]
    Mean,
    /// A sum of per-scene losses: `L_ss` is the per-scene MSE summed over scenes.
    SumOverScenes,
}

/// A loss written as a function of sums over the scenes of a batch (see
/// [`Predictor::loss_sums`]): `L = join(Σ_scenes s)`. Squared-error sums and the counts that
/// divide them add over disjoint sets of scenes; a mean, or a clamp of a mean, does not, so a
/// batch split in parts is scored exactly by adding the parts' `sums` and joining once.
#[derive(Clone)]
pub struct LossSums {
    /// `[m]`: the sums (counts that no parameter reaches may be entries too).
    pub sums: Tensor<1>,
    /// The loss from the sums of the whole batch, `[m] → [1]`, in Burn ops.
    pub join: Arc<dyn Fn(Tensor<1>) -> Tensor<1> + Send + Sync>,
}

impl LossSums {
    /// `sums` (`[m]`) and the `join` that makes them a loss.
    pub fn new(
        sums: Tensor<1>,
        join: impl Fn(Tensor<1>) -> Tensor<1> + Send + Sync + 'static,
    ) -> Self {
        Self {
            sums,
            join: Arc::new(join),
        }
    }

    /// The loss of these sums alone, `[1]`.
    pub fn loss(&self) -> Tensor<1> {
        (self.join)(self.sums.clone())
    }

    /// Both losses in one: the sums side by side, the joins added.
    pub fn add(self, other: LossSums) -> LossSums {
        let m = self.sums.dims()[0];
        let n = other.sums.dims()[0];
        let (a, b) = (self.join, other.join);
        LossSums::new(Tensor::cat(vec![self.sums, other.sums], 0), move |s| {
            a(s.clone().narrow(0, 0, m)) + b(s.narrow(0, m, n))
        })
    }
}

impl core::fmt::Debug for LossSums {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LossSums")
            .field("sums", &self.sums.dims())
            .finish_non_exhaustive()
    }
}
