//! The resumable run loop: one experiment per (model, split, variant, seed), trained through
//! `train`'s code path, skipped when finished, resumed when interrupted, or printed (`--plan`).

use super::*;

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
    /// Back-propagate each pass's two halves at the same time (`concurrent_halves`; models
    /// whose loss sums over scenes or is written as sums): other random draws than without
    /// it, so its own folder.
    pub concurrent_halves: bool,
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
        if self.concurrent_halves {
            if !t.is_empty() {
                t.push('-');
            }
            t += "halves";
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
    if p.concurrent_halves {
        if !exp.model.splits_in_halves()? {
            bail!(
                "--concurrent-halves: {model}'s loss is a mean over the batch, so the halves' \
                 gradients would not add up to the batch's; only models whose loss sums over \
                 scenes or is written as sums over scenes (graph-tern, groupnet) take it"
            );
        }
        training.concurrent_halves = true;
    }
    exp.training = Some(training);
    Ok(exp)
}

pub(super) fn run_dir<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
    seed: u64,
) -> PathBuf {
    split_dir(a, model, split).join(format!("{variant}-seed{seed}"))
}

/// What happened to one run this time.
pub(super) enum Outcome {
    Skipped,
    Trained,
    Diverged,
}

pub(super) fn run_one<R: Registry>(
    a: &Args<R>,
    exp: &Experiment<R>,
    dir: &Path,
    label: &str,
) -> Result<Outcome> {
    let resolved = exp.clone().resolved()?;
    let same_config = crate::experiment::load::<R>(&dir.join("config.ron"))
        .ok()
        .and_then(|old| old.resolved().ok())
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
pub(super) fn is_finished<R: Registry>(exp: &Experiment<R>, dir: &Path) -> bool {
    let same = match (
        crate::experiment::load::<R>(&dir.join("config.ron")),
        exp.clone().resolved(),
    ) {
        (Ok(old), Ok(new)) => old.resolved().is_ok_and(|old| old == new),
        _ => false,
    };
    same && read_summary(dir).is_some()
}

/// The command that trains exactly one run of this reproduction (and rebuilds the tables from
/// every finished run after it): what `--plan` prints.
pub(super) fn plan_command<R: Registry>(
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
pub(super) struct Finished {
    pub(super) seed: u64,
    pub(super) dir: PathBuf,
    pub(super) summary: TrainSummary,
}

/// The finished runs of one (model, split, variant), over every seed found on disk.
pub(super) fn finished<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
) -> Vec<Finished> {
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
