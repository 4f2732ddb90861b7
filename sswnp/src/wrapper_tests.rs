//! Tests of `Sswnp<P>` with a tiny predictor defined here (the crate itself knows no model).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::Distribution;

use crate::eval::{EvalOptions, evaluate};
use crate::noise::sample_waypoint_noise;
use crate::scene::{Observed, Scene, SceneBatcher, SceneMeta, Target};
use crate::wrapper::materialize;
use crate::{Predictor, SswnpConfig, SswnpConfigError};

/// Linear encoder of the flattened past, linear decoder; its loss has a random term so that any
/// extra random draw by the wrapper would change it.
#[derive(Module, Debug)]
struct Tiny {
    enc: Linear,
    dec: Linear,
    #[module(skip)]
    jitter: bool,
}

impl Tiny {
    /// The same model with a deterministic loss.
    fn without_jitter(mut self) -> Self {
        self.jitter = false;
        self
    }
}

#[derive(Clone)]
struct TinyF {
    h: Tensor<3>,
    last: Tensor<3>,
}

fn tiny(device: &Device) -> Tiny {
    let t = Tiny {
        enc: LinearConfig::new(8, 6).init(device),
        dec: LinearConfig::new(6, 6).init(device),
        jitter: true,
    };
    materialize(&t);
    t
}

impl Predictor for Tiny {
    type Features = TinyF;
    fn feature_dim(&self) -> usize {
        6
    }
    fn encode(&self, o: &Observed) -> TinyF {
        let [s, a, t, _] = o.dims();
        let last = o.past.clone().narrow(2, t - 1, 1).reshape([s, a, 2]);
        TinyF {
            h: self
                .enc
                .forward(o.past.clone().reshape([s, a, t * 2]))
                .tanh(),
            last,
        }
    }
    fn agent_features(&self, f: &TinyF) -> Tensor<3> {
        f.h.clone()
    }
    fn decode(&self, f: &TinyF, k: usize) -> Tensor<5> {
        let [s, a, _] = f.h.dims();
        let mean = self.dec.forward(f.h.clone()).reshape([s, a, 1, 3, 2])
            + f.last.clone().unsqueeze_dims::<5>(&[2, 3]);
        let eps = Tensor::<5>::random(
            [s, a, k, 3, 2],
            Distribution::Normal(0.0, 1.0),
            &f.h.device(),
        );
        mean + eps.mul_scalar(0.1)
    }
    fn loss(&self, f: &TinyF, t: &Target) -> Tensor<1> {
        let [s, a, _] = f.h.dims();
        let pred = self.dec.forward(f.h.clone()).reshape([s, a, 3, 2])
            + f.last.clone().unsqueeze_dim::<4>(2);
        let mse = (pred.clone() - t.future.clone()).square().mean();
        if !self.jitter {
            return mse;
        }
        let jitter =
            Tensor::<4>::random([s, a, 3, 2], Distribution::Normal(0.0, 1.0), &f.h.device());
        mse + (pred * jitter).mean().mul_scalar(0.01)
    }
}

/// Flex's RNG is global to the process: tests that seed and then draw hold this lock so that a
/// test running in parallel cannot take numbers in between.
static RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn rng_lock() -> std::sync::MutexGuard<'static, ()> {
    RNG.lock().unwrap_or_else(|e| e.into_inner())
}

fn scenes() -> Vec<Scene> {
    // Two scenes with 2 and 1 agents: the second is padded.
    let mk = |agents: usize, off: f32| {
        let past = (0..agents * 4)
            .map(|i| [off + i as f32 * 0.3, 0.1 * i as f32])
            .collect();
        let future = (0..agents * 3)
            .map(|i| [off + 2.0 + i as f32 * 0.3, 0.2 * i as f32])
            .collect();
        Scene::complete(4, 3, 0.4, past, future, SceneMeta::default())
    };
    vec![mk(2, 0.0), mk(1, 5.0)]
}

fn grads_of(model: &Tiny, loss: Tensor<1>) -> (Vec<f32>, Vec<f32>) {
    let g = loss.backward();
    let e = model
        .enc
        .weight
        .val()
        .grad(&g)
        .map(|t| t.into_data().try_to_vec::<f32>().unwrap())
        .unwrap_or_default();
    let d = model
        .dec
        .weight
        .val()
        .grad(&g)
        .map(|t| t.into_data().try_to_vec::<f32>().unwrap())
        .unwrap_or_default();
    (e, d)
}

#[test]
fn with_sc_and_np_off_it_is_exactly_the_base_model() {
    let _rng = rng_lock();
    let device = Device::flex().autodiff();
    device.seed(3);
    let base = tiny(&device);
    let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);

    device.seed(11);
    let plain = base.loss(&base.encode(&batch.observed), &batch.target);
    let plain_v = plain.clone().into_scalar::<f32>();
    let plain_g = grads_of(&base, plain);

    let wrapped = SswnpConfig::baseline()
        .init(base.clone(), 4, &device)
        .unwrap();
    device.seed(11);
    let l = wrapped.forward_train(batch.clone());
    assert_eq!(l.total.clone().into_scalar::<f32>(), plain_v);
    assert_eq!(grads_of(&wrapped.predictor, l.total), plain_g);
    assert!(wrapped.head.is_none());

    // And the SSWNP path does change the loss (so the equality above is not vacuous).
    let on = SswnpConfig::new(0.5, 1.0).init(base, 4, &device).unwrap();
    device.seed(11);
    assert_ne!(on.forward_train(batch).total.into_scalar::<f32>(), plain_v);
}

#[test]
fn the_head_and_the_encoder_receive_noise_prediction_gradients() {
    let _rng = rng_lock();
    let device = Device::flex().autodiff();
    device.seed(5);
    let m = SswnpConfig::new(0.1, 1.0)
        .with_consistency(false)
        .init(tiny(&device), 4, &device)
        .unwrap();
    let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
    let l = m.forward_train(batch);
    let g = l.ss.backward();
    let head = m.head.as_ref().unwrap();
    let nonzero = |t: Option<Tensor<2>>| {
        t.map(|t| t.abs().sum().into_scalar::<f32>() > 0.0)
            .unwrap_or(false)
    };
    let mut head_has_grad = false;
    head.visit(&mut GradProbe {
        grads: &g,
        found: &mut head_has_grad,
    });
    assert!(head_has_grad, "the noise head got no gradient from L_ss");
    assert!(
        nonzero(m.predictor.enc.weight.val().grad(&g)),
        "Θ_fe got no gradient from L_ss"
    );
    assert!(
        m.predictor.dec.weight.val().grad(&g).is_none(),
        "Θ_sup must not get L_ss gradients"
    );
}

struct GradProbe<'a> {
    grads: &'a burn::tensor::Gradients,
    found: &'a mut bool,
}

impl burn::module::ModuleVisitor for GradProbe<'_> {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        if let Some(g) = param.val().grad(self.grads)
            && g.abs().sum().into_scalar::<f32>() > 0.0
        {
            *self.found = true;
        }
    }
}

#[test]
fn padding_is_never_noised_and_omega_zero_is_zero() {
    let _rng = rng_lock();
    let device = Device::flex();
    device.seed(1);
    let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
    let o = &batch.observed;
    let phi = sample_waypoint_noise(o, o.past_mask.clone(), 1.0);
    let v = phi.into_data().try_to_vec::<f32>().unwrap();
    // Layout [2 scenes, 2 agents, 4 steps, 2]: scene 1 agent 1 is padding.
    let pad = &v[(2 + 1) * 8..(2 + 2) * 8];
    assert!(pad.iter().all(|&x| x == 0.0), "{pad:?}");
    assert!(v[..8].iter().all(|&x| x != 0.0));
    // A noise mask that excludes agent 0 of scene 0 is honoured too.
    let mut m = vec![1f32; 16];
    m[..4].fill(0.0);
    let nm = Tensor::<3>::from_data(TensorData::new(m, [2, 2, 4]), &device);
    let v = sample_waypoint_noise(o, nm, 1.0)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert!(v[..8].iter().all(|&x| x == 0.0) && v[8..16].iter().all(|&x| x != 0.0));
    let zero = sample_waypoint_noise(o, o.past_mask.clone(), 0.0)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert!(zero.iter().all(|&x| x == 0.0));
}

#[test]
fn inference_is_deterministic_and_never_noised() {
    let _rng = rng_lock();
    let device = Device::flex();
    device.seed(2);
    let base = tiny(&device);
    let m = SswnpConfig::new(5.0, 1.0)
        .init(base.clone(), 4, &device)
        .unwrap();
    let opts = EvalOptions {
        k: 4,
        ..Default::default()
    };
    let run = || evaluate::<Tiny, std::io::Sink>(&m, &scenes(), &opts, &device, None).unwrap();
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    // The wrapped model's samples equal the bare predictor's under the same seed: ω = 5 m
    // noise would be visible if it leaked into inference.
    let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
    device.seed(9);
    let wrapped = m
        .predict(&batch.observed, 4)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    device.seed(9);
    let bare = base
        .decode(&base.encode(&batch.observed), 4)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert_eq!(wrapped, bare);
    let other = evaluate::<Tiny, std::io::Sink>(
        &m,
        &scenes(),
        &EvalOptions {
            seed: 1,
            ..opts.clone()
        },
        &device,
        None,
    )
    .unwrap();
    assert_ne!(a, other, "the seed must matter");
}

#[test]
fn config_errors_name_the_field() {
    let device = Device::flex();
    for (cfg, field) in [
        (SswnpConfig::new(f64::NAN, 0.1), "sswnp.omega"),
        (SswnpConfig::new(0.1, -1.0), "sswnp.lambda"),
        (SswnpConfig::new(f64::INFINITY, 0.1), "sswnp.omega"),
    ] {
        let err = cfg.init(tiny(&device), 4, &device).unwrap_err();
        assert!(err.to_string().contains(field), "{err}");
    }
    assert_eq!(
        SswnpConfig::new(0.1, 0.1)
            .with_head_hidden(vec![0])
            .validate(),
        Err(SswnpConfigError::InvalidHead(vec![0]))
    );
}

#[test]
fn device_seed_reproduces_draws() {
    let _rng = rng_lock();
    // The whole determinism story rests on this: a reseeded device repeats its draws.
    for device in [Device::flex(), Device::flex().autodiff()] {
        let draw = || {
            Tensor::<1>::random([6], Distribution::Normal(0.0, 1.0), &device)
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()
        };
        device.seed(4);
        let a = draw();
        device.seed(4);
        assert_eq!(a, draw(), "{device:?}");
    }
}

#[test]
fn scene_summed_noise_loss_is_the_sum_of_per_scene_losses() {
    use crate::noise::{masked_mse, masked_mse_scene_sum};
    let device = Device::flex();
    let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
    let am = batch.observed.past_mask.clone();
    let pred = batch.observed.past.clone();
    let zero = pred.zeros_like();
    let summed: f32 = masked_mse_scene_sum(pred.clone(), zero.clone(), am.clone()).into_scalar();
    // By hand: scene 0 has 2 agents, scene 1 has 1 (its padding must not count).
    let one = |s: usize| -> f32 {
        let p = pred.clone().narrow(0, s, 1);
        let m = am.clone().narrow(0, s, 1);
        masked_mse(p.clone(), p.zeros_like(), m).into_scalar()
    };
    assert!(
        (summed - (one(0) + one(1))).abs() < 1e-4,
        "{summed} vs {}",
        one(0) + one(1)
    );
    let mean: f32 = masked_mse(pred, zero, am).into_scalar();
    assert!(
        (mean - summed).abs() > 1e-3,
        "the two reductions must differ on this batch"
    );
}

#[test]
fn stacked_head_loss_equals_the_two_mses() {
    use crate::noise::masked_mse;
    let _rng = rng_lock();
    let device = Device::flex().autodiff();
    device.seed(21);
    let m = SswnpConfig::new(0.2, 1.0)
        .with_consistency(false)
        .init(tiny(&device), 4, &device)
        .unwrap();
    let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
    device.seed(8);
    let got: f32 = m.forward_train(batch.clone()).ss.into_scalar();
    // The same draws by hand: Φ first, then the two MSEs separately.
    device.seed(8);
    let o = &batch.observed;
    let phi = sample_waypoint_noise(o, o.past_mask.clone(), 0.2);
    let noisy = o.with_past(o.past.clone() + phi.clone());
    let head = m.head.as_ref().unwrap();
    let p = &m.predictor;
    let hc = head.forward(p.agent_features(&p.encode(o)));
    let hn = head.forward(p.agent_features(&p.encode(&noisy)));
    let want: f32 = (masked_mse(hc.clone(), hc.zeros_like(), o.past_mask.clone())
        + masked_mse(hn, phi, o.past_mask.clone()))
    .into_scalar();
    assert!(
        (got - want).abs() < 1e-6 * want.abs().max(1.0),
        "{got} vs {want}"
    );
}

#[test]
fn test_noise_zero_is_clean_and_noise_is_seeded() {
    let _rng = rng_lock();
    let device = Device::flex();
    device.seed(2);
    let m = SswnpConfig::baseline()
        .init(tiny(&device), 4, &device)
        .unwrap();
    let opts = EvalOptions {
        k: 4,
        ..Default::default()
    };
    let run = |o: &EvalOptions| evaluate::<Tiny, std::io::Sink>(&m, &scenes(), o, &device, None);
    let clean = run(&opts).unwrap();
    assert_eq!(clean.test_noise, 0.0);
    let zero = run(&EvalOptions {
        test_noise: 0.0,
        ..opts.clone()
    })
    .unwrap();
    assert_eq!(clean, zero);
    let noisy_opts = EvalOptions {
        test_noise: 0.5,
        ..opts.clone()
    };
    let noisy = run(&noisy_opts).unwrap();
    assert_eq!(noisy.test_noise, 0.5);
    assert_ne!(
        noisy.overall, clean.overall,
        "0.5 m of input noise must show"
    );
    assert_eq!(noisy, run(&noisy_opts).unwrap(), "same seed, same noise");
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = run(&EvalOptions {
            test_noise: bad,
            ..opts.clone()
        })
        .unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("test_noise"), "{e}");
    }
    // Collisions are scored for every evaluated agent (ETH-style scenes, no primary).
    assert_eq!(clean.collisions.primaries, 3);
    assert_eq!(clean.collisions.with_neighbours, 2);
}

#[test]
fn noisy_scene_noises_valid_observed_points_only() {
    use crate::eval::noisy_scene;
    let mut sc = scenes()[0].clone();
    // Agent 1 misses its first two observed points (placeholders at 0).
    for t in 0..2 {
        sc.past_valid[4 + t] = false;
        sc.past[4 + t] = [0.0, 0.0];
    }
    assert_eq!(noisy_scene(&sc, 0.0, 3), sc);
    let a = noisy_scene(&sc, 0.1, 3);
    assert_eq!(a, noisy_scene(&sc, 0.1, 3));
    assert_ne!(a, noisy_scene(&sc, 0.1, 4));
    assert_eq!(a.future, sc.future);
    assert_eq!(a.past_valid, sc.past_valid);
    for (i, (p, q)) in a.past.iter().zip(&sc.past).enumerate() {
        if sc.past_valid[i] {
            assert_ne!(p, q, "point {i} is valid and must be noised");
        } else {
            assert_eq!(p, q, "point {i} is missing and must stay as it is");
        }
    }
    // The draws are N(0, ω²): mean ≈ 0, std ≈ ω over many points.
    let n = 20_000;
    let big = Scene::complete(
        n,
        1,
        0.4,
        vec![[1.0, -2.0]; n],
        vec![[0.0, 0.0]],
        SceneMeta::default(),
    );
    let noisy = noisy_scene(&big, 0.3, 11);
    let d: Vec<f64> = noisy
        .past
        .iter()
        .flat_map(|p| [p[0] as f64 - 1.0, p[1] as f64 + 2.0])
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let std = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
    assert!(mean.abs() < 0.01, "mean {mean}");
    assert!((std - 0.3).abs() < 0.01, "std {std}");
}

#[test]
fn predictions_record_the_noisy_observation() {
    use crate::eval::{PredictionRecord, PredictionWriter, noisy_scene, test_noise_seed};
    let _rng = rng_lock();
    let device = Device::flex();
    device.seed(2);
    let m = SswnpConfig::baseline()
        .init(tiny(&device), 4, &device)
        .unwrap();
    let write_bs = |omega: f64, batch_size: usize| -> Vec<PredictionRecord> {
        let opts = EvalOptions {
            k: 2,
            test_noise: omega,
            batch_size,
            ..Default::default()
        };
        let mut w = PredictionWriter::new(Vec::new(), 2, 4, 3, 0.4, "tiny", "synthetic", "test", 0)
            .unwrap();
        evaluate(&m, &scenes(), &opts, &device, Some(&mut w)).unwrap();
        let bytes = w.finish().unwrap();
        String::from_utf8(bytes)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let write = |omega: f64| write_bs(omega, 64);
    let clean = write(0.0);
    assert_eq!(clean.len(), 3);
    assert!(clean.iter().all(|r| r.noisy_past.is_none()));
    let noisy = write(0.2);
    let want = noisy_scene(&scenes()[1], 0.2, test_noise_seed(0, 1));
    let last = noisy.last().unwrap();
    assert_eq!(
        last.past,
        scenes()[1].past,
        "`past` stays the clean observation"
    );
    assert_eq!(last.noisy_past.as_deref(), Some(&want.past[..]));
    // A scene's noise depends on its index in the list, not on the batch it falls in.
    let one_by_one = write_bs(0.2, 1);
    for (a, b) in noisy.iter().zip(&one_by_one) {
        assert_eq!(a.noisy_past, b.noisy_past);
    }
}

#[test]
fn back_propagating_the_views_apart_gives_the_gradient_of_l_total() {
    use burn::optim::{GradientsAccumulator, GradientsParams};
    let _rng = rng_lock();
    let device = Device::flex().autodiff();
    device.seed(3);
    let m = SswnpConfig::new(0.1, 0.5)
        .init(tiny(&device), 4, &device)
        .unwrap();
    let batch = || SceneBatcher::default().batch_scenes(&scenes(), &device);
    device.seed(11);
    let joint = m.forward_train(batch());
    let total = joint.total.clone().into_scalar::<f32>();
    let want = GradientsParams::from_grads(joint.total.backward(), &m);
    device.seed(11);
    let mut acc = GradientsAccumulator::new();
    let mut parts = Vec::new();
    m.train_by_view(batch(), |part| {
        let t = part.total(0.5, 1.0);
        parts.push(t.clone().into_scalar::<f32>());
        acc.accumulate(&m, GradientsParams::from_grads(t.backward(), &m));
        true
    });
    let got = acc.grads();
    assert_eq!(parts.len(), 2, "the clean and the noisy part");
    assert!(
        (parts.iter().sum::<f32>() - total).abs() < 1e-5 * total.abs().max(1.0),
        "{parts:?} vs {total}"
    );
    struct Diff<'a> {
        a: &'a GradientsParams,
        b: &'a GradientsParams,
        max: f32,
        seen: usize,
    }
    impl burn::module::ModuleVisitor for Diff<'_> {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            if let (Some(a), Some(b)) = (self.a.get::<D>(param.id), self.b.get::<D>(param.id)) {
                self.seen += 1;
                self.max = self.max.max((a - b).abs().max().into_scalar::<f32>());
            }
        }
    }
    let mut d = Diff {
        a: &want,
        b: &got,
        max: 0.0,
        seen: 0,
    };
    m.visit(&mut d);
    // enc, dec and the head's three layers, weights and biases.
    assert_eq!(d.seen, 10, "every parameter has a gradient in both");
    assert!(d.max < 1e-6, "max gradient difference {}", d.max);
}

/// Predicts the last observed point at every future step: its loss depends on the anchor
/// alone, so how the wrapper anchors the noisy view shows in the noisy view's `L_tp`.
#[derive(Module, Debug)]
struct LastPoint {
    enc: Linear,
    #[module(skip)]
    clean_anchor: bool,
}

impl Predictor for LastPoint {
    type Features = TinyF;
    fn feature_dim(&self) -> usize {
        6
    }
    fn encode(&self, o: &Observed) -> TinyF {
        let [s, a, t, _] = o.dims();
        TinyF {
            h: self.enc.forward(o.past.clone().reshape([s, a, t * 2])),
            last: o.past.clone().narrow(2, t - 1, 1).reshape([s, a, 2]),
        }
    }
    fn agent_features(&self, f: &TinyF) -> Tensor<3> {
        f.h.clone()
    }
    fn decode(&self, f: &TinyF, k: usize) -> Tensor<5> {
        let [s, a, _] = f.last.dims();
        f.last
            .clone()
            .reshape([s, a, 1, 1, 2])
            .expand([s, a, k, 3, 2])
    }
    fn loss(&self, f: &TinyF, t: &Target) -> Tensor<1> {
        let [s, a, _] = f.last.dims();
        let pred = f.last.clone().reshape([s, a, 1, 2]).expand([s, a, 3, 2]);
        ((pred - t.future.clone()) * t.future_mask.clone().unsqueeze_dim::<4>(3))
            .square()
            .sum()
    }
    fn keeps_clean_anchor(&self) -> bool {
        self.clean_anchor
    }
}

/// The clean and the noisy view's `L_tp` of one training step of `LastPoint` at ω = 0.5.
fn view_losses(anchor: crate::NoisyAnchor, seed: u64) -> (f32, f32) {
    let device = Device::flex().autodiff();
    device.seed(seed);
    let m = LastPoint {
        enc: LinearConfig::new(8, 6).init(&device),
        clean_anchor: false,
    };
    let w = SswnpConfig::new(0.5, 0.0)
        .with_noise_prediction(false)
        .with_anchor(anchor)
        .init(m, 4, &device)
        .unwrap();
    let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
    let (mut clean, mut noisy) = (None, None);
    w.train_by_view(batch, |part| {
        clean = clean.take().or(part.clean.map(|t| t.into_scalar::<f32>()));
        noisy = noisy.take().or(part.noisy.map(|t| t.into_scalar::<f32>()));
        true
    });
    (clean.unwrap(), noisy.unwrap())
}

#[test]
fn each_anchoring_scores_the_noisy_view_as_its_definition_says() {
    let _rng = rng_lock();
    // The paper's: a noised last point scored against the clean future costs more, in
    // expectation: by 3 steps · 2 coordinates · ω² per agent (4.5 for these 3 agents at
    // ω 0.5); a single draw's cross term with the clean error can have either sign, so the
    // excess is averaged over 32 draws (its standard error there is ≈ 0.7).
    let seeds = 0..32u64;
    let excess = seeds
        .clone()
        .map(|seed| {
            let (clean, noisy) = view_losses(crate::NoisyAnchor::Noisy, seed);
            f64::from(noisy - clean)
        })
        .sum::<f64>()
        / seeds.count() as f64;
    assert!(
        (1.5..7.5).contains(&excess),
        "mean excess {excess}, expected ≈ 4.5"
    );
    // The last point left clean: the noisy view predicts exactly what the clean one does.
    let (clean, noisy) = view_losses(crate::NoisyAnchor::CleanLast, 5);
    assert_eq!(noisy, clean);
    // The target moved with the last point: the same error, up to float rounding.
    let (clean, noisy) = view_losses(crate::NoisyAnchor::ShiftTarget, 5);
    assert!((noisy - clean).abs() < 1e-4 * clean, "{noisy} vs {clean}");
}

#[test]
fn shifting_the_target_of_a_model_that_keeps_the_clean_anchor_is_refused() {
    let device = Device::flex();
    let m = LastPoint {
        enc: LinearConfig::new(8, 6).init(&device),
        clean_anchor: true,
    };
    let e = SswnpConfig::new(0.1, 0.1)
        .with_anchor(crate::NoisyAnchor::ShiftTarget)
        .init(m.clone(), 4, &device)
        .unwrap_err();
    assert_eq!(e, SswnpConfigError::AnchorTwice);
    assert!(e.to_string().contains("sswnp.anchor"), "{e}");
    for a in [crate::NoisyAnchor::Noisy, crate::NoisyAnchor::CleanLast] {
        assert!(
            SswnpConfig::new(0.1, 0.1)
                .with_anchor(a)
                .init(m.clone(), 4, &device)
                .is_ok()
        );
    }
}

#[test]
fn mean_views_at_omega_zero_without_the_head_is_exactly_the_base_model() {
    use burn::optim::{GradientsAccumulator, GradientsParams};
    let _rng = rng_lock();
    let device = Device::flex().autodiff();
    device.seed(3);
    let base = tiny(&device).without_jitter();
    let batch = || SceneBatcher::default().batch_scenes(&scenes(), &device);
    // Through the wrapper's own training pass (two parts back-propagated apart, as the
    // training step does): Mean gives B's loss and gradients; Sum twice them.
    for (views, factor) in [
        (crate::ViewWeighting::Mean, 1.0f32),
        (crate::ViewWeighting::Sum, 2.0),
    ] {
        let w = SswnpConfig::new(0.0, 0.1)
            .with_noise_prediction(false)
            .with_views(views)
            .init(base.clone(), 4, &device)
            .unwrap();
        let (lambda, per_view) = (w.settings().lambda, w.settings().per_view());
        let b0 = batch();
        let want = w
            .predictor
            .loss(&w.predictor.encode(&b0.observed), &b0.target);
        let want_v = want.clone().into_scalar::<f32>();
        let want_g = GradientsParams::from_grads(want.backward(), &w);
        let mut acc = GradientsAccumulator::new();
        let mut sum = 0.0f32;
        w.train_by_view(batch(), |part| {
            let t = part.total(lambda, per_view);
            sum += t.clone().into_scalar::<f32>();
            acc.accumulate(&w, GradientsParams::from_grads(t.backward(), &w));
            true
        });
        assert_eq!(sum, factor * want_v, "{views:?}");
        let got = acc.grads();
        let weight = |g: &GradientsParams| {
            g.get::<2>(w.predictor.enc.weight.id)
                .unwrap()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()
        };
        let scaled: Vec<f32> = weight(&want_g).iter().map(|x| x * factor).collect();
        assert_eq!(weight(&got), scaled, "{views:?}");
        assert_eq!(
            w.forward_train(batch()).sup.into_scalar::<f32>(),
            factor * want_v
        );
    }
}

#[test]
fn the_logged_noisy_view_loss_is_the_noisy_views_whatever_the_weighting() {
    use burn::train::TrainStep;
    let _rng = rng_lock();
    let device = Device::flex().autodiff();
    device.seed(3);
    let base = tiny(&device);
    let logged = |views| {
        let w = SswnpConfig::new(0.5, 0.1)
            .with_views(views)
            .init(base.clone(), 4, &device)
            .unwrap();
        let mut batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
        batch.step_seed = Some(7);
        let item = w.step(batch).item;
        let v = |t: Tensor<1>| t.into_scalar::<f32>();
        (v(item.sup), v(item.clean), v(item.noisy))
    };
    let (sum_sup, sum_clean, sum_noisy) = logged(crate::ViewWeighting::Sum);
    let (mean_sup, mean_clean, mean_noisy) = logged(crate::ViewWeighting::Mean);
    // Same weights, seed and draws: the views' losses do not depend on how they are weighted.
    assert_eq!((mean_clean, mean_noisy), (sum_clean, sum_noisy));
    assert_eq!(sum_sup, sum_clean + sum_noisy);
    assert_eq!(mean_sup, 0.5 * (mean_clean + mean_noisy));
    assert!(
        (mean_sup - mean_clean - mean_noisy).abs() > 1e-3,
        "not L_sup − L_tp(clean)"
    );
}
