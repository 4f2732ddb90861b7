//! Where a model's random numbers come from: a source of uniform and standard-normal tensors,
//! so the same model code runs on the device RNG ([`DeviceDraws`], which the training loop
//! seeds per step) or on another stream a port provides for its tests (Graph-TERN's host
//! stream, GroupNet's numbers fixed in advance for the parity test).

use burn::prelude::*;
use burn::tensor::Distribution;

/// A source of uniform `[0, 1)` and standard normal tensors.
pub trait Draws {
    /// `U[0, 1)` of `shape`.
    fn uniform<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D>;
    /// `N(0, 1)` of `shape`.
    fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D>;
}

/// Burn's device RNG (`Tensor::random`): reproducible when the device was seeded.
#[derive(Clone, Copy, Debug, Default)]
pub struct DeviceDraws;

impl Draws for DeviceDraws {
    fn uniform<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        Tensor::random(shape, Distribution::Uniform(0.0, 1.0), device)
    }
    fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        Tensor::random(shape, Distribution::Normal(0.0, 1.0), device)
    }
}
