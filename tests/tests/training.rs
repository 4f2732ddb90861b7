//! End-to-end training of the reference predictor through the public API: with and without
//! SSWNP, and a resumed run against an uninterrupted one.

use std::path::Path;
use std::sync::Arc;

use burn::prelude::*;
use sswnp::eval::{EvalOptions, evaluate};
use sswnp::train::{EpochLogRenderer, FitOptions, FitReport, TrainingConfig, fit, read_curves};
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

fn config(epochs: usize) -> TrainingConfig {
    TrainingConfig {
        epochs,
        batch_size: 16,
        lr: 3e-3,
        valid_k: 5,
        seed: 7,
        ..Default::default()
    }
}

fn run(
    dir: &Path,
    sswnp: SswnpConfig,
    epochs: usize,
    resume: bool,
) -> (Sswnp<GruPredictor>, FitReport) {
    let device = Device::flex();
    let ad = device.clone().autodiff();
    ad.seed(7);
    let p = GruPredictorConfig::new()
        .with_hidden(32)
        .with_decoder_hidden(32)
        .init(&ad);
    let model = sswnp.init(p, 8, &ad).unwrap();
    let opts = FitOptions {
        dir: dir.to_path_buf(),
        resume,
        renderer: Some(Box::new(EpochLogRenderer::new(
            Box::new(std::io::sink()),
            "test",
        ))),
    };
    fit(
        model,
        data(256, 1),
        data(32, 2),
        &config(epochs),
        opts,
        &device,
    )
    .unwrap()
}

fn valid_losses(dir: &Path) -> Vec<f64> {
    read_curves(dir)
        .into_iter()
        .find(|c| c.split == "valid" && c.metric == "Loss")
        .map(|c| c.points.iter().map(|p| p.value).collect())
        .unwrap_or_default()
}

#[test]
fn trains_with_and_without_sswnp_and_resumes_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let device = Device::flex();

    // Baseline and SSWNP both learn: validation loss falls and the test error beats the
    // untrained model's by a wide margin.
    for (name, cfg) in [
        ("b", SswnpConfig::baseline()),
        ("s", SswnpConfig::new(0.05, 0.1)),
    ] {
        let dir = tmp.path().join(name);
        let (model, report) = run(&dir, cfg, 8, false);
        let losses = valid_losses(&dir);
        assert_eq!(losses.len(), 8, "{name}: {losses:?}");
        assert!(
            losses[7] < losses[0],
            "{name}: validation loss did not fall: {losses:?}"
        );
        assert!(dir.join("best.bpk").exists() && dir.join("report.json").exists());
        let test = data(32, 3);
        let trained = evaluate::<GruPredictor, std::io::Sink>(
            &model,
            &test,
            &EvalOptions::default(),
            &device,
            None,
        )
        .unwrap();
        device.seed(7);
        let fresh = SswnpConfig::baseline()
            .init(
                GruPredictorConfig::new()
                    .with_hidden(32)
                    .with_decoder_hidden(32)
                    .init(&device),
                8,
                &device,
            )
            .unwrap();
        let untrained = evaluate::<GruPredictor, std::io::Sink>(
            &fresh,
            &test,
            &EvalOptions::default(),
            &device,
            None,
        )
        .unwrap();
        assert!(
            trained.overall.min_ade() < 0.6 * untrained.overall.min_ade(),
            "{name}: {} vs untrained {}",
            trained.overall.min_ade(),
            untrained.overall.min_ade()
        );
        if name == "s" {
            let ss = read_curves(&dir)
                .into_iter()
                .find(|c| c.split == "train" && c.metric == "L_ss")
                .unwrap();
            assert!(
                ss.points.iter().all(|p| p.value > 0.0),
                "L_ss must be logged: {ss:?}"
            );
        }
        assert_eq!(report.last_epoch, 8);
    }

    // Resume: a run stopped after epoch 2 (with a half-written epoch 3 on disk, as a kill
    // mid-epoch leaves it) and resumed to epoch 4 ends exactly where an uninterrupted run does.
    let full = tmp.path().join("full");
    let (_, full_report) = run(&full, SswnpConfig::new(0.05, 0.1), 4, false);
    let cut = tmp.path().join("cut");
    run(&cut, SswnpConfig::new(0.05, 0.1), 2, false);
    let partial = cut.join("train/epoch-3");
    std::fs::create_dir_all(&partial).unwrap();
    std::fs::write(partial.join("Loss.log"), "123.0,1\n").unwrap();
    let (_, resumed) = run(&cut, SswnpConfig::new(0.05, 0.1), 4, true);
    assert_eq!(resumed.resumed_after, Some(2));
    assert_eq!(valid_losses(&cut), valid_losses(&full));
    assert_eq!(resumed.best_valid_loss, full_report.best_valid_loss);
    assert_eq!(resumed.best_epoch, full_report.best_epoch);
}

/// A NaN in one training scene's ground truth makes `L_tp` of the clean view NaN in exactly the
/// step that holds it: the run stops there with an error naming epoch, step and term, or, with
/// `non_finite: Skip`, that step leaves the parameters alone and is counted.
#[test]
fn a_nan_step_stops_training_with_its_place_or_is_skipped_and_counted() {
    use sswnp::train::{NonFiniteEvent, NonFinitePolicy, NonFiniteTerm, TrainError};
    let mut train = (*data(64, 1)).clone();
    // Batches of 16 without shuffling: scene 37 is in the third step of every epoch.
    train[37].future[0][0] = f32::NAN;
    let train = Arc::new(train);
    let tmp = tempfile::tempdir().unwrap();
    let device = Device::flex();
    let go = |policy: NonFinitePolicy, sswnp: SswnpConfig, dir: &Path| {
        let ad = device.clone().autodiff();
        ad.seed(7);
        let p = GruPredictorConfig::new()
            .with_hidden(16)
            .with_decoder_hidden(16)
            .init(&ad);
        let model = sswnp.init(p, 8, &ad).unwrap();
        let cfg = TrainingConfig {
            epochs: 2,
            shuffle: false,
            non_finite: policy,
            ..config(2)
        };
        let opts = FitOptions {
            dir: dir.to_path_buf(),
            resume: false,
            renderer: Some(Box::new(EpochLogRenderer::new(
                Box::new(std::io::sink()),
                "nan",
            ))),
        };
        fit(model, train.clone(), data(16, 2), &cfg, opts, &device)
    };
    let err = go(
        NonFinitePolicy::Stop,
        SswnpConfig::new(0.05, 0.1),
        &tmp.path().join("stop"),
    )
    .map(|(_, r)| r)
    .unwrap_err();
    let want = NonFiniteEvent {
        epoch: 1,
        step: 3,
        term: NonFiniteTerm::CleanLoss,
        parameters: Vec::new(),
    };
    assert!(
        matches!(&err, TrainError::NonFinite(e) if *e == want),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("L_tp (clean view)") && msg.contains("epoch 1, step 3"),
        "{msg}"
    );

    let (model, report) = go(
        NonFinitePolicy::Skip,
        SswnpConfig::new(0.05, 0.1),
        &tmp.path().join("skip"),
    )
    .unwrap();
    assert_eq!(report.skipped_steps, 2, "one step per epoch holds the NaN");
    assert_eq!(report.first_non_finite, Some(want));
    // The skipped steps did not poison the parameters: the model still predicts finite values.
    let r = evaluate::<GruPredictor, std::io::Sink>(
        &model,
        &data(16, 3),
        &EvalOptions::default(),
        &device,
        None,
    )
    .unwrap();
    assert!(r.overall.min_ade().is_finite());
    let saved: FitReport = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("skip/report.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(saved.skipped_steps, 2);
}

/// Halves of a mean are not the batch's mean: `concurrent_halves` on a model that averages
/// (the GRU reference predictor) is refused before anything is written, naming the field.
#[test]
fn concurrent_halves_are_refused_for_a_model_that_averages() {
    let tmp = tempfile::tempdir().unwrap();
    let device = Device::flex();
    let ad = device.clone().autodiff();
    let p = GruPredictorConfig::new()
        .with_hidden(8)
        .with_decoder_hidden(8)
        .init(&ad);
    let model = SswnpConfig::baseline().init(p, 8, &ad).unwrap();
    let dir = tmp.path().join("run");
    let opts = FitOptions {
        dir: dir.clone(),
        resume: false,
        renderer: None,
    };
    let cfg = TrainingConfig {
        concurrent_halves: true,
        ..config(1)
    };
    let err = match fit(model, data(8, 1), data(4, 2), &cfg, opts, &device) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a mean-reduced model trained in halves"),
    };
    assert!(err.contains("concurrent_halves"), "{err}");
    assert!(!dir.exists(), "the refused run wrote {}", dir.display());
}
