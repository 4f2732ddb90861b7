use burn::prelude::*;
use burn::tensor::Distribution;
use sswnp::{Observed, Predictor, Target, Views};

use super::model::{GruFeatures, GruPredictor};

impl Predictor for GruPredictor {
    type Features = GruFeatures;

    fn feature_dim(&self) -> usize {
        self.hidden
    }

    fn encode(&self, observed: &Observed) -> GruFeatures {
        self.features(
            observed.past.clone(),
            observed.past_mask.clone(),
            observed.agent_mask.clone(),
        )
    }

    // Agents are encoded independently, so both views can share one pass: half the GRU
    // launches, which is what dominates at these sizes.
    fn encode_views(&self, clean: &Observed, noisy: &Observed) -> Views<GruFeatures> {
        let s = clean.agents.len();
        let f = self.features(
            Tensor::cat(vec![clean.past.clone(), noisy.past.clone()], 0),
            Tensor::cat(vec![clean.past_mask.clone(), noisy.past_mask.clone()], 0),
            Tensor::cat(vec![clean.agent_mask.clone(), noisy.agent_mask.clone()], 0),
        );
        // One pass for both views: their graphs are shared.
        Views::shared(f.narrow_scenes(0, s), f.narrow_scenes(s, s))
    }

    fn agent_features(&self, f: &GruFeatures) -> Tensor<3> {
        f.hidden.clone()
    }

    fn decode(&self, f: &GruFeatures, k: usize) -> Tensor<5> {
        let [s, a, _, _] = f.mean.dims();
        // One draw per sample, scaled by each step's σ: coherent trajectories rather than
        // independent jitter per step.
        let eps = Tensor::<5>::random(
            [s, a, k, 1, 2],
            Distribution::Normal(0.0, 1.0),
            &f.mean.device(),
        );
        let mean = f.mean.clone().unsqueeze_dim::<5>(2);
        let std = f.log_std.clone().exp().unsqueeze_dim::<5>(2);
        let last = f.last.clone().unsqueeze_dims::<5>(&[2, 3]);
        last + mean + eps * std
    }

    fn loss(&self, f: &GruFeatures, target: &Target) -> Tensor<1> {
        let offset = target.future.clone() - f.last.clone().unsqueeze_dim::<4>(2);
        let z = (offset - f.mean.clone()) / f.log_std.clone().exp();
        // Gaussian NLL per coordinate, without the constant log(2π)/2.
        let nll = z.square().mul_scalar(0.5) + f.log_std.clone();
        let m = (target.future_mask.clone() * f.agent_mask.clone().unsqueeze_dim::<3>(2))
            .unsqueeze_dim::<4>(3);
        (nll * m.clone()).sum() / (m.sum().mul_scalar(2.0)).clamp_min(1.0)
    }
}
