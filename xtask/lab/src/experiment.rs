//! Experiment configs (`configs/**/*.ron`): model, data, SSWNP and training settings in one file.
//!
//! Unknown keys and bad values are errors that name the file, the line and the field. A config
//! that leaves out `training` gets the model's original schedule; the resolved experiment (what
//! actually ran) is written into the run directory as `config.ron`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use sswnp::noise::HeadActivation;
use sswnp::train::TrainingConfig;
use sswnp::{NoisyAnchor, SswnpConfig, ViewWeighting};

pub use crate::datasource::DataSpec;
use crate::registry::Registry;

/// One experiment, for a model of the registry `R`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound = "R: Registry")]
pub struct Experiment<R> {
    /// Run name; the default run directory is `runs/<name>`.
    pub name: String,
    /// The model and its settings.
    pub model: R,
    /// The data.
    pub data: DataSpec,
    /// SSWNP settings (`None`: train the plain baseline).
    #[serde(default)]
    pub sswnp: Option<SswnpSection>,
    /// Optimisation settings (`None`: the model's original schedule).
    #[serde(default)]
    pub training: Option<TrainingConfig>,
    /// The test evaluation at the end of `train` (default: the model's own protocol).
    #[serde(default)]
    pub eval: EvalSection,
}

/// Settings of the evaluation `train` runs on the test part (`None`: the model's default).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalSection {
    /// Samples per agent.
    pub k: Option<usize>,
    /// Protocol name (e.g. Graph-TERN `aaai` or `iid`).
    pub protocol: Option<String>,
    /// Whole-test repeats averaged.
    pub repeats: Option<usize>,
}

impl<R: Registry> Experiment<R> {
    /// The training settings that apply: the config's, else the model's original schedule.
    pub fn training(&self) -> TrainingConfig {
        self.training
            .clone()
            .unwrap_or_else(|| self.model.visit(Original))
    }

    /// The same experiment with `training` and the paper's ω/λ written out, so a run
    /// directory's `config.ron` keeps meaning the same run when a default changes.
    pub fn resolved(mut self) -> Result<Self> {
        self.training = Some(self.training());
        if let DataSpec::Trajnet(t) = &mut self.data {
            t.prep.get_or_insert_with(|| self.model.trajnet_prep());
        }
        let (dataset, split) = (self.data.dataset(), self.data.split());
        if let Some(s) = &mut self.sswnp {
            let paper = crate::paper::omega_lambda(dataset, &split);
            let missing = |field: &str| {
                anyhow::anyhow!(
                    "sswnp.{field}: not given, and the paper has no value for {dataset} {split}"
                )
            };
            s.omega = Some(
                s.omega
                    .or(paper.map(|p| p.omega))
                    .ok_or_else(|| missing("omega"))?,
            );
            s.lambda = Some(
                s.lambda
                    .or(paper.map(|p| p.lambda))
                    .ok_or_else(|| missing("lambda"))?,
            );
        }
        Ok(self)
    }

    /// The core's SSWNP config (the plain baseline when the section is absent).
    pub fn sswnp_config(&self) -> Result<SswnpConfig> {
        match &self.sswnp {
            None => Ok(SswnpConfig::baseline()),
            Some(_) => {
                let r = self.clone().resolved()?;
                Ok(r.sswnp.as_ref().expect("kept").to_config())
            }
        }
    }
}

struct Original;
impl crate::registry::ModelVisitor for Original {
    type Output = TrainingConfig;
    fn visit<M: crate::registry::Model>(self, spec: &M::Spec) -> TrainingConfig {
        M::original_training(spec)
    }
}

/// SSWNP settings as written in a config.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SswnpSection {
    /// ω (`None`: the paper's value for the data and split).
    pub omega: Option<f64>,
    /// λ (`None`: the paper's value for the data and split).
    pub lambda: Option<f64>,
    /// Spatial consistency.
    pub consistency: bool,
    /// Noise prediction.
    pub noise_prediction: bool,
    /// Noise head widths.
    pub head_hidden: Vec<usize>,
    /// Noise head activation.
    pub head_activation: HeadActivation,
    /// How the two views' `L_tp` are combined: `Sum` (the paper) or `Mean`.
    pub views: ViewWeighting,
    /// Where the noisy view is anchored: `Noisy` (the paper), `CleanLast` or `ShiftTarget`.
    pub anchor: NoisyAnchor,
}

impl Default for SswnpSection {
    /// The core's defaults ([`SswnpConfig`]), ω and λ left to the paper's for the split.
    fn default() -> Self {
        let c = SswnpConfig::new(0.0, 0.0);
        Self {
            omega: None,
            lambda: None,
            consistency: c.consistency,
            noise_prediction: c.noise_prediction,
            head_hidden: c.head_hidden,
            head_activation: c.head_activation,
            views: c.views,
            anchor: c.anchor,
        }
    }
}

impl SswnpSection {
    /// The core's config; ω/λ must have been resolved ([`Experiment::resolved`]).
    fn to_config(&self) -> SswnpConfig {
        SswnpConfig::new(self.omega.unwrap_or(0.0), self.lambda.unwrap_or(0.0))
            .with_consistency(self.consistency)
            .with_noise_prediction(self.noise_prediction)
            .with_head_hidden(self.head_hidden.clone())
            .with_head_activation(self.head_activation)
            .with_views(self.views)
            .with_anchor(self.anchor)
    }
}

/// Parses an experiment; errors name the file, the position and the field.
pub fn parse<R: Registry>(text: &str, origin: &str) -> Result<Experiment<R>> {
    // `Some(..)` may be left out around an optional section: `sswnp: (omega: 0.1)`.
    let opts =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let exp: Experiment<R> = opts
        .from_str(text)
        .map_err(|e| anyhow::anyhow!("{origin}:{e}"))?;
    if let Some(t) = &exp.training {
        t.validate()
            .with_context(|| format!("{origin}: invalid value"))?;
    }
    exp.sswnp_config()
        .with_context(|| format!("{origin}: invalid value"))?
        .validate()
        .with_context(|| format!("{origin}: invalid value"))?;
    exp.data
        .validate()
        .with_context(|| format!("{origin}: invalid value"))?;
    if exp.name.is_empty() || exp.name.contains(['/', '\\']) {
        bail!(
            "{origin}: name: must be a non-empty file name, got {:?}",
            exp.name
        );
    }
    Ok(exp)
}

/// Reads and parses an experiment file.
pub fn load<R: Registry>(path: &Path) -> Result<Experiment<R>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let text = utf8(&bytes, &path.display().to_string())?;
    parse(text, &path.display().to_string())
}

/// The text of a config file; a byte that is not UTF-8 is an error naming its line and column.
fn utf8<'a>(bytes: &'a [u8], origin: &str) -> Result<&'a str> {
    std::str::from_utf8(bytes).map_err(|e| {
        let good = &bytes[..e.valid_up_to()];
        let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = good.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let column = String::from_utf8_lossy(&good[line_start..]).chars().count() + 1;
        anyhow::anyhow!(
            "{origin}:{line}:{column}: the file is not UTF-8 text (byte {:#04x})",
            bytes[e.valid_up_to()]
        )
    })
}

/// Pretty RON of an experiment (what is written into the run directory).
pub fn to_ron<R: Registry>(exp: &Experiment<R>) -> String {
    ron::ser::to_string_pretty(exp, ron::ser::PrettyConfig::default())
        .expect("experiment serialises")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::ModelSpec;

    fn parse(text: &str, origin: &str) -> Result<Experiment<ModelSpec>> {
        super::parse(text, origin)
    }

    fn load(path: &Path) -> Result<Experiment<ModelSpec>> {
        super::load(path)
    }

    const MIN: &str = r#"(name: "t", model: Gru(()), data: Synthetic(()))"#;

    #[test]
    fn defaults_fill_missing_sections_and_round_trip() {
        let e = parse(MIN, "x.ron").unwrap();
        assert!(e.training.is_none());
        assert_eq!(e.training(), TrainingConfig::default());
        assert!(e.sswnp.is_none());
        assert_eq!(parse(&to_ron(&e), "y.ron").unwrap(), e);
        let r = e.clone().resolved().unwrap();
        assert_eq!(parse(&to_ron(&r), "z.ron").unwrap(), r);
    }

    #[test]
    fn a_missing_training_section_is_the_models_original_schedule() {
        let e = parse(
            r#"(name: "t", model: Ssagcn(()), data: EthUcy((split: "zara1")))"#,
            "x.ron",
        )
        .unwrap();
        let t = e.training();
        // SSAGCN's train.sh: SGD at 0.01, batches of 64, 500 epochs.
        assert_eq!((t.lr, t.batch_size, t.epochs), (0.01, 64, 500));
    }

    #[test]
    fn a_missing_omega_is_the_papers_for_the_split() {
        let e = parse(
            r#"(name: "t", model: Ssagcn(()), data: EthUcy((split: "hotel")), sswnp: (lambda: 0.5))"#,
            "x.ron",
        )
        .unwrap()
        .resolved()
        .unwrap();
        let s = e.sswnp.unwrap();
        assert_eq!((s.omega, s.lambda), (Some(0.001), Some(0.5)));
        let err = parse(
            r#"(name: "t", model: Gru(()), data: Synthetic(()), sswnp: ())"#,
            "x.ron",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("sswnp.omega"), "{err:#}");
    }

    #[test]
    fn unknown_keys_name_the_file_line_and_field() {
        let err = parse(
            "(\n  name: \"t\",\n  model: Gru((hiden: 3)),\n  data: Synthetic(()),\n)",
            "c.ron",
        )
        .unwrap_err();
        let msg = format!("{err:#}");
        assert!(msg.contains("c.ron:3") && msg.contains("hiden"), "{msg}");
        let err = parse(
            r#"(name: "t", model: Gru(()), data: Synthetic(()), training: Some((epoch: 3)))"#,
            "c.ron",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("epoch"), "{err:#}");
        let err = parse(
            r#"(name: "t", model: Gru(()), data: EthUcy((split: "eth", windows: 3)))"#,
            "c.ron",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("windows"), "{err:#}");
    }

    #[test]
    fn a_byte_that_is_not_utf8_names_the_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.ron");
        let mut bytes = b"(\n  name: \"t\",\n  model: Gru(()),\n  data: Synth".to_vec();
        bytes.push(0xff);
        bytes.extend_from_slice(b"etic(()))");
        std::fs::write(&path, bytes).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.contains("bad.ron:4:14:") && e.contains("not UTF-8") && e.contains("0xff"),
            "{e}"
        );
    }

    #[test]
    fn bad_values_name_the_field() {
        let err = parse(
            r#"(name: "t", model: Gru(()), data: Synthetic(()), sswnp: Some((omega: -1.0, lambda: 0.1)))"#,
            "c.ron",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("sswnp.omega"), "{err:#}");
        let err = parse(
            r#"(name: "t", model: Gru(()), data: Synthetic(()), training: Some((lr: 0.0)))"#,
            "c.ron",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("training.lr"), "{err:#}");
        let err = parse(
            r#"(name: "t", model: Gru(()), data: EthUcy((split: "mars")))"#,
            "c.ron",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("data.split"), "{err:#}");
    }

    #[test]
    fn trajnet_scenes_are_prepared_as_the_model_asks_unless_the_config_says() {
        let prep = |model: &str, prep: &str| {
            let text =
                format!(r#"(name: "t", model: {model}(()), data: Trajnet((group: "real"{prep})))"#);
            match parse(&text, "t.ron").unwrap().resolved().unwrap().data {
                DataSpec::Trajnet(t) => t.prep,
                _ => unreachable!(),
            }
        };
        use crate::datasource::TrajnetPrep::{Autobots, Raw};
        assert_eq!(prep("Autobot", ""), Some(Autobots));
        assert_eq!(prep("Gru", ""), Some(Raw));
        assert_eq!(prep("Gru", ", prep: Some(Autobots)"), Some(Autobots));
        // A run directory's config from before the field: resolved again, it is the same run.
        let old = parse(
            r#"(name: "t", model: Autobot(()), data: Trajnet((group: "real")))"#,
            "old.ron",
        )
        .unwrap();
        let new = old.clone().resolved().unwrap();
        assert_ne!(old, new);
        assert_eq!(old.resolved().unwrap(), new);
    }

    #[test]
    fn every_config_in_the_repository_parses() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        let mut n = 0;
        let mut stack = vec![root];
        while let Some(dir) = stack.pop() {
            for e in std::fs::read_dir(&dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "ron") {
                    load(&p).unwrap_or_else(|e| panic!("{e:#}"));
                    n += 1;
                }
            }
        }
        assert!(n >= 5, "only {n} configs found");
    }
}
