//! The evaluation of `evaluate.py` / `autobotjoint_evaluate` (`train.py`:
//! `_compute_joint_errors`, `_compute_marginal_errors`; `utils/metric_helpers.py`: `min_xde_K`).
//!
//! * **Scene level** (the headline numbers): for each scene and mode, ADE = the mean of
//!   `‖μ − G‖` over every valid (step, agent) cell (a pooled mean, not a per-agent mean first),
//!   FDE = the mean over the agents present at the last future step. minADE and minFDE are the
//!   means over scenes of the minimum over modes, **taken separately**.
//! * **Marginal**: per agent present at the last observed step (the ego always), the minimum
//!   over modes chosen independently for each agent; as in the original, future points missing
//!   from the ground truth are compared with `(0, 0)`.
//!
//! `min_xde_K` with `K = c` ranks by probability but keeps all modes, so it is the plain
//! minimum; NaN rows (no valid cell) are skipped by its `nanmean`.

use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::{Scene, SceneBatcher};

use super::error::AutobotError;
use super::model::Autobot;

/// Errors of one batch, per scene (scene level) and per scored agent (marginal), each row one
/// value per mode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModeErrors {
    /// Scene-level ADE per mode (`NaN`: no valid cell).
    pub scene_ade: Vec<Vec<f64>>,
    /// Scene-level FDE per mode.
    pub scene_fde: Vec<Vec<f64>>,
    /// Marginal ADE per scored agent and mode.
    pub marginal_ade: Vec<Vec<f64>>,
    /// Marginal FDE per scored agent and mode.
    pub marginal_fde: Vec<Vec<f64>>,
}

impl ModeErrors {
    /// Appends another batch's rows.
    pub fn extend(&mut self, o: ModeErrors) {
        self.scene_ade.extend(o.scene_ade);
        self.scene_fde.extend(o.scene_fde);
        self.marginal_ade.extend(o.marginal_ade);
        self.marginal_fde.extend(o.marginal_fde);
    }
}

/// The protocol's numbers (metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutobotMetrics {
    /// Scenes evaluated.
    pub scenes: usize,
    /// Scene-level minADE over the modes.
    pub scene_min_ade: f64,
    /// Scene-level minFDE over the modes (its own minimum).
    pub scene_min_fde: f64,
    /// Agent rows of the marginal metrics.
    pub marginal_agents: usize,
    /// Marginal minADE.
    pub marginal_min_ade: f64,
    /// Marginal minFDE.
    pub marginal_min_fde: f64,
    /// Modes `c`.
    pub modes: usize,
}

/// `np.nanmean` over rows of the row minimum (NaN entries ignored; an all-NaN row is skipped).
pub fn mean_row_min(rows: &[Vec<f64>]) -> f64 {
    let mins: Vec<f64> = rows
        .iter()
        .map(|r| {
            r.iter()
                .copied()
                .filter(|v| !v.is_nan())
                .fold(f64::NAN, f64::min)
        })
        .filter(|v| !v.is_nan())
        .collect();
    if mins.is_empty() {
        f64::NAN
    } else {
        mins.iter().sum::<f64>() / mins.len() as f64
    }
}

/// Per-mode errors of one batch.
///
/// # Shapes (row-major slices)
/// - `mu`: `[scenes, c, N, T, 2]`
/// - `future`: `[scenes, N, T, 2]`, `future_valid`: `[scenes, N, T]`
/// - `last_observed`: `[scenes, N]`, the agent exists at the last observed step
pub fn mode_errors(
    dims: [usize; 4],
    mu: &[f32],
    future: &[f32],
    future_valid: &[bool],
    last_observed: &[bool],
) -> ModeErrors {
    let [b, c, n, t] = dims;
    let mut out = ModeErrors::default();
    let err = |s: usize, k: usize, a: usize, j: usize| -> f64 {
        let p = (((s * c + k) * n + a) * t + j) * 2;
        let g = ((s * n + a) * t + j) * 2;
        let dx = mu[p] as f64 - future[g] as f64;
        let dy = mu[p + 1] as f64 - future[g + 1] as f64;
        (dx * dx + dy * dy).sqrt()
    };
    for s in 0..b {
        let (mut ade, mut fde) = (vec![f64::NAN; c], vec![f64::NAN; c]);
        for k in 0..c {
            let (mut sum, mut cnt, mut fsum, mut fcnt) = (0.0, 0usize, 0.0, 0usize);
            for a in 0..n {
                for j in 0..t {
                    if future_valid[(s * n + a) * t + j] {
                        let e = err(s, k, a, j);
                        sum += e;
                        cnt += 1;
                        if j == t - 1 {
                            fsum += e;
                            fcnt += 1;
                        }
                    }
                }
            }
            if cnt > 0 {
                ade[k] = sum / cnt as f64;
            }
            if fcnt > 0 {
                fde[k] = fsum / fcnt as f64;
            }
        }
        out.scene_ade.push(ade);
        out.scene_fde.push(fde);
        for a in 0..n {
            if a != 0 && !last_observed[s * n + a] {
                continue;
            }
            let ade: Vec<f64> = (0..c)
                .map(|k| (0..t).map(|j| err(s, k, a, j)).sum::<f64>() / t as f64)
                .collect();
            let fde: Vec<f64> = (0..c).map(|k| err(s, k, a, t - 1)).collect();
            out.marginal_ade.push(ade);
            out.marginal_fde.push(fde);
        }
    }
    out
}

/// The metrics from accumulated errors.
pub fn metrics(errors: &ModeErrors, modes: usize) -> AutobotMetrics {
    AutobotMetrics {
        scenes: errors.scene_ade.len(),
        scene_min_ade: mean_row_min(&errors.scene_ade),
        scene_min_fde: mean_row_min(&errors.scene_fde),
        marginal_agents: errors.marginal_ade.len(),
        marginal_min_ade: mean_row_min(&errors.marginal_ade),
        marginal_min_fde: mean_row_min(&errors.marginal_fde),
        modes,
    }
}

fn to_vec<const D: usize, E: burn::tensor::Element>(t: Tensor<D>) -> Vec<E> {
    t.into_data()
        .convert::<E>()
        .try_into_vec()
        .expect("float tensor reads back")
}

/// Evaluates `model` on `scenes` with the original protocol (clean input, μ tracks, all
/// `c` modes). Scenes without a ground-truth future are skipped.
///
/// Run it on a non-autodiff device (dropout is then off, as `model.eval()`).
///
/// # Shapes
/// - each scene: `past` `agents * T_obs`, `future` `agents * T` points (agents `<= N`)
pub fn evaluate(
    model: &Autobot,
    scenes: &[Scene],
    batch_size: usize,
    device: &Device,
) -> Result<AutobotMetrics, AutobotError> {
    let s = model.settings();
    let scored: Vec<&Scene> = scenes
        .iter()
        .filter(|sc| sc.future_valid.iter().any(|&v| v))
        .collect();
    if scored.is_empty() {
        return Err(AutobotError::Scenes(
            "no scene with a ground-truth future".into(),
        ));
    }
    if let Some(sc) = scored
        .iter()
        .find(|sc| sc.t_obs != s.t_obs || sc.t_pred != s.t_pred)
    {
        return Err(AutobotError::Scenes(format!(
            "scene horizons {}+{} differ from the model's {}+{}",
            sc.t_obs, sc.t_pred, s.t_obs, s.t_pred
        )));
    }
    let batcher = SceneBatcher {
        min_agents: s.agents,
    };
    let mut errors = ModeErrors::default();
    for chunk in scored.chunks(batch_size.max(1)) {
        let owned: Vec<Scene> = chunk.iter().map(|sc| (*sc).clone()).collect();
        let batch = batcher.batch_scenes(&owned, device);
        let f = model.encode_observed(&batch.observed);
        let out = model.heads(&f);
        let [b, c, n, t, _] = out.pred.dims();
        let mu: Vec<f32> = to_vec(out.pred.narrow(4, 0, 2));
        let a = batch.target.future.dims()[1];
        let future: Vec<f32> = to_vec(batch.target.future.clone());
        let fmask: Vec<f32> = to_vec(batch.target.future_mask.clone());
        let pmask: Vec<f32> = to_vec(batch.observed.past_mask.clone());
        // Pad the batch's A agents to the model's N (A <= N after the batcher).
        let mut fut = vec![0f32; b * n * t * 2];
        let mut fval = vec![false; b * n * t];
        let mut last = vec![false; b * n];
        for si in 0..b {
            for ai in 0..a.min(n) {
                for j in 0..t {
                    let src = (si * a + ai) * t + j;
                    let dst = (si * n + ai) * t + j;
                    fut[2 * dst] = future[2 * src];
                    fut[2 * dst + 1] = future[2 * src + 1];
                    fval[dst] = fmask[src] > 0.5;
                }
                last[si * n + ai] = pmask[(si * a + ai) * s.t_obs + s.t_obs - 1] > 0.5;
            }
        }
        errors.extend(mode_errors([b, c, n, t], &mu, &fut, &fval, &last));
    }
    Ok(metrics(&errors, s.modes))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two modes, two agents (agent 1 present only at the first future step and absent at the
    /// last observed step), two steps.
    #[test]
    fn pooled_scene_mean_separate_minima_and_marginal_rows() {
        // Errors along x only: mode 0 ego [1, 3], agent1 [2, 9]; mode 1 ego [2, 1], agent1 [5, 9].
        let mut mu = vec![0f32; 2 * 2 * 2 * 2];
        let set = |mu: &mut Vec<f32>, k: usize, a: usize, j: usize, x: f32| {
            mu[((k * 2 + a) * 2 + j) * 2] = x
        };
        for (k, a, j, x) in [
            (0, 0, 0, 1.0),
            (0, 0, 1, 3.0),
            (0, 1, 0, 2.0),
            (0, 1, 1, 9.0),
            (1, 0, 0, 2.0),
            (1, 0, 1, 1.0),
            (1, 1, 0, 5.0),
            (1, 1, 1, 9.0),
        ] {
            set(&mut mu, k, a, j, x);
        }
        let future = vec![0f32; 2 * 2 * 2];
        let valid = vec![true, true, true, false];
        let last = vec![true, false];
        let e = mode_errors([1, 2, 2, 2], &mu, &future, &valid, &last);
        // Pooled over 3 valid cells: mode 0 (1 + 3 + 2)/3 = 2, mode 1 (2 + 1 + 5)/3 = 8/3.
        assert!((e.scene_ade[0][0] - 2.0).abs() < 1e-12);
        assert!((e.scene_ade[0][1] - 8.0 / 3.0).abs() < 1e-12);
        // FDE over the agents present at the last step (the ego only): 3 and 1.
        assert_eq!(e.scene_fde[0], vec![3.0, 1.0]);
        let m = metrics(&e, 2);
        // Separate minima: minADE from mode 0, minFDE from mode 1.
        assert!((m.scene_min_ade - 2.0).abs() < 1e-12);
        assert!((m.scene_min_fde - 1.0).abs() < 1e-12);
        // Marginal: only the ego (agent 1 is absent at the last observed step).
        assert_eq!(m.marginal_agents, 1);
        assert!((m.marginal_min_ade - 1.5).abs() < 1e-12);
        assert!((m.marginal_min_fde - 1.0).abs() < 1e-12);
        assert!(mean_row_min(&[vec![f64::NAN, f64::NAN], vec![1.0, 2.0]]) == 1.0);
    }
}
