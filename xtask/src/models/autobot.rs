//! AutoBot-Joint (`baselines/src/autobot/`): TrajNet++, scene-level best-of-6 (`evaluate.py`).

use std::path::Path;

use anyhow::{Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::train::TrainingConfig;
use sswnp::{Scene, Sswnp};
use sswnp_baselines::autobot::{self, Autobot, AutobotConfig, NoisyAnchor};

use sswnp_lab::registry::{DataShape, EvalRequest, Model};
use sswnp_lab::report::EvalJson;

/// Settings of AutoBot-Joint in an experiment config (the rest is the README's TrajNet++
/// command).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutobotSpec {
    /// What the SSWNP noisy view does with the ego's last observed point (`Keep` or
    /// `Reanchor`; the clean view is the original model either way).
    pub noisy_anchor: NoisyAnchor,
}

impl Default for AutobotSpec {
    fn default() -> Self {
        Self {
            noisy_anchor: NoisyAnchor::Reanchor,
        }
    }
}

/// Registry entry.
pub struct AutobotModel;

impl Model for AutobotModel {
    type P = Autobot;
    type Spec = AutobotSpec;
    const NAME: &'static str = "autobot";
    // The paper's TrajNet++ protocol: AutoBots' own scene preparation.
    const TRAJNET_PREP: sswnp_lab::datasource::TrajnetPrep =
        sswnp_lab::datasource::TrajnetPrep::Autobots;
    /// The c = 6 scene-level modes.
    const K: usize = 6;

    fn build(spec: &AutobotSpec, shape: DataShape, device: &Device) -> Result<Autobot> {
        Ok(AutobotConfig::new()
            .with_t_obs(shape.t_obs)
            .with_t_pred(shape.t_pred)
            .with_noisy_anchor(spec.noisy_anchor)
            .init(device)?)
    }

    /// `train.py` + README: Adam 7.5e-4 (ε 1e-4), MultiStepLR 10/20/30/40/50 ×0.5, 150
    /// epochs, batch 64, global-norm clip 5, seed 1.
    fn original_training(_spec: &AutobotSpec) -> TrainingConfig {
        autobot::training_config(autobot::train::SEED)
    }

    /// `scene` (the paper's: joint best-of-6, ADE and FDE minimised separately) or
    /// `marginal` (per agent present at the last observed step).
    fn evaluate(
        model: &Sswnp<Autobot>,
        scenes: &[Scene],
        req: &EvalRequest,
        device: &Device,
    ) -> Result<EvalJson> {
        let protocol = req.protocol.as_deref().unwrap_or("scene");
        if !matches!(protocol, "scene" | "marginal") {
            bail!("unknown AutoBot protocol `{protocol}`; expected scene or marginal");
        }
        req.only_own_protocol(Self::NAME, protocol, false, &[])?;
        let modes = model.predictor.settings().modes;
        if req.k != modes {
            bail!(
                "--k {}: AutoBot-Joint predicts its {modes} modes (use --k {modes})",
                req.k
            );
        }
        let m = autobot::evaluate(&model.predictor, scenes, 64, device)?;
        let (ade, fde, agents) = match protocol {
            "scene" => (m.scene_min_ade, m.scene_min_fde, m.scenes),
            _ => (m.marginal_min_ade, m.marginal_min_fde, m.marginal_agents),
        };
        Ok(EvalJson {
            model: String::new(),
            dataset: String::new(),
            split: String::new(),
            protocol: protocol.into(),
            k: modes,
            min_reduction: match protocol {
                "scene" => sswnp::metrics::MinReduction::Joint.to_string(),
                _ => sswnp::metrics::MinReduction::PerAgent.to_string(),
            },
            min_ade: ade,
            min_fde: fde,
            windows: m.scenes,
            agents,
            seed: req.seed,
            test_noise: 0.0,
            collisions: None,
            horizons: vec![],
        })
    }

    /// No official weights exist (AutoBots issue #14); a `state_dict` trained by the original
    /// code and exported as `.safetensors` (original tensor names) loads.
    fn load_official(spec: &AutobotSpec, path: &Path, device: &Device) -> Result<Autobot> {
        let mut model = Self::build(
            spec,
            DataShape {
                t_obs: 9,
                t_pred: 12,
            },
            device,
        )?;
        autobot::apply_original(&mut model, path)?;
        Ok(model)
    }
}
