//! Train-step time of the reference predictor, B vs B+SSWNP, on each CPU backend.
//! `cargo xtask bench` runs this and prints the ratios.

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use criterion::{Criterion, criterion_group, criterion_main};
use sswnp::{SceneBatcher, SswnpConfig};
use sswnp_baselines::gru::GruPredictorConfig;
use sswnp_datasets::synthetic::{SyntheticConfig, generate};

fn train_step(c: &mut Criterion) {
    let scenes = generate(&SyntheticConfig {
        scenes: 32,
        max_agents: 4,
        ..Default::default()
    });
    #[allow(unused_mut)]
    let mut backends = vec![("flex", Device::flex())];
    #[cfg(feature = "ndarray")]
    #[allow(deprecated)]
    backends.push(("ndarray", Device::ndarray()));
    let mut group = c.benchmark_group("train_step");
    for (backend, device) in backends {
        let ad = device.autodiff();
        ad.seed(0);
        let batch = SceneBatcher::default().batch_scenes(&scenes, &ad);
        for (label, cfg) in [
            ("B", SswnpConfig::baseline()),
            ("B+SSWNP", SswnpConfig::new(0.05, 0.1)),
        ] {
            let mut model = cfg
                .init(GruPredictorConfig::new().init(&ad), 8, &ad)
                .unwrap();
            let mut opt = AdamConfig::new().init();
            group.bench_function(format!("gru/{backend}/{label}"), |b| {
                b.iter(|| {
                    let l = model.forward_train(batch.clone());
                    let g = GradientsParams::from_grads(l.total.backward(), &model);
                    model = opt.step(1e-3, model.clone(), g);
                    // Reading a value forces the lazy backends to finish the step.
                    l.clean.into_scalar::<f32>()
                })
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(3))
        .sample_size(20);
    targets = train_step
}
criterion_main!(benches);
