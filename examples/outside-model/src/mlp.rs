//! An MLP over the observed displacements with a Gaussian per future step: a model nobody in
//! sswnp wrote, implementing `Predictor` with nothing but the public API.

use sswnp::burn; // Burn's derives below expand to `burn::…` paths.
use sswnp::burn::nn::{Linear, LinearConfig};
use sswnp::burn::prelude::*;
use sswnp::burn::tensor::{Distribution, activation::relu};
use sswnp::{Observed, Predictor, Target};

#[derive(Config, Debug)]
pub struct MlpConfig {
    pub t_obs: usize,
    pub t_pred: usize,
    pub hidden: usize,
}

impl MlpConfig {
    pub fn init(&self, device: &Device) -> Mlp {
        Mlp {
            enc1: LinearConfig::new(self.t_obs * 2, self.hidden).init(device),
            enc2: LinearConfig::new(self.hidden, self.hidden).init(device),
            dec: LinearConfig::new(self.hidden, self.t_pred * 4).init(device),
            t_pred: self.t_pred,
            hidden: self.hidden,
        }
    }
}

#[derive(Module, Debug)]
pub struct Mlp {
    enc1: Linear,
    enc2: Linear,
    dec: Linear,
    t_pred: usize,
    hidden: usize,
}

/// Per agent: features `[s, a, H]`, last observed point `[s, a, 2]`, the Gaussian's mean
/// offset from it and log-std `[s, a, T_pred, 2]`, and which agents are real `[s, a]`.
#[derive(Clone, Debug)]
pub struct MlpFeatures {
    h: Tensor<3>,
    last: Tensor<3>,
    mean: Tensor<4>,
    log_std: Tensor<4>,
    agents: Tensor<2>,
}

impl Predictor for Mlp {
    type Features = MlpFeatures;
    fn feature_dim(&self) -> usize {
        self.hidden
    }
    /// `observed.past`: `[scenes, agents, T_obs, 2]`, absolute positions.
    fn encode(&self, o: &Observed) -> MlpFeatures {
        let [s, a, t, _] = o.past.dims();
        let last = o.past.clone().narrow(2, t - 1, 1);
        // Displacements (the first step's is 0): translation-free inputs.
        let prev = Tensor::cat(
            vec![
                o.past.clone().narrow(2, 0, 1),
                o.past.clone().narrow(2, 0, t - 1),
            ],
            2,
        );
        let d = (o.past.clone() - prev) * o.past_mask.clone().unsqueeze_dim::<4>(3);
        let h = relu(
            self.enc2
                .forward(relu(self.enc1.forward(d.reshape([s, a, t * 2])))),
        );
        let out = self.dec.forward(h.clone()).reshape([s, a, self.t_pred, 4]);
        MlpFeatures {
            h,
            last: last.reshape([s, a, 2]),
            mean: out.clone().narrow(3, 0, 2),
            log_std: out.narrow(3, 2, 2).clamp(-6.0, 3.0),
            agents: o.agent_mask.clone(),
        }
    }
    fn agent_features(&self, f: &MlpFeatures) -> Tensor<3> {
        f.h.clone()
    }
    /// Returns `[scenes, agents, k, T_pred, 2]`: one N(0, 1) draw per sample, scaled per step.
    fn decode(&self, f: &MlpFeatures, k: usize) -> Tensor<5> {
        let [s, a, _, _] = f.mean.dims();
        let eps = Tensor::<5>::random(
            [s, a, k, 1, 2],
            Distribution::Normal(0.0, 1.0),
            &f.mean.device(),
        );
        let std = f.log_std.clone().exp().unsqueeze_dim::<5>(2);
        f.last.clone().unsqueeze_dims::<5>(&[2, 3])
            + f.mean.clone().unsqueeze_dim::<5>(2)
            + eps * std
    }
    /// Gaussian NLL of the future's offsets from the last observed point, over real points.
    fn loss(&self, f: &MlpFeatures, y: &Target) -> Tensor<1> {
        let z = (y.future.clone() - f.last.clone().unsqueeze_dim::<4>(2) - f.mean.clone())
            / f.log_std.clone().exp();
        let m =
            (y.future_mask.clone() * f.agents.clone().unsqueeze_dim::<3>(2)).unsqueeze_dim::<4>(3);
        let nll = z.square().mul_scalar(0.5) + f.log_std.clone();
        (nll * m.clone()).sum() / m.sum().mul_scalar(2.0).clamp_min(1.0)
    }
}
