//! `Sswnp<P>`: the decorator that trains any [`Predictor`] with SSWNP.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::noise::{
    HeadActivation, NoiseHead, NoiseHeadConfig, masked_mse, masked_mse_scene_sum, masked_mse_sums,
    sample_waypoint_noise,
};
use crate::predictor::{LossReduction, LossSums};
use crate::predictor::{Predictor, Views};
use crate::recipe::{NoisyAnchor, ViewWeighting};
use crate::scene::{Observed, SceneBatch};
use crate::step_state::StepState;

/// An SSWNP setting that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SswnpConfigError {
    /// ω or λ is NaN, infinite or negative.
    #[error("sswnp.{field} must be finite and >= 0, got {value}")]
    InvalidWeight {
        /// `omega` or `lambda`.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The noise head has a zero-width layer.
    #[error("sswnp.head_hidden: layer widths must be > 0, got {0:?}")]
    InvalidHead(Vec<usize>),
    /// `anchor: ShiftTarget` on a model that already scores its noisy view from the clean
    /// anchor ([`Predictor::keeps_clean_anchor`]): the target would be shifted twice.
    #[error(
        "sswnp.anchor: ShiftTarget on a model that already keeps the clean anchor in its noisy view would shift the target twice; use Noisy or CleanLast"
    )]
    AnchorTwice,
}

/// Configuration of the SSWNP wrapper.
#[derive(Config, Debug, PartialEq)]
pub struct SswnpConfig {
    /// Noise scale ω (metres): `Φ = ω·N(0,1)`.
    pub omega: f64,
    /// Weight λ of the noise-prediction loss `L_ss`.
    pub lambda: f64,
    /// Spatial consistency (SC): also apply `L_tp` to the noisy view.
    #[config(default = true)]
    pub consistency: bool,
    /// Noise prediction (NP): train the head `Θ_ss` to predict `Φ`.
    #[config(default = true)]
    pub noise_prediction: bool,
    /// Hidden widths of the noise head.
    #[config(default = "vec![128, 64]")]
    pub head_hidden: Vec<usize>,
    /// Activation of the noise head.
    #[config(default = "HeadActivation::Relu")]
    pub head_activation: HeadActivation,
    /// How the two views' `L_tp` are combined (the paper: summed).
    #[config(default = "ViewWeighting::Sum")]
    pub views: ViewWeighting,
    /// Where the noisy view is anchored (the paper: every observed point noised).
    #[config(default = "NoisyAnchor::Noisy")]
    pub anchor: NoisyAnchor,
}

impl SswnpConfig {
    /// The plain predictor: no noisy view, no head. `Sswnp` then reduces exactly to `P`.
    pub fn baseline() -> Self {
        Self::new(0.0, 0.0)
            .with_consistency(false)
            .with_noise_prediction(false)
    }

    /// Checks ω, λ and the head widths.
    pub fn validate(&self) -> Result<(), SswnpConfigError> {
        for (field, value) in [("omega", self.omega), ("lambda", self.lambda)] {
            if !value.is_finite() || value < 0.0 {
                return Err(SswnpConfigError::InvalidWeight { field, value });
            }
        }
        if self.head_hidden.contains(&0) {
            return Err(SswnpConfigError::InvalidHead(self.head_hidden.clone()));
        }
        Ok(())
    }

    /// Wraps `predictor`; the head is built only when noise prediction is on.
    pub fn init<P: Predictor>(
        &self,
        predictor: P,
        t_obs: usize,
        device: &Device,
    ) -> Result<Sswnp<P>, SswnpConfigError> {
        self.validate()?;
        if self.anchor == NoisyAnchor::ShiftTarget
            && self.consistency
            && predictor.keeps_clean_anchor()
        {
            return Err(SswnpConfigError::AnchorTwice);
        }
        let head = self.noise_prediction.then(|| {
            NoiseHeadConfig::new(predictor.feature_dim(), t_obs)
                .with_hidden(self.head_hidden.clone())
                .with_activation(self.head_activation)
                .init(device)
        });
        materialize(&predictor);
        if let Some(h) = &head {
            materialize(h);
        }
        Ok(Sswnp {
            predictor,
            head,
            settings: SswnpSettings {
                omega: self.omega,
                lambda: self.lambda,
                consistency: self.consistency,
                noise_prediction: self.noise_prediction,
                views: self.views,
                anchor: self.anchor,
            },
            step: StepState::default(),
        })
    }
}

/// The scalar settings kept by the module (not parameters).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SswnpSettings {
    /// ω.
    pub omega: f64,
    /// λ.
    pub lambda: f64,
    /// SC on.
    pub consistency: bool,
    /// NP on.
    pub noise_prediction: bool,
    /// How the two views' `L_tp` are combined.
    #[serde(default)]
    pub views: ViewWeighting,
    /// Where the noisy view is anchored.
    #[serde(default)]
    pub anchor: NoisyAnchor,
}

/// A predictor trained with Self-Supervised Waypoint Noise Prediction.
///
/// `Sswnp<P>` is itself a Burn module (the predictor and the head are sub-modules), so it is
/// saved, loaded and optimised like any other.
#[derive(Module, Debug)]
pub struct Sswnp<P> {
    /// The wrapped model (`Θ_fe` + `Θ_sup`).
    pub predictor: P,
    /// `Θ_ss`, present when noise prediction is on.
    pub head: Option<NoiseHead>,
    #[module(skip)]
    settings: SswnpSettings,
    /// What the training steps read besides the method (set by `train::fit`).
    #[module(skip)]
    pub(crate) step: StepState,
}

/// The losses of one training step, each `[1]`.
#[derive(Clone, Debug)]
pub struct SswnpLosses {
    /// `L_total = L_sup + λ·L_ss`, the value that is back-propagated.
    pub total: Tensor<1>,
    /// `L_sup = w·(L_tp(clean) [+ L_tp(noisy)])`, `w` the per-view weight.
    pub sup: Tensor<1>,
    /// `L_tp` of the clean view alone.
    pub clean: Tensor<1>,
    /// `L_ss` (zero when noise prediction is off).
    pub ss: Tensor<1>,
}

/// A part of `L_total` that the training step back-propagates on its own (see
/// [`Sswnp::train_by_view`]): each term is `[1]`, absent when not part of it.
/// `T` is a `[1]` tensor, or [`LossSums`] in the step that splits a batch exactly.
#[derive(Clone, Debug)]
pub struct LossPart<T = Tensor<1>> {
    /// `L_tp` of the clean view.
    pub clean: Option<T>,
    /// `L_tp` of the noisy view (with SC).
    pub noisy: Option<T>,
    /// The part's terms of `L_ss` (unweighted; with NP).
    pub ss: Option<T>,
}

impl SswnpSettings {
    /// The factor on each view's `L_tp` in `L_sup`: 1 with one view or summed views, ½ for
    /// [`ViewWeighting::Mean`] with consistency on.
    pub fn per_view(&self) -> f64 {
        if self.consistency {
            self.views.per_view()
        } else {
            1.0
        }
    }
}

impl LossPart {
    /// `w·L_tp(clean) + w·L_tp(noisy) + λ·L_ss` over the terms the part holds, `[1]`, with `w`
    /// the per-view weight ([`SswnpSettings::per_view`]; 1 leaves the terms untouched).
    pub fn total(&self, lambda: f64, per_view: f64) -> Tensor<1> {
        let w = |t: &Option<Tensor<1>>| {
            t.clone().map(|t| {
                if per_view == 1.0 {
                    t
                } else {
                    t.mul_scalar(per_view)
                }
            })
        };
        let ss = self.ss.clone().map(|ss| ss.mul_scalar(lambda));
        [w(&self.clean), w(&self.noisy), ss]
            .into_iter()
            .flatten()
            .reduce(|a, b| a + b)
            .expect("a loss part holds at least one term")
    }
}

impl<P: Predictor> Sswnp<P> {
    /// The settings this module was built with.
    pub fn settings(&self) -> SswnpSettings {
        self.settings
    }

    /// Training forward pass on one batch: augmentation, the clean view, and (when SC or NP is
    /// on) the noisy view `X~ = X + Φ`.
    ///
    /// `L_total = w·(L_tp(clean) + [SC] L_tp(noisy))
    ///            + [NP] λ·(MSE(Θ_ss(fe(X)), 0) + MSE(Θ_ss(fe(X~)), Φ))`,
    /// with `w` = 1 for the paper's summed views and ½ for [`ViewWeighting::Mean`].
    ///
    /// With SC and NP off nothing random is drawn and this is exactly
    /// `P::loss(P::encode(augment(batch)))`.
    pub fn forward_train(&self, batch: SceneBatch) -> SswnpLosses {
        // The parts of `train_by_view`, all kept: one graph for one backward pass.
        let mut parts = Vec::new();
        self.train_by_view(batch, |part| {
            parts.push(part);
            true
        });
        let sum = |terms: Vec<Tensor<1>>| terms.into_iter().reduce(|a, b| a + b);
        let clean = sum(parts.iter().filter_map(|p| p.clean.clone()).collect())
            .expect("the clean view is always a part");
        let noisy = sum(parts.iter().filter_map(|p| p.noisy.clone()).collect());
        let ss = sum(parts.iter().filter_map(|p| p.ss.clone()).collect())
            .unwrap_or_else(|| clean.zeros_like());
        let sup = match noisy {
            Some(n) => {
                let (both, w) = (clean.clone() + n, self.settings.per_view());
                if w == 1.0 { both } else { both.mul_scalar(w) }
            }
            None => clean.clone(),
        };
        SswnpLosses {
            total: sup.clone() + ss.clone().mul_scalar(self.settings.lambda),
            sup,
            clean,
            ss,
        }
    }

    /// [`Self::forward_train`] in parts, for the training step. Where the predictor builds
    /// the two views' graphs apart ([`crate::Views::apart`]), the clean view's part of
    /// `L_total` is built and handed to `each` (which back-propagates it) before the noisy
    /// view's part is built, so only one view's loss graph is alive at a time (otherwise a
    /// two-view step holds both); else, and for the baseline, there is one part. The parts sum
    /// to `forward_train`'s `total` and every random number is drawn in the same order, so
    /// the summed gradients are `L_total`'s up to float rounding. `each` returns false to
    /// stop; later parts are then not built.
    pub fn train_by_view(&self, batch: SceneBatch, each: impl FnMut(LossPart) -> bool) {
        let p = &self.predictor;
        let reduction = p.loss_reduction();
        self.parts_by_view(
            batch,
            |f, t| p.loss(f, t),
            |pred, target, wm| match reduction {
                LossReduction::Mean => masked_mse(pred, target, wm),
                LossReduction::SumOverScenes => masked_mse_scene_sum(pred, target, wm),
            },
            |a, b| a + b,
            each,
        );
    }

    /// Every part of [`Self::train_by_view`] at once, each term as [`LossSums`] (the
    /// predictor's [`Predictor::loss_sums`], `L_ss` as [`crate::noise::masked_mse_sums`] or,
    /// for a loss that sums over scenes, its per-scene sum as it is), for
    /// a step that adds the sums of a batch's parts before it takes the loss.
    ///
    /// # Panics
    /// If the predictor returns no `loss_sums` (the step asks only when
    /// [`Predictor::splits_loss`] is true).
    pub(crate) fn sums_by_view(&self, batch: SceneBatch) -> Vec<LossPart<LossSums>> {
        let p = &self.predictor;
        let reduction = p.loss_reduction();
        let mut parts = Vec::new();
        self.parts_by_view(
            batch,
            |f, t| {
                p.loss_sums(f, t)
                    .expect("Predictor::splits_loss is true, so loss_sums must return Some")
            },
            |pred, target, wm| match reduction {
                LossReduction::Mean => masked_mse_sums(pred, target, wm),
                // Already a sum over scenes: the halves' add up as they are.
                LossReduction::SumOverScenes => {
                    LossSums::new(masked_mse_scene_sum(pred, target, wm), |s| s)
                }
            },
            LossSums::add,
            |part| {
                parts.push(part);
                true
            },
        );
        parts
    }

    /// The parts of `L_total` with each term built by `tp` (a view's `L_tp`) and `ss` (a
    /// view's `L_ss` from the head's prediction, its target and the noisable waypoints); `add`
    /// joins the two views' `L_ss` terms of a shared graph.
    fn parts_by_view<T>(
        &self,
        batch: SceneBatch,
        tp: impl Fn(&P::Features, &crate::scene::Target) -> T,
        ss: impl Fn(Tensor<4>, Tensor<4>, Tensor<3>) -> T,
        add: impl Fn(T, T) -> T,
        mut each: impl FnMut(LossPart<T>) -> bool,
    ) {
        let batch = self.predictor.augment(batch);
        let s = self.settings;
        let p = &self.predictor;
        if !s.consistency && !s.noise_prediction {
            let clean = tp(&p.encode(&batch.observed), &batch.target);
            each(LossPart {
                clean: Some(clean),
                noisy: None,
                ss: None,
            });
            return;
        }
        let noise_mask = s.anchor.noise_mask(p.noise_mask(&batch.observed));
        let phi = sample_waypoint_noise(&batch.observed, noise_mask.clone(), s.omega);
        let noisy = batch
            .observed
            .with_past(batch.observed.past.clone() + phi.clone());
        let Views {
            clean: f_clean,
            noisy: f_noisy,
            apart,
        } = p.encode_views(&batch.observed, &noisy);
        // L_ss is averaged over the waypoints that may be noised, not every point; each view's
        // term is the MSE of its own predictions (their sum is `forward_train`'s `L_ss`).
        let wm = noise_mask * batch.observed.past_mask.clone();
        let term = |f: &P::Features, target: Tensor<4>| -> Option<T> {
            let head = self.head.as_ref().filter(|_| s.noise_prediction)?;
            let pred = head.forward(p.agent_features(f));
            Some(ss(pred, target, wm.clone()))
        };
        let clean = LossPart {
            clean: Some(tp(&f_clean, &batch.target)),
            noisy: None,
            ss: term(&f_clean, phi.zeros_like()),
        };
        drop(f_clean);
        let noisy_part = || LossPart {
            clean: None,
            noisy: s
                .consistency
                .then(|| tp(&f_noisy, &s.anchor.noisy_target(&batch.target, &phi))),
            ss: term(&f_noisy, phi.clone()),
        };
        if apart {
            if each(clean) {
                each(noisy_part());
            }
        } else {
            let n = noisy_part();
            let ss = [clean.ss, n.ss].into_iter().flatten().reduce(&add);
            each(LossPart {
                clean: clean.clean,
                noisy: n.noisy,
                ss,
            });
        }
    }

    /// Validation loss: `L_tp` of the clean view, no augmentation, no noise.
    pub fn forward_valid(&self, batch: &SceneBatch) -> Tensor<1> {
        let p = &self.predictor;
        p.loss(&p.encode(&batch.observed), &batch.target)
    }

    /// Inference: `k` samples from the clean view only (no noise, no head).
    ///
    /// # Shapes
    /// - `observed.past`: `[scenes, agents, T_obs, 2]`
    /// - returns `[scenes, agents, k, T_pred, 2]`
    pub fn predict(&self, observed: &Observed, k: usize) -> Tensor<5> {
        self.predictor.decode(&self.predictor.encode(observed), k)
    }
}

#[cfg(test)]
#[path = "wrapper_tests.rs"]
mod tests;

/// Draws every lazily initialised parameter of `module` now.
///
/// Burn initialises parameters on first use; without this, the first training step would draw
/// the initial weights from the step's seed instead of the run's, and a model built and then
/// compared with its wrapped copy would draw different numbers in the two.
pub fn materialize<M: Module>(module: &M) {
    struct Touch;
    impl burn::module::ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    module.visit(&mut Touch);
}
