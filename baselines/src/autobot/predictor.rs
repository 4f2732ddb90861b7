//! [`Predictor`] for [`Autobot`]: how AutoBot-Joint plugs into SSWNP (spec §8).
//!
//! * `Θ_fe` = the input embedding + the encoder; its output `[scenes, N, T_obs, d]` is read by
//!   the decoder (memory) and the mode head.
//! * The noise head reads each agent's 9 time tokens flattened, `D = T_obs · d = 1,152`, and
//!   the core's head `D → 128 → 64 → T_obs·2` (ReLU) is the spec's recommended
//!   `MLP(1152 → 128 → 64 → 18)` (157,010 parameters), chosen over the per-token
//!   `MLP(128 → 128 → 64 → 2)` alternative because it is what the core's head is for every
//!   model (one feature vector per agent). `L_ss` is the core's masked MSE.
//! * The noisy view: the core adds `Φ` to `observed.past`, which the TrajNet++ adapter has
//!   already made ego-centric, so the noise comes after the normalisation; padding and missing
//!   points are never noised (default [`Predictor::noise_mask`], multiplied by `past_mask`).
//! * Each view's loss is its own per-scene mean: the two views are encoded and decoded
//!   separately (the default `encode_views`), so `L_sup = L_AB(X) + L_AB(X~)` at full weight
//!   against λ.
//! * The noisy ego's last point: [`NoisyAnchor`](super::NoisyAnchor), `Reanchor` by default.
//!   Short comparison (`cargo xtask train --config configs/trajnet/autobot-sswnp.ron
//!   --max-windows 256,128,64 --epochs 2` and the same with `autobot-sswnp-reanchor.ron`, real
//!   TrajNet++ stand-in, seed 1, the same initial weights): best validation loss −372.94
//!   (`Keep`) vs −394.78 (`Reanchor`), validation scene minADE/minFDE@6 3.355/4.075 vs
//!   3.287/4.056 (128 scenes, eval seed 0). Both models are barely trained after 8 steps, so
//!   the difference is weak evidence; `Reanchor` is kept for its lower validation loss (the
//!   selection criterion), as Graph-TERN's anchor was chosen.

use burn::prelude::*;
use sswnp::{Observed, Predictor, Target};

use super::model::{Autobot, AutobotFeatures};

impl Predictor for Autobot {
    type Features = AutobotFeatures;

    fn feature_dim(&self) -> usize {
        let s = self.settings();
        s.t_obs * s.d_model
    }

    fn encode(&self, observed: &Observed) -> AutobotFeatures {
        self.encode_observed(observed)
    }

    /// Each agent's `T_obs` time tokens, flattened: `[scenes, A, T_obs·d]`.
    fn agent_features(&self, features: &AutobotFeatures) -> Tensor<3> {
        let [b, n, t, d] = features.context.dims();
        let a = features.batch_agents.min(n);
        features
            .context
            .clone()
            .narrow(1, 0, a)
            .reshape([b, a, t * d])
    }

    /// The μ tracks of the `k` most probable scene-level modes, mode-aligned across agents
    /// (sample `j` of every agent of a scene is the same mode); AutoBot has `c = 6` modes, so
    /// `k > 6` repeats them from the most probable.
    fn decode(&self, features: &AutobotFeatures, k: usize) -> Tensor<5> {
        self.top_modes(features, k)
    }

    fn loss(&self, features: &AutobotFeatures, target: &Target) -> Tensor<1> {
        self.loss_terms(features, target).total
    }
}
