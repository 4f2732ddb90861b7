//! Best-of-K displacement metrics (minADE / minFDE), usable on their own and, through
//! [`crate::train`], as burn-train metrics; TrajNet++'s collision rates (Col-I / Col-II) in
//! [`collision`].
//!
//! Definitions (all in the dataset's unit, metres for ETH-UCY):
//! - `ADE_k(a) = mean_{t<h} ||ŷ_k(a,t) − y(a,t)||`, `FDE_k(a) = ||ŷ_k(a,h−1) − y(a,h−1)||`, with
//!   `h` the horizon in steps (`T_pred` unless set).
//! - [`MinReduction::PerAgent`]: `minADE = mean_a min_k ADE_k(a)` and `minFDE = mean_a min_k
//!   FDE_k(a)`, two independent minima (Graph-TERN, GroupNet, Social-STGCNN).
//! - [`MinReduction::PerAgentBestAde`]: `k* = argmin_k ADE_k(a)`, `minFDE = mean_a FDE_{k*}(a)`
//!   (SSAGCN's `test.py`).
//! - [`MinReduction::Joint`]: per scene, `k* = argmin_k Σ_a ADE_k(a)` and independently
//!   `k** = argmin_k Σ_a FDE_k(a)`: one sample index for all agents of a scene (AutoBots'
//!   scene-level metric).
//! - Averages are over agent-windows (every evaluated agent of every window counts once).
//!   An agent is evaluated when it is real (`agent_mask`) and all of its future points up to
//!   the horizon exist (`future_mask`).

use std::fmt;
use std::str::FromStr;

pub mod collision;
pub use collision::{CollisionSums, collision_sums, collisions};

use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// How the minimum over the K samples is taken.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MinReduction {
    /// Per agent, independent minima of ADE and FDE.
    #[default]
    PerAgent,
    /// Per agent, FDE of the best-ADE sample.
    PerAgentBestAde,
    /// Per scene, one sample for all agents.
    Joint,
}

impl MinReduction {
    /// Every variant, for help texts and tests.
    pub const ALL: [MinReduction; 3] = [Self::PerAgent, Self::PerAgentBestAde, Self::Joint];

    /// The name used in configs, CLIs and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::PerAgent => "per-agent",
            Self::PerAgentBestAde => "per-agent-best-ade",
            Self::Joint => "joint",
        }
    }
}

impl fmt::Display for MinReduction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for MinReduction {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|r| r.as_str() == s).ok_or_else(|| {
            format!("unknown min reduction `{s}`, expected one of per-agent, per-agent-best-ade, joint")
        })
    }
}

/// Sums of best-of-K errors, to be added up over batches and divided at the end.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DisplacementSums {
    /// Σ of min ADE over evaluated agents.
    pub ade: f64,
    /// Σ of min FDE over evaluated agents.
    pub fde: f64,
    /// Evaluated agent-windows.
    pub agents: usize,
    /// Windows with at least one evaluated agent.
    pub windows: usize,
}

impl DisplacementSums {
    /// minADE (NaN when nothing was evaluated).
    pub fn min_ade(&self) -> f64 {
        self.ade / self.agents as f64
    }
    /// minFDE (NaN when nothing was evaluated).
    pub fn min_fde(&self) -> f64 {
        self.fde / self.agents as f64
    }
}

impl std::ops::AddAssign for DisplacementSums {
    fn add_assign(&mut self, o: Self) {
        self.ade += o.ade;
        self.fde += o.fde;
        self.agents += o.agents;
        self.windows += o.windows;
    }
}

/// Best-of-K errors on plain slices.
///
/// - `samples`: `[scenes, agents, k, t_pred, 2]`, row-major
/// - `target`: `[scenes, agents, t_pred, 2]`
/// - `evaluated`: `[scenes, agents]`, which agents count
/// - `horizon`: steps to evaluate (1..=t_pred)
pub fn displacement_sums(
    samples: &[f32],
    target: &[f32],
    evaluated: &[bool],
    [s_n, a_n, k_n, t_n]: [usize; 4],
    horizon: usize,
    reduction: MinReduction,
) -> DisplacementSums {
    assert!(
        horizon >= 1 && horizon <= t_n,
        "horizon {horizon} outside 1..={t_n}"
    );
    assert_eq!(samples.len(), s_n * a_n * k_n * t_n * 2);
    assert_eq!(target.len(), s_n * a_n * t_n * 2);
    let dist = |s: usize, a: usize, k: usize, t: usize| -> f64 {
        let i = (((s * a_n + a) * k_n + k) * t_n + t) * 2;
        let j = ((s * a_n + a) * t_n + t) * 2;
        let dx = (samples[i] - target[j]) as f64;
        let dy = (samples[i + 1] - target[j + 1]) as f64;
        (dx * dx + dy * dy).sqrt()
    };
    let mut out = DisplacementSums::default();
    let mut ade_k = vec![0f64; k_n];
    let mut fde_k = vec![0f64; k_n];
    for s in 0..s_n {
        let agents: Vec<usize> = (0..a_n).filter(|&a| evaluated[s * a_n + a]).collect();
        if agents.is_empty() {
            continue;
        }
        out.windows += 1;
        out.agents += agents.len();
        let mut scene_ade = vec![0f64; k_n];
        let mut scene_fde = vec![0f64; k_n];
        for &a in &agents {
            for k in 0..k_n {
                ade_k[k] = (0..horizon).map(|t| dist(s, a, k, t)).sum::<f64>() / horizon as f64;
                fde_k[k] = dist(s, a, k, horizon - 1);
                scene_ade[k] += ade_k[k];
                scene_fde[k] += fde_k[k];
            }
            match reduction {
                MinReduction::PerAgent => {
                    out.ade += ade_k.iter().copied().fold(f64::INFINITY, f64::min);
                    out.fde += fde_k.iter().copied().fold(f64::INFINITY, f64::min);
                }
                MinReduction::PerAgentBestAde => {
                    let best = argmin(&ade_k);
                    out.ade += ade_k[best];
                    out.fde += fde_k[best];
                }
                MinReduction::Joint => {}
            }
        }
        if reduction == MinReduction::Joint {
            out.ade += scene_ade[argmin(&scene_ade)];
            out.fde += scene_fde[argmin(&scene_fde)];
        }
    }
    out
}

fn argmin(v: &[f64]) -> usize {
    // First index of the smallest value, so ties pick the lowest sample index.
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x < v[best] {
            best = i;
        }
    }
    best
}

/// Best-of-K errors of a batch of samples against its ground truth.
///
/// # Shapes
/// - `samples`: `[scenes, agents, K, T_pred, 2]`
/// - `future`: `[scenes, agents, T_pred, 2]`
/// - `future_mask`: `[scenes, agents, T_pred]`
/// - `agent_mask`: `[scenes, agents]`
pub fn min_displacement(
    samples: Tensor<5>,
    future: Tensor<4>,
    future_mask: Tensor<3>,
    agent_mask: Tensor<2>,
    horizon: usize,
    reduction: MinReduction,
) -> DisplacementSums {
    let [s, a, k, t, _] = samples.dims();
    let samples: Vec<f32> = samples
        .into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 samples");
    let target: Vec<f32> = future
        .into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 future");
    let fm: Vec<f32> = future_mask
        .into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 mask");
    let am: Vec<f32> = agent_mask
        .into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 mask");
    let evaluated: Vec<bool> = (0..s * a)
        .map(|i| am[i] > 0.5 && (0..horizon).all(|h| fm[i * t + h] > 0.5))
        .collect();
    displacement_sums(
        &samples,
        &target,
        &evaluated,
        [s, a, k, t],
        horizon,
        reduction,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    // One scene, two agents, K = 2, T = 2. Targets at the origin so distances are easy.
    // agent 0: k0 = (3,4),(3,4) -> d 5,5 ; k1 = (0,0),(0,10) -> d 0,10
    //   ADE k0 = 5, k1 = 5 ... make them differ: k1 = (0,0),(0,8) -> ADE 4, FDE 8
    // agent 1: k0 = (1,0),(1,0) -> ADE 1, FDE 1 ; k1 = (0,6),(0,6) -> ADE 6, FDE 6
    fn case() -> (Vec<f32>, Vec<f32>, Vec<bool>) {
        let samples = vec![
            3., 4., 3., 4., /* a0 k0 */ 0., 0., 0., 8., /* a0 k1 */
            1., 0., 1., 0., /* a1 k0 */ 0., 6., 0., 6., /* a1 k1 */
        ];
        (samples, vec![0.0; 8], vec![true, true])
    }

    #[test]
    fn per_agent_takes_independent_minima() {
        let (s, t, e) = case();
        let r = displacement_sums(&s, &t, &e, [1, 2, 2, 2], 2, MinReduction::PerAgent);
        // a0: min ADE = min(5, 4) = 4, min FDE = min(5, 8) = 5; a1: 1 and 1.
        assert_eq!((r.ade, r.fde, r.agents, r.windows), (5.0, 6.0, 2, 1));
        assert_eq!((r.min_ade(), r.min_fde()), (2.5, 3.0));
    }

    #[test]
    fn best_ade_couples_fde_to_the_best_ade_sample() {
        let (s, t, e) = case();
        let r = displacement_sums(&s, &t, &e, [1, 2, 2, 2], 2, MinReduction::PerAgentBestAde);
        // a0: best ADE is k1 (4) whose FDE is 8; a1: k0, 1 and 1.
        assert_eq!((r.ade, r.fde), (5.0, 9.0));
    }

    #[test]
    fn joint_uses_one_sample_per_scene() {
        let (s, t, e) = case();
        let r = displacement_sums(&s, &t, &e, [1, 2, 2, 2], 2, MinReduction::Joint);
        // scene ADE: k0 = 5 + 1 = 6, k1 = 4 + 6 = 10 -> 6; scene FDE: k0 = 5 + 1 = 6, k1 = 14 -> 6.
        assert_eq!((r.ade, r.fde, r.agents), (6.0, 6.0, 2));
        assert_eq!(r.min_ade(), 3.0);
    }

    #[test]
    fn horizon_cuts_the_trajectory() {
        let (s, t, e) = case();
        let r = displacement_sums(&s, &t, &e, [1, 2, 2, 2], 1, MinReduction::PerAgent);
        // Only step 0: a0 k0 = 5, k1 = 0 -> 0; a1 k0 = 1 -> 1. ADE = FDE at h = 1.
        assert_eq!((r.ade, r.fde), (1.0, 1.0));
    }

    #[test]
    fn unevaluated_agents_and_empty_scenes_do_not_count() {
        let (s, t, _) = case();
        let r = displacement_sums(
            &s,
            &t,
            &[false, true],
            [1, 2, 2, 2],
            2,
            MinReduction::PerAgent,
        );
        assert_eq!((r.ade, r.fde, r.agents, r.windows), (1.0, 1.0, 1, 1));
        let r = displacement_sums(
            &s,
            &t,
            &[false, false],
            [1, 2, 2, 2],
            2,
            MinReduction::Joint,
        );
        assert_eq!((r.agents, r.windows), (0, 0));
        assert!(r.min_ade().is_nan());
    }

    #[test]
    fn tensor_entry_point_masks_missing_futures() {
        let device = Device::flex();
        let (s, t, _) = case();
        let samples = Tensor::<5>::from_data(TensorData::new(s, [1, 2, 2, 2, 2]), &device);
        let future = Tensor::<4>::from_data(TensorData::new(t, [1, 2, 2, 2]), &device);
        // Agent 0 lacks its last future point: it is skipped at horizon 2, kept at horizon 1.
        let fm =
            Tensor::<3>::from_data(TensorData::new(vec![1f32, 0., 1., 1.], [1, 2, 2]), &device);
        let am = Tensor::<2>::ones([1, 2], &device);
        let r = min_displacement(
            samples.clone(),
            future.clone(),
            fm.clone(),
            am.clone(),
            2,
            MinReduction::PerAgent,
        );
        assert_eq!((r.ade, r.agents), (1.0, 1));
        let r = min_displacement(samples, future, fm, am, 1, MinReduction::PerAgent);
        assert_eq!((r.ade, r.agents), (1.0, 2));
    }

    #[test]
    fn reduction_names_round_trip() {
        for r in MinReduction::ALL {
            assert_eq!(r.as_str().parse::<MinReduction>().unwrap(), r);
        }
        assert!(
            "best"
                .parse::<MinReduction>()
                .unwrap_err()
                .contains("per-agent")
        );
    }
}
