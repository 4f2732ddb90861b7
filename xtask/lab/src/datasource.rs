//! The data section of an experiment: which benchmark, which split, how many windows; and
//! loading it into train / validation / test scenes.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use sswnp::Scene;
use sswnp_datasets::DatasetId;
use sswnp_datasets::eth_ucy::{EthSplit, EthUcyConfig, Part, load_part};
use sswnp_datasets::nba::{NbaConfig, NbaPart, NbaUnits, load_groupnet, load_socialvae};
use sswnp_datasets::synthetic::{SyntheticConfig, generate};
use sswnp_datasets::trajnet::{AutobotsPrep, TrajnetConfig};

use crate::registry::DataShape;

/// Where the scenes come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum DataSpec {
    /// Scenes generated in code (no files needed).
    Synthetic(SyntheticSpec),
    /// ETH-UCY, one leave-one-scene-out split (Social-GAN windowing: 8 observed, 12 predicted).
    EthUcy(EthUcySpec),
    /// NBA SportVU: GroupNet's arrays, or the SocialVAE rebound scenes as a stand-in.
    Nba(NbaSpec),
    /// TrajNet++ with the AutoBots preparation.
    Trajnet(TrajnetSpec),
}

/// At most this many windows per part, evenly spaced (for quick runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowCap {
    /// Training windows.
    pub train: usize,
    /// Validation windows.
    pub valid: usize,
    /// Test windows.
    pub test: usize,
}

impl WindowCap {
    /// The cap of a `--max-windows TRAIN,VALID,TEST` flag.
    pub fn from_flag(counts: &[usize]) -> Result<Self> {
        if counts.len() != 3 || counts.contains(&0) {
            bail!("--max-windows: give TRAIN,VALID,TEST, three positive counts (e.g. 256,64,64)");
        }
        Ok(Self {
            train: counts[0],
            valid: counts[1],
            test: counts[2],
        })
    }
}

/// Synthetic data sizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SyntheticSpec {
    /// Training scenes.
    pub train: usize,
    /// Validation scenes.
    pub valid: usize,
    /// Test scenes.
    pub test: usize,
    /// Most agents per scene.
    pub max_agents: usize,
    /// Generator seed (train, valid and test use seed, seed+1, seed+2).
    pub seed: u64,
}

impl Default for SyntheticSpec {
    fn default() -> Self {
        Self {
            train: 512,
            valid: 128,
            test: 128,
            max_agents: 4,
            seed: 1,
        }
    }
}

/// One ETH-UCY split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EthUcySpec {
    /// `eth`, `hotel`, `univ`, `zara1` or `zara2` (the recording left out for testing).
    pub split: String,
    /// Window cap per part (`None`: all windows).
    #[serde(default)]
    pub max_windows: Option<WindowCap>,
}

/// Which NBA files.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum NbaSource {
    /// GroupNet's arrays if present (full, else the 10+10 subset), else SocialVAE.
    #[default]
    Auto,
    /// GroupNet's `train.npy`/`test.npy` (what the paper used).
    Groupnet,
    /// SocialVAE's rebound scenes (real games, other preprocessing; not comparable).
    Socialvae,
}

/// NBA SportVU.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NbaSpec {
    /// Which files.
    pub source: NbaSource,
    /// Fraction of the training scenes held out as validation: the last block in file order,
    /// so no window is shared with training. GroupNet has no validation set of its own.
    pub valid_fraction: f64,
    /// Window cap per part.
    pub max_windows: Option<WindowCap>,
}

/// What a table says about the NBA stand-in data.
pub const NBA_STANDIN: &str = "the SocialVAE rebound scenes as a stand-in (GroupNet's `train.npy`/`test.npy` are absent): real SportVU games but another preprocessing, resampled to GroupNet's 5 + 10 steps at 0.4 s, 11-agent windows with stride one frame, players by id, 10 % of the training scenes held out as validation; NOT comparable with the paper";
/// What a table says about GroupNet's arrays.
pub const NBA_GROUPNET: &str = "GroupNet's `train.npy`/`test.npy` (what the paper used: train[:32500], test[:12500]), the last 10 % of the training scenes held out as validation (the original has none)";

impl NbaSpec {
    /// Whether these settings read GroupNet's arrays in `data_dir` (else the SocialVAE
    /// stand-in). `Auto` takes the full arrays when present; the 10 + 10 subset is for parity
    /// tests, too small to train on.
    pub fn uses_groupnet(&self, data_dir: &Path) -> bool {
        match self.source {
            NbaSource::Groupnet => true,
            NbaSource::Socialvae => false,
            NbaSource::Auto => sswnp_datasets::nba::GroupnetFiles::find(data_dir)
                .is_some_and(|g| g.label == "groupnet"),
        }
    }

    /// [`NBA_GROUPNET`] or [`NBA_STANDIN`] for `data_dir`.
    pub fn describe(&self, data_dir: &Path) -> &'static str {
        if self.uses_groupnet(data_dir) {
            NBA_GROUPNET
        } else {
            NBA_STANDIN
        }
    }
}

impl Default for NbaSpec {
    fn default() -> Self {
        Self {
            source: NbaSource::Auto,
            valid_fraction: 0.1,
            max_windows: None,
        }
    }
}

/// TrajNet++ files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajnetSpec {
    /// `synth` (AutoBots' `orca_synth.ndjson`, the paper's) or `real` (the DATA_BLOCK files).
    pub group: String,
    /// Fraction of each training file's scenes, the last block in file order, held out as the
    /// test part (TrajNet++'s own test futures are not public). AutoBots' validation part is the
    /// first 10 % of each file.
    pub test_fraction: f64,
    /// Window cap per part.
    pub max_windows: Option<WindowCap>,
    /// How the scenes are prepared (`None`: the model's own,
    /// [`Model::TRAJNET_PREP`](crate::registry::Model::TRAJNET_PREP), written out when the
    /// experiment is resolved; a run directory's config written before this field existed
    /// meant `Autobots`, the one preparation there was).
    pub prep: Option<TrajnetPrep>,
}

/// How TrajNet++ scenes are prepared for a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrajnetPrep {
    /// AutoBots': centred on the primary agent's last observed point and rotated to its
    /// heading, the closest agents kept and padded to a fixed count (the paper's AutoBot).
    Autobots,
    /// As the files give them: absolute positions, every agent of the scene.
    Raw,
}

impl TrajnetSpec {
    /// What a table says about these files.
    pub fn describe(&self) -> String {
        let held_out = format!(
            "per file the first 10 % of scenes are validation (as AutoBots) and the last {:.0} % the test part (TrajNet++'s test futures are not public): contiguous blocks, so no scene is in two parts, but the scenes at a block's edge share frames with the neighbouring training scene (TrajNet++ scenes of one recording overlap in time)",
            100.0 * self.test_fraction
        );
        let held_out = match self.prep.unwrap_or(TrajnetPrep::Autobots) {
            TrajnetPrep::Autobots => format!("AutoBots' scene preparation; {held_out}"),
            TrajnetPrep::Raw => {
                format!("the scenes unprepared (absolute positions, every agent); {held_out}")
            }
        };
        if self.group == "synth" {
            format!("AutoBots' TrajNet++ `orca_synth.ndjson` (the paper's data); {held_out}")
        } else {
            format!(
                "the real TrajNet++ training files (`trajnetpp/DATA_BLOCK`, group `{}`) as a stand-in for AutoBots' `orca_synth.ndjson` (absent here); {held_out}; NOT comparable with the paper",
                self.group
            )
        }
    }
}

impl Default for TrajnetSpec {
    fn default() -> Self {
        Self {
            group: "synth".into(),
            test_fraction: 0.1,
            max_windows: None,
            prep: None,
        }
    }
}

impl DataSpec {
    /// Dataset name used in reports and in the paper tables (`eth-ucy`, `nba`, ...).
    pub fn dataset(&self) -> &'static str {
        match self {
            Self::Synthetic(_) => "synthetic",
            Self::EthUcy(_) => "eth-ucy",
            Self::Nba(_) => "nba",
            Self::Trajnet(_) => "trajnet",
        }
    }

    /// The split name (ETH-UCY), else the dataset's own name.
    pub fn split(&self) -> String {
        match self {
            Self::EthUcy(e) => e.split.clone(),
            Self::Trajnet(t) => t.group.clone(),
            _ => self.dataset().into(),
        }
    }

    /// Sets the ETH-UCY split (`train --split`); an error for other datasets.
    pub fn set_split(&mut self, split: &str) -> Result<()> {
        match self {
            Self::EthUcy(e) => {
                e.split = split.into();
                self.validate()
            }
            other => bail!(
                "--split applies to ETH-UCY configs; this config's data is {}",
                other.dataset()
            ),
        }
    }

    /// Sets the window cap.
    pub fn set_max_windows(&mut self, cap: Option<WindowCap>) {
        match self {
            Self::EthUcy(e) => e.max_windows = cap,
            Self::Nba(n) => n.max_windows = cap,
            Self::Trajnet(t) => t.max_windows = cap,
            Self::Synthetic(_) => {}
        }
    }

    /// Checks the values; errors name the field.
    pub fn validate(&self) -> Result<()> {
        match self {
            Self::EthUcy(e) => {
                if EthSplit::from_name(&e.split).is_none() {
                    bail!(
                        "data.split: unknown ETH-UCY split `{}`; expected eth, hotel, univ, zara1 or zara2",
                        e.split
                    );
                }
            }
            Self::Nba(n) => {
                if !(0.0..1.0).contains(&n.valid_fraction) || n.valid_fraction == 0.0 {
                    bail!(
                        "data.valid_fraction: must be in (0, 1), got {}",
                        n.valid_fraction
                    );
                }
            }
            Self::Trajnet(t) => {
                if t.group != "synth" && t.group != "real" {
                    bail!("data.group: expected synth or real, got `{}`", t.group);
                }
                if !(0.0..1.0).contains(&t.test_fraction) || t.test_fraction == 0.0 {
                    bail!(
                        "data.test_fraction: must be in (0, 1), got {}",
                        t.test_fraction
                    );
                }
            }
            Self::Synthetic(s) => {
                if s.train == 0 || s.valid == 0 || s.test == 0 {
                    bail!("data: train, valid and test must each be at least 1");
                }
            }
        }
        Ok(())
    }
}

/// Train / validation / test scenes of an experiment.
pub struct Splits {
    pub train: Vec<Scene>,
    pub valid: Vec<Scene>,
    pub test: Vec<Scene>,
    /// Observed and predicted steps of every scene.
    pub shape: DataShape,
    /// Where the scenes came from, for table headers (e.g. `socialvae-rebound`).
    pub source: String,
}

impl Splits {
    /// The part called `name` (`train`, `valid`/`val`, `test`).
    pub fn part(self, name: &str) -> Result<Vec<Scene>> {
        Ok(match name {
            "train" => self.train,
            "valid" | "val" => self.valid,
            "test" => self.test,
            other => bail!("unknown part `{other}`; expected train, valid or test"),
        })
    }
}

/// Keeps at most `max` scenes, evenly spaced, so every recording stays represented.
pub fn thin(v: Vec<Scene>, max: Option<usize>) -> Vec<Scene> {
    match max {
        Some(m) if v.len() > m => {
            let keep = evenly_spaced(v.len(), m);
            v.into_iter()
                .enumerate()
                .filter(|(i, _)| keep.binary_search(i).is_ok())
                .map(|(_, s)| s)
                .collect()
        }
        _ => v,
    }
}

/// `n` indices of `0..len` spread evenly, `⌊i·len/n⌋` for `i < n`, in integers (a float step
/// puts some of them one early: 50 · 1.14 = 56.99…); all of them when `n >= len`. The one rule
/// of every capped part and every bench batch.
pub fn evenly_spaced(len: usize, n: usize) -> Vec<usize> {
    if n >= len {
        return (0..len).collect();
    }
    (0..n).map(|i| i * len / n).collect()
}

fn cap(v: Vec<Scene>, c: Option<WindowCap>, f: fn(&WindowCap) -> usize) -> Vec<Scene> {
    thin(v, c.as_ref().map(f))
}

/// Splits off the last `fraction` of `v` (file order) as a held-out block.
fn hold_out_tail(mut v: Vec<Scene>, fraction: f64) -> (Vec<Scene>, Vec<Scene>) {
    let n = ((v.len() as f64) * fraction).round() as usize;
    let n = n.clamp(1, v.len().saturating_sub(1).max(1));
    let tail = v.split_off(v.len() - n);
    (v, tail)
}

fn ensure(data_dir: &Path, id: DatasetId) -> Result<()> {
    let opts = sswnp_datasets::fetch::FetchOptions {
        force: false,
        progress: Some(crate::progress::bars()),
    };
    let ens = sswnp_datasets::ensure_dataset(data_dir, id, &opts)
        .with_context(|| format!("{} in {}", id.name(), data_dir.display()))?;
    if ens.fetched {
        eprintln!("fetched {} into {}", id.name(), ens.dir.display());
    }
    Ok(())
}

/// Loads (or generates) the experiment's data.
pub fn load(spec: &DataSpec, data_dir: &Path) -> Result<Splits> {
    spec.validate()?;
    let splits = match spec {
        DataSpec::Synthetic(s) => {
            let g = |n, seed| {
                generate(&SyntheticConfig {
                    scenes: n,
                    max_agents: s.max_agents,
                    seed,
                    ..Default::default()
                })
            };
            Splits {
                train: g(s.train, s.seed),
                valid: g(s.valid, s.seed + 1),
                test: g(s.test, s.seed + 2),
                shape: DataShape {
                    t_obs: 8,
                    t_pred: 12,
                },
                source: "synthetic".into(),
            }
        }
        DataSpec::EthUcy(e) => {
            ensure(data_dir, DatasetId::EthUcy)?;
            let split = EthSplit::from_name(&e.split).expect("validated");
            let cfg = EthUcyConfig::default();
            let part = |part| load_part(data_dir, split, part, &cfg).map(|l| l.scenes);
            Splits {
                train: cap(part(Part::Train)?, e.max_windows, |c| c.train),
                valid: cap(part(Part::Val)?, e.max_windows, |c| c.valid),
                test: cap(part(Part::Test)?, e.max_windows, |c| c.test),
                shape: DataShape {
                    t_obs: cfg.obs_len,
                    t_pred: cfg.pred_len,
                },
                source: format!("eth-ucy/{}", e.split),
            }
        }
        DataSpec::Nba(n) => {
            ensure(data_dir, DatasetId::Nba)?;
            let cfg = NbaConfig {
                units: NbaUnits::GroupnetMetres,
                ..NbaConfig::default()
            };
            let use_groupnet = n.uses_groupnet(data_dir);
            let load = |part| {
                if use_groupnet {
                    load_groupnet(data_dir, part, &cfg)
                } else {
                    load_socialvae(data_dir, part, &cfg)
                }
            };
            // The SocialVAE stand-in is resampled to GroupNet's grid (5 + 10 steps at 0.4 s,
            // 11 agents), so that models and horizons are the same as on GroupNet's arrays.
            let on_grid = |mut l: sswnp_datasets::nba::NbaLoaded| {
                if !use_groupnet {
                    l.scenes = l
                        .scenes
                        .iter()
                        .filter_map(sswnp_datasets::nba::socialvae_on_groupnet_grid)
                        .collect();
                }
                l
            };
            let train = on_grid(load(NbaPart::Train)?);
            let test = on_grid(load(NbaPart::Test)?);
            let (tr, va) = hold_out_tail(train.scenes, n.valid_fraction);
            let shape = shape_of(&test.scenes, "nba")?;
            Splits {
                train: cap(tr, n.max_windows, |c| c.train),
                valid: cap(va, n.max_windows, |c| c.valid),
                test: cap(test.scenes, n.max_windows, |c| c.test),
                shape,
                source: if use_groupnet {
                    train.source.to_string()
                } else {
                    format!("{} resampled to 5 + 10 steps at 0.4 s", train.source)
                },
            }
        }
        DataSpec::Trajnet(t) => {
            ensure(data_dir, DatasetId::Trajnet)?;
            let cfg = TrajnetConfig {
                autobots: match t.prep.unwrap_or(TrajnetPrep::Autobots) {
                    TrajnetPrep::Autobots => Some(AutobotsPrep::default()),
                    TrajnetPrep::Raw => None,
                },
                keep_future_only: false,
            };
            let files: Vec<_> = sswnp_datasets::trajnet::trajnet_files(data_dir)?
                .into_iter()
                .filter(|f| f.group == t.group && f.part == "train")
                .collect();
            if files.is_empty() {
                bail!(
                    "trajnet group `{}` has no training file in {} (the paper's `synth` needs `cargo xtask data fetch trajnet`)",
                    t.group,
                    DatasetId::Trajnet.dir(data_dir).display()
                );
            }
            let (mut train, mut valid, mut test) = (Vec::new(), Vec::new(), Vec::new());
            for f in files {
                let ((tr, _), (va, _)) = sswnp_datasets::trajnet::load_file_split(&f.path, &cfg)?;
                // Per file: AutoBots' first 10 % is validation, our held-out test block is the
                // last `test_fraction` of what remains, so scenes never cross parts.
                let (tr, te) = hold_out_tail(tr, t.test_fraction);
                train.extend(tr);
                valid.extend(va);
                test.extend(te);
            }
            let shape = shape_of(&test, "trajnet")?;
            Splits {
                train: cap(train, t.max_windows, |c| c.train),
                valid: cap(valid, t.max_windows, |c| c.valid),
                test: cap(test, t.max_windows, |c| c.test),
                shape,
                source: format!("trajnet/{}", t.group),
            }
        }
    };
    for (name, part) in [
        ("train", &splits.train),
        ("valid", &splits.valid),
        ("test", &splits.test),
    ] {
        if part.is_empty() {
            bail!("{}: the {name} part has no scenes", spec.dataset());
        }
    }
    Ok(splits)
}

fn shape_of(scenes: &[Scene], what: &str) -> Result<DataShape> {
    let s = scenes
        .first()
        .with_context(|| format!("{what}: no scenes"))?;
    Ok(DataShape {
        t_obs: s.t_obs,
        t_pred: s.t_pred,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenes(n: usize) -> Vec<Scene> {
        (0..n)
            .map(|i| {
                let mut s = Scene::complete(
                    1,
                    1,
                    1.0,
                    vec![[i as f32, 0.0]],
                    vec![[0.0; 2]],
                    Default::default(),
                );
                s.meta.start_frame = i as i64;
                s
            })
            .collect()
    }

    #[test]
    fn thinning_keeps_evenly_spaced_scenes_in_order() {
        let kept: Vec<i64> = thin(scenes(10), Some(4))
            .iter()
            .map(|s| s.meta.start_frame)
            .collect();
        assert_eq!(kept, vec![0, 2, 5, 7]);
        assert_eq!(thin(scenes(3), Some(4)).len(), 3);
        // Where a float step rounds down (50 · 1.14 = 56.999…) the integer rule keeps 57.
        assert_eq!(evenly_spaced(114, 100)[50], 57);
        assert_eq!(evenly_spaced(3, 5), vec![0, 1, 2]);
    }

    /// The raw preparation keeps the files' absolute positions; AutoBots' centres every scene
    /// on its primary agent's last observed point.
    #[test]
    fn trajnet_raw_scenes_are_the_files_autobots_scenes_are_centred() {
        let Some(dir) = std::env::var_os("SSWNP_DATA_DIR").map(std::path::PathBuf::from) else {
            eprintln!("SSWNP_DATA_DIR not set: skipping (needs the TrajNet++ files)");
            return;
        };
        let load_with = |prep| {
            let spec = DataSpec::Trajnet(TrajnetSpec {
                group: "real".into(),
                max_windows: Some(WindowCap {
                    train: 8,
                    valid: 8,
                    test: 8,
                }),
                prep: Some(prep),
                ..Default::default()
            });
            load(&spec, &dir).unwrap().test
        };
        let (raw, auto) = (
            load_with(TrajnetPrep::Raw),
            load_with(TrajnetPrep::Autobots),
        );
        assert_eq!(raw.len(), auto.len());
        let last = |s: &Scene| s.past[s.meta.primary.unwrap_or(0) * s.t_obs + s.t_obs - 1];
        for s in &auto {
            let p = last(s);
            assert!(p[0].abs() < 1e-4 && p[1].abs() < 1e-4, "{p:?}");
        }
        assert!(
            raw.iter().any(|s| last(s)[0].abs() > 0.5),
            "raw scenes keep absolute positions"
        );
    }

    #[test]
    fn held_out_blocks_are_the_tail_and_disjoint() {
        let (a, b) = hold_out_tail(scenes(20), 0.1);
        assert_eq!((a.len(), b.len()), (18, 2));
        assert_eq!(b[0].meta.start_frame, 18);
    }
}
