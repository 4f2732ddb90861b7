//! The models a command line knows, behind one trait.
//!
//! Adding a model: implement [`Model`] for a unit type (its predictor, its settings in a
//! config, how it is built) and list it in the binary's [`models!`](crate::models) registry.
//! `train --config`, `eval` (run directories and official weights), `sweep`, `reproduce`,
//! `viz` and `status` then know it; nothing in the library matches on model names.

use std::fmt::Debug;
use std::path::Path;

use anyhow::{Result, bail};
use burn::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use sswnp::train::TrainingConfig;
use sswnp::{Predictor, Scene, Sswnp};

use crate::report::EvalJson;

/// What a model needs to know about its data to be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DataShape {
    /// Observed steps.
    pub t_obs: usize,
    /// Predicted steps.
    pub t_pred: usize,
}

/// How `eval` was asked to evaluate.
#[derive(Clone, Debug)]
pub struct EvalRequest {
    /// Samples per agent (0: the model's own [`Model::K`]).
    pub k: usize,
    /// Protocol name (`None`: the model's own default).
    pub protocol: Option<String>,
    /// Whole-test repeats (`None`: the model's own; only protocols that average repeats).
    pub repeats: Option<usize>,
    /// Sampling seed.
    pub seed: u64,
    /// Extra horizons in steps (the generic i.i.d. protocol only).
    pub horizons: Vec<usize>,
    /// Min reduction (the generic i.i.d. protocol only; `None`: per agent).
    pub reduction: Option<sswnp::metrics::MinReduction>,
    /// Graph-TERN's AAAI sampler: rounds drawn per pedestrian (`None`: the paper's 20).
    pub aaai_rounds: Option<usize>,
    /// Graph-TERN's AAAI sampler: lightest mixture components dropped (`None`: the paper's 4).
    pub aaai_prune: Option<usize>,
}

impl Default for EvalRequest {
    fn default() -> Self {
        Self {
            k: 0,
            protocol: None,
            repeats: None,
            seed: 0,
            horizons: vec![],
            reduction: None,
            aaai_rounds: None,
            aaai_prune: None,
        }
    }
}

impl EvalRequest {
    /// Errors when `--aaai-rounds` or `--aaai-prune` was given to anything but Graph-TERN's
    /// AAAI sampler, the one protocol they change.
    pub fn aaai_flags_only_for(&self, model: &str, protocol: &str) -> Result<()> {
        if (self.aaai_rounds.is_some() || self.aaai_prune.is_some())
            && !(model == "graph-tern" && protocol == "aaai")
        {
            bail!(
                "--aaai-rounds and --aaai-prune apply to graph-tern's aaai protocol only, not to {model}'s {protocol}"
            );
        }
        Ok(())
    }

    /// Errors when a flag of the generic protocol was given to a model's own protocol, which
    /// fixes these itself (no flag is silently ignored).
    pub fn only_own_protocol(&self, model: &str, protocol: &str, repeats: bool) -> Result<()> {
        self.aaai_flags_only_for(model, protocol)?;
        if self.reduction.is_some() || !self.horizons.is_empty() {
            bail!(
                "--min-reduction and --horizons apply to the generic iid protocol; {model}'s {protocol} protocol fixes its own reduction and horizon"
            );
        }
        if !repeats && self.repeats.is_some_and(|r| r != 1) {
            bail!("--repeats: {model}'s {protocol} protocol does not average repeats");
        }
        Ok(())
    }
}

/// One registered model.
pub trait Model: 'static {
    /// The predictor.
    type P: Predictor;
    /// Its settings in an experiment config (`model: Ssagcn((...))`).
    type Spec: Clone + Debug + PartialEq + Default + Serialize + DeserializeOwned;
    /// Name on the command line, in run directories and in tables.
    const NAME: &'static str;
    /// Samples per agent of the model's own evaluation (best-of-K).
    const K: usize = 20;
    /// Whole-test repeats of its own evaluation (models whose protocol averages repeats).
    const REPEATS: usize = 1;
    /// Whether the model's loss is a sum over scenes (`LossReduction::SumOverScenes`): then a
    /// step's scenes may be split into batches whose gradients are summed without changing the
    /// step (`reproduce --passes`).
    const SUMS_OVER_SCENES: bool = false;
    /// Builds the predictor for data of `shape`.
    fn build(spec: &Self::Spec, shape: DataShape, device: &Device) -> Result<Self::P>;
    /// The original's training schedule (optimiser, rate, schedule, batch, epochs).
    fn original_training(spec: &Self::Spec) -> TrainingConfig;
    /// Evaluates with the model's own protocol (the one its paper reports), or the one named
    /// in `req.protocol`.
    fn evaluate(
        model: &Sswnp<Self::P>,
        scenes: &[Scene],
        req: &EvalRequest,
        device: &Device,
    ) -> Result<EvalJson> {
        generic_evaluate(model, scenes, req, device)
    }
    /// Loads the original authors' weights, where they exist.
    fn load_official(_spec: &Self::Spec, path: &Path, _device: &Device) -> Result<Self::P> {
        bail!(
            "{}: no official weights are known for model `{}`",
            path.display(),
            Self::NAME
        )
    }
}

/// Generic code that runs for any registered model (see [`ModelSpec::visit`]).
pub trait ModelVisitor {
    /// What the visit returns.
    type Output;
    /// Runs for model `M` with its settings.
    fn visit<M: Model>(self, spec: &M::Spec) -> Self::Output;
}

/// The i.i.d. protocol of the core: `k` samples from `Predictor::decode`, best-of-k.
pub fn generic_evaluate<P: Predictor>(
    model: &Sswnp<P>,
    scenes: &[Scene],
    req: &EvalRequest,
    device: &Device,
) -> Result<EvalJson> {
    if let Some(p) = req.protocol.as_deref().filter(|p| *p != "iid") {
        bail!("unknown protocol `{p}` for this model; expected iid");
    }
    req.aaai_flags_only_for("this model", "iid")?;
    if req.repeats.is_some_and(|r| r != 1) {
        bail!("--repeats: the iid protocol does not average repeats");
    }
    let opts = sswnp::eval::EvalOptions {
        k: req.k,
        reduction: req.reduction.unwrap_or_default(),
        horizons: req.horizons.clone(),
        batch_size: 64,
        seed: req.seed,
        ..Default::default()
    };
    let r = sswnp::eval::evaluate::<P, std::io::Sink>(model, scenes, &opts, device, None)?;
    Ok(EvalJson::from_report(&r, "iid", &opts))
}

/// The set of models a command line knows: the enum [`models!`](crate::models) generates, one
/// variant per model holding its settings (`model: Ssagcn((...))` in a config).
pub trait Registry:
    Clone + Debug + PartialEq + Serialize + DeserializeOwned + Send + Sync + 'static
{
    /// Runs generic code for the model this spec names.
    fn visit<V: ModelVisitor>(&self, v: V) -> V::Output;
    /// The model's name (`graph-tern`).
    fn name(&self) -> &'static str;
    /// The default settings of the model called `name`.
    fn by_name(name: &str) -> Option<Self>;
    /// Names of all registered models.
    fn names() -> Vec<&'static str>;
    /// See [`Model::SUMS_OVER_SCENES`].
    fn sums_over_scenes(&self) -> bool;
    /// The model called `name`, or an error listing the registered ones.
    fn named(name: &str) -> Result<Self> {
        Self::by_name(name).ok_or_else(|| {
            anyhow::anyhow!(
                "unknown model `{name}`; expected one of {}",
                Self::names().join(", ")
            )
        })
    }
}

/// Declares a registry: an enum with one variant per [`Model`], implementing [`Registry`].
///
/// ```ignore
/// sswnp_lab::models! {
///     /// The models of my binary.
///     pub enum Models {
///         Mlp => my_crate::MlpModel,
///     }
/// }
/// fn main() -> anyhow::Result<()> {
///     sswnp_lab::cli::main::<Models>()
/// }
/// ```
///
/// A config then names the model by its variant: `model: Mlp((hidden: 64))`. The derives
/// reach serde through this crate (`sswnp_lab::serde`): depend on it under that name.
#[macro_export]
macro_rules! models {
    ($(#[$meta:meta])* $vis:vis enum $name:ident { $($variant:ident => $model:ty),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, $crate::serde::Serialize, $crate::serde::Deserialize)]
        #[serde(crate = "sswnp_lab::serde", deny_unknown_fields)]
        $vis enum $name {
            $(
                #[doc = concat!("`", stringify!($variant), "`: see `", stringify!($model), "`.")]
                $variant(<$model as $crate::registry::Model>::Spec),
            )*
        }

        impl $crate::registry::Registry for $name {
            fn visit<V: $crate::registry::ModelVisitor>(&self, v: V) -> V::Output {
                match self {
                    $(Self::$variant(s) => v.visit::<$model>(s),)*
                }
            }

            fn name(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => <$model as $crate::registry::Model>::NAME,)*
                }
            }

            fn by_name(name: &str) -> Option<Self> {
                $(
                    if name == <$model as $crate::registry::Model>::NAME {
                        return Some(Self::$variant(Default::default()));
                    }
                )*
                None
            }

            fn sums_over_scenes(&self) -> bool {
                match self {
                    $(Self::$variant(_) => <$model as $crate::registry::Model>::SUMS_OVER_SCENES,)*
                }
            }

            fn names() -> Vec<&'static str> {
                vec![$(<$model as $crate::registry::Model>::NAME),*]
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::ModelSpec;

    #[test]
    fn names_round_trip_and_are_unique() {
        let names = ModelSpec::names();
        for n in &names {
            assert_eq!(ModelSpec::by_name(n).unwrap().name(), *n);
        }
        let mut sorted = names.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len());
        assert!(ModelSpec::by_name("nope").is_none());
    }

    /// `SUMS_OVER_SCENES` says what the built predictor's `loss_reduction` says.
    #[test]
    fn sums_over_scenes_is_the_predictors_loss_reduction() {
        struct Check;
        impl ModelVisitor for Check {
            type Output = Option<(bool, bool)>;
            fn visit<M: Model>(self, spec: &M::Spec) -> Self::Output {
                let shape = DataShape {
                    t_obs: 8,
                    t_pred: 12,
                };
                let p = M::build(spec, shape, &Device::flex()).ok()?;
                let sums = p.loss_reduction() == sswnp::LossReduction::SumOverScenes;
                Some((M::SUMS_OVER_SCENES, sums))
            }
        }
        let mut built = Vec::new();
        for n in ModelSpec::names() {
            if let Some((declared, actual)) = ModelSpec::by_name(n).unwrap().visit(Check) {
                assert_eq!(declared, actual, "{n}");
                built.push((n, actual));
            }
        }
        assert!(built.contains(&("graph-tern", true)), "{built:?}");
        assert!(built.contains(&("gru", false)), "{built:?}");
    }

    #[test]
    fn aaai_sampler_flags_are_refused_outside_graph_terns_aaai_protocol() {
        let plain = EvalRequest::default();
        assert!(plain.aaai_flags_only_for("ssagcn", "standard").is_ok());
        let rounds = EvalRequest {
            aaai_rounds: Some(1),
            ..Default::default()
        };
        let prune = EvalRequest {
            aaai_prune: Some(0),
            ..Default::default()
        };
        for req in [&rounds, &prune] {
            assert!(req.aaai_flags_only_for("graph-tern", "aaai").is_ok());
            let msg = req
                .only_own_protocol("graph-tern", "iid", true)
                .unwrap_err();
            assert!(msg.to_string().contains("--aaai-rounds"), "{msg}");
            assert!(req.only_own_protocol("autobot", "scene", false).is_err());
            assert!(req.aaai_flags_only_for("this model", "iid").is_err());
        }
    }
}
