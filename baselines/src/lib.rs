//! Trajectory predictors ported to Burn, each implementing [`sswnp::Predictor`].
//!
//! One model per folder, its `Config` beside it, its `Predictor` impl last.
//! - [`gru`](mod@gru): the reference GRU predictor for tests and the README tutorial.
//! - [`groupnet`]: GroupNet (CVPR 2022) on NBA, with parity to the original code.
//! - [`autobot`]: AutoBot-Joint (TrajNet++).
#![warn(missing_docs)]

pub mod autobot;
pub mod common;
pub mod graph_tern;
pub mod groupnet;
pub mod gru;
pub mod ssagcn;
