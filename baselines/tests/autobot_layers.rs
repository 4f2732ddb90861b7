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
use sswnp_baselines::autobot::layers::{Memory, decoder_stack, encoder_stack};
use sswnp_baselines::autobot::torch_encoder_stack;

fn max_abs_diff(a: Tensor<3>, b: Tensor<3>) -> f32 {
    (a - b).abs().max().into_scalar::<f32>()
}

#[test]
fn training_passes_repeat_under_one_seed_and_differ_under_another() {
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
            h,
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
