//! The NBA evaluation exactly as `test_nba.py: test_model_all` computes it.
//!
//! * All 11 agents are scored, **the ball included**.
//! * 20 samples per agent; the minimum over samples is taken **per agent**, separately for each
//!   horizon and separately for ADE and FDE.
//! * ADE@k = min over samples of the mean L2 error over the first `k` steps; FDE@k = min over
//!   samples of the L2 error at step `k`; both averaged over agents (the original weights its
//!   batch means by scene count, which with 11 agents per scene is the mean over agents).
//! * Reported horizons (steps are 0.4 s): "1.0 s" = mean of @2 and @3, "2.0 s" = @5,
//!   "3.0 s" = mean of @7 and @8, "4.0 s" = @10, the same rule for ADE and FDE.
//! * Units are the loader's pseudo-metres (feet / (94/28)).
//! * Batches of 128 scenes in order; the model is in evaluation mode (no dropout) but the
//!   Gumbel noise stays on. The original seeds once (seed 1) before the test loop; here every
//!   batch reseeds the device from `(seed, batch)` (the project's evaluation rule), so the
//!   numbers do not depend on how many batches ran before.

use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::rng::mix_seed;
use sswnp::{Predictor, Scene, SceneBatcher};

use super::GroupNetError;
use super::model::{AGENTS, GroupNet};

/// The four reported horizons in seconds.
pub const HORIZONS_S: [f64; 4] = [1.0, 2.0, 3.0, 4.0];
/// The steps averaged for each reported horizon (1-based).
pub const HORIZON_STEPS: [&[usize]; 4] = [&[2, 3], &[5], &[7, 8], &[10]];
/// Samples per agent (`sample_k = 20`).
pub const SAMPLES: usize = 20;
/// Scenes per evaluation batch (`batch_size=128`).
pub const EVAL_BATCH: usize = 128;
/// The original's evaluation seed.
pub const EVAL_SEED: u64 = 1;

/// minADE/minFDE at the four reported horizons.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NbaErrors {
    /// [`HORIZONS_S`].
    pub horizons_s: [f64; 4],
    /// minADE₂₀ at each horizon (pseudo-metres).
    pub ade: [f64; 4],
    /// minFDE₂₀ at each horizon (pseudo-metres).
    pub fde: [f64; 4],
    /// Agents scored.
    pub agents: usize,
    /// Scenes scored.
    pub scenes: usize,
}

/// Per-step sums of the per-agent minimum errors, accumulated over batches.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepErrorSums {
    /// `Σ_agents min_s ADE@k` for k = 1..=T.
    pub ade: Vec<f64>,
    /// `Σ_agents min_s FDE@k` for k = 1..=T.
    pub fde: Vec<f64>,
    /// Agents summed.
    pub agents: usize,
}

impl StepErrorSums {
    /// Adds `agents` agents' samples.
    ///
    /// `pred`: `[agents, k, t, 2]` row-major; `future`: `[agents, t, 2]`.
    pub fn add(&mut self, pred: &[f32], future: &[f32], agents: usize, k: usize, t: usize) {
        assert_eq!(pred.len(), agents * k * t * 2, "prediction size");
        assert_eq!(future.len(), agents * t * 2, "future size");
        if self.ade.is_empty() {
            self.ade = vec![0.0; t];
            self.fde = vec![0.0; t];
        }
        assert_eq!(self.ade.len(), t, "horizon length changed between batches");
        let mut dist = vec![0f64; k * t];
        for a in 0..agents {
            for s in 0..k {
                for step in 0..t {
                    let p = ((a * k + s) * t + step) * 2;
                    let y = (a * t + step) * 2;
                    let dx = (pred[p] - future[y]) as f64;
                    let dy = (pred[p + 1] - future[y + 1]) as f64;
                    dist[s * t + step] = (dx * dx + dy * dy).sqrt();
                }
            }
            for h in 1..=t {
                let mut best_ade = f64::INFINITY;
                let mut best_fde = f64::INFINITY;
                for s in 0..k {
                    let row = &dist[s * t..s * t + h];
                    best_ade = best_ade.min(row.iter().sum::<f64>() / h as f64);
                    best_fde = best_fde.min(row[h - 1]);
                }
                self.ade[h - 1] += best_ade;
                self.fde[h - 1] += best_fde;
            }
        }
        self.agents += agents;
    }

    /// Means over agents, then the reported horizons ([`HORIZON_STEPS`]); `None` before the
    /// first batch or when the horizon is shorter than 10 steps.
    pub fn report(&self, scenes: usize) -> Option<NbaErrors> {
        if self.agents == 0 || self.ade.len() < 10 {
            return None;
        }
        let n = self.agents as f64;
        let pick = |v: &[f64], steps: &[usize]| {
            steps.iter().map(|&s| v[s - 1] / n).sum::<f64>() / steps.len() as f64
        };
        let mut ade = [0.0; 4];
        let mut fde = [0.0; 4];
        for (i, steps) in HORIZON_STEPS.iter().enumerate() {
            ade[i] = pick(&self.ade, steps);
            fde[i] = pick(&self.fde, steps);
        }
        Some(NbaErrors {
            horizons_s: HORIZONS_S,
            ade,
            fde,
            agents: self.agents,
            scenes,
        })
    }
}

/// Scores `model` on `scenes` with the `test_nba.py` protocol: `k` samples (the original:
/// [`SAMPLES`] = 20) from the clean past, batches of 128, every batch reseeded from
/// `(seed, batch)`. Scenes must have 11 agents and at least 10 future steps 0.4 s apart.
pub fn evaluate(
    model: &GroupNet,
    scenes: &[Scene],
    k: usize,
    seed: u64,
    device: &Device,
) -> Result<NbaErrors, GroupNetError> {
    if k == 0 {
        return Err(GroupNetError::Config("k must be positive".into()));
    }
    if scenes.is_empty() {
        return Err(GroupNetError::Config("no scenes to evaluate".into()));
    }
    if let Some(s) = scenes
        .iter()
        .find(|s| (s.dt - 0.4).abs() > 1e-4 || s.t_pred < 10)
    {
        return Err(GroupNetError::Config(format!(
            "the test_nba.py horizons need 10 future steps 0.4 s apart, got {} steps {} s apart",
            s.t_pred, s.dt
        )));
    }
    if let Some(s) = scenes.iter().find(|s| s.agents != AGENTS) {
        return Err(GroupNetError::Config(format!(
            "GroupNet scores scenes of {AGENTS} agents, got one of {}",
            s.agents
        )));
    }
    let mut sums = StepErrorSums::default();
    for (i, chunk) in scenes.chunks(EVAL_BATCH).enumerate() {
        device.seed(mix_seed(seed, &[i as u64, 0x6e6261]));
        let batch = SceneBatcher::default().batch_scenes(chunk, device);
        let f = model.encode(&batch.observed);
        let pred = model.decode(&f, k); // [B, N, K, T, 2]
        let [b, n, k, t, _] = pred.dims();
        let pred = pred
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| GroupNetError::Tensor(format!("{e:?}")))?;
        let fut = batch
            .target
            .future
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| GroupNetError::Tensor(format!("{e:?}")))?;
        sums.add(&pred, &fut, b * n, k, t);
    }
    sums.report(scenes.len())
        .ok_or_else(|| GroupNetError::Config("the horizon is shorter than 10 steps".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizons_average_two_steps_and_the_min_is_per_agent_and_per_horizon() {
        // One agent, two samples, 10 steps. Sample 0 has error 1 at every step; sample 1 has
        // error 0 for the first 5 steps and 3 afterwards.
        let t = 10;
        let future = vec![0f32; t * 2];
        let mut pred = vec![0f32; 2 * t * 2];
        for step in 0..t {
            pred[step * 2] = 1.0; // sample 0: x = 1
            pred[(t + step) * 2 + 1] = if step < 5 { 0.0 } else { 3.0 }; // sample 1: y
        }
        let mut sums = StepErrorSums::default();
        sums.add(&pred, &future, 1, 2, t);
        let r = sums.report(1).unwrap();
        // ADE@k: sample 1 gives 0 for k <= 5 and 3(k−5)/k after; sample 0 always 1.
        // ADE@7 = min(1, 6/7) = 6/7, ADE@8 = min(1, 9/8) = 1 → "3.0 s" = (6/7 + 1)/2.
        assert_eq!(r.ade[0], 0.0);
        assert_eq!(r.ade[1], 0.0);
        assert!((r.ade[2] - (6.0 / 7.0 + 1.0) / 2.0).abs() < 1e-12);
        assert!((r.ade[3] - 1.0).abs() < 1e-12); // ADE@10 = min(1, 1.5)
        // FDE@k: sample 1 gives 0 up to step 5, 3 after; sample 0 gives 1.
        assert_eq!(r.fde[0], 0.0);
        assert_eq!(r.fde[1], 0.0);
        assert_eq!(r.fde[2], 1.0);
        assert_eq!(r.fde[3], 1.0);
        assert_eq!((r.agents, r.scenes), (1, 1));
    }

    #[test]
    fn agents_are_averaged_with_equal_weight() {
        let t = 10;
        let future = vec![0f32; 2 * t * 2];
        let mut pred = vec![0f32; 2 * t * 2];
        for step in 0..t {
            pred[(t + step) * 2] = 2.0; // agent 1 (one sample) is 2 off everywhere
        }
        let mut sums = StepErrorSums::default();
        sums.add(&pred, &future, 2, 1, t);
        let r = sums.report(1).unwrap();
        assert!(r.ade.iter().chain(&r.fde).all(|&v| (v - 1.0).abs() < 1e-12));
    }
}
