//! The sinusoidal positional encoding of AutoBots (`PositionalEncoding` in
//! `models/autobot_joint.py`, the PyTorch-tutorial formula, `max_len = 20`, no dropout).

use burn::prelude::*;

/// `pe[t, 2i] = sin(t·w_i)`, `pe[t, 2i+1] = cos(t·w_i)`, `w_i = exp(2i·(−ln 10000 / d))`,
/// computed in f32 in the same order as the original.
///
/// # Shapes
/// - returns `[len, d]` (`d` even)
pub fn sinusoidal_encoding(len: usize, d: usize, device: &Device) -> Tensor<2> {
    let mut v = vec![0f32; len * d];
    let scale = -(10000f32).ln() / d as f32;
    for t in 0..len {
        for i in (0..d).step_by(2) {
            let w = (i as f32 * scale).exp();
            let a = t as f32 * w;
            v[t * d + i] = a.sin();
            if i + 1 < d {
                v[t * d + i + 1] = a.cos();
            }
        }
    }
    Tensor::from_data(TensorData::new(v, [len, d]), device)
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
