//! AutoBot-Joint (TrajNet++), ported to Burn.
//!
//! # Provenance
//!
//! - Paper: Girgis, Golemo, Codevilla, Weiss, D'Souza, Kahou, Heide, Pal, "Latent Variable
//!   Sequential Set Transformers for Joint Multi-Agent Motion Prediction" (AutoBots), ICLR 2022.
//! - Upstream code: `github.com/roggirg/AutoBots` at `3a61ad9` (2022-05-17), README TrajNet++
//!   command (`--num-modes 6 --hidden-size 128 --num-encoder-layers 2 --num-decoder-layers 2
//!   --dropout 0.1 --entropy-weight 40 --kl-weight 20 --use-FDEADE-aux-loss True
//!   --learning-rate 7.5e-4 --learning-rate-sched 10 20 30 40 50 --batch-size 64 --seed 1`).
//!   - [`AutobotEncoder`]: `AutoBotJoint.__init__`/`forward` up to the encoder loop,
//!     `temporal_attn_fn`, `social_attn_fn`, `process_observations` (`models/autobot_joint.py`);
//!   - [`sinusoidal_encoding`]: `PositionalEncoding` (same file);
//!   - [`AutobotDecoder`]: the decoding part of `forward`, `temporal_attn_decoder_fn`,
//!     `social_attn_decoder_fn`; [`OutputHead`]: `OutputModel` (same file);
//!   - [`ModeHead`]: `self.P`, `prob_decoder`, `prob_predictor` (same file);
//!   - [`autobot_loss`]: `nll_loss_multimodes_joint`, `nll_pytorch_dist_joint`,
//!     `get_BVG_distributions_joint`, `l2_loss_fde_joint` (`utils/train_helpers.py`);
//!   - [`eval`]: `autobotjoint_evaluate` (`evaluate.py`), `_compute_joint_errors`,
//!     `_compute_marginal_errors` (`train.py`), `min_xde_K` (`utils/metric_helpers.py`);
//!   - [`training`]: `train.py` (`Trainer`, Adam, `MultiStepLR`, `clip_grad_norm_`) and
//!     `process_args.py`;
//!   - [`weights`]: the `state_dict` names of `AutoBotJoint`;
//!   - the data preparation (6 closest agents, ego-centred at the last observed frame, rotated
//!     to +y, NaN padding → presence masks) is `sswnp_datasets::trajnet`'s AutoBots preparation
//!     (`datasets/trajnetpp/create_data_npys.py`, `dataset.py`).
//! - Project specification: `shared/design/baselines/autobot.md`.
//! - Parity: `baselines/tests/fixtures/autobot_parity/` (numbers from the original code; how
//!   they were made is in its README); test `autobot::tests::parity_with_the_original`.
//!
//! # Data flow (`B` scenes, `N = 6` agents, `T_obs = 9`, `T = 12`, `c = 6`, `d = 128`)
//!
//! ```text
//! past [B,N,9,2] ─► Linear 2→d ─► 2 × [PE + 2 temporal enc layers ; 1 social enc layer]
//!                ─► context [B,N,9,d]  (Θ_fe; the noise head reads [B,N,9·d])
//! seeds Q [12,c,d] ⊕ type emb ─► MLP ─► 2 × [2 temporal dec layers (causal, memory = context)
//!                ; 1 social enc layer] ─► output MLP ─► [B,c,N,12,5] (μx, μy, σx, σy, ρ)
//! P [c,d] ─► MHA(context) ─► Linear d→1 ─► Σ over agents ─► softmax ─► π [B,c]
//! ```
//!
//! # Deviations from the original
//!
//! 1. **Layout.** Burn is batch-first; every reshape of the sequence-first original was
//!    re-derived, keeping its row orders (`b·N + n` temporal, `b·T + t` social,
//!    `(b·c + k)·N + n` decoding). The parity test checks the result.
//! 2. **Masked scores.** Burn fills masked attention scores with `−1e4` instead of `−∞`;
//!    with AutoBots' guard (kept) no row is fully masked, so the softmax is the same to f32
//!    rounding.
//! 3. **Posterior and KL in f32.** The original computes the mode posterior in float64 numpy;
//!    here it is a detached f32 `log_softmax`, and `log π` is `log_softmax` of the logits
//!    rather than `log(softmax)` (no `−∞` when a probability underflows). The loss terms match
//!    the original to better than 1e-4 relative in the parity test.
//! 4. **Initialisation.** The distributions are PyTorch's (Xavier-normal gain √2 with zero
//!    bias in AutoBots' `init_`, Xavier-uniform packed q/k/v with zero biases in attention,
//!    Xavier-uniform `Q` and `P` with the original's fans, `Linear` defaults elsewhere), not the
//!    draws; and the two layers of each 2-layer temporal stack are drawn independently, whereas
//!    `nn.TransformerEncoder` deep-copies one layer so that they start identical.
//! 5. **Agent count.** The model pads a batch to `N = 6` agents itself (the core's batcher
//!    pads to the largest scene), because padded agents take part in the mode logits and the
//!    ADE/FDE term's division by `N`; a batch with more agents is accepted (the attention
//!    takes any count) but never occurs with the AutoBots preparation.
//! 6. **Model selection.** The core loop keeps the epoch of the lowest validation *loss*;
//!    the original keeps the epochs of the best validation scene-minADE and scene-minFDE
//!    (two checkpoints). [`eval::evaluate`] computes those metrics for any checkpoint.
//! 7. **Norm at zero.** `‖μ − G‖` is computed as `√(Δ² + 1e-12)` so that its gradient stays
//!    finite where a masked padding cell has `μ = G = 0`.
//! 8. **Data preparation.** `sswnp_datasets::trajnet` ranks neighbours by their observed
//!    distance by default (no future information); `Ranking::FullWindow` with
//!    `keep_future_only` reproduces AutoBots' 21-frame ranking (used by the parity check). Its
//!    split takes the first 10 % of each file in file order, where AutoBots' unseeded
//!    `random.sample` makes the order random.

mod decoder;
mod encoder;
mod error;
pub mod eval;
mod init;
pub mod layers;
mod loss;
mod masks;
mod mode_head;
mod model;
mod output;
mod predictor;
pub mod train;
pub mod weights;

#[cfg(test)]
mod tests;

pub use crate::common::pos_encoding::sinusoidal_encoding;
pub use decoder::{AutobotDecoder, AutobotDecoderConfig};
pub use encoder::{AutobotEncoder, AutobotEncoderConfig, torch_encoder_stack};
pub use error::AutobotError;
pub use eval::{AutobotMetrics, evaluate};
pub use loss::{LossTerms, LossWeights, autobot_loss};
pub use masks::{guard_empty_rows, observed_missing};
pub use mode_head::{ModeHead, ModeHeadConfig};
pub use model::{
    Autobot, AutobotConfig, AutobotFeatures, AutobotOutput, AutobotSettings, NoisyAnchor,
};
pub use output::{OutputHead, OutputHeadConfig};
pub use train::training_config;
pub use weights::{apply_original, read_safetensors};

/// Parameters of the README configuration (`c = 6`), as printed by the original
/// (`Number of Model Parameters: 2409606` in the m43 reproduction).
pub const PARAMETERS: usize = 2_409_606;
