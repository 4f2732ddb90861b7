//! AutoBot-Joint train-step time, B vs B+SSWNP (ω = λ = 0.1), batch 64.
//!
//! One step = one original optimiser step at the README size (2,409,606 parameters): forward,
//! the full loss (NLL + 40·entropy + 20·KL + 100·ADE/FDE), backward, global-norm clip 5, Adam
//! (ε 1e-4). B+SSWNP adds the noisy view (its own encoder, decoder and loss) and the noise head.
//!
//! Scenes: the first 64 training scenes (after the first 10 % that AutoBots keeps for
//! validation) of `trajnetpp/DATA_BLOCK/trajdata/train/biwi_hotel.ndjson`, prepared as AutoBots
//! does (21-frame ranking, future-only neighbours kept), when `SSWNP_DATA_DIR` points at the
//! datasets; else 64 synthetic scenes of 6 agents.
//!
//! Before criterion runs, `AUTOBOT_BENCH_STEPS` (default 3) timed steps of each variant are run
//! after one warm-up step, and the mean ms per step and the ratio B+SSWNP / B are printed.
//! Set `AUTOBOT_BENCH_CRITERION=0` to skip the criterion part (each criterion sample is a full
//! step, which takes seconds on a CPU), and `AUTOBOT_BENCH_ONLY=B` (or `B+SSWNP`) to time one
//! variant.
//!
//! `cargo bench --profile dev -p sswnp-baselines --bench autobot`

use std::path::Path;
use std::time::Instant;

use burn::optim::GradientsParams;
use burn::prelude::*;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sswnp::{Scene, SceneBatch, SceneBatcher, Sswnp, SswnpConfig};
use sswnp_baselines::autobot::train::{GRAD_CLIP_NORM, LEARNING_RATE, optimizer};
use sswnp_baselines::autobot::{Autobot, AutobotConfig};
use sswnp_datasets::synthetic::{SyntheticConfig, generate};
use sswnp_datasets::trajnet::{AutobotsPrep, Ranking, TrajnetConfig, load_file_split};

const BATCH: usize = 64;

fn scenes() -> (Vec<Scene>, &'static str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    if let Some(dir) = sswnp_datasets::data_dir::data_dir_from_env(&root) {
        let file = dir.join("trajnetpp/DATA_BLOCK/trajdata/train/biwi_hotel.ndjson");
        let cfg = TrajnetConfig {
            autobots: Some(AutobotsPrep {
                agents: 6,
                ranking: Ranking::FullWindow,
            }),
            keep_future_only: true,
        };
        if let Ok(((train, _), _)) = load_file_split(&file, &cfg) {
            return (train.into_iter().take(BATCH).collect(), "biwi_hotel train");
        }
    }
    let cfg = SyntheticConfig {
        scenes: BATCH,
        t_obs: 9,
        t_pred: 12,
        max_agents: 6,
        ..Default::default()
    };
    (generate(&cfg), "synthetic")
}

fn variants() -> [(&'static str, SswnpConfig); 2] {
    [
        ("B", SswnpConfig::baseline()),
        ("B+SSWNP", SswnpConfig::new(0.1, 0.1)),
    ]
}

fn step(
    model: Sswnp<Autobot>,
    opt: &mut burn::optim::ModuleOptimizer,
    batch: &SceneBatch,
) -> (Sswnp<Autobot>, f32) {
    let l = model.forward_train(batch.clone());
    let mut g = GradientsParams::from_grads(l.total.backward(), &model);
    sswnp::train::clip_grad_global_norm(&model, &mut g, GRAD_CLIP_NORM);
    let model = opt.step(LEARNING_RATE, model, g);
    // Reading a value forces the lazy backend to finish the step.
    (model, l.clean.into_scalar::<f32>())
}

fn autobot(c: &mut Criterion) {
    let (scenes, source) = scenes();
    eprintln!("autobot bench: {} scenes from {source}", scenes.len());
    let ad = Device::flex().autodiff();
    let batch = SceneBatcher { min_agents: 6 }.batch_scenes(&scenes, &ad);
    let steps: usize = std::env::var("AUTOBOT_BENCH_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let only = std::env::var("AUTOBOT_BENCH_ONLY").ok();
    let mut ms = Vec::new();
    for (label, cfg) in variants() {
        if only.as_deref().is_some_and(|o| o != label) {
            continue;
        }
        ad.seed(1);
        let base = AutobotConfig::new().init(&ad).expect("config");
        let mut model = cfg.init(base, 9, &ad).expect("wrapper");
        let mut opt = optimizer();
        (model, _) = step(model, &mut opt, &batch);
        let start = Instant::now();
        for _ in 0..steps {
            (model, _) = step(model, &mut opt, &batch);
        }
        let t = 1e3 * start.elapsed().as_secs_f64() / steps.max(1) as f64;
        eprintln!(
            "autobot train_step/flex/{label}: {t:.0} ms per step (batch {BATCH}, mean of {steps})"
        );
        ms.push(t);
    }
    if let [b, s] = ms[..] {
        eprintln!("autobot train_step B+SSWNP / B = {:.2}", s / b);
    }

    if std::env::var("AUTOBOT_BENCH_CRITERION").is_ok_and(|v| v == "0") {
        return;
    }
    let mut group = c.benchmark_group("autobot");
    group.throughput(Throughput::Elements(scenes.len() as u64));
    for (label, cfg) in variants() {
        ad.seed(1);
        let base = AutobotConfig::new().init(&ad).expect("config");
        let mut model = Some(cfg.init(base, 9, &ad).expect("wrapper"));
        let mut opt = optimizer();
        group.bench_function(format!("train_step/flex/{label}"), |b| {
            b.iter(|| {
                let (m, v) = step(model.take().expect("model"), &mut opt, &batch);
                model = Some(m);
                v
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(100))
        .measurement_time(std::time::Duration::from_secs(1))
        .sample_size(10);
    targets = autobot
}
criterion_main!(benches);
