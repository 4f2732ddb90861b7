//! GroupNet: the past encoder, the posterior, the prior, the decoder and the training loss.
//!
//! Upstream: `model/GroupNet_nba.py: GroupNet` (`forward`, `inference`, `calculate_loss_*`) at
//! `ad3f20f`, with the loss scaling of `ecec195` ("Fix loss bugs", 2022-07-23). Spec:
//! `groupnet.md` §2–§4.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
pub use sswnp::DecoderAnchor;

use super::decoder::{Decoder, DecoderConfig, repeat_rows, repeat_rows3};
use super::draws::Draws;
use super::encoder::{TrajectoryEncoder, TrajectoryEncoderConfig, with_velocity};
use super::mlp::linear_zero_bias;
use super::posterior::{DiagGaussian, Posterior, PosteriorConfig, small_normal};
use crate::common::linear::linear_rows;

/// Agents per scene: ten players and the ball. The original hard-codes 11 (the category
/// one-hot and `agent_num = 11` in the future encoder).
pub const AGENTS: usize = 11;

/// Configuration of [`GroupNet`]; defaults are `train_hyper_nba.py`'s.
#[derive(Config, Debug)]
pub struct GroupNetConfig {
    /// Past steps (`--past_length 5`).
    #[config(default = 5)]
    pub past_len: usize,
    /// Future steps (`--future_length 10`).
    #[config(default = 10)]
    pub future_len: usize,
    /// Model width (`--hidden_dim 64`).
    #[config(default = 64)]
    pub hidden: usize,
    /// Latent width (`--zdim 32`).
    #[config(default = 32)]
    pub zdim: usize,
    /// Hypergraph group sizes (`--hyper_scales 5 11`).
    #[config(default = "vec![5, 11]")]
    pub hyper_scales: Vec<usize>,
    /// Decoder blocks (`--num_decompose 2`).
    #[config(default = 2)]
    pub num_decompose: usize,
    /// KL free-bits floor in nats (`--min_clip 2.0`).
    #[config(default = 2.0)]
    pub min_clip: f64,
    /// Learned prior `p(z | X)` (`--learn_prior`, off).
    #[config(default = false)]
    pub learn_prior: bool,
    /// Prior samples of the variety loss (`sample_num = 20`, hard-coded).
    #[config(default = 20)]
    pub diverse_samples: usize,
    /// Positional-encoding dropout (0.1, hard-coded).
    #[config(default = 0.1)]
    pub dropout: f64,
    /// SSWNP only: the noisy view's decoder anchor (compared on validation).
    #[config(default = "DecoderAnchor::Noisy")]
    pub noisy_anchor: DecoderAnchor,
}

/// GroupNet (Xu et al., CVPR 2022) for NBA scenes of [`AGENTS`] agents.
#[derive(Module, Debug)]
pub struct GroupNet {
    /// `past_encoder`: SSWNP's `Θ_fe`.
    pub past_encoder: TrajectoryEncoder,
    /// `pz_layer`: the learned prior (unused unless `learn_prior`; counts towards the params).
    pub pz_layer: Linear,
    /// `future_encoder`: the posterior.
    pub future_encoder: Posterior,
    /// `decoder`.
    pub decoder: Decoder,
    #[module(skip)]
    settings: GroupNetSettings,
}

/// The non-parameter settings a [`GroupNet`] keeps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupNetSettings {
    /// Past steps.
    pub past_len: usize,
    /// Future steps.
    pub future_len: usize,
    /// Latent width.
    pub zdim: usize,
    /// KL floor.
    pub min_clip: f64,
    /// Learned prior.
    pub learn_prior: bool,
    /// Variety-loss samples.
    pub diverse_samples: usize,
    /// Noisy view's anchor.
    pub noisy_anchor: DecoderAnchor,
}

impl GroupNetConfig {
    /// Builds the model with the original's initialisation (§2.6).
    pub fn init(&self, device: &Device) -> GroupNet {
        let past_encoder = TrajectoryEncoderConfig::new(self.past_len, self.hidden)
            .with_hidden(self.hidden)
            .with_hyper_scales(self.hyper_scales.clone())
            .with_dropout(self.dropout)
            .init(device);
        let feat = past_encoder.out_dim();
        let pz_layer = if self.learn_prior {
            linear_zero_bias(feat, 2 * self.zdim, small_normal(), device)
        } else {
            LinearConfig::new(feat, 2 * self.zdim).init(device)
        };
        GroupNet {
            past_encoder,
            pz_layer,
            future_encoder: PosteriorConfig::new()
                .with_future_len(self.future_len)
                .with_hidden(self.hidden)
                .with_zdim(self.zdim)
                .with_hyper_scales(self.hyper_scales.clone())
                .with_dropout(self.dropout)
                .init(device),
            decoder: DecoderConfig::new()
                .with_past_len(self.past_len)
                .with_future_len(self.future_len)
                .with_cond_dim(feat + self.zdim)
                .with_blocks(self.num_decompose)
                .init(device),
            settings: GroupNetSettings {
                past_len: self.past_len,
                future_len: self.future_len,
                zdim: self.zdim,
                min_clip: self.min_clip,
                learn_prior: self.learn_prior,
                diverse_samples: self.diverse_samples,
                noisy_anchor: self.noisy_anchor,
            },
        }
    }
}

/// The encoded past of a batch (the output of `Θ_fe` plus what the decoder reads directly).
#[derive(Clone, Debug)]
pub struct GroupNetFeatures {
    /// `past_feature = concat(f0, f_pair, f_h5, f_h11)`, `[B·N, 256]`, agent-major.
    pub past_feature: Tensor<2>,
    /// The absolute observed past (decoder input `x_true`, reconstruction target),
    /// `[B·N, T_p, 2]`.
    pub past: Tensor<3>,
    /// The decoder's anchor (`cur_location`), `[B·N, 1, 2]`.
    pub anchor: Tensor<3>,
    /// Scenes `B`.
    pub scenes: usize,
    /// Agents per scene `N`.
    pub agents: usize,
}

/// The four terms of the training loss (each `[1]`) and their sum.
#[derive(Clone, Debug)]
pub struct GroupNetLoss {
    /// `L_pred = Σ (Y − Ŷ_q)² / (B·T_f)`.
    pub pred: Tensor<1>,
    /// `L_rec = Σ (X − X̂)² / (B·T_p)`.
    pub rec: Tensor<1>,
    /// `L_kl = max(Σ KL / (B·N), min_clip)`.
    pub kl: Tensor<1>,
    /// `L_div = mean_a min_s Σ_{t,xy} (Y − Ŷ_s)²`.
    pub div: Tensor<1>,
    /// `pred + rec + kl + div`.
    pub total: Tensor<1>,
}

impl GroupNet {
    /// The settings.
    pub fn settings(&self) -> &GroupNetSettings {
        &self.settings
    }

    /// Sets the noisy view's anchor (a setting, not a parameter).
    pub fn with_noisy_anchor(mut self, anchor: DecoderAnchor) -> Self {
        self.settings.noisy_anchor = anchor;
        self
    }

    /// Width of `past_feature` (256).
    pub fn feature_dim(&self) -> usize {
        self.past_encoder.out_dim()
    }

    /// Encodes the past (`PastEncoder`).
    ///
    /// # Shapes
    /// - `past`: `[B, N, T_p, 2]` absolute positions
    pub fn encode_with(&self, past: Tensor<4>, draws: &mut impl Draws) -> GroupNetFeatures {
        let [b, n, t, _] = past.dims();
        let feat = self
            .past_encoder
            .forward(with_velocity(past.clone(), None), draws);
        let d = feat.dims()[2];
        let past = past.reshape([b * n, t, 2]);
        let anchor = past.clone().slice([0..b * n, t - 1..t, 0..2]);
        GroupNetFeatures {
            past_feature: feat.reshape([b * n, d]),
            past,
            anchor,
            scenes: b,
            agents: n,
        }
    }

    /// The posterior `q(z | X, Y)` for every agent.
    ///
    /// # Shapes
    /// - `future`: `[B, N, T_f, 2]` absolute; the first future velocity is taken from the last
    ///   position of `f.past` (the view's own past).
    pub fn posterior(
        &self,
        f: &GroupNetFeatures,
        future: Tensor<4>,
        draws: &mut impl Draws,
    ) -> DiagGaussian {
        let [b, n, _, _] = future.dims();
        let t = f.past.dims()[1];
        let last = f
            .past
            .clone()
            .slice([0..b * n, t - 1..t, 0..2])
            .reshape([b, n, 1, 2]);
        let inputs = with_velocity(future, Some(last));
        DiagGaussian::from_params(self.future_encoder.forward(
            inputs,
            f.past_feature.clone(),
            draws,
        ))
    }

    /// The prior for `rows` rows of `past_feature` (already repeated per sample).
    fn prior(&self, past_feature: Tensor<2>) -> DiagGaussian {
        let rows = past_feature.dims()[0];
        if self.settings.learn_prior {
            DiagGaussian::from_params(linear_rows(&self.pz_layer, past_feature))
        } else {
            DiagGaussian::standard(rows, self.settings.zdim, &past_feature.device())
        }
    }

    /// Decodes `s` latent rows per agent.
    ///
    /// # Shapes
    /// - `z`: `[B·N·s, Z]`, agent-major
    /// - returns `(prediction [B·N·s, T_f, 2], reconstruction [B·N·s, T_p, 2])`
    pub fn decode_latent(
        &self,
        f: &GroupNetFeatures,
        z: Tensor<2>,
        s: usize,
    ) -> (Tensor<3>, Tensor<3>) {
        let (pred, rec) = self.decode_with(f, z, s, true);
        (pred, rec.expect("asked for"))
    }

    /// [`Self::decode_latent`]'s prediction alone (the last block's reconstruction skipped).
    ///
    /// # Shapes
    /// - `z`: `[B·N·s, Z]`, agent-major
    /// - returns `[B·N·s, T_f, 2]`
    pub fn predict_latent(&self, f: &GroupNetFeatures, z: Tensor<2>, s: usize) -> Tensor<3> {
        self.decode_with(f, z, s, false).0
    }

    fn decode_with(
        &self,
        f: &GroupNetFeatures,
        z: Tensor<2>,
        s: usize,
        rec: bool,
    ) -> (Tensor<3>, Option<Tensor<3>>) {
        self.decoder.forward(
            f.past_feature.clone(),
            z,
            s,
            f.past.clone(),
            repeat_rows3(f.anchor.clone(), s),
            rec,
        )
    }

    /// `k` prior samples per agent (`GroupNet.inference`).
    ///
    /// # Shapes
    /// - returns `[B·N, k, T_f, 2]`
    pub fn sample(&self, f: &GroupNetFeatures, k: usize, draws: &mut impl Draws) -> Tensor<4> {
        let a = f.scenes * f.agents;
        let prior = self.prior(repeat_rows(f.past_feature.clone(), k));
        let z = prior.rsample(draws);
        let pred = self.predict_latent(f, z, k);
        pred.reshape([a, k, self.settings.future_len, 2])
    }

    /// The training loss of one view (`GroupNet.forward`), after the 2022-07 fix.
    ///
    /// # Shapes
    /// - `future`: `[B, N, T_f, 2]` absolute
    pub fn loss_terms(
        &self,
        f: &GroupNetFeatures,
        future: Tensor<4>,
        draws: &mut impl Draws,
    ) -> GroupNetLoss {
        Self::terms_of_sums(
            self.loss_sums_with(f, future, draws),
            self.settings.min_clip,
        )
    }

    /// The sums over scenes that the training loss is a function of, `[7]`: `Σ (Y − Ŷ_q)²`,
    /// `Σ (X − X̂)²`, `Σ KL`, `Σ_a min_s Σ (Y − Ŷ_s)²`, and the counts `B·T_f`, `B·T_p`,
    /// `B·N`. Sums of disjoint scenes add, so a batch's halves can be scored as the batch
    /// ([`sswnp::Predictor::loss_sums`]); the KL's clamp is taken after the batch mean, which
    /// two halves' own losses would not give.
    ///
    /// # Shapes
    /// - `future`: `[B, N, T_f, 2]` absolute
    pub fn loss_sums_with(
        &self,
        f: &GroupNetFeatures,
        future: Tensor<4>,
        draws: &mut impl Draws,
    ) -> Tensor<1> {
        let [b, n, tf, _] = future.dims();
        let a = b * n;
        let tp = f.past.dims()[1];
        let device = future.device();
        let y = future.clone().reshape([a, tf, 2]);
        let q = self.posterior(f, future, draws);
        let zq = q.rsample(draws);
        let (pred_q, rec) = self.decode_latent(f, zq, 1);
        let pred = (y.clone() - pred_q).powi_scalar(2).sum();
        let rec = (f.past.clone() - rec).powi_scalar(2).sum();
        let p = self.prior(f.past_feature.clone());
        let kl = q.kl(&p).sum();
        let s = self.settings.diverse_samples;
        let samples = self.sample(f, s, draws); // [A, S, T_f, 2]
        let div = (samples - y.unsqueeze_dim::<4>(1))
            .powi_scalar(2)
            .sum_dim(3)
            .sum_dim(2) // [A, S, 1, 1]
            .min_dim(1)
            .sum();
        let counts =
            Tensor::<1>::from_floats([(b * tf) as f32, (b * tp) as f32, a as f32], &device);
        Tensor::cat(vec![pred, rec, kl, div, counts], 0)
    }

    /// The four terms and their sum from [`Self::loss_sums_with`]'s sums (of one batch, or of
    /// several added).
    ///
    /// # Shapes
    /// - `sums`: `[7]`
    pub fn terms_of_sums(sums: Tensor<1>, min_clip: f64) -> GroupNetLoss {
        let at = |i: usize| sums.clone().narrow(0, i, 1);
        let pred = at(0) / at(4);
        let rec = at(1) / at(5);
        let kl = (at(2) / at(6)).clamp_min(min_clip);
        let div = at(3) / at(6);
        let total = pred.clone() + rec.clone() + kl.clone() + div.clone();
        GroupNetLoss {
            pred,
            rec,
            kl,
            div,
            total,
        }
    }
}
