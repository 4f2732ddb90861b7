//! `cargo xtask data fetch|verify|stats`: the data sets of `DATASETS.md`.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use sswnp_datasets::DatasetId;
use sswnp_datasets::fetch::{self, FetchOptions};
use sswnp_datasets::nba::{NbaConfig, NbaUnits};
use sswnp_datasets::stats::{self, StatsOptions};
use sswnp_datasets::trajnet::{AutobotsPrep, Ranking, TrajnetConfig};
use sswnp_datasets::verify;

/// Which data set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DatasetArg {
    /// ETH-UCY, Social-GAN leave-one-scene-out splits.
    EthUcy,
    /// NBA SportVU: GroupNet arrays and SocialVAE rebound scenes.
    Nba,
    /// TrajNet++ .ndjson files.
    Trajnet,
}

impl From<DatasetArg> for DatasetId {
    fn from(d: DatasetArg) -> Self {
        match d {
            DatasetArg::EthUcy => DatasetId::EthUcy,
            DatasetArg::Nba => DatasetId::Nba,
            DatasetArg::Trajnet => DatasetId::Trajnet,
        }
    }
}

/// The data directory flag, shared by every data command.
#[derive(Args, Clone, Debug)]
pub struct DataDirArg {
    /// Data directory (layout in DATASETS.md); default: $SSWNP_DATA_DIR, else ./data.
    #[arg(long, value_name = "DIR", env = "SSWNP_DATA_DIR", default_value = sswnp_datasets::DEFAULT_DATA_DIR)]
    pub data_dir: PathBuf,
}

/// Output format of `stats`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StatsFormat {
    /// A readable table.
    Table,
    /// A JSON array of rows with the keys dataset, split, part, files, sequences, agents,
    /// mean_agents, max_agents (and dropped, when something was).
    Json,
}

/// `data` subcommands.
#[derive(Subcommand, Clone, Debug)]
pub enum DataCommand {
    /// Download a data set from its pinned public source, verify it, unpack it into the data
    /// directory.
    Fetch {
        /// The data set to download.
        #[arg(value_enum)]
        dataset: DatasetArg,
        #[command(flatten)]
        dir: DataDirArg,
        /// Download again even files that are present and correct.
        #[arg(long)]
        force: bool,
        /// Draw no progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// Check the files of the data directory against the committed SHA-256 sums (offline).
    Verify {
        /// Only this data set (default: every data set whose folder exists).
        #[arg(value_enum)]
        dataset: Option<DatasetArg>,
        #[command(flatten)]
        dir: DataDirArg,
    },
    /// Files, sequences, agent-trajectories, mean and max agents per split and part.
    Stats {
        /// The data set.
        #[arg(value_enum)]
        dataset: DatasetArg,
        #[command(flatten)]
        dir: DataDirArg,
        /// Output format.
        #[arg(long, value_enum, default_value = "table")]
        format: StatsFormat,
        /// ETH-UCY: keep windows with more than this many fully present pedestrians (Social-GAN: 1).
        #[arg(long, default_value_t = sswnp_datasets::eth_ucy::MIN_PED)]
        min_ped: usize,
        /// NBA: keep the first N training samples (GroupNet: 32500; 0 = all).
        #[arg(long, default_value_t = sswnp_datasets::nba::GROUPNET_TRAIN_TAKE)]
        nba_train_take: usize,
        /// NBA: keep the first N test samples (GroupNet: 12500; 0 = all).
        #[arg(long, default_value_t = sswnp_datasets::nba::GROUPNET_TEST_TAKE)]
        nba_test_take: usize,
        /// NBA: coordinate unit of the scenes.
        #[arg(long, value_enum, default_value = "groupnet-metres")]
        nba_units: UnitsArg,
        /// TrajNet++: apply the AutoBots preparation (6 closest agents, centred, rotated).
        #[arg(long)]
        autobots: bool,
        /// TrajNet++ with --autobots: rank neighbours over all 21 frames, exactly as AutoBots
        /// (uses the future to choose the inputs).
        #[arg(long, requires = "autobots")]
        autobots_full_window: bool,
        /// TrajNet++: keep neighbours that appear only after the observation.
        #[arg(long)]
        keep_future_only: bool,
    },
}

/// NBA units on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum UnitsArg {
    /// Feet / (94/28), as GroupNet reports.
    GroupnetMetres,
    /// True metres (feet * 0.3048).
    Metres,
    /// The files' feet.
    Feet,
}

impl From<UnitsArg> for NbaUnits {
    fn from(u: UnitsArg) -> Self {
        match u {
            UnitsArg::GroupnetMetres => NbaUnits::GroupnetMetres,
            UnitsArg::Metres => NbaUnits::Metres,
            UnitsArg::Feet => NbaUnits::Feet,
        }
    }
}

/// Runs a data command, printing to stdout.
pub fn run(cmd: DataCommand) -> Result<()> {
    let stdout = std::io::stdout();
    run_with(cmd, &mut stdout.lock())
}

fn take(n: usize) -> Option<usize> {
    (n > 0).then_some(n)
}

/// Runs a data command, printing to `out` (tests read it).
pub fn run_with(cmd: DataCommand, out: &mut dyn Write) -> Result<()> {
    match cmd {
        DataCommand::Fetch {
            dataset,
            dir,
            force,
            quiet,
        } => {
            let which = DatasetId::from(dataset);
            let opts = FetchOptions {
                force,
                progress: (!quiet).then(crate::progress::bars),
            };
            let r = fetch::fetch(&dir.data_dir, which, &opts)
                .with_context(|| format!("fetching {which} into {}", dir.data_dir.display()))?;
            writeln!(
                out,
                "{which}: {} file(s) downloaded, {} already present; verified in {}",
                r.downloaded,
                r.present,
                which.dir(&dir.data_dir).display()
            )?;
        }
        DataCommand::Verify { dataset, dir } => {
            verify_cmd(dataset.map(DatasetId::from), &dir.data_dir, out)?
        }
        DataCommand::Stats {
            dataset,
            dir,
            format,
            min_ped,
            nba_train_take,
            nba_test_take,
            nba_units,
            autobots,
            autobots_full_window,
            keep_future_only,
        } => {
            let mut opts = StatsOptions::default();
            opts.eth_ucy.min_ped = min_ped;
            opts.nba = NbaConfig {
                units: nba_units.into(),
                train_take: take(nba_train_take),
                test_take: take(nba_test_take),
            };
            opts.trajnet = TrajnetConfig {
                autobots: autobots.then(|| AutobotsPrep {
                    ranking: if autobots_full_window {
                        Ranking::FullWindow
                    } else {
                        Ranking::Observed
                    },
                    ..Default::default()
                }),
                keep_future_only,
            };
            let which = DatasetId::from(dataset);
            let rows = stats::stats(&dir.data_dir, which, &opts)
                .with_context(|| format!("{which} statistics of {}", dir.data_dir.display()))?;
            match format {
                StatsFormat::Json => writeln!(out, "{}", serde_json::to_string_pretty(&rows)?)?,
                StatsFormat::Table => write!(out, "{}", stats::format_table(&rows))?,
            }
        }
    }
    Ok(())
}

fn verify_cmd(only: Option<DatasetId>, data_dir: &Path, out: &mut dyn Write) -> Result<()> {
    let targets: Vec<DatasetId> = match only {
        Some(d) => vec![d],
        None => DatasetId::ALL
            .into_iter()
            .filter(|d| d.dir(data_dir).is_dir())
            .collect(),
    };
    if targets.is_empty() {
        anyhow::bail!(
            "no data set folder (eth_ucy/, nba/, trajnetpp/) in {}; see DATASETS.md or run `cargo xtask data fetch <dataset>`",
            data_dir.display()
        );
    }
    let mut failed = Vec::new();
    for which in targets {
        match verify::verify(data_dir, which) {
            Ok(r) => {
                write!(
                    out,
                    "{which}: {} files OK in {}",
                    r.checked,
                    r.dir.display()
                )?;
                if !r.optional_checked.is_empty() {
                    write!(out, "; optional OK: {}", r.optional_checked.join(", "))?;
                }
                if !r.optional_missing.is_empty() {
                    write!(out, "; optional, absent: {}", r.optional_missing.join(", "))?;
                }
                writeln!(out)?;
            }
            Err(e) => {
                writeln!(out, "{which}: FAILED\n{e}")?;
                failed.push(which.name());
            }
        }
    }
    if !failed.is_empty() {
        anyhow::bail!("verification failed for {}", failed.join(", "));
    }
    Ok(())
}
