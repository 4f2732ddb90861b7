//! The waypoint noise `Φ` and the noise-prediction head `Θ_ss`.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation;
use serde::{Deserialize, Serialize};

use crate::predictor::LossSums;
use crate::scene::Observed;

/// Activation between the noise head's layers. SSWNP does not publish it; ReLU is the default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum HeadActivation {
    /// `max(0, x)`.
    #[default]
    Relu,
    /// Gaussian error linear unit.
    Gelu,
    /// `tanh(x)`.
    Tanh,
    /// `x * sigmoid(x)`.
    Silu,
}

impl HeadActivation {
    fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Self::Relu => activation::relu(x),
            Self::Gelu => activation::gelu(x),
            Self::Tanh => activation::tanh(x),
            Self::Silu => activation::silu(x),
        }
    }
}

/// Configuration of the noise head `Θ_ss`: an MLP `D → hidden… → T_obs·2`.
#[derive(Config, Debug)]
pub struct NoiseHeadConfig {
    /// Per-agent feature size `D` of the wrapped predictor.
    pub feature_dim: usize,
    /// Observed steps `T_obs`; the head outputs `T_obs · 2` values per agent.
    pub t_obs: usize,
    /// Hidden layer widths (the paper: 128, 64).
    #[config(default = "vec![128, 64]")]
    pub hidden: Vec<usize>,
    /// Activation after every hidden layer.
    #[config(default = "HeadActivation::Relu")]
    pub activation: HeadActivation,
}

/// The noise-prediction head `Θ_ss`, shared across agents.
#[derive(Module, Debug)]
pub struct NoiseHead {
    layers: Vec<Linear>,
    #[module(skip)]
    activation: HeadActivation,
    #[module(skip)]
    t_obs: usize,
}

impl NoiseHeadConfig {
    /// Builds the head on `device`.
    pub fn init(&self, device: &Device) -> NoiseHead {
        let mut widths = vec![self.feature_dim];
        widths.extend(&self.hidden);
        widths.push(self.t_obs * 2);
        let layers = widths
            .windows(2)
            .map(|w| LinearConfig::new(w[0], w[1]).init(device))
            .collect();
        NoiseHead {
            layers,
            activation: self.activation,
            t_obs: self.t_obs,
        }
    }
}

impl NoiseHead {
    /// Predicts the waypoint noise of every agent from its features.
    ///
    /// # Shapes
    /// - `features`: `[scenes, agents, D]`
    /// - returns `[scenes, agents, T_obs, 2]`
    pub fn forward(&self, features: Tensor<3>) -> Tensor<4> {
        let [s, a, _] = features.dims();
        let last = self.layers.len() - 1;
        let mut x = features;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i < last {
                x = self.activation.apply(x);
            }
        }
        x.reshape([s, a, self.t_obs, 2])
    }
}

/// Samples `Φ = ω·N(0,1)` per agent, step and coordinate, zero wherever `noise_mask` or the
/// observation's own `past_mask` is 0 (padding and missing points are never noised).
///
/// Draws through [`crate::draw::standard_normal`] on the device of `observed.past`, so a
/// seeded device gives the same noise.
///
/// # Shapes
/// - `noise_mask`: `[scenes, agents, T_obs]`
/// - returns `[scenes, agents, T_obs, 2]`
pub fn sample_waypoint_noise(observed: &Observed, noise_mask: Tensor<3>, omega: f64) -> Tensor<4> {
    let device = observed.past.device();
    let dims = observed.dims();
    let mask = (noise_mask * observed.past_mask.clone()).unsqueeze_dim::<4>(3);
    if omega == 0.0 {
        // No draw at all: ω = 0 must not consume random numbers that the model would use.
        return Tensor::zeros(dims, &device);
    }
    crate::draw::standard_normal(dims, &device).mul_scalar(omega) * mask
}

/// Mean squared error over the waypoints that may carry noise only.
///
/// `waypoint_mask` is the predictor's `noise_mask` times the observation's `past_mask`: a
/// padded agent, a missing point or a point the model never noises is neither a target of the
/// head nor part of the denominator.
///
/// # Shapes
/// - `pred`, `target`: `[scenes, agents, T_obs, 2]`
/// - `waypoint_mask`: `[scenes, agents, T_obs]`
/// - returns `[1]`
pub fn masked_mse(pred: Tensor<4>, target: Tensor<4>, waypoint_mask: Tensor<3>) -> Tensor<1> {
    masked_mse_sums(pred, target, waypoint_mask).loss()
}

/// [`masked_mse`] as [`LossSums`]: `[squared errors, noisable coordinates]` and their
/// quotient (the count floored at 1), so that a batch's halves add up to the batch's MSE.
///
/// # Shapes
/// - `pred`, `target`: `[scenes, agents, T_obs, 2]`
/// - `waypoint_mask`: `[scenes, agents, T_obs]`
/// - `sums`: `[2]`
pub fn masked_mse_sums(pred: Tensor<4>, target: Tensor<4>, waypoint_mask: Tensor<3>) -> LossSums {
    let [_, _, _, c] = pred.dims();
    let m = waypoint_mask.clone().unsqueeze_dim::<4>(3);
    let se = ((pred - target).square() * m).sum();
    let count = waypoint_mask.sum().mul_scalar(c as f64);
    LossSums::new(Tensor::cat(vec![se, count], 0), |s| {
        s.clone().narrow(0, 0, 1) / s.narrow(0, 1, 1).clamp_min(1.0)
    })
}

/// Mean squared error of each scene over its noisable waypoints, summed over scenes.
///
/// # Shapes
/// - `pred`, `target`: `[scenes, agents, T_obs, 2]`
/// - `waypoint_mask`: `[scenes, agents, T_obs]`
/// - returns `[1]`
pub fn masked_mse_scene_sum(
    pred: Tensor<4>,
    target: Tensor<4>,
    waypoint_mask: Tensor<3>,
) -> Tensor<1> {
    let [_, _, _, c] = pred.dims();
    let m = waypoint_mask.clone().unsqueeze_dim::<4>(3);
    let se = ((pred - target).square() * m).sum_dims_squeeze::<1, usize>(&[1, 2, 3]);
    let count = waypoint_mask
        .sum_dims_squeeze::<1, usize>(&[1, 2])
        .mul_scalar(c as f64)
        .clamp_min(1.0);
    (se / count).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masked_mse_averages_over_noisable_waypoints_only() {
        let device = Device::flex();
        // One scene, two agents, three steps. Agent 0: steps 0 and 2 may be noised; agent 1 is
        // padding. Errors: 1 everywhere, 5 at the masked-out step.
        let pred = Tensor::<4>::from_data(
            TensorData::new(
                vec![
                    1.0f32, 1.0, 5.0, 5.0, 1.0, 1.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0,
                ],
                [1, 2, 3, 2],
            ),
            &device,
        );
        let mask = Tensor::<3>::from_data(
            TensorData::new(vec![1.0f32, 0.0, 1.0, 0.0, 0.0, 0.0], [1, 2, 3]),
            &device,
        );
        // Four noisable coordinates, each squared error 1: mean 1.
        let got: f32 = masked_mse(pred.clone(), pred.zeros_like(), mask.clone()).into_scalar();
        assert!((got - 1.0).abs() < 1e-6, "{got}");
        let got: f32 = masked_mse_scene_sum(pred.clone(), pred.zeros_like(), mask).into_scalar();
        assert!((got - 1.0).abs() < 1e-6, "{got}");
    }
}
