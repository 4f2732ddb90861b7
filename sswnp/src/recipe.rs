//! How the two views enter `L_total`: their weighting and the anchoring of the noisy view.
//!
//! Both default to the paper's recipe (summed views, every observed point noised, the clean
//! target); the other settings exist to measure why the paper's recipe costs clean accuracy
//! (`results/eth/sswnp-study.md`).

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::scene::Target;

/// How the clean and the noisy view's `L_tp` are combined into `L_sup`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ViewWeighting {
    /// `L_sup = L_tp(clean) + L_tp(noisy)` (paper eq. 6). Under plain SGD this doubles the
    /// step of the plain model wherever the two views' losses agree (small ω).
    #[default]
    Sum,
    /// `L_sup = ½·(L_tp(clean) + L_tp(noisy))`: the plain model's step size. `L_ss` keeps its
    /// weight λ.
    Mean,
}

impl ViewWeighting {
    /// The factor on each view's `L_tp` when both views are in `L_sup`.
    pub fn per_view(self) -> f64 {
        match self {
            Self::Sum => 1.0,
            Self::Mean => 0.5,
        }
    }
}

/// Where the noisy view is anchored, for any model.
///
/// A decoder that predicts relative to the last observed position is scored, on the noisy
/// view, from a noised starting point against the clean future: an error of order ω that it
/// cannot remove. The two other settings take that error away in two ways.
///
/// Models that already keep the clean anchor inside their noisy view (SSAGCN, Graph-TERN with
/// its `noisy_anchor: Clean`) say so with [`crate::Predictor::keeps_clean_anchor`];
/// [`ShiftTarget`](Self::ShiftTarget) is refused for them, since it would shift twice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum NoisyAnchor {
    /// Every observed point noised, the clean target (the paper).
    #[default]
    Noisy,
    /// The last observed point is left clean (`Φ[T_obs−1] = 0`); the target is clean.
    CleanLast,
    /// Every observed point noised, and the noisy view's target translated by the last
    /// observed point's noise: `Y + Φ[T_obs−1]` (what a model relative to its last point sees
    /// as the clean future displacement).
    ShiftTarget,
}

impl NoisyAnchor {
    /// Which observed waypoints may be noised under this anchoring, given the model's mask,
    /// `[scenes, agents, T_obs]`.
    pub fn noise_mask(self, mask: Tensor<3>) -> Tensor<3> {
        match self {
            Self::Noisy | Self::ShiftTarget => mask,
            Self::CleanLast => {
                let [s, a, t] = mask.dims();
                if t == 0 {
                    return mask;
                }
                let device = mask.device();
                let keep = Tensor::cat(
                    vec![
                        Tensor::<3>::ones([1, 1, t - 1], &device),
                        Tensor::<3>::zeros([1, 1, 1], &device),
                    ],
                    2,
                );
                mask * keep.expand([s, a, t])
            }
        }
    }

    /// The target the noisy view's `L_tp` is scored against. `phi` is `[scenes, agents,
    /// T_obs, 2]`; the target's future `[scenes, agents, T_pred, 2]` is translated where it
    /// exists (padding stays 0).
    pub fn noisy_target(self, target: &Target, phi: &Tensor<4>) -> Target {
        match self {
            Self::Noisy | Self::CleanLast => target.clone(),
            Self::ShiftTarget => {
                let [s, a, t, _] = phi.dims();
                let [_, _, t_pred, _] = target.future.dims();
                let last = phi.clone().narrow(2, t - 1, 1).expand([s, a, t_pred, 2]);
                let exists = target.future_mask.clone().unsqueeze_dim::<4>(3);
                Target {
                    future: target.future.clone() + last * exists,
                    future_mask: target.future_mask.clone(),
                }
            }
        }
    }
}

/// Where a port whose decoder starts from the last observed position starts the noisy view
/// (a model's own setting, beside the wrapper's [`NoisyAnchor`]; Graph-TERN and GroupNet take it
/// as `noisy_anchor`).
///
/// Such a model measures its targets (e.g. future displacements) from the last observed
/// position and integrates its predictions from it. On the noisy view that point is noisy:
/// measuring the targets from the clean point but integrating from the noisy one leaves an
/// endpoint error of `Φ[T_obs−1]`, of order ω, that no model can remove. These are the two
/// consistent choices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DecoderAnchor {
    /// Targets and starting point are both the **noisy** last observed position: the noisy
    /// past is simply the model's input (the literal reading of the paper), scored against the
    /// clean future.
    #[serde(alias = "noisy")]
    Noisy,
    /// Targets and starting point are both the **clean** last observed position: the noisy
    /// view only changes the network's input ([`crate::Predictor::keeps_clean_anchor`]).
    #[serde(alias = "clean")]
    Clean,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn clean_last_zeroes_only_the_last_step_of_the_mask() {
        let d = Device::flex();
        // One scene, two agents, three steps; the second agent misses its first point.
        let mask = Tensor::<3>::from_data(
            TensorData::new(vec![1.0f32, 1.0, 1.0, 0.0, 1.0, 1.0], [1, 2, 3]),
            &d,
        );
        assert_eq!(
            values(NoisyAnchor::CleanLast.noise_mask(mask.clone())),
            vec![1.0, 1.0, 0.0, 0.0, 1.0, 0.0]
        );
        assert_eq!(
            values(NoisyAnchor::Noisy.noise_mask(mask.clone())),
            values(mask.clone())
        );
        assert_eq!(
            values(NoisyAnchor::ShiftTarget.noise_mask(mask.clone())),
            values(mask)
        );
    }

    #[test]
    fn shift_target_adds_the_last_points_noise_where_the_future_exists() {
        let d = Device::flex();
        // One scene, one agent, T_obs 2, T_pred 3; Φ at the last observed step is (0.5, −1).
        let phi = Tensor::<4>::from_data(
            TensorData::new(vec![9.0f32, 9.0, 0.5, -1.0], [1, 1, 2, 2]),
            &d,
        );
        let target = Target {
            future: Tensor::<4>::from_data(
                TensorData::new(vec![1.0f32, 2.0, 3.0, 4.0, 0.0, 0.0], [1, 1, 3, 2]),
                &d,
            ),
            future_mask: Tensor::<3>::from_data(
                TensorData::new(vec![1.0f32, 1.0, 0.0], [1, 1, 3]),
                &d,
            ),
        };
        let shifted = NoisyAnchor::ShiftTarget.noisy_target(&target, &phi);
        // By hand: (1 + 0.5, 2 − 1), (3 + 0.5, 4 − 1), and the missing third point stays 0.
        assert_eq!(values(shifted.future), vec![1.5, 1.0, 3.5, 3.0, 0.0, 0.0]);
        assert_eq!(values(shifted.future_mask), vec![1.0, 1.0, 0.0]);
        for a in [NoisyAnchor::Noisy, NoisyAnchor::CleanLast] {
            assert_eq!(
                values(a.noisy_target(&target, &phi).future),
                values(target.future.clone())
            );
        }
    }

    #[test]
    fn decoder_anchors_read_both_spellings_of_older_configs() {
        for (text, want) in [
            ("\"Clean\"", DecoderAnchor::Clean),
            ("\"clean\"", DecoderAnchor::Clean),
            ("\"Noisy\"", DecoderAnchor::Noisy),
            ("\"noisy\"", DecoderAnchor::Noisy),
        ] {
            assert_eq!(
                serde_json::from_str::<DecoderAnchor>(text).unwrap(),
                want,
                "{text}"
            );
        }
        assert!(serde_json::from_str::<DecoderAnchor>("\"Cleaner\"").is_err());
    }

    #[test]
    fn the_defaults_are_the_papers() {
        assert_eq!(ViewWeighting::default(), ViewWeighting::Sum);
        assert_eq!(NoisyAnchor::default(), NoisyAnchor::Noisy);
        assert_eq!(ViewWeighting::Sum.per_view(), 1.0);
        assert_eq!(ViewWeighting::Mean.per_view(), 0.5);
    }
}
