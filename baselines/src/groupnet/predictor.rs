//! GroupNet as an [`sswnp::Predictor`] (spec §8).
//!
//! * `encode` = `Θ_fe` = the past encoder; its `past_feature` (256 per agent) is what the noise
//!   head reads.
//! * `decode`: `k` prior samples per agent through the decoder (`GroupNet.inference`).
//! * `loss`: the full training loss of one view (`L_pred + L_rec + L_kl + L_div`), normalised
//!   with that view's own batch size: the wrapper calls it once per view, so the two views are
//!   never treated as one `2B` batch (spec §8 decision 3).
//! * `encode_views`: both views through the past encoder in one `2B` pass (the encoder treats
//!   scenes independently), then split; the noisy view's decoder anchor follows
//!   [`GroupNetConfig::noisy_anchor`](super::GroupNetConfig::noisy_anchor).
//!
//! Random numbers come from the device RNG, which the training loop seeds per step.

use burn::prelude::*;
use sswnp::{LossSums, Observed, Predictor, Target, Views};

use super::draws::DeviceDraws;
use super::model::{AGENTS, DecoderAnchor, GroupNet, GroupNetFeatures};

/// SSWNP's ω (pseudo-metres) and λ for GroupNet on NBA (SSWNP paper).
pub const PAPER_OMEGA: f64 = 0.05;
/// See [`PAPER_OMEGA`].
pub const PAPER_LAMBDA: f64 = 0.01;

fn check_agents(observed: &Observed) {
    let n = observed.past.dims()[1];
    assert!(
        n == AGENTS && observed.agents.iter().all(|&a| a == AGENTS),
        "GroupNet needs exactly {AGENTS} agents per scene (10 players + ball), got {n} \
         (per scene {:?})",
        observed.agents
    );
}

impl Predictor for GroupNet {
    type Features = GroupNetFeatures;

    fn feature_dim(&self) -> usize {
        GroupNet::feature_dim(self)
    }

    fn encode(&self, observed: &Observed) -> GroupNetFeatures {
        check_agents(observed);
        self.encode_with(observed.past.clone(), &mut DeviceDraws)
    }

    fn agent_features(&self, f: &GroupNetFeatures) -> Tensor<3> {
        let d = f.past_feature.dims()[1];
        f.past_feature.clone().reshape([f.scenes, f.agents, d])
    }

    fn decode(&self, f: &GroupNetFeatures, k: usize) -> Tensor<5> {
        let t = self.settings().future_len;
        self.sample(f, k, &mut DeviceDraws)
            .reshape([f.scenes, f.agents, k, t, 2])
    }

    fn loss(&self, f: &GroupNetFeatures, target: &Target) -> Tensor<1> {
        self.loss_terms(f, target.future.clone(), &mut DeviceDraws)
            .total
    }

    fn loss_sums(&self, f: &GroupNetFeatures, target: &Target) -> Option<LossSums> {
        let clip = self.settings().min_clip;
        let sums = self.loss_sums_with(f, target.future.clone(), &mut DeviceDraws);
        Some(LossSums::new(sums, move |s| {
            GroupNet::terms_of_sums(s, clip).total
        }))
    }

    fn splits_loss(&self) -> bool {
        true
    }

    fn keeps_clean_anchor(&self) -> bool {
        self.settings().noisy_anchor == DecoderAnchor::Clean
    }

    fn encode_views(&self, clean: &Observed, noisy: &Observed) -> Views<GroupNetFeatures> {
        check_agents(clean);
        let b = clean.past.dims()[0];
        let both = Tensor::cat(vec![clean.past.clone(), noisy.past.clone()], 0);
        let f = self.encode_with(both, &mut DeviceDraws);
        let (a, n) = (b * f.agents, f.agents);
        let d = f.past_feature.dims()[1];
        let t = f.past.dims()[1];
        let split2 = |x: &Tensor<2>, r: std::ops::Range<usize>| x.clone().slice([r, 0..d]);
        let split3 =
            |x: &Tensor<3>, r: std::ops::Range<usize>, w: usize| x.clone().slice([r, 0..w, 0..2]);
        let clean_f = GroupNetFeatures {
            past_feature: split2(&f.past_feature, 0..a),
            past: split3(&f.past, 0..a, t),
            anchor: split3(&f.anchor, 0..a, 1),
            scenes: b,
            agents: n,
        };
        let noisy_anchor = match self.settings().noisy_anchor {
            DecoderAnchor::Noisy => split3(&f.anchor, a..2 * a, 1),
            DecoderAnchor::Clean => clean_f.anchor.clone(),
        };
        let noisy_f = GroupNetFeatures {
            past_feature: split2(&f.past_feature, a..2 * a),
            past: split3(&f.past, a..2 * a, t),
            anchor: noisy_anchor,
            scenes: b,
            agents: n,
        };
        // One pass for both views: their graphs are shared.
        Views::shared(clean_f, noisy_f)
    }
}
