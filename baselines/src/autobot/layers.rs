//! The forward passes of Burn's post-LN transformer layers, as `TransformerEncoderLayer`,
//! `TransformerDecoderLayer` and `MultiHeadAttention` compute them (same parameters, same
//! order of operations), with every linear map applied to a 2-D
//! `[tokens, d]` view.
//!
//! Why: see [`linear_rows`]; AutoBot's decoder has 2,304 rows of 12 tokens per batch of 64
//! scenes (`results/benches/autobot-step-2026-12-17.md`).
//!
//! The one difference is where dropout masks come from ([`dropout`]): same distribution, not
//! the same draws as Burn's `Dropout`.

use burn::nn::Dropout;
use burn::nn::attention::MultiHeadAttention;
use burn::nn::transformer::{
    PositionWiseFeedForward, TransformerDecoder, TransformerDecoderLayer, TransformerEncoder,
    TransformerEncoderLayer,
};
use burn::prelude::*;
use burn::tensor::TensorData;
use burn::tensor::activation::{quiet_softmax, softmax};

pub use crate::common::linear::linear_rows;

/// Inverted dropout with `Dropout::forward`'s semantics: in training on an autodiff device each
/// element is kept with probability `1 − p` and scaled by `1 / (1 − p)`; otherwise the input is
/// returned. The mask comes from a ChaCha12 generator (rand's `StdRng`) seeded by one draw of
/// the device's stream, so `Device::seed` still fixes every mask.
///
/// Why not `Dropout::forward`: Burn samples each mask element through its generic
/// distribution sampler, which took 12–15 % of an AutoBot training step on Flex; one integer
/// comparison per element is far cheaper. The mask is filled in chunks on Rayon's pool, each
/// chunk from its own word position of the one stream, so it is the sequential fill's mask
/// bit for bit on any number of threads (`mask_matches_a_sequential_fill`); filled on one
/// thread it was 17 % of a step's profile samples.
///
/// # Shapes
/// - `x`: any; returns the same
pub fn dropout<const D: usize>(drop: &Dropout, x: Tensor<D>) -> Tensor<D> {
    let device = x.device();
    if !dropout_applies(drop, &device) {
        return x;
    }
    let seed = sswnp::draw::device_seed(&device);
    let shape = x.shape();
    let mask = keep_mask(seed, shape.num_elements(), 1.0 - drop.prob);
    x * Tensor::<D>::from_data(TensorData::new(mask, shape), &device)
}

/// `n` inverted-dropout factors (`1 / keep` with probability `keep`, else 0) from the ChaCha12
/// stream of `StdRng::seed_from_u64(seed)`: element `i` is decided by the stream's word `i`.
fn keep_mask(seed: u64, n: usize, keep: f64) -> Vec<f32> {
    // P(u32 < threshold) = keep, to 2^-32: the full word, not `uniform_values`' 24 bits, so
    // the masks of every AutoBot run trained before stay what they were.
    let threshold = (keep * 4_294_967_296.0) as u64;
    let scale = (1.0 / keep) as f32;
    sswnp::draw::map_words(
        seed,
        n,
        move |w| {
            if u64::from(w) < threshold { scale } else { 0.0 }
        },
    )
}

/// The feed-forward block (`PositionWiseFeedForward::forward`) on the token view.
///
/// # Shapes
/// - `x`: `[batch, seq, d]`; returns `[batch, seq, d]`
fn feed_forward(pwff: &PositionWiseFeedForward, x: Tensor<3>) -> Tensor<3> {
    let [b, s, d] = x.dims();
    let h = pwff.linear_inner.forward(x.reshape([b * s, d]));
    let h = dropout(&pwff.dropout, pwff.activation.forward(h));
    pwff.linear_outer.forward(h).reshape([b, s, d])
}

/// `MultiHeadAttention::forward(..).context` with the projections on the token view.
///
/// # Shapes
/// - `query`: `[batch, seq_q, d]`
/// - `memory`: `[batch, seq_k, d]` (keys and values; the query itself for self-attention)
/// - `mask_pad`: `[batch, seq_k]`, `true` = ignore this key
/// - `mask_attn`: `[batch, seq_q, seq_k]`, `true` = ignore
/// - returns `[batch, seq_q, d]`
pub fn attention(
    mha: &MultiHeadAttention,
    query: Tensor<3>,
    memory: Tensor<3>,
    mask_pad: Option<Tensor<2, Bool>>,
    mask_attn: Option<Tensor<3, Bool>>,
) -> Tensor<3> {
    let (k, v) = Memory::Rows(memory).keys_values(mha);
    attend(mha, query, k, v, mask_pad, mask_attn)
}

/// The keys and values a decoder layer attends to.
#[derive(Clone, Debug)]
pub enum Memory {
    /// One memory sequence per query row: `[batch, seq_k, d]`.
    Rows(Tensor<3>),
    /// One sequence per (scene, agent), shared by `copies` consecutive blocks of query rows:
    /// row `(b·copies + k)·N + n` attends to `context[b, n]` (AutoBot's `c` modes decoding
    /// from one encoding). The key and value projections run once per sequence instead of
    /// once per copy; the result is the same as `Rows` of the expanded context.
    Shared {
        /// `[scenes, N, seq_k, d]`
        context: Tensor<4>,
        /// Query rows per sequence, in blocks of `N` (the modes).
        copies: usize,
    },
}

impl Memory {
    /// `(keys, values)`, each `[batch, heads, seq_k, d_k]`.
    fn keys_values(&self, mha: &MultiHeadAttention) -> (Tensor<4>, Tensor<4>) {
        let (h, d_k) = (mha.n_heads, mha.d_k);
        match self {
            Memory::Rows(m) => {
                let [b, s, _] = m.dims();
                let heads = |x: Tensor<3>| x.reshape([b, s, h, d_k]).swap_dims(1, 2);
                (
                    heads(linear_rows(&mha.key, m.clone())),
                    heads(linear_rows(&mha.value, m.clone())),
                )
            }
            Memory::Shared { context, copies } => {
                let [b, n, s, d] = context.dims();
                let rows = b * copies * n;
                let heads = |x: Tensor<4>| {
                    x.unsqueeze_dim::<5>(1)
                        .expand([b, *copies, n, s, d])
                        .reshape([rows, s, h, d_k])
                        .swap_dims(1, 2)
                };
                (
                    heads(linear_rows(&mha.key, context.clone())),
                    heads(linear_rows(&mha.value, context.clone())),
                )
            }
        }
    }
}

/// Scaled dot-product attention over projected heads, then the output projection.
///
/// # Shapes
/// - `query`: `[batch, seq_q, d]`; `k`, `v`: `[batch, heads, seq_k, d_k]`
/// - returns `[batch, seq_q, d]`
fn attend(
    mha: &MultiHeadAttention,
    query: Tensor<3>,
    k: Tensor<4>,
    v: Tensor<4>,
    mask_pad: Option<Tensor<2, Bool>>,
    mask_attn: Option<Tensor<3, Bool>>,
) -> Tensor<3> {
    let [b, s_q, d] = query.dims();
    let s_k = k.dims()[2];
    let (h, d_k) = (mha.n_heads, mha.d_k);
    let q = linear_rows(&mha.query, query)
        .reshape([b, s_q, h, d_k])
        .swap_dims(1, 2);

    let mut scores = q.matmul(k.transpose()).div_scalar((d_k as f32).sqrt());
    if let Some(mask) = mask_pad {
        scores = scores.mask_fill(mask.reshape([b, 1, 1, s_k]), mha.min_float);
    }
    if let Some(mask) = mask_attn {
        scores = scores.mask_fill(attn_mask(mask), mha.min_float);
    }
    let weights = dropout(&mha.dropout, attention_weights(mha, scores));
    let context = weights.matmul(v).swap_dims(1, 2).reshape([b * s_q, d]);
    mha.output.forward(context).reshape([b, s_q, d])
}

/// An attention mask `[batch or 1, seq_q, seq_k]` as `[batch or 1, 1, seq_q, seq_k]`, which
/// `mask_fill` broadcasts over the heads (and over the batch for one row).
fn attn_mask(mask: Tensor<3, Bool>) -> Tensor<4, Bool> {
    mask.unsqueeze_dim(1)
}

/// The softmax of `MultiHeadAttention`'s scores (quiet or not), over the keys.
fn attention_weights<const D: usize>(mha: &MultiHeadAttention, scores: Tensor<D>) -> Tensor<D> {
    if mha.quiet_softmax {
        quiet_softmax(scores, D - 1)
    } else {
        softmax(scores, D - 1)
    }
}

/// Whether [`dropout`] changes anything on this device.
fn dropout_applies(drop: &Dropout, device: &Device) -> bool {
    drop.training.is_enabled() && device.is_autodiff() && drop.prob != 0.0
}

/// The query sequences of a decoder stack.
#[derive(Clone, Debug)]
pub enum Target {
    /// `[batch, seq, d]`.
    Rows(Tensor<3>),
    /// One sequence per copy, the same for every scene and agent: row `(s·copies + k)·agents
    /// + n` of the batch is `seq[k]` (AutoBot's seeds, one per mode). The first layer's
    /// self-attention then projects, scores and normalises each copy once instead of once
    /// per row; only the dropout of its weights is drawn per row, as on the rows.
    Shared {
        /// `[copies, seq, d]`
        seq: Tensor<3>,
        /// Scenes `S`.
        scenes: usize,
        /// Agents `N` per scene.
        agents: usize,
    },
}

impl Target {
    /// The sequences as rows, `[S·copies·N, seq, d]` for a shared target.
    pub fn rows(&self) -> Tensor<3> {
        match self {
            Target::Rows(x) => x.clone(),
            Target::Shared {
                seq,
                scenes,
                agents,
            } => {
                let [c, t, d] = seq.dims();
                seq.clone()
                    .reshape([1, c, 1, t, d])
                    .expand([*scenes, c, *agents, t, d])
                    .reshape([scenes * c * agents, t, d])
            }
        }
    }
}

/// `attention(x, x, None, mask_attn)` of a shared target's rows, with the projections,
/// scores and softmax once per copy. The weights' dropout mask has the rows' shape and is
/// drawn in their order, so a training pass draws what the rows' pass draws; without
/// dropout every row of a copy is the same and the context and output projection run once
/// per copy too.
///
/// # Shapes
/// - `seq`: `[copies, seq, d]`; `mask_attn`: `[1, seq, seq]` (one mask for every row)
/// - returns `[scenes·copies·agents, seq, d]`
fn shared_self_attention(
    mha: &MultiHeadAttention,
    seq: Tensor<3>,
    scenes: usize,
    agents: usize,
    mask_attn: Option<Tensor<3, Bool>>,
) -> Tensor<3> {
    let [c, t, d] = seq.dims();
    let (h, d_k) = (mha.n_heads, mha.d_k);
    let (b, n) = (scenes, agents);
    let rows = b * c * n;
    let heads = |l: &burn::nn::Linear| {
        linear_rows(l, seq.clone())
            .reshape([c, t, h, d_k])
            .swap_dims(1, 2)
    };
    let (q, k, v) = (heads(&mha.query), heads(&mha.key), heads(&mha.value));
    let mut scores = q.matmul(k.transpose()).div_scalar((d_k as f32).sqrt());
    if let Some(mask) = mask_attn {
        assert_eq!(
            mask.dims()[0],
            1,
            "a shared target takes one mask for every row"
        );
        scores = scores.mask_fill(attn_mask(mask), mha.min_float);
    }
    let weights = attention_weights(mha, scores); // [c, h, t, t]
    if !dropout_applies(&mha.dropout, &seq.device()) {
        let context = weights.matmul(v).swap_dims(1, 2).reshape([c * t, d]);
        let out = mha.output.forward(context).reshape([1, c, 1, t, d]);
        return out.expand([b, c, n, t, d]).reshape([rows, t, d]);
    }
    let weights = weights
        .reshape([1, c, 1, h, t, t])
        .expand([b, c, n, h, t, t]);
    let context = dropout(&mha.dropout, weights)
        .matmul(v.reshape([1, c, 1, h, t, d_k]))
        .reshape([rows, h, t, d_k])
        .swap_dims(1, 2)
        .reshape([rows * t, d]);
    mha.output.forward(context).reshape([rows, t, d])
}

fn post_norm_only(norm_first: bool) {
    assert!(
        !norm_first,
        "autobot::layers mirrors post-LN layers only (AutoBots' PyTorch 1.9 default)"
    );
}

/// `TransformerEncoderLayer::forward` (post-LN).
fn encoder_layer(
    layer: &TransformerEncoderLayer,
    x: Tensor<3>,
    mask_pad: Option<Tensor<2, Bool>>,
) -> Tensor<3> {
    post_norm_only(layer.norm_first);
    let a = attention(&layer.mha, x.clone(), x.clone(), mask_pad, None);
    let x = layer.norm_1.forward(x + dropout(&layer.dropout, a));
    let f = feed_forward(&layer.pwff, x.clone());
    layer.norm_2.forward(x + dropout(&layer.dropout, f))
}

/// `TransformerEncoder::forward` with a padding mask only.
///
/// # Shapes
/// - `x`: `[batch, seq, d]`; `mask_pad`: `[batch, seq]`; returns `[batch, seq, d]`
pub fn encoder_stack(
    encoder: &TransformerEncoder,
    mut x: Tensor<3>,
    mask_pad: Option<Tensor<2, Bool>>,
) -> Tensor<3> {
    for layer in &encoder.layers {
        x = encoder_layer(layer, x, mask_pad.clone());
    }
    x
}

/// `TransformerDecoderLayer::forward` (post-LN).
fn decoder_layer(
    layer: &TransformerDecoderLayer,
    target: Target,
    memory: &Memory,
    target_mask_attn: Option<Tensor<3, Bool>>,
    memory_mask_pad: Option<Tensor<2, Bool>>,
) -> Tensor<3> {
    post_norm_only(layer.norm_first);
    let x = target.rows();
    let a = match target {
        Target::Rows(x) => attention(&layer.self_attn, x.clone(), x, None, target_mask_attn),
        Target::Shared {
            seq,
            scenes,
            agents,
        } => shared_self_attention(&layer.self_attn, seq, scenes, agents, target_mask_attn),
    };
    let x = layer.norm_1.forward(x + dropout(&layer.dropout, a));
    let (k, v) = memory.keys_values(&layer.cross_attn);
    let c = attend(&layer.cross_attn, x.clone(), k, v, memory_mask_pad, None);
    let x = layer.norm_2.forward(x + dropout(&layer.dropout, c));
    let f = feed_forward(&layer.pwff, x.clone());
    layer.norm_3.forward(x + dropout(&layer.dropout, f))
}

/// `TransformerDecoder::forward` with a target attention mask and a memory padding mask.
///
/// # Shapes
/// - `target`: `[batch, seq, d]` as rows or shared; `memory`: `[batch, seq_m, d]` as rows or
///   shared
/// - `target_mask_attn`: `[batch, seq, seq]`, or `[1, seq, seq]` for every row (what a shared
///   target takes); `memory_mask_pad`: `[batch, seq_m]`
/// - returns `[batch, seq, d]`
pub fn decoder_stack(
    decoder: &TransformerDecoder,
    mut target: Target,
    memory: &Memory,
    target_mask_attn: Option<Tensor<3, Bool>>,
    memory_mask_pad: Option<Tensor<2, Bool>>,
) -> Tensor<3> {
    for layer in &decoder.layers {
        target = Target::Rows(decoder_layer(
            layer,
            target,
            memory,
            target_mask_attn.clone(),
            memory_mask_pad.clone(),
        ));
    }
    target.rows()
}

#[cfg(test)]
mod tests {
    use burn::nn::DropoutConfig;
    use burn::nn::attention::generate_autoregressive_mask;
    use burn::nn::transformer::{
        TransformerDecoderConfig, TransformerDecoderInput, TransformerEncoderInput,
    };
    use burn::tensor::Distribution;

    use super::*;
    use crate::autobot::torch_encoder_stack;
    use rand::SeedableRng;

    /// The chunked parallel mask is the one a single sequential fill of `StdRng` gives (the
    /// previous implementation), across chunk edges and for a length that is no multiple of
    /// anything, and its keep rate is `1 − p`.
    #[test]
    fn mask_matches_a_sequential_fill() {
        let (seed, n, keep) = (0x5eed_0123_4567_89ab, 3 * (1 << 16) + 1234, 0.9);
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut bits = vec![0u32; n];
        rand::RngExt::fill(&mut rng, &mut bits[..]);
        let threshold = (keep * 4_294_967_296.0) as u64;
        let scale = (1.0 / keep) as f32;
        let want: Vec<f32> = bits
            .iter()
            .map(|&u| if u64::from(u) < threshold { scale } else { 0.0 })
            .collect();
        let got = keep_mask(seed, n, keep);
        assert_eq!(got, want);
        let kept = got.iter().filter(|&&m| m > 0.0).count() as f64 / n as f64;
        assert!((kept - keep).abs() < 0.005, "kept {kept}");
    }

    fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    /// Keys 3 and 4 of the second row and key 0 of the third masked.
    fn pad_mask(device: &Device) -> Tensor<2, Bool> {
        Tensor::<2, Int>::from_ints([[0, 0, 0, 0, 0], [0, 0, 0, 1, 1], [1, 0, 0, 0, 0]], device)
            .equal_elem(1)
    }

    // Without autodiff no dropout applies, so the passes must agree to rounding.
    #[test]
    fn the_token_view_encoder_computes_burns_encoder() {
        let device = Device::flex();
        let enc = torch_encoder_stack(16, 24, 4, 2, 0.1, &device);
        let x = Tensor::<3>::random([3, 5, 16], Distribution::Default, &device);
        let burn = enc.forward(TransformerEncoderInput::new(x.clone()).mask_pad(pad_mask(&device)));
        let ours = encoder_stack(&enc, x, Some(pad_mask(&device)));
        let d = max_abs_diff(burn, ours);
        assert!(d < 1e-5, "max |diff| {d}");
    }

    #[test]
    fn the_token_view_decoder_computes_burns_decoder() {
        let device = Device::flex();
        let dec = TransformerDecoderConfig::new(16, 24, 4, 2)
            .with_norm_first(false)
            .init(&device);
        let target = Tensor::<3>::random([3, 4, 16], Distribution::Default, &device);
        let memory = Tensor::<3>::random([3, 5, 16], Distribution::Default, &device);
        let causal = generate_autoregressive_mask(3, 4, &device);
        let burn = dec.forward(
            TransformerDecoderInput::new(target.clone(), memory.clone())
                .target_mask_attn(causal.clone())
                .memory_mask_pad(pad_mask(&device)),
        );
        let ours = decoder_stack(
            &dec,
            Target::Rows(target),
            &Memory::Rows(memory),
            Some(causal),
            Some(pad_mask(&device)),
        );
        let d = max_abs_diff(burn, ours);
        assert!(d < 1e-5, "max |diff| {d}");
    }

    #[test]
    fn a_shared_memory_decodes_as_its_expanded_rows_with_the_same_gradient() {
        let device = Device::flex().autodiff();
        let dec = TransformerDecoderConfig::new(16, 24, 4, 1)
            .with_norm_first(false)
            .with_dropout(0.0)
            .init(&device);
        // 2 scenes, 3 copies (modes), 2 agents: 12 query rows of 4 steps; 5 memory steps.
        let (b, c, n) = (2, 3, 2);
        let target = Tensor::<3>::random([b * c * n, 4, 16], Distribution::Default, &device);
        let context =
            Tensor::<4>::random([b, n, 5, 16], Distribution::Default, &device).require_grad();
        let expanded = context
            .clone()
            .unsqueeze_dim::<5>(1)
            .expand([b, c, n, 5, 16])
            .reshape([b * c * n, 5, 16]);
        let rows = decoder_stack(
            &dec,
            Target::Rows(target.clone()),
            &Memory::Rows(expanded),
            None,
            None,
        );
        let shared = Memory::Shared {
            context: context.clone(),
            copies: c,
        };
        let ours = decoder_stack(&dec, Target::Rows(target), &shared, None, None);
        let d = max_abs_diff(rows.clone(), ours.clone());
        assert!(d < 1e-5, "output max |diff| {d}");
        let g_rows = rows.powi_scalar(2).sum().backward();
        let g_ours = ours.powi_scalar(2).sum().backward();
        let dc = max_abs_diff(
            context.grad(&g_rows).expect("grad"),
            context.grad(&g_ours).expect("grad"),
        );
        let key = &dec.layers[0].cross_attn.key.weight;
        let dk = max_abs_diff(
            key.grad(&g_rows).expect("grad"),
            key.grad(&g_ours).expect("grad"),
        );
        assert!(
            dc < 1e-4 && dk < 1e-4,
            "context grad {dc}, key weight grad {dk}"
        );
    }

    #[test]
    fn dropout_keeps_one_minus_p_scaled_and_is_off_outside_autodiff_training() {
        let drop = DropoutConfig::new(0.3).init();
        let ad = Device::flex().autodiff();
        let x = Tensor::<2>::ones([400, 500], &ad);
        let y: Vec<f32> = dropout(&drop, x.clone())
            .into_data()
            .iter::<f32>()
            .collect();
        let kept = y.iter().filter(|&&v| v != 0.0).count() as f64 / y.len() as f64;
        // 200,000 Bernoulli(0.7) draws: the standard error of the fraction is 0.001.
        assert!((kept - 0.7).abs() < 0.005, "kept fraction {kept}");
        assert!(
            y.iter().all(|&v| v == 0.0 || (v - 1.0 / 0.7).abs() < 1e-6),
            "kept values are scaled by 1 / (1 - p)"
        );
        let valid = drop.clone().valid();
        assert_eq!(max_abs_diff(dropout(&valid, x.clone()), x.clone()), 0.0);
        let plain = Tensor::<2>::ones([4, 5], &Device::flex());
        assert_eq!(max_abs_diff(dropout(&drop, plain.clone()), plain), 0.0);
    }
}
