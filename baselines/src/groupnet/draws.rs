//! Where GroupNet's random numbers come from.
//!
//! The model draws three kinds of random numbers: the Gumbel noise of every edge-type
//! classifier (uniform `U[0,1)`, drawn on every forward pass, evaluation included), the
//! positional-encoding dropout (training only, Burn's own `Dropout`), and the latent codes
//! (standard normal). The first and the last go through [`Draws`], so the same code runs on the
//! device RNG ([`DeviceDraws`], seeded per step by the training loop) or on numbers fixed in
//! advance ([`FixedDraws`], used by the parity test to inject the original's draws).
//!
//! Order of the draws in one training forward pass (the order of the original's calls):
//! past encoder: pairwise `[B, N², 6]`, hyper-5 `[B, N, 10]`, hyper-11 `[B, 1, 10]`; posterior
//! encoder: the same three; posterior `ε` `[A, 32]`; prior `z` `[A·20, 32]`.

use std::collections::VecDeque;

use burn::prelude::*;

pub use crate::common::draws::{DeviceDraws, Draws};

/// Numbers fixed in advance, handed out in call order (one queue for uniforms, one for
/// normals). A request whose shape differs from the next queued tensor panics: it means the
/// model and the recorded draws disagree on the order of the calls, which is a bug.
#[derive(Clone, Debug, Default)]
pub struct FixedDraws {
    uniforms: VecDeque<TensorData>,
    normals: VecDeque<TensorData>,
}

impl FixedDraws {
    /// Queues for the uniform and the normal draws.
    pub fn new(uniforms: Vec<TensorData>, normals: Vec<TensorData>) -> Self {
        Self {
            uniforms: uniforms.into(),
            normals: normals.into(),
        }
    }

    /// Draws not consumed yet: `(uniform, normal)`.
    pub fn remaining(&self) -> (usize, usize) {
        (self.uniforms.len(), self.normals.len())
    }

    fn pop<const D: usize>(
        q: &mut VecDeque<TensorData>,
        what: &str,
        shape: [usize; D],
        device: &Device,
    ) -> Tensor<D> {
        let data = q
            .pop_front()
            .unwrap_or_else(|| panic!("FixedDraws: no {what} draw left for {shape:?}"));
        assert_eq!(
            data.shape().as_slice(),
            shape.as_slice(),
            "FixedDraws: the next {what} draw has another shape"
        );
        Tensor::from_data(data, device)
    }
}

impl Draws for FixedDraws {
    fn uniform<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        Self::pop(&mut self.uniforms, "uniform", shape, device)
    }
    fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        Self::pop(&mut self.normals, "normal", shape, device)
    }
}
