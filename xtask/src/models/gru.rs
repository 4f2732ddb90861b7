//! The reference GRU predictor (`baselines/src/gru/`): the implementers' example.

use anyhow::Result;
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::train::TrainingConfig;
use sswnp_baselines::gru::{GruPredictor, GruPredictorConfig};

use sswnp_lab::registry::{DataShape, Model};

/// Settings of the reference GRU predictor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GruSpec {
    /// GRU hidden size.
    pub hidden: usize,
    /// Decoder hidden width.
    pub decoder_hidden: usize,
}

impl Default for GruSpec {
    fn default() -> Self {
        Self {
            hidden: 64,
            decoder_hidden: 128,
        }
    }
}

/// Registry entry.
pub struct Gru;

impl Model for Gru {
    type P = GruPredictor;
    type Spec = GruSpec;
    const NAME: &'static str = "gru";

    fn build(spec: &GruSpec, shape: DataShape, device: &Device) -> Result<GruPredictor> {
        // The GRU reads any T_obs; its decoder emits the data's T_pred.
        Ok(GruPredictorConfig::new()
            .with_t_pred(shape.t_pred)
            .with_hidden(spec.hidden)
            .with_decoder_hidden(spec.decoder_hidden)
            .init(device))
    }

    /// Not a published model: Adam 1e-3, batch 32, 20 epochs, the core's defaults.
    fn original_training(_spec: &GruSpec) -> TrainingConfig {
        TrainingConfig::default()
    }
}
