//! The full network (`SocialSoftAttentionGCN` in the original) and its configuration.

use std::sync::Arc;

use burn::prelude::*;
use sswnp::{Observed, Target};

use super::adjacency::{displacements, social_soft_attention};
use super::error::SsagcnError;
use super::gaussian::{BivariateGaussian, NllForm, bivariate_nll, bivariate_nll_log};
use super::scene_attention::{SceneAttentionConfig, SceneInput};
use super::st_block::{BLOCK_CHANNELS, StBlock, StBlockConfig};
use super::txp_cnn::{TxpCnn, TxpCnnConfig};
use crate::common::displacement::future_rel;

/// Configuration of [`Ssagcn`]. Defaults are the official hyper-parameters (`args.pkl`, the same
/// for all five splits).
#[derive(Config, Debug)]
pub struct SsagcnConfig {
    /// Observed frames.
    #[config(default = 8)]
    pub obs_len: usize,
    /// Predicted frames.
    #[config(default = 12)]
    pub pred_len: usize,
    /// `n_txpcnn`: TXP-CNN convolutions created (the last one is unused, as in the original).
    #[config(default = 7)]
    pub n_txpcnn: usize,
    /// Temporal kernel of the ST block (odd).
    #[config(default = 3)]
    pub kernel_size: usize,
    /// Self weight `qz` of the social soft attention.
    #[config(default = 0.15)]
    pub self_weight: f64,
    /// The scene attention branch.
    #[config(default = "SceneAttentionConfig::new()")]
    pub scene: SceneAttentionConfig,
    /// The original's batch quirk: `Some(b)` makes the loss of a batch the sum of the per-scene
    /// losses of all scenes but the last, divided by `b` (the original: 63 of 64 scenes, divided
    /// by 64; the last, partial batch likewise). `None` (default): the mean over all scenes.
    #[config(default = "None")]
    pub batch_quirk: Option<usize>,
    /// How the NLL is computed (see [`NllForm`]; deviation 10 of the module docs).
    #[config(default = "NllForm::LogSpace")]
    pub nll: NllForm,
}

impl SsagcnConfig {
    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), SsagcnError> {
        let bad = |m: &str| Err(SsagcnError::Config(m.to_string()));
        if self.obs_len < 2 || self.pred_len < 2 {
            return bad("obs_len and pred_len must be at least 2");
        }
        if self.kernel_size.is_multiple_of(2) {
            return bad("kernel_size must be odd");
        }
        if self.n_txpcnn < 1 {
            return bad("n_txpcnn must be at least 1");
        }
        if !(self.self_weight.is_finite() && self.self_weight > 0.0) {
            return bad("self_weight must be finite and positive (it is the degree floor)");
        }
        if self.batch_quirk == Some(0) {
            return bad("batch_quirk must be at least 1");
        }
        let s = &self.scene;
        if [s.locations, s.channels, s.projection, s.embedding, s.hidden].contains(&0) {
            return bad("scene attention sizes must be positive");
        }
        Ok(())
    }

    /// Builds the model with PyTorch-equivalent initialisation (uniform ±1/√fan_in for
    /// convolutions and linear layers, LayerNorm 1/0, PReLU 0.25).
    pub fn init(&self, device: &Device) -> Result<Ssagcn, SsagcnError> {
        self.validate()?;
        Ok(Ssagcn {
            st_block: StBlockConfig::new()
                .with_kernel_size(self.kernel_size)
                .with_scene(self.scene.clone())
                .init(device),
            txp: TxpCnnConfig::new()
                .with_obs_len(self.obs_len)
                .with_pred_len(self.pred_len)
                .with_layers(self.n_txpcnn)
                .init(device),
            obs_len: self.obs_len,
            pred_len: self.pred_len,
            self_weight: self.self_weight,
            batch_quirk: self.batch_quirk,
            nll: self.nll,
            scene_map: None,
        })
    }
}

/// SSAGCN: social-soft-attention graph, scene attention, ST block, TXP-CNN, bivariate Gaussian.
#[derive(Module, Debug)]
pub struct Ssagcn {
    /// The ST block with sequential scene sharing: `Θ_fe`.
    pub st_block: StBlock,
    /// The time extrapolator: `Θ_sup` (with the Gaussian head).
    pub txp: TxpCnn,
    obs_len: usize,
    pred_len: usize,
    self_weight: f64,
    batch_quirk: Option<usize>,
    #[module(skip)]
    nll: NllForm,
    /// One scene map `[L·C]` used for every scene when set; zeros otherwise.
    #[module(skip)]
    scene_map: Option<Arc<Vec<f32>>>,
}

/// Absolute positions from displacements: `anchor + Σ_{τ≤t} disp[τ]`
/// (`nodes_rel_to_nodes_abs` of Social-STGCNN).
///
/// # Shapes
/// - `disp`: `[S, A, K, T, 2]`; `anchor`: `[S, A, 2]`; returns `[S, A, K, T, 2]`.
pub fn integrate(disp: Tensor<5>, anchor: Tensor<3>) -> Tensor<5> {
    let [s, a, _, _, _] = disp.dims();
    disp.cumsum(3) + anchor.reshape([s, a, 1, 1, 2])
}

/// What [`Ssagcn`]'s encoder hands to the decoder and the loss.
#[derive(Clone, Debug)]
pub struct SsagcnFeatures {
    /// ST block output `Θ_fe`, `[S, 5, T_obs, A]`; zero for padded agents.
    pub st: Tensor<4>,
    /// Origin of the future displacements (the last observed point), `[S, A, 2]`.
    pub anchor: Tensor<3>,
    /// 1 for real agents, `[S, A]`.
    pub agent_mask: Tensor<2>,
    /// Real agents per scene.
    pub agents: Vec<usize>,
}

impl Ssagcn {
    /// Observed frames the model expects.
    pub fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Predicted frames.
    pub fn pred_len(&self) -> usize {
        self.pred_len
    }

    /// Whether the 63/64 batch quirk is on (see [`SsagcnConfig::batch_quirk`]).
    pub fn batch_quirk(&self) -> Option<usize> {
        self.batch_quirk
    }

    /// Same model with another batch quirk setting (e.g. on for `reproduce`).
    pub fn with_batch_quirk(mut self, quirk: Option<usize>) -> Self {
        self.batch_quirk = quirk;
        self
    }

    /// Uses `map` (`L·C` values, location-major) as the scene features of every scene.
    pub fn with_scene_map(mut self, map: Vec<f32>) -> Result<Self, SsagcnError> {
        let want = self.st_block.scene.locations() * self.st_block.scene.channels();
        if map.len() != want {
            return Err(SsagcnError::Input(format!(
                "scene map has {} values, expected {want}",
                map.len()
            )));
        }
        self.scene_map = Some(Arc::new(map));
        Ok(self)
    }

    /// The scene input for `scenes` scenes from the map set with [`Self::with_scene_map`].
    pub fn default_scene_input(&self, scenes: usize, device: &Device) -> SceneInput {
        match &self.scene_map {
            None => SceneInput::Zeros,
            Some(map) => {
                let (l, c) = (
                    self.st_block.scene.locations(),
                    self.st_block.scene.channels(),
                );
                let t = Tensor::<3>::from_data(TensorData::new(map.to_vec(), [1, l, c]), device);
                SceneInput::Map(t.expand([scenes, l, c]))
            }
        }
    }

    /// Network input and graph from the absolute past: displacements in NCTV layout and the
    /// normalised soft-attention adjacency.
    ///
    /// # Shapes
    /// - `observed.past`: `[S, A, T, 2]`.
    /// - returns `([S, 2, T, A], [S, T, A, A])`.
    pub fn graph_inputs(&self, observed: &Observed) -> (Tensor<4>, Tensor<4>) {
        let [s, a, t, _] = observed.dims();
        let node_mask = observed.past_mask.clone() * observed.agent_mask.clone().reshape([s, a, 1]);
        let past = observed.past.clone() * node_mask.clone().reshape([s, a, t, 1]);
        let rel = displacements(past.clone(), node_mask.clone());
        let adj = social_soft_attention(past, rel.clone(), node_mask, self.self_weight);
        (rel.permute([0, 3, 2, 1]), adj)
    }

    /// `Θ_fe` with explicit scene features.
    ///
    /// # Shapes
    /// - `observed.past`: `[S, A, T_obs, 2]`; `scene`: `[S, L, C]` or zeros.
    pub fn encode_with_scene(&self, observed: &Observed, scene: &SceneInput) -> SsagcnFeatures {
        let [s, a, t, _] = observed.dims();
        let (v, adj) = self.graph_inputs(observed);
        let st = self
            .st_block
            .forward(v, adj, scene, observed.agent_mask.clone());
        let anchor = observed.past.clone().narrow(2, t - 1, 1).reshape([s, a, 2]);
        SsagcnFeatures {
            st,
            anchor,
            agent_mask: observed.agent_mask.clone(),
            agents: observed.agents.clone(),
        }
    }

    /// The predicted per-frame Gaussians over future displacements.
    pub fn gaussian(&self, features: &SsagcnFeatures) -> BivariateGaussian {
        BivariateGaussian::from_raw(
            self.txp
                .forward(features.st.clone(), features.agent_mask.clone()),
        )
    }

    /// `k` sampled displacement sequences (what the original's `test.py` compares directly).
    ///
    /// # Shapes
    /// - returns `[S, A, k, T_pred, 2]`.
    pub fn sample_displacements(&self, features: &SsagcnFeatures, k: usize) -> Tensor<5> {
        self.gaussian(features).sample(k)
    }

    /// `k` sampled trajectories in absolute positions: displacements integrated from the anchor.
    ///
    /// # Shapes
    /// - returns `[S, A, k, T_pred, 2]`.
    pub fn sample_positions(&self, features: &SsagcnFeatures, k: usize) -> Tensor<5> {
        integrate(
            self.sample_displacements(features, k),
            features.anchor.clone(),
        )
    }

    /// Clean future displacements relative to the anchor, and which of them exist.
    ///
    /// # Shapes
    /// - returns `([S, A, T_pred, 2], [S, A, T_pred])`.
    pub fn target_displacements(
        features: &SsagcnFeatures,
        target: &Target,
    ) -> (Tensor<4>, Tensor<3>) {
        let [s, a, t, _] = target.future.dims();
        let anchor = features.anchor.clone().reshape([s, a, 1, 2]);
        let disp = future_rel(target.future.clone(), anchor, 2);
        let fm = target.future_mask.clone();
        let prev_m = Tensor::cat(
            vec![
                Tensor::ones([s, a, 1], &fm.device()),
                fm.clone().narrow(2, 0, t - 1),
            ],
            2,
        );
        let w = fm * prev_m * features.agent_mask.clone().reshape([s, a, 1]);
        (disp * w.clone().reshape([s, a, t, 1]), w)
    }

    /// Per-scene mean NLL over the existing (agent, frame) entries, `[S]`.
    pub fn scene_nll(&self, features: &SsagcnFeatures, target: &Target) -> Tensor<1> {
        let (disp, w) = Self::target_displacements(features, target);
        let g = self.gaussian(features);
        let nll = match self.nll {
            NllForm::Density => bivariate_nll(&g, disp),
            NllForm::LogSpace => bivariate_nll_log(&g, disp),
        };
        let [s, _, _] = w.dims();
        let total = (nll * w.clone()).reshape([s as i32, -1]).sum_dim(1);
        let count = w.reshape([s as i32, -1]).sum_dim(1).clamp_min(1.0);
        (total / count).reshape([s])
    }

    /// The training loss `L_tp` of a batch, a scalar `[1]` (see [`SsagcnConfig::batch_quirk`]).
    pub fn trajectory_loss(&self, features: &SsagcnFeatures, target: &Target) -> Tensor<1> {
        let per_scene = self.scene_nll(features, target);
        let [s] = per_scene.dims();
        match self.batch_quirk {
            None => per_scene.mean(),
            // The original's trigger scene is the last of each batch; with one scene there is
            // nothing left (the original then reuses a stale loss), so the step is a no-op.
            Some(_) if s < 2 => per_scene.sum().mul_scalar(0.0),
            Some(b) => per_scene.narrow(0, 0, s - 1).sum().div_scalar(b as f64),
        }
    }

    /// The original's forward on one scene with a given adjacency, for parity checks.
    ///
    /// # Shapes
    /// - `v`: `[1, 2, T, N]` displacements (NCTV), `adj`: `[T, N, N]`;
    /// - returns the raw output `[1, 5, T_pred, N]`.
    pub fn forward_original(&self, v: Tensor<4>, adj: Tensor<3>, scene: &SceneInput) -> Tensor<4> {
        let [_, _, t, n] = v.dims();
        let device = v.device();
        let mask = Tensor::<2>::ones([1, n], &device);
        let st = self
            .st_block
            .forward(v, adj.reshape([1, t, n, n]), scene, mask.clone());
        debug_assert_eq!(st.dims()[1], BLOCK_CHANNELS);
        self.txp.forward(st, mask)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sswnp::SceneBatcher;

    use crate::ssagcn::reference::{self, walkers};

    fn random_model(d: &Device) -> Ssagcn {
        d.seed(11);
        SsagcnConfig::new().init(d).unwrap()
    }

    #[test]
    fn parameter_count_matches_official() {
        let d = Device::flex();
        assert_eq!(random_model(&d).num_params(), 149_216);
    }

    #[test]
    fn config_rejects_bad_values() {
        assert!(SsagcnConfig::new().with_kernel_size(2).validate().is_err());
        assert!(
            SsagcnConfig::new()
                .with_self_weight(0.0)
                .validate()
                .is_err()
        );
        assert!(
            SsagcnConfig::new()
                .with_self_weight(f64::NAN)
                .validate()
                .is_err()
        );
        assert!(
            SsagcnConfig::new()
                .with_batch_quirk(Some(0))
                .validate()
                .is_err()
        );
        assert!(SsagcnConfig::new().validate().is_ok());
    }

    /// The tensor forward against the independent scalar reference (f64 loops that follow the
    /// original's code line by line, adjacency included), on a hand-made scene with a random
    /// scene map so that the attention over locations is exercised.
    #[test]
    fn forward_matches_scalar_reference() {
        let d = Device::flex();
        let model = random_model(&d);
        let scene = walkers(3, 5);
        let batch = SceneBatcher::default().batch_scenes(std::slice::from_ref(&scene), &d);
        let map = Tensor::<3>::random(
            [1, 196, 512],
            burn::tensor::Distribution::Uniform(0.0, 1.0),
            &d,
        );
        let map_v = map.clone().into_data().try_into_vec::<f32>().unwrap();
        let f = model.encode_with_scene(&batch.observed, &SceneInput::Map(map));
        let raw = model.txp.forward(f.st.clone(), f.agent_mask.clone()); // [1,5,12,3]
        let got = raw.into_data().try_into_vec::<f32>().unwrap();

        let w = reference::Weights::from_model(&model);
        let expected = reference::forward(&w, &scene, Some(&map_v), 0.15);
        assert_eq!(got.len(), expected.len());
        let mut max = 0f64;
        for (g, e) in got.iter().zip(&expected) {
            max = max.max((*g as f64 - e).abs());
        }
        assert!(max < 1e-5, "max abs difference {max}");
        // And with zero scene features (the shortcut path).
        let f = model.encode_with_scene(&batch.observed, &SceneInput::Zeros);
        let got = model
            .txp
            .forward(f.st, f.agent_mask)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let expected = reference::forward(&w, &scene, None, 0.15);
        let max = got
            .iter()
            .zip(&expected)
            .map(|(g, e)| (*g as f64 - e).abs())
            .fold(0.0, f64::max);
        assert!(max < 1e-5, "max abs difference {max} (zeros)");
    }

    /// Scenes of different sizes batched (padded) give the same outputs as one scene at a time.
    #[test]
    fn batched_equals_one_scene() {
        let d = Device::flex();
        let model = random_model(&d);
        let scenes = vec![walkers(3, 1), walkers(6, 2), walkers(2, 3), walkers(5, 4)];
        let batch = SceneBatcher::default().batch_scenes(&scenes, &d);
        let fb = model.encode_with_scene(&batch.observed, &SceneInput::Zeros);
        let gb = model.gaussian(&fb);
        let lb = model
            .scene_nll(&fb, &batch.target)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let a_max = 6;
        for (i, sc) in scenes.iter().enumerate() {
            let one = SceneBatcher::default().batch_scenes(std::slice::from_ref(sc), &d);
            let f1 = model.encode_with_scene(&one.observed, &SceneInput::Zeros);
            let g1 = model.gaussian(&f1);
            let n = sc.agents;
            let pick = |t: Tensor<4>, c: usize| {
                t.narrow(0, i, 1)
                    .narrow(1, 0, n)
                    .reshape([n * 12 * c])
                    .into_data()
                    .try_into_vec::<f32>()
                    .unwrap()
            };
            let pick3 = |t: Tensor<3>| {
                t.narrow(0, i, 1)
                    .narrow(1, 0, n)
                    .reshape([n * 12])
                    .into_data()
                    .try_into_vec::<f32>()
                    .unwrap()
            };
            let one_v = |t: Tensor<4>, c: usize| {
                t.reshape([n * 12 * c])
                    .into_data()
                    .try_into_vec::<f32>()
                    .unwrap()
            };
            let one3 = |t: Tensor<3>| {
                t.reshape([n * 12])
                    .into_data()
                    .try_into_vec::<f32>()
                    .unwrap()
            };
            let pairs = [
                (pick(gb.mean.clone(), 2), one_v(g1.mean.clone(), 2)),
                (pick3(gb.sigma_x.clone()), one3(g1.sigma_x.clone())),
                (pick3(gb.sigma_y.clone()), one3(g1.sigma_y.clone())),
                (pick3(gb.rho.clone()), one3(g1.rho.clone())),
            ];
            for (b, o) in pairs {
                for (x, y) in b.iter().zip(&o) {
                    assert!((x - y).abs() < 1e-5, "scene {i}: {x} vs {y}");
                }
            }
            // Features of padded agents are exactly zero.
            if n < a_max {
                let pad = fb.st.clone().narrow(0, i, 1).narrow(3, n, a_max - n);
                assert_eq!(pad.abs().max().into_scalar::<f32>() as f64, 0.0);
            }
            let l1 = model.scene_nll(&f1, &one.target).into_scalar::<f32>() as f64;
            assert!(
                (lb[i] as f64 - l1).abs() < 1e-5,
                "loss scene {i}: {} vs {l1}",
                lb[i]
            );
        }
    }

    /// The quirk: S scenes → sum of the first S−1 per-scene losses over b.
    #[test]
    fn batch_quirk_semantics() {
        let d = Device::flex();
        let model = random_model(&d);
        let scenes = vec![walkers(3, 1), walkers(4, 2), walkers(2, 3)];
        let batch = SceneBatcher::default().batch_scenes(&scenes, &d);
        let f = model.encode_with_scene(&batch.observed, &SceneInput::Zeros);
        let per = model
            .scene_nll(&f, &batch.target)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let mean = model
            .trajectory_loss(&f, &batch.target)
            .into_scalar::<f32>() as f64;
        assert!((mean - per.iter().map(|x| *x as f64).sum::<f64>() / 3.0).abs() < 1e-5);
        let quirk = model.clone().with_batch_quirk(Some(64));
        let q = quirk
            .trajectory_loss(&f, &batch.target)
            .into_scalar::<f32>() as f64;
        assert!((q - (per[0] + per[1]) as f64 / 64.0).abs() < 1e-6, "{q}");
    }

    /// Hand values: anchor (1, 2), displacements (0.5, 0), (0.5, 0), (0, −1) → positions
    /// (1.5, 2), (2, 2), (2, 1); a second sample (0, 1) ×3 → (1, 3), (1, 4), (1, 5).
    #[test]
    fn integrate_from_anchor() {
        let d = Device::flex();
        let disp = Tensor::<5>::from_data(
            TensorData::new(
                vec![0.5f32, 0., 0.5, 0., 0., -1., 0., 1., 0., 1., 0., 1.],
                [1, 1, 2, 3, 2],
            ),
            &d,
        );
        let anchor = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 2.0], [1, 1, 2]), &d);
        let got = integrate(disp, anchor)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        assert_eq!(got, vec![1.5, 2., 2., 2., 2., 1., 1., 3., 1., 4., 1., 5.]);
    }
}
