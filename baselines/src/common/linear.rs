//! Linear layers on the 2-D token view of their input.

use burn::nn::Linear;
use burn::prelude::*;

/// `linear` on the `[tokens, d_in]` view of `x`: the same arithmetic as `linear.forward(x)`.
///
/// Why: Burn 0.22's `linear` keeps a `[rows, t, d]` input as a batch of `rows` small matmuls
/// against the broadcast weight (its tiling policy folds batches into rows only when that
/// squares the output), and the input gradient then runs as `rows` matmuls against the
/// transposed weight. On Flex here a `[2304, 12, 128] → 128` linear took 196 ms forward and
/// backward against 49 ms on the `[27648, 128]` view.
///
/// # Shapes
/// - `x`: `[..., d_in]` (rank `D`); returns `[..., d_out]`
pub fn linear_rows<const D: usize>(linear: &Linear, x: Tensor<D>) -> Tensor<D> {
    let dims = x.dims();
    let d_in = dims[D - 1];
    let tokens = dims.iter().product::<usize>() / d_in.max(1);
    let y = linear.forward(x.reshape([tokens, d_in]));
    let mut out = dims;
    out[D - 1] = y.dims()[1];
    y.reshape(out)
}

#[cfg(test)]
mod tests {
    use burn::tensor::Distribution;

    use super::*;

    fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    #[test]
    fn the_token_view_linear_has_burns_output_and_gradients() {
        let device = Device::flex().autodiff();
        let lin = burn::nn::LinearConfig::new(6, 5).init(&device);
        let x = Tensor::<4>::random([2, 4, 3, 6], Distribution::Default, &device).require_grad();
        let y_burn = lin.forward(x.clone());
        let y_ours = linear_rows(&lin, x.clone());
        assert!(max_abs_diff(y_burn.clone(), y_ours.clone()) < 1e-6);
        let g_burn = y_burn.powi_scalar(2).sum().backward();
        let g_ours = y_ours.powi_scalar(2).sum().backward();
        let dw = max_abs_diff(
            lin.weight.grad(&g_burn).expect("grad"),
            lin.weight.grad(&g_ours).expect("grad"),
        );
        let dx = max_abs_diff(
            x.grad(&g_burn).expect("grad"),
            x.grad(&g_ours).expect("grad"),
        );
        assert!(dw < 1e-5 && dx < 1e-5, "dW {dw}, dx {dx}");
    }
}
