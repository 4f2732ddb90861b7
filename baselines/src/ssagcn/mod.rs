//! SSAGCN: Social Soft Attention Graph Convolution Network, ported to Burn.
//!
//! # Provenance
//!
//! - Paper: Lv, Wang, Wang, Zhang, Xu, Xu, "SSAGCN: Social Soft Attention Graph Convolution
//!   Network for Pedestrian Trajectory Prediction", arXiv 2112.02459, IEEE TNNLS 2023.
//! - Upstream code: `github.com/WW-Tong/ssagcn_for_path_prediction` at `39b09a2`
//!   (written by the paper's second author, so treated as official).
//!   - [`SceneAttention`] follows `PhysicalAttention` in `SSAGCN/model.py`;
//!   - [`StBlock`] follows `SceneAttentionShare` + `ConvTemporalGraphical` + `GetLayerNorm`;
//!   - [`TxpCnn`] follows the `tpcnns`/`prelus`/`tpcnn_ouput` part of `SocialSoftAttentionGCN`;
//!   - [`gaussian`] follows `bivariate_loss` in `SSAGCN/metrics.py` and the
//!     `MultivariateNormal` sampling in `SSAGCN/test.py`;
//!   - [`adjacency`] follows `social_soft_attention` in the compiled `utils.cpython-38.pyc` of
//!     commit `73045f0` (the preprocessing source is not in the repository; the bytecode was
//!     disassembled for this port);
//!   - [`eval`] follows `test.py` (literal variant) and the Social-STGCNN protocol (standard);
//!   - [`training`] follows `train.py` and `train.sh` (SGD 0.01, StepLR(150, 0.2), 500 epochs,
//!     the 63/64 batch quirk).
//! - Project specification: `shared/design/baselines/ssagcn.md`.
//! - Shared with the Graph-TERN port: the displacement convention
//!   ([`crate::common::displacement`]). Its GCN normalisation (`D^{-1/2}(A + I)D^{-1/2}`) does not
//!   fit here: SSAGCN's self weight is part of `W` (possibly negative) and its degree has a closed
//!   form, see [`adjacency`].
//!
//! # Data flow (one batch of `S` scenes padded to `A` agents, `T = 8` observed frames)
//!
//! ```text
//! past [S,A,8,2] ─► displacements rel [S,A,8,2] ─┬─► V [S,2,8,A]
//!                 └► social soft attention Â [S,8,A,A]
//! V, Â, scene map ─► StBlock ─► Θ_fe [S,5,8,A] ─► TxpCnn ─► [S,12,5,A] ─► bivariate Gaussian
//! ```
//!
//! # Deviations from the original
//!
//! 1. **Adjacency in the forward pass.** The original computes `A_obs` offline in Python
//!    loops (float64). Here it is a batched f32 tensor op computed from the absolute past on
//!    every call, so that a noisy view gets its own graph. The degree is computed as
//!    `qz·(1 + n_i)` (the exact row sum) instead of summing the row, because in f32 the sum of a
//!    large negative diagonal and large off-diagonal weights cancels catastrophically.
//! 2. **Coincident pedestrians.** The original divides by a zero distance and relies on
//!    `nan > 0` being false; here a zero distance gives an explicit weight 0 (same result).
//! 3. **Scene features.** The 14×14×512 VGG maps of the original are not public. The default is
//!    zeros ([`SceneInput::Zeros`]); a map per recording can be supplied as a `.npy` file
//!    ([`SceneFeatureBank`]). With a map that is the same at every location (zeros included)
//!    the attention over locations is skipped: the weighted sum of identical vectors is that
//!    vector, so values agree to rounding and the attention logits get no gradient, as in the
//!    original up to float noise.
//! 4. **Batching.** The original runs one scene at a time. Here scenes are padded to the
//!    largest agent count; padded agents get zero graph weights and their features are zeroed
//!    after every layer, which reproduces the zero padding of the TXP-CNN's convolutions over
//!    the pedestrian axis (test `model::tests::batched_equals_one_scene`).
//! 5. **Batch quirk.** The original's "batch of 64" sums 63 per-scene losses, skips the 64th
//!    scene and divides by 64. It is reproduced as [`SsagcnConfig::batch_quirk`] (off by
//!    default: the default loss is the mean of the per-scene losses of the whole batch).
//! 6. **Missing observations.** The original drops pedestrians that are not present in all 20
//!    frames. Here a missing observed point gets displacement 0 (for itself and the next
//!    frame) and no graph edge at that frame; ETH-UCY windows have none.
//! 7. **Two dead layers.** `tpcnns[6]` and `prelus[6]` exist (so the official state dict loads
//!    with every tensor mapped) but, as in the original, the forward pass never uses them.
//! 8. **Sampling.** Same distribution as `torch.distributions.MultivariateNormal` (the
//!    closed-form Cholesky factor of the 2×2 covariance), with Burn's RNG.
//! 9. **Noisy view target.** For SSWNP the noisy view's loss uses the clean future
//!    displacements, whose first element is relative to the *clean* last observed point
//!    (spec §6); [`Ssagcn`]'s `encode_views` keeps that anchor.
//! 10. **NLL in log space** ([`NllForm::LogSpace`], the default). The original computes the
//!    bivariate density, floors it at 1e-20 and takes `−log`. In f32 that form divides by
//!    `1 − ρ² = 0` once `tanh` saturates and differentiates a ratio of underflowing numbers near
//!    the floor; trained with SGD at twice the original step (B at lr 0.02, or B+SSWNP at lr
//!    0.01, whose two near-identical views double the gradient) it went NaN in the clean view's
//!    loss at epoch 5 on eth. The same objective in log space with `|ρ| ≤ 1 − 1e-6`, capped at
//!    `−log 1e-20` as the original's floor and with bounded residuals where the cap applies,
//!    equals the density form wherever that is finite and never goes NaN; B trained with it is
//!    also steadier (eth seed 0, 20 epochs: test 0.773/1.602 against 0.928/1.871). The
//!    experiments: `results/eth/ssagcn-divergence.md`. `nll: Density` restores the original.

pub mod adjacency;
mod error;
pub mod eval;
pub mod gaussian;
mod model;
mod predictor;
mod scene_attention;
mod scene_features;
mod st_block;
pub mod train;
mod txp_cnn;
pub mod weights;

#[cfg(test)]
mod reference;

pub use adjacency::{displacements, social_soft_attention};
pub use error::SsagcnError;
pub use eval::{EvalProtocol, EvalReport, evaluate};
pub use gaussian::{BivariateGaussian, NllForm, bivariate_nll, bivariate_nll_log};
pub use model::{Ssagcn, SsagcnConfig, SsagcnFeatures, integrate};
pub use scene_attention::{
    SCENE_VECTOR_CHANNELS, SceneAttention, SceneAttentionConfig, SceneInput,
};
pub use scene_features::SceneFeatureBank;
pub use st_block::{StBlock, StBlockConfig};
pub use train::SsagcnTrainingConfig;
pub use txp_cnn::{TxpCnn, TxpCnnConfig};
pub use weights::{OFFICIAL_PARAMETERS, OFFICIAL_TENSORS, load_official};
