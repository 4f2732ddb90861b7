//! The command line over a registry: `train`, `eval`, `reproduce`, `sweep`, `data`, `viz`,
//! `plot`, `status`, `weights`. [`main`] is a whole program; a binary with commands of its own
//! flattens [`Command`] into its own and calls [`run`] (as `cargo xtask` does for `bench`).

use std::path::PathBuf;

use crate::registry::Registry;
use crate::{
    data_command, datasource, device, experiment, plot, registry, reproduce, run, status, sweep,
    viz, weights,
};

use anyhow::{Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use sswnp::metrics::MinReduction;

/// A program of only the library's commands.
#[derive(Parser)]
#[command(about = "sswnp: train, evaluate and reproduce SSWNP experiments")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub enum Format {
    /// A readable table.
    Table,
    /// One JSON object per evaluation (one line each).
    Json,
}

/// Flags every command that reads data or computes shares.
#[derive(Args, Clone)]
pub struct Common {
    /// Data directory (downloaded into on first use when a data set is missing).
    #[arg(long, env = "SSWNP_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
    /// Compute device (also read from BURN_DEVICE).
    #[arg(long, help = device::DEVICE_HELP)]
    pub device: Option<String>,
}

/// The library's commands.
#[derive(Subcommand)]
pub enum Command {
    /// Train a model from an experiment config, then evaluate it on the test part with the
    /// model's own protocol.
    Train {
        /// Experiment config (RON), e.g. configs/eth/ssagcn-sswnp.ron.
        #[arg(long)]
        config: PathBuf,
        /// Run directory (default: runs/<name from the config>[-<split>]).
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Continue an interrupted run from its last complete epoch.
        #[arg(long)]
        resume: bool,
        /// Override the number of epochs.
        #[arg(long)]
        epochs: Option<usize>,
        /// Override the seed.
        #[arg(long)]
        seed: Option<u64>,
        /// ETH-UCY configs: the split (eth, hotel, univ, zara1, zara2).
        #[arg(long)]
        split: Option<String>,
        /// Keep at most TRAIN,VALID,TEST windows, evenly spaced (e.g. 256,64,64).
        #[arg(long, value_delimiter = ',')]
        max_windows: Option<Vec<usize>>,
        /// Exit abruptly after this epoch (to try `--resume` on a really interrupted run).
        #[arg(long)]
        kill_after_epoch: Option<usize>,
        #[command(flatten)]
        common: Common,
    },
    /// Evaluate a trained run directory, or a model's official weights.
    Eval(EvalCmd),
    /// Reproduce a paper table: train B and B+SSWNP per split and seed, evaluate, write
    /// results/<target>/<model>.{md,csv} beside the paper's numbers.
    Reproduce(ReproduceCmd),
    /// A grid over ω and λ (and seeds) for one config, selected on validation minADE; writes
    /// RUN_DIR/sweep.{md,csv,png}. Resumable.
    Sweep {
        /// Experiment config (RON).
        #[arg(long)]
        config: PathBuf,
        /// ETH-UCY configs: the split (eth, hotel, univ, zara1, zara2) instead of the config's.
        #[arg(long)]
        split: Option<String>,
        /// ω values, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        omega: Vec<f64>,
        /// λ values, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        lambda: Vec<f64>,
        /// Seeds 0..N per grid point.
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Override the number of epochs.
        #[arg(long)]
        epochs: Option<usize>,
        /// Where the grid's run directories and the table go (default: runs/<name>-sweep).
        #[arg(long)]
        run_dir: Option<PathBuf>,
        #[command(flatten)]
        common: Common,
    },
    /// Data sets: fetch, verify, statistics.
    Data {
        #[command(subcommand)]
        cmd: data_command::DataCommand,
    },
    /// Pictures of a run (--run-dir) or a --save-predictions file: past, ground truth and K
    /// samples per window (PNG + SVG); --density, --compare RUN_B|FILE_B, --test-noise.
    Viz {
        #[command(flatten)]
        args: viz::VizArgs,
        #[command(flatten)]
        common: Common,
    },
    /// Plots.
    Plot {
        #[command(subcommand)]
        what: PlotCommand,
    },
    /// Where every run directory under a folder stands (finished or not): epochs checkpointed
    /// of the config's maximum, best and last validation loss, wall time per epoch across
    /// sessions, hours left
    Status {
        /// The folder searched for run directories (any holding a config.ron).
        #[arg(default_value = "runs")]
        dir: PathBuf,
    },
    /// The trained weights behind the committed tables: every finished run's best.bpk with its
    /// SHA-256 and test numbers; --write keeps them in DIR/WEIGHTS.sha256, --check verifies it.
    Weights {
        /// The folder searched for run directories.
        #[arg(default_value = "runs")]
        dir: PathBuf,
        /// Write DIR/WEIGHTS.sha256.
        #[arg(long, conflicts_with = "check")]
        write: bool,
        /// Check the files DIR/WEIGHTS.sha256 lists.
        #[arg(long)]
        check: bool,
    },
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["run_dir", "checkpoint"])))]
pub struct EvalCmd {
    /// Mode 1: a run directory written by `train` or `reproduce` (its config.ron, best.bpk).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Mode 2: official weights (.pth or .safetensors) of --model on --split.
    #[arg(long, requires_all = ["model", "split"], conflicts_with = "run_dir")]
    checkpoint: Option<PathBuf>,
    /// With --checkpoint: the registered model the weights belong to.
    #[arg(long, requires = "checkpoint")]
    model: Option<String>,
    /// With --checkpoint: the ETH-UCY split (eth, hotel, univ, zara1, zara2).
    #[arg(long, requires = "checkpoint")]
    split: Option<String>,
    /// With --run-dir: the checkpoint after this epoch (`checkpoint/model-N.bpk`) instead of the
    /// selected `best.bpk` (also for --compare), to compare runs at the same epoch.
    #[arg(long, requires = "run_dir")]
    epoch: Option<usize>,
    /// With --run-dir: the model kept under this selection rule instead of `best.bpk`:
    /// `loss` (lowest validation loss) or `min-ade` (lowest validation minADE@K); also for
    /// --compare.
    #[arg(long, requires = "run_dir", conflicts_with = "epoch", value_parser = run::parse_selection)]
    selection: Option<sswnp::train::Selection>,
    /// The part evaluated: train, valid or test.
    #[arg(long, default_value = "test")]
    part: String,
    /// Protocol (default: the model's own; graph-tern aaai | iid, ssagcn standard | literal,
    /// groupnet test-nba, autobot scene | marginal, gru iid). `decode`, for any model: the
    /// core's i.i.d. samples of Predictor::decode, with TrajNet++ collision rates.
    #[arg(long)]
    protocol: Option<String>,
    /// Whole-test repeats averaged (protocols that average repeats: graph-tern, default 10).
    #[arg(long)]
    repeats: Option<usize>,
    /// Samples per agent (default: the model's own, e.g. 20).
    #[arg(long)]
    k: Option<usize>,
    /// iid protocol: how the minimum over samples is taken: per-agent | per-agent-best-ade |
    /// joint (default per-agent).
    #[arg(long, value_parser = run::parse_reduction)]
    min_reduction: Option<MinReduction>,
    /// iid protocol: extra horizons in steps, e.g. --horizons 3,5,8.
    #[arg(long, value_delimiter = ',')]
    horizons: Vec<usize>,
    /// An option of the model's own protocol, KEY=VALUE, repeatable; a protocol refuses the
    /// ones it does not take. graph-tern's aaai: `rounds=R` (rounds of K draws per pedestrian,
    /// the most spread-out kept; the paper's 20, 1 = no selection) and `prune=Q` (lightest
    /// mixture components dropped before drawing; the paper's 4, 0 keeps all).
    #[arg(long = "protocol-option", value_name = "KEY=VALUE", value_parser = parse_option)]
    protocol_options: Vec<(String, String)>,
    /// Noisy test environment: std of Gaussian noise (data units) added to the observed past,
    /// seeded; several levels give one row each, e.g. --test-noise 0,0.1,0.2,0.5.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    test_noise: Vec<f64>,
    /// Sampling (and test-noise) seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Also write every agent-window's past, ground truth and K i.i.d. samples of the model's
    /// decoder (JSON lines, format in sswnp::eval) to this file.
    #[arg(long)]
    save_predictions: Option<PathBuf>,
    /// With --run-dir: a second run directory (e.g. B+SSWNP beside B) evaluated the same way;
    /// with several --test-noise levels, writes a robustness curve PNG (see --plot).
    #[arg(long, requires = "run_dir")]
    compare: Option<PathBuf>,
    /// With --compare: where the robustness curve goes (default: COMPARE/robustness.png).
    #[arg(long, requires = "compare")]
    plot: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
pub struct ReproduceCmd {
    /// The table: eth (Graph-TERN, SSAGCN), eth-gru (the reference GRU), nba, trajnet.
    target: String,
    /// Capped windows and one epoch: a smoke test in minutes (not comparable with the paper;
    /// its runs and tables go to their own `quick` folders).
    #[arg(long)]
    quick: bool,
    /// Seeds 0..N per variant; N > 1 reports mean ± std and the paired difference.
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    /// Exactly this seed instead of seeds 0..N (what `--plan` prints: one run per command).
    #[arg(long, conflicts_with = "seeds")]
    seed: Option<u64>,
    /// Print one self-contained command per run that has not finished, and train nothing:
    /// a cluster scheduler (a SLURM job array, GNU parallel) can run them on machines that
    /// share the runs directory; each run is resumable in its own directory, and
    /// `--tables-only` merges them.
    #[arg(long, conflicts_with = "tables_only")]
    plan: bool,
    /// Override the number of epochs of the original schedule.
    #[arg(long)]
    epochs: Option<usize>,
    /// Early stopping after this many epochs without a lower validation loss (both variants).
    #[arg(long)]
    patience: Option<usize>,
    /// Skip (and count) non-finite training steps instead of stopping the run.
    #[arg(long)]
    skip_non_finite: bool,
    /// Evaluation repeats (protocols that average repeats).
    #[arg(long)]
    repeats: Option<usize>,
    /// Clip the gradient norm, for B and B+SSWNP alike (a change of the original's recipe).
    #[arg(long)]
    grad_clip_norm: Option<f32>,
    /// Backward passes per optimiser step: its scenes in that many batches, gradients summed
    /// (the same step, less memory; models whose loss sums over scenes: graph-tern, whose own
    /// is 8 passes of 16 windows). `--passes 1`: one 128-window pass, the older default.
    #[arg(long)]
    passes: Option<usize>,
    /// Back-propagate the two halves of each pass at the same time, each on its own copy of
    /// the graph and random stream (graph-tern: `--passes 4 --concurrent-halves` keeps its
    /// 16-window groups, 1.5× faster on 2 cores, ~40 % more memory; groupnet, whose loss is
    /// joined from both halves' sums): other random draws, so its runs get their own folder.
    #[arg(long)]
    concurrent_halves: bool,
    /// Selection rule of training (best.bpk and early stopping): `loss` (the originals') or
    /// `min-ade` (validation minADE@20, which also turns the metric on). Both rules' models
    /// are kept and tested whenever the metric is on.
    #[arg(long, value_parser = run::parse_selection)]
    selection: Option<sswnp::train::Selection>,
    /// Which rule's model the tables report (default: the training rule).
    #[arg(long, value_parser = run::parse_selection)]
    table_selection: Option<sswnp::train::Selection>,
    /// Rebuild the tables from the runs that have finished, training nothing.
    #[arg(long)]
    tables_only: bool,
    /// Train again the runs that stopped on a non-finite value (after a fix), from their last
    /// complete epoch; by default a diverged run counts as finished.
    #[arg(long)]
    retry_diverged: bool,
    /// Keep at most TRAIN,VALID,TEST windows per split, evenly spaced (e.g. 1024,128,256): a
    /// learning run on CPU, not comparable with the paper; its tables are named after it.
    #[arg(long, value_delimiter = ',')]
    max_windows: Option<Vec<usize>>,
    /// Variants, comma-separated (default: all of the target's, e.g. nba's ablation and ω
    /// runs); tables show the others as missing.
    #[arg(long, value_delimiter = ',')]
    variants: Vec<String>,
    /// Models, comma-separated (default: all of the target's).
    #[arg(long, value_delimiter = ',')]
    models: Vec<String>,
    /// Splits, comma-separated (default: all of the target's).
    #[arg(long, value_delimiter = ',')]
    splits: Vec<String>,
    /// Where the tables go.
    #[arg(long, default_value = "results")]
    out_dir: PathBuf,
    /// Where the run directories go.
    #[arg(long, default_value = "runs/reproduce")]
    runs_dir: PathBuf,
    #[command(flatten)]
    common: Common,
}

#[derive(Subcommand)]
pub enum PlotCommand {
    /// Learning curves of a run directory.
    Curves {
        /// Run directory written by `train`.
        run_dir: PathBuf,
        /// Output file, .png or .svg (default: RUN_DIR/curves.png).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn args_label(dir: Option<&std::path::Path>) -> String {
    dir.and_then(|d| d.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into())
}

fn parse_option(s: &str) -> std::result::Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
        _ => Err(format!("`{s}`: expected KEY=VALUE, e.g. prune=0")),
    }
}

/// The log subscriber of the commands: warnings and errors on stderr, `RUST_LOG` to change.
pub fn init_tracing() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,burn_train=warn")),
        )
        .with_writer(std::io::stderr)
        .init();
}

static PROGRAM: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// How tables and `--plan` name the program that wrote them: `cargo xtask`, or the binary's
/// own name under [`main`].
pub fn program() -> &'static str {
    PROGRAM.get().map_or("cargo xtask", String::as_str)
}

/// A whole program over the models of `R`: parses the command line and runs the command.
pub fn main<R: Registry>() -> Result<()> {
    if let Some(name) = std::env::args_os().next().and_then(|a| {
        std::path::Path::new(&a)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
    }) {
        let _ = PROGRAM.set(name);
    }
    init_tracing();
    run::<R>(Cli::parse().command)
}

/// Runs one command for the models of `R`.
pub fn run<R: Registry>(command: Command) -> Result<()> {
    match command {
        Command::Train {
            config,
            run_dir,
            resume,
            epochs,
            seed,
            split,
            max_windows,
            kill_after_epoch,
            common,
        } => {
            let mut exp = experiment::load::<R>(&config)?;
            let mut training = exp.training();
            if let Some(e) = epochs {
                training.epochs = e;
            }
            if let Some(s) = seed {
                training.seed = s;
            }
            exp.training = Some(training);
            if let Some(s) = &split {
                exp.data.set_split(s)?;
            }
            if let Some(w) = max_windows {
                exp.data
                    .set_max_windows(Some(datasource::WindowCap::from_flag(&w)?));
            }
            let (_, device) = device::resolve(common.device.as_deref())?;
            let run_dir = run_dir.unwrap_or_else(|| {
                let name = match &split {
                    Some(s) => format!("{}-{s}", exp.name),
                    None => exp.name.clone(),
                };
                PathBuf::from("runs").join(name)
            });
            let label = exp.name.clone();
            run::train(run::TrainArgs {
                exp: &exp,
                data_dir: &common.data_dir,
                run_dir: &run_dir,
                resume,
                device: &device,
                label,
                lines: false,
                kill_after_epoch,
            })?;
            Ok(())
        }
        Command::Eval(e) => {
            let (_, device) = device::resolve(e.common.device.as_deref())?;
            let at_epoch = |dir: PathBuf| match (e.epoch, e.selection) {
                (Some(epoch), _) => run::EvalSource::RunEpoch { dir, epoch },
                (None, Some(selection)) => run::EvalSource::RunSelected { dir, selection },
                (None, None) => run::EvalSource::Run(dir),
            };
            let source = match (e.run_dir.clone(), e.checkpoint) {
                (Some(dir), None) => at_epoch(dir),
                (None, Some(checkpoint)) => run::EvalSource::Checkpoint {
                    model: e.model.expect("clap requires --model"),
                    checkpoint,
                    split: e.split.expect("clap requires --split"),
                },
                _ => bail!("give exactly one of --run-dir and --checkpoint"),
            };
            if e.test_noise.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
                bail!("--test-noise: levels must be finite and >= 0");
            }
            let args = run::EvalArgs {
                source,
                part: e.part,
                req: registry::EvalRequest {
                    k: e.k.unwrap_or(0),
                    protocol: e.protocol,
                    repeats: e.repeats,
                    seed: e.seed,
                    horizons: e.horizons,
                    reduction: e.min_reduction,
                    options: e.protocol_options,
                },
                test_noise: e.test_noise,
                save_predictions: e.save_predictions,
                data_dir: e.common.data_dir,
            };
            let mut results = vec![run::eval::<R>(&args, &device)?];
            if let Some(other) = &e.compare {
                let b = run::EvalArgs {
                    source: at_epoch(other.clone()),
                    save_predictions: None,
                    ..args
                };
                results.push(run::eval::<R>(&b, &device)?);
            }
            for r in results.iter().flatten() {
                match e.format {
                    Format::Json => println!("{}", serde_json::to_string(r)?),
                    Format::Table => println!("{}", r.table()),
                }
            }
            if let (Some(other), [a, b]) = (&e.compare, results.as_slice()) {
                let names = [
                    args_label(e.run_dir.as_deref()),
                    args_label(Some(other.as_path())),
                ];
                println!("{}", run::robustness_table(&names, a, b));
                if a.len() > 1 {
                    let out = e
                        .plot
                        .clone()
                        .unwrap_or_else(|| other.join("robustness.png"));
                    run::robustness_plot(&out, &names, a, b)?;
                    println!("wrote {}", out.display());
                }
            }
            Ok(())
        }
        Command::Reproduce(r) => {
            let target = reproduce::target(&r.target)?;
            let (device_name, device) = device::resolve(r.common.device.as_deref())?;
            let pick = |given: Vec<String>, all: &[&str], what: &str| -> Result<Vec<String>> {
                if given.is_empty() {
                    return Ok(all.iter().map(|s| s.to_string()).collect());
                }
                for g in &given {
                    if !all.contains(&g.as_str()) {
                        bail!(
                            "--{what}: `{g}` is not part of reproduce {}; expected one of {}",
                            target.name,
                            all.join(", ")
                        );
                    }
                }
                Ok(given)
            };
            if r.seeds == 0 {
                bail!("--seeds must be at least 1");
            }
            reproduce::run::<R>(reproduce::Args {
                target,
                models: reproduce::pick_models::<R>(target, r.models)?,
                splits: pick(r.splits, target.splits, "splits")?,
                seeds: match r.seed {
                    Some(s) => vec![s],
                    None => (0..r.seeds).collect(),
                },
                profile: reproduce::Profile {
                    quick: r.quick,
                    epochs: r.epochs,
                    patience: r.patience,
                    repeats: r.repeats,
                    skip_non_finite: r.skip_non_finite,
                    grad_clip_norm: r.grad_clip_norm,
                    passes: r.passes,
                    concurrent_halves: r.concurrent_halves,
                    selection: r.selection,
                    max_windows: r
                        .max_windows
                        .as_deref()
                        .map(datasource::WindowCap::from_flag)
                        .transpose()?,
                },
                variants: pick(
                    r.variants,
                    &reproduce::variants(target)
                        .iter()
                        .map(|v| v.name)
                        .collect::<Vec<_>>(),
                    "variants",
                )?,
                tables_only: r.tables_only,
                table_selection: r.table_selection,
                plan: r.plan,
                retry_diverged: r.retry_diverged,
                data_dir: r.common.data_dir,
                out_dir: r.out_dir,
                runs_dir: r.runs_dir,
                device,
                device_name,
                models_of: std::marker::PhantomData,
            })
        }
        Command::Sweep {
            config,
            split,
            omega,
            lambda,
            seeds,
            epochs,
            run_dir,
            common,
        } => {
            let (_, device) = device::resolve(common.device.as_deref())?;
            sweep::run::<R>(sweep::Args {
                config,
                split,
                omegas: omega,
                lambdas: lambda,
                seeds,
                epochs,
                run_dir,
                data_dir: common.data_dir,
                device,
            })
        }
        Command::Data { cmd } => data_command::run(cmd),
        Command::Viz { args, common } => {
            let (_, device) = device::resolve(common.device.as_deref())?;
            for f in viz::run_with_runs::<R>(&args, &common.data_dir, &device)? {
                println!("wrote {}", f.display());
            }
            Ok(())
        }
        Command::Plot {
            what: PlotCommand::Curves { run_dir, out },
        } => {
            let out = plot::curves(&run_dir, out)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Weights { dir, write, check } => weights::run(&dir, write, check),
        Command::Status { dir } => {
            let n = match status::write_status::<R>(&dir, &mut std::io::stdout().lock()) {
                // `xtask status | head` closes the pipe early: the reader has what it wanted.
                Err(e)
                    if e.downcast_ref::<std::io::Error>()
                        .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
                {
                    return Ok(());
                }
                r => r?,
            };
            if n == 0 {
                println!("no run directories (a config.ron) under {}", dir.display());
            }
            Ok(())
        }
    }
}
