//! Helpers shared by the baseline ports.
//!
//! Note to the other ports (SSAGCN, ...): this module holds small, model-independent pieces so
//! that each port does not re-derive them. What is here:
//! - [`graph::sym_normalize_with_self_loops`]: `D^{-1/2} (A + I) D^{-1/2}` over the last two
//!   dims, with infinite `deg^{-1/2}` set to 0 (the Social-STGCNN / Graph-TERN convention).
//! - [`displacement::rel_from_abs`]: per-step displacements inside a window, first step 0
//!   (the Social-GAN loader convention), and [`displacement::future_rel`] for the target part.
//! - [`draws::Draws`]: the source of a model's random tensors, [`draws::DeviceDraws`] on the
//!   device RNG (Graph-TERN and GroupNet add their own test streams).
//! - [`pos_encoding`]: the sinusoidal positional table of AutoBot and GroupNet.
//! - [`linear::linear_rows`]: a `Linear` on the 2-D token view of a higher-rank input (much
//!   faster backward in Burn 0.22; AutoBot, GroupNet).
//! - [`conv::ConvPlan`]: a stride-1 convolution as gather + one matmul over the positions +
//!   gather, with any index maps (Graph-TERN's per-window replicate padding; its B step takes
//!   0.67–0.74× the time it took with Flex's conv).
//!
//! Keep additions small and documented; a helper that only one port uses belongs in that port.

pub mod conv;
pub mod displacement;
pub mod draws;
pub mod graph;
pub mod linear;
pub mod pos_encoding;
pub mod safetensors;
