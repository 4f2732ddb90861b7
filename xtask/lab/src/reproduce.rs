//! `cargo xtask reproduce <target>`: for every (model, split, variant, seed) generate an
//! experiment config and train it through the same code path as `train --config`, then rebuild
//! the paper's table beside ours from every finished run.
//!
//! Resumable: a run whose `summary.json` matches its config is skipped, an interrupted one
//! resumes from its last complete epoch, so a long table can be produced over several sessions
//! (`--splits`, `--seeds`) and is always rebuilt from all finished runs. Quick runs live in
//! their own run and results folders and never overwrite a full table.
//!
//! Adding a target: one entry in [`TARGETS`].

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burn::prelude::*;

use crate::datasource::{DataSpec, EthUcySpec, NbaSpec, TrajnetSpec, WindowCap};
use crate::experiment::{EvalSection, Experiment, SswnpSection};
use crate::paper::{self, PaperRow};
use crate::registry::Registry;
use crate::run::{TrainArgs, TrainSummary, read_summary};
use sswnp::train::Selection;
use sswnp::{NoisyAnchor, ViewWeighting};

/// One table of the paper that `reproduce` can rebuild.
pub struct Target {
    /// `reproduce <name>`.
    pub name: &'static str,
    /// Folder of its tables under `results/` (targets of one benchmark share one).
    pub results: &'static str,
    /// Dataset name (as in `paper::omega_lambda`).
    pub dataset: &'static str,
    /// Splits, in table order.
    pub splits: &'static [&'static str],
    /// The table's own models: the default of `--models` (any registered model may be given).
    pub models: &'static [&'static str],
    /// The data section for one split.
    pub data: fn(split: &str) -> DataSpec,
    /// The paper's B and B+SSWNP for (model, split).
    pub paper: fn(model: &str, split: &str) -> Option<PaperRow>,
    /// `Some(name)` when the table's models are not the paper's and `paper` gives another
    /// model's numbers as a labelled reference: the paper model they belong to.
    pub paper_reference: Option<&'static str>,
    /// Window cap of the quick profile.
    pub quick_windows: WindowCap,
    /// Per-model notes for the table header (what was found about a model's training).
    pub notes: &'static [(&'static str, &'static str)],
    /// Variants trained beside B and B+SSWNP (the paper's ablations), same seeds and schedule.
    pub extra_variants: &'static [Variant],
    /// The paper's further tables of this target, written below the main one from the runs.
    pub extra_tables: Option<ExtraTables>,
}

/// Writes a target's further tables (markdown) for one model.
pub enum ExtraTables {
    /// The NBA ablation and choice of ω (`nba`).
    Nba,
    /// TrajNet++'s collision rates (`trajnet`).
    Trajnet,
    /// The SSWNP study's variants against B (`eth-study`).
    Study,
}

/// One way of training a model in a table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    /// Name in tables and run directories.
    pub name: &'static str,
    /// `None`: the plain baseline.
    pub sswnp: Option<VariantSswnp>,
    /// Factor on the schedule's learning rate (1: the schedule's own; the step-size control).
    pub lr_scale: f64,
}

/// The SSWNP settings of a variant; what is not here is the paper's (λ) or on (consistency).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariantSswnp {
    /// ω (`None`: the paper's for the split).
    pub omega: Option<f64>,
    /// The noise-prediction head and `L_ss` (off: spatial consistency alone, "B+SC").
    pub noise_prediction: bool,
    /// How the views' `L_tp` are combined (the paper: summed).
    pub views: ViewWeighting,
    /// Where the noisy view is anchored (the paper: every observed point noised).
    pub anchor: NoisyAnchor,
}

impl VariantSswnp {
    /// The paper's recipe at the paper's ω/λ.
    pub const PAPER: Self = Self {
        omega: None,
        noise_prediction: true,
        views: ViewWeighting::Sum,
        anchor: NoisyAnchor::Noisy,
    };
}

/// The plain baseline.
pub const B: Variant = Variant {
    name: "B",
    sswnp: None,
    lr_scale: 1.0,
};

/// SSWNP as the paper trains it (consistency and noise prediction at the paper's ω/λ).
pub const SSWNP: Variant = Variant {
    name: "B+SSWNP",
    sswnp: Some(VariantSswnp::PAPER),
    lr_scale: 1.0,
};

/// The controlled study of why SSWNP costs clean accuracy (`results/eth/sswnp-study.md`),
/// trained beside [`B`] and [`SSWNP`] (the paper's "S Sum"): B at twice the learning rate
/// (what the summed views do to plain SGD's step when the views agree), the views averaged
/// (B's step), averaged with the last observed point left clean, and consistency alone with
/// averaged views (no noise head).
const STUDY: &[Variant] = &[
    Variant {
        name: "B-lr2x",
        sswnp: None,
        lr_scale: 2.0,
    },
    Variant {
        name: "S-Mean",
        sswnp: Some(VariantSswnp {
            views: ViewWeighting::Mean,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "S-Mean-CleanLast",
        sswnp: Some(VariantSswnp {
            views: ViewWeighting::Mean,
            anchor: NoisyAnchor::CleanLast,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "B+SC-Mean",
        sswnp: Some(VariantSswnp {
            views: ViewWeighting::Mean,
            noise_prediction: false,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
];

/// The NBA ablation and choice-of-ω variants (the paper's B+SC+NP at ω = 0.05 is [`SSWNP`],
/// its ω = 0 is the plain baseline [`B`]).
const NBA_EXTRA: &[Variant] = &[
    Variant {
        name: "B+SC",
        sswnp: Some(VariantSswnp {
            noise_prediction: false,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "omega1",
        sswnp: Some(VariantSswnp {
            omega: Some(1.0),
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "omega0.1",
        sswnp: Some(VariantSswnp {
            omega: Some(0.1),
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
];

/// Every variant a target trains, B and B+SSWNP first.
pub fn variants(t: &Target) -> Vec<Variant> {
    let mut v = vec![B, SSWNP];
    v.extend_from_slice(t.extra_variants);
    v
}

const GRU_NOTE: &str = "The reference GRU is not a model of the SSWNP paper: the paper columns hold the paper's Graph-TERN (B1) numbers per split, as a reference for the scale of the errors, not a figure the GRU should match (the CSV's paper_model column names the model; our Graph-TERN and SSAGCN against their own paper rows: results/eth/graph-tern*.md and ssagcn*.md). ω/λ are the paper's per split.";

const SSAGCN_NOTE: &str = "SSAGCN's NLL is computed in log space (|ρ| ≤ 1−1e-6, bounded residuals; equal to the original's density form wherever that is finite). With the original's density form, B+SSWNP (eth, seed 0, SGD 0.01) went NaN in the clean L_tp at epoch 5, and so did B at lr 0.02; in log space neither goes NaN, but both collapse to the NLL cap (B at lr 0.02 from epoch 3, B+SSWNP at lr 0.01 from epoch 18) while B at lr 0.01 keeps improving: at ω = 0.01 the noisy view's L_tp equals the clean one, so the summed L_sup doubles SGD's step. See results/eth/ssagcn-divergence.md";

/// Every reproduce target.
pub const TARGETS: &[Target] = &[
    Target {
        name: "eth",
        results: "eth",
        dataset: "eth-ucy",
        splits: &["eth", "hotel", "univ", "zara1", "zara2"],
        models: &["graph-tern", "ssagcn"],
        data: |split| {
            DataSpec::EthUcy(EthUcySpec {
                split: split.into(),
                max_windows: None,
            })
        },
        paper: paper::eth_ucy,
        paper_reference: None,
        quick_windows: WindowCap {
            train: 128,
            valid: 32,
            test: 32,
        },
        notes: &[("ssagcn", SSAGCN_NOTE)],
        extra_variants: &[],
        extra_tables: None,
    },
    Target {
        name: "eth-gru",
        results: "eth",
        dataset: "eth-ucy",
        splits: &["eth", "hotel", "univ", "zara1", "zara2"],
        models: &["gru"],
        data: |split| {
            DataSpec::EthUcy(EthUcySpec {
                split: split.into(),
                max_windows: None,
            })
        },
        // The GRU is no model of the paper: the paper's Graph-TERN (B1) numbers per split stand
        // beside it as a reference, labelled as Graph-TERN's in the table and the CSV.
        paper: |_, split| paper::eth_ucy("graph-tern", split),
        paper_reference: Some("Graph-TERN"),
        quick_windows: WindowCap {
            train: 256,
            valid: 64,
            test: 64,
        },
        notes: &[("gru", GRU_NOTE)],
        extra_variants: &[],
        extra_tables: None,
    },
    Target {
        name: "eth-study",
        results: "eth/study",
        dataset: "eth-ucy",
        splits: &["eth", "hotel", "univ", "zara1", "zara2"],
        models: &["ssagcn", "gru", "graph-tern"],
        data: |split| {
            DataSpec::EthUcy(EthUcySpec {
                split: split.into(),
                max_windows: None,
            })
        },
        // The GRU is no model of the paper: no paper column beside it here (eth-gru has the
        // labelled Graph-TERN reference).
        paper: |model, split| paper::eth_ucy(model, split),
        paper_reference: None,
        quick_windows: WindowCap {
            train: 128,
            valid: 32,
            test: 32,
        },
        notes: &[("ssagcn", SSAGCN_NOTE), ("gru", GRU_NOTE)],
        extra_variants: STUDY,
        extra_tables: Some(ExtraTables::Study),
    },
    Target {
        name: "nba",
        results: "nba",
        dataset: "nba",
        splits: &["nba"],
        models: &["groupnet"],
        data: |_| DataSpec::Nba(NbaSpec::default()),
        paper: |_, _| {
            let (_, row) = paper::nba_main()[3];
            Some(row)
        },
        paper_reference: None,
        quick_windows: WindowCap {
            train: 256,
            valid: 64,
            test: 64,
        },
        notes: &[],
        extra_variants: NBA_EXTRA,
        extra_tables: Some(ExtraTables::Nba),
    },
    Target {
        name: "trajnet",
        results: "trajnet",
        dataset: "trajnet",
        splits: &["real"],
        models: &["autobot"],
        data: |group| {
            DataSpec::Trajnet(TrajnetSpec {
                group: group.into(),
                ..Default::default()
            })
        },
        paper: |_, _| Some(paper::trajnet()),
        paper_reference: None,
        quick_windows: WindowCap {
            train: 256,
            valid: 64,
            test: 64,
        },
        notes: &[],
        extra_variants: &[],
        extra_tables: Some(ExtraTables::Trajnet),
    },
];

/// The target called `name`.
pub fn target(name: &str) -> Result<&'static Target> {
    TARGETS.iter().find(|t| t.name == name).with_context(|| {
        format!(
            "unknown reproduce target `{name}`; expected one of {}",
            TARGETS
                .iter()
                .map(|t| t.name)
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

/// How big a reproduction is (the default: the original's schedule on every window).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Profile {
    /// Few windows, one epoch, one evaluation repeat.
    pub quick: bool,
    /// Epochs (None: the model's original schedule).
    pub epochs: Option<usize>,
    /// Early stopping: stop when the validation loss has not improved for this many epochs
    /// (None: the original's, i.e. train every epoch). Applied identically to B and B+SSWNP.
    pub patience: Option<usize>,
    /// Evaluation repeats (None: the model's own).
    pub repeats: Option<usize>,
    /// Skip non-finite steps instead of stopping (counted in every table).
    pub skip_non_finite: bool,
    /// Clip the gradient norm of both variants (None: the original's, usually no clipping).
    pub grad_clip_norm: Option<f32>,
    /// Window cap of a learning run shorter than the paper's (None: every window).
    pub max_windows: Option<WindowCap>,
    /// Backward passes per optimiser step (None: the model's own): the step's scenes
    /// (`batch_size × grad_accumulation`) in that many batches whose gradients are summed, the
    /// same step for a model whose loss sums over scenes, with less memory per pass.
    pub passes: Option<usize>,
    /// Selection rule of training (None: the model's own, the lowest validation loss); set,
    /// the validation minADE@K is on (K = 20 where the schedule had none), so both rules'
    /// models are kept.
    pub selection: Option<Selection>,
}

impl Profile {
    /// Folder name of this profile's runs: `full`, `quick`, `e32`, `e500-p20`, ...
    pub fn tag(&self) -> String {
        if self.quick {
            return "quick".into();
        }
        let mut t = String::new();
        if let Some(w) = self.max_windows {
            t += &format!("w{}", w.train);
        }
        if let Some(e) = self.epochs {
            if !t.is_empty() {
                t.push('-');
            }
            t += &format!("e{e}");
        }
        if let Some(p) = self.patience {
            if !t.is_empty() {
                t.push('-');
            }
            t += &format!("p{p}");
        }
        if self.skip_non_finite {
            if !t.is_empty() {
                t.push('-');
            }
            t += "skipnan";
        }
        if let Some(c) = self.grad_clip_norm {
            if !t.is_empty() {
                t.push('-');
            }
            t += &format!("clip{c}");
        }
        if let Some(n) = self.passes {
            if !t.is_empty() {
                t.push('-');
            }
            t += &format!("pass{n}");
        }
        if let Some(sel) = self.selection {
            if !t.is_empty() {
                t.push('-');
            }
            t += match sel {
                Selection::ValidLoss => "selloss",
                Selection::ValidMinAde => "selade",
            };
        }
        if t.is_empty() { "full".into() } else { t }
    }
}

/// Options of one `reproduce`, for the models of the registry `R`.
pub struct Args<R> {
    pub target: &'static Target,
    pub models: Vec<String>,
    pub splits: Vec<String>,
    pub seeds: Vec<u64>,
    /// Variants to train (the tables read whatever has finished).
    pub variants: Vec<String>,
    pub profile: Profile,
    /// Rebuild the tables from finished runs only, training nothing.
    pub tables_only: bool,
    /// Which selection rule's model the tables report (None: each run's training rule).
    pub table_selection: Option<Selection>,
    /// Print one self-contained command per pending run instead of training (for a cluster
    /// scheduler; every run stays resumable in its own directory).
    pub plan: bool,
    /// Retrain diverged runs (from their last complete epoch) instead of skipping them.
    pub retry_diverged: bool,
    pub data_dir: PathBuf,
    pub out_dir: PathBuf,
    pub runs_dir: PathBuf,
    pub device: Device,
    pub device_name: String,
    pub models_of: std::marker::PhantomData<fn() -> R>,
}

/// The models a `reproduce` trains: those given (any registered model: a target's data and
/// variants apply to every predictor), else the target's own that the registry knows.
pub fn pick_models<R: Registry>(t: &Target, given: Vec<String>) -> Result<Vec<String>> {
    let known = R::names();
    if given.is_empty() {
        let own: Vec<String> = t
            .models
            .iter()
            .filter(|m| known.contains(m))
            .map(|m| m.to_string())
            .collect();
        if own.is_empty() {
            bail!(
                "reproduce {}: none of its models ({}) is registered here; name yours with --models (registered: {})",
                t.name,
                t.models.join(", "),
                known.join(", ")
            );
        }
        return Ok(own);
    }
    for g in &given {
        if !known.contains(&g.as_str()) {
            bail!(
                "--models: unknown model `{g}`; expected one of {}",
                known.join(", ")
            );
        }
    }
    Ok(given)
}

/// The experiment of one (model, split, variant, seed), as `train --config` would read it.
pub fn experiment<R: Registry>(
    t: &Target,
    model: &str,
    split: &str,
    variant: &str,
    seed: u64,
    p: &Profile,
) -> Result<Experiment<R>> {
    let spec = R::named(model)?;
    let mut data = (t.data)(split);
    if p.quick {
        data.set_max_windows(Some(t.quick_windows));
    } else if p.max_windows.is_some() {
        data.set_max_windows(p.max_windows);
    }
    let ol = paper::omega_lambda(t.dataset, split)
        .with_context(|| format!("no paper ω/λ for {} {split}", t.dataset))?;
    let v = variants(t)
        .into_iter()
        .find(|v| v.name == variant)
        .with_context(|| format!("reproduce {}: unknown variant {variant}", t.name))?;
    let sswnp = v.sswnp.map(|v| SswnpSection {
        omega: Some(v.omega.unwrap_or(ol.omega)),
        lambda: Some(ol.lambda),
        noise_prediction: v.noise_prediction,
        views: v.views,
        anchor: v.anchor,
        ..Default::default()
    });
    let mut exp = Experiment {
        name: format!("{}-{model}-{split}-{variant}-seed{seed}", t.name),
        model: spec,
        data,
        sswnp,
        training: None,
        eval: EvalSection::default(),
    };
    let mut training = exp.training();
    training.seed = seed;
    if p.quick {
        training.epochs = 1;
        exp.eval.repeats = Some(1);
    }
    if let Some(e) = p.epochs {
        training.epochs = e;
    }
    training.lr *= v.lr_scale;
    if let Some(sel) = p.selection {
        training.selection = sel;
        if training.valid_k == 0 {
            // The metric both rules need; drawn on the validation part only, so the training
            // steps (reseeded every step) are unchanged.
            training.valid_k = 20;
        }
    }
    if p.patience.is_some() {
        training.early_stopping_patience = p.patience;
    }
    if p.skip_non_finite {
        training.non_finite = sswnp::train::NonFinitePolicy::Skip;
    }
    if p.grad_clip_norm.is_some() {
        training.grad_clip_norm = p.grad_clip_norm;
    }
    if p.repeats.is_some() {
        exp.eval.repeats = p.repeats;
    }
    if let Some(n) = p.passes {
        if !exp.model.sums_over_scenes()? {
            bail!(
                "--passes: {model}'s loss is a mean over the batch, so summing the gradients of \
                 smaller batches would change the step; only models whose loss sums over scenes \
                 (graph-tern) take it"
            );
        }
        let step = training.batch_size * training.grad_accumulation;
        if n == 0 || step % n != 0 {
            bail!("--passes {n}: must divide the {step} scenes of one {model} optimiser step");
        }
        training.batch_size = step / n;
        training.grad_accumulation = n;
    }
    exp.training = Some(training);
    Ok(exp)
}

fn run_dir<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
    seed: u64,
) -> PathBuf {
    split_dir(a, model, split).join(format!("{variant}-seed{seed}"))
}

/// What happened to one run this time.
enum Outcome {
    Skipped,
    Trained,
    Diverged,
}

fn run_one<R: Registry>(
    a: &Args<R>,
    exp: &Experiment<R>,
    dir: &Path,
    label: &str,
) -> Result<Outcome> {
    let resolved = exp.clone().resolved()?;
    let same_config = crate::experiment::load::<R>(&dir.join("config.ron"))
        .ok()
        .is_some_and(|old| old == resolved);
    match read_summary(dir).filter(|_| same_config) {
        Some(s) if a.retry_diverged && s.diverged.is_some() => {
            let d = s.diverged.as_ref().expect("checked");
            println!(
                "[{label}] diverged earlier ({} at epoch {}, step {}): training it again",
                d.what(),
                d.epoch,
                d.step
            );
            let old = dir.join("summary.json");
            std::fs::rename(&old, dir.join("summary-diverged.json"))
                .with_context(|| format!("setting aside {}", old.display()))?;
        }
        Some(_) => {
            println!("[{label}] finished earlier: skipped ({})", dir.display());
            return Ok(Outcome::Skipped);
        }
        None => {}
    }
    let resume = same_config && sswnp::train::last_checkpoint(dir).is_some();
    if resume {
        println!("[{label}] resuming an interrupted run in {}", dir.display());
    }
    let r = crate::run::train(TrainArgs {
        exp: &resolved,
        data_dir: &a.data_dir,
        run_dir: dir,
        resume,
        device: &a.device,
        label: label.into(),
        lines: true,
        kill_after_epoch: None,
    });
    match r {
        Ok(_) => {
            if let Err(e) = crate::plot::curves(dir, None) {
                eprintln!("[{label}] no curves plot: {e:#}");
            }
            Ok(Outcome::Trained)
        }
        Err(e) if read_summary(dir).is_some_and(|s| s.diverged.is_some()) => {
            eprintln!("[{label}] {e:#}");
            Ok(Outcome::Diverged)
        }
        Err(e) => Err(e),
    }
}

/// Runs `reproduce`.
pub fn run<R: Registry>(a: Args<R>) -> Result<()> {
    if a.target.models.is_empty() {
        bail!(
            "reproduce {}: no model of this table is registered yet",
            a.target.name
        );
    }
    let started = Instant::now();
    for model in &a.models {
        for split in &a.splits {
            for &seed in &a.seeds {
                for variant in variants(a.target)
                    .iter()
                    .map(|v| v.name)
                    .filter(|v| a.variants.iter().any(|w| w == v))
                {
                    let exp = experiment::<R>(a.target, model, split, variant, seed, &a.profile)?;
                    let dir = run_dir(&a, model, split, variant, seed);
                    let label = format!("{}/{model}/{split}/{variant}/seed{seed}", a.target.name);
                    if a.tables_only {
                        continue;
                    }
                    if a.plan {
                        if !is_finished(&exp, &dir) {
                            println!("{}", plan_command(&a, model, split, variant, seed));
                        }
                        continue;
                    }
                    match run_one(&a, &exp, &dir, &label)? {
                        Outcome::Skipped => {}
                        Outcome::Trained | Outcome::Diverged => {
                            // Tables after every run: an interrupted reproduction keeps all
                            // that finished.
                            write_tables(&a, model, started.elapsed().as_secs_f64())?;
                        }
                    }
                }
            }
            if a.plan {
                continue;
            }
            if let Err(e) = robustness(&a, model, split) {
                eprintln!(
                    "[{}/{model}/{split}] no robustness curve: {e:#}",
                    a.target.name
                );
            }
        }
        if !a.plan {
            write_tables(&a, model, started.elapsed().as_secs_f64())?;
        }
    }
    Ok(())
}

/// Whether `dir` holds a finished run of `exp` (a summary written for the same config).
fn is_finished<R: Registry>(exp: &Experiment<R>, dir: &Path) -> bool {
    let same = match (
        crate::experiment::load::<R>(&dir.join("config.ron")),
        exp.clone().resolved(),
    ) {
        (Ok(old), Ok(new)) => old == new,
        _ => false,
    };
    same && read_summary(dir).is_some()
}

/// The command that trains exactly one run of this reproduction (and rebuilds the tables from
/// every finished run after it): what `--plan` prints.
fn plan_command<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
    seed: u64,
) -> String {
    format!(
        "{} reproduce {}{} --models {model} --splits {split} --variants {variant} --seed {seed} --data-dir {} --runs-dir {} --out-dir {}",
        crate::cli::program(),
        a.target.name,
        profile_flags(&a.profile),
        a.data_dir.display(),
        a.runs_dir.display(),
        a.out_dir.display()
    )
}

/// One finished run as the table sees it.
#[derive(Clone, Debug)]
struct Finished {
    seed: u64,
    dir: PathBuf,
    summary: TrainSummary,
}

/// The finished runs of one (model, split, variant), over every seed found on disk.
fn finished<R: Registry>(a: &Args<R>, model: &str, split: &str, variant: &str) -> Vec<Finished> {
    let dir = split_dir(a, model, split);
    let prefix = format!("{variant}-seed");
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(seed) = name
            .strip_prefix(&prefix)
            .and_then(|s| s.parse::<u64>().ok())
        else {
            continue;
        };
        // A run counts only if it is the experiment this profile generates.
        let Ok(want) = experiment::<R>(a.target, model, split, variant, seed, &a.profile) else {
            continue;
        };
        let run = e.path();
        let same = crate::experiment::load(&run.join("config.ron"))
            .ok()
            .is_some_and(|c| Some(c) == want.clone().resolved().ok());
        if let (true, Some(summary)) = (same, read_summary(&run)) {
            out.push(Finished {
                seed,
                dir: run,
                summary,
            });
        }
    }
    out.sort_by_key(|f| f.seed);
    out
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, if v.len() > 1 { var.sqrt() } else { 0.0 })
}

/// `mean ± std` (the mean alone for one value), signed for differences.
fn fmt_mean_std(v: &[f64], signed: bool) -> String {
    if v.is_empty() {
        return "–".into();
    }
    let (m, s) = mean_std(v);
    let m = if signed {
        format!("{m:+.3}")
    } else {
        format!("{m:.3}")
    };
    if v.len() > 1 {
        format!("{m} ± {s:.3}")
    } else {
        m
    }
}

fn fmt_ms(v: &[f64]) -> String {
    fmt_mean_std(v, false)
}

/// One table cell: the numbers of the runs that did not diverge, and the runs that did.
#[derive(Default)]
struct Cell {
    ade: Vec<f64>,
    fde: Vec<f64>,
    seeds: Vec<u64>,
    best_epochs: Vec<usize>,
    last_epochs: Vec<usize>,
    skipped_steps: usize,
    diverged: Vec<String>,
    epoch_s: Vec<f64>,
    wall_s: f64,
}

impl Cell {
    fn from(runs: &[Finished], selection: Option<Selection>) -> Self {
        let mut c = Cell::default();
        for f in runs {
            c.wall_s += f.summary.wall_s;
            if let Some(d) = &f.summary.diverged {
                c.diverged.push(format!(
                    "seed {}: {} non-finite at epoch {} step {}",
                    f.seed,
                    d.what(),
                    d.epoch,
                    d.step
                ));
                continue;
            }
            let (Some(fit), Some(test), Some(best)) = (
                &f.summary.fit,
                f.summary.test_under(selection),
                f.summary.best_epoch_under(selection),
            ) else {
                continue;
            };
            c.ade.push(test.min_ade);
            c.fde.push(test.min_fde);
            c.seeds.push(f.seed);
            c.best_epochs.push(best);
            c.last_epochs.push(fit.last_epoch);
            c.skipped_steps += fit.skipped_steps;
            if f.summary.epoch_s > 0.0 {
                c.epoch_s.push(f.summary.epoch_s);
            }
        }
        c
    }

    /// `ADE / FDE`, marked when a run of the cell diverged or skipped steps.
    fn text(&self) -> String {
        let mut s = if self.ade.is_empty() {
            "–".to_string()
        } else {
            format!("{} / {}", fmt_ms(&self.ade), fmt_ms(&self.fde))
        };
        if !self.diverged.is_empty() {
            s += &format!(" **†{} diverged**", self.diverged.len());
        }
        if self.skipped_steps > 0 {
            s += &format!(" ‡{} steps skipped", self.skipped_steps);
        }
        s
    }
}

/// Per-seed differences `S − B` over the seeds both variants finished.
fn paired(b: &Cell, s: &Cell) -> (Vec<f64>, Vec<f64>) {
    let mut da = Vec::new();
    let mut df = Vec::new();
    for (i, seed) in s.seeds.iter().enumerate() {
        if let Some(j) = b.seeds.iter().position(|x| x == seed) {
            da.push(s.ade[i] - b.ade[j]);
            df.push(s.fde[i] - b.fde[j]);
        }
    }
    (da, df)
}

fn fmt_diff(v: &[f64]) -> String {
    fmt_mean_std(v, true)
}

fn pct(ours: &[f64], reference: &[f64]) -> String {
    if ours.is_empty() || reference.is_empty() {
        return "–".into();
    }
    format!(
        "{:+.1}%",
        paper::rel_pct(mean_std(ours).0, mean_std(reference).0)
    )
}

fn commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

fn write_tables<R: Registry>(a: &Args<R>, model: &str, wall: f64) -> Result<()> {
    let t = a.target;
    let out = if a.profile.quick {
        a.out_dir.join(t.results).join("quick")
    } else {
        a.out_dir.join(t.results)
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let sample = experiment::<R>(t, model, t.splits[0], "B", 0, &a.profile)?;
    let training = sample.training();
    let data_line = match &sample.data {
        DataSpec::Nba(n) => Some(n.describe(&a.data_dir).to_string()),
        DataSpec::Trajnet(t) => Some(t.describe()),
        _ => None,
    };
    // (runs, seconds) of every finished run of the table, whenever it was trained; the seconds are
    // those of each run's last process (`wall_s`), not of the processes it resumed from.
    let runs_wall = t
        .splits
        .iter()
        .flat_map(|split| variants(t).into_iter().map(move |v| (split, v)))
        .flat_map(|(split, v)| finished(a, model, split, v.name))
        .fold((0usize, 0f64), |(n, w), f| (n + 1, w + f.summary.wall_s));
    let mut md = String::new();
    writeln!(md, "# {model} on {}: baseline (B) vs B+SSWNP", t.dataset)?;
    writeln!(md)?;
    writeln!(
        md,
        "- profile: **{}**{}",
        a.profile.tag(),
        if a.profile.quick {
            " (capped windows, 1 epoch: a smoke test, NOT comparable with the paper)".to_string()
        } else if let Some(w) = a.profile.max_windows {
            format!(
                " (at most {}/{}/{} train/valid/test windows per split, evenly spaced: a learning run, NOT comparable with the paper)",
                w.train, w.valid, w.test
            )
        } else {
            String::new()
        }
    )?;
    if let Some(d) = data_line {
        writeln!(md, "- data: {d}")?;
    }
    writeln!(
        md,
        "- training: {} epochs max, gradient clipping: {}, early stopping: {}, non-finite steps: {:?}; the same for B and B+SSWNP",
        training.epochs,
        training
            .grad_clip_norm
            .map(|c| format!("norm {c}"))
            .unwrap_or_else(|| "none".into()),
        training
            .early_stopping_patience
            .map(|p| format!(
                "after {p} epochs without a {}",
                selection_words(training.selection, training.valid_k).replace("lowest", "lower")
            ))
            .unwrap_or_else(|| "none (the original's schedule)".into()),
        training.non_finite
    )?;
    writeln!(
        md,
        "- evaluation: the model's own protocol (see `{} eval`), selection: **{}**{}; device: {}",
        crate::cli::program(),
        selection_words(
            a.table_selection.unwrap_or(training.selection),
            training.valid_k
        ),
        if a.table_selection.is_some_and(|s| s != training.selection) {
            format!(
                " (the model each run kept under that rule; training stopped early on the {})",
                selection_words(training.selection, training.valid_k)
            )
        } else {
            String::new()
        },
        a.device_name
    )?;
    if let Some(cap) = a.profile.max_windows {
        match schedule_estimate(a, model, cap) {
            Ok(line) => writeln!(md, "- {line}")?,
            Err(e) => eprintln!("[{}/{model}] no schedule estimate: {e:#}", t.name),
        }
    }
    writeln!(
        md,
        "- written at commit {} by `{} reproduce {}{}{}{}{} --models {model}` (the processes that finished the {} runs below: {:.0} s of training and test evaluation in all; a resumed run counts only its last process, its s/epoch every epoch; this invocation: {wall:.0} s); every run directory is under `{}`",
        commit(),
        crate::cli::program(),
        t.name,
        profile_flags(&a.profile),
        // The table holds every finished run of its splits; the flag names what this
        // invocation trained.
        if a.splits.len() == t.splits.len() {
            String::new()
        } else {
            format!(" --splits {}", a.splits.join(","))
        },
        match a.seeds.as_slice() {
            [0] => String::new(),
            s => format!(" --seeds {}", s.len()),
        },
        if a.variants.len() == variants(t).len() {
            String::new()
        } else {
            format!(" --variants {}", a.variants.join(","))
        },
        runs_wall.0,
        runs_wall.1,
        a.runs_dir
            .join(t.name)
            .join(a.profile.tag())
            .join(model)
            .display()
    )?;
    writeln!(
        md,
        "- paper: `shared/design/paper-tables.md` (the SSWNP paper); RD = relative difference of B+SSWNP against B (negative: SSWNP lower = better)"
    )?;
    for (_, note) in t.notes.iter().filter(|(m, _)| *m == model) {
        writeln!(md, "- {note}")?;
    }
    writeln!(
        md,
        "- cells: mean ± std over seeds; paired S − B: per-seed differences, mean ± std; Col-I / Col-II: TrajNet++ collision rates of the first of K i.i.d. decoder samples on the test part (`eval --protocol decode`; 0.1 m radius; every evaluated agent as primary where the data names none), mean over seeds; † a run diverged (its numbers are left out, see the list below); ‡ steps skipped on non-finite values"
    )?;
    writeln!(md)?;
    let paper_label = match t.paper_reference {
        Some(r) => format!("paper {r} "),
        None => "paper ".to_string(),
    };
    writeln!(
        md,
        "| split | ω/λ | seeds | {paper_label}B | {paper_label}B+SSWNP | {paper_label}RD ADE/FDE | our B | our B+SSWNP | our RD ADE/FDE | paired S − B ADE | paired S − B FDE | Col-I / Col-II % B | Col-I / Col-II % S | best epochs B / S | epochs run B / S | s/epoch B / S |"
    )?;
    writeln!(md, "|{}", "---|".repeat(16))?;
    let mut csv = String::from(
        "target,model,split,omega,lambda,profile,max_epochs,seeds_b,seeds_s,paper_b_ade,paper_b_fde,paper_s_ade,paper_s_fde,b_ade,b_ade_std,b_fde,b_fde_std,s_ade,s_ade_std,s_fde,s_fde_std,paired_ade,paired_ade_std,paired_fde,paired_fde_std,b_col1,b_col2,s_col1,s_col2,b_best_epochs,s_best_epochs,b_last_epochs,s_last_epochs,b_diverged,s_diverged,b_skipped_steps,s_skipped_steps,b_epoch_s,s_epoch_s,paper_model,paper_source\n",
    );
    let mut notes = Vec::new();
    for split in t.splits {
        let b = Cell::from(&finished(a, model, split, "B"), a.table_selection);
        let s = Cell::from(&finished(a, model, split, "B+SSWNP"), a.table_selection);
        if b.seeds.is_empty()
            && s.seeds.is_empty()
            && b.diverged.is_empty()
            && s.diverged.is_empty()
        {
            continue;
        }
        for d in b.diverged.iter().map(|d| format!("{split} B {d}")) {
            notes.push(d);
        }
        for d in s.diverged.iter().map(|d| format!("{split} B+SSWNP {d}")) {
            notes.push(d);
        }
        let ol = paper::omega_lambda(t.dataset, split);
        let p = (t.paper)(model, split);
        let (da, df) = paired(&b, &s);
        let join = |v: &[usize]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        // A variant with no finished run reads "–" in the table, as its other cells do.
        let epochs_md = |v: &[usize]| {
            if v.is_empty() {
                "–".to_string()
            } else {
                join(v)
            }
        };
        let ep = |c: &Cell| {
            if c.epoch_s.is_empty() {
                "–".to_string()
            } else {
                format!("{:.1}", mean_std(&c.epoch_s).0)
            }
        };
        let (bc, bc_csv) = collision_text(a, model, split, B.name)?;
        let (sc, sc_csv) = collision_text(a, model, split, SSWNP.name)?;
        let csv_col = |c: String| if c.is_empty() { ",".to_string() } else { c };
        writeln!(
            md,
            "| {split} | {} | {} / {} | {} | {} | {} | {} | {} | {} / {} | {} | {} | {bc} | {sc} | {} / {} | {} / {} | {} / {} |",
            ol.map(|o| format!("{}/{}", o.omega, o.lambda))
                .unwrap_or_default(),
            b.seeds.len(),
            s.seeds.len(),
            p.map(|p| format!("{} / {}", p.baseline.ade, p.baseline.fde))
                .unwrap_or("–".into()),
            p.map(|p| format!("{} / {}", p.sswnp.ade, p.sswnp.fde))
                .unwrap_or("–".into()),
            p.map(|p| format!(
                "{:+.1}% / {:+.1}%",
                paper::rel_pct(p.sswnp.ade, p.baseline.ade),
                paper::rel_pct(p.sswnp.fde, p.baseline.fde)
            ))
            .unwrap_or("–".into()),
            b.text(),
            s.text(),
            pct(&s.ade, &b.ade),
            pct(&s.fde, &b.fde),
            fmt_diff(&da),
            fmt_diff(&df),
            epochs_md(&b.best_epochs),
            epochs_md(&s.best_epochs),
            epochs_md(&b.last_epochs),
            epochs_md(&s.last_epochs),
            ep(&b),
            ep(&s),
        )?;
        let o = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
        let ms = |v: &[f64]| {
            if v.is_empty() {
                (String::new(), String::new())
            } else {
                let (m, s) = mean_std(v);
                (format!("{m:.4}"), format!("{s:.4}"))
            }
        };
        let (ba, bas) = ms(&b.ade);
        let (bf, bfs) = ms(&b.fde);
        let (sa, sas) = ms(&s.ade);
        let (sf, sfs) = ms(&s.fde);
        let (pa, pas) = ms(&da);
        let (pf, pfs) = ms(&df);
        writeln!(
            csv,
            "{},{model},{split},{},{},{},{},{},{},{},{},{},{},{ba},{bas},{bf},{bfs},{sa},{sas},{sf},{sfs},{pa},{pas},{pf},{pfs},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            t.name,
            o(ol.map(|o| o.omega)),
            o(ol.map(|o| o.lambda)),
            a.profile.tag(),
            training.epochs,
            b.seeds.len(),
            s.seeds.len(),
            o(p.map(|p| p.baseline.ade)),
            o(p.map(|p| p.baseline.fde)),
            o(p.map(|p| p.sswnp.ade)),
            o(p.map(|p| p.sswnp.fde)),
            csv_col(bc_csv),
            csv_col(sc_csv),
            join(&b.best_epochs).replace(',', ";"),
            join(&s.best_epochs).replace(',', ";"),
            join(&b.last_epochs).replace(',', ";"),
            join(&s.last_epochs).replace(',', ";"),
            b.diverged.len(),
            s.diverged.len(),
            b.skipped_steps,
            s.skipped_steps,
            ms(&b.epoch_s).0,
            ms(&s.epoch_s).0,
            match (p, t.paper_reference) {
                (None, _) => String::new(),
                (Some(_), Some(r)) => r.to_string(),
                (Some(_), None) => model.to_string(),
            },
            match (p, t.paper_reference) {
                (None, _) => "none: not a model or split of the paper".to_string(),
                (Some(_), Some(r)) => format!(
                    "shared/design/paper-tables.md: {r}'s row; {model} is not a paper model (reference only)"
                ),
                (Some(_), None) => "shared/design/paper-tables.md".to_string(),
            },
        )?;
        if let Err(e) = plot_valid_curves(a, model, split, &out) {
            eprintln!(
                "[{}/{model}/{split}] no validation-curve plot: {e:#}",
                t.name
            );
        }
    }
    if !notes.is_empty() {
        writeln!(md)?;
        writeln!(md, "Diverged runs (stopped on the first non-finite value):")?;
        for n in notes {
            writeln!(md, "- {n}")?;
        }
    }
    match t.extra_tables {
        Some(ExtraTables::Nba) => nba_tables(a, model, &mut md)?,
        Some(ExtraTables::Trajnet) => trajnet_tables(a, model, &mut md)?,
        Some(ExtraTables::Study) => study_tables(a, model, &mut md)?,
        None => {}
    }
    noisy_environment_section(a, model, &out, &mut md)?;
    // One file per profile: a table of one recipe never replaces another's.
    let stem = match a.profile.tag().as_str() {
        "full" | "quick" => model.to_string(),
        tag => format!("{model}-{tag}"),
    };
    let mut md_path = out.join(format!("{stem}.md"));
    // A table is rebuilt from the runs on this machine: one that cites fewer runs than the
    // table already there (a new user's two splits against a committed five) must not replace
    // it. It goes beside its runs instead.
    if let Some(old) = std::fs::read_to_string(&md_path)
        .ok()
        .and_then(|t| cited_runs(&t))
        .filter(|old| *old > runs_wall.0)
    {
        let beside = a.runs_dir.join(t.name).join(a.profile.tag());
        std::fs::create_dir_all(&beside)
            .with_context(|| format!("creating {}", beside.display()))?;
        println!(
            "{} cites {old} finished runs and this table {}: it is kept as it is, and this table goes beside the runs",
            md_path.display(),
            runs_wall.0
        );
        md_path = beside.join(format!("{stem}.md"));
    }
    let csv_path = md_path.with_extension("csv");
    // Beside and renamed, so a crash never truncates an earlier complete table.
    for (path, text) in [(&md_path, &md), (&csv_path, &csv)] {
        let tmp = path.with_extension("partial");
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    }
    println!("{md}");
    println!("wrote {} and {}", md_path.display(), csv_path.display());
    Ok(())
}

/// How many finished runs a written table says it holds (its header's "… N runs below").
fn cited_runs(table: &str) -> Option<usize> {
    let head = &table[..table.find(" runs below")?];
    head.rsplit(' ').next()?.parse().ok()
}

/// The original schedule's cost on this device, extrapolated from a window-capped learning run:
/// its mean epoch time per training window, times the full training part's windows and the
/// original's epoch count. Epoch time here includes the validation pass, which shrinks with the
/// cap too, so the per-window scaling holds for both.
fn schedule_estimate<R: Registry>(a: &Args<R>, model: &str, cap: WindowCap) -> Result<String> {
    let t = a.target;
    let split = t.splits[0];
    let full = experiment::<R>(t, model, split, B.name, 0, &Profile::default())?;
    let epochs = full.training().epochs;
    let windows = crate::datasource::load(&full.data, &a.data_dir)?
        .train
        .len();
    let per_variant = |v: &str| -> Option<f64> {
        let runs = finished(a, model, split, v);
        let s: Vec<f64> = runs
            .iter()
            .map(|f| f.summary.epoch_s)
            .filter(|s| *s > 0.0)
            .collect();
        (!s.is_empty()).then(|| s.iter().sum::<f64>() / s.len() as f64)
    };
    let scale = windows as f64 / cap.train.min(windows).max(1) as f64;
    let parts: Vec<String> = [B.name, SSWNP.name]
        .into_iter()
        .filter_map(|v| {
            let full = per_variant(v)? * scale;
            Some(format!(
                "{v}: one epoch ≈ {:.1} min, {epochs} epochs ≈ {:.1} h",
                full / 60.0,
                full * epochs as f64 / 3600.0
            ))
        })
        .collect();
    if parts.is_empty() {
        bail!("no finished run yet");
    }
    Ok(format!(
        "estimate of the original schedule on this device ({}), over all {windows} training windows of {split}: {} (these runs' mean s/epoch × {scale:.1}, the full training part over the cap; the epoch times are as measured, under whatever else shared the machine; no GPU measured here)",
        a.device_name,
        parts.join("; ")
    ))
}

fn profile_flags(p: &Profile) -> String {
    let mut s = String::new();
    if p.quick {
        s += " --quick";
    }
    if let Some(w) = p.max_windows {
        s += &format!(" --max-windows {},{},{}", w.train, w.valid, w.test);
    }
    if let Some(e) = p.epochs {
        s += &format!(" --epochs {e}");
    }
    if let Some(pt) = p.patience {
        s += &format!(" --patience {pt}");
    }
    if p.skip_non_finite {
        s += " --skip-non-finite";
    }
    if let Some(c) = p.grad_clip_norm {
        s += &format!(" --grad-clip-norm {c}");
    }
    if let Some(n) = p.passes {
        s += &format!(" --passes {n}");
    }
    if let Some(r) = p.repeats {
        s += &format!(" --repeats {r}");
    }
    if let Some(sel) = p.selection {
        s += &format!(" --selection {}", sel.label());
    }
    s
}

/// What a selection rule keeps, in words.
fn selection_words(sel: Selection, k: usize) -> String {
    match sel {
        Selection::ValidLoss => "lowest validation loss".into(),
        Selection::ValidMinAde => format!("lowest validation minADE@{k}"),
    }
}

/// Every validation curve of both variants, every seed, on one split: the loss in
/// `{model}-{profile}-{split}-valid.png`, each other metric the model logs (e.g. minADE@6) in
/// `{model}-{profile}-{split}-valid-{metric}.png`.
fn plot_valid_curves<R: Registry>(a: &Args<R>, model: &str, split: &str, out: &Path) -> Result<()> {
    let dir = split_dir(a, model, split);
    let mut runs = Vec::new();
    for (i, variant) in [B.name, SSWNP.name].iter().enumerate() {
        for f in finished(a, model, split, variant) {
            let run = dir.join(format!("{variant}-seed{}", f.seed));
            let curves: Vec<_> = sswnp::train::read_curves(&run)
                .into_iter()
                .filter(|c| c.split == "valid")
                .collect();
            runs.push((i, format!("{variant} seed {}", f.seed), curves));
        }
    }
    let mut metrics: Vec<String> = runs
        .iter()
        .flat_map(|(_, _, curves)| curves.iter().map(|c| c.metric.clone()))
        .collect();
    metrics.sort();
    metrics.dedup();
    for metric in metrics {
        let series: Vec<_> = runs
            .iter()
            .filter_map(|(i, label, curves)| {
                let c = curves.iter().find(|c| c.metric == metric)?;
                Some(crate::plot::Series {
                    label: label.clone(),
                    color: *i,
                    points: c.points.iter().map(|p| (p.epoch as f64, p.value)).collect(),
                })
            })
            .collect();
        let (file, title, y) = if metric == "Loss" {
            (
                format!("{model}-{}-{split}-valid.png", a.profile.tag()),
                "validation loss".to_string(),
                "validation L_tp".to_string(),
            )
        } else {
            let safe: String = metric
                .chars()
                .filter(|c| c.is_ascii_alphanumeric())
                .collect();
            (
                format!("{model}-{}-{split}-valid-{safe}.png", a.profile.tag()),
                format!("validation {metric}"),
                format!("validation {metric}"),
            )
        };
        crate::plot::lines(
            &out.join(file),
            &format!("{model} on {split}: {title} (B blue, B+SSWNP red)"),
            "epoch",
            &y,
            &series,
        )?;
    }
    Ok(())
}

/// The noisy test environment for the first seed's B and B+SSWNP of a split: minADE/minFDE at
/// test-noise levels 0, ω, 2ω (the split's training ω), 0.1, 0.2 and 0.5, as a table and a
/// curve in `results/<target>/robustness/`.
fn robustness<R: Registry>(a: &Args<R>, model: &str, split: &str) -> Result<()> {
    let seed = a.seeds[0];
    let dir = |v: &str| run_dir(a, model, split, v, seed);
    let (b, s) = (dir("B"), dir("B+SSWNP"));
    let ok = |d: &Path| read_summary(d).is_some_and(|x| x.test.is_some());
    if !(ok(&b) && ok(&s)) {
        return Ok(());
    }
    let omega = paper::omega_lambda(a.target.dataset, split).map_or(0.1, |o| o.omega);
    let mut levels = vec![0.0, omega, 2.0 * omega, 0.1, 0.2, 0.5];
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let eval = |run: &Path| {
        crate::run::eval::<R>(
            &crate::run::EvalArgs {
                source: crate::run::EvalSource::Run(run.to_path_buf()),
                part: "test".into(),
                req: crate::registry::EvalRequest {
                    seed,
                    repeats: a.profile.quick.then_some(1),
                    ..Default::default()
                },
                test_noise: levels.clone(),
                save_predictions: None,
                data_dir: a.data_dir.clone(),
            },
            &a.device,
        )
    };
    let (rb, rs) = (eval(&b)?, eval(&s)?);
    let out = a.out_dir.join(a.target.results).join(if a.profile.quick {
        "quick/robustness"
    } else {
        "robustness"
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let stem = format!("{model}-{}-{split}", a.profile.tag());
    let names = ["B".to_string(), "B+SSWNP".to_string()];
    let table = crate::run::robustness_table(&names, &rb, &rs);
    std::fs::write(
        out.join(format!("{stem}.txt")),
        format!(
            "{model} on {split}, seed {seed}, profile {}: test-time noise std in data units (the split's training ω = {omega})\n{table}",
            a.profile.tag()
        ),
    )?;
    crate::run::robustness_plot(&out.join(format!("{stem}.png")), &names, &rb, &rs)?;
    println!("{table}");
    Ok(())
}

/// The noisy-environment tables `robustness` wrote for this model's splits, with the paper's
/// clean/noisy figures where it gives them (its test-noise scale is not stated).
fn noisy_environment_section<R: Registry>(
    a: &Args<R>,
    model: &str,
    out: &Path,
    md: &mut String,
) -> Result<()> {
    let mut any = false;
    for split in a.target.splits {
        let path = out
            .join("robustness")
            .join(format!("{model}-{}-{split}.txt", a.profile.tag()));
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        if !any {
            writeln!(md)?;
            writeln!(
                md,
                "## Clean vs noisy test environment (first seed; test noise added to the observed past)"
            )?;
            if let Some((clean, noisy)) = paper::noisy_environment(model) {
                writeln!(md)?;
                writeln!(
                    md,
                    "Paper (test-noise scale not stated): clean B {} / {}, B+SSWNP {} / {}; noisy B {} / {}, B+SSWNP {} / {}.",
                    clean.baseline.ade,
                    clean.baseline.fde,
                    clean.sswnp.ade,
                    clean.sswnp.fde,
                    noisy.baseline.ade,
                    noisy.baseline.fde,
                    noisy.sswnp.ade,
                    noisy.sswnp.fde
                )?;
            }
            any = true;
        }
        writeln!(md)?;
        writeln!(md, "```text\n{}```", text)?;
    }
    Ok(())
}

/// An evaluation of a finished run kept in `file` beside its `best.bpk` (evaluated again when
/// older than it): `part` with `protocol` (`None`: the model's own).
fn cached_eval<R: Registry>(
    a: &Args<R>,
    run: &Path,
    seed: u64,
    part: &str,
    protocol: Option<&str>,
    file: &str,
) -> Result<crate::report::EvalJson> {
    let req = crate::registry::EvalRequest {
        seed,
        protocol: protocol.map(str::to_string),
        ..Default::default()
    };
    let source = crate::run::EvalSource::Run(run.to_path_buf());
    cached_eval_of(
        a,
        source,
        &run.join("best.bpk"),
        part,
        req,
        0.0,
        &run.join(file),
    )
}

/// `source`'s evaluation kept in `file` (evaluated again when older than `weights`), at
/// `test_noise` (data units added to the observed past; 0: the clean environment).
fn cached_eval_of<R: Registry>(
    a: &Args<R>,
    source: crate::run::EvalSource,
    weights: &Path,
    part: &str,
    req: crate::registry::EvalRequest,
    test_noise: f64,
    file: &Path,
) -> Result<crate::report::EvalJson> {
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let kept = || {
        std::fs::read_to_string(file)
            .map_err(anyhow::Error::from)
            .and_then(|t| Ok(serde_json::from_str(&t)?))
    };
    match (modified(file), modified(weights)) {
        (Some(f), Some(b)) if f >= b => {
            if let Ok(r) = kept() {
                return Ok(r);
            }
        }
        // A run carried without these weights (only its selected model is committed) keeps
        // the evaluations made where it was trained.
        (Some(_), None) => return kept(),
        _ => {}
    }
    let mut r = crate::run::eval::<R>(
        &crate::run::EvalArgs {
            source,
            part: part.into(),
            req,
            test_noise: vec![test_noise],
            save_predictions: None,
            data_dir: a.data_dir.clone(),
        },
        &a.device,
    )?;
    let r = r.pop().context("no evaluation result")?;
    let tmp = file.with_extension("partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&r)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, file).with_context(|| format!("writing {}", file.display()))?;
    Ok(r)
}

/// The model's own protocol on the validation part (`valid-eval.json`).
fn valid_eval<R: Registry>(a: &Args<R>, run: &Path, seed: u64) -> Result<crate::report::EvalJson> {
    cached_eval(a, run, seed, "valid", None, "valid-eval.json")
}

/// Col-I / Col-II (%) of a run's test part from the `decode` protocol (`test-decode-eval.json`);
/// `None` where the scenes have no neighbours.
fn test_collisions<R: Registry>(a: &Args<R>, run: &Path, seed: u64) -> Result<Option<(f64, f64)>> {
    let r = cached_eval(
        a,
        run,
        seed,
        "test",
        Some(crate::run::DECODE_PROTOCOL),
        "test-decode-eval.json",
    )?;
    Ok(r.collisions.map(|c| (c.col_i_percent, c.col_ii_percent)))
}

/// The run directories of one (model, split) of this profile.
fn split_dir<R: Registry>(a: &Args<R>, model: &str, split: &str) -> PathBuf {
    a.runs_dir
        .join(a.target.name)
        .join(a.profile.tag())
        .join(model)
        .join(split)
}

/// `eval_run(run directory, seed)` over a variant's finished runs that did not diverge, the
/// pairs it returns collected.
fn over_runs<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
    mut eval_run: impl FnMut(&Path, u64) -> Result<Option<(f64, f64)>>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let dir = split_dir(a, model, split);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for f in finished(a, model, split, variant)
        .iter()
        .filter(|f| f.summary.diverged.is_none())
    {
        if let Some((x, y)) = eval_run(&dir.join(format!("{variant}-seed{}", f.seed)), f.seed)? {
            xs.push(x);
            ys.push(y);
        }
    }
    Ok((xs, ys))
}

/// Mean Col-I / Col-II over a variant's finished runs (`–` without neighbours).
fn collision_text<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
) -> Result<(String, String)> {
    let (c1, c2) = over_runs(a, model, split, variant, |run, seed| {
        test_collisions(a, run, seed)
    })?;
    if c1.is_empty() {
        return Ok(("–".into(), String::new()));
    }
    let (m1, m2) = (mean_std(&c1).0, mean_std(&c2).0);
    Ok((format!("{m1:.2} / {m2:.2}"), format!("{m1:.4},{m2:.4}")))
}

/// `(ADE, FDE)` at the horizon labelled `label` of every finished run's test result.
fn at_horizon(runs: &[Finished], label: &str) -> (Vec<f64>, Vec<f64>) {
    runs.iter()
        .filter(|f| f.summary.diverged.is_none())
        .filter_map(|f| f.summary.test.as_ref())
        .filter_map(|t| {
            t.horizons
                .iter()
                .find(|h| h.label.as_deref() == Some(label))
        })
        .map(|h| (h.min_ade, h.min_fde))
        .unzip()
}

fn ade_fde(ade: &[f64], fde: &[f64]) -> String {
    if ade.is_empty() {
        "–".into()
    } else {
        format!("{} / {}", fmt_ms(ade), fmt_ms(fde))
    }
}

/// The paper's NBA tables beside ours: the four horizons, the ablation (B, B+SC, B+SC+NP) and
/// the choice of ω on held-out validation scenes.
fn nba_tables<R: Registry>(a: &Args<R>, model: &str, md: &mut String) -> Result<()> {
    let split = a.target.splits[0];
    let runs = |v: &str| finished(a, model, split, v);
    let label = |h: f64| format!("{h:.1} s");
    writeln!(md)?;
    writeln!(
        md,
        "## minADE/minFDE@20 at the paper's horizons (test part; mean ± std over seeds)"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| horizon | paper B | paper B+SSWNP | our B | our B+SSWNP | seeds B / S |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|")?;
    let (rb, rs) = (runs(B.name), runs(SSWNP.name));
    for (h, p) in paper::nba_main() {
        let (ba, bf) = at_horizon(&rb, &label(h));
        let (sa, sf) = at_horizon(&rs, &label(h));
        writeln!(
            md,
            "| {} | {} / {} | {} / {} | {} | {} | {} / {} |",
            label(h),
            p.baseline.ade,
            p.baseline.fde,
            p.sswnp.ade,
            p.sswnp.fde,
            ade_fde(&ba, &bf),
            ade_fde(&sa, &sf),
            ba.len(),
            sa.len()
        )?;
    }

    writeln!(md)?;
    writeln!(
        md,
        "## Ablation: B, B + spatial consistency (SC), B + SC + noise prediction (NP) (test part)"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "B+SC trains both views through L_sup without the noise head; B+SC+NP is B+SSWNP. Same ω/λ, schedule and seeds."
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| variant | horizon | paper ADE / FDE | our ADE / FDE | seeds |"
    )?;
    writeln!(md, "|---|---|---|---|---|")?;
    for (name, pa, pf) in paper::nba_ablation() {
        let ours = runs(if name == "B+SC+NP" { SSWNP.name } else { name });
        for (i, h) in paper::NBA_HORIZONS_S.iter().enumerate() {
            let (oa, of) = at_horizon(&ours, &label(*h));
            writeln!(
                md,
                "| {name} | {} | {} / {} | {} | {} |",
                label(*h),
                pa[i],
                pf[i],
                ade_fde(&oa, &of),
                oa.len()
            )?;
        }
    }

    writeln!(md)?;
    writeln!(
        md,
        "## Choice of ω: minADE/minFDE@20 at 4.0 s on the validation part"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "The original has no validation set; ours is the held-out block of the training scenes named in the data line. ω = 0 is the plain baseline (as in the paper); ω = 0.05 is B+SSWNP; λ is the paper's. The test part is never used to choose."
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| ω | paper val ADE / FDE | our val ADE / FDE | seeds | lowest ours |"
    )?;
    writeln!(md, "|---|---|---|---|---|")?;
    let mut rows = Vec::new();
    for (omega, p) in paper::nba_omega() {
        let variant = match omega {
            0.0 => B.name.to_string(),
            w if Some(w) == paper::omega_lambda(a.target.dataset, split).map(|o| o.omega) => {
                SSWNP.name.to_string()
            }
            w => format!("omega{w}"),
        };
        let (va, vf) = over_runs(a, model, split, &variant, |run, seed| {
            valid_eval(a, run, seed).map(|r| Some((r.min_ade, r.min_fde)))
        })?;
        rows.push((omega, p, va, vf));
    }
    let best = rows
        .iter()
        .filter(|r| !r.2.is_empty())
        .min_by(|x, y| mean_std(&x.2).0.total_cmp(&mean_std(&y.2).0))
        .map(|r| r.0);
    for (omega, p, va, vf) in &rows {
        writeln!(
            md,
            "| {omega} | {} / {} | {} | {} | {} |",
            p.ade,
            p.fde,
            ade_fde(va, vf),
            va.len(),
            if Some(*omega) == best { "**←**" } else { "" }
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::ModelSpec;

    fn quick() -> Profile {
        Profile {
            quick: true,
            ..Default::default()
        }
    }

    #[test]
    fn nba_ablation_and_omega_variants_change_only_their_sswnp_settings() {
        let t = target("nba").unwrap();
        let names: Vec<_> = variants(t).iter().map(|v| v.name).collect();
        assert_eq!(names, ["B", "B+SSWNP", "B+SC", "omega1", "omega0.1"]);
        let exp = |v: &str| experiment::<ModelSpec>(t, "groupnet", "nba", v, 3, &quick()).unwrap();
        let (b, s, sc, w1) = (exp("B"), exp("B+SSWNP"), exp("B+SC"), exp("omega1"));
        assert!(b.sswnp.is_none());
        let s_cfg = s.sswnp.clone().unwrap();
        assert_eq!((s_cfg.omega, s_cfg.lambda), (Some(0.05), Some(0.01)));
        assert!(s_cfg.consistency && s_cfg.noise_prediction);
        let sc_cfg = sc.sswnp.clone().unwrap();
        assert!(sc_cfg.consistency && !sc_cfg.noise_prediction);
        assert_eq!(sc_cfg.omega, Some(0.05));
        assert_eq!(w1.sswnp.clone().unwrap().omega, Some(1.0));
        // Same data, schedule and seed for every variant.
        for e in [&s, &sc, &w1] {
            assert_eq!(e.data, b.data);
            assert_eq!(e.training, b.training);
        }
        assert!(experiment::<ModelSpec>(t, "groupnet", "nba", "omega7", 0, &quick()).is_err());
        // Other targets train B and B+SSWNP only.
        assert_eq!(variants(target("eth").unwrap()).len(), 2);
    }

    /// The study's variants differ from B and B+SSWNP in exactly the setting they name, and a
    /// selection profile turns the validation minADE on and names its own run folder.
    #[test]
    fn study_variants_change_only_what_they_name() {
        let t = target("eth-study").unwrap();
        let names: Vec<_> = variants(t).iter().map(|v| v.name).collect();
        assert_eq!(
            names,
            [
                "B",
                "B+SSWNP",
                "B-lr2x",
                "S-Mean",
                "S-Mean-CleanLast",
                "B+SC-Mean"
            ]
        );
        let p = Profile {
            epochs: Some(100),
            patience: Some(15),
            grad_clip_norm: Some(10.0),
            selection: Some(Selection::ValidMinAde),
            ..Default::default()
        };
        assert_eq!(p.tag(), "e100-p15-clip10-selade");
        let exp = |v: &str| experiment::<ModelSpec>(t, "ssagcn", "zara1", v, 2, &p).unwrap();
        let (b, b2, s, mean, clean_last, sc) = (
            exp("B"),
            exp("B-lr2x"),
            exp("B+SSWNP"),
            exp("S-Mean"),
            exp("S-Mean-CleanLast"),
            exp("B+SC-Mean"),
        );
        let tb = b.training.clone().unwrap();
        assert_eq!(tb.selection, Selection::ValidMinAde);
        assert_eq!(
            tb.valid_k, 20,
            "SSAGCN's schedule has none: the profile turns it on"
        );
        assert_eq!(tb.early_stopping_patience, Some(15));
        let t2 = b2.training.clone().unwrap();
        assert_eq!(t2.lr, 2.0 * tb.lr);
        assert_eq!(sswnp::train::TrainingConfig { lr: tb.lr, ..t2 }, tb);
        assert!(b2.sswnp.is_none());
        let paper = s.sswnp.clone().unwrap();
        assert_eq!(
            (paper.views, paper.anchor),
            (ViewWeighting::Sum, NoisyAnchor::Noisy)
        );
        assert_eq!((paper.omega, paper.lambda), (Some(0.1), Some(0.1)));
        let m = mean.sswnp.clone().unwrap();
        assert_eq!(
            SswnpSection {
                views: ViewWeighting::Sum,
                ..m.clone()
            },
            paper
        );
        assert_eq!(m.views, ViewWeighting::Mean);
        let c = clean_last.sswnp.clone().unwrap();
        assert_eq!(
            SswnpSection {
                anchor: NoisyAnchor::Noisy,
                ..c.clone()
            },
            m
        );
        let n = sc.sswnp.clone().unwrap();
        assert_eq!(
            SswnpSection {
                noise_prediction: true,
                ..n.clone()
            },
            m
        );
        for e in [&s, &mean, &clean_last, &sc] {
            assert_eq!(e.training, b.training);
            assert_eq!(e.data, b.data);
        }
        // The study's tables are not eth's: they live in their own folder.
        assert_eq!(t.results, "eth/study");
    }

    /// The head's skill is the training L_ss of the selected epoch over ω², by hand; runs
    /// without a head have none.
    #[test]
    fn head_skill_is_the_epochs_l_ss_over_omega_squared() {
        let tmp = tempfile::tempdir().unwrap();
        let t = target("eth-study").unwrap();
        let write = |variant: &str| {
            let dir = tmp.path().join(variant);
            std::fs::create_dir_all(&dir).unwrap();
            let exp =
                experiment::<ModelSpec>(t, "ssagcn", "zara1", variant, 0, &Profile::default())
                    .unwrap();
            std::fs::write(
                dir.join("config.ron"),
                crate::experiment::to_ron(&exp.resolved().unwrap()),
            )
            .unwrap();
            std::fs::write(
                dir.join(sswnp::train::CURVES_CSV),
                "split,metric,epoch,value\ntrain,L_ss,1,0.05\ntrain,L_ss,2,0.004\n",
            )
            .unwrap();
            dir
        };
        // zara1: ω = 0.1, so ω² = 0.01.
        let s = write("S-Mean");
        assert!((head_skill::<ModelSpec>(&s, 2).unwrap() - 0.4).abs() < 1e-12);
        assert!((head_skill::<ModelSpec>(&s, 1).unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(head_skill::<ModelSpec>(&s, 3), None);
        assert_eq!(head_skill::<ModelSpec>(&write("B+SC-Mean"), 2), None);
        assert_eq!(head_skill::<ModelSpec>(&write("B"), 2), None);
    }

    /// The run count of a table's header, in the current wording and the older one.
    #[test]
    fn a_tables_header_says_how_many_runs_it_cites() {
        assert_eq!(
            cited_runs(
                "- written at commit x by `y` (the processes that finished the 12 runs below: 3502 s"
            ),
            Some(12)
        );
        assert_eq!(
            cited_runs("(training and test evaluation of the 30 runs below: 6711 s in all"),
            Some(30)
        );
        assert_eq!(cited_runs("# no header"), None);
    }

    /// `--plan` trains nothing and writes nothing; each printed command names one run, with the
    /// profile's flags, and reproduces that run's directory.
    #[test]
    fn a_plan_trains_nothing_and_names_one_run_per_command() {
        let tmp = tempfile::tempdir().unwrap();
        let (device_name, device) = crate::device::resolve(Some("flex")).unwrap();
        let a = Args {
            target: target("eth-study").unwrap(),
            models: vec!["ssagcn".into()],
            splits: vec!["zara1".into()],
            seeds: vec![0, 1],
            variants: vec!["B".into(), "S-Mean".into()],
            profile: Profile {
                epochs: Some(100),
                selection: Some(Selection::ValidMinAde),
                ..Default::default()
            },
            tables_only: false,
            table_selection: None,
            plan: true,
            retry_diverged: false,
            data_dir: tmp.path().join("no-data"),
            out_dir: tmp.path().join("results"),
            runs_dir: tmp.path().join("runs"),
            device,
            device_name,
            models_of: std::marker::PhantomData::<fn() -> ModelSpec>,
        };
        let cmd = plan_command(&a, "ssagcn", "zara1", "S-Mean", 1);
        assert!(
            cmd.starts_with("cargo xtask reproduce eth-study --epochs 100 --selection min-ade ")
                && cmd.contains("--splits zara1 --variants S-Mean --seed 1 "),
            "{cmd}"
        );
        // No data directory is read: a plan needs none.
        run(a).unwrap();
        assert!(!tmp.path().join("runs").exists() && !tmp.path().join("results").exists());
    }

    /// `--passes` splits Graph-TERN's 128-window step and keeps its scene count; it names its
    /// own run folder; a model whose loss is a mean refuses it.
    #[test]
    fn passes_split_a_summed_step_and_only_a_summed_one() {
        let t = target("eth").unwrap();
        let training = |passes| {
            let p = Profile {
                epochs: Some(32),
                grad_clip_norm: Some(100.0),
                passes,
                ..Default::default()
            };
            experiment::<ModelSpec>(t, "graph-tern", "eth", "B", 0, &p).map(|e| {
                let c = e.training();
                (c.batch_size, c.grad_accumulation, p.tag())
            })
        };
        assert_eq!(training(None).unwrap(), (16, 8, "e32-clip100".into()));
        assert_eq!(
            training(Some(1)).unwrap(),
            (128, 1, "e32-clip100-pass1".into())
        );
        assert_eq!(training(Some(4)).unwrap().0, 32);
        assert!(training(Some(3)).is_err());
        assert!(training(Some(0)).is_err());
        let gru = Profile {
            passes: Some(2),
            ..Default::default()
        };
        let e = experiment::<ModelSpec>(target("eth-gru").unwrap(), "gru", "eth", "B", 0, &gru)
            .unwrap_err();
        assert!(format!("{e:#}").contains("mean"), "{e:#}");
    }

    #[test]
    fn a_window_capped_profile_caps_every_part_and_names_its_own_tables() {
        let t = target("nba").unwrap();
        let cap = WindowCap {
            train: 1024,
            valid: 128,
            test: 256,
        };
        let p = Profile {
            quick: false,
            epochs: Some(12),
            max_windows: Some(cap),
            ..quick()
        };
        assert_eq!(p.tag(), "w1024-e12");
        assert_eq!(profile_flags(&p), " --max-windows 1024,128,256 --epochs 12");
        let e = experiment::<ModelSpec>(t, "groupnet", "nba", "B", 0, &p).unwrap();
        assert_eq!(e.data, {
            let mut d = (t.data)("nba");
            d.set_max_windows(Some(cap));
            d
        });
        assert_eq!(e.training().epochs, 12);
        // The full profile is untouched: its runs stay valid.
        let full = experiment::<ModelSpec>(
            t,
            "groupnet",
            "nba",
            "B",
            0,
            &Profile {
                quick: false,
                ..quick()
            },
        );
        assert_eq!(full.unwrap().data, (t.data)("nba"));
        assert!(WindowCap::from_flag(&[1024, 0, 5]).is_err());
        assert!(WindowCap::from_flag(&[1024, 5]).is_err());
    }

    /// A run that stopped on a non-finite value counts as finished, unless `--retry-diverged`
    /// asks for it again: then it is trained (from its last complete epoch) and its old
    /// summary is kept aside. Real data: the reference GRU's quick eth profile (seconds).
    fn walk_files(dir: &Path) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk_files(&p));
            } else {
                out.push(p);
            }
        }
        out
    }

    #[test]
    fn a_diverged_run_is_skipped_unless_retried() {
        let Some(data_dir) = std::env::var_os("SSWNP_DATA_DIR").map(PathBuf::from) else {
            eprintln!("SSWNP_DATA_DIR not set: skipping (needs the ETH-UCY files)");
            return;
        };
        let tmp = tempfile::tempdir().unwrap();
        let (device_name, device) = crate::device::resolve(Some("flex")).unwrap();
        let t = target("eth-gru").unwrap();
        let args = |retry: bool| Args {
            target: t,
            models: vec!["gru".into()],
            splits: vec!["eth".into()],
            seeds: vec![0],
            variants: vec!["B".into()],
            profile: quick(),
            tables_only: false,
            table_selection: None,
            plan: false,
            retry_diverged: retry,
            data_dir: data_dir.clone(),
            out_dir: tmp.path().join("results"),
            runs_dir: tmp.path().join("runs"),
            device: device.clone(),
            device_name: device_name.clone(),
            models_of: std::marker::PhantomData::<fn() -> ModelSpec>,
        };
        // A committed table of more runs than this reproduction has is never replaced.
        let committed = tmp.path().join("results/eth/quick/gru.md");
        std::fs::create_dir_all(committed.parent().unwrap()).unwrap();
        let text = "# gru\n- written (the processes that finished the 99 runs below: 1 s)\n";
        std::fs::write(&committed, text).unwrap();
        run::<ModelSpec>(args(false)).unwrap();
        assert_eq!(std::fs::read_to_string(&committed).unwrap(), text);
        let beside = tmp.path().join("runs/eth-gru/quick/gru.md");
        assert_eq!(
            cited_runs(&std::fs::read_to_string(&beside).unwrap()),
            Some(1)
        );
        // Without it the table lands in results/ (the finished run is skipped, not retrained).
        std::fs::remove_file(&committed).unwrap();
        run::<ModelSpec>(args(false)).unwrap();
        // The tables come with one validation plot per logged metric.
        let pngs: Vec<String> = walk_files(&tmp.path().join("results"))
            .into_iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .filter(|n| n.ends_with(".png"))
            .collect();
        assert!(
            pngs.iter().any(|n| n.ends_with("-eth-valid.png")),
            "{pngs:?}"
        );
        assert!(
            pngs.iter().any(|n| n.contains("-eth-valid-minADE")),
            "{pngs:?}"
        );
        // The GRU is no paper model: its paper columns are Graph-TERN's, and say so.
        let results = tmp.path().join("results").join("eth").join("quick");
        let md = std::fs::read_to_string(results.join("gru.md")).unwrap();
        assert!(md.contains("| paper Graph-TERN B | paper Graph-TERN B+SSWNP |"));
        assert!(md.contains("| 0.42 / 0.58 | 0.38 / 0.48 |"), "{md}");
        let csv = std::fs::read_to_string(results.join("gru.csv")).unwrap();
        let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
        let col = |name: &str| rows[0].iter().position(|c| *c == name).unwrap();
        assert_eq!(rows[1].len(), rows[0].len(), "{csv}");
        assert_eq!(rows[1][col("paper_b_ade")], "0.42");
        assert_eq!(rows[1][col("paper_s_fde")], "0.48");
        assert_eq!(rows[1][col("paper_model")], "Graph-TERN");
        assert!(rows[1][col("paper_source")].contains("reference only"));
        let dir = run_dir(&args(false), "gru", "eth", "B", 0);
        let summary = dir.join("summary.json");
        let mut s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        assert!(s["fit"].is_object(), "the run trained: {s}");
        // As a run stopped by the guard writes it.
        s["fit"] = serde_json::Value::Null;
        s["test"] = serde_json::Value::Null;
        s["diverged"] = serde_json::json!({"epoch": 1, "step": 1, "term": "Gradient"});
        std::fs::write(&summary, s.to_string()).unwrap();
        run::<ModelSpec>(args(false)).unwrap();
        assert!(
            read_summary(&dir).unwrap().diverged.is_some(),
            "skipped, not retrained"
        );
        assert!(!dir.join("summary-diverged.json").exists());
        run::<ModelSpec>(args(true)).unwrap();
        let again = read_summary(&dir).unwrap();
        assert!(again.diverged.is_none() && again.fit.is_some());
        assert!(dir.join("summary-diverged.json").exists());
    }
}

/// AutoBot's marginal metrics beside the scene-level ones of the main table: per agent present
/// at the last observed step, best of the 6 modes (`eval --protocol marginal`), test part.
fn trajnet_tables<R: Registry>(a: &Args<R>, model: &str, md: &mut String) -> Result<()> {
    writeln!(md)?;
    writeln!(
        md,
        "## Marginal minADE/minFDE@6 (per agent, test part; the paper reports scene-level only)"
    )?;
    writeln!(md)?;
    writeln!(md, "| split | our B | our B+SSWNP | seeds B / S |")?;
    writeln!(md, "|---|---|---|---|")?;
    for split in a.target.splits {
        let marginal = |v: &str| {
            over_runs(a, model, split, v, |run, seed| {
                cached_eval(
                    a,
                    run,
                    seed,
                    "test",
                    Some("marginal"),
                    "test-marginal-eval.json",
                )
                .map(|r| Some((r.min_ade, r.min_fde)))
            })
        };
        let (ba, bf) = marginal(B.name)?;
        let (sa, sf) = marginal(SSWNP.name)?;
        writeln!(
            md,
            "| {split} | {} | {} | {} / {} |",
            ade_fde(&ba, &bf),
            ade_fde(&sa, &sf),
            ba.len(),
            sa.len()
        )?;
    }
    Ok(())
}

/// The test-noise level of the study's noisy column (metres, added to the observed past):
/// one level for every split, large enough to show on eth's ω = 0.01 as on zara1's 0.1.
const STUDY_TEST_NOISE: f64 = 0.1;

/// The study's tables for one model: per split, every variant against B on the same seeds
/// (clean and noisy test, best epochs), under the run's own selection rule and the other.
fn study_tables<R: Registry>(a: &Args<R>, model: &str, md: &mut String) -> Result<()> {
    let t = a.target;
    writeln!(md)?;
    writeln!(
        md,
        "## The controlled study: every variant against B, seed by seed"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "Variants: B; B-lr2x (B at twice the learning rate: the step-size control); B+SSWNP (the paper's recipe, views summed: \"S Sum\"); S-Mean (views averaged: B's step under SGD); S-Mean-CleanLast (averaged, the last observed point left un-noised); B+SC-Mean (consistency alone, averaged, no noise head). Paired V − B: per-seed differences on the seeds both finished, mean ± std, negative = V better. Noisy test: {STUDY_TEST_NOISE} m Gaussian noise on the observed past (the same draws for every variant of a seed). A recipe is chosen on the validation column (mean over seeds), never on the test columns. Head L_ss / ω²: the training L_ss at the selected epoch over what a head that always outputs zero scores (ω²); below 1 the head predicts some of the noise."
    )?;
    for split in t.splits {
        let rows: Vec<(&str, Vec<Finished>)> = variants(t)
            .iter()
            .map(|v| (v.name, finished(a, model, split, v.name)))
            .filter(|(_, f)| !f.is_empty())
            .collect();
        if rows.is_empty() {
            continue;
        }
        let base = rows
            .iter()
            .find(|(n, _)| *n == "B")
            .map(|(_, f)| f.clone())
            .unwrap_or_default();
        for sel in [Selection::ValidMinAde, Selection::ValidLoss] {
            if rows.iter().all(|(_, runs)| {
                runs.iter()
                    .all(|f| f.summary.test_under(Some(sel)).is_none())
            }) {
                continue;
            }
            writeln!(md)?;
            writeln!(
                md,
                "### {split}: selected on the {}",
                selection_words(sel, 20)
            )?;
            writeln!(md)?;
            writeln!(
                md,
                "| variant | seeds | valid {} at the best epoch | test ADE / FDE | ADE per seed | paired V − B ADE | paired V − B FDE | noisy ADE / FDE | paired noisy V − B ADE | head L_ss / ω² | best epochs | epochs run |",
                match sel {
                    Selection::ValidLoss => "loss".to_string(),
                    Selection::ValidMinAde => "minADE@20".to_string(),
                }
            )?;
            writeln!(md, "|{}", "---|".repeat(12))?;
            let b = study_values(a, &base, sel)?;
            for (name, runs) in &rows {
                let v = study_values(a, runs, sel)?;
                let (pa, pf) = study_paired(&b.clean, &v.clean);
                let (pn, _) = study_paired(&b.noisy, &v.noisy);
                // B's own row has no difference to B; a column without values reads "–".
                let against_b = |d: &[f64]| {
                    if *name == "B" {
                        "–".to_string()
                    } else {
                        fmt_diff(d)
                    }
                };
                let ms_or_dash = |v: &[f64]| {
                    if v.is_empty() {
                        "–".to_string()
                    } else {
                        fmt_ms(v)
                    }
                };
                let col = |x: &[(u64, f64, f64)], i: usize| -> Vec<f64> {
                    x.iter().map(|r| if i == 0 { r.1 } else { r.2 }).collect()
                };
                writeln!(
                    md,
                    "| {name} | {} | {} | {} / {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    v.clean.len(),
                    ms_or_dash(&v.valid),
                    fmt_ms(&col(&v.clean, 0)),
                    fmt_ms(&col(&v.clean, 1)),
                    v.clean
                        .iter()
                        .map(|r| format!("{:.3}", r.1))
                        .collect::<Vec<_>>()
                        .join(", "),
                    against_b(&pa),
                    against_b(&pf),
                    if v.noisy.is_empty() {
                        "–".to_string()
                    } else {
                        format!(
                            "{} / {}",
                            fmt_ms(&col(&v.noisy, 0)),
                            fmt_ms(&col(&v.noisy, 1))
                        )
                    },
                    against_b(&pn),
                    ms_or_dash(&v.head),
                    v.best
                        .iter()
                        .map(|e| e.to_string())
                        .collect::<Vec<_>>()
                        .join(","),
                    v.last
                        .iter()
                        .map(|e| e.to_string())
                        .collect::<Vec<_>>()
                        .join(","),
                )?;
            }
        }
    }
    Ok(())
}

/// Per seed: (seed, ADE, FDE) on the clean and on the noisy test, best and last epochs.
#[derive(Default)]
struct StudyValues {
    clean: Vec<(u64, f64, f64)>,
    noisy: Vec<(u64, f64, f64)>,
    best: Vec<usize>,
    last: Vec<usize>,
    /// The selection metric at each seed's selected epoch (what a recipe is chosen on).
    valid: Vec<f64>,
    /// [`head_skill`] at each seed's selected epoch (runs with a noise head).
    head: Vec<f64>,
}

/// How well the noise head predicts `Φ`: the training `L_ss` of `epoch` over `ω²`, what a head
/// that always outputs zero scores (`MSE(0, 0) + MSE(0, Φ)`, `Φ ~ N(0, ω²)`). Below 1 the head
/// has learnt something about the noise; at or above 1 it has not. `None` without a head.
fn head_skill<R: Registry>(run: &Path, epoch: usize) -> Option<f64> {
    let exp = crate::experiment::load::<R>(&run.join("config.ron")).ok()?;
    let s = exp.sswnp.filter(|s| s.noise_prediction)?;
    let omega = s.omega.filter(|w| *w > 0.0)?;
    let ss = sswnp::train::read_curves(run)
        .into_iter()
        .find(|c| c.split == "train" && c.metric == "L_ss")?;
    let at = ss.points.iter().find(|p| p.epoch == epoch)?;
    Some(at.value / (omega * omega))
}

fn study_values<R: Registry>(
    a: &Args<R>,
    runs: &[Finished],
    sel: Selection,
) -> Result<StudyValues> {
    let mut v = StudyValues::default();
    for f in runs {
        let (Some(fit), Some(test), Some(best)) = (
            &f.summary.fit,
            f.summary.test_under(Some(sel)),
            f.summary.best_epoch_under(Some(sel)),
        ) else {
            continue;
        };
        v.clean.push((f.seed, test.min_ade, test.min_fde));
        v.best.push(best);
        v.last.push(fit.last_epoch);
        v.valid.extend(
            fit.best_by
                .iter()
                .find(|b| b.selection == sel)
                .map(|b| b.value),
        );
        if let Some(r) = head_skill::<R>(&f.dir, best) {
            v.head.push(r);
        }
        let file = format!("test-noise{STUDY_TEST_NOISE}-{}-eval.json", sel.label());
        if f.dir.join(sel.file_name()).exists() || f.dir.join(&file).exists() {
            let r = cached_eval_selected(a, &f.dir, f.seed, sel, STUDY_TEST_NOISE, &file)?;
            v.noisy.push((f.seed, r.min_ade, r.min_fde));
        }
    }
    Ok(v)
}

/// Per-seed differences `V − B` (ADE, FDE) over the seeds both have.
fn study_paired(b: &[(u64, f64, f64)], v: &[(u64, f64, f64)]) -> (Vec<f64>, Vec<f64>) {
    v.iter()
        .filter_map(|(seed, ade, fde)| {
            b.iter()
                .find(|r| r.0 == *seed)
                .map(|r| (ade - r.1, fde - r.2))
        })
        .unzip()
}

/// The test evaluation of the model a run keeps under `sel`, at `test_noise`, kept in `file`
/// in the run directory (evaluated again when older than those weights).
fn cached_eval_selected<R: Registry>(
    a: &Args<R>,
    run: &Path,
    seed: u64,
    sel: Selection,
    test_noise: f64,
    file: &str,
) -> Result<crate::report::EvalJson> {
    let source = crate::run::EvalSource::RunSelected {
        dir: run.to_path_buf(),
        selection: sel,
    };
    let req = crate::registry::EvalRequest {
        seed,
        ..Default::default()
    };
    let weights = run.join(sel.file_name());
    cached_eval_of(
        a,
        source,
        &weights,
        "test",
        req,
        test_noise,
        &run.join(file),
    )
}
