//! The original's `MLP` (`model/MS_HGNN_batch.py: MLP`): Linear layers with ReLU between them and
//! nothing on the output (no dropout, no normalisation, `discrim = False`).

use burn::nn::{Initializer, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::common::linear::linear_rows;

/// Configuration of [`Mlp`].
#[derive(Config, Debug)]
pub struct MlpConfig {
    /// Input width.
    pub d_input: usize,
    /// Hidden widths, in order.
    pub hidden: Vec<usize>,
    /// Output width.
    pub d_output: usize,
}

/// `Linear → ReLU → … → Linear`.
#[derive(Module, Debug)]
pub struct Mlp {
    /// The layers (`layers.<i>` in the original's state dict).
    pub layers: Vec<Linear>,
}

impl MlpConfig {
    /// An MLP `d_input → hidden… → d_output` with PyTorch's default Linear initialisation
    /// (weights and biases `U(±1/√fan_in)`, which is Burn's default too).
    pub fn init(&self, device: &Device) -> Mlp {
        let mut dims = vec![self.d_input];
        dims.extend(&self.hidden);
        dims.push(self.d_output);
        Mlp {
            layers: dims
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
        }
    }
}

impl Mlp {
    /// Applies the layers with ReLU between them.
    ///
    /// # Shapes
    /// - `x`: `[..., d_input]` → `[..., d_output]`
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len() - 1;
        let mut x = x;
        for (i, l) in self.layers.iter().enumerate() {
            x = linear_rows(l, x);
            if i != last {
                x = relu(x);
            }
        }
        x
    }
}

impl Mlp {
    /// The layers after the first, applied to the first layer's (pre-activation) output.
    ///
    /// # Shapes
    /// - `h1`: `[..., hidden[0]]` → `[..., d_output]`
    pub fn forward_after_first<const D: usize>(&self, h1: Tensor<D>) -> Tensor<D> {
        let mut x = h1;
        for l in &self.layers[1..] {
            x = linear_rows(l, relu(x));
        }
        x
    }
}

/// A Linear layer with weights from `init` and a zero bias (the original's
/// `nn.init.zeros_(bias)` / `constant_(bias, 0)`).
pub fn linear_zero_bias(d_in: usize, d_out: usize, init: Initializer, device: &Device) -> Linear {
    let mut l = LinearConfig::new(d_in, d_out)
        .with_initializer(init)
        .init(device);
    l.bias = l
        .bias
        .map(|b| b.map(|t| Tensor::zeros(t.dims(), &t.device())));
    l
}
