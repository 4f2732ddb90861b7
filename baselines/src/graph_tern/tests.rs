//! Whole-model tests: parameter count, batched = one window at a time, gradients against
//! finite differences, the Predictor shapes and the SSWNP hook, checkpoint loading.

use std::path::PathBuf;
use std::sync::Arc;

use burn::module::{ModuleMapper, ModuleVisitor, Param};
use burn::optim::{GradientsParams, SgdConfig};
use burn::prelude::*;
use sswnp::{Predictor, Scene, SceneBatcher};

use super::draws::{Draws, HostDraws};
use super::eval::PackedScenes;
use super::load_checkpoint;
use super::model::{GraphTern, GraphTernConfig};

fn fixture_windows() -> Vec<Scene> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/eth_ucy_excerpt");
    let scenes =
        sswnp_datasets::eth_ucy::load_dir(&dir, &Default::default()).expect("fixture windows");
    assert_eq!(scenes.len(), 18, "fixture changed");
    scenes
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec().unwrap()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn checkpoint_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("SSWNP_CHECKPOINT_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/checkpoints")
        })
        .join("graph-tern");
    dir.is_dir().then_some(dir)
}

/// The model to test with: the official ETH weights when present (realistic magnitudes),
/// otherwise a fresh initialisation.
fn test_model(device: &Device) -> GraphTern {
    let model = GraphTernConfig::new().init(device);
    match checkpoint_dir() {
        Some(dir) => load_checkpoint(model, &dir.join("eth_best.pth")).expect("eth checkpoint"),
        None => model,
    }
}

#[test]
fn parameter_count_is_the_checkpoints() {
    let model = GraphTernConfig::new().init(&Device::flex());
    assert_eq!(model.parameter_count(), 48_572);
    let blocks = |n: usize| n;
    assert_eq!(blocks(model.tpcnns.len()), 6);
    assert_eq!(model.trcnns.len(), 3);
}

#[test]
fn batched_forward_equals_one_window_at_a_time() {
    let device = Device::flex();
    let model = test_model(&device);
    let scenes = fixture_windows();
    let batch = PackedScenes::new(&scenes, &device).unwrap();
    let layout = batch.obs.layout.clone();
    assert!(
        layout.groups().len() >= 6,
        "want many window sizes, got {:?}",
        layout.counts()
    );
    let mut none = HostDraws::new(0); // nothing is drawn without DropEdge
    let fe = model.control_features(&batch.obs, false, &mut none);
    let (v_init, _) = model.control_points(fe.clone(), &layout);
    let samples = 5;
    let endpoints = HostDraws::new(11)
        .normal([samples, layout.total(), 2], &device)
        .mul_scalar(0.2);
    let refined = model.refine(&batch.obs, endpoints.clone(), false, &mut none);
    let (fe, v_init, initial, refined) = (fe, v_init, refined.initial, refined.refined);
    let mut worst = 0f32;
    for (i, (&s, &off)) in layout.order().iter().zip(layout.offsets()).enumerate() {
        let n = layout.counts()[i];
        let one = PackedScenes::new(&scenes[s..s + 1], &device).unwrap();
        let fe1 = model.control_features(&one.obs, false, &mut none);
        let (v1, _) = model.control_points(fe1.clone(), &one.obs.layout);
        let r1 = model.refine(
            &one.obs,
            endpoints.clone().narrow(1, off, n),
            false,
            &mut none,
        );
        let pairs = [
            (floats(fe.clone().narrow(3, off, n)), floats(fe1)),
            (floats(v_init.clone().narrow(0, off, n)), floats(v1)),
            (
                floats(initial.clone().narrow(2, off, n)),
                floats(r1.initial),
            ),
            (
                floats(refined.clone().narrow(2, off, n)),
                floats(r1.refined),
            ),
        ];
        for (a, b) in &pairs {
            worst = worst.max(max_abs_diff(a, b));
        }
    }
    assert!(
        worst < 1e-5,
        "batched and one-window outputs differ by {worst}"
    );
}

#[test]
fn predictor_path_packs_pads_and_unpacks_consistently() {
    let device = Device::flex();
    let model = test_model(&device);
    let scenes = fixture_windows();
    let picked: Vec<Scene> = [0usize, 9, 5, 12]
        .iter()
        .map(|&i| scenes[i].clone())
        .collect();
    let batch = SceneBatcher::default().batch_scenes(&picked, &device);
    let [s, a, _, _] = batch.observed.dims();
    let f = model.encode(&batch.observed);
    let feats = model.agent_features(&f);
    assert_eq!(feats.dims(), [s, a, model.feature_dim()]);
    assert_eq!(model.feature_dim(), 128);
    let feats = floats(feats);
    for (j, sc) in picked.iter().enumerate() {
        let single = SceneBatcher::default().batch_scenes(std::slice::from_ref(sc), &device);
        let one = floats(model.agent_features(&model.encode(&single.observed)));
        let row = &feats[j * a * 128..(j * a + sc.agents) * 128];
        assert!(max_abs_diff(row, &one) < 1e-5);
        // Padding agents get zero features.
        assert!(
            feats[(j * a + sc.agents) * 128..(j + 1) * a * 128]
                .iter()
                .all(|&v| v == 0.0)
        );
    }
    let k = 3;
    let out = model.decode(&f, k);
    assert_eq!(out.dims(), [s, a, k, 12, 2]);
    let out = floats(out);
    // Real agents start near their last observation; padding stays 0.
    for (j, sc) in picked.iter().enumerate() {
        for ag in 0..a {
            let base = ((j * a + ag) * k) * 24;
            if ag < sc.agents {
                let last = sc.past_at(ag, 7);
                let d = ((out[base] - last[0]).powi(2) + (out[base + 1] - last[1]).powi(2)).sqrt();
                assert!(
                    d < 2.0,
                    "first predicted step {d} m from the last observation"
                );
            } else {
                assert!(out[base..base + k * 24].iter().all(|&v| v == 0.0));
            }
        }
    }
}

/// Adds `eps · δ` to the parameters under `prefix` (δ drawn per parameter in traversal order).
struct Perturb {
    prefix: &'static str,
    eps: f32,
    path: Vec<String>,
    draws: HostDraws,
    device: Device,
}

impl ModuleMapper for Perturb {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if self.path.first().map(String::as_str) != Some(self.prefix) {
            return param;
        }
        let shape: [usize; D] = param.val().dims();
        let delta = self.draws.normal(shape, &self.device);
        let eps = self.eps;
        param.map(|t| t + delta.mul_scalar(eps))
    }
}

/// `Σ grad · δ` over the parameters under `prefix`, δ as in [`Perturb`].
struct Directional<'a> {
    prefix: &'static str,
    path: Vec<String>,
    draws: HostDraws,
    grads: &'a GradientsParams,
    device: Device,
    sum: f64,
}

impl ModuleVisitor for Directional<'_> {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.path.first().map(String::as_str) != Some(self.prefix) {
            return;
        }
        let shape: [usize; D] = param.val().dims();
        let delta = self.draws.normal(shape, &self.device);
        if let Some(g) = self.grads.get::<D>(param.id) {
            let g = g.to_device(&self.device);
            self.sum += (g * delta).sum().into_scalar::<f32>() as f64;
        }
    }
}

/// The training losses of `batch` with the random numbers of `draws`.
fn training_loss(
    model: &GraphTern,
    batch: &PackedScenes,
    draws: &mut impl Draws,
) -> super::GraphTernLoss {
    let fe = model.control_features(&batch.obs, true, draws);
    model.loss_from_features(
        fe,
        &batch.obs,
        batch.obs.last(),
        batch.future.clone(),
        true,
        draws,
    )
}

/// The training loss of a tiny batch with a fixed random stream.
fn tiny_loss(model: &GraphTern, batch: &PackedScenes, which: &str) -> Tensor<1> {
    let l = training_loss(model, batch, &mut HostDraws::new(2024));
    match which {
        "r" => l.r_loss,
        _ => l.total,
    }
}

/// The same number everywhere: a window's draws do not depend on the windows beside it.
struct ConstDraws;

impl Draws for ConstDraws {
    fn uniform<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        Tensor::full(shape, 0.7, device)
    }
    fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        Tensor::full(shape, 0.3, device)
    }
}

/// Every parameter's gradient of the training loss, flattened, in visiting order.
fn all_gradients(model: &GraphTern, batch: &PackedScenes) -> Vec<Vec<f32>> {
    struct Collect<'a> {
        grads: &'a GradientsParams,
        out: Vec<Vec<f32>>,
    }
    impl ModuleVisitor for Collect<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let n = param.val().shape().num_elements();
            self.out.push(match self.grads.get::<D>(param.id) {
                Some(g) => floats(g.reshape([n])),
                None => vec![0.0; n],
            });
        }
    }
    let loss = training_loss(model, batch, &mut ConstDraws);
    let grads = GradientsParams::from_grads(loss.total.backward(), model);
    let mut c = Collect {
        grads: &grads,
        out: Vec::new(),
    };
    model.visit(&mut c);
    c.out
}

/// What `--passes` rests on: the gradient of a batch is the sum of its parts' gradients (the
/// loss sums over windows), so one step over 128 windows may run as 8 passes of 16.
#[test]
fn a_batchs_gradient_is_the_sum_of_its_parts_gradients() {
    let ad = Device::flex().autodiff();
    let scenes = fixture_windows();
    let (a, b) = (
        vec![scenes[0].clone(), scenes[8].clone()],
        vec![scenes[3].clone(), scenes[12].clone()],
    );
    let both: Vec<Scene> = a.iter().chain(&b).cloned().collect();
    let model = test_model(&ad);
    let pack = |s: &[Scene]| PackedScenes::new(s, &ad).unwrap();
    let g_both = all_gradients(&model, &pack(&both));
    let g_a = all_gradients(&model, &pack(&a));
    let g_b = all_gradients(&model, &pack(&b));
    let mut nonzero = 0;
    for ((gab, ga), gb) in g_both.iter().zip(&g_a).zip(&g_b) {
        let sum: Vec<f32> = ga.iter().zip(gb).map(|(x, y)| x + y).collect();
        let scale = gab.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1e-6);
        nonzero += usize::from(scale > 1e-6);
        assert!(
            max_abs_diff(gab, &sum) <= 1e-4 * scale.max(1.0),
            "{} vs {}",
            max_abs_diff(gab, &sum),
            scale
        );
    }
    assert!(nonzero > g_both.len() / 2, "{nonzero} of {}", g_both.len());
}

#[test]
fn one_training_step_has_the_finite_difference_gradient() {
    let ad = Device::flex().autodiff();
    let plain = Device::flex();
    let scenes = fixture_windows();
    // Two small windows of different sizes (4 and 3 pedestrians).
    let tiny = vec![scenes[0].clone(), scenes[8].clone()];
    let model = test_model(&ad);
    let batch_ad = PackedScenes::new(&tiny, &ad).unwrap();
    let batch = PackedScenes::new(&tiny, &plain).unwrap();
    // The control branch learns from r_loss only (samples are not differentiable); the
    // refinement branch from the whole loss (m_loss; r_loss does not reach it).
    for (prefix, which) in [
        ("tp_mrgcns", "r"),
        ("tpcnns", "r"),
        ("st_mrgcns", "total"),
        ("trcnns", "total"),
    ] {
        let loss = tiny_loss(&model, &batch_ad, which);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let mut dir = Directional {
            prefix,
            path: vec![],
            draws: HostDraws::new(7),
            grads: &grads,
            device: plain.clone(),
            sum: 0.0,
        };
        model.visit(&mut dir);
        // Central differences carry an O(eps²) truncation error from the loss's curvature
        // (measured on tpcnns: 2.5 % at eps 1e-3, 1.2 % at 3e-4, 0.3 % at 1e-4); 2e-4 keeps it
        // well below the 2 % tolerance while the f32 rounding of a loss of ~70 stays ~0.02.
        let eps = 2e-4f32;
        let eval = |sign: f32| -> f64 {
            let m = model.valid().map(&mut Perturb {
                prefix,
                eps: sign * eps,
                path: vec![],
                draws: HostDraws::new(7),
                device: plain.clone(),
            });
            tiny_loss(&m, &batch, which).into_scalar::<f32>() as f64
        };
        let fd = (eval(1.0) - eval(-1.0)) / (2.0 * eps as f64);
        let rel = (fd - dir.sum).abs() / dir.sum.abs().max(1e-3);
        assert!(
            dir.sum.abs() > 1e-4,
            "{prefix}: vanishing directional gradient {}",
            dir.sum
        );
        assert!(
            rel < 0.02,
            "{prefix}: autodiff {} vs finite difference {fd}",
            dir.sum
        );
    }
    // r_loss does not reach the refinement branch.
    let grads = GradientsParams::from_grads(tiny_loss(&model, &batch_ad, "r").backward(), &model);
    let w = model.trcnns[0].c_conv.weight.clone();
    assert!(
        grads
            .get::<4>(w.id)
            .is_none_or(|g| g.abs().max().into_scalar::<f32>() == 0.0)
    );
    // The step itself: plain SGD, θ' = θ − lr·g.
    let lr = 1e-4;
    let loss = tiny_loss(&model, &batch_ad, "total");
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    let g = floats(grads.get::<4>(model.tpcnns[2].t_conv.weight.id).unwrap());
    let before = floats(model.tpcnns[2].t_conv.weight.val());
    let mut optim = SgdConfig::new().init();
    let stepped = optim.step(lr, model, grads);
    let after = floats(stepped.tpcnns[2].t_conv.weight.val());
    for ((b, a), g) in before.iter().zip(&after).zip(&g) {
        assert!((b - lr as f32 * g - a).abs() < 1e-7);
    }
}

#[test]
fn sswnp_noisy_view_rebuilds_the_graph_and_keeps_the_clean_anchor() {
    let device = Device::flex();
    let model = test_model(&device);
    let scenes = fixture_windows();
    let batch = SceneBatcher::default().batch_scenes(&scenes[..3], &device);
    let noise = HostDraws::new(3)
        .normal(batch.observed.past.dims(), &device)
        .mul_scalar(0.1);
    let noisy = batch.observed.with_past(
        batch.observed.past.clone() + noise * batch.observed.past_mask.clone().unsqueeze_dim(3),
    );
    let (c, n) = model.encode_views(&batch.observed, &noisy).into_pair();
    assert!(max_abs_diff(&floats(c.anchor.clone()), &floats(n.anchor.clone())) == 0.0);
    assert!(
        max_abs_diff(&floats(c.obs.last()), &floats(n.obs.last())) > 1e-3,
        "noisy anchor should move"
    );
    let (fc, fnz) = (
        floats(model.agent_features(&c)),
        floats(model.agent_features(&n)),
    );
    assert!(max_abs_diff(&fc, &fnz) > 1e-4, "Θ_fe ignores the noise");
    // The noisy graph is rebuilt from the noisy positions: relation 0 of the first window at
    // frame 0 is the distance of its first two (noisy) pedestrians.
    let abs = floats(n.obs.abs.clone());
    let off = n.obs.layout.offsets()[0];
    let (p0, p1) = (
        &abs[off * 16..off * 16 + 2],
        &abs[(off + 1) * 16..(off + 1) * 16 + 2],
    );
    let want = ((p0[0] - p1[0]).powi(2) + (p0[1] - p1[1]).powi(2)).sqrt();
    let g = &n.obs.adj.groups[0];
    let n0 = g.dims()[4];
    let got = floats(g.clone())[1]; // [0, 0, rel 0, t 0, i 0, j 1]
    assert!(n0 >= 2 && (got - want).abs() < 1e-5, "{got} vs {want}");
    let clean = floats(c.obs.adj.groups[0].clone())[1];
    assert!(
        (clean - got).abs() > 1e-4,
        "the graph did not change with the noise"
    );
}

#[test]
fn pth_and_safetensors_checkpoints_load_the_same_weights() {
    let Some(dir) = checkpoint_dir() else {
        eprintln!("SKIP: no Graph-TERN checkpoints (set SSWNP_CHECKPOINT_DIR)");
        return;
    };
    let device = Device::flex();
    for split in ["eth", "hotel", "univ", "zara1", "zara2"] {
        let a = load_checkpoint(
            GraphTernConfig::new().init(&device),
            &dir.join(format!("{split}_best.pth")),
        )
        .unwrap();
        let b = load_checkpoint(
            GraphTernConfig::new().init(&device),
            &dir.join(format!("{split}_best.safetensors")),
        )
        .unwrap();
        let w = |m: &GraphTern| {
            let mut v = floats(m.trcnns[0].c_conv.weight.val());
            v.extend(floats(m.tp_mrgcns[0].tcn_act.alpha.val()));
            v.extend(floats(m.tpcnns[5].res_conv.as_ref().unwrap().weight.val()));
            v
        };
        assert_eq!(w(&a), w(&b), "{split}");
        // PReLU slopes are learnt away from their 0.25 initialisation.
        assert_ne!(floats(a.tpcnns[0].t_act.alpha.val()), vec![0.25], "{split}");
    }
    let wrong = dir.join("does_not_exist.pth");
    assert!(load_checkpoint(GraphTernConfig::new().init(&device), &wrong).is_err());
}

#[test]
fn temporary_windowing_agrees_with_the_datasets_crate() {
    use sswnp_datasets::eth_ucy::{EthSplit, EthUcyConfig, Part, load_part};
    let data = std::env::var_os("SSWNP_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/datasets"));
    if !data.join("eth_ucy").is_dir() {
        eprintln!(
            "SKIP: no eth_ucy under {} (set SSWNP_DATA_DIR)",
            data.display()
        );
        return;
    }
    for split in [EthSplit::Eth, EthSplit::Hotel] {
        let theirs = load_part(&data, split, Part::Test, &EthUcyConfig::default())
            .unwrap()
            .scenes;
        let ours = sswnp_datasets::eth_ucy::load_dir(
            &split.dir(&data, Part::Test),
            &EthUcyConfig::default(),
        )
        .unwrap();
        assert_eq!(ours.len(), theirs.len(), "{split:?}");
        for (a, b) in ours.iter().zip(&theirs) {
            assert_eq!(a.meta.agent_ids, b.meta.agent_ids);
            assert_eq!((&a.past, &a.future), (&b.past, &b.future));
        }
    }
}

#[test]
fn trains_b_and_b_plus_sswnp_through_the_sswnp_training_loop() {
    use sswnp::SswnpConfig;
    use sswnp::train::{EpochLogRenderer, FitOptions, fit};
    let device = Device::flex();
    let ad = device.clone().autodiff();
    let scenes = fixture_windows();
    let train = Arc::new(scenes[..8].to_vec());
    let valid = Arc::new(scenes[10..14].to_vec());
    let mut cfg = super::GraphTernTrainingConfig::new()
        .with_epochs(2)
        .with_batch_windows(4)
        .with_pass_windows(2)
        .to_sswnp(5);
    // Two backward passes of 2 windows per optimiser step, as the default 8 × 16.
    assert_eq!((cfg.batch_size, cfg.grad_accumulation), (2, 2));
    cfg.valid_k = 3;
    let eth = super::paper_sswnp_defaults("eth").unwrap();
    for sswnp in [
        SswnpConfig::baseline(),
        SswnpConfig::new(eth.omega, eth.lambda),
    ] {
        let dir = tempfile::tempdir().unwrap();
        ad.seed(5);
        let model = sswnp
            .init(GraphTernConfig::new().init(&ad), 8, &ad)
            .unwrap();
        let opts = FitOptions {
            dir: dir.path().to_path_buf(),
            resume: false,
            renderer: Some(Box::new(EpochLogRenderer::new(
                Box::new(std::io::sink()),
                "graph-tern",
            ))),
        };
        let (best, report) = fit(model, train.clone(), valid.clone(), &cfg, opts, &device).unwrap();
        assert!(
            (1..=2).contains(&report.best_epoch) && report.best_valid_loss.is_finite(),
            "{report:?}"
        );
        let batch = SceneBatcher::default().batch_scenes(&valid[..2], &device);
        let out = best.predict(&batch.observed, 4);
        assert_eq!(out.dims()[2..], [4, 12, 2]);
        assert!(floats(out).iter().all(|v| v.is_finite()));
    }
}

/// Checks that every parameter's gradient is finite.
/// The training losses of `batch` under `gmm` (guided endpoints, refinement with DropEdge,
/// per-window losses with outlier rejection) and the largest |endpoint| drawn.
fn training_losses(
    model: &GraphTern,
    batch: &PackedScenes,
    gmm: &super::gmm::ControlPointGmm,
    draws: &mut HostDraws,
) -> (super::model::GraphTernLoss, f32) {
    let [p, _, _, _] = gmm.mu.dims();
    let future = batch.future.clone();
    let rel = crate::common::displacement::future_rel(
        future.clone(),
        batch.obs.last().reshape([p, 1, 2]),
        1,
    );
    let dest = rel.clone().mean_dim(1).reshape([p, 2]);
    let (endpoints, valid) = model.guided_endpoints(gmm, &batch.obs, dest, model.samples, draws);
    let largest = floats(non_nan_abs(endpoints.clone()).max())[0];
    let refined = model.refine(&batch.obs, endpoints, true, draws);
    let l = model.window_losses(gmm, &refined, valid, future, rel, &batch.obs.layout, true);
    (l, largest)
}

fn non_nan_abs(x: Tensor<3>) -> Tensor<3> {
    let nan = x.clone().is_nan();
    x.abs().mask_fill(nan, 0.0)
}

fn assert_every_gradient_finite(model: &GraphTern, total: Tensor<1>) {
    let grads = GradientsParams::from_grads(total.backward(), model);
    let mut v = AllFinite {
        grads: &grads,
        bad: 0,
        seen: 0,
    };
    model.visit(&mut v);
    assert!(v.seen > 10, "too few gradients: {}", v.seen);
    assert_eq!(
        v.bad, 0,
        "{} of {} parameter gradients are not finite",
        v.bad, v.seen
    );
}

struct AllFinite<'a> {
    grads: &'a GradientsParams,
    bad: usize,
    seen: usize,
}

impl ModuleVisitor for AllFinite<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.seen += 1;
            if !g
                .clone()
                .is_nan()
                .bool_or(g.is_inf())
                .any()
                .into_scalar::<bool>()
            {
                return;
            }
            self.bad += 1;
        }
    }
}

#[test]
fn a_skipped_non_finite_window_leaves_every_gradient_of_a_mixed_batch_finite() {
    // Regression: on the packed axis, one window whose loss is non-finite (and skipped) used to
    // make every shared weight's gradient NaN (0 · inf in the GMM log density and NaN
    // refinement activations of that window).
    let ad = Device::flex().autodiff();
    let scenes = fixture_windows();
    let counts: Vec<usize> = scenes.iter().map(|s| s.agents).collect();
    let mut picked: Vec<Scene> = Vec::new();
    let mut sizes = std::collections::BTreeSet::new();
    for (s, &n) in scenes.iter().zip(&counts) {
        if sizes.insert(n) || picked.len() < 6 {
            picked.push(s.clone());
        }
    }
    let batch = PackedScenes::new(&picked, &ad).unwrap();
    assert!(
        batch.obs.layout.groups().len() >= 2,
        "need windows of mixed sizes: {counts:?}"
    );
    let model = test_model(&ad);
    let mut draws = HostDraws::new(11);
    let fe = model.control_features(&batch.obs, true, &mut draws);
    let (_, mut gmm) = model.control_points(fe, &batch.obs.layout);
    // Make one pedestrian of the second group's first window overflow: σ = exp(100) = inf for
    // one component (sampling) and exp(-(-100)) = inf for another (log density).
    let g = &batch.obs.layout.groups()[1];
    let [p, k, m, _] = gmm.mu.dims();
    let mut shift = vec![0.0f32; p * k * m * 2];
    for kk in 0..k {
        let base = ((g.offset * k + kk) * m) * 2;
        shift[base] = 100.0;
        shift[base + 2] = -100.0;
    }
    let shift = Tensor::<4>::from_data(TensorData::new(shift, [p, k, m, 2]), &ad);
    gmm.log_sigma = gmm.log_sigma.clone() + shift;
    // Heavy logits on the overflowing component so that draws pick it.
    let mut lg = vec![0.0f32; p * k * m];
    for kk in 0..k {
        lg[(g.offset * k + kk) * m] = 50.0;
    }
    gmm.logits = gmm.logits.clone() + Tensor::<3>::from_data(TensorData::new(lg, [p, k, m]), &ad);
    let (l, _) = training_losses(&model, &batch, &gmm, &mut draws);
    let pw = floats(l.per_window.clone());
    let w = g.first;
    assert!(
        !pw[w].is_finite(),
        "the forced window should be skipped: {pw:?}"
    );
    assert!(
        pw.iter().enumerate().all(|(i, v)| i == w || v.is_finite()),
        "{pw:?}"
    );
    assert!(l.total.clone().into_scalar::<f32>().is_finite());
    assert_every_gradient_finite(&model, l.total);
}

#[test]
fn a_wild_but_finite_endpoint_sample_leaves_its_window_scored_and_every_gradient_finite() {
    // Regression (eth, training from scratch, epoch 1 step 14): an untrained GMM drew an
    // endpoint displacement of ~1e16 m per frame; the refinement's activations of that sample
    // overflowed to inf, its MSE was multiplied by `valid = 0` (outside the guided radius), and
    // `0 · inf` made the gradient of every refinement weight NaN although the loss was finite.
    let ad = Device::flex().autodiff();
    let scenes = fixture_windows();
    let picked: Vec<Scene> = scenes.into_iter().take(6).collect();
    let batch = PackedScenes::new(&picked, &ad).unwrap();
    let model = test_model(&ad);
    let mut draws = HostDraws::new(5);
    let fe = model.control_features(&batch.obs, true, &mut draws);
    let (_, mut gmm) = model.control_points(fe, &batch.obs.layout);
    // One pedestrian's first component far away, and almost all of its weight.
    let [p, k, m, _] = gmm.mu.dims();
    let mut far = vec![0.0f32; p * k * m * 2];
    let mut lg = vec![0.0f32; p * k * m];
    for kk in 0..k {
        far[(kk * m) * 2] = 1e30;
        lg[kk * m] = 50.0;
    }
    gmm.mu = gmm.mu.clone() + Tensor::<4>::from_data(TensorData::new(far, [p, k, m, 2]), &ad);
    gmm.logits = gmm.logits.clone() + Tensor::<3>::from_data(TensorData::new(lg, [p, k, m]), &ad);
    let (l, largest) = training_losses(&model, &batch, &gmm, &mut draws);
    assert!(largest > 1e20, "the test needs a wild sample: {largest}");
    let pw = floats(l.per_window.clone());
    assert!(pw.iter().all(|v| v.is_finite()), "{pw:?}");
    assert_every_gradient_finite(&model, l.total);
}

#[test]
fn a_batch_whose_every_window_is_skipped_has_a_nan_loss_not_zero() {
    // A blown-up model (eth from scratch, epoch 3: every mixture overflowing) made every window
    // non-finite; their masked sum was 0, so the run trained on for hours with zero gradients
    // and the guard never fired.
    let ad = Device::flex().autodiff();
    let picked: Vec<Scene> = fixture_windows().into_iter().take(4).collect();
    let batch = PackedScenes::new(&picked, &ad).unwrap();
    let model = test_model(&ad);
    let mut draws = HostDraws::new(9);
    let fe = model.control_features(&batch.obs, true, &mut draws);
    let (_, mut gmm) = model.control_points(fe, &batch.obs.layout);
    gmm.log_sigma = gmm.log_sigma.clone().add_scalar(100.0); // σ = inf everywhere
    let (l, _) = training_losses(&model, &batch, &gmm, &mut draws);
    let pw = floats(l.per_window.clone());
    assert!(pw.iter().all(|v| !v.is_finite()), "{pw:?}");
    assert!(l.total.into_scalar::<f32>().is_nan());
}

/// The AAAI sampler with one round (no selection) and no pruning is K i.i.d. draws from the
/// whole mixtures, drawn in the same order: it must give the `iid` protocol's numbers exactly;
/// with the paper's settings it must not.
#[test]
fn the_aaai_sampler_without_rounds_or_pruning_is_the_iid_sampler() {
    use super::eval::{EvalConfig, Protocol, evaluate_with};
    let device = Device::flex();
    let model = test_model(&device);
    let scenes = fixture_windows();
    // Host draws: the device RNG is shared with the tests running beside this one.
    let run = |cfg: EvalConfig| {
        let cfg = cfg.with_repeats(2);
        let r = evaluate_with(&model, &scenes, &cfg, &device, &mut HostDraws::new(3)).unwrap();
        (r.min_ade, r.min_fde)
    };
    let iid = run(EvalConfig::new(Protocol::Iid));
    let bare = run(EvalConfig::new(Protocol::Aaai).with_rounds(1).with_prune(0));
    let paper = run(EvalConfig::new(Protocol::Aaai));
    assert_eq!(bare, iid);
    assert_ne!(paper, iid);
}
