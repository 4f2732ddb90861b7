//! Presence masks of AutoBot-Joint (`process_observations`, `temporal_attn_fn`,
//! `social_attn_decoder_fn` in `models/autobot_joint.py`).
//!
//! Burn's `mask_pad`, like PyTorch's `key_padding_mask`, is `true` = ignore this key.

use burn::prelude::*;

/// The "missing" mask of the observed past, padded with missing agents up to `agents`.
///
/// `true` where agent `n` has no observed point at step `t`; the ego (agent 0) is forced to
/// "present" at every step, as AutoBots' `opps_masks` (built from `[1, agents_in[..., -1]]`).
///
/// # Shapes
/// - `past_mask`: `[scenes, A, T_obs]`, 1 = the point exists (`A <= agents`)
/// - returns `[scenes, agents, T_obs]`
pub fn observed_missing(past_mask: Tensor<3>, agents: usize) -> Tensor<3, Bool> {
    let [s, a, t] = past_mask.dims();
    let device = past_mask.device();
    let present = if a < agents {
        Tensor::cat(
            vec![past_mask, Tensor::zeros([s, agents - a, t], &device)],
            1,
        )
    } else {
        past_mask
    };
    let ego = Tensor::<3>::ones([s, 1, t], &device);
    let present = present.slice_assign([0..s, 0..1, 0..t], ego);
    present.lower_elem(0.5)
}

/// AutoBots' guard for the temporal attention: a row with every step missing gets its last
/// step unmasked, so that no attention row is empty.
///
/// # Shapes
/// - `missing`: `[rows, T]`; returns `[rows, T]`
pub fn guard_empty_rows(missing: Tensor<2, Bool>) -> Tensor<2, Bool> {
    let [rows, t] = missing.dims();
    let all_missing = missing
        .clone()
        .int()
        .sum_dim(1)
        .equal_elem(t as i64)
        .reshape([rows, 1]);
    let last = Tensor::<2, Bool>::from_data(
        TensorData::new((0..t).map(|i| i == t - 1).collect::<Vec<bool>>(), [1, t]),
        &missing.device(),
    )
    .expand([rows, t]);
    // Unmask (set false) the last column of the all-missing rows.
    missing.bool_and(all_missing.expand([rows, t]).bool_and(last).bool_not())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ego_forced_present_padding_missing_and_guard() {
        let device = Device::flex();
        // 1 scene, 2 real agents, 3 steps; the ego misses step 0, agent 1 misses everything.
        let pm = Tensor::<3>::from_data(
            TensorData::new(vec![0.0f32, 1.0, 1.0, 0.0, 0.0, 0.0], [1, 2, 3]),
            &device,
        );
        let m = observed_missing(pm, 3);
        let v: Vec<bool> = m.clone().into_data().try_into_vec().unwrap();
        assert_eq!(
            v,
            vec![false, false, false, true, true, true, true, true, true]
        );
        let g: Vec<bool> = guard_empty_rows(m.reshape([3, 3]))
            .into_data()
            .try_into_vec()
            .unwrap();
        assert_eq!(
            g,
            vec![false, false, false, true, true, false, true, true, false]
        );
    }
}
