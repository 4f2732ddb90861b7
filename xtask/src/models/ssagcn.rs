//! SSAGCN (`baselines/src/ssagcn/`): ETH-UCY, the standard best-of-20 protocol, official weights.

use std::path::Path;

use anyhow::{Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::train::TrainingConfig;
use sswnp::{Scene, Sswnp};
use sswnp_baselines::ssagcn::{self, Ssagcn, SsagcnConfig, SsagcnTrainingConfig};

use sswnp_lab::registry::{DataShape, EvalRequest, Model};
use sswnp_lab::report::EvalJson;

/// Settings of SSAGCN in an experiment config (the rest is the original's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SsagcnSpec {
    /// Reproduce the original's 63/64 batch-loss quirk (see `ssagcn::train`).
    pub batch_quirk: bool,
    /// NLL numerics: `LogSpace` (default) or the original's `Density` form.
    pub nll: ssagcn::NllForm,
}

impl Default for SsagcnSpec {
    fn default() -> Self {
        Self {
            batch_quirk: true,
            nll: ssagcn::NllForm::LogSpace,
        }
    }
}

fn training(spec: &SsagcnSpec) -> SsagcnTrainingConfig {
    SsagcnTrainingConfig::new().with_batch_quirk(spec.batch_quirk)
}

/// Registry entry.
pub struct SsagcnModel;

impl Model for SsagcnModel {
    type P = Ssagcn;
    type Spec = SsagcnSpec;
    const NAME: &'static str = "ssagcn";

    fn build(spec: &SsagcnSpec, shape: DataShape, device: &Device) -> Result<Ssagcn> {
        Ok(SsagcnConfig::new()
            .with_obs_len(shape.t_obs)
            .with_pred_len(shape.t_pred)
            .with_batch_quirk(training(spec).model_batch_quirk())
            .with_nll(spec.nll)
            .init(device)?)
    }

    /// `train.sh`: plain SGD at 0.01, batches of 64 in file order, StepLR ×0.2 every 150
    /// epochs, 500 epochs, lowest validation loss kept.
    fn original_training(spec: &SsagcnSpec) -> TrainingConfig {
        training(spec).core(0)
    }

    /// `standard` (relative samples integrated to absolute, best-of-K ADE, FDE of that sample)
    /// or `literal` (`test.py` as written).
    fn evaluate(
        model: &Sswnp<Ssagcn>,
        scenes: &[Scene],
        req: &EvalRequest,
        device: &Device,
    ) -> Result<EvalJson> {
        let protocol = match req.protocol.as_deref().unwrap_or("standard") {
            "standard" => ssagcn::EvalProtocol::Standard,
            "literal" | "test-py" => ssagcn::EvalProtocol::TestPyLiteral,
            other => bail!("unknown SSAGCN protocol `{other}`; expected standard or literal"),
        };
        req.only_own_protocol(Self::NAME, protocol.label(), false, &[])?;
        device.seed(req.seed);
        let r = ssagcn::evaluate(&model.predictor, scenes, protocol, req.k, 64, None, device)?;
        Ok(EvalJson {
            model: String::new(),
            dataset: String::new(),
            split: String::new(),
            protocol: protocol.label().into(),
            k: req.k,
            min_reduction: sswnp::metrics::MinReduction::PerAgentBestAde.to_string(),
            min_ade: r.ade,
            min_fde: r.fde,
            windows: r.windows,
            agents: r.pedestrians,
            seed: req.seed,
            test_noise: 0.0,
            collisions: None,
            horizons: vec![],
        })
    }

    fn load_official(_spec: &SsagcnSpec, path: &Path, device: &Device) -> Result<Ssagcn> {
        Ok(ssagcn::load_official(path, device)?)
    }
}
