//! `cargo xtask graph-tern-anchor`: the short comparison of the two anchorings of SSWNP's noisy
//! view in Graph-TERN ([`graph_tern::DecoderAnchor`]) on one ETH-UCY split's validation part.
//!
//! Both runs start from the same weights (the official checkpoint of the split, else the same
//! seeded initialisation), train B+SSWNP at the paper's ω/λ with the original's optimiser (plain
//! SGD on the window-summed loss) for a few steps on windows drawn evenly over the training
//! part, with the same seed (so the same augmentation, noise and sample draws), and are scored
//! on windows drawn evenly over the validation part: the validation loss (clean view,
//! validation-mode sampler) and best-of-20 minADE/minFDE (i.i.d. sampler).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use burn::optim::{GradientsParams, SgdConfig};
use burn::prelude::*;
use sswnp::{SceneBatcher, SswnpConfig};
use sswnp_baselines::graph_tern::{self, DecoderAnchor, GraphTernConfig};
use sswnp_datasets::eth_ucy::{EthSplit, Part};

use crate::bench::{eth_part, evenly_picked};

/// Settings of the comparison.
#[derive(clap::Args)]
pub struct AnchorRun {
    #[arg(long, env = "SSWNP_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
    #[arg(long, default_value = "zara1")]
    pub split: String,
    /// Official checkpoints (`<split>_best.pth`) to start from; seeded init when absent.
    #[arg(long)]
    pub checkpoint_dir: Option<PathBuf>,
    #[arg(long, default_value_t = 128)]
    pub train_windows: usize,
    #[arg(long, default_value_t = 96)]
    pub valid_windows: usize,
    #[arg(long, default_value_t = 64)]
    pub batch_windows: usize,
    #[arg(long, default_value_t = 4)]
    pub steps: usize,
    #[arg(long, default_value_t = 1e-4)]
    pub lr: f64,
    #[arg(long, default_value_t = 0.1)]
    pub omega: f64,
    #[arg(long, default_value_t = 0.1)]
    pub lambda: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn run(a: &AnchorRun) -> Result<()> {
    let split = EthSplit::from_name(&a.split).context("unknown split")?;
    let pick = |part: Part, n: usize| -> Result<Vec<sswnp::Scene>> {
        Ok(evenly_picked(&eth_part(&a.data_dir, split, part)?, n))
    };
    let train = pick(Part::Train, a.train_windows)?;
    let valid = pick(Part::Val, a.valid_windows)?;
    let ckpt = a
        .checkpoint_dir
        .as_ref()
        .map(|d| d.join(format!("{}_best.pth", a.split)))
        .filter(|p| p.is_file());
    println!(
        "graph-tern noisy-view anchoring, {}: {} training windows ({} pedestrians), {} validation \
         windows ({} pedestrians); start: {}; B+SSWNP ω {} λ {}; {} SGD steps of {} windows at lr {}; seed {}",
        a.split,
        train.len(),
        train.iter().map(|s| s.agents).sum::<usize>(),
        valid.len(),
        valid.iter().map(|s| s.agents).sum::<usize>(),
        ckpt.as_ref()
            .map_or("seeded initialisation".into(), |p| p.display().to_string()),
        a.omega,
        a.lambda,
        a.steps,
        a.batch_windows,
        a.lr,
        a.seed
    );
    let device = Device::flex();
    let ad = device.clone().autodiff();
    for anchor in [DecoderAnchor::Clean, DecoderAnchor::Noisy] {
        let started = Instant::now();
        ad.seed(a.seed);
        let gt = GraphTernConfig::new().with_noisy_anchor(anchor).init(&ad);
        let gt = match &ckpt {
            Some(p) => graph_tern::load_checkpoint(gt, p)?,
            None => gt,
        };
        let mut model = SswnpConfig::new(a.omega, a.lambda).init(gt, 8, &ad)?;
        let mut opt = SgdConfig::new().init();
        let mut log = Vec::new();
        for step in 0..a.steps {
            let start = (step * a.batch_windows) % train.len();
            let scenes: Vec<_> = (0..a.batch_windows.min(train.len()))
                .map(|i| train[(start + i) % train.len()].clone())
                .collect();
            let batch = SceneBatcher::default().batch_scenes(&scenes, &ad);
            let l = model.forward_train(batch);
            let g = GradientsParams::from_grads(l.total.backward(), &model);
            model = opt.step(a.lr, model.clone(), g);
            let (clean, sup, ss): (f32, f32, f32) = (
                l.clean.into_scalar(),
                l.sup.into_scalar(),
                l.ss.into_scalar(),
            );
            log.push(format!(
                "step {step}: L_tp clean {:.3} noisy {:.3} L_ss {:.4} (per window)",
                clean / scenes.len() as f32,
                (sup - clean) / scenes.len() as f32,
                ss / scenes.len() as f32
            ));
        }
        let inference = model.valid();
        device.seed(a.seed + 1);
        let vb = SceneBatcher::default().batch_scenes(&valid, &device);
        let vloss: f32 = inference.forward_valid(&vb).into_scalar();
        let r = graph_tern::evaluate(
            &inference.predictor,
            &valid,
            &graph_tern::EvalConfig::new(graph_tern::Protocol::Iid)
                .with_repeats(3)
                .with_seed(a.seed + 2),
            &device,
        )?;
        for l in &log {
            println!("  {anchor:?} {l}");
        }
        println!(
            "  {anchor:?}: validation loss {:.4} per window; best-of-20 (i.i.d.) minADE {:.4} minFDE {:.4} ({} repeats); {:.0} s",
            vloss / valid.len() as f32,
            r.min_ade,
            r.min_fde,
            r.repeats,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// Default checkpoint folder: `<repo>/../shared/checkpoints/graph-tern`.
pub fn default_checkpoints() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/checkpoints/graph-tern")
}
