//! The trajectory encoder shared by the past encoder (`PastEncoder`, this is SSWNP's `Θ_fe`)
//! and the posterior's future encoder (`FutureEncoder` up to its `final_feature`).
//!
//! Upstream: `model/GroupNet_nba.py` (`PastEncoder`, `FutureEncoder.forward` up to
//! `final_feature`, `PositionalAgentEncoding`). Spec: `groupnet.md` §2.1 and §2.3.

use crate::common::pos_encoding::sinusoidal_table;
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig};
use burn::prelude::*;

use super::draws::Draws;
use super::interaction::{Interaction, InteractionConfig, InteractionKind};
use crate::common::linear::linear_rows;

/// Configuration of [`TrajectoryEncoder`].
#[derive(Config, Debug)]
pub struct TrajectoryEncoderConfig {
    /// Time steps of the input (5 for the past, 10 for the future).
    pub steps: usize,
    /// Width of the unused `spatial_embedding` of the hyper branches: 64 in the past encoder,
    /// 16 in the posterior encoder (a difference of the original, kept for the parameter count).
    pub hyper_embedding_dim: usize,
    /// Model width `H` (`hidden_dim`).
    #[config(default = 64)]
    pub hidden: usize,
    /// Hypergraph group sizes (`hyper_scales`).
    #[config(default = "vec![5, 11]")]
    pub hyper_scales: Vec<usize>,
    /// Dropout after the positional encoding (training only).
    #[config(default = 0.1)]
    pub dropout: f64,
}

/// Per-agent affine embedding, positional encoding (concat variant), time flattening, the
/// category one-hot, then the pairwise and hyper branches; output `concat(f0, f_pair, f_h…)`.
#[derive(Module, Debug)]
pub struct TrajectoryEncoder {
    /// `input_fc`: 4 → H per time step.
    pub input_fc: Linear,
    /// `pos_encoder.fc`: 2H → H after concatenating the sinusoidal table.
    pub pos_fc: Linear,
    /// `pos_encoder.dropout`.
    pub pos_dropout: Dropout,
    /// `input_fc2`: T·H → H.
    pub input_fc2: Linear,
    /// `input_fc3`: H + 3 → H (after the category one-hot) = `f0`.
    pub input_fc3: Linear,
    /// `interaction`: the pairwise branch.
    pub interaction: Interaction,
    /// `interaction_hyper`, `interaction_hyper2`, …: one per hyper scale.
    pub interaction_hyper: Vec<Interaction>,
    #[module(skip)]
    hidden: usize,
}

impl TrajectoryEncoderConfig {
    /// Builds the encoder.
    pub fn init(&self, device: &Device) -> TrajectoryEncoder {
        let h = self.hidden;
        TrajectoryEncoder {
            input_fc: LinearConfig::new(4, h).init(device),
            pos_fc: LinearConfig::new(2 * h, h).init(device),
            pos_dropout: DropoutConfig::new(self.dropout).init(),
            input_fc2: LinearConfig::new(self.steps * h, h).init(device),
            input_fc3: LinearConfig::new(h + 3, h).init(device),
            interaction: InteractionConfig::new(InteractionKind::Pairwise)
                .with_h_dim(h)
                .init(device),
            interaction_hyper: self
                .hyper_scales
                .iter()
                .map(|&scale| {
                    InteractionConfig::new(InteractionKind::Hyper {
                        scale,
                        embedding_dim: self.hyper_embedding_dim,
                    })
                    .with_h_dim(h)
                    .init(device)
                })
                .collect(),
            hidden: h,
        }
    }
}

/// The fixed category one-hot `[N, 3]`: agents 0–4 → team 1, 5–9 → team 2, 10 → ball.
pub fn category_onehot(n: usize) -> Vec<f32> {
    let mut c = vec![0f32; n * 3];
    for a in 0..n {
        let k = match a {
            0..=4 => 0,
            5..=9 => 1,
            _ => 2,
        };
        c[a * 3 + k] = 1.0;
    }
    c
}

impl TrajectoryEncoder {
    /// Feature width: `(2 + hyper scales) · H` (256).
    pub fn out_dim(&self) -> usize {
        (2 + self.interaction_hyper.len()) * self.hidden
    }

    /// `f0`: the affine embedding before the interaction branches.
    ///
    /// # Shapes
    /// - `inputs`: `[B, N, T, 4]` (position, velocity) → `[B, N, H]`
    pub fn embed(&self, inputs: Tensor<4>) -> Tensor<3> {
        let [b, n, t, _] = inputs.dims();
        let h = self.hidden;
        let device = inputs.device();
        let x = linear_rows(&self.input_fc, inputs); // [B, N, T, H]
        let pe = Tensor::<2>::from_data(TensorData::new(sinusoidal_table(t, h), [t, h]), &device)
            .reshape([1, 1, t, h])
            .repeat_dim(0, b)
            .repeat_dim(1, n);
        let x = self
            .pos_dropout
            .forward(linear_rows(&self.pos_fc, Tensor::cat(vec![x, pe], 3)));
        let x = linear_rows(&self.input_fc2, x.reshape([b, n, t * h]));
        let cat = Tensor::<2>::from_data(TensorData::new(category_onehot(n), [n, 3]), &device)
            .unsqueeze_dim::<3>(0)
            .repeat_dim(0, b);
        linear_rows(&self.input_fc3, Tensor::cat(vec![x, cat], 2))
    }

    /// The full feature `concat(f0, f_pair, f_hyper…)`.
    ///
    /// # Shapes
    /// - `inputs`: `[B, N, T, 4]` → `[B, N, (2 + scales)·H]`
    pub fn forward(&self, inputs: Tensor<4>, draws: &mut impl Draws) -> Tensor<3> {
        let f0 = self.embed(inputs);
        // F.normalize(p=2, dim=2, eps=1e-12), then cosine similarities.
        let norm = f0.clone().powi_scalar(2).sum_dim(2).sqrt().clamp_min(1e-12);
        let unit = f0.clone() / norm;
        let corr = unit.clone().matmul(unit.swap_dims(1, 2)); // [B, N, N]
        let mut parts = vec![f0.clone()];
        parts.push(self.interaction.forward(f0.clone(), corr.clone(), draws));
        for hyper in &self.interaction_hyper {
            parts.push(hyper.forward(f0.clone(), corr.clone(), draws));
        }
        Tensor::cat(parts, 2)
    }
}

/// `concat(position, velocity)` with the first velocity duplicated in front (past) or the
/// velocity taken from `anchor` for the first step (future).
///
/// # Shapes
/// - `pos`: `[B, N, T, 2]`; `anchor`: `[B, N, 1, 2]` or `None` → `[B, N, T, 4]`
pub fn with_velocity(pos: Tensor<4>, anchor: Option<Tensor<4>>) -> Tensor<4> {
    let [b, n, t, _] = pos.dims();
    let vel = match anchor {
        // Past: v = [v0, v0, v1, …, v_{T-2}].
        None => {
            let v = pos.clone().slice([0..b, 0..n, 1..t, 0..2])
                - pos.clone().slice([0..b, 0..n, 0..t - 1, 0..2]);
            let first = v.clone().slice([0..b, 0..n, 0..1, 0..2]);
            Tensor::cat(vec![first, v], 2)
        }
        // Future: v = [y0 − x_last, y1 − y0, …].
        Some(a) => {
            let prev = Tensor::cat(vec![a, pos.clone().slice([0..b, 0..n, 0..t - 1, 0..2])], 2);
            pos.clone() - prev
        }
    };
    Tensor::cat(vec![pos, vel], 3)
}
