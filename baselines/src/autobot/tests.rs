//! Structural tests, parity with the original code, and training end to end.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use sswnp::{Observed, Predictor, Target};

use super::eval::{metrics, mode_errors};
use super::*;

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/autobot_parity")
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec().unwrap()
}

/// `|a − b| <= tol · max(1, |b|)` elementwise.
fn assert_close(what: &str, got: &[f32], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let mut worst = (0.0f64, 0usize);
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        let e = (g as f64 - w).abs() / w.abs().max(1.0);
        if e > worst.0 {
            worst = (e, i);
        }
    }
    if std::env::var_os("AUTOBOT_PARITY_VERBOSE").is_some() {
        eprintln!(
            "{what}: {} values, worst relative error {:.2e}",
            got.len(),
            worst.0
        );
    }
    assert!(
        worst.0 <= tol,
        "{what}: worst relative error {:.3e} at {} ({} vs {})",
        worst.0,
        worst.1,
        got[worst.1],
        want[worst.1]
    );
}

/// The fixture scenes `(B, 21, N, 2)` (NaN = missing) as the model's inputs, exactly as the
/// original `TrajNetPPDataset` builds them (NaN → position 0, present 0).
fn fixture_batch(scenes: &weights::RawTensor, device: &Device) -> (Observed, Target) {
    let [b, frames, n, _] = scenes.shape[..] else {
        panic!("scenes shape {:?}", scenes.shape)
    };
    let (t_obs, t_pred) = (9, frames - 9);
    let mut past = vec![0f32; b * n * t_obs * 2];
    let mut pm = vec![0f32; b * n * t_obs];
    let mut fut = vec![0f32; b * n * t_pred * 2];
    let mut fm = vec![0f32; b * n * t_pred];
    let mut am = vec![0f32; b * n];
    let mut agents = vec![0usize; b];
    for s in 0..b {
        for a in 0..n {
            for f in 0..frames {
                let i = ((s * frames + f) * n + a) * 2;
                let (x, y) = (scenes.data[i], scenes.data[i + 1]);
                if x.is_nan() {
                    continue;
                }
                am[s * n + a] = 1.0;
                if f < t_obs {
                    let j = (s * n + a) * t_obs + f;
                    past[2 * j] = x as f32;
                    past[2 * j + 1] = y as f32;
                    pm[j] = 1.0;
                } else {
                    let j = (s * n + a) * t_pred + f - t_obs;
                    fut[2 * j] = x as f32;
                    fut[2 * j + 1] = y as f32;
                    fm[j] = 1.0;
                }
            }
        }
        agents[s] = (0..n).filter(|&a| am[s * n + a] > 0.0).count();
    }
    let data = |v: Vec<f32>, shape: Vec<usize>| TensorData::new(v, shape);
    (
        Observed {
            past: Tensor::from_data(data(past, vec![b, n, t_obs, 2]), device),
            past_mask: Tensor::from_data(data(pm, vec![b, n, t_obs]), device),
            agent_mask: Tensor::from_data(data(am, vec![b, n]), device),
            agents,
            dt: 0.4,
        },
        Target {
            future: Tensor::from_data(data(fut, vec![b, n, t_pred, 2]), device),
            future_mask: Tensor::from_data(data(fm, vec![b, n, t_pred]), device),
        },
    )
}

fn parity(dir: &Path, tol: f64) {
    let device = Device::flex();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("parity.json")).unwrap()).unwrap();
    let cfg = &report["config"];
    let u = |k: &str| cfg[k].as_u64().unwrap() as usize;
    let mut model = AutobotConfig::new()
        .with_d_model(u("d_k"))
        .with_heads(u("heads"))
        .with_d_ff(u("ff"))
        .init(&device)
        .unwrap();
    assert_eq!(model.num_params(), u("params"), "parameter count");
    apply_original(&mut model, &dir.join("weights.safetensors")).unwrap();
    let io = read_safetensors(&dir.join("io.safetensors")).unwrap();
    let (observed, target) = fixture_batch(&io["scenes"], &device);
    let f = model.encode(&observed);

    // Encoder output: the original's (T_obs, B, N, d) → ours [B, N, T_obs, d].
    let ctx = &io["context"];
    let [t, b, n, d] = ctx.shape[..] else {
        panic!()
    };
    let mut want = vec![0f64; ctx.data.len()];
    for ti in 0..t {
        for bi in 0..b {
            for ni in 0..n {
                for di in 0..d {
                    want[((bi * n + ni) * t + ti) * d + di] =
                        ctx.data[((ti * b + bi) * n + ni) * d + di];
                }
            }
        }
    }
    assert_close("encoder output", &floats(f.context.clone()), &want, tol);

    // Heads: pred (c, T, B, N, 5) → ours [B, c, N, T, 5]; probabilities (B, c).
    let out = model.heads(&f);
    let p = &io["pred"];
    let [c, tp, _, _, _] = p.shape[..] else {
        panic!()
    };
    let mut want = vec![0f64; p.data.len()];
    for ci in 0..c {
        for ti in 0..tp {
            for bi in 0..b {
                for ni in 0..n {
                    for k in 0..5 {
                        want[(((bi * c + ci) * n + ni) * tp + ti) * 5 + k] =
                            p.data[(((ci * tp + ti) * b + bi) * n + ni) * 5 + k];
                    }
                }
            }
        }
    }
    let pred = floats(out.pred.clone());
    assert_close(
        "mode probabilities",
        &floats(out.log_probs.clone().exp()),
        &io["mode_probs"].data,
        tol,
    );
    let mu_want: Vec<f64> = want.chunks(5).flat_map(|x| [x[0], x[1]]).collect();
    let mu_got: Vec<f32> = pred.chunks(5).flat_map(|x| [x[0], x[1]]).collect();
    assert_close("μ tracks", &mu_got, &mu_want, tol);
    assert_close("all output parameters", &pred, &want, tol);

    // Loss terms.
    let terms = model.loss_terms(&f, &target);
    let l = &report["loss"];
    for (name, got, key) in [
        ("NLL", terms.nll, "nll"),
        ("40 × entropy", terms.entropy, "entropy_x40"),
        ("20 × KL", terms.kl, "kl_x20"),
        ("100 × ADE/FDE", terms.aux, "aux_x100"),
        ("total", terms.total, "total"),
    ] {
        assert_close(name, &floats(got), &[l[key].as_f64().unwrap()], tol);
    }

    // The evaluation protocol on the same predictions.
    let mu: Vec<f32> = floats(out.pred.narrow(4, 0, 2));
    let fut = floats(target.future.clone());
    let fval: Vec<bool> = floats(target.future_mask.clone())
        .iter()
        .map(|&v| v > 0.5)
        .collect();
    let last: Vec<bool> = floats(observed.past_mask.clone().narrow(2, 8, 1))
        .iter()
        .map(|&v| v > 0.5)
        .collect();
    let e = mode_errors([b, c, n, tp], &mu, &fut, &fval, &last);
    let flat = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect()
    };
    let as_f32 =
        |rows: &[Vec<f64>]| -> Vec<f32> { rows.iter().flatten().map(|&x| x as f32).collect() };
    assert_close(
        "scene ADE per mode",
        &as_f32(&e.scene_ade),
        &flat(&report["scene_ade"]),
        tol,
    );
    assert_close(
        "scene FDE per mode",
        &as_f32(&e.scene_fde),
        &flat(&report["scene_fde"]),
        tol,
    );
    let m = metrics(&e, c);
    for (name, got, key) in [
        ("scene minADE", m.scene_min_ade, "scene_min_ade"),
        ("scene minFDE", m.scene_min_fde, "scene_min_fde"),
        ("marginal minADE", m.marginal_min_ade, "marginal_min_ade"),
        ("marginal minFDE", m.marginal_min_fde, "marginal_min_fde"),
    ] {
        assert_close(name, &[got as f32], &[report[key].as_f64().unwrap()], tol);
    }
}

/// Encoder output, mode probabilities, the μ tracks of the 6 modes, every loss term and the
/// evaluation metrics agree with the original PyTorch code within 1e-4 (relative above 1).
#[test]
fn parity_with_the_original() {
    parity(&fixture_dir(), 1e-4);
}

/// The same check at the full README size when the (uncommitted, 9.6 MB) full-size fixture is
/// available: `SSWNP_AUTOBOT_FULL_PARITY=<dir>`.
#[test]
fn parity_with_the_original_full_size() {
    match std::env::var_os("SSWNP_AUTOBOT_FULL_PARITY") {
        Some(dir) => parity(Path::new(&dir), 1e-4),
        None => eprintln!("SKIP: SSWNP_AUTOBOT_FULL_PARITY not set (full-size fixture)"),
    }
}

#[test]
fn parameter_count_and_shapes() {
    let device = Device::flex();
    let model = AutobotConfig::new().init(&device).unwrap();
    assert_eq!(model.num_params(), PARAMETERS);
    assert_eq!(
        AutobotConfig::new()
            .with_modes(1)
            .init(&device)
            .unwrap()
            .num_params(),
        2_401_286
    );
    // 3 scenes of 4 agents (padded to 6 inside).
    let past = Tensor::<4>::random(
        [3, 4, 9, 2],
        burn::tensor::Distribution::Normal(0.0, 1.0),
        &device,
    );
    let observed = Observed {
        past,
        past_mask: Tensor::ones([3, 4, 9], &device),
        agent_mask: Tensor::ones([3, 4], &device),
        agents: vec![4; 3],
        dt: 0.4,
    };
    let f = model.encode(&observed);
    assert_eq!(f.context.dims(), [3, 6, 9, 128]);
    assert_eq!(model.agent_features(&f).dims(), [3, 4, 1152]);
    let out = model.heads(&f);
    assert_eq!(out.pred.dims(), [3, 6, 6, 12, 5]);
    assert_eq!(out.log_probs.dims(), [3, 6]);
    assert_eq!(model.decode(&f, 6).dims(), [3, 4, 6, 12, 2]);
    // k > c repeats the most probable modes; k = 1 is the most probable one.
    let d8 = floats(model.decode(&f, 8));
    let d1 = floats(model.decode(&f, 1));
    let best: Vec<usize> = floats(out.log_probs.clone())
        .chunks(6)
        .map(|r| (0..6).max_by(|&i, &j| r[i].total_cmp(&r[j])).unwrap())
        .collect();
    let mu = floats(out.pred.narrow(4, 0, 2));
    for s in 0..3 {
        for a in 0..4 {
            for j in 0..24 {
                let want = mu[((s * 6 + best[s]) * 6 + a) * 24 + j];
                assert_eq!(d1[(s * 4 + a) * 24 + j], want);
                assert_eq!(d8[((s * 4 + a) * 8 + 6) * 24 + j], want);
            }
        }
    }
}

#[test]
fn reanchoring_is_a_no_op_on_the_clean_view_and_moves_the_noisy_one() {
    let device = Device::flex();
    device.seed(3);
    let small = || {
        AutobotConfig::new()
            .with_d_model(16)
            .with_heads(4)
            .with_d_ff(32)
    };
    let keep = small().init(&device).unwrap();
    let mut re = keep.clone();
    re = {
        let s = small()
            .with_noisy_anchor(NoisyAnchor::Reanchor)
            .init(&device)
            .unwrap();
        // Same weights, other setting.
        s.load_record(re.into_record())
    };
    let io = read_safetensors(&fixture_dir().join("io.safetensors")).unwrap();
    let (observed, _) = fixture_batch(&io["scenes"], &device);
    let a = floats(keep.decode(&keep.encode(&observed), 6));
    let b = floats(re.decode(&re.encode(&observed), 6));
    assert_eq!(
        a, b,
        "the clean, ego-centred view is unchanged by re-anchoring"
    );
    // Shift the whole (present) view by (1, 2): re-anchored predictions shift by the same.
    let shift = Tensor::<4>::from_data(TensorData::new(vec![1.0f32, 2.0], [1, 1, 1, 2]), &device);
    let moved = observed.with_past(
        (observed.past.clone() + shift) * observed.past_mask.clone().unsqueeze_dim::<4>(3),
    );
    let c = floats(re.decode(&re.encode(&moved), 6));
    for (i, (x, y)) in a.iter().zip(&c).enumerate() {
        let want = x + if i % 2 == 0 { 1.0 } else { 2.0 };
        assert!((y - want).abs() < 1e-4, "{i}: {y} vs {want}");
    }
}

/// The adapter's AutoBots preparation (21-frame ranking, future-only neighbours kept) gives the
/// arrays the original `create_data_npys.py` made for the fixture scenes.
#[test]
fn dataset_preparation_matches_the_original_script() {
    use sswnp_datasets::trajnet::{AutobotsPrep, Ranking, TrajnetConfig, load_file};
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let Some(data) = sswnp_datasets::data_dir::data_dir_from_env(&repo) else {
        eprintln!("SKIP: SSWNP_DATA_DIR not set");
        return;
    };
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture_dir().join("parity.json")).unwrap())
            .unwrap();
    let file = data.join(report["source"]["file"].as_str().unwrap());
    if !file.is_file() {
        eprintln!("SKIP: {} not found", file.display());
        return;
    }
    let cfg = TrajnetConfig {
        autobots: Some(AutobotsPrep {
            agents: 6,
            ranking: Ranking::FullWindow,
        }),
        keep_future_only: true,
    };
    let (scenes, _) = load_file(&file, &cfg).unwrap();
    let io = read_safetensors(&fixture_dir().join("io.safetensors")).unwrap();
    let arr = &io["scenes"];
    let [_, frames, n, _] = arr.shape[..] else {
        panic!()
    };
    for (bi, id) in report["source"]["scene_ids"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let sc = &scenes[id.as_u64().unwrap() as usize];
        for a in 0..n {
            for f in 0..frames {
                let i = ((bi * frames + f) * n + a) * 2;
                let (x, y) = (arr.data[i], arr.data[i + 1]);
                let ours = if a >= sc.agents {
                    None
                } else if f < 9 {
                    sc.past_valid[a * 9 + f].then(|| sc.past_at(a, f))
                } else {
                    sc.future_valid[a * 12 + f - 9].then(|| sc.future_at(a, f - 9))
                };
                match ours {
                    None => assert!(
                        x.is_nan(),
                        "scene {id} agent {a} frame {f}: missing here, {x} there"
                    ),
                    Some(p) => assert!(
                        (p[0] as f64 - x).abs() < 1e-5 && (p[1] as f64 - y).abs() < 1e-5,
                        "scene {id} agent {a} frame {f}: {p:?} vs ({x}, {y})"
                    ),
                }
            }
        }
    }
}

/// B and B+SSWNP (the paper's TrajNet++ ω = λ = 0.1) train end to end through the core loop on
/// real TrajNet++ scenes prepared by `sswnp_datasets::trajnet` (a small model, 2 epochs), and
/// the protocol evaluation runs on the best model.
#[test]
fn trains_through_the_core_loop_on_trajnet_scenes() {
    use sswnp::SswnpConfig;
    use sswnp::train::{EpochLogRenderer, FitOptions, fit};
    use sswnp_datasets::trajnet::{AutobotsPrep, TrajnetConfig, load_file_split};
    use std::sync::Arc;
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let Some(data) = sswnp_datasets::data_dir::data_dir_from_env(&repo) else {
        eprintln!("SKIP: SSWNP_DATA_DIR not set");
        return;
    };
    let file = data.join("trajnetpp/DATA_BLOCK/trajdata/train/biwi_hotel.ndjson");
    if !file.is_file() {
        eprintln!("SKIP: {} not found", file.display());
        return;
    }
    let cfg = TrajnetConfig {
        autobots: Some(AutobotsPrep::default()),
        keep_future_only: false,
    };
    let ((train, _), (valid, _)) = load_file_split(&file, &cfg).unwrap();
    let train = Arc::new(train[..12].to_vec());
    let valid = Arc::new(valid[..6].to_vec());
    let device = Device::flex();
    let ad = device.clone().autodiff();
    let mut tc = training_config(1);
    tc.epochs = 2;
    tc.batch_size = 6;
    for sswnp in [SswnpConfig::baseline(), SswnpConfig::new(0.1, 0.1)] {
        let dir = tempfile::tempdir().unwrap();
        ad.seed(1);
        let model = AutobotConfig::new()
            .with_d_model(32)
            .with_heads(4)
            .with_d_ff(64)
            .init(&ad)
            .unwrap();
        let model = sswnp.init(model, 9, &ad).unwrap();
        let opts = FitOptions {
            dir: dir.path().to_path_buf(),
            resume: false,
            renderer: Some(Box::new(EpochLogRenderer::new(
                Box::new(std::io::sink()),
                "autobot",
            ))),
        };
        let (best, report) = fit(model, train.clone(), valid.clone(), &tc, opts, &device).unwrap();
        assert!(report.best_valid_loss.is_finite(), "{report:?}");
        let m = evaluate(&best.predictor, &valid, 4, &device).unwrap();
        assert_eq!(m.scenes, 6);
        assert!(
            m.scene_min_ade.is_finite() && m.scene_min_ade <= m.marginal_min_ade * 10.0,
            "{m:?}"
        );
    }
}

/// The noisy view's loss is a full per-scene mean (not halved) and the head reads 1,152 values.
#[test]
fn sswnp_wrapper_sums_the_two_views_at_full_weight() {
    use sswnp::SswnpConfig;
    let device = Device::flex();
    let model = AutobotConfig::new()
        .with_d_model(16)
        .with_heads(4)
        .with_d_ff(32)
        .with_dropout(0.0)
        .init(&device)
        .unwrap();
    assert_eq!(model.feature_dim(), 9 * 16);
    let io = read_safetensors(&fixture_dir().join("io.safetensors")).unwrap();
    let (observed, target) = fixture_batch(&io["scenes"], &device);
    let batch = sswnp::SceneBatch {
        observed: observed.clone(),
        target: target.clone(),
        meta: vec![Default::default(); 4],
        step_seed: None,
        step_index: None,
    };
    // ω = 0: the noisy view equals the clean one, so L_sup = 2 · L_AB(clean).
    let w = SswnpConfig::new(0.0, 0.1)
        .with_noise_prediction(false)
        .init(model.clone(), 9, &device)
        .unwrap();
    let l = w.forward_train(batch);
    let clean = floats(model.loss(&model.encode(&observed), &target))[0];
    let sup = floats(l.sup)[0];
    assert!(
        (sup - 2.0 * clean).abs() < 1e-3 * clean.abs(),
        "{sup} vs 2 × {clean}"
    );
}
