//! The output head (`OutputModel` in `models/autobot_joint.py`): an MLP to the parameters of a
//! bivariate distribution per agent and future step.

use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::{relu, softplus, tanh};

use super::init::xavier_linear;
use super::layers::linear_rows;

/// AutoBots' lower bound on the scales (`min_stdev = 0.01`).
pub const MIN_STDEV: f64 = 0.01;
/// AutoBots' bound on the correlation (`0.9 · tanh`).
pub const RHO_LIMIT: f64 = 0.9;

/// Configuration of [`OutputHead`].
#[derive(Config, Debug)]
pub struct OutputHeadConfig {
    /// Input and hidden width `d`.
    pub d_model: usize,
}

/// `MLP(d → d → d → 5)` with ReLU, Xavier-normal (gain √2) weights and zero biases; the five
/// outputs are `μx, μy, σx = softplus + 0.01, σy = softplus + 0.01, ρ = 0.9·tanh`.
#[derive(Module, Debug)]
pub struct OutputHead {
    /// `observation_model.0`.
    pub hidden_1: Linear,
    /// `observation_model.2`.
    pub hidden_2: Linear,
    /// `observation_model.4`.
    pub out: Linear,
}

impl OutputHeadConfig {
    /// Builds the head.
    pub fn init(&self, device: &Device) -> OutputHead {
        OutputHead {
            hidden_1: xavier_linear(self.d_model, self.d_model, device),
            hidden_2: xavier_linear(self.d_model, self.d_model, device),
            out: xavier_linear(self.d_model, 5, device),
        }
    }
}

impl OutputHead {
    /// # Shapes
    /// - `x`: `[..., d]` (rank `D`)
    /// - returns `[..., 5]`: `μx, μy, σx, σy, ρ`
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let h = relu(linear_rows(&self.hidden_1, x));
        let h = relu(linear_rows(&self.hidden_2, h));
        let o = linear_rows(&self.out, h);
        let last = D - 1;
        let mu = o.clone().narrow(last, 0, 2);
        let sigma = softplus(o.clone().narrow(last, 2, 2), 1.0).add_scalar(MIN_STDEV);
        let rho = tanh(o.narrow(last, 4, 1)).mul_scalar(RHO_LIMIT);
        Tensor::cat(vec![mu, sigma, rho], last)
    }
}
