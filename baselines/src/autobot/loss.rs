//! The AutoBot-Joint training loss (`nll_loss_multimodes_joint` and `l2_loss_fde_joint` in
//! `utils/train_helpers.py`, weights from the README's TrajNet++ command).

use burn::prelude::*;
use burn::tensor::activation::log_softmax;

/// Weights of the loss terms (README: `--entropy-weight 40 --kl-weight 20`, the ADE/FDE term's
/// factor 100 is hard-coded in `l2_loss_fde_joint`).
#[derive(Config, Debug, Copy, PartialEq)]
pub struct LossWeights {
    /// Entropy term (`--entropy-weight 40`).
    #[config(default = 40.0)]
    pub entropy: f64,
    /// KL term (`--kl-weight 20`).
    #[config(default = 20.0)]
    pub kl: f64,
    /// ADE/FDE auxiliary term (`100.0 *` in `l2_loss_fde_joint`; 0 = `--use-FDEADE-aux-loss`
    /// off).
    #[config(default = 100.0)]
    pub aux: f64,
}

/// The terms of one evaluation of the loss, each `[1]` and already weighted;
/// `total = nll + entropy + kl + aux` is what the original back-propagates.
#[derive(Clone, Debug)]
pub struct LossTerms {
    /// `Σ_k mean_b w[b,k]·NLL_k[b]` (Laplace NLL, posterior weights `w` without gradient).
    pub nll: Tensor<1>,
    /// `weight · mean_b max_k mean_n Σ_t H` (bivariate-Gaussian entropy, no mask).
    pub entropy: Tensor<1>,
    /// `weight · KL(w ‖ π)` (batch mean); its gradient reaches only the mode probabilities.
    pub kl: Tensor<1>,
    /// `weight · mean_b min_k (ADE_k + FDE_k)` on the μ tracks.
    pub aux: Tensor<1>,
    /// The sum of the four.
    pub total: Tensor<1>,
}

/// Keeps `sqrt` differentiable where a μ equals its target exactly (masked padding cells).
const NORM_EPS: f64 = 1e-12;

/// The complete AutoBot-Joint loss, a per-scene mean (every term is a mean over the batch).
///
/// # Shapes
/// - `pred`: `[scenes, c, N, T, 5]` (`μx, μy, σx, σy, ρ`)
/// - `log_probs`: `[scenes, c]`, log of the mode probabilities
/// - `future`: `[scenes, N, T, 2]` (0 where missing)
/// - `future_mask`: `[scenes, N, T]`, 1 = the point exists, the ego forced to 1
pub fn autobot_loss(
    pred: Tensor<5>,
    log_probs: Tensor<2>,
    future: Tensor<4>,
    future_mask: Tensor<3>,
    weights: &LossWeights,
) -> LossTerms {
    let [b, c, n, t, _] = pred.dims();
    let mu = pred.clone().narrow(4, 0, 2);
    let sigma = pred.clone().narrow(4, 2, 2);
    let rho = pred.narrow(4, 4, 1).reshape([b, c, n, t]);
    let g = future.unsqueeze_dim::<5>(1);
    let m = future_mask.unsqueeze_dim::<4>(1);

    // 1. Per-mode scene NLL: Laplace on x and y, mean over the active agents per step, summed
    //    over the steps.
    let laplace =
        sigma.clone().mul_scalar(2.0).log() + (g.clone() - mu.clone()).abs() / sigma.clone();
    let per_cell = laplace.sum_dim(4).reshape([b, c, n, t]);
    let per_step = (per_cell * m.clone()).sum_dim(2) / m.clone().sum_dim(2);
    let nll_k = per_step.sum_dim(3).reshape([b, c]);

    // 2. Posterior over the modes, without gradient.
    let log_w = log_softmax(log_probs.clone().detach() - nll_k.clone().detach(), 1);
    let w = log_w.clone().exp();

    // 3. Σ_k mean_b w·NLL_k.
    let nll = (w.clone() * nll_k).sum_dim(1).mean();

    // 4. Entropy of the bivariate Gaussian (σx, σy, ρ), every agent (no mask), worst mode.
    let sx = sigma.clone().narrow(4, 0, 1).reshape([b, c, n, t]);
    let sy = sigma.narrow(4, 1, 1).reshape([b, c, n, t]);
    let h = (sx * sy).log()
        + (rho.clone() * rho)
            .neg()
            .add_scalar(1.0)
            .log()
            .mul_scalar(0.5)
        + (1.0 + (2.0 * std::f64::consts::PI).ln());
    let entropy = h
        .sum_dim(3)
        .mean_dim(2)
        .reshape([b, c])
        .max_dim(1)
        .mean()
        .mul_scalar(weights.entropy);

    // 5. KLDiv(batchmean) between the posterior (target) and the prior.
    let kl = (w * (log_w - log_probs))
        .sum()
        .div_scalar(b as f64)
        .mul_scalar(weights.kl);

    // 6. Winner-takes-all ADE + FDE on μ, masked, divided by N (padding included).
    let dist = (mu - g)
        .square()
        .sum_dim(4)
        .add_scalar(NORM_EPS)
        .sqrt()
        .reshape([b, c, n, t]);
    let masked = dist * m;
    let fde = masked
        .clone()
        .narrow(3, t - 1, 1)
        .sum_dim(2)
        .div_scalar(n as f64)
        .reshape([b, c]);
    let ade = masked
        .sum_dim(2)
        .div_scalar(n as f64)
        .mean_dim(3)
        .reshape([b, c]);
    let aux = (ade + fde).min_dim(1).mean().mul_scalar(weights.aux);

    let total = nll.clone() + entropy.clone() + kl.clone() + aux.clone();
    LossTerms {
        nll,
        entropy,
        kl,
        aux,
        total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One scene, one agent, one step, two modes, hand-computed.
    #[test]
    fn hand_computed_terms() {
        let device = Device::flex();
        // mode 0: μ = (0, 0), σ = (1, 1), ρ = 0; mode 1: μ = (1, 0), σ = (2, 1), ρ = 0.5.
        let pred = Tensor::<5>::from_data(
            TensorData::new(
                vec![0.0f32, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 2.0, 1.0, 0.5],
                [1, 2, 1, 1, 5],
            ),
            &device,
        );
        let log_probs = Tensor::<2>::from_data(
            TensorData::new(vec![0.25f32.ln(), 0.75f32.ln()], [1, 2]),
            &device,
        );
        let future =
            Tensor::<4>::from_data(TensorData::new(vec![1.0f32, 1.0], [1, 1, 1, 2]), &device);
        let mask = Tensor::<3>::ones([1, 1, 1], &device);
        let t = autobot_loss(pred, log_probs, future, mask, &LossWeights::new());
        let ln2 = 2f64.ln();
        // NLL_0 = 2·(ln 2 + 1); NLL_1 = (ln 4 + 0) + (ln 2 + 1).
        let (n0, n1) = (2.0 * (ln2 + 1.0), 2.0 * ln2 + ln2 + 1.0);
        let (l0, l1) = (0.25f64.ln() - n0, 0.75f64.ln() - n1);
        let z = (l0.exp() + l1.exp()).ln();
        let (w0, w1) = ((l0 - z).exp(), (l1 - z).exp());
        let nll = w0 * n0 + w1 * n1;
        let h0 = 1.0 + (2.0 * std::f64::consts::PI).ln();
        let h1 = h0 + 2f64.ln() + 0.5 * (0.75f64).ln();
        let ent = 40.0 * h0.max(h1);
        let kl = 20.0 * (w0 * (w0.ln() - 0.25f64.ln()) + w1 * (w1.ln() - 0.75f64.ln()));
        // ADE = FDE = distance: mode 0 √2, mode 1 1.
        let aux = 100.0 * (2.0 * 2f64.sqrt()).min(2.0);
        let v = |x: Tensor<1>| x.into_scalar::<f32>() as f64;
        for (got, want) in [
            (v(t.nll), nll),
            (v(t.entropy), ent),
            (v(t.kl), kl),
            (v(t.aux), aux),
            (v(t.total), nll + ent + kl + aux),
        ] {
            assert!(
                (got - want).abs() < 1e-4 * want.abs().max(1.0),
                "{got} vs {want}"
            );
        }
    }
}
