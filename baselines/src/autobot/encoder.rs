//! The AutoBot-Joint encoder, `Θ_fe` for SSWNP (`AutoBotJoint.forward` up to the last social
//! layer, with `temporal_attn_fn` and `social_attn_fn`, `models/autobot_joint.py`).

use burn::nn::Linear;
use burn::nn::activation::ActivationConfig;
use burn::nn::transformer::{TransformerEncoder, TransformerEncoderConfig};
use burn::prelude::*;

use super::init::{torch_encoder, xavier_linear};
use super::layers::{encoder_stack, linear_rows};
use super::masks::guard_empty_rows;
use crate::common::pos_encoding::sinusoidal_encoding;

/// Length of the original's positional-encoding table (`max_len = 20`).
pub const PE_MAX_LEN: usize = 20;

/// Configuration of [`AutobotEncoder`].
#[derive(Config, Debug)]
pub struct AutobotEncoderConfig {
    /// Hidden size `d` (`--hidden-size 128`).
    pub d_model: usize,
    /// Attention heads (`--tx-num-heads 16`).
    pub heads: usize,
    /// Feed-forward width (`--tx-hidden-size 384`).
    pub d_ff: usize,
    /// Social-temporal blocks `L_enc` (`--num-encoder-layers 2`).
    pub blocks: usize,
    /// Dropout (`--dropout 0.1`).
    #[config(default = 0.1)]
    pub dropout: f64,
    /// Input attributes per point (`k_attr = 2`: x, y).
    #[config(default = 2)]
    pub k_attr: usize,
}

/// `L_enc` blocks of [2 temporal encoder layers + 1 social encoder layer] after a linear
/// embedding of the positions; the sinusoidal encoding is added at the start of every temporal
/// block.
#[derive(Module, Debug)]
pub struct AutobotEncoder {
    /// `agents_dynamic_encoder`: `k_attr → d`.
    pub embed: Linear,
    /// `temporal_attn_layers`: one 2-layer stack per block.
    pub temporal: Vec<TransformerEncoder>,
    /// `social_attn_layers`: one 1-layer stack per block.
    pub social: Vec<TransformerEncoder>,
    d_model: usize,
}

/// A post-LN, ReLU transformer-encoder stack as PyTorch 1.9's `nn.TransformerEncoder`.
pub fn torch_encoder_stack(
    d_model: usize,
    d_ff: usize,
    heads: usize,
    layers: usize,
    dropout: f64,
    device: &Device,
) -> TransformerEncoder {
    let mut enc = TransformerEncoderConfig::new(d_model, d_ff, heads, layers)
        .with_dropout(dropout)
        .with_norm_first(false)
        .with_activation(ActivationConfig::Relu)
        .with_layer_norm_eps(1e-5)
        .init(device);
    torch_encoder(&mut enc, device);
    enc
}

impl AutobotEncoderConfig {
    /// Builds the encoder.
    pub fn init(&self, device: &Device) -> AutobotEncoder {
        let stack =
            |n| torch_encoder_stack(self.d_model, self.d_ff, self.heads, n, self.dropout, device);
        AutobotEncoder {
            embed: xavier_linear(self.k_attr, self.d_model, device),
            temporal: (0..self.blocks).map(|_| stack(2)).collect(),
            social: (0..self.blocks).map(|_| stack(1)).collect(),
            d_model: self.d_model,
        }
    }
}

impl AutobotEncoder {
    /// Encodes the observed positions into per-agent, per-step embeddings (the original's
    /// `agents_emb`, batch-first).
    ///
    /// # Shapes
    /// - `positions`: `[scenes, N, T_obs, 2]` (0 where missing)
    /// - `missing`: `[scenes, N, T_obs]`, `true` = no observed point (ego never missing)
    /// - returns `[scenes, N, T_obs, d]`
    pub fn forward(&self, positions: Tensor<4>, missing: Tensor<3, Bool>) -> Tensor<4> {
        let [b, n, t, _] = positions.dims();
        let d = self.d_model;
        let device = positions.device();
        let pe = sinusoidal_encoding(t.min(PE_MAX_LEN), d, &device).unsqueeze_dim::<3>(0);
        // Temporal rows b·N + n (guarded copy); social rows b·T + t (unguarded).
        let time_mask = guard_empty_rows(missing.clone().reshape([b * n, t]));
        let agent_mask = missing.swap_dims(1, 2).reshape([b * t, n]);
        let mut x = linear_rows(&self.embed, positions);
        for (temporal, social) in self.temporal.iter().zip(&self.social) {
            let seq = x.reshape([b * n, t, d]) + pe.clone();
            let seq = encoder_stack(temporal, seq, Some(time_mask.clone()));
            let soc = seq
                .reshape([b, n, t, d])
                .swap_dims(1, 2)
                .reshape([b * t, n, d]);
            let soc = encoder_stack(social, soc, Some(agent_mask.clone()));
            x = soc.reshape([b, t, n, d]).swap_dims(1, 2);
        }
        x
    }
}
