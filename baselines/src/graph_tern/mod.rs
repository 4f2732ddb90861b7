//! Graph-TERN (Bae & Jeon, "A Set of Control Points Conditioned Pedestrian Trajectory
//! Prediction", AAAI 2023, <https://ojs.aaai.org/index.php/AAAI/article/view/25759>), ported
//! to Burn from the official code and checkpoints, with batched scenes.
//!
//! # Provenance
//!
//! Upstream: <https://github.com/InhwanBae/GraphTERN> (MIT). The model and training code are
//! identical on the `AAAI2023` branch (commit `7af18bd`, the paper's version) and `main`
//! (`00faa3b`, where the checkpoints come from); only the test sampler differs, and the paper's
//! is the `AAAI2023` one. Project spec: `shared/design/baselines/graph-tern.md`.
//!
//! | piece | here | upstream file |
//! |---|---|---|
//! | 4-relation adjacency, DropEdge, `D^{-1/2}(A+I)D^{-1/2}` | [`adjacency`], [`crate::common::graph`] | `graphtern/model.py: generate_adjacency_matrix`, `graphtern/dropedge.py`, `graphtern/normalizer.py` |
//! | ST-MRGCN block, `epcnn`, `trcnn` | [`layers`] | `graphtern/stmrgcn.py` |
//! | network, sampling (guided, i.i.d., pruned + most diverse round), refinement | [`model`], [`gmm`] | `graphtern/model.py: graph_tern.forward` |
//! | GMM NLL + refinement MSE with outlier rejection | [`model::GraphTern::window_losses`], [`gmm`] | `graphtern/loss.py` |
//! | augmentation (scale, flip, 90° rotation) | [`augment`] | `utils/augmentor.py` |
//! | optimiser, schedule, accumulation, model selection | [`train`] | `train.py` |
//! | test protocols, 10 repeats | [`eval`] | `test.py` (`AAAI2023`) |
//! | windowing | `sswnp_datasets::eth_ucy` (ETH-UCY adapter) | `utils/dataloader.py` |
//! | checkpoint names | [`weights`] | `checkpoint/graph-tern_<split>_experiment/<split>_best.pth` |
//!
//! # Deviations
//!
//! 1. **Batched windows.** The original runs one window at a time. Here many windows share one
//!    forward pass on a packed pedestrian axis ([`layout`]); pedestrian-axis convolutions see,
//!    per window, exactly their own replicate padding, and the graph convolution runs per group
//!    of equal-size windows. Tested equal to the one-window computation within 1e-5.
//! 2. **Graph convolution reordered.** The original convolves the input to `R·C_out` channels,
//!    then multiplies by the normalised graph. Here the graph multiplies the input (and a
//!    channel of ones, for the bias) first and the 1×1 convolution comes last
//!    ([`adjacency::propagate`], [`layers::MrGcn`]): the same linear map, summed in another
//!    order (differences of float rounding, ~1e-7), with `D^{-1/2}(A+I)D^{-1/2}` never
//!    materialised and no graph in the backward pass. Tested against the explicit form.
//! 3. **Loss = sum over windows.** [`GraphTernLoss::total`] sums the per-window losses, so a
//!    batch of 128 windows with SGD at lr 1e-4 is the original's "accumulate (sum) 128
//!    backward passes, then step". A window whose loss is not finite contributes 0 (the
//!    original skips its backward); its gradient is masked, not recomputed without it. A
//!    batch in which *every* window is skipped has a NaN loss, not 0, so the training guard
//!    stops (or skips) the step: the original would silently take no step, and a blown-up
//!    model would train on as zeros (seen on eth from scratch at epoch 3).
//! 4. **Random numbers** come from Burn's device RNG (or [`draws::HostDraws`]), not from
//!    PyTorch's generators: the same distributions, different streams. Categorical draws use
//!    inverse-CDF sampling on the softmax weights.
//! 5. **Mixture log-weights** are `log_softmax(π)`. PyTorch's `Categorical(probs=...)` clamps
//!    probabilities to `[ε, 1-ε]` (ε = 1.19e-7) before taking the log; the two differ only
//!    for components with weight below 1.2e-7.
//! 6. **Top-4 pruning** keeps every component tied with the 4th-heaviest (the original's
//!    argsort breaks ties arbitrarily); the most-diverse-round selection uses "minimum over the
//!    other samples" for `kthvalue(k=2)`, which is the same value.
//! 7. **Displacements** are derived from f32 positions; the loader computes them in f64 and
//!    casts (differences ~1e-7 m).
//! 8. Only one control-point and one refinement ST-MRGCN block are built (`n_epgcn = n_trgcn
//!    = 1`, as in every checkpoint); `epcnn`'s unused residual kinds are not implemented.
//! 9. The DropEdge masks of the two GCNs and of the refinement's 20-frame graph are drawn per
//!    sample, as in the original; the unused `st_mrgcn.prelu` parameters are kept so the
//!    parameter count (48,572) and the checkpoint keys match.
//! 10. **SSWNP's noisy view** (no original exists): the wrapper adds `Φ` to the absolute observed
//!    positions and the graph and displacements are rebuilt from them. The GMM targets, the
//!    guided centre and the refinement's starting point are all measured from one anchor,
//!    [`DecoderAnchor`] in [`GraphTernConfig`]: the clean last observed position (`Clean`, the
//!    default: the noisy view only perturbs the network's input, as in the SSAGCN port) or the
//!    noisy one (`Noisy`). The first version mixed them (targets from the clean point, the
//!    refinement from the noisy one), which leaves the noisy view an endpoint error of
//!    `Φ[T_obs−1]` that no model can remove. Short comparison on zara1
//!    (`results/diagnostics/graph-tern-anchor-zara1.txt`; a probe since deleted, `graph-tern-anchor --split zara1 --train-windows 144 --valid-windows 64 --batch-windows 48
//!    --steps 3`: both from the official zara1 weights, B+SSWNP at ω = λ = 0.1, 3 SGD steps,
//!    same seed; 64 validation windows, 527 pedestrians): validation loss −2.0543 (`Clean`) vs
//!    −2.0535 (`Noisy`) per window, i.i.d. best-of-20 minADE/minFDE 0.2469/0.4448 vs
//!    0.2460/0.4420 (3 repeats); the noisy view's training `L_tp` was lower with `Clean`
//!    (−1.06 vs −0.96 per window). The differences are within the noise of so short a run;
//!    `Clean` is kept as the default for its (marginally) lower validation loss, the
//!    original's model-selection criterion.
//! 11. **Wild endpoint samples** in training. An untrained mixture can draw finite but absurd
//!    endpoints (seen training eth from scratch: 2.7e16 m per frame at epoch 1, step 4). Such a
//!    draw is outside the guided radius, so the original multiplies its refinement MSE by
//!    `valid = 0`; but its activations overflow, and where the MSE itself overflows `inf · 0`
//!    makes the window's loss NaN (skipped), while where only the activations do, the
//!    original's own backward turns `0 · inf` into NaN gradients. On the packed axis either one
//!    poisons every refinement weight of the batch (the port's run stopped on a non-finite
//!    gradient at epoch 1, step 14). Here a training endpoint farther than
//!    [`model::WILD_ENDPOINT_M`] (1 km per frame) enters the refinement as 0; its MSE still
//!    counts 0 (`valid = 0`), its window is still scored (the original would skip a window
//!    whose MSE overflowed), and the other pedestrians of its sample see it, through the graph,
//!    at its last observed position instead of kilometres away. Validation and test are
//!    unchanged.

pub mod adjacency;
pub mod augment;
pub mod draws;
pub mod eval;
pub mod gmm;
pub mod layers;
pub mod layout;
pub mod model;
pub mod predictor;
pub mod train;
pub mod weights;

#[cfg(test)]
mod tests;

use std::path::PathBuf;

pub use eval::{EvalConfig, EvalReport, Protocol, evaluate, evaluate_checkpoint};
pub use model::{DecoderAnchor, GraphTern, GraphTernConfig, GraphTernLoss, PackedObs, Refined};
pub use predictor::{GraphTernFeatures, SswnpDefaults, paper_sswnp_defaults};
pub use train::GraphTernTrainingConfig;
pub use weights::load_checkpoint;

/// Errors of the Graph-TERN port.
#[derive(Debug, thiserror::Error)]
pub enum GraphTernError {
    /// A checkpoint could not be read or does not fit the model.
    #[error("checkpoint {path}: {msg}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
    /// Invalid settings or input.
    #[error("{0}")]
    Config(String),
    /// Reading a tensor back failed.
    #[error("tensor read: {0}")]
    Tensor(String),
}
