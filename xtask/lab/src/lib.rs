//! The sswnp experiment layer as a library: experiment configs, run directories (train,
//! resume, eval, `summary.json`), `sweep`, `reproduce` with its paper tables, `plot`, `viz`,
//! `status`, `weights`, and the command line over them ([`cli`]), for whatever models a binary
//! registers with [`models!`].
//!
//! `cargo xtask` is this library with the repository's own models; a model written elsewhere
//! gets the same commands from a binary of a few lines (`examples/outside-model/`):
//!
//! ```ignore
//! sswnp_lab::models! {
//!     pub enum Models { Mlp => MlpModel }
//! }
//! fn main() -> anyhow::Result<()> {
//!     sswnp_lab::cli::main::<Models>()
//! }
//! ```

// The registry macro's derives name serde through `sswnp_lab::serde`, in this crate as in its
// users.
extern crate self as sswnp_lab;

pub use serde;

pub mod cli;
pub mod data_command;
pub mod datasource;
pub mod device;
pub mod experiment;
pub mod paper;
pub mod plot;
pub mod progress;
pub mod registry;
pub mod report;
pub mod reproduce;
pub mod run;
pub mod status;
pub mod sweep;
pub mod viz;
pub mod weights;

/// This repository's models (`xtask/src/models/`), for the library's own tests.
#[cfg(test)]
#[path = "../../src/models/mod.rs"]
pub(crate) mod testing;

/// Flex's RNG is one per process and evaluation seeds it per batch: a test that trains or
/// evaluates holds this lock, so that another test running in parallel cannot take numbers
/// between a seed and its draws (two evaluations of one model then agree exactly).
#[cfg(test)]
pub(crate) fn device_rng_lock() -> std::sync::MutexGuard<'static, ()> {
    static RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
    RNG.lock().unwrap_or_else(|e| e.into_inner())
}
