//! GroupNet (Xu, Chen, Zhang, Zhao, Wang, Chen, "GroupNet: Multiscale Hypergraph Neural
//! Networks for Trajectory Prediction with Relational Reasoning", CVPR 2022,
//! <https://arxiv.org/abs/2204.08770>), ported to Burn for NBA SportVU scenes.
//!
//! # Provenance
//!
//! Upstream: <https://github.com/MediaBrain-SJTU/GroupNet> (MIT) at `ad3f20f` (2023-02-01),
//! whose loss is the one after `ecec195` ("Fix loss bugs", 2022-07-23). Project spec:
//! `shared/design/baselines/groupnet.md`.
//!
//! | piece | here | upstream file |
//! |---|---|---|
//! | MLP | [`mlp`] | `model/MS_HGNN_batch.py: MLP` |
//! | pairwise / hypergraph interaction, top-k groups, Gumbel-softmax edge types | [`interaction`] | `model/MS_HGNN_batch.py: MS_HGNN_oridinary, MS_HGNN_hyper, MLP_dict_softmax, edge_aggregation, gumbel_softmax` |
//! | past encoder (`Θ_fe`), future branch, positional encoding, category one-hot | [`encoder`] | `model/GroupNet_nba.py: PastEncoder, FutureEncoder, PositionalAgentEncoding` |
//! | posterior, prior, Gaussian KL | [`posterior`] | `model/GroupNet_nba.py: FutureEncoder, Normal, GroupNet.pz_layer`; `model/utils.py: initialize_weights` |
//! | residual decomposed decoder | [`decoder`] | `model/GroupNet_nba.py: DecomposeBlock, Decoder` |
//! | losses, sampling | [`model`] | `model/GroupNet_nba.py: GroupNet.forward, inference, calculate_loss_*` |
//! | random numbers | [`draws`] | `torch.rand` in `sample_gumbel`, `torch.randn_like` in `Normal.rsample` |
//! | schedule | [`train`] | `train_hyper_nba.py` |
//! | evaluation | [`eval`] | `test_nba.py: test_model_all` |
//! | state-dict loading | [`weights`] | `GroupNet.state_dict()` names |
//! | data | `sswnp_datasets::nba` | `data/dataloader_nba.py` |
//!
//! # Deviations
//!
//! 1. **Random streams.** Gumbel noise, dropout masks and latent draws come from Burn's device
//!    RNG ([`draws::DeviceDraws`]), not PyTorch's: the same distributions, different numbers.
//!    The parity test injects the original's draws through [`draws::FixedDraws`].
//! 2. **Attention MLP split.** The first layer of `attention_mlp` (128 → 32) is applied as
//!    `W_u·u_i + W_s·s_e + b` instead of on the materialised `[B, E, N, 128]` concatenation;
//!    the same affine map, another summation order (differences ~1e-7).
//! 3. **Decoder first layers split the same way**: `W_pf·past_feature` is computed once per
//!    agent and repeated to its 20 rows, plus `W_z·z + W_h·h_gru + b` per row.
//!    **Conv1d as a windowed Linear.** `conv_past` (2 → 32, kernel 3, padding 1) is a Linear
//!    on the zero-padded 3-step windows; the weights are the PyTorch kernel flattened.
//! 4. **GRU in PyTorch's stacked layout** ([`decoder::StackedGru`]) rather than Burn's
//!    three-gate `Gru`, with the same equations; this keeps `weight_ih_l0`'s Kaiming-normal
//!    fan-in (32) and makes state dicts load without reshaping.
//! 5. **Adam ε.** `sswnp::train` builds Burn's `AdamConfig`, whose ε is 1e-5; PyTorch's is
//!    1e-8. Everything else of the schedule is the original's.
//! 6. **Validation and model selection.** The original trains 100 epochs without validation
//!    and keeps the last model. `sswnp::train::fit` validates every epoch on a held-out part
//!    and returns the lowest validation loss; the last epoch's checkpoint is also kept.
//! 7. **Evaluation seeding.** The original seeds once before the test loop; [`eval::evaluate`]
//!    reseeds per batch from `(seed, batch)` (the project rule), batches of 128 as the original.
//! 8. **SSWNP decisions the paper leaves open** (spec §8; they apply only with SSWNP on):
//!    1. The noisy view's reconstruction target is its own input `X̃` (the literal reading:
//!       the model simply runs on `X̃`), not the clean `X`.
//!    2. The noisy view gets the full loss: `L_pred + L_rec + L_kl + L_div`, with its own
//!       posterior `q(z | X̃, Y)` (whose first future velocity starts at `x̃_4`).
//!    3. Each view's loss is normalised with its own `B` (the wrapper calls
//!       [`sswnp::Predictor::loss`] once per view); the KL floor applies per view.
//!    4. `L_ss` is the mean over the 10 values per agent and over agents of each view, the two
//!       views summed (`sswnp::LossReduction::Mean`), all 11 agents noised and scored, the
//!       ball included; the noise is added to positions only, velocities are recomputed.
//!    5. The noisy view's decoder anchor is a setting, [`GroupNetConfig::noisy_anchor`]:
//!       `Noisy` (`x̃_4`, the literal reading and the default) or `Clean` (`x_4`). A brief
//!       comparison on the SocialVAE stand-in (192 training windows, 16 Adam steps at 1e-3,
//!       batch 12, ω 0.05, λ 0.01, seed 3; validation 128 held-out windows, 1408 agents,
//!       minADE/minFDE₂₀ at 4.0 s) gave 0.684/1.137 (noisy) and 0.685/1.152 (clean): no
//!       difference at that training length, so the literal reading stays the default; the
//!       question needs trained models.
//!    6. Both views share one past-encoder pass of `2B` scenes (the encoder treats scenes
//!       independently; the Gumbel draws are then one `2B` draw instead of two `B` draws).
//! 9. The scenes must have exactly 11 agents (10 players + ball) and no missing points; masks
//!    are not read (NBA has none). A batch with another agent count panics in `encode`, and
//!    [`eval::evaluate`] returns an error.

pub mod decoder;
pub mod draws;
pub mod encoder;
pub mod eval;
pub mod interaction;
pub mod mlp;
pub mod model;
pub mod posterior;
pub mod predictor;
pub mod train;
pub mod weights;

#[cfg(test)]
mod tests;

pub use eval::{NbaErrors, evaluate};
pub use model::{AGENTS, DecoderAnchor, GroupNet, GroupNetConfig, GroupNetFeatures, GroupNetLoss};
pub use predictor::{PAPER_LAMBDA, PAPER_OMEGA};
pub use train::training_config;
pub use weights::{load_state_dict, read_safetensors};

/// The parameter count of the original model with its default arguments (spec §2.7).
pub const PARAMS: usize = 3_139_740;

/// Errors of the GroupNet port.
#[derive(Debug, thiserror::Error)]
pub enum GroupNetError {
    /// A state dict could not be read or does not fit the model.
    #[error("weights: {0}")]
    Weights(String),
    /// Invalid settings or input.
    #[error("{0}")]
    Config(String),
    /// Reading a tensor back failed.
    #[error("tensor read: {0}")]
    Tensor(String),
}
