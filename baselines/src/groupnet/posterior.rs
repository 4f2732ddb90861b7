//! The posterior `q(z | X, Y)` (`FutureEncoder`), the prior `p(z | X)` layer and the diagonal
//! Gaussian with its KL (`Normal`).
//!
//! Upstream: `model/GroupNet_nba.py` (`FutureEncoder`, `MLP2`, `Normal`, `GroupNet.pz_layer`),
//! `model/utils.py: initialize_weights`. Spec: `groupnet.md` §2.3, §2.4, §4.

use burn::nn::{Initializer, Linear};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::draws::Draws;
use super::encoder::{TrajectoryEncoder, TrajectoryEncoderConfig};
use super::mlp::linear_zero_bias;
use crate::common::linear::linear_rows;

/// `initialize_weights`: `N(0, 0.01²)` weights, zero bias.
pub fn small_normal() -> Initializer {
    Initializer::Normal {
        mean: 0.0,
        std: 0.01,
    }
}

/// Configuration of [`Posterior`].
#[derive(Config, Debug)]
pub struct PosteriorConfig {
    /// Future steps (10).
    #[config(default = 10)]
    pub future_len: usize,
    /// Model width `H`.
    #[config(default = 64)]
    pub hidden: usize,
    /// Latent width `Z` (`zdim`).
    #[config(default = 32)]
    pub zdim: usize,
    /// Hypergraph group sizes.
    #[config(default = "vec![5, 11]")]
    pub hyper_scales: Vec<usize>,
    /// Positional-encoding dropout.
    #[config(default = 0.1)]
    pub dropout: f64,
}

/// `FutureEncoder`: the trajectory encoder on the future, then
/// `concat(past_feature, future_feature)` → Linear(512→128) + ReLU → Linear(128→2Z).
#[derive(Module, Debug)]
pub struct Posterior {
    /// The future branch (its own weights; hyper `spatial_embedding` width 16).
    pub encoder: TrajectoryEncoder,
    /// `out_mlp.affine_layers.0`, `N(0, 0.01²)`.
    pub out_mlp: Linear,
    /// `qz_layer`, `N(0, 0.01²)`.
    pub qz_layer: Linear,
}

impl PosteriorConfig {
    /// Builds the posterior encoder.
    pub fn init(&self, device: &Device) -> Posterior {
        let encoder = TrajectoryEncoderConfig::new(self.future_len, 16)
            .with_hidden(self.hidden)
            .with_hyper_scales(self.hyper_scales.clone())
            .with_dropout(self.dropout)
            .init(device);
        let feat = 2 * encoder.out_dim();
        Posterior {
            encoder,
            out_mlp: linear_zero_bias(feat, 128, small_normal(), device),
            qz_layer: linear_zero_bias(128, 2 * self.zdim, small_normal(), device),
        }
    }
}

impl Posterior {
    /// The parameters of `q(z | X, Y)`.
    ///
    /// # Shapes
    /// - `future_inputs`: `[B, N, T_f, 4]`; `past_feature`: `[B·N, D]`
    /// - returns the `[B·N, 2Z]` parameters (μ then log σ²)
    pub fn forward(
        &self,
        future_inputs: Tensor<4>,
        past_feature: Tensor<2>,
        draws: &mut impl Draws,
    ) -> Tensor<2> {
        let [b, n, _, _] = future_inputs.dims();
        let f = self.encoder.forward(future_inputs, draws);
        let d = f.dims()[2];
        let h = Tensor::cat(vec![past_feature, f.reshape([b * n, d])], 1);
        linear_rows(&self.qz_layer, relu(linear_rows(&self.out_mlp, h)))
    }
}

/// A diagonal Gaussian `N(μ, diag(exp(logvar)))`.
#[derive(Clone, Debug)]
pub struct DiagGaussian {
    /// `[R, Z]`.
    pub mu: Tensor<2>,
    /// `[R, Z]`.
    pub logvar: Tensor<2>,
}

impl DiagGaussian {
    /// Splits `[R, 2Z]` parameters into μ (first half) and log σ² (second half).
    pub fn from_params(params: Tensor<2>) -> Self {
        let [r, z2] = params.dims();
        let z = z2 / 2;
        Self {
            mu: params.clone().slice([0..r, 0..z]),
            logvar: params.slice([0..r, z..z2]),
        }
    }

    /// `N(0, I)` with `rows × z` entries.
    pub fn standard(rows: usize, z: usize, device: &Device) -> Self {
        Self {
            mu: Tensor::zeros([rows, z], device),
            logvar: Tensor::zeros([rows, z], device),
        }
    }

    /// σ = exp(logvar / 2).
    pub fn sigma(&self) -> Tensor<2> {
        self.logvar.clone().mul_scalar(0.5).exp()
    }

    /// One reparameterised sample `μ + ε·σ`, `ε` from `draws`.
    pub fn rsample(&self, draws: &mut impl Draws) -> Tensor<2> {
        let eps = draws.normal(self.mu.dims(), &self.mu.device());
        self.mu.clone() + eps * self.sigma()
    }

    /// The element-wise `KL(self ‖ p)` of the original's `Normal.kl(p)`:
    /// `0.5·(t1² + t2²) − 0.5 − log t2` with `t1 = (μ − μ_p)/(σ_p + 1e-8)`,
    /// `t2 = σ/(σ_p + 1e-8)`.
    pub fn kl(&self, p: &DiagGaussian) -> Tensor<2> {
        let sp = p.sigma().add_scalar(1e-8);
        let t1 = (self.mu.clone() - p.mu.clone()) / sp.clone();
        let t2 = self.sigma() / sp;
        (t1.powi_scalar(2) + t2.clone().powi_scalar(2))
            .mul_scalar(0.5)
            .sub_scalar(0.5)
            - t2.log()
    }
}
