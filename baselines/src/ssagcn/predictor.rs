//! SSAGCN as an SSWNP [`Predictor`].
//!
//! - `Θ_fe` = the ST block output (GCN over the soft-attention graph + temporal CNN, scene
//!   channels included), `5 × T_obs = 40` features per pedestrian (spec §6).
//! - `Θ_sup` = the TXP-CNN and the bivariate Gaussian head.
//! - The noisy view: the wrapper perturbs the absolute observed positions; [`Predictor::encode`]
//!   rebuilds the displacements *and* the soft-attention graph from them, so `Ã` follows the
//!   noise. The scene features are unchanged.

use burn::prelude::*;
use sswnp::{Observed, Predictor, Target, Views};

use super::model::{Ssagcn, SsagcnFeatures};
use super::st_block::BLOCK_CHANNELS;

impl Predictor for Ssagcn {
    type Features = SsagcnFeatures;

    fn feature_dim(&self) -> usize {
        BLOCK_CHANNELS * self.obs_len()
    }

    /// Displacements, graph and ST block from the absolute past; scene features from
    /// [`Ssagcn::with_scene_map`] (zeros by default).
    fn encode(&self, observed: &Observed) -> SsagcnFeatures {
        let scene = self.default_scene_input(observed.agents.len(), &observed.past.device());
        self.encode_with_scene(observed, &scene)
    }

    /// `[S, 5, T, A]` → `[S, A, 5·T]` (channel-major per agent).
    fn agent_features(&self, features: &SsagcnFeatures) -> Tensor<3> {
        let [s, c, t, a] = features.st.dims();
        features
            .st
            .clone()
            .permute([0, 3, 1, 2])
            .reshape([s, a, c * t])
    }

    /// `k` samples per agent, each frame drawn independently, integrated from the anchor:
    /// `[S, A, k, T_pred, 2]`.
    fn decode(&self, features: &SsagcnFeatures, k: usize) -> Tensor<5> {
        self.sample_positions(features, k)
    }

    /// Bivariate Gaussian NLL against the clean future displacements.
    fn loss(&self, features: &SsagcnFeatures, target: &Target) -> Tensor<1> {
        self.trajectory_loss(features, target)
    }

    // `encode_views` carries the clean anchor into the noisy view.
    fn keeps_clean_anchor(&self) -> bool {
        true
    }

    /// Both views in one batched pass. The noisy view keeps the clean anchor, so its target
    /// displacements (and decoded positions) start from the clean last observed point, as the
    /// original's `V_tr` does (spec §6.5).
    fn encode_views(&self, clean: &Observed, noisy: &Observed) -> Views<SsagcnFeatures> {
        let s = clean.agents.len();
        let both = Observed {
            past: Tensor::cat(vec![clean.past.clone(), noisy.past.clone()], 0),
            past_mask: Tensor::cat(vec![clean.past_mask.clone(), noisy.past_mask.clone()], 0),
            agent_mask: Tensor::cat(vec![clean.agent_mask.clone(), noisy.agent_mask.clone()], 0),
            agents: clean.agents.iter().chain(&noisy.agents).copied().collect(),
            dt: clean.dt,
        };
        let f = self.encode(&both);
        let half = |x: SsagcnFeatures, from: usize| SsagcnFeatures {
            st: x.st.narrow(0, from, s),
            anchor: x.anchor.narrow(0, 0, s), // the clean anchor for both views
            agent_mask: x.agent_mask.narrow(0, from, s),
            agents: x.agents[from..from + s].to_vec(),
        };
        // One pass for both views: their graphs are shared.
        Views::shared(half(f.clone(), 0), half(f, s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sswnp::SceneBatcher;

    use crate::ssagcn::SsagcnConfig;
    use crate::ssagcn::reference::walkers;

    fn setup() -> (Device, Ssagcn, sswnp::SceneBatch) {
        let d = Device::flex();
        d.seed(2);
        let m = SsagcnConfig::new().init(&d).unwrap();
        let b = SceneBatcher::default().batch_scenes(&[walkers(3, 1), walkers(5, 2)], &d);
        (d, m, b)
    }

    #[test]
    fn shapes() {
        let (_d, m, b) = setup();
        assert_eq!(m.feature_dim(), 40);
        let f = m.encode(&b.observed);
        assert_eq!(m.agent_features(&f).dims(), [2, 5, 40]);
        assert_eq!(m.decode(&f, 20).dims(), [2, 5, 20, 12, 2]);
        assert_eq!(m.loss(&f, &b.target).dims(), [1]);
    }

    /// Feature `c·T + t` of agent `a` is `st[c, t, a]`.
    #[test]
    fn agent_feature_layout() {
        let (_d, m, b) = setup();
        let f = m.encode(&b.observed);
        let st = f.st.clone().into_data().try_into_vec::<f32>().unwrap(); // [2,5,8,5]
        let af = m
            .agent_features(&f)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap(); // [2,5,40]
        for (s, a, c, t) in [(0, 1, 3, 6), (1, 4, 0, 2), (1, 0, 4, 7)] {
            assert_eq!(
                af[(s * 5 + a) * 40 + c * 8 + t],
                st[((s * 5 + c) * 8 + t) * 5 + a]
            );
        }
    }

    /// The noisy view rebuilds the graph from the noisy positions: the batched `encode_views`
    /// equals encoding the noisy observation on its own (apart from the anchor), and differs
    /// from the clean features.
    #[test]
    fn views_rebuild_graph_from_noisy_positions() {
        let (d, m, b) = setup();
        let noise = Tensor::<4>::random(
            b.observed.past.dims(),
            burn::tensor::Distribution::Normal(0.0, 0.1),
            &d,
        ) * b.observed.past_mask.clone().reshape([2, 5, 8, 1]);
        let noisy = b.observed.with_past(b.observed.past.clone() + noise);
        let (fc, fnz) = m.encode_views(&b.observed, &noisy).into_pair();
        let alone = m.encode(&noisy);
        let diff = (fnz.st.clone() - alone.st).abs().max().into_scalar::<f32>() as f64;
        assert!(diff < 1e-5, "{diff}");
        let moved = (fnz.st - fc.st.clone()).abs().max().into_scalar::<f32>() as f64;
        assert!(moved > 1e-3, "noise did not reach the features: {moved}");
        let anchor = (fnz.anchor - fc.anchor).abs().max().into_scalar::<f32>() as f64;
        assert_eq!(anchor, 0.0);
        let clean_alone = m.encode(&b.observed).st;
        assert!(((fc.st - clean_alone).abs().max().into_scalar::<f32>() as f64) < 1e-5);
    }

    /// A few SGD steps on one batch lower the loss.
    #[test]
    fn tiny_overfit() {
        use burn::optim::{GradientsParams, SgdConfig};
        let (d, _m, b) = setup();
        let ad = d.autodiff();
        ad.seed(4);
        let mut model = SsagcnConfig::new().init(&ad).unwrap();
        let b = b.to_device(&ad);
        let mut opt = SgdConfig::new().init();
        let mut first = None;
        let mut last = 0.0;
        for _ in 0..40 {
            let f = model.encode(&b.observed);
            let loss = model.loss(&f, &b.target);
            last = loss.clone().into_scalar::<f32>() as f64;
            first.get_or_insert(last);
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = opt.step(0.005, model, grads);
        }
        let first = first.unwrap();
        // The initialisation depends on what other tests drew from the shared device RNG, so
        // the rate is kept well below where this NLL diverges (about 0.05 here).
        assert!(
            last.is_finite() && last < first - 0.1,
            "loss {first} -> {last}"
        );
    }

    /// Through the SSWNP wrapper (SC + NP): every loss term is finite, the noise-prediction
    /// term is positive, and one step on the whole wrapper runs.
    #[test]
    fn inside_the_sswnp_wrapper() {
        use burn::optim::{GradientsParams, SgdConfig};
        let (d, _m, b) = setup();
        let ad = d.autodiff();
        ad.seed(6);
        let base = SsagcnConfig::new().init(&ad).unwrap();
        let model = sswnp::SswnpConfig::new(0.01, 0.1)
            .init(base, 8, &ad)
            .unwrap();
        let l = model.forward_train(b.to_device(&ad));
        let vals: Vec<f64> = [&l.total, &l.sup, &l.clean, &l.ss]
            .iter()
            .map(|t| (*t).clone().into_scalar::<f32>() as f64)
            .collect();
        assert!(vals.iter().all(|v| v.is_finite()), "{vals:?}");
        assert!(vals[3] > 0.0, "noise-prediction loss is zero: {vals:?}");
        let grads = GradientsParams::from_grads(l.total.backward(), &model);
        let _ = SgdConfig::new().init().step(0.01, model, grads);
    }
}
