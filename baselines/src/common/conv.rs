//! Stride-1 2-D convolutions lowered to one gather, one matmul whose rows are the output
//! positions, and one gather: [`ConvPlan`].
//!
//! Why: Flex (Burn 0.22) runs a convolution as tiles of 512 output positions, each an im2col
//! buffer and one gemm with the output channels as its rows, so a 16-channel conv gives gemm a
//! 16-row problem, and its backward runs through `conv_transpose` loops. Graph-TERN's refinement
//! convs (7×7 and 5×5, 16 → 16 channels over 40 samples) are most of its step this way. Here
//! the input is laid channels last, one gather unfolds the column taps into the channels,
//! `[B·M, kw·C_in]`, one matmul against all kernel rows at once, `[kw·C_in, kh·C_out]`, gives
//! every row tap of every position, and one gather picks each output's `kh` row taps, which
//! are summed: gemm sees the positions as its large dimension, forward and backward (autodiff
//! of matmul and select). Both gathers move whole rows of `C_in` or `C_out` values along dim 0,
//! which Flex copies row by row, in parallel forward; their backward scatters add rows.
//!
//! The two gathers take any index maps, so a padding that is not zeros (Graph-TERN's
//! per-window replicate padding) costs no copy of its own: it is folded into the unfold.
//! Variants measured against Flex's conv and dropped (issue 26,
//! `results/benches/graph-tern-conv-2026-12-22.md`): `kh` row-tap matmuls (one per kernel
//! row: 2–3× slower than Flex), the unfold and tap sum as slices (each slice's backward zeroes
//! a full-size buffer), and the gathers along dim 1 of a channels-first plane (element by
//! element; the backward scatter is serial).

use burn::prelude::*;

/// Index maps of one lowered convolution over a plane of `plane` positions per channel.
///
/// The convolution it computes, for a kernel `W[C_out, C_in, kh, kw]`:
/// `y[b, o, n] = bias[o] + Σ_{t, j, i} W[o, i, t, j] · x[b, i, U[D[n, t], j]]`,
/// where `U[m, j]` (the unfold) names the plane position that tap column `j` of unfold row `m`
/// reads, and `D[n, t]` (the tap sum) names the unfold row that output `n` reads for kernel
/// row `t`.
#[derive(Clone, Debug)]
pub struct ConvPlan {
    c_in: usize,
    c_out: usize,
    plane: usize,
    kh: usize,
    kw: usize,
    rows: usize,
    outputs: usize,
    /// `U`, `[rows · kw]`.
    unfold: Vec<usize>,
    /// `D`, `[outputs · kh]`.
    taps: Vec<usize>,
}

impl ConvPlan {
    /// A plan from its two index maps.
    ///
    /// - `unfold`: `rows · kw` plane positions, `unfold[m · kw + j] = U[m, j] < plane`
    /// - `taps`: `outputs · kh` unfold rows, `taps[n · kh + t] = D[n, t] < rows`
    ///
    /// # Panics
    /// If a map's length or an entry is out of range (a caller's bug, not user input).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        c_in: usize,
        c_out: usize,
        plane: usize,
        [kh, kw]: [usize; 2],
        unfold: &[usize],
        taps: &[usize],
    ) -> Self {
        assert!(kh > 0 && kw > 0 && unfold.len() % kw == 0 && taps.len() % kh == 0);
        let rows = unfold.len() / kw;
        let outputs = taps.len() / kh;
        assert!(
            unfold.iter().all(|&u| u < plane),
            "unfold outside the plane"
        );
        assert!(taps.iter().all(|&d| d < rows), "tap sum outside the unfold");
        ConvPlan {
            c_in,
            c_out,
            plane,
            kh,
            kw,
            rows,
            outputs,
            unfold: unfold.to_vec(),
            taps: taps.to_vec(),
        }
    }

    /// The plan of a valid (unpadded) convolution over an `hp × wp` plane: outputs
    /// `(hp − kh + 1) × (wp − kw + 1)`, row-major, the layout of Burn's `conv2d` with no padding.
    pub fn valid(c_in: usize, c_out: usize, [hp, wp]: [usize; 2], [kh, kw]: [usize; 2]) -> Self {
        assert!(hp >= kh && wp >= kw, "kernel larger than the plane");
        let (h, w) = (hp - kh + 1, wp - kw + 1);
        // Unfold rows (r, c) for every input row r and output column c.
        let mut unfold = Vec::with_capacity(hp * w * kw);
        for r in 0..hp {
            for c in 0..w {
                unfold.extend((0..kw).map(|j| r * wp + c + j));
            }
        }
        let mut taps = Vec::with_capacity(h * w * kh);
        for r in 0..h {
            for c in 0..w {
                taps.extend((0..kh).map(|t| (r + t) * w + c));
            }
        }
        Self::new(c_in, c_out, hp * wp, [kh, kw], &unfold, &taps)
    }

    /// Output positions per channel.
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Runs the convolution.
    ///
    /// # Shapes
    /// - `x`: `[B, C_in, plane]` (any trailing shape whose product is `plane`: pass it
    ///   reshaped)
    /// - `weight`: `[C_out, C_in, kh, kw]`, `bias`: `[C_out]`
    /// - returns `[B, C_out, outputs]`
    pub fn apply(&self, x: Tensor<3>, weight: Tensor<4>, bias: Option<Tensor<1>>) -> Tensor<3> {
        let [b, ci, plane] = x.dims();
        let [co, wci, kh, kw] = weight.dims();
        assert!(
            [ci, plane, co, wci, kh, kw]
                == [
                    self.c_in, self.plane, self.c_out, self.c_in, self.kh, self.kw
                ],
            "ConvPlan: input {:?} and weight {:?} are not the plan's",
            x.dims(),
            weight.dims()
        );
        let device = x.device();
        let (m, n) = (self.rows, self.outputs);
        // Channels last, so that both gathers (and their backward scatters) move whole rows of
        // C_in or C_out values along dim 0, which Flex copies row by row.
        let xcl = x.swap_dims(1, 2).reshape([b * plane, ci]);
        let mut u = Vec::with_capacity(b * m * kw);
        for s in 0..b {
            u.extend(self.unfold.iter().map(|&p| (s * plane + p) as i64));
        }
        let u = xcl.select(0, int(u, &device)).reshape([b * m, kw * ci]);
        // wall[(j, i), (t, o)] = W[o, i, t, j].
        let wall = weight.permute([3, 1, 2, 0]).reshape([kw * ci, kh * co]);
        let z = u.matmul(wall).reshape([b * m * kh, co]);
        let mut d = Vec::with_capacity(kh * b * n);
        for t in 0..kh {
            for s in 0..b {
                d.extend((0..n).map(|q| ((s * m + self.taps[q * kh + t]) * kh + t) as i64));
            }
        }
        let mut y = z
            .select(0, int(d, &device))
            .reshape([kh, b * n * co])
            .sum_dim(0)
            .reshape([b, n, co]);
        if let Some(bias) = bias {
            y = y + bias.reshape([1, 1, co]);
        }
        y.swap_dims(1, 2)
    }
}

fn int(v: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let len = v.len();
    Tensor::from_data(TensorData::new(v, [len]), device)
}

#[cfg(test)]
mod tests {
    use burn::tensor::Distribution;
    use burn::tensor::module::conv2d;
    use burn::tensor::ops::ConvOptions;

    use super::*;

    fn max_rel_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        let scale = b.clone().abs().max().into_scalar::<f32>().max(1e-12);
        (a - b).abs().max().into_scalar::<f32>() / scale
    }

    /// Output and all three gradients against Burn's own `conv2d` on random inputs, for the
    /// kernels Graph-TERN and SSAGCN use (odd, even, 1-wide, non-square).
    #[test]
    fn a_valid_plan_is_burns_conv_forward_and_backward() {
        let device = Device::flex().autodiff();
        for (b, ci, co, kh, kw, h, w) in [
            (2, 3, 4, 7, 7, 5, 9),
            (3, 16, 16, 5, 5, 4, 11),
            (1, 2, 5, 3, 1, 8, 3),
            (2, 4, 3, 1, 3, 2, 6),
            (1, 1, 1, 1, 1, 1, 1),
        ] {
            let n = Distribution::Normal(0.0, 1.0);
            let (hp, wp) = (h + kh - 1, w + kw - 1);
            let x = Tensor::<4>::random([b, ci, hp, wp], n, &device).require_grad();
            let wt = Tensor::<4>::random([co, ci, kh, kw], n, &device).require_grad();
            let bias = Tensor::<1>::random([co], n, &device).require_grad();
            let probe = Tensor::<4>::random([b, co, h, w], n, &device);
            let plan = ConvPlan::valid(ci, co, [hp, wp], [kh, kw]);
            assert_eq!(plan.outputs(), h * w);
            let ours = plan
                .apply(
                    x.clone().reshape([b, ci, hp * wp]),
                    wt.clone(),
                    Some(bias.clone()),
                )
                .reshape([b, co, h, w]);
            let burn = conv2d(
                x.clone(),
                wt.clone(),
                Some(bias.clone()),
                ConvOptions::new([1, 1], [0, 0], [1, 1], 1),
            );
            assert!(max_rel_diff(ours.clone(), burn.clone()) < 1e-5);
            let g1 = (ours * probe.clone()).sum().backward();
            let g2 = (burn * probe).sum().backward();
            let dx = max_rel_diff(x.grad(&g1).expect("dx"), x.grad(&g2).expect("dx"));
            let dw = max_rel_diff(wt.grad(&g1).expect("dw"), wt.grad(&g2).expect("dw"));
            let db = max_rel_diff(bias.grad(&g1).expect("db"), bias.grad(&g2).expect("db"));
            assert!(
                dx < 1e-5 && dw < 1e-5 && db < 1e-5,
                "kernel {kh}x{kw}: dx {dx}, dW {dw}, db {db}"
            );
        }
    }

    /// A hand-computed case of the general maps: a 1-D "conv" whose unfold reads the plane
    /// backwards and whose outputs sum two unfold rows.
    #[test]
    fn the_index_maps_mean_what_the_doc_says() {
        let device = Device::flex();
        // plane [1, 2, 3], kw = 2: U = [[2, 1], [1, 0]] -> rows (3, 2) and (2, 1).
        // kh = 2: output 0 reads rows (0, 1), output 1 rows (1, 1).
        let plan = ConvPlan::new(1, 1, 3, [2, 2], &[2, 1, 1, 0], &[0, 1, 1, 1]);
        let x = Tensor::<3>::from_data([[[1.0f32, 2.0, 3.0]]], &device);
        // W[0, 0, t, j] = [[1, 10], [100, 1000]]
        let w = Tensor::<4>::from_data([[[[1.0f32, 10.0], [100.0, 1000.0]]]], &device);
        let y = plan.apply(x, w, Some(Tensor::from_data([0.5f32], &device)));
        // output 0: t=0 row 0 (3, 2): 3 + 20; t=1 row 1 (2, 1): 200 + 1000; + 0.5
        // output 1: t=0 row 1: 2 + 10; t=1 row 1: 200 + 1000; + 0.5
        let got: Vec<f32> = y.into_data().try_to_vec::<f32>().expect("f32");
        assert_eq!(got, vec![1223.5, 1212.5]);
    }
}
