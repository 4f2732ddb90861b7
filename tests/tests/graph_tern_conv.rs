//! Graph-TERN's replicate-padded convolutions, lowered to gather + matmul + gather
//! (`sswnp_baselines::common::conv::ConvPlan`), against Burn's own `conv2d` over each window
//! padded explicitly (PyTorch's `padding_mode='replicate'`), on the official eth weights: output,
//! input gradient and weight gradient of every `tpcnns` / `trcnns` conv, max |diff| relative to
//! the reference's largest value ≤ 1e-5.
//!
//! Checkpoint: `SSWNP_CHECKPOINT_DIR` (default `<repo>/../shared/checkpoints`),
//! `graph-tern/eth_best.pth`; skips with a message when it is absent.

use burn::module::Param;
use burn::nn::conv::Conv2d;
use burn::prelude::*;
use burn::tensor::Distribution;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use sswnp_baselines::graph_tern::layers::replicate_conv;
use sswnp_baselines::graph_tern::layout::Layout;
use sswnp_baselines::graph_tern::{GraphTernConfig, load_checkpoint};
use sswnp_tests::path_from_env;

/// Explicit replicate padding of one window, then a valid convolution.
fn reference(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let [kh, kw] = conv.kernel_size;
    let device = x.device();
    let clamp = |len: usize, h: usize| -> Tensor<1, Int> {
        let v: Vec<i64> = (0..len + 2 * h)
            .map(|i| i.saturating_sub(h).min(len - 1) as i64)
            .collect();
        Tensor::from_data(TensorData::new(v, [len + 2 * h]), &device)
    };
    let [_, _, rows, cols] = x.dims();
    let x = x
        .select(2, clamp(rows, kh / 2))
        .select(3, clamp(cols, kw / 2));
    conv2d(
        x,
        conv.weight.val(),
        conv.bias.as_ref().map(|b| b.val()),
        ConvOptions::new([1, 1], [0, 0], [1, 1], 1),
    )
}

fn max_rel_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    let scale = b.clone().abs().max().into_scalar::<f32>().max(1e-12);
    (a - b).abs().max().into_scalar::<f32>() / scale
}

#[test]
fn lowered_replicate_convs_are_burns_conv_on_the_official_weights() {
    let path = path_from_env("SSWNP_CHECKPOINT_DIR", "../shared/checkpoints")
        .join("graph-tern/eth_best.pth");
    if !path.is_file() {
        eprintln!("skipping: no {} (set SSWNP_CHECKPOINT_DIR)", path.display());
        return;
    }
    let device = Device::flex().autodiff();
    let model = load_checkpoint(GraphTernConfig::new().init(&device), &path).expect("checkpoint");
    // Window sizes as in a training pass: singletons, small groups, one crowded window.
    let counts = [1, 2, 2, 5, 9, 17];
    let layout = Layout::new(&counts, 17, &device);
    let p = layout.total();
    let mut worst = 0.0f32;
    let mut checked = 0;
    for (name, block) in model
        .tpcnns
        .iter()
        .map(|b| ("tpcnns", b))
        .chain(model.trcnns.iter().map(|b| ("trcnns", b)))
    {
        for (which, conv) in [("t_conv", &block.t_conv), ("c_conv", &block.c_conv)] {
            let [_, ci, kh, _] = conv.weight.dims();
            // The other spatial axis: time or features, as the block feeds it.
            let rows = kh.max(5) + 3;
            let n = Distribution::Normal(0.0, 1.0);
            let x = Tensor::<4>::random([3, ci, rows, p], n, &device).require_grad();
            let w = conv.weight.val().detach().require_grad();
            let conv = Conv2d {
                weight: Param::from_tensor(w.clone()),
                ..conv.clone()
            };
            let got = replicate_conv(&conv, x.clone(), &layout);
            let mut want = Vec::new();
            for (&cnt, &off) in layout.counts().iter().zip(layout.offsets()) {
                want.push(reference(&conv, x.clone().narrow(3, off, cnt)));
            }
            let want = Tensor::cat(want, 3);
            let probe = Tensor::<4>::random(want.dims(), n, &device);
            let dy = max_rel_diff(got.clone(), want.clone());
            let g1 = (got * probe.clone()).sum().backward();
            let g2 = (want * probe).sum().backward();
            let dx = max_rel_diff(x.grad(&g1).expect("dx"), x.grad(&g2).expect("dx"));
            let dw = max_rel_diff(w.grad(&g1).expect("dW"), w.grad(&g2).expect("dW"));
            let d = dy.max(dx).max(dw);
            assert!(
                d <= 1e-5,
                "{name}.{which} ({kh}×{kh}, {ci} in): y {dy:.2e}, dx {dx:.2e}, dW {dw:.2e}"
            );
            worst = worst.max(d);
            checked += 1;
        }
    }
    assert!(checked >= 8, "only {checked} convs found");
    println!("{checked} convs on the official eth weights: max relative difference {worst:.2e}");
}
