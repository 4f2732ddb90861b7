//! sswnp: Self-Supervised Waypoint Noise Prediction for any Burn trajectory predictor.
//!
//! SSWNP (Chib & Singh, "Enhancing Trajectory Prediction through Self-Supervised Waypoint Noise
//! Prediction", arXiv 2312.09466) trains a predictor on two views of each observed past `X`:
//! the clean view and `X~ = X + Φ`, `Φ = ω·N(0,1)` per agent, step and coordinate.
//!
//! - spatial consistency: `L_sup = L_tp(Θ_sup(Θ_fe(X)), Y) + L_tp(Θ_sup(Θ_fe(X~)), Y)`;
//! - noise prediction: `L_ss = MSE(Θ_ss(Θ_fe(X)), 0) + MSE(Θ_ss(Θ_fe(X~)), Φ)`, with `Θ_ss` an
//!   MLP `D → 128 → 64 → T_obs·2` ([`noise::NoiseHead`]);
//! - `L_total = L_sup + λ·L_ss`; inference uses the clean view only.
//!
//! This crate knows no model and no dataset. A model plugs in by implementing [`Predictor`]
//! (`encode` = `Θ_fe`, `decode` = `Θ_sup`, `loss` = `L_tp`); [`Sswnp`] wraps it; [`train::fit`]
//! trains it on burn-train; [`eval::evaluate`] and [`metrics`] measure best-of-K errors.
//!
//! # A complete worked example
//! A constant-velocity-plus-correction model: the encoder is one linear layer over the
//! observed displacements, the decoder adds a learned offset and Gaussian noise.
//! ```
//! use burn::nn::{Linear, LinearConfig};
//! use burn::prelude::*;
//! use burn::tensor::Distribution;
//! use sswnp::{Observed, Predictor, SceneBatcher, SceneMeta, Scene, SswnpConfig, Target};
//!
//! #[derive(Module, Debug)]
//! struct Cv { enc: Linear, dec: Linear }
//!
//! #[derive(Clone)]
//! struct CvFeatures { h: Tensor<3>, last: Tensor<3>, vel: Tensor<3> }
//!
//! impl Predictor for Cv {
//!     type Features = CvFeatures;
//!     fn feature_dim(&self) -> usize { 16 }
//!     // Θ_fe: [scenes, agents, T_obs, 2] -> per-agent features [scenes, agents, 16]
//!     fn encode(&self, o: &Observed) -> CvFeatures {
//!         let [s, a, t, _] = o.dims();
//!         let last = o.past.clone().narrow(2, t - 1, 1).reshape([s, a, 2]);
//!         let vel = last.clone() - o.past.clone().narrow(2, t - 2, 1).reshape([s, a, 2]);
//!         let rel = o.past.clone() - last.clone().unsqueeze_dim::<4>(2);
//!         CvFeatures { h: self.enc.forward(rel.reshape([s, a, t * 2])).tanh(), last, vel }
//!     }
//!     fn agent_features(&self, f: &CvFeatures) -> Tensor<3> { f.h.clone() }
//!     // Θ_sup: K samples [scenes, agents, K, 12, 2] in absolute positions
//!     fn decode(&self, f: &CvFeatures, k: usize) -> Tensor<5> {
//!         let [s, a, _] = f.h.dims();
//!         let mean = self.mean(f).unsqueeze_dim::<5>(2);
//!         let eps = Tensor::<5>::random([s, a, k, 12, 2], Distribution::Normal(0.0, 0.1), &f.h.device());
//!         mean + eps
//!     }
//!     // L_tp: the model's own loss; it may read the ground truth (teacher forcing, CVAE, ...)
//!     fn loss(&self, f: &CvFeatures, t: &Target) -> Tensor<1> {
//!         (self.mean(f) - t.future.clone()).square().mean()
//!     }
//! }
//!
//! impl Cv {
//!     fn mean(&self, f: &CvFeatures) -> Tensor<4> {
//!         let [s, a, _] = f.h.dims();
//!         let steps = Tensor::<1, Int>::arange(1..13, &f.h.device()).float().reshape([1, 1, 12, 1]);
//!         let cv = f.last.clone().unsqueeze_dim::<4>(2) + f.vel.clone().unsqueeze_dim::<4>(2) * steps;
//!         cv + self.dec.forward(f.h.clone()).reshape([s, a, 12, 2])
//!     }
//! }
//!
//! let device = Device::flex().autodiff();
//! let cv = Cv { enc: LinearConfig::new(16, 16).init(&device), dec: LinearConfig::new(16, 24).init(&device) };
//! // ω = 0.1 m, λ = 0.1: the noisy view, consistency and the noise head come for free.
//! let model = SswnpConfig::new(0.1, 0.1).init(cv, 8, &device).unwrap();
//!
//! let walk = |x0: f32| Scene::complete(8, 12, 0.4,
//!     (0..8).map(|t| [x0 + 0.5 * t as f32, 0.0]).collect(),
//!     (8..20).map(|t| [x0 + 0.5 * t as f32, 0.0]).collect(),
//!     SceneMeta::default());
//! let batch = SceneBatcher::default().batch_scenes(&[walk(0.0), walk(3.0)], &device);
//! let losses = model.forward_train(batch.clone());     // L_total, L_sup, L_ss
//! let _grads = losses.total.backward();
//! let samples = model.predict(&batch.observed, 20);    // clean view only
//! assert_eq!(samples.dims(), [2, 1, 20, 12, 2]);
//! ```
//! For training with checkpoints, curves and resume, hand the wrapped model to
//! [`train::fit`]; `cargo xtask train` does that from a config file.
#![warn(missing_docs)]

/// The Burn this crate was built with: depend on it through `sswnp::burn` to get the same
/// version and features.
pub use burn;

pub mod draw;
pub mod eval;
pub mod metrics;
pub mod noise;
pub mod predictor;
pub mod recipe;
pub mod rng;
pub mod scene;
mod step_state;
pub mod train;
pub mod wrapper;

pub use predictor::{LossReduction, LossSums, Predictor, Views};
pub use recipe::{DecoderAnchor, NoisyAnchor, ViewWeighting};
pub use scene::{Observed, Scene, SceneBatch, SceneBatcher, SceneMeta, Target};
pub use wrapper::{LossPart, Sswnp, SswnpConfig, SswnpConfigError, SswnpLosses, materialize};
