//! Best-of-K evaluation of a trained model on a list of scenes, and the prediction file format.
//!
//! # Prediction files (`sswnp-predictions`, version 1)
//! JSON lines. The first line is a header:
//! `{"format":"sswnp-predictions","version":1,"k":20,"t_obs":8,"t_pred":12,"dt":0.4,"unit":"m", ...}`.
//! Every further line is one evaluated agent-window:
//! `{"window":0,"dataset":"eth-ucy","source":"biwi_eth","start_frame":780,"agent":0,"agent_id":3,
//!   "past":[[x,y],…T_obs],"future":[[x,y],…T_pred],"samples":[[[x,y],…T_pred],…K]}`,
//! all absolute positions in the dataset's unit. Any metric can be recomputed from these alone.
//! When the evaluation ran in the noisy test environment ([`EvalOptions::test_noise`] > 0), a
//! record also has `"noisy_past":[[x,y],…T_obs]`, the observation the model was given (`past`
//! stays the clean one).
//!
//! # Noisy test environment
//! [`EvalOptions::test_noise`] `= ω_test` evaluates as in the paper's noisy environment:
//! `X_test = X + ω_test·N(0,1)` per agent, observed step and coordinate, added on the host to
//! the scenes' observed points only (padding and missing points are never touched; the future
//! is never touched). The noise of scene `i` of the list comes from its own stream seeded by
//! `(seed, i)` ([`noisy_scene`]), so it does not depend on the batch size, and it is drawn apart
//! from the device RNG: the model's own sampling draws the same numbers as in the clean
//! evaluation with the same seed, and `ω_test = 0` is exactly the clean evaluation.

use std::io::Write;

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::metrics::{CollisionSums, DisplacementSums, MinReduction, collisions, min_displacement};
use crate::predictor::Predictor;
use crate::rng::{mix_seed, splitmix64};
use crate::scene::{Scene, SceneBatcher};
use crate::wrapper::Sswnp;

/// Version of the prediction file format written by [`PredictionWriter`].
pub const PREDICTIONS_VERSION: u32 = 1;

/// How to evaluate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalOptions {
    /// Samples per agent (best-of-K).
    pub k: usize,
    /// How the minimum over samples is taken.
    pub reduction: MinReduction,
    /// Extra horizons in steps (e.g. NBA's 1/2/3/4 s); the full `T_pred` is always reported.
    pub horizons: Vec<usize>,
    /// Scenes per forward pass.
    pub batch_size: usize,
    /// Seed of the sampling; the same seed gives the same numbers.
    pub seed: u64,
    /// Test-time noise `ω_test` in the data's unit (m): the standard deviation of the Gaussian
    /// noise added to every observed point before the model sees it (the paper's noisy test
    /// environment; see the module docs). 0 evaluates on the clean observation.
    #[serde(default)]
    pub test_noise: f64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            k: 20,
            reduction: MinReduction::PerAgent,
            horizons: vec![],
            batch_size: 64,
            seed: 0,
            test_noise: 0.0,
        }
    }
}

/// Result of an evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// At the full horizon.
    pub overall: DisplacementSums,
    /// `(steps, sums)` for every extra horizon.
    pub horizons: Vec<(usize, DisplacementSums)>,
    /// Windows evaluated.
    pub windows: usize,
    /// The test-time noise `ω_test` the observation carried (0: clean).
    pub test_noise: f64,
    /// TrajNet++ collision rates (Col-I / Col-II, [`crate::metrics::collision`]) at the full
    /// horizon; meaningful where scenes have more than one agent.
    pub collisions: CollisionSums,
}

/// Writes predictions in the `sswnp-predictions` v1 format.
pub struct PredictionWriter<W: Write> {
    out: W,
    window: usize,
}

#[derive(Serialize)]
struct Header<'a> {
    format: &'a str,
    version: u32,
    k: usize,
    t_obs: usize,
    t_pred: usize,
    dt: f32,
    unit: &'a str,
    model: &'a str,
    dataset: &'a str,
    split: &'a str,
    seed: u64,
}

/// One line of a prediction file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictionRecord {
    /// Index of the window in the evaluated list.
    pub window: usize,
    /// Dataset name.
    pub dataset: String,
    /// Source recording.
    pub source: String,
    /// First frame of the window.
    pub start_frame: i64,
    /// Agent index in the window.
    pub agent: usize,
    /// Agent id in the source.
    pub agent_id: Option<i64>,
    /// Observed positions, `T_obs` points.
    pub past: Vec<[f32; 2]>,
    /// Ground truth, `T_pred` points.
    pub future: Vec<[f32; 2]>,
    /// `K` samples of `T_pred` points.
    pub samples: Vec<Vec<[f32; 2]>>,
    /// The observation the model was given when it differed from `past` (test-time noise),
    /// `T_obs` points.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noisy_past: Option<Vec<[f32; 2]>>,
}

impl<W: Write> PredictionWriter<W> {
    /// Writes the header line.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        mut out: W,
        k: usize,
        t_obs: usize,
        t_pred: usize,
        dt: f32,
        model: &str,
        dataset: &str,
        split: &str,
        seed: u64,
    ) -> std::io::Result<Self> {
        let h = Header {
            format: "sswnp-predictions",
            version: PREDICTIONS_VERSION,
            k,
            t_obs,
            t_pred,
            dt,
            unit: "m",
            model,
            dataset,
            split,
            seed,
        };
        serde_json::to_writer(&mut out, &h)?;
        out.write_all(b"\n")?;
        Ok(Self { out, window: 0 })
    }

    /// Writes the evaluated agents of a batch of scenes.
    ///
    /// - `samples`: `[scenes, agents, K, T_pred, 2]` row-major
    pub fn write_batch(
        &mut self,
        scenes: &[Scene],
        samples: &[f32],
        a_max: usize,
        k: usize,
    ) -> std::io::Result<()> {
        self.write_batch_observed(scenes, None, samples, a_max, k)
    }

    /// [`write_batch`](Self::write_batch) where the model saw `observed` (the same scenes with
    /// other observed positions, e.g. test-time noise) instead of `scenes`' own past.
    ///
    /// - `samples`: `[scenes, agents, K, T_pred, 2]` row-major
    pub fn write_batch_observed(
        &mut self,
        scenes: &[Scene],
        observed: Option<&[Scene]>,
        samples: &[f32],
        a_max: usize,
        k: usize,
    ) -> std::io::Result<()> {
        for (s, sc) in scenes.iter().enumerate() {
            for a in 0..sc.agents {
                if !(0..sc.t_pred).all(|t| sc.future_valid[a * sc.t_pred + t]) {
                    continue;
                }
                let t = sc.t_pred;
                let samp = (0..k)
                    .map(|kk| {
                        (0..t)
                            .map(|tt| {
                                let i = ((((s * a_max) + a) * k + kk) * t + tt) * 2;
                                [samples[i], samples[i + 1]]
                            })
                            .collect()
                    })
                    .collect();
                let rec = PredictionRecord {
                    window: self.window + s,
                    dataset: sc.meta.dataset.clone(),
                    source: sc.meta.source.clone(),
                    start_frame: sc.meta.start_frame,
                    agent: a,
                    agent_id: sc.meta.agent_ids.get(a).copied(),
                    past: sc.past[a * sc.t_obs..(a + 1) * sc.t_obs].to_vec(),
                    future: sc.future[a * t..(a + 1) * t].to_vec(),
                    samples: samp,
                    noisy_past: observed
                        .and_then(|o| o.get(s))
                        .map(|o| o.past[a * o.t_obs..(a + 1) * o.t_obs].to_vec()),
                };
                serde_json::to_writer(&mut self.out, &rec)?;
                self.out.write_all(b"\n")?;
            }
        }
        self.window += scenes.len();
        Ok(())
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Scene `scene` with test-time noise `ω·N(0,1)` on every valid observed point (padding and
/// missing points keep their value, the future is unchanged). `seed` alone decides the draws
/// (SplitMix64 + Box-Muller on the host, the same on every backend); `omega = 0` returns an
/// exact copy.
pub fn noisy_scene(scene: &Scene, omega: f64, seed: u64) -> Scene {
    let mut out = scene.clone();
    if omega == 0.0 {
        return out;
    }
    let mut state = seed;
    let mut uniform = || {
        state = splitmix64(state);
        // 53 random bits in (0, 1]: never 0, so ln is finite.
        ((state >> 11) + 1) as f64 / (1u64 << 53) as f64
    };
    for (p, &valid) in out.past.iter_mut().zip(&scene.past_valid) {
        if !valid {
            continue;
        }
        let (u1, u2) = (uniform(), uniform());
        let r = (-2.0 * u1.ln()).sqrt() * omega;
        let th = std::f64::consts::TAU * u2;
        p[0] = (p[0] as f64 + r * th.cos()) as f32;
        p[1] = (p[1] as f64 + r * th.sin()) as f32;
    }
    out
}

/// The seed [`evaluate`] gives [`noisy_scene`] for scene `index` of its list.
pub fn test_noise_seed(seed: u64, index: usize) -> u64 {
    mix_seed(seed, &[index as u64, 0x7e57_0015e])
}

/// Evaluates `model` on `scenes` (clean view of the model, no training noise; with
/// `opts.test_noise > 0` the observation itself carries test-time noise, see the module docs).
/// Deterministic for a given `opts.seed`: every batch reseeds the device from it.
///
/// Fails with `InvalidInput` when `opts.test_noise` is negative or not finite.
pub fn evaluate<P: Predictor, W: Write>(
    model: &Sswnp<P>,
    scenes: &[Scene],
    opts: &EvalOptions,
    device: &Device,
    mut predictions: Option<&mut PredictionWriter<W>>,
) -> std::io::Result<EvalReport> {
    if !(opts.test_noise.is_finite() && opts.test_noise >= 0.0) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "test_noise must be finite and >= 0, got {}",
                opts.test_noise
            ),
        ));
    }
    let batcher = SceneBatcher::default();
    let mut overall = DisplacementSums::default();
    let mut collided = CollisionSums::default();
    let bs = opts.batch_size.max(1);
    let mut horizons: Vec<(usize, DisplacementSums)> = opts
        .horizons
        .iter()
        .map(|&h| (h, DisplacementSums::default()))
        .collect();
    for (b, chunk) in scenes.chunks(bs).enumerate() {
        let noisy: Option<Vec<Scene>> = (opts.test_noise > 0.0).then(|| {
            chunk
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    noisy_scene(s, opts.test_noise, test_noise_seed(opts.seed, b * bs + i))
                })
                .collect()
        });
        device.seed(mix_seed(opts.seed, &[b as u64, 0xe7a1]));
        let batch = batcher.batch_scenes(noisy.as_deref().unwrap_or(chunk), device);
        let samples = model.predict(&batch.observed, opts.k);
        let [_, a_max, _, t_pred, _] = samples.dims();
        let fut = batch.target.future.clone();
        let fm = batch.target.future_mask.clone();
        let am = batch.observed.agent_mask.clone();
        let primaries: Vec<Option<usize>> = batch.meta.iter().map(|m| m.primary).collect();
        collided += collisions(
            samples.clone(),
            fut.clone(),
            fm.clone(),
            batch.observed.past_mask.clone(),
            am.clone(),
            &primaries,
        );
        overall += min_displacement(
            samples.clone(),
            fut.clone(),
            fm.clone(),
            am.clone(),
            t_pred,
            opts.reduction,
        );
        for (h, acc) in horizons.iter_mut() {
            *acc += min_displacement(
                samples.clone(),
                fut.clone(),
                fm.clone(),
                am.clone(),
                (*h).min(t_pred),
                opts.reduction,
            );
        }
        if let Some(w) = predictions.as_deref_mut() {
            let data: Vec<f32> = samples
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .expect("f32 samples");
            w.write_batch_observed(chunk, noisy.as_deref(), &data, a_max, opts.k)?;
        }
    }
    Ok(EvalReport {
        overall,
        horizons,
        windows: scenes.len(),
        test_noise: opts.test_noise,
        collisions: collided,
    })
}
