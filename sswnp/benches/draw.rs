//! Random tensors: Burn's `Tensor::random` against `sswnp::draw`'s bulk fill, at the sizes
//! the training steps draw (SSWNP's noise of a 64-window SSAGCN batch, ~16k elements;
//! Graph-TERN's DropEdge masks of a 128-window step, a few hundred thousand per pass).
//!
//! `cargo bench --profile dev -p sswnp --bench draw`: compare the `burn` and `bulk` lines of
//! one size; both run in the same process, so their ratio survives this machine's spread.

use burn::prelude::*;
use burn::tensor::Distribution;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

fn draws(c: &mut Criterion) {
    let device = Device::flex();
    device.seed(0);
    let mut group = c.benchmark_group("draw");
    for n in [1usize << 14, 1 << 18, 1 << 20] {
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(format!("uniform/{n}/burn"), |b| {
            b.iter(|| Tensor::<1>::random([n], Distribution::Uniform(0.0, 1.0), &device))
        });
        group.bench_function(format!("uniform/{n}/bulk"), |b| {
            b.iter(|| sswnp::draw::uniform([n], &device))
        });
        group.bench_function(format!("normal/{n}/burn"), |b| {
            b.iter(|| Tensor::<1>::random([n], Distribution::Normal(0.0, 1.0), &device))
        });
        group.bench_function(format!("normal/{n}/bulk"), |b| {
            b.iter(|| sswnp::draw::standard_normal([n], &device))
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .measurement_time(std::time::Duration::from_secs(2))
        .sample_size(20);
    targets = draws
}
criterion_main!(benches);
