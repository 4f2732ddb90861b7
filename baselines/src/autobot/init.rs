//! Initialisation as in the original (PyTorch 1.9 defaults and AutoBots' `init_` helper).
//!
//! Only the distributions are reproduced, not the draws (Burn's RNG is not PyTorch's); parity
//! with the original is checked with its exported weights ([`super::weights`]).

use burn::module::Param;
use burn::nn::attention::MultiHeadAttention;
use burn::nn::transformer::{TransformerDecoder, TransformerEncoder};
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::prelude::*;

/// AutoBots' `init_`: Xavier-normal weight with gain `√2`, zero bias.
pub fn xavier_linear(d_in: usize, d_out: usize, device: &Device) -> Linear {
    let mut l = LinearConfig::new(d_in, d_out)
        .with_initializer(Initializer::XavierNormal {
            gain: std::f64::consts::SQRT_2,
        })
        .init(device);
    l.bias = Some(Param::from_tensor(Tensor::zeros([d_out], device)));
    l
}

/// `nn.init.xavier_uniform_` bound for a tensor whose PyTorch fans are `fan_in`, `fan_out`.
pub fn xavier_uniform_bound(fan_in: usize, fan_out: usize) -> f64 {
    (6.0 / (fan_in + fan_out) as f64).sqrt()
}

/// A parameter drawn uniformly in `±bound`.
pub fn uniform_param<const D: usize>(
    shape: [usize; D],
    bound: f64,
    device: &Device,
) -> Param<Tensor<D>> {
    Initializer::Uniform {
        min: -bound,
        max: bound,
    }
    .init(shape, device)
}

/// PyTorch's `MultiheadAttention._reset_parameters`: Xavier-uniform on the packed
/// `[3d, d]` input projection (so `±√(6 / 4d)` for each of q, k, v), zero input and output
/// biases; the output projection keeps the `Linear` default (`±1/√d`, Burn's default too).
pub fn torch_mha(mha: &mut MultiHeadAttention, device: &Device) {
    let d = mha.d_model;
    let bound = xavier_uniform_bound(d, 3 * d);
    for l in [&mut mha.query, &mut mha.key, &mut mha.value] {
        l.weight = uniform_param([d, d], bound, device);
        l.bias = Some(Param::from_tensor(Tensor::zeros([d], device)));
    }
    mha.output.bias = Some(Param::from_tensor(Tensor::zeros([d], device)));
}

/// [`torch_mha`] on every attention of an encoder stack (the feed-forward linears keep Burn's
/// default, which is PyTorch's `Linear` default `±1/√fan_in` for weight and bias).
pub fn torch_encoder(enc: &mut TransformerEncoder, device: &Device) {
    for layer in &mut enc.layers {
        torch_mha(&mut layer.mha, device);
    }
}

/// [`torch_mha`] on both attentions of every decoder layer.
pub fn torch_decoder(dec: &mut TransformerDecoder, device: &Device) {
    for layer in &mut dec.layers {
        torch_mha(&mut layer.self_attn, device);
        torch_mha(&mut layer.cross_attn, device);
    }
}
