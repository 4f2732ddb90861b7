//! The scene and batch types shared by every crate.
//!
//! A [`Scene`] is one observation window (CPU memory, one entry of a dataset). A [`SceneBatch`]
//! is many scenes padded to the same agent count, as tensors. The observed past and the
//! ground-truth future are kept in different types ([`Observed`], [`Target`]) so that a model's
//! input can never contain a value from after `t_obs`: [`crate::Predictor::encode`] only ever
//! receives an [`Observed`].

use burn::data::dataloader::batcher::Batcher;
use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// Where a scene comes from: enough to find it again in the source files.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneMeta {
    /// Dataset name, e.g. `eth-ucy`, `nba`, `trajnet`, `synthetic`.
    pub dataset: String,
    /// Recording or file the scene was cut from (file stem).
    pub source: String,
    /// First frame id of the window (observed part included), as in the source file.
    pub start_frame: i64,
    /// Source ids of the agents, in scene order.
    pub agent_ids: Vec<i64>,
    /// Index of the primary (ego) agent, for datasets that have one (TrajNet++).
    pub primary: Option<usize>,
}

/// One observation window in CPU memory.
///
/// Positions are absolute, in metres (or the dataset's documented unit), agent-major:
/// `past[a * t_obs + t]`, `future[a * t_pred + t]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Number of agents in the scene.
    pub agents: usize,
    /// Observed steps per agent.
    pub t_obs: usize,
    /// Predicted steps per agent.
    pub t_pred: usize,
    /// Seconds between two steps.
    pub dt: f32,
    /// Observed positions, `agents * t_obs` points.
    pub past: Vec<[f32; 2]>,
    /// Ground-truth future positions, `agents * t_pred` points.
    pub future: Vec<[f32; 2]>,
    /// Which observed points exist (`false` = missing, the position is a placeholder 0).
    pub past_valid: Vec<bool>,
    /// Which future points exist.
    pub future_valid: Vec<bool>,
    /// Provenance.
    pub meta: SceneMeta,
}

impl Scene {
    /// A scene in which every point is present.
    ///
    /// `past`: `agents * t_obs` points, `future`: `agents * t_pred` points, agent-major.
    pub fn complete(
        t_obs: usize,
        t_pred: usize,
        dt: f32,
        past: Vec<[f32; 2]>,
        future: Vec<[f32; 2]>,
        meta: SceneMeta,
    ) -> Self {
        let agents = past.len() / t_obs.max(1);
        assert_eq!(
            past.len(),
            agents * t_obs,
            "past is not agents * t_obs points"
        );
        assert_eq!(
            future.len(),
            agents * t_pred,
            "future is not agents * t_pred points"
        );
        Self {
            agents,
            t_obs,
            t_pred,
            dt,
            past_valid: vec![true; past.len()],
            future_valid: vec![true; future.len()],
            past,
            future,
            meta,
        }
    }

    /// Observed point of agent `a` at step `t`.
    pub fn past_at(&self, a: usize, t: usize) -> [f32; 2] {
        self.past[a * self.t_obs + t]
    }

    /// Future point of agent `a` at step `t`.
    pub fn future_at(&self, a: usize, t: usize) -> [f32; 2] {
        self.future[a * self.t_pred + t]
    }
}

/// The observed part of a batch: everything a model may read.
#[derive(Clone, Debug)]
pub struct Observed {
    /// Absolute observed positions, `[scenes, agents, T_obs, 2]`; padding is 0.
    pub past: Tensor<4>,
    /// 1 where an observed point exists, `[scenes, agents, T_obs]`.
    pub past_mask: Tensor<3>,
    /// 1 for a real agent, 0 for padding, `[scenes, agents]`.
    pub agent_mask: Tensor<2>,
    /// Real agents per scene; real agents come first, padding after.
    pub agents: Vec<usize>,
    /// Seconds between steps.
    pub dt: f32,
}

impl Observed {
    /// The same observation with other positions (e.g. the noisy view `X~`).
    ///
    /// `past`: `[scenes, agents, T_obs, 2]`.
    pub fn with_past(&self, past: Tensor<4>) -> Self {
        Self {
            past,
            ..self.clone()
        }
    }

    /// `[scenes, agents, T_obs, 2]`.
    pub fn dims(&self) -> [usize; 4] {
        self.past.dims()
    }

    /// Moves the observation to `device`.
    pub fn to_device(self, device: &Device) -> Self {
        Self {
            past: self.past.to_device(device),
            past_mask: self.past_mask.to_device(device),
            agent_mask: self.agent_mask.to_device(device),
            ..self
        }
    }
}

/// The ground truth a loss or metric compares against. Never given to `encode`.
#[derive(Clone, Debug)]
pub struct Target {
    /// Absolute future positions, `[scenes, agents, T_pred, 2]`; padding is 0.
    pub future: Tensor<4>,
    /// 1 where a future point exists, `[scenes, agents, T_pred]`.
    pub future_mask: Tensor<3>,
}

/// A padded batch of scenes.
#[derive(Clone, Debug)]
pub struct SceneBatch {
    /// Model input.
    pub observed: Observed,
    /// Ground truth.
    pub target: Target,
    /// One entry per scene.
    pub meta: Vec<SceneMeta>,
    /// Seed for everything random in this training step (noise, dropout, sampling), set by the
    /// training loader from the run seed, the epoch and the batch index, so that a resumed run
    /// draws the same numbers as an uninterrupted one. `None` outside the training loop.
    pub step_seed: Option<u64>,
    /// 0-based (epoch, batch) of this training step, set by the training loader so that a
    /// divergence can be reported where it happened. `None` outside the training loop.
    pub step_index: Option<(usize, usize)>,
}

impl SceneBatch {
    /// Number of scenes.
    pub fn scenes(&self) -> usize {
        self.observed.agents.len()
    }

    /// The scenes `[0, at)` and `[at, scenes)` as two batches, each padded only to its own
    /// largest scene (what batching each part on its own with the default [`SceneBatcher`]
    /// gives; a `min_agents` floor is not kept). Both keep `step_index`;
    /// neither has a `step_seed` (the step that splits a batch seeds it once).
    ///
    /// # Shapes
    /// - each part: `past` `[part scenes, part agents, T_obs, 2]`, the others alike
    ///
    /// # Panics
    /// If `at` is 0 or not below the scene count (a caller's bug).
    pub fn split_at(&self, at: usize) -> (SceneBatch, SceneBatch) {
        let n = self.scenes();
        assert!(0 < at && at < n, "split_at({at}) of {n} scenes");
        // The part's scenes, and of their agents only as many as its largest scene has.
        fn cut<const D: usize>(t: &Tensor<D>, start: usize, len: usize, a: usize) -> Tensor<D> {
            t.clone().narrow(0, start, len).narrow(1, 0, a)
        }
        let part = |start: usize, len: usize| {
            let agents = self.observed.agents[start..start + len].to_vec();
            let a = agents.iter().copied().max().unwrap_or(0).max(1);
            let o = &self.observed;
            SceneBatch {
                observed: Observed {
                    past: cut(&o.past, start, len, a),
                    past_mask: cut(&o.past_mask, start, len, a),
                    agent_mask: cut(&o.agent_mask, start, len, a),
                    agents,
                    dt: o.dt,
                },
                target: Target {
                    future: cut(&self.target.future, start, len, a),
                    future_mask: cut(&self.target.future_mask, start, len, a),
                },
                meta: self.meta[start..start + len].to_vec(),
                step_seed: None,
                step_index: self.step_index,
            }
        };
        (part(0, at), part(at, n - at))
    }

    /// Moves all tensors to `device`.
    pub fn to_device(self, device: &Device) -> Self {
        Self {
            observed: self.observed.to_device(device),
            target: Target {
                future: self.target.future.to_device(device),
                future_mask: self.target.future_mask.to_device(device),
            },
            ..self
        }
    }
}

/// Pads scenes to the largest agent count in the batch.
#[derive(Clone, Debug, Default)]
pub struct SceneBatcher {
    /// Pad to at least this many agents (0: the largest scene of the batch decides).
    pub min_agents: usize,
}

impl SceneBatcher {
    /// Builds a batch on `device`. Panics only on scenes of different `t_obs`/`t_pred` or an empty
    /// list, which datasets never produce.
    pub fn batch_scenes(&self, scenes: &[Scene], device: &Device) -> SceneBatch {
        assert!(!scenes.is_empty(), "SceneBatcher: empty batch");
        let (t_obs, t_pred, dt) = (scenes[0].t_obs, scenes[0].t_pred, scenes[0].dt);
        let n = scenes.len();
        let a_max = scenes
            .iter()
            .map(|s| s.agents)
            .max()
            .unwrap_or(0)
            .max(self.min_agents)
            .max(1);
        let mut past = vec![0f32; n * a_max * t_obs * 2];
        let mut fut = vec![0f32; n * a_max * t_pred * 2];
        let mut pm = vec![0f32; n * a_max * t_obs];
        let mut fm = vec![0f32; n * a_max * t_pred];
        let mut am = vec![0f32; n * a_max];
        for (s, sc) in scenes.iter().enumerate() {
            assert!(
                sc.t_obs == t_obs && sc.t_pred == t_pred,
                "SceneBatcher: mixed horizons"
            );
            for a in 0..sc.agents {
                am[s * a_max + a] = 1.0;
                for t in 0..t_obs {
                    let i = (s * a_max + a) * t_obs + t;
                    let p = sc.past_at(a, t);
                    let ok = sc.past_valid[a * t_obs + t];
                    if ok {
                        past[2 * i] = p[0];
                        past[2 * i + 1] = p[1];
                        pm[i] = 1.0;
                    }
                }
                for t in 0..t_pred {
                    let i = (s * a_max + a) * t_pred + t;
                    let p = sc.future_at(a, t);
                    if sc.future_valid[a * t_pred + t] {
                        fut[2 * i] = p[0];
                        fut[2 * i + 1] = p[1];
                        fm[i] = 1.0;
                    }
                }
            }
        }
        let f = |v: Vec<f32>, shape: Vec<usize>| TensorData::new(v, shape);
        SceneBatch {
            observed: Observed {
                past: Tensor::from_data(f(past, vec![n, a_max, t_obs, 2]), device),
                past_mask: Tensor::from_data(f(pm, vec![n, a_max, t_obs]), device),
                agent_mask: Tensor::from_data(f(am, vec![n, a_max]), device),
                agents: scenes.iter().map(|s| s.agents).collect(),
                dt,
            },
            target: Target {
                future: Tensor::from_data(f(fut, vec![n, a_max, t_pred, 2]), device),
                future_mask: Tensor::from_data(f(fm, vec![n, a_max, t_pred]), device),
            },
            meta: scenes.iter().map(|s| s.meta.clone()).collect(),
            step_seed: None,
            step_index: None,
        }
    }
}

impl Batcher<Scene, SceneBatch> for SceneBatcher {
    fn batch(&self, items: Vec<Scene>, device: &Device) -> SceneBatch {
        self.batch_scenes(&items, device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(agents: usize, x0: f32) -> Scene {
        let past = (0..agents * 3)
            .map(|i| [x0 + i as f32, -(i as f32)])
            .collect();
        let future = (0..agents * 2)
            .map(|i| [x0 - i as f32, 0.5 * i as f32])
            .collect();
        Scene::complete(3, 2, 0.4, past, future, SceneMeta::default())
    }

    /// Splitting a batch gives exactly the batches of its parts, padding included.
    #[test]
    fn split_at_is_batching_each_part_on_its_own() {
        let device = Device::flex();
        let scenes = vec![
            scene(2, 0.0),
            scene(5, 10.0),
            scene(1, 20.0),
            scene(3, 30.0),
        ];
        let batcher = SceneBatcher::default();
        let mut whole = batcher.batch_scenes(&scenes, &device);
        whole.step_index = Some((1, 2));
        let (a, b) = whole.split_at(2);
        for (part, want) in [(a, &scenes[..2]), (b, &scenes[2..])] {
            let want = batcher.batch_scenes(want, &device);
            assert_eq!(part.observed.agents, want.observed.agents);
            assert_eq!(part.observed.past.dims(), want.observed.past.dims());
            let same = |x: Tensor<4>, y: Tensor<4>| x.equal(y).all().into_scalar::<bool>();
            assert!(same(part.observed.past, want.observed.past));
            assert!(same(part.target.future, want.target.future));
            let same3 = |x: Tensor<3>, y: Tensor<3>| x.equal(y).all().into_scalar::<bool>();
            assert!(same3(part.observed.past_mask, want.observed.past_mask));
            assert!(same3(part.target.future_mask, want.target.future_mask));
            assert!(
                part.observed
                    .agent_mask
                    .equal(want.observed.agent_mask)
                    .all()
                    .into_scalar::<bool>()
            );
            assert_eq!(part.step_index, Some((1, 2)));
            assert_eq!(part.step_seed, None);
        }
    }
}
