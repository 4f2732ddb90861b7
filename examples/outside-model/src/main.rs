//! A trajectory predictor written outside sswnp, given every sswnp command (train, eval,
//! sweep, reproduce, viz, status, …) by the few lines at the bottom of this file.
//!
//! ```text
//! cargo run -p outside-model -- train --config examples/outside-model/configs/mlp-sswnp.ron
//! ```

mod mlp;

use mlp::{Mlp, MlpConfig};
use sswnp::burn::prelude::*;
use sswnp::train::TrainingConfig;
use sswnp_lab::registry::{DataShape, Model};

/// The MLP's settings in a config: `model: Mlp((hidden: 64))`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpSpec {
    pub hidden: usize,
}

impl Default for MlpSpec {
    fn default() -> Self {
        Self { hidden: 64 }
    }
}

/// The registry entry: how a config's `Mlp((…))` becomes a predictor.
pub struct MlpModel;

impl Model for MlpModel {
    type P = Mlp;
    type Spec = MlpSpec;
    const NAME: &'static str = "mlp";
    fn build(spec: &MlpSpec, shape: DataShape, device: &Device) -> anyhow::Result<Mlp> {
        Ok(MlpConfig::new(shape.t_obs, shape.t_pred, spec.hidden).init(device))
    }
    fn original_training(_spec: &MlpSpec) -> TrainingConfig {
        TrainingConfig::default() // Adam 1e-3, batches of 32, 20 epochs
    }
}

sswnp_lab::models! {
    /// The models of this binary.
    pub enum Models {
        Mlp => MlpModel,
    }
}

fn main() -> anyhow::Result<()> {
    sswnp_lab::cli::main::<Models>()
}
