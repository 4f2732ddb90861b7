//! The AutoBot-Joint decoder, `Θ_sup` for SSWNP: learned seeds per (future step, mode), the
//! agent-type MLP, `L_dec` blocks of [2 temporal decoder layers + 1 social encoder layer] and the
//! output head (`AutoBotJoint.forward` after the encoder, `temporal_attn_decoder_fn`,
//! `social_attn_decoder_fn`, `models/autobot_joint.py`).

use burn::module::Param;
use burn::nn::Linear;
use burn::nn::activation::ActivationConfig;
use burn::nn::attention::generate_autoregressive_mask;
use burn::nn::transformer::{TransformerDecoder, TransformerDecoderConfig, TransformerEncoder};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::encoder::torch_encoder_stack;
use super::init::{torch_decoder, uniform_param, xavier_linear, xavier_uniform_bound};
use super::layers::{Memory, Target, decoder_stack, encoder_stack, linear_rows};
use super::masks::guard_empty_rows;
use super::output::{OutputHead, OutputHeadConfig};

/// Configuration of [`AutobotDecoder`].
#[derive(Config, Debug)]
pub struct AutobotDecoderConfig {
    /// Hidden size `d`.
    pub d_model: usize,
    /// Attention heads.
    pub heads: usize,
    /// Feed-forward width.
    pub d_ff: usize,
    /// Social-temporal blocks `L_dec` (`--num-decoder-layers 2`).
    pub blocks: usize,
    /// Modes `c` (`--num-modes 6`).
    pub modes: usize,
    /// Future steps `T` (12).
    pub t_pred: usize,
    /// Agent types (`num_agent_types = 1` on TrajNet++: every agent is a pedestrian).
    #[config(default = 1)]
    pub agent_types: usize,
    /// Dropout.
    #[config(default = 0.1)]
    pub dropout: f64,
}

/// The decoder: every (scene, mode, agent) decodes its 12 seeds in one parallel pass.
#[derive(Module, Debug)]
pub struct AutobotDecoder {
    /// `Q`, `[T, c, d]` (the original's `(T, 1, c, 1, d)`).
    pub seeds: Param<Tensor<3>>,
    /// `emb_agent_types`: `types → d`.
    pub type_embed: Linear,
    /// `dec_agenttypes_encoder.0`: `2d → d`.
    pub type_mlp_1: Linear,
    /// `dec_agenttypes_encoder.2`: `d → d`.
    pub type_mlp_2: Linear,
    /// `temporal_attn_decoder_layers`: one 2-layer decoder stack per block.
    pub temporal: Vec<TransformerDecoder>,
    /// `social_attn_decoder_layers`: one 1-layer encoder stack per block.
    pub social: Vec<TransformerEncoder>,
    /// `output_model`.
    pub output: OutputHead,
    agent_types: usize,
}

impl AutobotDecoderConfig {
    /// Builds the decoder.
    pub fn init(&self, device: &Device) -> AutobotDecoder {
        let (d, c, t) = (self.d_model, self.modes, self.t_pred);
        let temporal = (0..self.blocks)
            .map(|_| {
                let mut dec = TransformerDecoderConfig::new(d, self.d_ff, self.heads, 2)
                    .with_dropout(self.dropout)
                    .with_norm_first(false)
                    .with_activation(ActivationConfig::Relu)
                    .with_layer_norm_eps(1e-5)
                    .init(device);
                torch_decoder(&mut dec, device);
                dec
            })
            .collect();
        let social = (0..self.blocks)
            .map(|_| torch_encoder_stack(d, self.d_ff, self.heads, 1, self.dropout, device))
            .collect();
        AutobotDecoder {
            seeds: uniform_param([t, c, d], xavier_uniform_bound(c * d, t * c * d), device),
            type_embed: xavier_linear(self.agent_types, d, device),
            type_mlp_1: xavier_linear(2 * d, d, device),
            type_mlp_2: xavier_linear(d, d, device),
            temporal,
            social,
            output: OutputHeadConfig::new(d).init(device),
            agent_types: self.agent_types,
        }
    }
}

impl AutobotDecoder {
    /// Decodes `c` joint future scenes.
    ///
    /// # Shapes
    /// - `context`: `[scenes, N, T_obs, d]` (the encoder output)
    /// - `missing`: `[scenes, N, T_obs]`, `true` = no observed point (ego never missing)
    /// - returns `[scenes, c, N, T, 5]`: `μx, μy, σx, σy, ρ` (μ in the input's frame)
    pub fn forward(&self, context: Tensor<4>, missing: Tensor<3, Bool>) -> Tensor<5> {
        let [b, n, t_obs, d] = context.dims();
        let seeds = self.seeds.val();
        let [t, c, _] = seeds.dims();
        let device = context.device();
        let rows = b * c * n;

        // Seeds with the (single) agent-type embedding, through the type MLP. The original
        // runs the MLP on the copy for every scene and agent; its input is the same for all
        // of them and it has no dropout, so it runs once per (mode, step) here and is then
        // broadcast.
        let q = seeds.swap_dims(0, 1);
        let types = self
            .type_embed
            .forward(Tensor::<2>::ones([1, self.agent_types], &device))
            .reshape([1, 1, d])
            .expand([c, t, d]);
        let x = Tensor::cat(vec![q, types], 2);
        let x = linear_rows(&self.type_mlp_2, relu(linear_rows(&self.type_mlp_1, x)));
        // The same seeds for every scene and agent of a mode: the first layer's
        // self-attention runs once per mode.
        let seeds = Target::Shared {
            seq: x,
            scenes: b,
            agents: n,
        };

        // Masks: memory rows (b·c + k)·N + n (guarded), social rows (b·c + k)·T + t from the
        // agents' presence at the last observed step.
        let memory = Memory::Shared { context, copies: c };
        let memory_mask = guard_empty_rows(
            missing
                .clone()
                .unsqueeze_dim::<4>(1)
                .expand([b, c, n, t_obs])
                .reshape([rows, t_obs]),
        );
        // One causal mask for every row.
        let causal = generate_autoregressive_mask(1, t, &device);
        let social_mask = missing
            .slice([0..b, 0..n, t_obs - 1..t_obs])
            .reshape([b, 1, 1, n])
            .expand([b, c, t, n])
            .reshape([b * c * t, n]);

        let mut x: Option<Tensor<5>> = None;
        for (temporal, social) in self.temporal.iter().zip(&self.social) {
            let target = match x.take() {
                None => seeds.clone(),
                Some(x) => Target::Rows(x.reshape([rows, t, d])),
            };
            let seq = decoder_stack(
                temporal,
                target,
                &memory,
                Some(causal.clone()),
                Some(memory_mask.clone()),
            );
            let soc = seq
                .reshape([b, c, n, t, d])
                .swap_dims(2, 3)
                .reshape([b * c * t, n, d]);
            let soc = encoder_stack(social, soc, Some(social_mask.clone()));
            x = Some(soc.reshape([b, c, t, n, d]).swap_dims(2, 3));
        }
        let x = x.unwrap_or_else(|| seeds.rows().reshape([b, c, n, t, d]));
        self.output.forward(x)
    }
}
