//! Collision rates as TrajNet++ defines them.
//!
//! Follows `trajnetplusplustools/metrics.py::collision` and the two counts of
//! `trajnetplusplusbaselines/evaluator/trajnet_evaluator.py` (columns "Col I" and "Col II" of its
//! result table):
//! - **Col-I** (prediction collision, `pred_col`): the primary agent's prediction against the
//!   *predicted* futures of its neighbours (the same sample index for every agent of the scene).
//! - **Col-II** (ground-truth collision, `gt_col`): the primary agent's prediction against the
//!   *ground-truth* futures of its neighbours.
//!
//! Two paths collide when, on some pair of consecutive common steps, the points linearly
//! interpolated at the same fraction of the step (`inter_parts = 2`: the two ends and the
//! midpoint) are at most `2 · person_radius` apart (`person_radius = 0.1` m, so 0.2 m between
//! centres). Steps are "common" when both paths have a point there; upstream then interpolates
//! between consecutive common steps even across a gap, and a single common step never counts as
//! a collision; both are kept here. A primary counts once per window however many neighbours it
//! hits; the rate is the share of primary agent-windows with a collision (TrajNet++ prints it in
//! percent).
//!
//! Neighbours are the other real agents with at least one observed point (upstream drops tracks
//! that start after the observation, `drop_post_obs`). Primaries are the agents a scene names
//! ([`crate::SceneMeta::primary`], TrajNet++) or, where it names none (ETH-UCY, NBA), every
//! evaluated agent in turn, the evaluated agents being those the displacement metrics count
//! (real, future present up to `T_pred`).
//!
//! TrajNet++ scores prediction number 0 only; with K samples, [`CollisionSums`] keeps that
//! convention (`*_first`) and also the mean over the K samples (`*_mean`).

use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// TrajNet++'s person radius in metres: two paths collide within `2 · PERSON_RADIUS`.
pub const PERSON_RADIUS: f32 = 0.1;

/// TrajNet++'s interpolation: each step is cut into this many parts (`inter_parts = 2`).
pub const INTER_PARTS: usize = 2;

/// Whether two paths collide, given their points at the same (common) steps, in order.
///
/// `a` and `b` must have the same length; fewer than two points never collide (upstream loops
/// over consecutive pairs only).
pub fn paths_collide(
    a: &[[f32; 2]],
    b: &[[f32; 2]],
    person_radius: f32,
    inter_parts: usize,
) -> bool {
    assert_eq!(
        a.len(),
        b.len(),
        "paths_collide: paths of different lengths"
    );
    let parts = inter_parts.max(1);
    let limit = 2.0 * person_radius as f64;
    for i in 0..a.len().saturating_sub(1) {
        for j in 0..=parts {
            let f = j as f64 / parts as f64;
            let lerp =
                |p: [f32; 2], q: [f32; 2], c: usize| p[c] as f64 + f * (q[c] as f64 - p[c] as f64);
            let dx = lerp(a[i], a[i + 1], 0) - lerp(b[i], b[i + 1], 0);
            let dy = lerp(a[i], a[i + 1], 1) - lerp(b[i], b[i + 1], 1);
            if (dx * dx + dy * dy).sqrt() <= limit {
                return true;
            }
        }
    }
    false
}

/// Collision counts, to be added up over batches and divided at the end.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CollisionSums {
    /// Primary agent-windows scored.
    pub primaries: usize,
    /// Of those, the ones with at least one neighbour.
    pub with_neighbours: usize,
    /// Col-I with sample 0 (TrajNet++'s `prediction_number == 0`): primaries whose prediction
    /// meets a neighbour's prediction.
    pub col1_first: usize,
    /// Col-II with sample 0: primaries whose prediction meets a neighbour's ground truth.
    pub col2_first: usize,
    /// Col-I over all K samples: Σ over primaries of the share of samples in collision.
    pub col1_mean: f64,
    /// Col-II over all K samples: Σ over primaries of the share of samples in collision.
    pub col2_mean: f64,
}

impl CollisionSums {
    /// Col-I in percent, sample 0 (NaN when nothing was scored).
    pub fn col1_percent(&self) -> f64 {
        100.0 * self.col1_first as f64 / self.primaries as f64
    }
    /// Col-II in percent, sample 0 (NaN when nothing was scored).
    pub fn col2_percent(&self) -> f64 {
        100.0 * self.col2_first as f64 / self.primaries as f64
    }
    /// Col-I in percent, mean over the K samples.
    pub fn col1_mean_percent(&self) -> f64 {
        100.0 * self.col1_mean / self.primaries as f64
    }
    /// Col-II in percent, mean over the K samples.
    pub fn col2_mean_percent(&self) -> f64 {
        100.0 * self.col2_mean / self.primaries as f64
    }
}

impl std::ops::AddAssign for CollisionSums {
    fn add_assign(&mut self, o: Self) {
        self.primaries += o.primaries;
        self.with_neighbours += o.with_neighbours;
        self.col1_first += o.col1_first;
        self.col2_first += o.col2_first;
        self.col1_mean += o.col1_mean;
        self.col2_mean += o.col2_mean;
    }
}

/// Col-I / Col-II on plain slices (row-major).
///
/// - `samples`: `[scenes, agents, K, T_pred, 2]`
/// - `future`: `[scenes, agents, T_pred, 2]`
/// - `future_valid`: `[scenes, agents, T_pred]`, which ground-truth points exist
/// - `neighbour`: `[scenes, agents]`, agents that count as neighbours (real, observed)
/// - `primary`: `[scenes, agents]`, agents scored as primary
#[allow(clippy::too_many_arguments)]
pub fn collision_sums(
    samples: &[f32],
    future: &[f32],
    future_valid: &[bool],
    neighbour: &[bool],
    primary: &[bool],
    [s_n, a_n, k_n, t_n]: [usize; 4],
    person_radius: f32,
) -> CollisionSums {
    assert_eq!(samples.len(), s_n * a_n * k_n * t_n * 2);
    assert_eq!(future.len(), s_n * a_n * t_n * 2);
    assert_eq!(future_valid.len(), s_n * a_n * t_n);
    assert_eq!(neighbour.len(), s_n * a_n);
    assert_eq!(primary.len(), s_n * a_n);
    let pt = |v: &[f32], i: usize| [v[2 * i], v[2 * i + 1]];
    let pred = |s: usize, a: usize, k: usize| -> Vec<[f32; 2]> {
        (0..t_n)
            .map(|t| pt(samples, ((s * a_n + a) * k_n + k) * t_n + t))
            .collect()
    };
    let mut out = CollisionSums::default();
    for s in 0..s_n {
        for p in (0..a_n).filter(|&p| primary[s * a_n + p]) {
            out.primaries += 1;
            let neighbours: Vec<usize> = (0..a_n)
                .filter(|&j| j != p && neighbour[s * a_n + j])
                .collect();
            if neighbours.is_empty() {
                continue;
            }
            out.with_neighbours += 1;
            // Ground truth of each neighbour at its valid steps, with the steps.
            let gt: Vec<(Vec<usize>, Vec<[f32; 2]>)> = neighbours
                .iter()
                .map(|&j| {
                    let steps: Vec<usize> = (0..t_n)
                        .filter(|&t| future_valid[(s * a_n + j) * t_n + t])
                        .collect();
                    let pts = steps
                        .iter()
                        .map(|&t| pt(future, (s * a_n + j) * t_n + t))
                        .collect();
                    (steps, pts)
                })
                .collect();
            let (mut c1, mut c2) = (0usize, 0usize);
            for k in 0..k_n {
                let mine = pred(s, p, k);
                let hit1 = neighbours
                    .iter()
                    .any(|&j| paths_collide(&mine, &pred(s, j, k), person_radius, INTER_PARTS));
                let hit2 = gt.iter().any(|(steps, pts)| {
                    let mine: Vec<[f32; 2]> = steps.iter().map(|&t| mine[t]).collect();
                    paths_collide(&mine, pts, person_radius, INTER_PARTS)
                });
                if k == 0 {
                    out.col1_first += hit1 as usize;
                    out.col2_first += hit2 as usize;
                }
                c1 += hit1 as usize;
                c2 += hit2 as usize;
            }
            if k_n > 0 {
                out.col1_mean += c1 as f64 / k_n as f64;
                out.col2_mean += c2 as f64 / k_n as f64;
            }
        }
    }
    out
}

/// Col-I / Col-II of a batch of samples, with TrajNet++'s person radius.
///
/// `primaries[s]` is the scene's primary agent ([`crate::SceneMeta::primary`]); `None` scores
/// every evaluated agent (real, future present at every step) as primary in turn. A named
/// primary is scored only when it is evaluated too.
///
/// # Shapes
/// - `samples`: `[scenes, agents, K, T_pred, 2]`
/// - `future`: `[scenes, agents, T_pred, 2]`
/// - `future_mask`: `[scenes, agents, T_pred]`
/// - `past_mask`: `[scenes, agents, T_obs]`
/// - `agent_mask`: `[scenes, agents]`
pub fn collisions(
    samples: Tensor<5>,
    future: Tensor<4>,
    future_mask: Tensor<3>,
    past_mask: Tensor<3>,
    agent_mask: Tensor<2>,
    primaries: &[Option<usize>],
) -> CollisionSums {
    let [s_n, a_n, k_n, t_n, _] = samples.dims();
    let t_obs = past_mask.dims()[2];
    assert_eq!(primaries.len(), s_n, "one primary entry per scene");
    let v = |t: TensorData| -> Vec<f32> {
        t.convert::<f32>()
            .try_into_vec::<f32>()
            .expect("f32 tensor data")
    };
    let samples = v(samples.into_data());
    let future = v(future.into_data());
    let fm = v(future_mask.into_data());
    let pm = v(past_mask.into_data());
    let am = v(agent_mask.into_data());
    let future_valid: Vec<bool> = fm.iter().map(|&m| m > 0.5).collect();
    let neighbour: Vec<bool> = (0..s_n * a_n)
        .map(|i| am[i] > 0.5 && (0..t_obs).any(|t| pm[i * t_obs + t] > 0.5))
        .collect();
    let primary: Vec<bool> = (0..s_n * a_n)
        .map(|i| {
            let (s, a) = (i / a_n, i % a_n);
            let evaluated = am[i] > 0.5 && (0..t_n).all(|t| future_valid[i * t_n + t]);
            evaluated && primaries[s].is_none_or(|p| p == a)
        })
        .collect();
    collision_sums(
        &samples,
        &future,
        &future_valid,
        &neighbour,
        &primary,
        [s_n, a_n, k_n, t_n],
        PERSON_RADIUS,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, f: impl Fn(usize) -> [f32; 2]) -> Vec<[f32; 2]> {
        (0..n).map(f).collect()
    }

    #[test]
    fn crossing_paths_collide_only_through_the_interpolated_midpoint() {
        // trajnetplusplustools' own test: (x, x) against (x, 21 − x), the last 12 of 21 frames
        // (x = 9..20). They cross at x = 10.5, between two frames: at the frames the distance
        // is at least |2x − 21| ≥ 1 m, at the midpoint of frames 10 and 11 it is 0.
        let a = line(12, |i| [(9 + i) as f32, (9 + i) as f32]);
        let b = line(12, |i| [(9 + i) as f32, (21 - 9 - i) as f32]);
        assert!(paths_collide(&a, &b, PERSON_RADIUS, INTER_PARTS));
        // Without interpolation (1 part: ends only) the crossing is missed.
        assert!(!paths_collide(&a, &b, PERSON_RADIUS, 1));
    }

    #[test]
    fn threshold_is_two_radii_inclusive() {
        // Parallel walks 0.2 m apart collide (<=), 0.21 m apart do not.
        let a = line(3, |i| [i as f32, 0.0]);
        let near = line(3, |i| [i as f32, 0.2]);
        let far = line(3, |i| [i as f32, 0.21]);
        assert!(paths_collide(&a, &near, PERSON_RADIUS, INTER_PARTS));
        assert!(!paths_collide(&a, &far, PERSON_RADIUS, INTER_PARTS));
        // One common point never collides, even on top of each other (upstream's loop).
        assert!(!paths_collide(&a[..1], &a[..1], PERSON_RADIUS, INTER_PARTS));
    }

    /// One scene, three agents, K = 2, T = 3, dt irrelevant.
    /// - agent 0 (primary) walks (0,0) → (2,0) in both samples.
    /// - agent 1: predicted k0 walks along y = 0.15 (hits 0), k1 along y = 5 (misses);
    ///   ground truth along y = 3 (misses).
    /// - agent 2: predicted far away (y = 9) in both samples; ground truth crosses agent 0's
    ///   prediction at step 1 only: (1, 0.1). Its step-2 point is missing.
    fn scene() -> (Vec<f32>, Vec<f32>, Vec<bool>) {
        let walk = |y: f32| line(3, |t| [t as f32, y]);
        let mut samples = Vec::new();
        for agent in [
            [walk(0.0), walk(0.0)],
            [walk(0.15), walk(5.0)],
            [walk(9.0), walk(9.0)],
        ] {
            for k in agent {
                samples.extend(k.iter().flatten());
            }
        }
        let mut future = Vec::new();
        for gt in [
            walk(0.0),
            walk(3.0),
            vec![[0.0, 4.0], [1.0, 0.1], [0.0, 0.0]],
        ] {
            future.extend(gt.iter().flatten());
        }
        let valid = vec![true, true, true, true, true, true, true, true, false];
        (samples, future, valid)
    }

    #[test]
    fn hand_made_scene_counts_col1_against_predictions_and_col2_against_ground_truth() {
        let (samples, future, valid) = scene();
        let r = collision_sums(
            &samples,
            &future,
            &valid,
            &[true, true, true],
            &[true, false, false],
            [1, 3, 2, 3],
            PERSON_RADIUS,
        );
        // Col-I: k0 hits agent 1's prediction (0.15 m apart), k1 misses: first 1, mean 1/2.
        // Col-II: agent 2's valid ground truth is steps 0 and 1: segment (0,4)→(1,0.1) against
        // agent 0's (0,0)→(1,0): at the end point the gap is 0.1 m ≤ 0.2 m, both samples hit.
        assert_eq!(r.primaries, 1);
        assert_eq!(r.with_neighbours, 1);
        assert_eq!((r.col1_first, r.col2_first), (1, 1));
        assert_eq!((r.col1_mean, r.col2_mean), (0.5, 1.0));
        assert_eq!((r.col1_percent(), r.col1_mean_percent()), (100.0, 50.0));

        // Agent 2 does not count as a neighbour (e.g. it appears only after the observation):
        // no ground-truth collision remains.
        let r = collision_sums(
            &samples,
            &future,
            &valid,
            &[true, true, false],
            &[true, false, false],
            [1, 3, 2, 3],
            PERSON_RADIUS,
        );
        assert_eq!((r.col1_first, r.col2_first, r.col2_mean), (1, 0, 0.0));

        // Every agent as primary: agent 1 collides with agent 0 in k0 (Col-I, symmetric); its
        // ground-truth neighbours are 0 (y = 0, 0.15 m from its k0 prediction) and 2.
        let r = collision_sums(
            &samples,
            &future,
            &valid,
            &[true, true, true],
            &[true, true, true],
            [1, 3, 2, 3],
            PERSON_RADIUS,
        );
        assert_eq!(r.primaries, 3);
        // Col-I first: agents 0 and 1 hit each other, agent 2 is alone at y = 9.
        assert_eq!(r.col1_first, 2);
        // Col-II first: agent 0 hits agent 2's GT; agent 1 (k0 at y = 0.15) hits agent 0's GT
        // (y = 0); agent 2 at y = 9 hits nobody.
        assert_eq!(r.col2_first, 2);
    }

    #[test]
    fn tensor_entry_point_reads_masks_and_primaries() {
        let device = Device::flex();
        let (samples, future, valid) = scene();
        let samples = Tensor::<5>::from_data(TensorData::new(samples, [1, 3, 2, 3, 2]), &device);
        let future = Tensor::<4>::from_data(TensorData::new(future, [1, 3, 3, 2]), &device);
        let fm: Vec<f32> = valid.iter().map(|&v| v as u8 as f32).collect();
        let fm = Tensor::<3>::from_data(TensorData::new(fm, [1, 3, 3]), &device);
        let am = Tensor::<2>::ones([1, 3], &device);
        // Agent 2 has no observed point: not a neighbour, so Col-II of agent 0 is 0.
        let pm = Tensor::<3>::from_data(
            TensorData::new(vec![1f32, 1., 1., 1., 0., 0.], [1, 3, 2]),
            &device,
        );
        let r = collisions(
            samples.clone(),
            future.clone(),
            fm.clone(),
            pm,
            am.clone(),
            &[Some(0)],
        );
        assert_eq!((r.primaries, r.col1_first, r.col2_first), (1, 1, 0));
        // All observed, no named primary: agent 2 lacks a future point so it is not scored as
        // a primary, but it is a neighbour.
        let pm = Tensor::<3>::ones([1, 3, 2], &device);
        let r = collisions(samples, future, fm, pm, am, &[None]);
        assert_eq!((r.primaries, r.col1_first, r.col2_first), (2, 2, 2));
    }

    #[test]
    fn sums_add_up() {
        let mut a = CollisionSums {
            primaries: 2,
            with_neighbours: 1,
            col1_first: 1,
            col2_first: 0,
            col1_mean: 0.5,
            col2_mean: 0.25,
        };
        a += a;
        assert_eq!((a.primaries, a.col1_first, a.col2_mean), (4, 2, 0.5));
        assert!(CollisionSums::default().col1_percent().is_nan());
    }
}
