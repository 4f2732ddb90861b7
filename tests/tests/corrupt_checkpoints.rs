//! Damaged checkpoints, as a new user meets them: a truncated last epoch checkpoint makes
//! `--resume` fall back to the last intact epoch (reported, and the run still ends exactly where
//! an uninterrupted one does), and a corrupt or truncated `best.bpk` is an error naming the file,
//! not a panic inside burn-core. Prints the messages (`--nocapture`).

use std::path::Path;
use std::sync::Arc;

use burn::prelude::*;
use sswnp::train::{
    EpochLogRenderer, FitOptions, FitReport, TrainingConfig, fit, load_module_checked, read_curves,
};
use sswnp::{Scene, Sswnp, SswnpConfig};
use sswnp_baselines::gru::{GruPredictor, GruPredictorConfig};
use sswnp_datasets::synthetic::{SyntheticConfig, generate};

fn data(n: usize, seed: u64) -> Arc<Vec<Scene>> {
    Arc::new(generate(&SyntheticConfig {
        scenes: n,
        max_agents: 3,
        seed,
        ..Default::default()
    }))
}

fn fresh(device: &Device) -> Sswnp<GruPredictor> {
    device.seed(7);
    let p = GruPredictorConfig::new()
        .with_hidden(16)
        .with_decoder_hidden(16)
        .init(device);
    SswnpConfig::new(0.05, 0.1).init(p, 8, device).unwrap()
}

fn run(dir: &Path, epochs: usize, resume: bool) -> FitReport {
    let device = Device::flex();
    let model = fresh(&device.clone().autodiff());
    let opts = FitOptions {
        dir: dir.to_path_buf(),
        resume,
        renderer: Some(Box::new(EpochLogRenderer::new(
            Box::new(std::io::sink()),
            "test",
        ))),
    };
    let cfg = TrainingConfig {
        epochs,
        batch_size: 16,
        lr: 3e-3,
        valid_k: 0,
        seed: 7,
        ..Default::default()
    };
    fit(model, data(64, 1), data(16, 2), &cfg, opts, &device)
        .unwrap()
        .1
}

fn valid_losses(dir: &Path) -> Vec<f64> {
    read_curves(dir)
        .into_iter()
        .find(|c| c.split == "valid" && c.metric == "Loss")
        .map(|c| c.points.iter().map(|p| p.value).collect())
        .unwrap_or_default()
}

#[test]
fn resume_skips_a_truncated_last_checkpoint_and_best_bpk_errors_name_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    let full_report = run(&full, 4, false);

    let cut = tmp.path().join("cut");
    run(&cut, 3, false);
    let last = cut.join("checkpoint/model-3.bpk");
    let bytes = std::fs::read(&last).unwrap();
    std::fs::write(&last, &bytes[..bytes.len() / 2]).unwrap();
    let resumed = run(&cut, 4, true);
    eprintln!(
        "resume: resumed_after {:?}, skipped {:#?}",
        resumed.resumed_after, resumed.skipped_checkpoints
    );
    assert_eq!(resumed.resumed_after, Some(2));
    assert_eq!(resumed.skipped_checkpoints.len(), 1);
    assert_eq!(resumed.skipped_checkpoints[0].epoch, 3);
    assert_eq!(resumed.skipped_checkpoints[0].path, last);
    assert!(
        resumed.skipped_checkpoints[0]
            .reason
            .contains("model-3.bpk"),
        "{:?}",
        resumed.skipped_checkpoints[0]
    );
    // Epochs 3 and 4 were trained again from epoch 2's state: the same run as without the
    // damage, and the report on disk says what happened.
    assert_eq!(valid_losses(&cut), valid_losses(&full));
    assert_eq!(resumed.best_valid_loss, full_report.best_valid_loss);
    let on_disk = std::fs::read_to_string(cut.join("report.json")).unwrap();
    assert!(on_disk.contains("skipped_checkpoints"), "{on_disk}");

    // best.bpk corrupted (magic number) and truncated: errors that name the file.
    let device = Device::flex();
    let best = cut.join("best.bpk");
    let good = std::fs::read(&best).unwrap();
    assert!(load_module_checked(fresh(&device), &best).is_ok());
    let mut corrupt = good.clone();
    corrupt[..4].copy_from_slice(b"XXXX");
    std::fs::write(&best, &corrupt).unwrap();
    let e = load_module_checked(fresh(&device), &best).unwrap_err();
    eprintln!("corrupt best.bpk: {e}");
    assert!(e.to_string().contains(&best.display().to_string()), "{e}");
    std::fs::write(&best, &good[..good.len() - 100]).unwrap();
    let e = load_module_checked(fresh(&device), &best).unwrap_err();
    eprintln!("truncated best.bpk: {e}");
    assert!(e.to_string().contains(&best.display().to_string()), "{e}");
}
