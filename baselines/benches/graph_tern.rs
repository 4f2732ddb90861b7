//! Graph-TERN train-step time: batched windows vs one window at a time (the original's loop),
//! and B+SSWNP vs B.
//!
//! One measured iteration trains on the same `WINDOWS` windows: either one packed forward +
//! backward + SGD step ("batched"), or one forward + backward per window with the gradients
//! summed, then one SGD step ("one_at_a_time", what `train.py` does). Criterion's throughput
//! line gives windows per second; time per window = iteration time / `WINDOWS`. Windows:
//! `WINDOWS` drawn evenly over the ETH split's training part (SSWNP_DATA_DIR, relative to the
//! repository root; the first windows of the part are small hotel-like ones and would flatter
//! the figure), else the test fixture's 18 real windows, cycled.
//!
//! `cargo bench --profile dev -p sswnp-baselines --bench graph_tern`. The full-size figure
//! (128 windows per step, ms per pedestrian, peak memory, epoch estimates) is
//! `cargo xtask bench --only graph-tern`.

use std::path::Path;

use burn::optim::{GradientsAccumulator, GradientsParams, SgdConfig};
use burn::prelude::*;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sswnp::{Predictor, Scene, SceneBatcher, SswnpConfig};
use sswnp_baselines::graph_tern::{GraphTern, GraphTernConfig, paper_sswnp_defaults};
use sswnp_datasets::eth_ucy::{EthSplit, EthUcyConfig, Part, load_part};

const WINDOWS: usize = 16;

fn windows() -> (Vec<Scene>, &'static str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    if let Some(dir) = sswnp_datasets::data_dir::data_dir_from_env(&root)
        && let Ok(part) = load_part(&dir, EthSplit::Eth, Part::Train, &EthUcyConfig::default())
    {
        let n = part.scenes.len();
        let picked = (0..WINDOWS.min(n))
            .map(|i| part.scenes[i * n / WINDOWS.min(n)].clone())
            .collect();
        return (picked, "eth-train, evenly spaced");
    }
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/eth_ucy_excerpt");
    let scenes =
        sswnp_datasets::eth_ucy::load_dir(&fixture, &Default::default()).expect("fixture windows");
    (
        scenes.iter().cycle().take(WINDOWS).cloned().collect(),
        "fixture",
    )
}

fn graph_tern(c: &mut Criterion) {
    let (scenes, source) = windows();
    let agents: usize = scenes.iter().map(|s| s.agents).sum();
    eprintln!(
        "graph-tern bench: {} windows from {source}, {agents} pedestrians, max {} per window",
        scenes.len(),
        scenes.iter().map(|s| s.agents).max().unwrap_or(0)
    );
    let ad = Device::flex().autodiff();
    ad.seed(0);
    let lr = 1e-4;
    let mut group = c.benchmark_group("graph_tern");
    group.throughput(Throughput::Elements(scenes.len() as u64));

    let batch = SceneBatcher::default().batch_scenes(&scenes, &ad);
    let eth = paper_sswnp_defaults("eth").expect("eth defaults");
    for (label, cfg) in [
        ("B", SswnpConfig::baseline()),
        ("B+SSWNP", SswnpConfig::new(eth.omega, eth.lambda)),
    ] {
        let mut model = cfg
            .init(GraphTernConfig::new().init(&ad), 8, &ad)
            .expect("wrapper");
        let mut opt = SgdConfig::new().init();
        group.bench_function(format!("train_step/batched/{label}"), |b| {
            b.iter(|| {
                let l = model.forward_train(batch.clone());
                let g = GradientsParams::from_grads(l.total.backward(), &model);
                model = opt.step(lr, model.clone(), g);
                // Reading a value forces the lazy backend to finish the step.
                l.clean.into_scalar::<f32>()
            })
        });
    }

    let singles: Vec<_> = scenes
        .iter()
        .map(|s| SceneBatcher::default().batch_scenes(std::slice::from_ref(s), &ad))
        .collect();
    let mut model: GraphTern = GraphTernConfig::new().init(&ad);
    let mut opt = SgdConfig::new().init();
    group.sample_size(10);
    group.bench_function("train_step/one_at_a_time/B", |b| {
        b.iter(|| {
            let mut acc = GradientsAccumulator::<GraphTern>::new();
            let mut total = 0f32;
            for one in &singles {
                let one = model.augment(one.clone());
                let loss = model.loss(&model.encode(&one.observed), &one.target);
                acc.accumulate(&model, GradientsParams::from_grads(loss.backward(), &model));
                total += loss.into_scalar::<f32>();
            }
            model = opt.step(lr, model.clone(), acc.grads());
            total
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(5))
        .sample_size(10);
    targets = graph_tern
}
criterion_main!(benches);
