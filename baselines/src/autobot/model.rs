//! [`AutobotConfig`] and the AutoBot-Joint module (`AutoBotJoint` in
//! `models/autobot_joint.py`, README TrajNet++ settings).

use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use sswnp::{Observed, Target};

use super::decoder::{AutobotDecoder, AutobotDecoderConfig};
use super::encoder::{AutobotEncoder, AutobotEncoderConfig, PE_MAX_LEN};
use super::error::AutobotError;
use super::loss::{LossTerms, LossWeights, autobot_loss};
use super::masks::observed_missing;
use super::mode_head::{ModeHead, ModeHeadConfig};

/// What the model does with the ego's last observed point, which the ego-centric preparation
/// puts at the origin but the SSWNP noisy view moves (spec §8).
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum NoisyAnchor {
    /// Leave the view as it is (the noisy ego's last point is wherever the noise put it);
    /// predictions stay in the data frame. For the clean view this is the original model.
    Keep,
    /// Translate each view so that the ego's last observed point is the origin, predict there
    /// and translate the predictions back. A no-op (bit for bit) on the clean, ego-centred view.
    Reanchor,
}

/// AutoBot-Joint hyper-parameters; the defaults are the README's TrajNet++ command.
#[derive(Config, Debug)]
pub struct AutobotConfig {
    /// Hidden size `d` (`--hidden-size 128`).
    #[config(default = 128)]
    pub d_model: usize,
    /// Attention heads (`--tx-num-heads 16`).
    #[config(default = 16)]
    pub heads: usize,
    /// Transformer feed-forward width (`--tx-hidden-size 384`).
    #[config(default = 384)]
    pub d_ff: usize,
    /// Encoder social-temporal blocks (`--num-encoder-layers 2`).
    #[config(default = 2)]
    pub enc_blocks: usize,
    /// Decoder social-temporal blocks (`--num-decoder-layers 2`).
    #[config(default = 2)]
    pub dec_blocks: usize,
    /// Scene-level modes `c` (`--num-modes 6`).
    #[config(default = 6)]
    pub modes: usize,
    /// Observed steps (TrajNet++: 9).
    #[config(default = 9)]
    pub t_obs: usize,
    /// Predicted steps (TrajNet++: 12).
    #[config(default = 12)]
    pub t_pred: usize,
    /// Agents per scene, the ego first (`_M + 1 = 6`); smaller batches are padded to this
    /// many agents, because padded agents take part in the mode head and the ADE/FDE term.
    #[config(default = 6)]
    pub agents: usize,
    /// Dropout everywhere (`--dropout 0.1`).
    #[config(default = 0.1)]
    pub dropout: f64,
    /// Loss weights.
    #[config(default = "LossWeights::new()")]
    pub loss: LossWeights,
    /// The SSWNP noisy-view anchor (spec §8).
    #[config(default = "NoisyAnchor::Reanchor")]
    pub noisy_anchor: NoisyAnchor,
}

/// Scalar settings kept by the module.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutobotSettings {
    /// Agents the batch is padded to.
    pub agents: usize,
    /// Observed steps.
    pub t_obs: usize,
    /// Predicted steps.
    pub t_pred: usize,
    /// Modes.
    pub modes: usize,
    /// Hidden size.
    pub d_model: usize,
    /// Loss weights.
    pub loss: LossWeights,
    /// Anchor handling.
    pub noisy_anchor: NoisyAnchor,
}

/// AutoBot-Joint: [`AutobotEncoder`] (`Θ_fe`), [`AutobotDecoder`] and [`ModeHead`] (`Θ_sup`).
#[derive(Module, Debug)]
pub struct Autobot {
    /// The encoder.
    pub encoder: AutobotEncoder,
    /// The decoder and output head.
    pub decoder: AutobotDecoder,
    /// The mode probabilities.
    pub mode_head: ModeHead,
    #[module(skip)]
    settings: AutobotSettings,
}

/// The encoder output and what the heads need, for one view.
#[derive(Clone, Debug)]
pub struct AutobotFeatures {
    /// `agents_emb`, `[scenes, N, T_obs, d]`.
    pub context: Tensor<4>,
    /// `[scenes, N, T_obs]`, `true` = no observed point (ego never missing).
    pub missing: Tensor<3, Bool>,
    /// The translation removed by [`NoisyAnchor::Reanchor`], `[scenes, 2]`.
    pub anchor: Option<Tensor<2>>,
    /// Agents of the batch before padding to `N`.
    pub batch_agents: usize,
}

/// The two heads' outputs.
#[derive(Clone, Debug)]
pub struct AutobotOutput {
    /// `[scenes, c, N, T, 5]`: `μx, μy, σx, σy, ρ`, μ in the data frame.
    pub pred: Tensor<5>,
    /// `[scenes, c]`, log mode probabilities.
    pub log_probs: Tensor<2>,
}

impl AutobotConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), AutobotError> {
        let bad = |m: String| Err(AutobotError::Config(m));
        if self.d_model == 0 || self.heads == 0 || !self.d_model.is_multiple_of(self.heads) {
            return bad(format!(
                "d_model ({}) must be a positive multiple of heads ({})",
                self.d_model, self.heads
            ));
        }
        if !self.d_model.is_multiple_of(2) {
            return bad("d_model must be even (sinusoidal encoding)".into());
        }
        if self.t_obs < 2 || self.t_obs > PE_MAX_LEN {
            return bad(format!(
                "t_obs must be in 2..={PE_MAX_LEN}, got {}",
                self.t_obs
            ));
        }
        if [
            self.d_ff,
            self.enc_blocks,
            self.dec_blocks,
            self.modes,
            self.t_pred,
            self.agents,
        ]
        .contains(&0)
        {
            return bad("d_ff, blocks, modes, t_pred and agents must be positive".into());
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad(format!("dropout must be in [0, 1), got {}", self.dropout));
        }
        Ok(())
    }

    /// Builds the model.
    pub fn init(&self, device: &Device) -> Result<Autobot, AutobotError> {
        self.validate()?;
        Ok(Autobot {
            encoder: AutobotEncoderConfig::new(
                self.d_model,
                self.heads,
                self.d_ff,
                self.enc_blocks,
            )
            .with_dropout(self.dropout)
            .init(device),
            decoder: AutobotDecoderConfig::new(
                self.d_model,
                self.heads,
                self.d_ff,
                self.dec_blocks,
                self.modes,
                self.t_pred,
            )
            .with_dropout(self.dropout)
            .init(device),
            mode_head: ModeHeadConfig::new(self.d_model, self.heads, self.modes)
                .with_dropout(self.dropout)
                .init(device),
            settings: AutobotSettings {
                agents: self.agents,
                t_obs: self.t_obs,
                t_pred: self.t_pred,
                modes: self.modes,
                d_model: self.d_model,
                loss: self.loss,
                noisy_anchor: self.noisy_anchor,
            },
        })
    }
}

/// Pads `[scenes, A, ...]` along dim 1 with zeros to `n` agents.
fn pad_agents<const D: usize>(x: Tensor<D>, n: usize) -> Tensor<D> {
    let a = x.dims()[1];
    if a >= n {
        return x;
    }
    let mut shape = x.dims();
    shape[1] = n - a;
    let device = x.device();
    Tensor::cat(vec![x, Tensor::zeros(shape, &device)], 1)
}

impl Autobot {
    /// The settings the model was built with.
    pub fn settings(&self) -> AutobotSettings {
        self.settings
    }

    /// Raw forward pass as the original's `forward` (for parity checks): encoder, decoder,
    /// mode head.
    ///
    /// # Shapes
    /// - `positions`: `[scenes, N, T_obs, 2]`; `missing`: `[scenes, N, T_obs]`
    /// - returns the context `[scenes, N, T_obs, d]` and the heads' outputs
    pub fn forward(
        &self,
        positions: Tensor<4>,
        missing: Tensor<3, Bool>,
    ) -> (Tensor<4>, AutobotOutput) {
        let context = self.encoder.forward(positions, missing.clone());
        let out = self.heads_raw(context.clone(), missing);
        (context, out)
    }

    fn heads_raw(&self, context: Tensor<4>, missing: Tensor<3, Bool>) -> AutobotOutput {
        let pred = self.decoder.forward(context.clone(), missing);
        let log_probs = log_softmax(self.mode_head.forward(context), 1);
        AutobotOutput { pred, log_probs }
    }

    /// `Θ_fe` on an observation: pads to `N` agents, builds the masks, optionally re-anchors.
    ///
    /// # Shapes
    /// - `observed.past`: `[scenes, A, T_obs, 2]` with `A <= N` (more agents are accepted: the
    ///   attention layers take any count, but the original always has `N`)
    pub fn encode_observed(&self, observed: &Observed) -> AutobotFeatures {
        let [s, a, t, _] = observed.dims();
        let n = self.settings.agents.max(a);
        let missing = observed_missing(observed.past_mask.clone(), n);
        let mut past = pad_agents(observed.past.clone(), n);
        let anchor = match self.settings.noisy_anchor {
            NoisyAnchor::Keep => None,
            NoisyAnchor::Reanchor => {
                let anchor = past
                    .clone()
                    .slice([0..s, 0..1, t - 1..t, 0..2])
                    .reshape([s, 2]);
                let present = missing.clone().bool_not().float().unsqueeze_dim::<4>(3);
                past = (past - anchor.clone().reshape([s, 1, 1, 2])) * present;
                Some(anchor)
            }
        };
        AutobotFeatures {
            context: self.encoder.forward(past, missing.clone()),
            missing,
            anchor,
            batch_agents: a,
        }
    }

    /// Decoder and mode head on encoded features; μ translated back by the anchor.
    pub fn heads(&self, f: &AutobotFeatures) -> AutobotOutput {
        let mut out = self.heads_raw(f.context.clone(), f.missing.clone());
        if let Some(anchor) = &f.anchor {
            let [b, c, n, t, _] = out.pred.dims();
            let shift = Tensor::cat(
                vec![anchor.clone(), Tensor::zeros([b, 3], &anchor.device())],
                1,
            )
            .reshape([b, 1, 1, 1, 5]);
            out.pred = out.pred + shift.expand([b, c, n, t, 5]);
        }
        out
    }

    /// The §4 loss of one view against the (clean) target.
    ///
    /// # Shapes
    /// - `target.future`: `[scenes, A, T, 2]`, `target.future_mask`: `[scenes, A, T]`
    pub fn loss_terms(&self, f: &AutobotFeatures, target: &Target) -> LossTerms {
        let out = self.heads(f);
        let n = out.pred.dims()[2];
        let future = pad_agents(target.future.clone(), n);
        let mask = pad_agents(target.future_mask.clone(), n);
        let [s, _, t] = mask.dims();
        // The ego's future is always scored (`torch.ones` for the ego in the original).
        let mask = mask.slice_assign(
            [0..s, 0..1, 0..t],
            Tensor::ones([s, 1, t], &future.device()),
        );
        autobot_loss(out.pred, out.log_probs, future, mask, &self.settings.loss)
    }

    /// The μ tracks of the `k` most probable modes (mode-aligned across the agents of a
    /// scene); for `k > c` the order repeats from the most probable mode.
    ///
    /// # Shapes
    /// - returns `[scenes, A, k, T, 2]` (the batch's `A` agents)
    pub fn top_modes(&self, f: &AutobotFeatures, k: usize) -> Tensor<5> {
        let out = self.heads(f);
        let [b, c, n, t, _] = out.pred.dims();
        let device = out.pred.device();
        let order = out.log_probs.argsort_descending(1);
        let cols = Tensor::<1, Int>::from_data(
            TensorData::new((0..k).map(|i| (i % c) as i64).collect::<Vec<_>>(), [k]),
            &device,
        );
        let idx = order
            .select(1, cols)
            .reshape([b, k, 1])
            .expand([b, k, n * t * 2]);
        let mu = out.pred.narrow(4, 0, 2).reshape([b, c, n * t * 2]);
        mu.gather(1, idx)
            .reshape([b, k, n, t, 2])
            .swap_dims(1, 2)
            .narrow(1, 0, f.batch_agents.min(n))
    }
}
