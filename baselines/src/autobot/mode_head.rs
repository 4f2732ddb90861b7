//! The scene-level mode probabilities `P(z | X_obs)` (`self.P`, `prob_decoder`,
//! `prob_predictor` in `models/autobot_joint.py`; paper Appendix C.2).

use burn::module::Param;
use burn::nn::Linear;
use burn::nn::attention::{MultiHeadAttention, MultiHeadAttentionConfig};
use burn::prelude::*;

use super::init::{torch_mha, uniform_param, xavier_linear, xavier_uniform_bound};
use super::layers::{attention, linear_rows};

/// Configuration of [`ModeHead`].
#[derive(Config, Debug)]
pub struct ModeHeadConfig {
    /// Width `d`.
    pub d_model: usize,
    /// Attention heads.
    pub heads: usize,
    /// Modes `c`.
    pub modes: usize,
    /// Dropout on the attention probabilities.
    #[config(default = 0.1)]
    pub dropout: f64,
}

/// Learned mode queries `P` attend (no mask) to each agent's encoded past; a linear layer
/// scores each (mode, agent), the scores are **summed over all agents, padding included**, and
/// a softmax over the modes gives one distribution per scene.
#[derive(Module, Debug)]
pub struct ModeHead {
    /// `P`, `[c, d]` (the original's `(c, 1, 1, d)`).
    pub queries: Param<Tensor<2>>,
    /// `prob_decoder`.
    pub attention: MultiHeadAttention,
    /// `prob_predictor`: `d → 1`.
    pub score: Linear,
}

impl ModeHeadConfig {
    /// Builds the head; `P` is Xavier-uniform with the original's fans (`d`, `c·d`).
    pub fn init(&self, device: &Device) -> ModeHead {
        let mut attention = MultiHeadAttentionConfig::new(self.d_model, self.heads)
            .with_dropout(self.dropout)
            .init(device);
        torch_mha(&mut attention, device);
        let bound = xavier_uniform_bound(self.d_model, self.modes * self.d_model);
        ModeHead {
            queries: uniform_param([self.modes, self.d_model], bound, device),
            attention,
            score: xavier_linear(self.d_model, 1, device),
        }
    }
}

impl ModeHead {
    /// Mode logits (before the softmax).
    ///
    /// # Shapes
    /// - `context`: `[scenes, N, T_obs, d]`
    /// - returns `[scenes, c]`
    pub fn forward(&self, context: Tensor<4>) -> Tensor<2> {
        let [b, n, t, d] = context.dims();
        let p = self.queries.val();
        let [c, _] = p.dims();
        let q = p.unsqueeze_dim::<3>(0).expand([b * n, c, d]);
        let kv = context.reshape([b * n, t, d]);
        let ctx = attention(&self.attention, q, kv, None, None);
        linear_rows(&self.score, ctx)
            .reshape([b, n, c])
            .sum_dim(1)
            .reshape([b, c])
    }
}
