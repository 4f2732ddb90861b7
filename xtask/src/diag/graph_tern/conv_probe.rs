//! `diag graph-tern conv-probe`: Flex's rate on Graph-TERN's costliest convolution against a
//! matmul of the same order of work (issue 26's question: a slow formulation or the machine?).

use anyhow::Result;

use crate::bench::median;

/// The rate Flex reaches on Graph-TERN's costliest kernel (the first
/// refinement `trcnn`'s 7×7 channel conv, `[S, 16, 20, width]` with S = 40 in training) against
/// a square matmul of the same order of work, to tell a slow formulation from the machine's limit.
pub fn run(b: usize, c: usize, h: usize, w: usize, k: usize, reps: usize) -> Result<()> {
    use burn::prelude::{Device, Tensor};
    use burn::tensor::Distribution;
    use burn::tensor::module::conv2d;
    use burn::tensor::ops::ConvOptions;
    let dev = Device::flex().autodiff();
    let normal = Distribution::Normal(0.0, 1.0);
    let x = Tensor::<4>::random([b, c, h + k - 1, w + k - 1], normal, &dev).require_grad();
    let wt = Tensor::<4>::random([c, c, k, k], normal, &dev).require_grad();
    let flops = 2.0 * (b * c * c * k * k * h * w) as f64;
    // Forward, then forward + backward (both gradients read), of one way to run the conv.
    let time = |conv: &dyn Fn() -> Tensor<4>| {
        let (mut fwd, mut all) = (Vec::new(), Vec::new());
        for _ in 0..reps.max(1) {
            let t0 = std::time::Instant::now();
            let y = conv();
            let _ = y.clone().sum().into_scalar::<f32>();
            fwd.push(t0.elapsed().as_secs_f64());
            let g = y.sum().backward();
            let _ = wt.grad(&g).map(|t| t.sum().into_scalar::<f32>());
            let _ = x.grad(&g).map(|t| t.sum().into_scalar::<f32>());
            all.push(t0.elapsed().as_secs_f64());
        }
        (fwd, all)
    };
    let (fwd, all) = time(&|| {
        conv2d(
            x.clone(),
            wt.clone(),
            None,
            ConvOptions::new([1, 1], [0, 0], [1, 1], 1),
        )
    });
    // The same conv lowered to gather + matmul over the positions + gather, as Graph-TERN
    // runs it (sswnp_baselines::common::conv::ConvPlan).
    let (hp, wp) = (h + k - 1, w + k - 1);
    let plan = sswnp_baselines::common::conv::ConvPlan::valid(c, c, [hp, wp], [k, k]);
    let (lfwd, lall) = time(&|| {
        // A view, not a copy: the timings are of the conv alone, as Graph-TERN's reshape follows.
        plan.apply(x.clone().reshape([b, c, hp * wp]), wt.clone(), None)
            .unsqueeze_dim::<4>(3)
    });
    println!(
        "lowered (ConvPlan) {k}x{k} [{b}, {c}, {h}, {w}] -> {c}: forward {:.3} s ({:.1} GFLOP/s), forward + backward {:.3} s ({:.1} GFLOP/s)",
        median(&lfwd),
        flops / median(&lfwd) / 1e9,
        median(&lall),
        3.0 * flops / median(&lall) / 1e9
    );
    let n = 1024;
    let a = Tensor::<2>::random([n, n], normal, &Device::flex());
    let _ = a.clone().matmul(a.clone()).sum().into_scalar::<f32>();
    let t0 = std::time::Instant::now();
    let _ = a.clone().matmul(a).sum().into_scalar::<f32>();
    let mm = t0.elapsed().as_secs_f64();
    println!(
        "conv {k}x{k} [{b}, {c}, {h}, {w}] -> {c}: forward {:.3} s ({:.1} GFLOP/s), forward + backward {:.3} s ({:.1} GFLOP/s); matmul {n}^3: {:.1} GFLOP/s",
        median(&fwd),
        flops / median(&fwd) / 1e9,
        median(&all),
        3.0 * flops / median(&all) / 1e9,
        2.0 * (n * n * n) as f64 / mm / 1e9
    );
    Ok(())
}
