//! The sinusoidal positional encoding of the PyTorch tutorial, as AutoBots
//! (`PositionalEncoding` in `models/autobot_joint.py`, `max_len = 20`, no dropout) and GroupNet
//! (`PositionalAgentEncoding.build_pos_enc`) both use it.

use burn::prelude::*;

/// `pe[t, 2i] = sin(t·w_i)`, `pe[t, 2i+1] = cos(t·w_i)`, `w_i = exp(2i·(−ln 10000 / d))`,
/// computed in f32 in the originals' order; row-major `[steps, d]`.
pub fn sinusoidal_table(steps: usize, d: usize) -> Vec<f32> {
    let mut pe = vec![0f32; steps * d];
    let scale = -(10000f64.ln() as f32) / d as f32;
    for t in 0..steps {
        for i in (0..d).step_by(2) {
            let arg = t as f32 * (i as f32 * scale).exp();
            pe[t * d + i] = arg.sin();
            if i + 1 < d {
                pe[t * d + i + 1] = arg.cos();
            }
        }
    }
    pe
}

/// [`sinusoidal_table`] as a tensor.
///
/// # Shapes
/// - returns `[len, d]`
pub fn sinusoidal_encoding(len: usize, d: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(sinusoidal_table(len, d), [len, d]), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_rows_are_sin_cos() {
        let pe: Vec<f32> = sinusoidal_encoding(2, 4, &Device::flex())
            .into_data()
            .try_into_vec()
            .unwrap();
        assert_eq!(&pe[..4], &[0.0, 1.0, 0.0, 1.0]);
        // t = 1: w_0 = 1, w_1 = 10000^(-1/2) = 0.01.
        assert!((pe[4] - 1f32.sin()).abs() < 1e-7 && (pe[5] - 1f32.cos()).abs() < 1e-7);
        assert!((pe[6] - 0.01f32.sin()).abs() < 1e-7 && (pe[7] - 0.01f32.cos()).abs() < 1e-7);
    }
}
