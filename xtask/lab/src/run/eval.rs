//! `eval`: a run directory (its selected model or an epoch's) or official weights, with the
//! model's own protocol or the core's, at one or more test-noise levels.

use super::*;

/// The evaluation `train` and `reproduce` run at the end: the model's protocol, the
/// experiment's `eval` section.
pub(super) fn eval_request<M: Model, R>(exp: &Experiment<R>, seed: u64) -> EvalRequest {
    let e = &exp.eval;
    EvalRequest {
        k: e.k.unwrap_or(M::K),
        protocol: e.protocol.clone(),
        repeats: e.repeats,
        seed,
        ..Default::default()
    }
}

/// `--protocol decode`: for every model, the core's i.i.d. best-of-K over `Predictor::decode`
/// samples (per-agent minimum), which also scores TrajNet++ collisions where scenes have
/// neighbours.
pub const DECODE_PROTOCOL: &str = "decode";
pub(super) const DECODE_LABEL: &str = "decode (the core's i.i.d. samples of Predictor::decode)";

/// Where `eval` reads its model from.
pub enum EvalSource {
    /// A run directory written by `train` (its `config.ron` and `best.bpk`).
    Run(PathBuf),
    /// A run directory's checkpoint after `epoch` (`checkpoint/model-<epoch>.bpk`).
    RunEpoch { dir: PathBuf, epoch: usize },
    /// The model a run directory keeps under a selection rule (`best-valid-loss.bpk`,
    /// `best-valid-min-ade.bpk`).
    RunSelected { dir: PathBuf, selection: Selection },
    /// Official weights of a registered model on a data split.
    Checkpoint {
        model: String,
        checkpoint: PathBuf,
        split: String,
    },
}

/// Options of `eval`.
pub struct EvalArgs {
    pub source: EvalSource,
    /// `train`, `valid` or `test`.
    pub part: String,
    pub req: EvalRequest,
    /// Test-noise levels (0: the clean environment); one result per level.
    pub test_noise: Vec<f64>,
    pub save_predictions: Option<PathBuf>,
    pub data_dir: PathBuf,
}

/// A run directory's weights: its `best.bpk`, or the checkpoint after `epoch`.
pub(super) fn run_weights(dir: &Path, epoch: Option<usize>) -> Result<PathBuf> {
    let Some(epoch) = epoch else {
        let best = dir.join("best.bpk");
        if !best.exists() {
            bail!("{}: no best.bpk; has the run finished?", best.display());
        }
        return Ok(best);
    };
    let w = dir.join(format!("checkpoint/model-{epoch}.bpk"));
    if !w.exists() {
        let kept = sswnp::train::complete_checkpoint_epochs(dir);
        bail!(
            "{}: no checkpoint after epoch {epoch}; the run keeps epochs {kept:?}",
            w.display()
        );
    }
    Ok(w)
}

/// `eval`: one result per test-noise level.
pub fn eval<R: Registry>(a: &EvalArgs, device: &Device) -> Result<Vec<EvalJson>> {
    let (model_spec, exp_data, weights, official, sswnp) = match &a.source {
        EvalSource::Run(dir)
        | EvalSource::RunEpoch { dir, .. }
        | EvalSource::RunSelected { dir, .. } => {
            let exp = crate::experiment::load::<R>(&dir.join("config.ron"))?;
            let weights = match &a.source {
                EvalSource::RunEpoch { epoch, .. } => run_weights(dir, Some(*epoch))?,
                EvalSource::RunSelected { selection, .. } => {
                    let w = dir.join(selection.file_name());
                    if !w.exists() {
                        bail!(
                            "{}: no such file; runs trained before both rules' models were kept, \
                             or with valid_k 0 (no minADE rule), have only best.bpk",
                            w.display()
                        );
                    }
                    w
                }
                _ => run_weights(dir, None)?,
            };
            let sswnp = exp.sswnp_config()?;
            (exp.model, exp.data, weights, false, sswnp)
        }
        EvalSource::Checkpoint {
            model,
            checkpoint,
            split,
        } => {
            let spec = R::named(model)?;
            // The official weights of the registered ETH-UCY baselines; a model trained on
            // another benchmark would name its data here.
            let data = crate::datasource::DataSpec::EthUcy(crate::datasource::EthUcySpec {
                split: split.clone(),
                max_windows: None,
            });
            let baseline = sswnp::SswnpConfig::baseline();
            (spec, data, checkpoint.clone(), true, baseline)
        }
    };
    let data = datasource::load(&exp_data, &a.data_dir)?;
    let shape = data.shape;
    let scenes = data.part(&a.part)?;
    model_spec.visit(EvalVisit {
        a,
        scenes: &scenes,
        shape,
        weights: &weights,
        official,
        sswnp,
        dataset: exp_data.dataset(),
        split: format!("{}/{}", exp_data.split(), a.part),
        device,
    })
}

pub(super) struct EvalVisit<'a> {
    pub(super) a: &'a EvalArgs,
    pub(super) scenes: &'a [Scene],
    pub(super) shape: DataShape,
    pub(super) weights: &'a Path,
    pub(super) official: bool,
    pub(super) sswnp: sswnp::SswnpConfig,
    pub(super) dataset: &'static str,
    pub(super) split: String,
    pub(super) device: &'a Device,
}

impl ModelVisitor for EvalVisit<'_> {
    type Output = Result<Vec<EvalJson>>;
    fn visit<M: Model>(self, spec: &M::Spec) -> Result<Vec<EvalJson>> {
        let d = self.device;
        let model: Sswnp<M::P> = if self.official {
            let p = M::load_official(spec, self.weights, d)?;
            sswnp::SswnpConfig::baseline().init(p, self.shape.t_obs, d)?
        } else {
            let p = M::build(spec, self.shape, d)?;
            let m = self.sswnp.init(p, self.shape.t_obs, d)?;
            sswnp::train::load_module_checked(m, self.weights)?
        };
        let mut req = self.a.req.clone();
        if req.k == 0 {
            req.k = M::K;
        }
        let mut out = Vec::new();
        for &omega in &self.a.test_noise {
            // The core's noisy test environment, applied to the scenes so that every protocol
            // (including a model's own sampler) sees the same noisy observations.
            let scenes: Vec<Scene> = self
                .scenes
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    sswnp::eval::noisy_scene(
                        s,
                        omega,
                        sswnp::eval::test_noise_seed(self.a.req.seed, i),
                    )
                })
                .collect();
            let r = if req.protocol.as_deref() == Some(DECODE_PROTOCOL) {
                // Any model: the core's i.i.d. samples of `Predictor::decode`, with collisions.
                let generic = EvalRequest {
                    protocol: None,
                    ..req.clone()
                };
                let mut r = crate::registry::generic_evaluate(&model, &scenes, &generic, d)?;
                r.protocol = DECODE_LABEL.into();
                r
            } else {
                M::evaluate(&model, &scenes, &req, d)?
            };
            let mut r = r.named(M::NAME, self.dataset, &self.split);
            r.test_noise = omega;
            out.push(r);
        }
        if let Some(path) = &self.a.save_predictions {
            for &omega in &self.a.test_noise {
                // One file per level; with several levels each name says its level.
                let path = if self.a.test_noise.len() == 1 {
                    path.clone()
                } else {
                    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
                    let ext = path
                        .extension()
                        .map(|e| format!(".{}", e.to_string_lossy()));
                    path.with_file_name(format!("{stem}-noise{omega}{}", ext.unwrap_or_default()))
                };
                save_predictions(
                    &model,
                    self.scenes,
                    &req,
                    omega,
                    (M::NAME, self.dataset, &self.split),
                    &path,
                    d,
                )?;
            }
        }
        Ok(out)
    }
}

/// Writes the K i.i.d. samples of `Predictor::decode` for every agent-window of the part
/// (format `sswnp-predictions` v1, see `sswnp::eval`; with `test_noise > 0` each record also
/// holds the noisy observation the model saw), through a temporary file so an interrupted run
/// never leaves a truncated file in place of a complete one.
pub(super) fn save_predictions<P: sswnp::Predictor>(
    model: &Sswnp<P>,
    scenes: &[Scene],
    req: &EvalRequest,
    test_noise: f64,
    (model_name, dataset, split): (&str, &str, &str),
    path: &Path,
    device: &Device,
) -> Result<()> {
    let first = scenes.first().context("no scenes to save predictions of")?;
    let tmp = path.with_extension("partial");
    let f = std::io::BufWriter::new(
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?,
    );
    let mut w = PredictionWriter::new(
        f,
        req.k,
        first.t_obs,
        first.t_pred,
        first.dt,
        model_name,
        dataset,
        split,
        req.seed,
    )?;
    let opts = EvalOptions {
        k: req.k,
        reduction: req.reduction.unwrap_or_default(),
        horizons: vec![],
        batch_size: 64,
        seed: req.seed,
        test_noise,
        ..Default::default()
    };
    let r = evaluate(model, scenes, &opts, device, Some(&mut w))?;
    w.finish()?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {} ({} agent-windows, {} i.i.d. samples each from the model's decoder; their minADE/minFDE {:.4}/{:.4})",
        path.display(),
        r.overall.agents,
        req.k,
        r.overall.min_ade(),
        r.overall.min_fde()
    );
    Ok(())
}

/// One row per test-noise level: both runs' minADE/minFDE and their relative difference.
pub fn robustness_table(names: &[String; 2], a: &[EvalJson], b: &[EvalJson]) -> String {
    let mut s = format!(
        "{:<11} {:>12} {:>12} {:>12} {:>12} {:>9} {:>9}\n",
        "test noise",
        format!("{} ADE", names[0]),
        format!("{} FDE", names[0]),
        format!("{} ADE", names[1]),
        format!("{} FDE", names[1]),
        "RD ADE",
        "RD FDE"
    );
    for (x, y) in a.iter().zip(b) {
        s += &format!(
            "{:<11} {:>12.4} {:>12.4} {:>12.4} {:>12.4} {:>8.1}% {:>8.1}%\n",
            x.test_noise,
            x.min_ade,
            x.min_fde,
            y.min_ade,
            y.min_fde,
            crate::paper::rel_pct(y.min_ade, x.min_ade),
            crate::paper::rel_pct(y.min_fde, x.min_fde)
        );
    }
    s
}

/// minADE and minFDE against the test-noise level, for both runs.
pub fn robustness_plot(
    out: &Path,
    names: &[String; 2],
    a: &[EvalJson],
    b: &[EvalJson],
) -> Result<()> {
    let series = |r: &[EvalJson], name: &str, color: usize| {
        [
            crate::plot::Series {
                label: format!("{name} minADE"),
                color,
                points: r.iter().map(|e| (e.test_noise, e.min_ade)).collect(),
            },
            crate::plot::Series {
                label: format!("{name} minFDE"),
                color: color + 2,
                points: r.iter().map(|e| (e.test_noise, e.min_fde)).collect(),
            },
        ]
    };
    let mut all = Vec::new();
    all.extend(series(a, &names[0], 0));
    all.extend(series(b, &names[1], 1));
    let first = &a[0];
    crate::plot::lines(
        out,
        &format!(
            "{} on {}: error against test-time noise",
            first.model, first.split
        ),
        "test noise std (data units)",
        "best-of-K error",
        &all,
    )
}
