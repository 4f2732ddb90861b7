//! The residual decomposed decoder ("RES", `num_decompose = 2` blocks).
//!
//! Upstream: `model/GroupNet_nba.py` (`DecomposeBlock`, `Decoder`). Spec: `groupnet.md` §2.5,
//! §2.6.

use burn::nn::{Initializer, Linear};
use burn::prelude::*;
use burn::tensor::activation::{relu, sigmoid};

use super::mlp::{Mlp, MlpConfig, linear_zero_bias};
use crate::common::linear::linear_rows;

/// Conv1d output channels (`channel_out = 32`).
pub const CONV_CHANNELS: usize = 32;
/// GRU hidden width (`dim_embedding_key = 96`).
pub const GRU_HIDDEN: usize = 96;
/// Conv1d kernel (`dim_kernel = 3`, stride 1, padding 1).
pub const CONV_KERNEL: usize = 3;

/// Kaiming-normal with PyTorch's defaults (`fan_in`, gain √2 for `leaky_relu(a=0)`).
fn kaiming_normal() -> Initializer {
    Initializer::KaimingNormal {
        gain: 2f64.sqrt(),
        fan_out_only: false,
    }
}

/// Configuration of [`DecomposeBlock`].
#[derive(Config, Debug)]
pub struct DecomposeBlockConfig {
    /// Past steps `T_p` (5).
    pub past_len: usize,
    /// Future steps `T_f` (10).
    pub future_len: usize,
    /// Width of the conditioning vector `c = concat(past_feature, z)` (288).
    pub cond_dim: usize,
}

/// A single-layer GRU in PyTorch's layout: one input and one hidden affine map for the three
/// gates stacked `[r; z; n]` (`weight_ih_l0`, `weight_hh_l0`, `bias_ih_l0`, `bias_hh_l0`),
/// `n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))`, `h' = (1 − z) ⊙ n + z ⊙ h`.
#[derive(Module, Debug)]
pub struct StackedGru {
    /// Input → gates, `[d_in, 3·H]` (Burn layout of `weight_ih_l0`).
    pub ih: Linear,
    /// Hidden → gates, `[H, 3·H]`.
    pub hh: Linear,
}

impl StackedGru {
    fn new(d_in: usize, d_hidden: usize, device: &Device) -> Self {
        Self {
            ih: linear_zero_bias(d_in, 3 * d_hidden, kaiming_normal(), device),
            hh: linear_zero_bias(d_hidden, 3 * d_hidden, kaiming_normal(), device),
        }
    }

    /// Runs the sequence from a zero state and returns the last hidden state.
    ///
    /// Each gate has its own slice of the stacked weights, taken once, and each step reads
    /// its own time slice of the narrow input: slicing the wide gate activations instead
    /// (`[R, 3H]` per step) makes every slice's backward zero-fill and copy a full-size
    /// buffer, 7 of them per step.
    ///
    /// # Shapes
    /// - `x`: `[R, T, d_in]` → `[R, H]`
    pub fn last_state(&self, x: Tensor<3>) -> Tensor<2> {
        let [r, t, d_in] = x.dims();
        let h3 = self.hh.weight.dims()[1];
        let hd = h3 / 3;
        let gate = |l: &Linear, g: usize| {
            let w = l.weight.val().narrow(1, g * hd, hd);
            let b = l
                .bias
                .as_ref()
                .map(|b| b.val().narrow(0, g * hd, hd).unsqueeze_dim(0));
            (w, b)
        };
        let affine = |x: Tensor<2>, (w, b): &(Tensor<2>, Option<Tensor<2>>)| {
            let y = x.matmul(w.clone());
            match b {
                Some(b) => y + b.clone(),
                None => y,
            }
        };
        let (ir, iz, inn) = (gate(&self.ih, 0), gate(&self.ih, 1), gate(&self.ih, 2));
        let (hr, hz, hn) = (gate(&self.hh, 0), gate(&self.hh, 1), gate(&self.hh, 2));
        // Time-major, so that a step is a contiguous block of rows.
        let xs = x.swap_dims(0, 1).reshape([t * r, d_in]);
        let mut h = Tensor::<2>::zeros([r, hd], &xs.device());
        for step in 0..t {
            let x_t = xs.clone().narrow(0, step * r, r);
            let reset = sigmoid(affine(x_t.clone(), &ir) + affine(h.clone(), &hr));
            let update = sigmoid(affine(x_t.clone(), &iz) + affine(h.clone(), &hz));
            let n = tanh_via_sigmoid(affine(x_t, &inn) + reset * affine(h.clone(), &hn));
            h = n.clone() + update * (h - n);
        }
        h
    }
}

/// `tanh(x) = 2·σ(2x) − 1`. Flex evaluates both with scalar libm calls, and `tanhf` (through
/// `expm1f`) costs ~4× a sigmoid per element. GroupNet's B step with the candidate gate in
/// this form: 0.95× of the mean in 8 alternating processes of `bench --only groupnet
/// --groupnet-rounds 5` (within this machine's spread; `results/benches/ports-vs-originals.md`).
/// The cancellation near 0 costs at most ~1e-7 absolute, below f32's rounding of the gate's
/// inputs.
///
/// # Shapes
/// - `x`: any; returns the same
fn tanh_via_sigmoid<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    sigmoid(x.mul_scalar(2.0)).mul_scalar(2.0).sub_scalar(1.0)
}

/// One decompose block: `d = x_true − x̂_prev` → Conv1d(2→32, k 3, pad 1) + ReLU → GRU(32→96)
/// → `e = concat(c, h)` → `x̂` (past) and `ŷ` (future offsets).
#[derive(Module, Debug)]
pub struct DecomposeBlock {
    /// `conv_past` as a Linear over the 3-step window: input index `channel·3 + tap`, i.e. the
    /// PyTorch weight `[32, 2, 3]` flattened to `[32, 6]` (and transposed to Burn's layout).
    pub conv_past: Linear,
    /// `encoder_past`.
    pub encoder_past: StackedGru,
    /// `decoder_x`: 384 → 512 → 256 → 2·T_p.
    pub decoder_x: Mlp,
    /// `decoder_y`: 384 → 512 → 256 → 2·T_f.
    pub decoder_y: Mlp,
    #[module(skip)]
    past_len: usize,
    #[module(skip)]
    future_len: usize,
}

impl DecomposeBlockConfig {
    /// Builds the block: Kaiming-normal conv and GRU weights with zero biases, PyTorch-default
    /// MLPs.
    pub fn init(&self, device: &Device) -> DecomposeBlock {
        let d = self.cond_dim + GRU_HIDDEN;
        DecomposeBlock {
            conv_past: linear_zero_bias(2 * CONV_KERNEL, CONV_CHANNELS, kaiming_normal(), device),
            encoder_past: StackedGru::new(CONV_CHANNELS, GRU_HIDDEN, device),
            decoder_x: MlpConfig::new(d, vec![512, 256], 2 * self.past_len).init(device),
            decoder_y: MlpConfig::new(d, vec![512, 256], 2 * self.future_len).init(device),
            past_len: self.past_len,
            future_len: self.future_len,
        }
    }
}

/// Repeats each agent's row `s` times (agent-major: row `a·s + j`).
pub(super) fn repeat_rows(x: Tensor<2>, s: usize) -> Tensor<2> {
    if s == 1 {
        return x;
    }
    let [a, d] = x.dims();
    x.unsqueeze_dim::<3>(1).repeat_dim(1, s).reshape([a * s, d])
}

/// [`repeat_rows`] for `[A, T, 2]` tensors.
pub(super) fn repeat_rows3(x: Tensor<3>, s: usize) -> Tensor<3> {
    if s == 1 {
        return x;
    }
    let [a, t, c] = x.dims();
    x.unsqueeze_dim::<4>(1)
        .repeat_dim(1, s)
        .reshape([a * s, t, c])
}

/// The first layer of a decoder MLP on `e = concat(past_feature, z, h)`, with every part that
/// is the same for an agent's `s` rows projected once per agent and repeated: `W_pf·pf`
/// always, and `W_h·h` too when the GRU state is per agent (the first block, whose `d` is the
/// agent's own past). The same affine map with another summation order, without `s` copies of
/// the shared products.
///
/// # Shapes
/// - `pf`: `[A, D_pf]`; `z`: `[A·s, Z]` agent-major; `h`: `[A, H]` or `[A·s, H]`
/// - returns `[A·s, out]`
fn first_layer(mlp: &Mlp, pf: Tensor<2>, z: Tensor<2>, h: Tensor<2>, s: usize) -> Tensor<2> {
    let first = &mlp.layers[0];
    let w = first.weight.val();
    let [d_in, out] = w.dims();
    let (a, dz, dh) = (pf.dims()[0], z.dims()[1], h.dims()[1]);
    let d_pf = d_in - dz - dh;
    let part = |from: usize, to: usize| w.clone().slice([from..to, 0..out]);
    let mut agent = pf.matmul(part(0, d_pf));
    let h_per_agent = h.dims()[0] == a;
    if h_per_agent {
        agent = agent + h.clone().matmul(part(d_pf + dz, d_in));
    }
    let mut x = repeat_rows(agent, s) + z.matmul(part(d_pf, d_pf + dz));
    if !h_per_agent {
        x = x + h.matmul(part(d_pf + dz, d_in));
    }
    if let Some(b) = &first.bias {
        x = x + b.val().unsqueeze_dim::<2>(0);
    }
    x
}

impl DecomposeBlock {
    /// `d = x_true − x̂_prev` has one row per decoded row (`R = A·s`), or one per agent when
    /// it is the same for an agent's `s` rows (the first block, whose `x̂_prev` is 0): the
    /// convolution and the GRU then run on `A` rows, and so does the state's product in the
    /// MLPs' first layers, which is repeated ([`first_layer`]): the same values as on `A·s`
    /// rows at a twentieth of the work for GroupNet's 20 samples. The
    /// reconstruction `x̂` (the `decoder_x` MLP) is built only when `past`: the last block's
    /// is read by `L_rec` alone, so sampling skips it.
    ///
    /// # Shapes
    /// - `d`: `[R, T_p, 2]` or `[A, T_p, 2]`, agent-major; `past_feature`: `[A, D]` (one row
    ///   per agent); `z`: `[R, Z]` with `R = A·s`
    /// - returns `(x̂ [R, T_p, 2] when past, ŷ [R, T_f, 2])`; the conditioning vector is
    ///   `c = concat(past_feature, z)` and the MLPs read `concat(c, h_gru)`.
    pub fn forward(
        &self,
        d: Tensor<3>,
        past_feature: Tensor<2>,
        z: Tensor<2>,
        s: usize,
        past: bool,
    ) -> (Option<Tensor<3>>, Tensor<3>) {
        let [rd, t, _] = d.dims();
        let r = z.dims()[0];
        // Zero padding of one step on each side, then the 3-step windows.
        let zero = Tensor::<3>::zeros([rd, 1, 2], &d.device());
        let padded = Tensor::cat(vec![zero.clone(), d, zero], 1); // [R, T+2, 2]
        let taps: Vec<Tensor<3>> = (0..CONV_KERNEL)
            .map(|k| padded.clone().slice([0..rd, k..k + t, 0..2]))
            .collect();
        let windows = Tensor::stack::<4>(taps, 3).reshape([rd, t, 2 * CONV_KERNEL]); // c·3 + k
        let embed = relu(linear_rows(&self.conv_past, windows)); // [R, T, 32]
        // [R, 96], or [A, 96] when `d` is per agent: `first_layer` repeats its projection.
        let state = self.encoder_past.last_state(embed);
        assert!(
            rd == r || rd * s == r,
            "d has one row per agent or one per decoded row"
        );
        let mlp = |m: &Mlp, out: usize| {
            let h = first_layer(m, past_feature.clone(), z.clone(), state.clone(), s);
            m.forward_after_first(h).reshape([r, out, 2])
        };
        let xh = past.then(|| mlp(&self.decoder_x, self.past_len));
        let yh = mlp(&self.decoder_y, self.future_len);
        (xh, yh)
    }
}

/// Configuration of [`Decoder`].
#[derive(Config, Debug)]
pub struct DecoderConfig {
    /// Past steps.
    #[config(default = 5)]
    pub past_len: usize,
    /// Future steps.
    #[config(default = 10)]
    pub future_len: usize,
    /// `(2 + scales)·H + zdim` (288).
    #[config(default = 288)]
    pub cond_dim: usize,
    /// Blocks (`num_decompose`).
    #[config(default = 2)]
    pub blocks: usize,
}

/// The chained blocks: reconstruction `Σ x̂_i`, prediction `Σ ŷ_i + anchor`.
#[derive(Module, Debug)]
pub struct Decoder {
    /// `decompose.<i>`.
    pub decompose: Vec<DecomposeBlock>,
}

impl DecoderConfig {
    /// Builds the decoder.
    pub fn init(&self, device: &Device) -> Decoder {
        let block = DecomposeBlockConfig::new(self.past_len, self.future_len, self.cond_dim);
        Decoder {
            decompose: (0..self.blocks).map(|_| block.init(device)).collect(),
        }
    }
}

impl Decoder {
    /// Decodes `s` rows per agent, with the reconstruction only when `rec`; without it the
    /// last block skips its `decoder_x` MLP, whose output nothing else reads (sampling: the
    /// diversity term and inference).
    ///
    /// # Shapes
    /// - `past_feature`: `[A, D]`; `z`: `[A·s, Z]` agent-major (the conditioning vector of row
    ///   `a·s + j` is `concat(past_feature[a], z[a·s + j])`); `x_true`: `[A, T_p, 2]` (the
    ///   absolute observed past, one row per agent); `anchor`: `[A·s, 1, 2]`
    /// - returns `(prediction [A·s, T_f, 2] absolute, reconstruction [A·s, T_p, 2] when rec)`
    pub fn forward(
        &self,
        past_feature: Tensor<2>,
        z: Tensor<2>,
        s: usize,
        x_true: Tensor<3>,
        anchor: Tensor<3>,
        rec: bool,
    ) -> (Tensor<3>, Option<Tensor<3>>) {
        // The first block's `x̂_prev` is 0, so its `d` is each agent's own past (one row per
        // agent); the later blocks' differ per sample.
        let rows = repeat_rows3(x_true.clone(), s);
        let last = self.decompose.len().saturating_sub(1);
        let mut x_hat: Option<Tensor<3>> = None;
        let mut pred: Option<Tensor<3>> = None;
        let mut sum: Option<Tensor<3>> = None;
        for (i, block) in self.decompose.iter().enumerate() {
            let d = match x_hat {
                None => x_true.clone(),
                Some(x_hat) => rows.clone() - x_hat,
            };
            let (xh, yh) = block.forward(d, past_feature.clone(), z.clone(), s, rec || i < last);
            pred = Some(match pred {
                None => yh,
                Some(p) => p + yh,
            });
            if rec && let Some(xh) = &xh {
                sum = Some(match sum {
                    None => xh.clone(),
                    Some(r) => r + xh.clone(),
                });
            }
            x_hat = xh;
        }
        let pred = pred.expect("at least one block");
        (pred + anchor, sum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A block fed one row of `d` per agent gives what it gives fed that row repeated for each
    /// of the agent's samples, in its outputs and in its weights' gradients.
    #[test]
    fn a_shared_past_difference_runs_once_per_agent() {
        let device = Device::flex().autodiff();
        device.seed(3);
        let block = DecomposeBlockConfig::new(5, 10, 288).init(&device);
        let (a, s) = (3, 4);
        let d = Tensor::<3>::random([a, 5, 2], burn::tensor::Distribution::Default, &device);
        let pf = Tensor::<2>::random([a, 256], burn::tensor::Distribution::Default, &device);
        let z = Tensor::<2>::random([a * s, 32], burn::tensor::Distribution::Default, &device);
        let run = |d: Tensor<3>| {
            let (xh, yh) = block.forward(d, pf.clone(), z.clone(), s, true);
            let xh = xh.unwrap();
            let loss = xh.clone().sum() + yh.clone().powi_scalar(2).sum();
            let g = loss.backward();
            let flat2 = |w: Tensor<2>| w.into_data().iter::<f32>().collect::<Vec<_>>();
            // The GRU's weights, and the MLPs' first layers, which read the state per agent.
            let mut grads = flat2(block.encoder_past.hh.weight.val().grad(&g).unwrap());
            for m in [&block.decoder_x, &block.decoder_y] {
                grads.extend(flat2(m.layers[0].weight.val().grad(&g).unwrap()));
            }
            let flat = |t: Tensor<3>| t.into_data().iter::<f32>().collect::<Vec<_>>();
            (flat(xh), flat(yh), grads)
        };
        let once = run(d.clone());
        let each = run(repeat_rows3(d, s));
        let close = |x: &[f32], y: &[f32]| {
            assert_eq!(x.len(), y.len());
            let scale = y.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-12);
            let diff = x.iter().zip(y).fold(0f32, |m, (p, q)| m.max((p - q).abs()));
            assert!(diff <= 1e-5 * scale, "max diff {diff} of scale {scale}");
        };
        close(&once.0, &each.0);
        close(&once.1, &each.1);
        close(&once.2, &each.2);
    }

    /// Against Burn's `tanh` over the range a GRU gate sees and beyond, and exact at the
    /// saturated ends.
    #[test]
    fn tanh_via_sigmoid_is_tanh() {
        let d = Device::flex();
        let xs: Vec<f32> = (0..=4800).map(|i| -12.0 + i as f32 * 0.005).collect();
        let x = Tensor::<1>::from_floats(xs.as_slice(), &d);
        let want = burn::tensor::activation::tanh(x.clone());
        let diff = (tanh_via_sigmoid(x) - want)
            .abs()
            .max()
            .into_scalar::<f32>();
        assert!(diff < 3e-7, "max |diff| {diff}");
        let ends = tanh_via_sigmoid(Tensor::<1>::from_floats([-60.0, 60.0], &d));
        assert_eq!(
            ends.into_data().try_into_vec::<f32>().unwrap(),
            vec![-1.0, 1.0]
        );
    }
}
