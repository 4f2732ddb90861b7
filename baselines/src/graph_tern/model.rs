//! The Graph-TERN network (`graph_tern` in `graphtern/model.py`) and its losses
//! (`graphtern/loss.py`), on the packed layout of [`super::layout`].

use std::sync::Arc;

use burn::prelude::*;
pub use sswnp::DecoderAnchor;

use super::adjacency::{GroupAdjacency, RELATIONS};
use super::draws::Draws;
use super::gmm::{ControlPointGmm, PARAMS_PER_WAY};
use super::layers::{PedCnn, PedCnnConfig, StMrgcn, StMrgcnConfig};
use super::layout::Layout;
use crate::common::displacement::{future_rel, rel_from_abs};

/// Configuration of [`GraphTern`]. The defaults are those of `train.py` and of every shipped
/// checkpoint (`args.pkl`).
#[derive(Config, Debug)]
pub struct GraphTernConfig {
    /// Observed frames.
    #[config(default = 8)]
    pub obs_len: usize,
    /// Predicted frames.
    #[config(default = 12)]
    pub pred_len: usize,
    /// Input features per frame (x, y displacement).
    #[config(default = 2)]
    pub input_feat: usize,
    /// Hidden channels of every block.
    #[config(default = 16)]
    pub hidden: usize,
    /// Temporal kernel of the ST-GCN blocks.
    #[config(default = 3)]
    pub kernel: usize,
    /// Control points `K` (`n_ways`).
    #[config(default = 3)]
    pub ways: usize,
    /// Mixture components `M` per control point (`n_gmms`); also the frame count of the
    /// control-point CNN.
    #[config(default = 8)]
    pub mixtures: usize,
    /// Control-point CNN blocks (`n_epcnn`).
    #[config(default = 6)]
    pub n_epcnn: usize,
    /// Refinement CNN blocks (`n_trcnn`; the class default is 4, `train.py` and the
    /// checkpoints use 3).
    #[config(default = 3)]
    pub n_trcnn: usize,
    /// Divisor of the guided-sampling radius (`gamma`).
    #[config(default = 8.0)]
    pub gamma: f64,
    /// Samples per pedestrian (`n_smpl`): GMM draws and guided draws in training, the output
    /// count in validation and test.
    #[config(default = 20)]
    pub samples: usize,
    /// DropEdge keep probability in training.
    #[config(default = 0.8)]
    pub drop_edge_keep: f64,
    /// Refinement squared errors above this (m²) are dropped in training (outlier rejection).
    #[config(default = 1.0)]
    pub outlier_threshold: f64,
    /// Where SSWNP's noisy view is anchored (see [`DecoderAnchor`]).
    #[config(default = "DecoderAnchor::Clean")]
    pub noisy_anchor: DecoderAnchor,
}

/// Graph-TERN: the control-point branch (ST-MRGCN → 6 `epcnn` → 3 GMMs of 8 components) and
/// the refinement branch (ST-MRGCN over 20 frames → 3 `trcnn` → per-frame corrections).
#[derive(Module, Debug)]
pub struct GraphTern {
    /// Control-point ST-MRGCN (`tp_mrgcns`, one block): `Θ_fe`.
    pub tp_mrgcns: Vec<StMrgcn>,
    /// Control-point CNN (`tpcnns`).
    pub tpcnns: Vec<PedCnn>,
    /// Refinement ST-MRGCN (`st_mrgcns`, one block).
    pub st_mrgcns: Vec<StMrgcn>,
    /// Refinement CNN (`trcnns`).
    pub trcnns: Vec<PedCnn>,
    /// Observed frames.
    pub obs_len: usize,
    /// Predicted frames.
    pub pred_len: usize,
    /// Control points `K`.
    pub ways: usize,
    /// Mixture components `M`.
    pub mixtures: usize,
    /// Divisor of the guided radius.
    pub gamma: f64,
    /// Samples per pedestrian.
    pub samples: usize,
    /// DropEdge keep probability.
    pub drop_edge_keep: f64,
    /// Outlier threshold (m²).
    pub outlier_threshold: f64,
    /// Anchoring of SSWNP's noisy view.
    #[module(skip)]
    pub noisy_anchor: DecoderAnchor,
}

impl GraphTernConfig {
    /// Builds the model with PyTorch's default initialisation.
    pub fn init(&self, device: &Device) -> GraphTern {
        assert!(
            self.pred_len.is_multiple_of(self.ways),
            "pred_len must split into `ways` equal sections"
        );
        assert!(
            self.n_epcnn >= 2 && self.n_trcnn >= 1,
            "at least 2 epcnn and 1 trcnn blocks"
        );
        let (h, m, total) = (self.hidden, self.mixtures, self.obs_len + self.pred_len);
        // The temporal size of the graph (8 or 20 frames) is implied by the input.
        let gcn = || {
            StMrgcnConfig::new(self.input_feat, h)
                .with_kernel(self.kernel)
                .with_relations(RELATIONS)
                .init(device)
        };
        let mut tpcnns = vec![PedCnnConfig::new(self.obs_len, m, h, h).init(device)];
        for _ in 1..self.n_epcnn - 1 {
            tpcnns.push(PedCnnConfig::new(m, m, h, h).init(device));
        }
        tpcnns.push(PedCnnConfig::new(m, m, h, PARAMS_PER_WAY * self.ways).init(device));
        let mut trcnns: Vec<PedCnn> = (0..self.n_trcnn - 1)
            .map(|j| {
                PedCnnConfig::new(total, total, h, h)
                    .with_time_kernel((self.n_trcnn - j) * 2 + 1)
                    .init(device)
            })
            .collect();
        trcnns.push(PedCnnConfig::new(total, self.pred_len, h, self.input_feat).init(device));
        GraphTern {
            tp_mrgcns: vec![gcn()],
            tpcnns,
            st_mrgcns: vec![gcn()],
            trcnns,
            obs_len: self.obs_len,
            pred_len: self.pred_len,
            ways: self.ways,
            mixtures: self.mixtures,
            gamma: self.gamma,
            samples: self.samples,
            drop_edge_keep: self.drop_edge_keep,
            outlier_threshold: self.outlier_threshold,
            noisy_anchor: self.noisy_anchor,
        }
    }
}

/// The observed past of a packed batch and its graph.
#[derive(Clone, Debug)]
pub struct PackedObs {
    /// The layout of the batch.
    pub layout: Arc<Layout>,
    /// Absolute positions, `[P, T_obs, 2]`.
    pub abs: Tensor<3>,
    /// Displacements inside the window (`rel[0] = 0`), `[P, T_obs, 2]`.
    pub rel: Tensor<3>,
    /// Raw graph, `[1, G, T_obs, 4, N, N]` per group.
    pub adj: GroupAdjacency,
}

impl PackedObs {
    /// Derives displacements and the graph from absolute positions.
    ///
    /// # Shapes
    /// - `abs`: `[P, T_obs, 2]`
    pub fn new(abs: Tensor<3>, layout: Arc<Layout>) -> Self {
        let rel = rel_from_abs(abs.clone(), 1);
        let frames = |x: Tensor<3>| x.swap_dims(0, 1).unsqueeze_dim::<4>(0); // [1, T, P, 2]
        let adj = GroupAdjacency::build(frames(abs.clone()), frames(rel.clone()), &layout);
        Self {
            layout,
            abs,
            rel,
            adj,
        }
    }

    /// Last observed position, the anchor of the predictions, `[P, 2]`.
    pub fn last(&self) -> Tensor<2> {
        let [p, t, _] = self.abs.dims();
        self.abs.clone().narrow(1, t - 1, 1).reshape([p, 2])
    }

    /// The guided-sampling radius `Γ = ||mean_t rel_obs|| / γ / T_pred`, per pedestrian `[P]`.
    pub fn gamma_radius(&self, gamma: f64, pred_len: usize) -> Tensor<1> {
        let [p, _, _] = self.abs.dims();
        let mean = self.rel.clone().mean_dim(1).reshape([p, 2]);
        mean.powf_scalar(2.0)
            .sum_dim(1)
            .sqrt()
            .reshape([p])
            .div_scalar(gamma * pred_len as f64)
    }
}

/// In training, endpoint samples farther than this per frame (m) enter the refinement as 0
/// (deviation 11): 1 km per 0.4 s is no pedestrian's motion, and far outside any guided radius.
pub const WILD_ENDPOINT_M: f64 = 1e3;

/// Output of the refinement branch.
#[derive(Clone, Debug)]
pub struct Refined {
    /// Linearly interpolated initial trajectories, absolute, `[S, T_pred, P, 2]` (no gradient).
    pub initial: Tensor<4>,
    /// Refined trajectories, absolute, `[S, T_pred, P, 2]`.
    pub refined: Tensor<4>,
}

impl GraphTern {
    /// Parameters in the model (48,572 with the default configuration).
    pub fn parameter_count(&self) -> usize {
        self.num_params()
    }

    /// `Θ_fe`: the control-point ST-MRGCN output `F`. DropEdge is on when `drop_edge`.
    ///
    /// # Shapes
    /// - returns `[1, 16, T_obs, P]` (NCTV)
    pub fn control_features<R: Draws>(
        &self,
        obs: &PackedObs,
        drop_edge: bool,
        draws: &mut R,
    ) -> Tensor<4> {
        let keep = drop_edge.then_some(self.drop_edge_keep);
        let x = obs.rel.clone().permute([2, 1, 0]).unsqueeze_dim::<4>(0); // [1, 2, T, P]
        let mut x = x;
        for block in &self.tp_mrgcns {
            x = block.forward(&[(x, &obs.adj)], keep, 1, &obs.layout, draws);
        }
        x
    }

    /// The control-point CNN on `F`, read as mixtures.
    ///
    /// # Shapes
    /// - `features`: `[1, 16, T_obs, P]`
    /// - returns `V_init` as `[P, M, 5·K]` and its mixtures
    pub fn control_points(
        &self,
        features: Tensor<4>,
        layout: &Layout,
    ) -> (Tensor<3>, ControlPointGmm) {
        let mut x = features.swap_dims(1, 2); // NTCV [1, T, C, P]
        for block in &self.tpcnns {
            x = block.forward(x, layout);
        }
        let [_, m, c, p] = x.dims();
        let v_init = x.reshape([m, c, p]).permute([2, 0, 1]); // [P, M, 5K]
        let gmm = ControlPointGmm::from_v_init(v_init.clone(), self.ways);
        (v_init, gmm)
    }

    /// `n` i.i.d. endpoint displacements per pedestrian: each the mean of one draw of each of
    /// the `K` control-point mixtures (validation mode; with `prune`, the mixtures lose their
    /// `prune` lightest components first).
    ///
    /// # Shapes
    /// - returns `[n, P, 2]`
    pub fn iid_endpoints<R: Draws>(
        &self,
        gmm: &ControlPointGmm,
        n: usize,
        prune: Option<usize>,
        draws: &mut R,
    ) -> Tensor<3> {
        let s = gmm.sample(n, prune, draws);
        let [n, p, _, _] = s.dims();
        s.mean_dim(2).reshape([n, p, 2])
    }

    /// The AAAI-2023 test sampler: `rounds` rounds of `n` pruned draws; per pedestrian, keep the
    /// round whose samples are most spread out (largest sum of nearest-neighbour distances).
    /// Uses no ground truth.
    ///
    /// # Shapes
    /// - returns `[n, P, 2]`
    pub fn aaai_endpoints<R: Draws>(
        &self,
        gmm: &ControlPointGmm,
        n: usize,
        rounds: usize,
        prune: usize,
        draws: &mut R,
    ) -> Tensor<3> {
        let e = self.iid_endpoints(gmm, n * rounds, Some(prune), draws);
        let [_, p, _] = e.dims();
        let e = e.reshape([rounds, n, p, 2]);
        let ei: Tensor<5> = e.clone().unsqueeze_dim(2); // [R, n, 1, P, 2]
        let ej: Tensor<5> = e.clone().unsqueeze_dim(1); // [R, 1, n, P, 2]
        let d = (ei - ej)
            .powf_scalar(2.0)
            .sum_dim(4)
            .sqrt()
            .reshape([rounds, n, n, p]);
        // 2nd-smallest of each row = nearest other sample (the diagonal is exactly 0).
        let eye = Tensor::<2>::eye(n, &d.device())
            .reshape([1, n, n, 1])
            .mul_scalar(f32::MAX);
        let nearest = (d + eye).min_dim(2).reshape([rounds, n, p]);
        let best = nearest
            .sum_dim(1)
            .reshape([rounds, p])
            .argmax(0)
            .reshape([1, p, 1]); // [1, P, 1]
        let flat = e.permute([2, 0, 1, 3]).reshape([p, rounds, n * 2]); // [P, R, n·2]
        let idx = best.reshape([p, 1, 1]).expand([p, 1, n * 2]);
        flat.gather(1, idx).reshape([p, n, 2]).swap_dims(0, 1)
    }

    /// Training-mode endpoints: `n` GMM draws, valid when within `Γ` of the ground-truth mean
    /// displacement, and `n` guided draws around it (always valid).
    ///
    /// The guided angle is `U[0, 1)` radians, not `U[0, 2π)`: the original's quirk, kept.
    ///
    /// # Shapes
    /// - `dest`: ground-truth mean future displacement `[P, 2]`
    /// - returns endpoints `[2n, P, 2]` and the valid mask `[2n, P]`
    pub fn guided_endpoints<R: Draws>(
        &self,
        gmm: &ControlPointGmm,
        obs: &PackedObs,
        dest: Tensor<2>,
        n: usize,
        draws: &mut R,
    ) -> (Tensor<3>, Tensor<2>) {
        let device = dest.device();
        let [p, _] = dest.dims();
        let radius: Tensor<2> = obs.gamma_radius(self.gamma, self.pred_len).unsqueeze_dim(0); // [1, P]
        let dest: Tensor<3> = dest.detach().unsqueeze_dim(0); // [1, P, 2]
        let sampled = self.iid_endpoints(gmm, n, None, draws);
        let dist = (sampled.clone() - dest.clone())
            .powf_scalar(2.0)
            .sum_dim(2)
            .sqrt()
            .reshape([n, p]);
        let valid_s = dist.lower_equal(radius.clone().expand([n, p])).float();
        let r = draws.uniform([n, p], &device) * radius;
        let phi = draws.uniform([n, p], &device);
        let offset = Tensor::stack::<3>(vec![r.clone() * phi.clone().cos(), r * phi.sin()], 2);
        let guided = dest + offset;
        let valid = Tensor::cat(vec![valid_s, Tensor::ones([n, p], &device)], 0);
        (Tensor::cat(vec![sampled, guided], 0), valid)
    }

    /// The refinement branch on `S` endpoint sets: linear interpolation to the endpoint, the
    /// refinement ST-MRGCN over the 20-frame sequence and graph, and the 3 `trcnn`; the
    /// correction is added to every frame but the last (the endpoint is never corrected).
    ///
    /// # Shapes
    /// - `endpoints`: mean future displacement per sample `[S, P, 2]`
    ///
    /// A sample set whose endpoints are not all finite in some window (an `exp(log σ)` that
    /// overflows) gives NaN for that window and sample set, as it would one window at a time.
    /// Those endpoints are replaced by 0 before the network and the output set to NaN after
    /// it: on the packed axis, their NaN activations would otherwise meet the zero gradient of
    /// the skipped window in every shared weight's gradient (`0 · NaN`), poisoning the step of
    /// the whole batch. Every finite window's values are unchanged. With `drop_edge` (training)
    /// an endpoint beyond [`WILD_ENDPOINT_M`] is also replaced by 0 before the network, for
    /// the same reason (deviation 11).
    pub fn refine<R: Draws>(
        &self,
        obs: &PackedObs,
        endpoints: Tensor<3>,
        drop_edge: bool,
        draws: &mut R,
    ) -> Refined {
        self.refine_from(obs, obs.last(), endpoints, drop_edge, draws)
    }

    /// [`Self::refine`] integrating the endpoints from `anchor` instead of the observation's
    /// own last position (SSWNP's noisy view with [`DecoderAnchor::Clean`]).
    ///
    /// # Shapes
    /// - `anchor`: `[P, 2]`
    /// - `endpoints`: `[S, P, 2]`
    pub fn refine_from<R: Draws>(
        &self,
        obs: &PackedObs,
        anchor: Tensor<2>,
        endpoints: Tensor<3>,
        drop_edge: bool,
        draws: &mut R,
    ) -> Refined {
        let layout = &obs.layout;
        let [s, p, _] = endpoints.dims();
        let t = self.pred_len;
        let endpoints = endpoints.detach();
        let bad_ped = non_finite(endpoints.clone())
            .int()
            .sum_dim(2)
            .reshape([s, p])
            .float(); // [S, P]
        let bad_window = layout.window_sums(bad_ped).greater_elem(0.0).float();
        let bad: Tensor<3, Bool> = layout
            .window_broadcast(bad_window)
            .greater_elem(0.0)
            .unsqueeze_dim(2); // [S, P, 1]
        let endpoints = endpoints.mask_fill(bad.clone().expand([s, p, 2]), 0.0);
        let endpoints = if drop_edge {
            // A finite but absurd GMM draw (an untrained mixture's) lies far outside the
            // guided radius, so its MSE is multiplied by `valid = 0` anyway; left in, its
            // activations can overflow and `0 · inf` poisons every refinement gradient.
            let wild = endpoints
                .clone()
                .abs()
                .max_dim(2)
                .greater_elem(WILD_ENDPOINT_M); // [S, P, 1]
            endpoints.mask_fill(wild.expand([s, p, 2]), 0.0)
        } else {
            endpoints
        };
        let bad: Tensor<4, Bool> = bad.unsqueeze_dim::<4>(1).expand([s, t, p, 2]);
        let v_pred = endpoints.unsqueeze_dim::<4>(1).expand([s, t, p, 2]); // [S, T, P, 2]
        let initial =
            v_pred.clone().cumsum(1) + anchor.detach().unsqueeze_dim::<3>(0).unsqueeze_dim::<4>(0);
        let initial = initial.detach();
        let pred_adj = GroupAdjacency::build(initial.clone(), v_pred.clone(), layout);
        let keep = drop_edge.then_some(self.drop_edge_keep);
        // The 20-frame input and graph as two segments: the observed frames (the same for
        // every sample, so neither is repeated S times) and the predicted ones.
        let x_obs = obs.rel.clone().permute([2, 1, 0]).unsqueeze_dim::<4>(0); // [1, 2, 8, P]
        let x_pred = v_pred.detach().permute([0, 3, 1, 2]); // [S, 2, 12, P]
        let mut blocks = self.st_mrgcns.iter();
        let first = blocks.next().expect("one refinement ST-MRGCN block");
        let x = first.forward(
            &[(x_obs, &obs.adj), (x_pred, &pred_adj)],
            keep,
            s,
            layout,
            draws,
        ); // NCTV [S, 16, 20, P]
        debug_assert!(blocks.next().is_none(), "n_trgcn = 1");
        let mut x = x.swap_dims(1, 2); // NTCV [S, 20, 16, P]
        for block in &self.trcnns {
            x = block.forward(x, layout);
        }
        let corr = x.swap_dims(2, 3); // [S, T, P, 2]
        let corr = Tensor::cat(
            vec![
                corr.narrow(1, 0, t - 1),
                Tensor::zeros([s, 1, p, 2], &initial.device()),
            ],
            1,
        );
        let refined = (initial.clone() + corr).mask_fill(bad.clone(), f32::NAN);
        Refined {
            refined,
            initial: initial.mask_fill(bad, f32::NAN),
        }
    }
}

impl GraphTern {
    /// Everything after `Θ_fe` in a training or validation pass: the control-point CNN, the
    /// endpoint samples (guided when `training`, i.i.d. otherwise), the refinement, the losses.
    ///
    /// # Shapes
    /// - `features`: `F`, `[1, 16, T_obs, P]`
    /// - `anchor`: the reference of future displacements and the starting point of the
    ///   refinement (the view's own last observed position, or the clean one for SSWNP's noisy
    ///   view with [`DecoderAnchor::Clean`]), `[P, 2]`
    /// - `future`: ground truth, absolute, `[P, T_pred, 2]`
    pub fn loss_from_features<R: Draws>(
        &self,
        features: Tensor<4>,
        obs: &PackedObs,
        anchor: Tensor<2>,
        future: Tensor<3>,
        training: bool,
        draws: &mut R,
    ) -> GraphTernLoss {
        let layout = &obs.layout;
        let [p, _, _] = future.dims();
        let rel = future_rel(future.clone(), anchor.clone().reshape([p, 1, 2]), 1);
        let (_, gmm) = self.control_points(features, layout);
        let (endpoints, valid) = if training {
            let dest = rel.clone().mean_dim(1).reshape([p, 2]);
            self.guided_endpoints(&gmm, obs, dest, self.samples, draws)
        } else {
            let e = self.iid_endpoints(&gmm, self.samples, None, draws);
            let valid = Tensor::ones([self.samples, p], &e.device());
            (e, valid)
        };
        let refined = self.refine_from(obs, anchor, endpoints, training, draws);
        self.window_losses(&gmm, &refined, valid, future, rel, layout, training)
    }
}

/// The two losses of one batch, summed over windows (each window's loss is the original's
/// per-window value).
#[derive(Clone, Debug)]
pub struct GraphTernLoss {
    /// `Σ_w (r_loss_w + m_loss_w)`, windows with a non-finite loss left out, `[1]`.
    pub total: Tensor<1>,
    /// `Σ_w r_loss_w`, `[1]`.
    pub r_loss: Tensor<1>,
    /// `Σ_w m_loss_w`, `[1]`.
    pub m_loss: Tensor<1>,
    /// Per-window `r_loss_w + m_loss_w`, packed window order, `[W]`.
    pub per_window: Tensor<1>,
    /// Per-window `r_loss_w`, packed window order, `[W]`.
    pub r_per_window: Tensor<1>,
}

impl GraphTern {
    /// `r_loss` (control-point GMM NLL, mean over `K×N`) and `m_loss` (masked refinement MSE,
    /// mean over `S×N`, with outlier rejection when `training`) per window, then summed over
    /// windows.
    ///
    /// # Shapes
    /// - `future_abs`, `future_rel`: ground truth `[P, T_pred, 2]`
    /// - `valid`: `[S, P]`
    #[allow(clippy::too_many_arguments)]
    pub fn window_losses(
        &self,
        gmm: &ControlPointGmm,
        refined: &Refined,
        valid: Tensor<2>,
        future_abs: Tensor<3>,
        future_rel: Tensor<3>,
        layout: &Layout,
        training: bool,
    ) -> GraphTernLoss {
        let [p, t, _] = future_abs.dims();
        let k = self.ways;
        let sections = future_rel
            .reshape([p, k, t / k, 2])
            .mean_dim(2)
            .reshape([p, k, 2]);
        let nll = gmm
            .log_prob(sections.detach())
            .neg()
            .sum_dim(1)
            .reshape([1, p]); // [1, P]
        let gt: Tensor<4> = future_abs.detach().swap_dims(0, 1).unsqueeze_dim(0); // [1, T, P, 2]
        let [s, _, _, _] = refined.refined.dims();
        let se = (refined.refined.clone() - gt)
            .powf_scalar(2.0)
            .sum_dim(3)
            .mean_dim(1)
            .reshape([s, p])
            * valid;
        let se = if training {
            se.clone()
                .mask_fill(se.greater_elem(self.outlier_threshold), 0.0)
        } else {
            se
        };
        let se = se.sum_dim(0); // [1, P]
        let counts: Vec<f32> = layout.counts().iter().map(|&n| n.max(1) as f32).collect();
        let w = counts.len();
        let counts = Tensor::<1>::from_data(TensorData::new(counts, [w]), &nll.device());
        let r = layout.window_sums(nll).reshape([w]) / counts.clone().mul_scalar(k as f64);
        let m = layout.window_sums(se).reshape([w]) / counts.mul_scalar(s as f64);
        let per_window = r.clone() + m.clone();
        // The original skips the backward of a window whose loss is NaN.
        let bad = per_window
            .clone()
            .is_nan()
            .bool_or(per_window.clone().is_inf());
        // A batch in which every window is skipped has no loss at all: NaN, not 0, so that the
        // training guard sees it (a model that has blown up would otherwise train on as 0s).
        let none_left = bad.clone().bool_not().int().sum().equal_elem(0);
        let total = per_window
            .clone()
            .mask_fill(bad.clone(), 0.0)
            .sum()
            .mask_fill(none_left, f32::NAN);
        GraphTernLoss {
            total,
            r_per_window: r.clone(),
            r_loss: r.mask_fill(bad.clone(), 0.0).sum(),
            m_loss: m.mask_fill(bad, 0.0).sum(),
            per_window,
        }
    }
}

/// Where `x` is NaN or ±inf.
fn non_finite<const D: usize>(x: Tensor<D>) -> Tensor<D, Bool> {
    x.clone().is_nan().bool_or(x.is_inf())
}
