//! GroupNet (`baselines/src/groupnet/`): NBA, the `test_nba.py` protocol (ball included,
//! per-agent min over 20 samples, the "1.0 s"/"3.0 s" horizons averaged from two steps).

use std::path::Path;

use anyhow::{Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::train::TrainingConfig;
use sswnp::{Scene, Sswnp};
use sswnp_baselines::groupnet::{self, DecoderAnchor, GroupNet, GroupNetConfig};

use sswnp_lab::registry::{DataShape, EvalRequest, Model};
use sswnp_lab::report::{EvalJson, HorizonJson};

/// Settings of GroupNet in an experiment config (the rest is the original's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroupNetSpec {
    /// SSWNP only: where the noisy view's decoder is anchored (`Noisy`: the noisy last
    /// observed position, the literal reading; `Clean`: the clean one).
    pub noisy_anchor: DecoderAnchor,
}

impl Default for GroupNetSpec {
    fn default() -> Self {
        Self {
            noisy_anchor: DecoderAnchor::Noisy,
        }
    }
}

/// Registry entry.
pub struct GroupNetModel;

impl Model for GroupNetModel {
    type P = GroupNet;
    type Spec = GroupNetSpec;
    const NAME: &'static str = "groupnet";

    fn build(spec: &GroupNetSpec, shape: DataShape, device: &Device) -> Result<GroupNet> {
        Ok(GroupNetConfig::new()
            .with_past_len(shape.t_obs)
            .with_future_len(shape.t_pred)
            .with_noisy_anchor(spec.noisy_anchor)
            .init(device))
    }

    /// `train_hyper_nba.py`: Adam 1e-4, StepLR ×0.5 every 10 epochs, 100 epochs, batches of 32.
    fn original_training(_spec: &GroupNetSpec) -> TrainingConfig {
        groupnet::training_config(groupnet::train::SEED, 0)
    }

    /// `test-nba` (the only protocol): minADE/minFDE at 4.0 s as the headline numbers, the
    /// four reported horizons as labelled extra horizons.
    fn evaluate(
        model: &Sswnp<GroupNet>,
        scenes: &[Scene],
        req: &EvalRequest,
        device: &Device,
    ) -> Result<EvalJson> {
        match req.protocol.as_deref().unwrap_or("test-nba") {
            "test-nba" | "test_nba" => {}
            other => bail!("unknown GroupNet protocol `{other}`; expected test-nba"),
        }
        req.only_own_protocol(Self::NAME, "test-nba", false, &[])?;
        let r = groupnet::evaluate(&model.predictor, scenes, req.k, req.seed, device)?;
        let horizons = groupnet::eval::HORIZON_STEPS
            .iter()
            .zip(r.horizons_s)
            .enumerate()
            .map(|(i, (steps, s))| HorizonJson {
                steps: *steps.last().unwrap_or(&0),
                label: Some(format!("{s:.1} s")),
                min_ade: r.ade[i],
                min_fde: r.fde[i],
            })
            .collect();
        Ok(EvalJson {
            model: String::new(),
            dataset: String::new(),
            split: String::new(),
            protocol: "test-nba (ball included, 1.0/3.0 s averaged from two steps)".into(),
            k: req.k,
            min_reduction: sswnp::metrics::MinReduction::PerAgent.to_string(),
            min_ade: r.ade[3],
            min_fde: r.fde[3],
            windows: r.scenes,
            agents: r.agents,
            seed: req.seed,
            test_noise: 0.0,
            collisions: None,
            horizons,
        })
    }

    /// A state dict of the original (`model_dict` of a GroupNet `.p` checkpoint) saved as
    /// `.safetensors` with the original's parameter names; the model has the default settings.
    fn load_official(spec: &GroupNetSpec, path: &Path, device: &Device) -> Result<GroupNet> {
        if path.extension().and_then(|e| e.to_str()) != Some("safetensors") {
            bail!(
                "{}: GroupNet weights are read from .safetensors (convert the .p checkpoint's model_dict)",
                path.display()
            );
        }
        let model = GroupNetConfig::new()
            .with_noisy_anchor(spec.noisy_anchor)
            .init(device);
        let dict = groupnet::read_safetensors(path)?;
        Ok(groupnet::load_state_dict(model, &dict)?)
    }
}
