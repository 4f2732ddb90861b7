//! One multiscale interaction branch: the pairwise graph (`MS_HGNN_oridinary`) or a hypergraph
//! of one scale (`MS_HGNN_hyper`), with one node→edge→node pass (`nmp_layers = 1`).
//!
//! Upstream: `model/MS_HGNN_batch.py` (`MS_HGNN_oridinary`, `MS_HGNN_hyper`, `MLP_dict_softmax`,
//! `edge_aggregation`, `gumbel_softmax`). Spec: `groupnet.md` §2.2.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use burn::tensor::activation::{relu, sigmoid, softmax};

use super::draws::Draws;
use super::mlp::{Mlp, MlpConfig};

/// Gumbel-softmax temperature (`tau = 1/2`).
pub const GUMBEL_TAU: f64 = 0.5;
/// ε of the Gumbel noise `−log(ε − log(U + ε))`.
pub const GUMBEL_EPS: f64 = 1e-10;
/// Width of the node → edge features (`hdim_extend = 64`).
pub const HDIM_EXTEND: usize = 64;

/// Which incidence structure a branch uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum InteractionKind {
    /// One edge per ordered pair `(i, j)`, self-pairs included (`E = N²`), 6 edge types.
    Pairwise,
    /// One hyperedge per agent holding its `scale` most similar agents (top-k on the cosine
    /// similarity), or a single hyperedge of everyone when `scale = N`; 10 edge types.
    Hyper {
        /// Group size.
        scale: usize,
        /// Width of the unused `spatial_embedding` layer (64 in the past encoder, 16 in the
        /// posterior encoder); it only counts towards the parameters.
        embedding_dim: usize,
    },
}

/// Configuration of [`Interaction`].
#[derive(Config, Debug)]
pub struct InteractionConfig {
    /// Pairwise or hyper.
    pub kind: InteractionKind,
    /// Node feature width `h_dim` (64).
    #[config(default = 64)]
    pub h_dim: usize,
}

/// The edge-type classifier `MLP_dict_softmax`: `init_MLP`, then a Gumbel-softmax over `K`
/// types times a sigmoid strength.
#[derive(Module, Debug)]
pub struct EdgeTyper {
    /// `init_MLP`: 64 → 128 → 64.
    pub init_mlp: Mlp,
    /// `MLP_distribution`: 64 → 128 → K.
    pub mlp_distribution: Mlp,
    /// `MLP_factor`: 64 → 128 → 1.
    pub mlp_factor: Mlp,
}

/// `edge_aggregation`: one MLP per edge type (plus the original's unused `mlp`).
#[derive(Module, Debug)]
pub struct EdgeAggregation {
    /// `agg_mlp.<k>`: 64 → 128 → 64, one per type.
    pub agg_mlp: Vec<Mlp>,
    /// `mlp`: built by the original and never used (counts towards the parameters).
    pub mlp: Mlp,
}

/// One interaction branch (see the module docs).
#[derive(Module, Debug)]
pub struct Interaction {
    /// `node2edge_start_mlp.0`: 64 → 256 → 64.
    pub node2edge_start_mlp: Mlp,
    /// `attention_mlp.0`: 128 → 32 → 1 on `concat(u_i, s_e)`.
    pub attention_mlp: Mlp,
    /// `nmp_mlp_start`.
    pub nmp_mlp_start: EdgeTyper,
    /// `edge_aggregation_list.0`.
    pub edge_aggregation: EdgeAggregation,
    /// `nmp_mlp_end`: 128 → 128 → 64.
    pub nmp_mlp_end: Mlp,
    /// Hyper branches only: the unused `spatial_embedding` (2 → emb) and `spatial_transform`
    /// (64 → 64).
    pub spatial_embedding: Option<Linear>,
    /// See `spatial_embedding`.
    pub spatial_transform: Option<Linear>,
    #[module(skip)]
    kind: InteractionKind,
}

impl InteractionKind {
    /// Edge types `K`.
    pub fn edge_types(self) -> usize {
        match self {
            InteractionKind::Pairwise => 6,
            InteractionKind::Hyper { .. } => 10,
        }
    }
}

impl InteractionConfig {
    /// Builds the branch with PyTorch's default Linear initialisation.
    pub fn init(&self, device: &Device) -> Interaction {
        let h = self.h_dim;
        let k = self.kind.edge_types();
        let mlp = |i: usize, hid: usize, o: usize| MlpConfig::new(i, vec![hid], o).init(device);
        let (spatial_embedding, spatial_transform) = match self.kind {
            InteractionKind::Pairwise => (None, None),
            InteractionKind::Hyper { embedding_dim, .. } => (
                Some(LinearConfig::new(2, embedding_dim).init(device)),
                Some(LinearConfig::new(h, h).init(device)),
            ),
        };
        Interaction {
            node2edge_start_mlp: mlp(h, 256, HDIM_EXTEND),
            attention_mlp: mlp(2 * HDIM_EXTEND, 32, 1),
            nmp_mlp_start: EdgeTyper {
                init_mlp: mlp(HDIM_EXTEND, 128, HDIM_EXTEND),
                mlp_distribution: mlp(HDIM_EXTEND, 128, k),
                mlp_factor: mlp(HDIM_EXTEND, 128, 1),
            },
            edge_aggregation: EdgeAggregation {
                agg_mlp: (0..k).map(|_| mlp(h, 128, h)).collect(),
                mlp: mlp(h, 128, h),
            },
            nmp_mlp_end: mlp(2 * h, 128, h),
            spatial_embedding,
            spatial_transform,
            kind: self.kind,
        }
    }
}

/// The pairwise incidence matrix `[N², N]`: row `e = i·N + j` has `+1` at `i` and `+1` at `j`
/// (`rel_rec + rel_send`), so a self-pair has one entry equal to 2.
pub fn pairwise_incidence(n: usize, device: &Device) -> Tensor<2> {
    let mut m = vec![0f32; n * n * n];
    for i in 0..n {
        for j in 0..n {
            let e = i * n + j;
            m[e * n + i] += 1.0;
            m[e * n + j] += 1.0;
        }
    }
    Tensor::from_data(TensorData::new(m, [n * n, n]), device)
}

/// The hypergraph incidence `[B, E, N]` for group size `scale`: all ones `[B, 1, N]` when
/// `scale >= N`, else hyperedge `i` = the `scale` agents with the largest similarity to `i`.
/// Not differentiable (the original's `topk` + `scatter`).
///
/// # Shapes
/// - `corr`: `[B, N, N]` cosine similarities
pub fn hyper_incidence(corr: Tensor<3>, scale: usize) -> Tensor<3> {
    let [b, n, _] = corr.dims();
    let device = corr.device();
    if scale >= n {
        return Tensor::ones([b, 1, n], &device);
    }
    let k = scale.max(1);
    let (_, idx) = corr.detach().topk_with_indices(k, 2);
    Tensor::zeros([b, n, n], &device).scatter(
        2,
        idx,
        Tensor::ones([b, n, k], &device),
        IndexingUpdateOp::Assign,
    )
}

impl EdgeTyper {
    /// Edge code `strength · Gumbel-softmax(types)`.
    ///
    /// # Shapes
    /// - `g`: `[B, E, 64]` → `[B, E, K]`
    pub fn forward(&self, g: Tensor<3>, draws: &mut impl Draws) -> Tensor<3> {
        let x = self.init_mlp.forward(g);
        let logits = self.mlp_distribution.forward(x.clone());
        let u = draws.uniform(logits.dims(), &logits.device());
        let gumbel = u
            .add_scalar(GUMBEL_EPS)
            .log()
            .neg()
            .add_scalar(GUMBEL_EPS)
            .log()
            .neg();
        let types = softmax((logits + gumbel).div_scalar(GUMBEL_TAU), 2);
        let strength = sigmoid(self.mlp_factor.forward(x));
        types * strength
    }
}

impl Interaction {
    /// The branch's kind.
    pub fn kind(&self) -> InteractionKind {
        self.kind
    }

    /// Incidence matrix of this branch for the batch.
    ///
    /// # Shapes
    /// - `corr`: `[B, N, N]` → `[B, E, N]`
    pub fn incidence(&self, corr: Tensor<3>) -> Tensor<3> {
        match self.kind {
            InteractionKind::Pairwise => {
                let [b, n, _] = corr.dims();
                pairwise_incidence(n, &corr.device())
                    .unsqueeze_dim::<3>(0)
                    .repeat_dim(0, b)
            }
            InteractionKind::Hyper { scale, .. } => hyper_incidence(corr, scale),
        }
    }

    /// Node → edge → node.
    ///
    /// # Shapes
    /// - `h`: `[B, N, 64]` node features, `corr`: `[B, N, N]` → `[B, N, 64]`
    pub fn forward(&self, h: Tensor<3>, corr: Tensor<3>, draws: &mut impl Draws) -> Tensor<3> {
        let m = self.incidence(corr);
        let [b, e, n] = m.dims();
        // Node → edge.
        let u = self.node2edge_start_mlp.forward(h.clone()); // [B, N, 64]
        let seed = m.clone().matmul(u.clone()); // [B, E, 64]
        // Attention MLP on concat(u_i, s_e): its first layer is split into the u and the s
        // halves so the [B, E, N, 128] concatenation is never built (same sum, other order).
        let first = &self.attention_mlp.layers[0];
        let w = first.weight.val(); // [128, 32]
        let hid = w.dims()[1];
        let wu = w.clone().slice([0..HDIM_EXTEND, 0..hid]);
        let ws = w.slice([HDIM_EXTEND..2 * HDIM_EXTEND, 0..hid]);
        let mut su = u.clone().matmul(wu.unsqueeze_dim::<3>(0)); // [B, N, 32]
        if let Some(bias) = &first.bias {
            su = su + bias.val().unsqueeze_dim::<2>(0).unsqueeze_dim::<3>(0);
        }
        let ss = seed.matmul(ws.unsqueeze_dim::<3>(0)); // [B, E, 32]
        let hidden = relu(su.unsqueeze_dim::<4>(1) + ss.unsqueeze_dim::<4>(2)); // [B, E, N, 32]
        let score = self.attention_mlp.layers[1]
            .forward(hidden)
            .reshape([b, e, n]);
        // Non-members enter the softmax with logit 0 and are zeroed afterwards (no
        // renormalisation), exactly as the original.
        let weight = softmax(score * m.clone(), 2) * m.clone();
        let g = weight.matmul(u); // [B, E, 64]
        let code = self.nmp_mlp_start.forward(g, draws); // [B, E, K]
        // Edge → node, on the input features h and M's 1/2 entries.
        let raw = m.clone().matmul(h.clone()); // [B, E, 64]
        let mut msg: Option<Tensor<3>> = None;
        for (k, mlp) in self.edge_aggregation.agg_mlp.iter().enumerate() {
            let term = code.clone().slice([0..b, 0..e, k..k + 1]) * mlp.forward(raw.clone());
            msg = Some(match msg {
                None => term,
                Some(acc) => acc + term,
            });
        }
        let msg = msg.expect("at least one edge type");
        let q = m.swap_dims(1, 2).matmul(msg); // [B, N, 64]
        let node = Tensor::cat(vec![q, h], 2).div_scalar(n as f64);
        self.nmp_mlp_end.forward(node)
    }
}
