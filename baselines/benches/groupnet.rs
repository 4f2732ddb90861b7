//! GroupNet train-step time, B vs B+SSWNP (ω = 0.05, λ = 0.01), on 32 scenes.
//!
//! One step = one original optimiser step: forward (clean view; with SSWNP also the noisy view
//! and the noise head), backward, Adam at lr 1e-4. The 32 scenes are the 20 GroupNet NBA
//! samples of `nba/groupnet_subset` (10 train, then 10 test) cycled to 32, when
//! `SSWNP_DATA_DIR` points at the datasets (relative paths are taken from the repository
//! root); else 32 synthetic 11-agent scenes. The same 32 scenes were used to time the original
//! PyTorch step. Before criterion's measurement, B and B+SSWNP alternate step by step
//! (`GROUPNET_BENCH_ROUNDS`, default 5) and the ratio B+SSWNP / B of their means is printed;
//! a criterion filter that matches nothing (`-- none`) prints only that.
//!
//! `cargo bench --profile dev -p sswnp-baselines --bench groupnet`

use std::path::Path;
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sswnp::{Scene, SceneBatcher, Sswnp, SswnpConfig};
use sswnp_baselines::groupnet::{GroupNet, GroupNetConfig, PAPER_LAMBDA, PAPER_OMEGA};

type Opt = burn::optim::ModuleOptimizer;
use sswnp_datasets::nba::{NbaConfig, NbaPart, load_groupnet};

const BATCH: usize = 32;

fn subset() -> Option<Vec<Scene>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = sswnp_datasets::data_dir::data_dir_from_env(&root)?;
    let cfg = NbaConfig::default();
    let mut all = load_groupnet(&dir, NbaPart::Train, &cfg).ok()?.scenes;
    all.extend(load_groupnet(&dir, NbaPart::Test, &cfg).ok()?.scenes);
    let n = all.len();
    Some((0..BATCH).map(|i| all[i % n].clone()).collect())
}

fn synthetic() -> Vec<Scene> {
    (0..BATCH)
        .map(|s| {
            let mut past = Vec::new();
            let mut future = Vec::new();
            for a in 0..11 {
                for t in 0..15 {
                    let p = [
                        (a as f32 * 2.3 + s as f32 * 0.7 + t as f32 * 0.3) % 28.0,
                        (a as f32 * 1.1 + t as f32 * 0.2) % 15.0,
                    ];
                    if t < 5 { past.push(p) } else { future.push(p) }
                }
            }
            Scene::complete(5, 10, 0.4, past, future, Default::default())
        })
        .collect()
}

fn groupnet(c: &mut Criterion) {
    let (scenes, source) = match subset() {
        Some(s) => (s, "groupnet-subset (20 samples cycled to 32)"),
        None => (synthetic(), "synthetic"),
    };
    eprintln!("groupnet bench: {} scenes from {source}", scenes.len());
    let device = Device::flex();
    let ad = device.clone().autodiff();
    ad.seed(0);
    let batch = SceneBatcher::default().batch_scenes(&scenes, &ad);
    let variants = [
        ("B", SswnpConfig::baseline()),
        ("B+SSWNP", SswnpConfig::new(PAPER_OMEGA, PAPER_LAMBDA)),
    ];
    let mut models: Vec<_> = variants
        .iter()
        .map(|(_, cfg)| {
            cfg.clone()
                .init(GroupNetConfig::new().init(&ad), 5, &ad)
                .expect("wrapper")
        })
        .collect();
    let mut opts: Vec<_> = variants.iter().map(|_| AdamConfig::new().init()).collect();
    let step = |model: &mut Sswnp<GroupNet>, opt: &mut Opt| {
        let l = model.forward_train(batch.clone());
        let g = GradientsParams::from_grads(l.total.backward(), &*model);
        *model = opt.step(1e-4, model.clone(), g);
        l.clean.into_scalar::<f32>();
    };
    // Warm-up, then the two variants alternate step by step, so that a change of the machine's
    // load hits both alike; the ratio is taken from these means.
    let rounds: usize = std::env::var("GROUPNET_BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let mut secs = vec![0.0f64; variants.len()];
    for round in 0..rounds + 1 {
        for (i, (m, o)) in models.iter_mut().zip(opts.iter_mut()).enumerate() {
            let start = Instant::now();
            step(m, o);
            if round > 0 {
                secs[i] += start.elapsed().as_secs_f64();
            }
        }
    }
    for ((label, _), s) in variants.iter().zip(&secs) {
        eprintln!(
            "groupnet train step/{label}: {:.1} ms (mean of {rounds} alternating steps, {BATCH} scenes)",
            1e3 * s / rounds as f64
        );
    }
    eprintln!("groupnet train step B+SSWNP / B = {:.2}", secs[1] / secs[0]);
    let mut group = c.benchmark_group("groupnet");
    group.throughput(Throughput::Elements(scenes.len() as u64));
    group.sample_size(10);
    for (((label, _), m), o) in variants.iter().zip(models.iter_mut()).zip(opts.iter_mut()) {
        group.bench_function(format!("train_step/flex/{label}"), |b| {
            b.iter(|| step(m, o));
        });
    }
    group.finish();
}

criterion_group!(benches, groupnet);
criterion_main!(benches);
