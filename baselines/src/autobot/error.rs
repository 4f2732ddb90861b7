//! Errors of the AutoBot port.

use std::path::PathBuf;

/// An AutoBot setting, weight file or scene set that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum AutobotError {
    /// A configuration value is out of range.
    #[error("autobot config: {0}")]
    Config(String),
    /// A weight file could not be read or does not fit the model.
    #[error("{path}: {message}")]
    Weights {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// Scenes that the model cannot take (horizons, agent count).
    #[error("autobot scenes: {0}")]
    Scenes(String),
}
