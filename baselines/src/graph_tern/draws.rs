//! Where Graph-TERN's random numbers come from.
//!
//! Every random quantity of the model (DropEdge masks, GMM component and Gaussian draws,
//! guided samples, augmentation) is drawn through [`Draws`], so the same code runs on the
//! device RNG ([`DeviceDraws`], seeded by the training loop per step) and on a private,
//! thread-local stream ([`HostDraws`]). Tests use the latter: Flex keeps one global seed per
//! process, so tests that ran in parallel and re-seeded it would disturb each other.

use burn::prelude::*;

pub use crate::common::draws::{DeviceDraws, Draws};

/// A SplitMix64 stream on the host, independent of any global state.
#[derive(Clone, Debug)]
pub struct HostDraws {
    state: u64,
}

impl HostDraws {
    /// A stream starting at `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// One `U[0, 1)` value with 24 random bits (every value is exactly representable in f32,
    /// so it is strictly below 1).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    fn next_normal(&mut self) -> f32 {
        // Box-Muller with 53-bit uniforms; 1 - u keeps the log argument in (0, 1].
        let u1 = 1.0 - (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let u2 = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        ((-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()) as f32
    }
}

impl Draws for HostDraws {
    fn uniform<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        let n = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| self.next_f32()).collect();
        Tensor::from_data(TensorData::new(v, shape), device)
    }
    fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        let n = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| self.next_normal()).collect();
        Tensor::from_data(TensorData::new(v, shape), device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_draws_have_the_right_moments_and_repeat_per_seed() {
        let device = Device::flex();
        let mut d = HostDraws::new(3);
        let u: Vec<f32> = d
            .uniform([20_000], &device)
            .into_data()
            .try_into_vec()
            .unwrap();
        let n: Vec<f32> = d
            .normal([20_000], &device)
            .into_data()
            .try_into_vec()
            .unwrap();
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
        let var = |v: &[f32]| {
            let m = mean(v);
            v.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / v.len() as f64
        };
        assert!((mean(&u) - 0.5).abs() < 0.01 && (var(&u) - 1.0 / 12.0).abs() < 0.005);
        assert!(mean(&n).abs() < 0.03 && (var(&n) - 1.0).abs() < 0.05);
        let again: Vec<f32> = HostDraws::new(3)
            .uniform([5], &device)
            .into_data()
            .try_into_vec()
            .unwrap();
        assert_eq!(&u[..5], &again[..]);
    }
}
