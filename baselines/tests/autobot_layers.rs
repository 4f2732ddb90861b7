//! AutoBot's token-view transformer layers (`sswnp_baselines::autobot::layers`) in training:
//! the dropout masks follow the device's seed.
//!
//! Its own test binary on purpose: Flex draws every random number from one process-wide
//! stream, so two passes after the same seed see the same masks only when no other test
//! draws in between.

use burn::nn::attention::generate_autoregressive_mask;
use burn::nn::transformer::TransformerDecoderConfig;
use burn::prelude::*;
use burn::tensor::Distribution;
use std::sync::Mutex;

use sswnp_baselines::autobot::layers::{Memory, Target, decoder_stack, encoder_stack};
use sswnp_baselines::autobot::torch_encoder_stack;

fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    (a - b).abs().max().into_scalar::<f32>()
}

/// This binary's tests draw from the one stream in turn.
static STREAM: Mutex<()> = Mutex::new(());

#[test]
fn training_passes_repeat_under_one_seed_and_differ_under_another() {
    let _turn = STREAM.lock().unwrap_or_else(|e| e.into_inner());
    let device = Device::flex().autodiff();
    device.seed(7);
    let enc = torch_encoder_stack(16, 24, 4, 2, 0.1, &device);
    let dec = TransformerDecoderConfig::new(16, 24, 4, 2)
        .with_norm_first(false)
        .with_dropout(0.1)
        .init(&device);
    let x = Tensor::<3>::random([3, 4, 16], Distribution::Default, &device);
    let memory = Tensor::<3>::random([3, 5, 16], Distribution::Default, &device);
    let causal = generate_autoregressive_mask(3, 4, &device);
    let pass = |seed: u64| {
        device.seed(seed);
        let h = encoder_stack(&enc, x.clone(), None);
        decoder_stack(
            &dec,
            Target::Rows(h),
            &Memory::Rows(memory.clone()),
            Some(causal.clone()),
            None,
        )
    };
    // Burn initialises parameters lazily, from the same stream: materialise them first.
    pass(1);
    let a = pass(11);
    let again = pass(11);
    let other = pass(12);
    assert_eq!(max_abs_diff(a.clone(), again), 0.0);
    assert!(
        max_abs_diff(a, other) > 1e-3,
        "the dropout masks did not change"
    );
}

/// A shared target (AutoBot's seeds) decodes as its expanded rows, in the output and in the
/// gradients of the seeds and of the first layer's self-attention. With dropout in training it
/// must draw the rows' masks in their order (both passes under one seed); without, it takes
/// its per-copy path.
#[test]
fn a_shared_target_decodes_as_its_expanded_rows() {
    let _turn = STREAM.lock().unwrap_or_else(|e| e.into_inner());
    for dropout in [0.2, 0.0] {
        shared_against_rows(dropout);
    }
}

fn shared_against_rows(dropout: f64) {
    let device = Device::flex().autodiff();
    device.seed(5);
    let dec = TransformerDecoderConfig::new(16, 24, 4, 2)
        .with_norm_first(false)
        .with_dropout(dropout)
        .init(&device);
    // 2 scenes, 3 copies (modes), 2 agents: 12 query rows of 4 steps; 5 memory steps.
    let (b, c, n, t) = (2, 3, 2, 4);
    let seq = Tensor::<3>::random([c, t, 16], Distribution::Default, &device).require_grad();
    let memory = Tensor::<3>::random([b * c * n, 5, 16], Distribution::Default, &device);
    let shared = Target::Shared {
        seq: seq.clone(),
        scenes: b,
        agents: n,
    };
    let rows = Target::Rows(
        seq.clone()
            .reshape([1, c, 1, t, 16])
            .expand([b, c, n, t, 16])
            .reshape([b * c * n, t, 16]),
    );
    let pass = |target: Target, mask: Tensor<3, Bool>| {
        device.seed(11);
        decoder_stack(
            &dec,
            target,
            &Memory::Rows(memory.clone()),
            Some(mask),
            None,
        )
    };
    let one = generate_autoregressive_mask(1, t, &device);
    let each = generate_autoregressive_mask(b * c * n, t, &device);
    // Burn initialises parameters lazily, from the same stream: materialise them first.
    pass(rows.clone(), each.clone());
    let want = pass(rows, each);
    let got = pass(shared, one);
    let d = max_abs_diff(want.clone(), got.clone());
    assert!(d < 1e-5, "dropout {dropout}: output max |diff| {d}");
    let (g_want, g_got) = (want.sum().backward(), got.sum().backward());
    let grad = |w: &burn::module::Param<Tensor<2>>| {
        max_abs_diff(w.grad(&g_want).unwrap(), w.grad(&g_got).unwrap())
    };
    let ds = max_abs_diff(seq.grad(&g_want).unwrap(), seq.grad(&g_got).unwrap());
    let mha = &dec.layers[0].self_attn;
    let (dq, dv) = (grad(&mha.query.weight), grad(&mha.value.weight));
    assert!(
        ds < 1e-4 && dq < 1e-4 && dv < 1e-4,
        "dropout {dropout}: seeds {ds}, query {dq}, value {dv}"
    );
}
