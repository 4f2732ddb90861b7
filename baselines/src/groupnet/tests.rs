//! Structural and behavioural tests of the GroupNet port (parity with the original is in
//! `tests/tests/groupnet_parity.rs`).

use std::sync::Arc;

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use sswnp::{Predictor, Scene, SceneBatcher, SswnpConfig};

use super::draws::DeviceDraws;
use super::interaction::{hyper_incidence, pairwise_incidence};
use super::model::{DecoderAnchor, GroupNetConfig};
use super::{PAPER_LAMBDA, PAPER_OMEGA, PARAMS};

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

/// Synthetic NBA-like scenes: 11 agents on a 28 × 15 court, smooth random walks.
fn scenes(n: usize, seed: u64) -> Vec<Scene> {
    let mut s = crate::graph_tern::draws::HostDraws::new(seed);
    (0..n)
        .map(|_| {
            let mut past = Vec::new();
            let mut future = Vec::new();
            for _ in 0..11 {
                let (mut x, mut y) = (s.next_f32() * 28.0, s.next_f32() * 15.0);
                let (vx, vy) = (s.next_f32() - 0.5, s.next_f32() - 0.5);
                for t in 0..15 {
                    x += vx + 0.1 * (s.next_f32() - 0.5);
                    y += vy + 0.1 * (s.next_f32() - 0.5);
                    if t < 5 {
                        past.push([x, y]);
                    } else {
                        future.push([x, y]);
                    }
                }
            }
            Scene::complete(5, 10, 0.4, past, future, Default::default())
        })
        .collect()
}

#[test]
fn parameter_count_is_the_originals() {
    let model = GroupNetConfig::new().init(&Device::flex());
    assert_eq!(model.num_params(), PARAMS);
    // Parts of spec §2.7.
    assert_eq!(model.past_encoder.num_params(), 812_320);
    assert_eq!(model.future_encoder.num_params(), 906_432);
    assert_eq!(model.pz_layer.num_params(), 16_448);
    assert_eq!(model.decoder.num_params(), 1_404_540);
    assert_eq!(model.past_encoder.interaction.num_params(), 212_168);
    assert_eq!(
        model.past_encoder.interaction_hyper[0].num_params(),
        283_340
    );
    assert_eq!(
        model.future_encoder.encoder.interaction_hyper[0].num_params(),
        283_196
    );
}

#[test]
fn shapes_of_features_samples_and_loss() {
    let device = Device::flex();
    let model = GroupNetConfig::new().init(&device);
    let batch = SceneBatcher::default().batch_scenes(&scenes(3, 1), &device);
    let f = model.encode(&batch.observed);
    assert_eq!(f.past_feature.dims(), [33, 256]);
    assert_eq!(model.agent_features(&f).dims(), [3, 11, 256]);
    let out = model.decode(&f, 20);
    assert_eq!(out.dims(), [3, 11, 20, 10, 2]);
    let loss = model.loss_terms(&f, batch.target.future.clone(), &mut DeviceDraws);
    let kl = floats(loss.kl)[0];
    assert!(kl >= 2.0, "KL floor: {kl}");
    assert!(floats(loss.total)[0].is_finite());
}

/// Sampling skips the last block's reconstruction and predicts what the full decoder does.
#[test]
fn predicting_without_the_reconstruction_predicts_the_same() {
    let device = Device::flex();
    let model = GroupNetConfig::new().init(&device);
    let batch = SceneBatcher::default().batch_scenes(&scenes(2, 1), &device);
    let f = model.encode(&batch.observed);
    let z = Tensor::<2>::random([22 * 3, 32], burn::tensor::Distribution::Default, &device);
    let (full, _) = model.decode_latent(&f, z.clone(), 3);
    let alone = model.predict_latent(&f, z, 3);
    assert_eq!(floats(full), floats(alone));
}

#[test]
fn incidence_matrices_follow_the_original() {
    let device = Device::flex();
    let m = floats(pairwise_incidence(3, &device));
    // Row e = i·3 + j: +1 at i and at j; self-pairs hold a single 2.
    assert_eq!(&m[0..3], &[2.0, 0.0, 0.0]); // (0, 0)
    assert_eq!(&m[3..6], &[1.0, 1.0, 0.0]); // (0, 1)
    assert_eq!(&m[21..24], &[0.0, 1.0, 1.0]); // (2, 1)
    // Top-2 groups on a hand-made similarity: agent 0 is closest to 2, 1 to 0, 2 to 1.
    let c = Tensor::<3>::from_data(
        TensorData::new(
            vec![1.0f32, 0.1, 0.5, 0.6, 1.0, 0.2, 0.0, 0.9, 1.0],
            [1, 3, 3],
        ),
        &device,
    );
    let h = floats(hyper_incidence(c.clone(), 2));
    assert_eq!(h, vec![1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
    assert_eq!(hyper_incidence(c, 3).dims(), [1, 1, 3]);
}

/// Standard deviation and mean of a parameter's values.
struct Stats {
    want: &'static str,
    path: Vec<String>,
    found: Vec<(f64, f64, usize)>,
}

impl ModuleVisitor for Stats {
    fn enter_module(&mut self, name: &str, _c: &str) {
        self.path.push(name.into());
    }
    fn exit_module(&mut self, _n: &str, _c: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.path.join(".").ends_with(self.want) {
            let v = floats(param.val());
            let n = v.len() as f64;
            let mean = v.iter().map(|&x| x as f64).sum::<f64>() / n;
            let var = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
            self.found.push((mean, var.sqrt(), v.len()));
        }
    }
}

fn stats(model: &super::GroupNet, want: &'static str) -> Vec<(f64, f64, usize)> {
    let mut s = Stats {
        want,
        path: vec![],
        found: vec![],
    };
    model.visit(&mut s);
    s.found
}

#[test]
fn initialisation_follows_the_original() {
    let device = Device::flex();
    device.seed(3);
    let model = GroupNetConfig::new().init(&device);
    // Kaiming-normal (fan-in, gain √2): conv fan-in 6, GRU input 32, hidden 96.
    for (path, fan_in) in [
        ("conv_past.weight", 6.0),
        ("encoder_past.ih.weight", 32.0),
        ("encoder_past.hh.weight", 96.0),
    ] {
        let s = stats(&model, path);
        assert_eq!(s.len(), 2, "{path}: one per block");
        for (mean, std, n) in s {
            let want = (2.0f64 / fan_in).sqrt();
            assert!(
                drawn_from(mean, std, n, 0.0, want),
                "{path}: {mean} ± {std} (n = {n})"
            );
        }
    }
    for path in [
        "conv_past.bias",
        "encoder_past.ih.bias",
        "encoder_past.hh.bias",
    ] {
        assert!(
            stats(&model, path).iter().all(|s| s.0 == 0.0 && s.1 == 0.0),
            "{path}"
        );
    }
    // Posterior head N(0, 0.01²), zero bias.
    for path in ["out_mlp.weight", "qz_layer.weight"] {
        let s = stats(&model, path);
        assert_eq!(s.len(), 1);
        let (mean, std, n) = s[0];
        assert!(
            drawn_from(mean, std, n, 0.0, 0.01),
            "{path}: {mean} ± {std} (n = {n})"
        );
    }
    for path in ["out_mlp.bias", "qz_layer.bias"] {
        assert!(stats(&model, path).iter().all(|s| s.1 == 0.0 && s.0 == 0.0));
    }
    // Default Linear: U(±1/√fan_in), std = 1/√(3·fan_in); the prior layer keeps it.
    let (mean, std, n) = stats(&model, "pz_layer.weight")[0];
    let want = 1.0 / (3.0f64 * 256.0).sqrt();
    assert!(
        drawn_from(mean, std, n, 0.0, want),
        "{mean} ± {std} (n = {n})"
    );
}

/// Whether `n` values of sample mean `mean` and standard deviation `std` are plausibly drawn
/// from a distribution of mean `mu` and deviation `sigma`: both within 5 standard errors
/// (σ/√n for the mean, σ/√(2n) for the deviation). A bound on the sample size, not on one
/// seed's draws, because tests running beside this one draw from the same device generator.
fn drawn_from(mean: f64, std: f64, n: usize, mu: f64, sigma: f64) -> bool {
    let n = n as f64;
    (mean - mu).abs() < 5.0 * sigma / n.sqrt()
        && (std - sigma).abs() < 5.0 * sigma / (2.0 * n).sqrt()
}

#[test]
fn noisy_view_anchor_is_a_setting() {
    let device = Device::flex();
    let batch = SceneBatcher::default().batch_scenes(&scenes(2, 4), &device);
    let noisy = batch
        .observed
        .with_past(batch.observed.past.clone().add_scalar(0.5));
    for (anchor, shift) in [(DecoderAnchor::Noisy, 0.5f32), (DecoderAnchor::Clean, 0.0)] {
        let model = GroupNetConfig::new()
            .with_noisy_anchor(anchor)
            .init(&device);
        let (c, n) = model.encode_views(&batch.observed, &noisy).into_pair();
        let (ca, na) = (floats(c.anchor.clone()), floats(n.anchor.clone()));
        assert!(
            ca.iter()
                .zip(&na)
                .all(|(a, b)| (b - a - shift).abs() < 1e-5)
        );
        // The noisy past itself stays noisy either way (reconstruction target = X̃).
        let (cp, np) = (floats(c.past), floats(n.past));
        assert!(cp.iter().zip(&np).all(|(a, b)| (b - a - 0.5).abs() < 1e-5));
        // One 2B encoder pass gives the clean view the clean features.
        device.seed(9);
        let f = model.encode(&batch.observed);
        assert_eq!(f.past_feature.dims(), c.past_feature.dims());
    }
}

#[test]
fn sswnp_wrapper_trains_one_step_and_the_noise_head_reads_256_features() {
    use burn::optim::{AdamConfig, GradientsParams};
    let device = Device::flex().autodiff();
    device.seed(2);
    let batch = SceneBatcher::default().batch_scenes(&scenes(2, 5), &device);
    let model = SswnpConfig::new(PAPER_OMEGA, PAPER_LAMBDA)
        .init(GroupNetConfig::new().init(&device), 5, &device)
        .unwrap();
    assert_eq!(model.predictor.feature_dim(), 256);
    let l = model.forward_train(batch.clone());
    let (total, clean, ss) = (
        floats(l.total.clone())[0],
        floats(l.clean.clone())[0],
        floats(l.ss.clone())[0],
    );
    assert!(
        total > clean && ss > 0.0 && total.is_finite(),
        "{total} {clean} {ss}"
    );
    let mut opt = AdamConfig::new().init();
    let g = GradientsParams::from_grads(l.total.backward(), &model);
    let model = opt.step(1e-4, model, g);
    assert!(floats(model.forward_train(batch).total)[0].is_finite());
}

#[test]
fn trains_b_and_b_plus_sswnp_through_sswnp_train_fit() {
    use sswnp::train::{EpochLogRenderer, FitOptions, fit};
    let device = Device::flex();
    let ad = device.clone().autodiff();
    let all = scenes(6, 7);
    let train = Arc::new(all[..4].to_vec());
    let valid = Arc::new(all[4..].to_vec());
    let mut cfg = super::training_config(1, 2);
    cfg.epochs = 2;
    cfg.batch_size = 2;
    cfg.lr = 1e-3;
    for sswnp in [
        SswnpConfig::baseline(),
        SswnpConfig::new(PAPER_OMEGA, PAPER_LAMBDA),
    ] {
        let dir = tempfile::tempdir().unwrap();
        ad.seed(5);
        let model = sswnp.init(GroupNetConfig::new().init(&ad), 5, &ad).unwrap();
        let opts = FitOptions {
            dir: dir.path().to_path_buf(),
            resume: false,
            renderer: Some(Box::new(EpochLogRenderer::new(
                Box::new(std::io::sink()),
                "groupnet",
            ))),
        };
        let (best, report) = fit(model, train.clone(), valid.clone(), &cfg, opts, &device).unwrap();
        assert!(report.best_valid_loss.is_finite(), "{report:?}");
        let batch = SceneBatcher::default().batch_scenes(&valid, &device);
        let out = best.predict(&batch.observed, 3);
        assert_eq!(out.dims(), [2, 11, 3, 10, 2]);
    }
}

#[test]
fn evaluate_scores_11_agent_scenes_and_rejects_others() {
    let device = Device::flex();
    device.seed(1);
    let model = GroupNetConfig::new().init(&device);
    let sc = scenes(3, 8);
    let r = super::evaluate(&model, &sc, 4, 1, &device).unwrap();
    assert_eq!((r.agents, r.scenes), (33, 3));
    assert!(
        r.ade
            .iter()
            .chain(&r.fde)
            .all(|v| v.is_finite() && *v > 0.0)
    );
    // ADE grows with the horizon for an untrained model drifting away, FDE ≥ ADE at 4 s.
    assert!(r.fde[3] >= r.ade[3]);
    // (Same seed, same numbers holds per process; Flex's RNG is process-global and other
    // tests of this binary reseed it concurrently, so it is not asserted here.)
    let mut bad = sc.clone();
    bad[1].dt = 0.48;
    assert!(super::evaluate(&model, &bad, 4, 1, &device).is_err());
}
