//! Graph-TERN as an [`sswnp::Predictor`].
//!
//! * `encode` = `Θ_fe`: displacements and the 4-relation graph from the absolute past, then the
//!   control-point ST-MRGCN; its output, 16 channels × 8 frames, is the 128 per-agent features.
//! * `decode`: the control-point CNN, `k` i.i.d. GMM draws (the validation-mode sampler), the
//!   refinement branch; absolute samples. The paper's test sampler is [`super::eval`].
//! * `loss`: `r_loss + m_loss`, summed over windows, with guided samples from the ground truth
//!   in training and the validation-mode sampler otherwise.
//!
//! Training mode (DropEdge, guided samples, outlier rejection) is on exactly when the input
//! lives on an autodiff device, as for Burn's `Dropout`.
//!
//! SSWNP's noisy view: the wrapper adds `Φ` to the absolute observed positions; `encode`
//! rebuilds displacements and the graph from them, so `fe(X̃)` sees the noisy graph. The
//! anchor (the reference of the GMM targets and the guided centre, and the refinement's
//! starting point) is the same point for both, chosen by [`DecoderAnchor`]: with `Clean` (the
//! default) [`Predictor::encode_views`] carries the clean last observed position into the noisy
//! features; with `Noisy` the noisy view keeps its own (noisy) last position.

use std::sync::Arc;

use burn::prelude::*;
use sswnp::{Observed, Predictor, SceneBatch, Target, Views};

use super::augment::{apply_transforms, draw_transforms};
use super::draws::DeviceDraws;
use super::layout::Layout;
use super::model::{DecoderAnchor, GraphTern, PackedObs};

/// What [`GraphTern::encode`](Predictor::encode) hands to `decode` and `loss`.
#[derive(Clone, Debug)]
pub struct GraphTernFeatures {
    /// Packed observation and graph of this view.
    pub obs: PackedObs,
    /// `Θ_fe` output `F`, `[1, 16, T_obs, P]`.
    pub fe: Tensor<4>,
    /// The reference of future displacements and the refinement's starting point: this view's
    /// last observed position, or for SSWNP's noisy view the clean one ([`DecoderAnchor`]),
    /// `[P, 2]`.
    pub anchor: Tensor<2>,
    /// Training mode.
    pub training: bool,
}

/// SSWNP's per-split noise scale ω (m) and loss weight λ for Graph-TERN (SSWNP paper).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SswnpDefaults {
    /// Noise standard deviation ω on the absolute observed positions, in metres.
    pub omega: f64,
    /// Weight λ of the noise-prediction loss.
    pub lambda: f64,
}

/// The paper's ω/λ for an ETH-UCY split (`eth`, `hotel`, `univ`, `zara1`, `zara2`).
pub fn paper_sswnp_defaults(split: &str) -> Option<SswnpDefaults> {
    let (omega, lambda) = match split.to_ascii_lowercase().as_str() {
        "eth" | "univ" => (0.01, 0.1),
        "zara1" | "zara2" => (0.1, 0.1),
        "hotel" => (0.001, 0.1),
        _ => return None,
    };
    Some(SswnpDefaults { omega, lambda })
}

impl GraphTern {
    fn hidden(&self) -> usize {
        self.tp_mrgcns.first().map_or(0, |b| b.gcn.out_channels)
    }

    /// Packs a padded observation and builds its graph.
    pub fn pack_observed(&self, observed: &Observed) -> PackedObs {
        let [s, a, t, _] = observed.dims();
        let layout = Arc::new(Layout::new(&observed.agents, a, &observed.past.device()));
        let abs = layout
            .pack(observed.past.clone().reshape([s, a, t * 2]))
            .reshape([layout.total(), t, 2]);
        PackedObs::new(abs, layout)
    }

    fn empty_features(&self, obs: PackedObs, training: bool) -> GraphTernFeatures {
        let device = obs.abs.device();
        GraphTernFeatures {
            fe: Tensor::zeros([1, self.hidden(), self.obs_len, 0], &device),
            anchor: Tensor::zeros([0, 2], &device),
            obs,
            training,
        }
    }
}

impl Predictor for GraphTern {
    type Features = GraphTernFeatures;

    fn feature_dim(&self) -> usize {
        self.hidden() * self.obs_len
    }

    fn encode(&self, observed: &Observed) -> GraphTernFeatures {
        let training = observed.past.device().is_autodiff();
        let obs = self.pack_observed(observed);
        if obs.layout.total() == 0 {
            return self.empty_features(obs, training);
        }
        let fe = self.control_features(&obs, training, &mut DeviceDraws);
        GraphTernFeatures {
            anchor: obs.last(),
            fe,
            obs,
            training,
        }
    }

    fn agent_features(&self, f: &GraphTernFeatures) -> Tensor<3> {
        let layout = &f.obs.layout;
        let [_, c, t, p] = f.fe.dims();
        if p == 0 {
            return Tensor::zeros([layout.scenes(), layout.width(), c * t], &f.fe.device());
        }
        layout.unpack(
            f.fe.clone()
                .reshape([c, t, p])
                .permute([2, 0, 1])
                .reshape([p, c * t]),
        )
    }

    fn decode(&self, f: &GraphTernFeatures, k: usize) -> Tensor<5> {
        let layout = &f.obs.layout;
        let (s, a, t) = (layout.scenes(), layout.width(), self.pred_len);
        let p = layout.total();
        if p == 0 || k == 0 {
            return Tensor::zeros([s, a, k, t, 2], &f.fe.device());
        }
        let (_, gmm) = self.control_points(f.fe.clone(), layout);
        let endpoints = self.iid_endpoints(&gmm, k, None, &mut DeviceDraws);
        let refined = self
            .refine(&f.obs, endpoints, false, &mut DeviceDraws)
            .refined; // [k, T, P, 2]
        layout
            .unpack(refined.permute([2, 0, 1, 3]).reshape([p, k * t * 2]))
            .reshape([s, a, k, t, 2])
    }

    fn loss(&self, f: &GraphTernFeatures, target: &Target) -> Tensor<1> {
        let layout = &f.obs.layout;
        let p = layout.total();
        if p == 0 {
            return Tensor::zeros([1], &f.fe.device());
        }
        let [s, a, t, _] = target.future.dims();
        let future = layout
            .pack(target.future.clone().reshape([s, a, t * 2]))
            .reshape([p, t, 2]);
        self.loss_from_features(
            f.fe.clone(),
            &f.obs,
            f.anchor.clone(),
            future,
            f.training,
            &mut DeviceDraws,
        )
        .total
    }

    fn augment(&self, batch: SceneBatch) -> SceneBatch {
        let device = batch.observed.past.device();
        let m = draw_transforms(batch.scenes(), &mut DeviceDraws, &device);
        let past = apply_transforms(batch.observed.past.clone(), m.clone());
        let future = apply_transforms(batch.target.future.clone(), m);
        SceneBatch {
            observed: batch.observed.with_past(past),
            target: Target {
                future,
                future_mask: batch.target.future_mask,
            },
            ..batch
        }
    }

    // The loss is summed over windows (one original SGD step per 128 summed single-window
    // losses), so L_ss must be summed per window too for λ to keep the paper's per-window weight.
    fn loss_reduction(&self) -> sswnp::LossReduction {
        sswnp::LossReduction::SumOverScenes
    }

    fn keeps_clean_anchor(&self) -> bool {
        self.noisy_anchor == DecoderAnchor::Clean
    }

    fn encode_views(&self, clean: &Observed, noisy: &Observed) -> Views<GraphTernFeatures> {
        let c = self.encode(clean);
        let mut n = self.encode(noisy);
        if self.noisy_anchor == DecoderAnchor::Clean {
            n.anchor = c.anchor.clone();
        }
        // Two `encode` calls: graphs apart, so the clean view's loss is back-propagated first.
        Views::apart(c, n)
    }
}
