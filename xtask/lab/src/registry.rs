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
    /// Options of a model's own protocol (`--protocol-option KEY=VALUE`, e.g. Graph-TERN's
    /// aaai sampler: `rounds`, `prune`), in the order given. A protocol reads the ones it
    /// declares ([`EvalRequest::only_own_protocol`]) and refuses any other.
    pub options: Vec<(String, String)>,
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
            options: vec![],
        }
    }
}

impl EvalRequest {
    /// Errors when a protocol option was given that `protocol` does not declare in `known`
    /// (no option is silently ignored).
    pub fn only_options(&self, model: &str, protocol: &str, known: &[&str]) -> Result<()> {
        if let Some((k, _)) = self
            .options
            .iter()
            .find(|(k, _)| !known.contains(&k.as_str()))
        {
            if known.is_empty() {
                bail!("--protocol-option {k}: {model}'s {protocol} protocol takes no options");
            }
            bail!(
                "--protocol-option {k}: {model}'s {protocol} protocol takes {}",
                known.join(", ")
            );
        }
        Ok(())
    }

    /// The value of protocol option `key` (the last one given), parsed; an error names the
    /// option and the value.
    pub fn option<T: std::str::FromStr>(&self, key: &str) -> Result<Option<T>>
    where
        T::Err: std::fmt::Display,
    {
        match self.options.iter().rev().find(|(k, _)| k == key) {
            None => Ok(None),
            Some((_, v)) => v
                .parse()
                .map(Some)
                .map_err(|e| anyhow::anyhow!("--protocol-option {key}={v}: {e}")),
        }
    }

    /// Errors when a flag of the generic protocol was given to a model's own protocol, which
    /// fixes these itself, or an option the protocol does not declare in `options` (no flag
    /// is silently ignored).
    pub fn only_own_protocol(
        &self,
        model: &str,
        protocol: &str,
        repeats: bool,
        options: &[&str],
    ) -> Result<()> {
        self.only_options(model, protocol, options)?;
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
    /// How TrajNet++ scenes are prepared for it when a config leaves `prep` out: the raw
    /// scenes, or AutoBots' preparation (the paper's AutoBot).
    const TRAJNET_PREP: crate::datasource::TrajnetPrep = crate::datasource::TrajnetPrep::Raw;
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

struct TrajnetPrepOf;

impl ModelVisitor for TrajnetPrepOf {
    type Output = crate::datasource::TrajnetPrep;
    fn visit<M: Model>(self, _spec: &M::Spec) -> Self::Output {
        M::TRAJNET_PREP
    }
}

/// Reads `Predictor::loss_reduction` (`.0`) and `Predictor::splits_loss` (`.1`) off a
/// predictor built on the CPU for ETH-UCY's window (both are properties of the model, not of
/// its data).
struct LossShape;

impl ModelVisitor for LossShape {
    type Output = Result<(bool, bool)>;
    fn visit<M: Model>(self, spec: &M::Spec) -> Result<(bool, bool)> {
        let shape = DataShape {
            t_obs: 8,
            t_pred: 12,
        };
        let p = M::build(spec, shape, &Device::flex())?;
        Ok((
            p.loss_reduction() == sswnp::LossReduction::SumOverScenes,
            p.splits_loss(),
        ))
    }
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
    req.only_options("this model", "iid", &[])?;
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
    /// Whether the model's loss is a sum over scenes (`LossReduction::SumOverScenes`, what its
    /// predictor's `loss_reduction` says): then a step's scenes may be split into batches whose
    /// gradients are summed without changing the step (`reproduce --passes`).
    fn sums_over_scenes(&self) -> Result<bool> {
        Ok(self.visit(LossShape)?.0)
    }
    /// Whether a batch's two halves can be back-propagated at once with the batch's gradients
    /// (`concurrent_halves`): its loss sums over scenes, or is written as sums over scenes
    /// (`Predictor::splits_loss`).
    fn splits_in_halves(&self) -> Result<bool> {
        let (sums, splits) = self.visit(LossShape)?;
        Ok(sums || splits)
    }
    /// See [`Model::TRAJNET_PREP`].
    fn trajnet_prep(&self) -> crate::datasource::TrajnetPrep {
        self.visit(TrajnetPrepOf)
    }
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

    /// The registry reads the summed losses off the predictors: Graph-TERN's (a sum of
    /// per-window losses, as its original's single-window steps) and no other.
    #[test]
    fn sums_over_scenes_is_the_predictors_loss_reduction() {
        let sums: Vec<(&str, bool)> = ModelSpec::names()
            .into_iter()
            .map(|n| {
                (
                    n,
                    ModelSpec::by_name(n).unwrap().sums_over_scenes().unwrap(),
                )
            })
            .collect();
        for (n, s) in &sums {
            assert_eq!(*s, *n == "graph-tern", "{sums:?}");
        }
    }

    /// Halves at once are exact for Graph-TERN's summed loss and GroupNet's loss written as
    /// sums (its KL clamped after the batch mean), and for no other model.
    #[test]
    fn halves_split_the_summed_and_the_joined_losses_only() {
        for n in ModelSpec::names() {
            let split = ModelSpec::by_name(n).unwrap().splits_in_halves().unwrap();
            assert_eq!(split, matches!(n, "graph-tern" | "groupnet"), "{n}");
        }
    }

    #[test]
    fn protocol_options_reach_only_the_protocols_that_declare_them() {
        let plain = EvalRequest::default();
        assert!(
            plain
                .only_own_protocol("ssagcn", "standard", false, &[])
                .is_ok()
        );
        let req = EvalRequest {
            options: vec![("prune".into(), "0".into()), ("rounds".into(), "x".into())],
            ..Default::default()
        };
        assert!(
            req.only_own_protocol("graph-tern", "aaai", true, &["rounds", "prune"])
                .is_ok()
        );
        assert_eq!(req.option::<usize>("prune").unwrap(), Some(0));
        assert_eq!(req.option::<usize>("missing").unwrap(), None);
        let bad = req.option::<usize>("rounds").unwrap_err().to_string();
        assert!(bad.contains("--protocol-option rounds=x"), "{bad}");
        let msg = req
            .only_own_protocol("graph-tern", "iid", true, &[])
            .unwrap_err();
        assert!(msg.to_string().contains("--protocol-option prune"), "{msg}");
        assert!(msg.to_string().contains("takes no options"), "{msg}");
        let msg = req.only_options("m", "p", &["rounds"]).unwrap_err();
        assert!(msg.to_string().contains("takes rounds"), "{msg}");
        // The core's i.i.d. protocol declares none.
        let d = Device::flex();
        let gru = sswnp_baselines::gru::GruPredictorConfig::new().init(&d);
        let model = sswnp::SswnpConfig::baseline().init(gru, 8, &d).unwrap();
        let msg = generic_evaluate(&model, &[], &req, &d).unwrap_err();
        assert!(
            msg.to_string().contains("iid protocol takes no options"),
            "{msg}"
        );
    }
}
