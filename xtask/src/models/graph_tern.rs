//! Graph-TERN (`baselines/src/graph_tern/`): ETH-UCY, AAAI protocol, official weights.

use std::path::Path;

use anyhow::{Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::train::TrainingConfig;
use sswnp::{Scene, Sswnp};
use sswnp_baselines::graph_tern::{
    self, DecoderAnchor, GraphTern, GraphTernConfig, GraphTernTrainingConfig,
};

use sswnp_lab::registry::{DataShape, EvalRequest, Model};
use sswnp_lab::report::EvalJson;

/// Settings of Graph-TERN in an experiment config (the rest is the original's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraphTernSpec {
    /// Hidden channels of the ST-MRGCN (the original: 16).
    pub hidden: usize,
    /// Mixture components per control point (the original: 8).
    pub mixtures: usize,
    /// Anchoring of SSWNP's noisy view (`Clean` or `Noisy`, see `graph_tern::DecoderAnchor`).
    pub noisy_anchor: DecoderAnchor,
}

impl Default for GraphTernSpec {
    fn default() -> Self {
        let c = GraphTernConfig::new();
        Self {
            hidden: c.hidden,
            mixtures: c.mixtures,
            noisy_anchor: c.noisy_anchor,
        }
    }
}

fn config(spec: &GraphTernSpec, shape: DataShape) -> GraphTernConfig {
    GraphTernConfig::new()
        .with_obs_len(shape.t_obs)
        .with_pred_len(shape.t_pred)
        .with_hidden(spec.hidden)
        .with_mixtures(spec.mixtures)
        .with_noisy_anchor(spec.noisy_anchor)
}

/// Registry entry.
pub struct GraphTernModel;

impl Model for GraphTernModel {
    type P = GraphTern;
    type Spec = GraphTernSpec;
    const NAME: &'static str = "graph-tern";
    /// `test.py` averages 10 whole-test repeats.
    const REPEATS: usize = 10;

    fn build(spec: &GraphTernSpec, shape: DataShape, device: &Device) -> Result<GraphTern> {
        Ok(config(spec, shape).init(device))
    }

    /// `train.py`: 128 windows per plain-SGD step at 1e-4 on the window-summed loss, StepLR
    /// ×0.8 every 128 epochs, 512 epochs, lowest validation loss kept.
    fn original_training(_spec: &GraphTernSpec) -> TrainingConfig {
        GraphTernTrainingConfig::new().to_sswnp(0)
    }

    /// AAAI (the paper's: top-4 pruning, 20 rounds, most diverse round; `repeats` whole-test
    /// repeats averaged) or `iid`.
    fn evaluate(
        model: &Sswnp<GraphTern>,
        scenes: &[Scene],
        req: &EvalRequest,
        device: &Device,
    ) -> Result<EvalJson> {
        let protocol: graph_tern::Protocol = req.protocol.as_deref().unwrap_or("aaai").parse()?;
        // The aaai sampler's two knobs, to take it apart: rounds of K draws per pedestrian
        // (the most spread-out kept) and the lightest mixture components dropped.
        let options: &[&str] = match protocol {
            graph_tern::Protocol::Aaai => &["rounds", "prune"],
            _ => &[],
        };
        req.only_own_protocol(Self::NAME, &protocol.to_string(), true, options)?;
        let repeats = req.repeats.unwrap_or(Self::REPEATS);
        let mut cfg = graph_tern::EvalConfig::new(protocol)
            .with_k(req.k)
            .with_repeats(repeats)
            .with_seed(req.seed);
        let (rounds, prune) = (req.option("rounds")?, req.option("prune")?);
        cfg.rounds = rounds.unwrap_or(cfg.rounds);
        cfg.prune = prune.unwrap_or(cfg.prune);
        // A sampler other than the paper's is named in the table, so its numbers are not
        // mistaken for the protocol's.
        let variant =
            if protocol == graph_tern::Protocol::Aaai && (rounds.is_some() || prune.is_some()) {
                format!(" (rounds {}, prune {})", cfg.rounds, cfg.prune)
            } else {
                String::new()
            };
        let r = graph_tern::evaluate(&model.predictor, scenes, &cfg, device)?;
        Ok(EvalJson {
            model: String::new(),
            dataset: String::new(),
            split: String::new(),
            protocol: format!("{protocol}{variant}, {repeats} repeats"),
            k: req.k,
            min_reduction: sswnp::metrics::MinReduction::PerAgent.to_string(),
            min_ade: r.min_ade,
            min_fde: r.min_fde,
            windows: scenes.len(),
            agents: scenes.iter().map(|s| s.agents).sum(),
            seed: req.seed,
            test_noise: 0.0,
            collisions: None,
            horizons: vec![],
        })
    }

    fn load_official(spec: &GraphTernSpec, path: &Path, device: &Device) -> Result<GraphTern> {
        if *spec != GraphTernSpec::default() {
            bail!("the official Graph-TERN weights need the default settings");
        }
        let shape = DataShape {
            t_obs: 8,
            t_pred: 12,
        };
        Ok(graph_tern::load_checkpoint(
            config(spec, shape).init(device),
            path,
        )?)
    }
}
