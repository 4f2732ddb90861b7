//! Graph-TERN's building blocks: the multi-relational ST-GCN block (`st_mrgcn`) and the
//! pedestrian-plane CNN block shared by the control-point CNN (`epcnn`) and the refinement
//! CNN (`trcnn`), all from `graphtern/stmrgcn.py`.
//!
//! Field names follow the checkpoint's module tree so that loading needs only a few renames
//! ([`super::weights`]).

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{PRelu, PReluConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;

use super::adjacency::{GroupAdjacency, RELATIONS, propagate};
use super::draws::Draws;
use super::layout::Layout;

/// Configuration of [`StMrgcn`].
#[derive(Config, Debug)]
pub struct StMrgcnConfig {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Temporal kernel of the TCN (odd).
    #[config(default = 3)]
    pub kernel: usize,
    /// Number of relations of the graph.
    #[config(default = 4)]
    pub relations: usize,
}

/// Multi-relational ST-GCN block: `tcn(gcn(x, A)) + res(x)`, no final activation (the
/// original's `use_mdn=True`).
///
/// `gcn`: a 1×1 conv to `out·R` channels, then `y = Σ_r Â_r X_r` per frame; `tcn`: PReLU, then
/// a `(kernel, 1)` conv over time with zero padding. `prelu` is the block's own activation,
/// unused with `use_mdn=True` but part of the checkpoint (and of the 48,572 parameters).
#[derive(Module, Debug)]
pub struct StMrgcn {
    /// The relation-expanding 1×1 conv (`gcn.conv`).
    pub gcn: MrGcn,
    /// `tcn.0`.
    pub tcn_act: PRelu,
    /// `tcn.1`.
    pub tcn_conv: Conv2d,
    /// `residual.0`, a 1×1 conv (both blocks map 2 → 16 channels, so it always exists).
    pub residual: Option<Conv2d>,
    /// Unused (see the type's documentation).
    pub prelu: PRelu,
}

/// The 1×1 conv of the graph convolution (`MultiRelationalGCN`).
#[derive(Module, Debug)]
pub struct MrGcn {
    /// `in → out·R`, 1×1.
    pub conv: Conv2d,
    /// `R`.
    pub relations: usize,
    /// `out`.
    pub out_channels: usize,
}

impl StMrgcnConfig {
    /// Builds the block with PyTorch's default initialisation.
    pub fn init(&self, device: &Device) -> StMrgcn {
        assert!(
            self.kernel % 2 == 1,
            "st_mrgcn: the temporal kernel must be odd"
        );
        let pad = (self.kernel - 1) / 2;
        StMrgcn {
            gcn: MrGcn {
                conv: Conv2dConfig::new(
                    [self.in_channels, self.out_channels * self.relations],
                    [1, 1],
                )
                .init(device),
                relations: self.relations,
                out_channels: self.out_channels,
            },
            tcn_act: PReluConfig::new().init(device),
            tcn_conv: Conv2dConfig::new([self.out_channels, self.out_channels], [self.kernel, 1])
                .with_padding(PaddingConfig2d::Explicit(pad, 0, pad, 0))
                .init(device),
            residual: (self.in_channels != self.out_channels).then(|| {
                Conv2dConfig::new([self.in_channels, self.out_channels], [1, 1]).init(device)
            }),
            prelu: PReluConfig::new().init(device),
        }
    }
}

impl StMrgcn {
    /// The block on a sequence of time segments, each with its own input frames and graph
    /// (the refinement's 8 observed frames, shared by all samples, and 12 predicted ones).
    /// The inputs are data: no gradient flows to them (as in Graph-TERN, where both GCNs read
    /// displacements). DropEdge is drawn per segment, group, sample, frame, relation and pair.
    ///
    /// # Shapes
    /// - `segments`: `(x, graph)` with `x` `[1 or B, C_in, T_s, P]` and the graph's frames
    ///   `T_s`; the segments' frames add up to `T`
    /// - returns `[B, C_out, T, P]` with `B = batch`
    pub fn forward<R: Draws>(
        &self,
        segments: &[(Tensor<4>, &GroupAdjacency)],
        drop_edge_keep: Option<f64>,
        batch: usize,
        layout: &Layout,
        draws: &mut R,
    ) -> Tensor<4> {
        let mut qs = Vec::with_capacity(segments.len());
        let mut res = Vec::with_capacity(segments.len());
        for (x, adj) in segments {
            let x = x.clone().detach();
            let q = propagate(adj, x.clone(), drop_edge_keep, batch, layout, draws);
            qs.push(to_batch(q, batch));
            let r = match &self.residual {
                Some(conv) => conv.forward(x),
                None => x,
            };
            res.push(to_batch(r, batch));
        }
        let y = self.gcn.forward(Tensor::cat(qs, 2));
        self.tcn_conv.forward(self.tcn_act.forward(y)) + Tensor::cat(res, 2)
    }
}

/// Broadcasts a batch-1 tensor to `batch`.
fn to_batch(x: Tensor<4>, batch: usize) -> Tensor<4> {
    let [b, c, t, p] = x.dims();
    if b == batch {
        x
    } else {
        x.expand([batch, c, t, p])
    }
}

impl MrGcn {
    /// `y[b,c,t,w] = Σ_r Σ_v Â[b,r,t,w,v] · conv(x)[b,r,c,t,v]`, per window, from the graph
    /// half `q = Â_r [x; 1]` of [`propagate`]: since the 1×1 convolution is linear,
    /// `Σ_r Â_r (W_r x + b_r) = Σ_r (W_r, b_r) · q_r`, one 1×1 convolution of `q` by the weight
    /// and bias of `conv` arranged as `[C_out, R·(C_in + 1)]`.
    ///
    /// # Shapes
    /// - `q`: `[B, R·(C_in+1), T, P]`
    /// - returns `[B, C_out, T, P]`
    pub fn forward(&self, q: Tensor<4>) -> Tensor<4> {
        let w = self.conv.weight.val(); // [R·C, C_in, 1, 1]
        let [_, cin, _, _] = w.dims();
        let (r, c) = (self.relations, self.out_channels);
        debug_assert_eq!(r, RELATIONS);
        let w = w.reshape([r, c, cin]);
        let b = match &self.conv.bias {
            Some(b) => b.val().reshape([r, c, 1]),
            None => Tensor::zeros([r, c, 1], &w.device()),
        };
        let wk = Tensor::cat(vec![w, b], 2)
            .permute([1, 0, 2])
            .reshape([c, r * (cin + 1), 1, 1]);
        conv2d(q, wk, None, ConvOptions::new([1, 1], [0, 0], [1, 1], 1))
    }
}

/// Configuration of [`PedCnn`], the `epcnn`/`trcnn` block.
#[derive(Config, Debug)]
pub struct PedCnnConfig {
    /// Frames in (`obs_seq_len` / `total_seq_len`).
    pub t_in: usize,
    /// Frames out (`pred_seq_len`).
    pub t_out: usize,
    /// Channels in.
    pub c_in: usize,
    /// Channels out.
    pub c_out: usize,
    /// Kernel of the time-as-channel conv over the (channel, pedestrian) plane (`c_ksize`).
    #[config(default = 3)]
    pub plane_kernel: usize,
    /// Kernel of the channel conv over the (time, pedestrian) plane (`t_ksize`).
    #[config(default = 3)]
    pub time_kernel: usize,
}

/// `epcnn` / `trcnn`: a time-as-channel conv over the (C, N) plane, PReLU, a channel conv over
/// the (T, N) plane, PReLU, plus a residual. Both convs are square with replicate padding; on
/// the pedestrian axis it is reproduced per window by [`replicate_conv`].
///
/// Residual: identity when the shapes agree, otherwise a conv `C_in → C_out` with kernel
/// `(T_in − T_out + 1, 1)` in NCTV. That covers both uses in the checkpoints: the last `epcnn`
/// (`rescconv`, 1×1, 16 → 15) and the last `trcnn` (`resconv`, 9×1, 20 → 12 frames).
/// The original's other `epcnn` residual kinds (a 1×1 conv over time) are never built.
#[derive(Module, Debug)]
pub struct PedCnn {
    /// `tpcns.0.0`: `T_in → T_out` channels, over (C, N).
    pub t_conv: Conv2d,
    /// `tpcns.0.1`.
    pub t_act: PRelu,
    /// `cpcns.0.0`: `C_in → C_out` channels, over (T, N).
    pub c_conv: Conv2d,
    /// `cpcns.0.1`.
    pub c_act: PRelu,
    /// `rescconv.0` / `resconv.0`.
    pub res_conv: Option<Conv2d>,
}

impl PedCnnConfig {
    /// Builds the block with PyTorch's default initialisation.
    pub fn init(&self, device: &Device) -> PedCnn {
        assert!(
            self.plane_kernel % 2 == 1 && self.time_kernel % 2 == 1,
            "odd kernels only"
        );
        let identity = self.t_in == self.t_out && self.c_in == self.c_out;
        assert!(
            identity || self.t_in >= self.t_out,
            "PedCnn: a residual that grows time is not part of Graph-TERN"
        );
        PedCnn {
            t_conv: Conv2dConfig::new([self.t_in, self.t_out], [self.plane_kernel; 2]).init(device),
            t_act: PReluConfig::new().init(device),
            c_conv: Conv2dConfig::new([self.c_in, self.c_out], [self.time_kernel; 2]).init(device),
            c_act: PReluConfig::new().init(device),
            res_conv: (!identity).then(|| {
                Conv2dConfig::new([self.c_in, self.c_out], [self.t_in - self.t_out + 1, 1])
                    .init(device)
            }),
        }
    }
}

impl PedCnn {
    /// # Shapes
    /// - `x`: `[B, T_in, C_in, P]` (NTCV, packed pedestrians)
    /// - returns `[B, T_out, C_out, P]`
    pub fn forward(&self, x: Tensor<4>, layout: &Layout) -> Tensor<4> {
        let res = match &self.res_conv {
            Some(conv) => conv.forward(x.clone().swap_dims(1, 2)).swap_dims(1, 2),
            None => x.clone(),
        };
        let y = self.t_act.forward(replicate_conv(&self.t_conv, x, layout));
        let y = y.swap_dims(1, 2);
        let y = self.c_act.forward(replicate_conv(&self.c_conv, y, layout));
        y.swap_dims(1, 2) + res
    }
}

/// A `kh×kw` conv with replicate padding `kh/2`, `kw/2` on both spatial axes: axis 2 is padded
/// by repeating its edge rows, axis 3 (pedestrians) per window.
///
/// Lowered to one gather, one matmul over the positions and one gather
/// ([`Layout::replicate_conv_plan`], [`crate::common::conv::ConvPlan`]): the unfold reads every
/// pedestrian's neighbours inside its own window with the window's edges repeated, which is
/// exactly a replicate-padded cross-correlation per window, with no padded copy of the plane.
/// (Flex's own conv over a padded copy ran this at 37 GFLOP/s forward where a matmul runs at
/// 170: its gemm has the 16 output channels as its rows.)
///
/// # Shapes
/// - `x`: `[B, C_in, H, P]`
/// - returns `[B, C_out, H, P]`
pub fn replicate_conv(conv: &Conv2d, x: Tensor<4>, layout: &Layout) -> Tensor<4> {
    let [kh, kw] = conv.kernel_size;
    let [b, ci, rows, p] = x.dims();
    let [co, ..] = conv.weight.dims();
    let plan = layout.replicate_conv_plan(rows, ci, co, [kh, kw]);
    plan.apply(
        x.reshape([b, ci, rows * p]),
        conv.weight.val(),
        conv.bias.as_ref().map(|b| b.val()),
    )
    .reshape([b, co, rows, p])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph_tern::draws::{Draws, HostDraws};

    /// Reference: pad one window explicitly by repeating its edges (PyTorch's
    /// `padding_mode='replicate'`), then a valid convolution.
    fn reference(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
        let [kh, kw] = conv.kernel_size;
        let clamp = |len: usize, h: usize| -> Tensor<1, Int> {
            let v: Vec<i64> = (0..len + 2 * h)
                .map(|i| i.saturating_sub(h).min(len - 1) as i64)
                .collect();
            Tensor::from_data(TensorData::new(v, [len + 2 * h]), &x.device())
        };
        let [_, _, rows, cols] = x.dims();
        let x = x
            .clone()
            .select(2, clamp(rows, kh / 2))
            .select(3, clamp(cols, kw / 2));
        conv.forward(x)
    }

    #[test]
    fn replicate_conv_has_the_gradient_of_explicit_replicate_padding() {
        let device = Device::flex().autodiff();
        let mut d = HostDraws::new(8);
        let conv = Conv2dConfig::new([3, 2], [5, 5]).init(&device);
        let layout = Layout::new(&[2, 4, 1, 4], 4, &device);
        let x = d.normal([2, 3, 6, layout.total()], &device).require_grad();
        let weights = d.normal([2, 2, 6, layout.total()], &device);
        let got = (replicate_conv(&conv, x.clone(), &layout) * weights.clone()).sum();
        let g_got = got.backward();
        let mut want = Vec::new();
        for (&n, &off) in layout.counts().iter().zip(layout.offsets()) {
            let y = reference(&conv, x.clone().narrow(3, off, n));
            want.push((y * weights.clone().narrow(3, off, n)).sum());
        }
        let g_want = Tensor::cat(want, 0).sum().backward();
        let gx = (x.grad(&g_got).unwrap() - x.grad(&g_want).unwrap())
            .abs()
            .max()
            .into_scalar::<f32>();
        let w = conv.weight.val();
        let gw = (w.grad(&g_got).unwrap() - w.grad(&g_want).unwrap())
            .abs()
            .max()
            .into_scalar::<f32>();
        assert!(gx < 1e-4 && gw < 1e-4, "input grad {gx}, weight grad {gw}");
    }

    #[test]
    fn replicate_conv_matches_explicit_replicate_padding_per_window() {
        let device = Device::flex();
        let mut d = HostDraws::new(4);
        for k in [3, 5, 7] {
            let conv = Conv2dConfig::new([3, 4], [k, k]).init(&device);
            // Windows of 1, 2 and 6 pedestrians side by side; each must see only itself.
            let layout = Layout::new(&[2, 6, 1], 6, &device);
            let x = d.normal([2, 3, 5, layout.total()], &device);
            let got = replicate_conv(&conv, x.clone(), &layout);
            for (i, (&n, &off)) in layout.counts().iter().zip(layout.offsets()).enumerate() {
                let want = reference(&conv, x.clone().narrow(3, off, n));
                let diff = (got.clone().narrow(3, off, n) - want)
                    .abs()
                    .max()
                    .into_scalar::<f32>();
                assert!(diff < 1e-5, "k {k}, window {i}: {diff}");
            }
        }
    }
}
