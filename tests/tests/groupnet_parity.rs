//! Parity of the GroupNet port with the original PyTorch code (`MediaBrain-SJTU/GroupNet` at
//! `ad3f20f`), on fixed weights, fixed random draws and the 10 + 10 GroupNet NBA samples of
//! `nba/groupnet_subset`.
//!
//! Fixtures (`baselines/tests/fixtures/groupnet/`, see its README): `params.json` names every
//! parameter of the original with its shape and the bound `b` of its deterministic values
//! `U(−b, b)`; the values and the injected draws are regenerated here from the same
//! SplitMix64 streams the reference used. `reference.json` / `.safetensors` hold the original's
//! outputs. Tolerance: 1e-4 (absolute on features and positions, relative on the losses).
//!
//! Data: `SSWNP_DATA_DIR` (default `<repo>/../shared/datasets`); skips with a message when the
//! subset is absent.

use std::path::PathBuf;

use burn::prelude::*;
use serde_json::Value;
use sswnp_baselines::graph_tern::draws::HostDraws;
use sswnp_baselines::groupnet::draws::FixedDraws;
use sswnp_baselines::groupnet::eval::StepErrorSums;
use sswnp_baselines::groupnet::weights::{StateDict, param_keys};
use sswnp_baselines::groupnet::{GroupNetConfig, load_state_dict, read_safetensors};
use sswnp_datasets::nba::{NbaConfig, NbaPart, load_groupnet};

const TOL: f64 = 1e-4;

fn fixture_dir() -> PathBuf {
    sswnp_tests::repo_root().join("baselines/tests/fixtures/groupnet")
}

/// FNV-1a, 64 bit: the stream key of a named tensor.
fn fnv1a64(name: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn uniform(name: &str, n: usize) -> Vec<f32> {
    let mut s = HostDraws::new(fnv1a64(name));
    (0..n).map(|_| s.next_f32()).collect()
}

fn normal(name: &str, shape: &[usize], device: &Device) -> TensorData {
    use sswnp_baselines::graph_tern::draws::Draws;
    let mut s = HostDraws::new(fnv1a64(name));
    let n: usize = shape.iter().product();
    let v: Vec<f32> = s
        .normal([n], device)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    TensorData::new(v, shape.to_vec())
}

fn shape_of(v: &Value) -> Vec<usize> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect()
}

fn json(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(fixture_dir().join(name)).unwrap()).unwrap()
}

/// The deterministic state dict of `params.json`.
fn state_dict(params: &Value) -> StateDict {
    let mut dict = StateDict::new();
    for p in params["params"].as_array().unwrap() {
        let name = p[0].as_str().unwrap();
        let shape = shape_of(&p[1]);
        let bound = p[2].as_f64().unwrap();
        let n = shape.iter().product();
        let values = uniform(&format!("param/{name}"), n)
            .into_iter()
            .map(|u| ((2.0 * u as f64 - 1.0) * bound) as f32)
            .collect();
        dict.insert(name.to_string(), (shape, values));
    }
    dict
}

fn draws(list: &Value, device: &Device) -> FixedDraws {
    let (mut us, mut ns) = (Vec::new(), Vec::new());
    for d in list.as_array().unwrap() {
        let name = d[0].as_str().unwrap();
        let shape = shape_of(&d[2]);
        match d[1].as_str().unwrap() {
            "uniform" => us.push(TensorData::new(
                uniform(name, shape.iter().product()),
                shape,
            )),
            _ => ns.push(normal(name, &shape, device)),
        }
    }
    FixedDraws::new(us, ns)
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

fn assert_close(what: &str, got: &[f32], want: &[f32], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let worst = got
        .iter()
        .zip(want)
        .map(|(a, b)| (*a as f64 - *b as f64).abs())
        .fold(0.0, f64::max);
    eprintln!("{what}: max |diff| {worst:.2e}");
    assert!(worst <= tol, "{what}: max |diff| {worst:e} > {tol:e}");
}

fn assert_rel(what: &str, got: f64, want: f64) {
    let d = (got - want).abs() / want.abs().max(1.0);
    eprintln!("{what}: {got} vs {want} (rel {d:.1e})");
    assert!(d <= TOL, "{what}: {got} vs {want} (rel {d:e})");
}

/// The past of `scenes` as one `[B, 11, 5, 2]` tensor and the future `[B, 11, 10, 2]`.
fn tensors(scenes: &[sswnp::Scene], device: &Device) -> (Tensor<4>, Tensor<4>) {
    let b = scenes.len();
    let past: Vec<f32> = scenes
        .iter()
        .flat_map(|s| s.past.iter().flatten().copied())
        .collect();
    let fut: Vec<f32> = scenes
        .iter()
        .flat_map(|s| s.future.iter().flatten().copied())
        .collect();
    (
        Tensor::from_data(TensorData::new(past, [b, 11, 5, 2]), device),
        Tensor::from_data(TensorData::new(fut, [b, 11, 10, 2]), device),
    )
}

#[test]
fn the_model_has_the_original_parameter_names_and_shapes() {
    let device = Device::flex();
    let model = GroupNetConfig::new().init(&device);
    let params = json("params.json");
    let want: Vec<(String, Vec<usize>)> = params["params"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_str().unwrap().to_string(), shape_of(&p[1])))
        .collect();
    let mut got: Vec<(String, Vec<usize>)> = param_keys(&model)
        .into_iter()
        .map(|k| (k.key, k.shape))
        .collect();
    let mut want_sorted = want.clone();
    got.sort();
    want_sorted.sort();
    assert_eq!(got, want_sorted);
}

#[test]
fn forward_loss_features_and_samples_match_the_original() {
    let data = sswnp_tests::path_from_env("SSWNP_DATA_DIR", "../shared/datasets");
    let cfg = NbaConfig::default();
    let (Ok(train), Ok(test)) = (
        load_groupnet(&data, NbaPart::Train, &cfg),
        load_groupnet(&data, NbaPart::Test, &cfg),
    ) else {
        eprintln!("skipped: no GroupNet NBA subset under {}", data.display());
        return;
    };
    assert_eq!((train.scenes.len(), test.scenes.len()), (10, 10));
    let device = Device::flex(); // no autodiff: dropout off, as the reference's model.eval()
    let dict = state_dict(&json("params.json"));
    let model = load_state_dict(GroupNetConfig::new().init(&device), &dict).unwrap();
    let reference = json("reference.json");
    let r = read_safetensors(&fixture_dir().join("reference.safetensors")).unwrap();
    let get = |k: &str| r.get(k).unwrap_or_else(|| panic!("{k} missing")).1.clone();

    // Training forward with the original's draws.
    let mut d = draws(&reference["draws"]["train"], &device);
    let (past, fut) = tensors(&train.scenes, &device);
    let f = model.encode_with(past, &mut d);
    assert_eq!(f.past_feature.dims(), [110, 256]);
    assert_close(
        "train past_feature",
        &floats(f.past_feature.clone()),
        &get("train_past_feature"),
        TOL,
    );
    let loss = model.loss_terms(&f, fut.clone(), &mut d);
    assert_eq!(d.remaining(), (0, 0), "every recorded draw used");
    let want = &reference["train_loss"];
    for (name, t) in [
        ("pred", loss.pred),
        ("rec", loss.rec),
        ("kl", loss.kl),
        ("div", loss.div),
        ("total", loss.total),
    ] {
        let got = floats(t)[0] as f64;
        assert_rel(name, got, want[name].as_f64().unwrap());
    }

    // Posterior parameters (same draws as above: replay the encoder's three).
    let mut d = draws(&reference["draws"]["train"], &device);
    let f = model.encode_with(tensors(&train.scenes, &device).0, &mut d);
    let q = model.posterior(&f, fut, &mut d);
    let qz = Tensor::cat(vec![q.mu.clone(), q.logvar.clone()], 1);
    assert_close("train qz params", &floats(qz), &get("train_qz_params"), TOL);
    // The KL below its 2-nat floor (the reference's value is 0.35, so the floor hides it in
    // the loss): the element-wise formula against N(0, I).
    let p = sswnp_baselines::groupnet::posterior::DiagGaussian::standard(110, 32, &device);
    let kl = floats(q.kl(&p).sum())[0] as f64 / 110.0;
    assert_rel(
        "unclamped kl",
        kl,
        reference["train_kl_unclamped"].as_f64().unwrap(),
    );
    // Decoded means: the decoder at z = μ.
    let (pred_mu, rec_mu) = model.decode_latent(&f, q.mu, 1);
    assert_close(
        "train pred(z=mu)",
        &floats(pred_mu),
        &get("train_pred_mu"),
        TOL,
    );
    assert_close(
        "train rec(z=mu)",
        &floats(rec_mu),
        &get("train_rec_mu"),
        TOL,
    );

    // Inference on the test samples and the test_nba.py metrics of those predictions.
    let mut d = draws(&reference["draws"]["test"], &device);
    let (past, fut) = tensors(&test.scenes, &device);
    let f = model.encode_with(past, &mut d);
    assert_close(
        "test past_feature",
        &floats(f.past_feature.clone()),
        &get("test_past_feature"),
        TOL,
    );
    let samples = model.sample(&f, 20, &mut d); // [A, 20, 10, 2]
    assert_eq!(d.remaining(), (0, 0));
    assert_close(
        "test sample mean",
        &floats(samples.clone().mean_dim(1)),
        &get("test_pred_mean"),
        TOL,
    );
    let mut sums = StepErrorSums::default();
    sums.add(&floats(samples), &floats(fut), 110, 20, 10);
    let ade = reference["test_ade_steps"].as_array().unwrap();
    let fde = reference["test_fde_steps"].as_array().unwrap();
    for k in 0..10 {
        assert_rel("ade step", sums.ade[k] / 110.0, ade[k].as_f64().unwrap());
        assert_rel("fde step", sums.fde[k] / 110.0, fde[k].as_f64().unwrap());
    }
    let rep = sums.report(10).unwrap();
    for i in 0..4 {
        let w = &reference["test_reported"];
        assert_rel("reported ade", rep.ade[i], w["ade"][i].as_f64().unwrap());
        assert_rel("reported fde", rep.fde[i], w["fde"][i].as_f64().unwrap());
    }
}
