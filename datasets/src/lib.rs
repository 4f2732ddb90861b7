//! Dataset adapters: ETH-UCY, NBA SportVU and TrajNet++ as [`sswnp::Scene`]s.
//!
//! Each adapter reads the files of one benchmark from the data directory ([`data_dir`]; the
//! expected tree is drawn in `DATASETS.md` at the repository root), validates every line, and
//! produces `Vec<Scene>` with the protocol of the papers that define it:
//!
//! | module | data | steps (obs + pred) | dt | unit |
//! |---|---|---|---|---|
//! | [`eth_ucy`] | Social-GAN leave-one-scene-out splits | 8 + 12 | 0.4 s | m |
//! | [`nba`] | GroupNet arrays; SocialVAE rebound scenes | 5 + 10; 8 + 12 | 0.4 s; 0.48 s | GroupNet m |
//! | [`trajnet`] | TrajNet++ `.ndjson` scenes with a primary agent | 9 + 12 | 1/fps | m |
//!
//! Bad input is an error that names the file and line (or npy header field); nothing is skipped
//! silently, and whatever a protocol drops on purpose is counted in a report ([`stats`]).
//! [`verify`] checks files against the committed checksums, [`fetch`] downloads them, and
//! [`fetch::ensure_dataset`] does so on first use. Batching and the epoch order are the core's
//! (`sswnp::SceneBatcher`, `sswnp::train::EpochLoader`).
//!
//! Invariant: no adapter uses a value from after `t_obs` to build a scene's past (a property
//! test checks it); where an upstream preparation does (AutoBots' neighbour ranking), the faithful
//! variant is an explicit option.
#![warn(missing_docs)]

pub mod data_dir;
pub mod error;
pub mod eth_ucy;
pub mod fetch;
pub mod nba;
pub mod stats;
pub mod synthetic;
pub mod trajnet;
pub mod verify;

mod recording;
mod text_rows;

pub use data_dir::{DATA_DIR_ENV, DEFAULT_DATA_DIR, DatasetId, resolve_data_dir};
pub use error::{DataError, LineError, Result};
pub use fetch::{Ensured, ensure_dataset};
pub use stats::StatsRow;
