//! Where a model's random numbers come from: a source of uniform and standard-normal tensors,
//! so the same model code runs on the device RNG ([`DeviceDraws`], which the training loop
//! seeds per step) or on another stream a port provides for its tests (Graph-TERN's host
//! stream, GroupNet's numbers fixed in advance for the parity test).

use burn::prelude::*;

/// A source of uniform `[0, 1)` and standard normal tensors.
pub trait Draws {
    /// `U[0, 1)` of `shape`.
    fn uniform<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D>;
    /// `N(0, 1)` of `shape`.
    fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D>;
}

/// The device's seeded stream, through [`sswnp::draw`]: one draw of it keys a bulk parallel
/// fill, so a seeded device is reproducible and a large mask (Graph-TERN's DropEdge) is drawn
/// 3–4× faster than by `Tensor::random`'s per-element sampler (normals 2–2.6×; `cargo bench
/// -p sswnp --bench draw`).
#[derive(Clone, Copy, Debug, Default)]
pub struct DeviceDraws;

impl Draws for DeviceDraws {
    fn uniform<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        sswnp::draw::uniform(shape, device)
    }
    fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        sswnp::draw::standard_normal(shape, device)
    }
}
