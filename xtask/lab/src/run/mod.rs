//! `train` and `eval`: everything between a config file and a run directory, for any model of
//! the registry.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use sswnp::eval::{EvalOptions, PredictionWriter, evaluate};
use sswnp::train::{
    EpochLogRenderer, FitOptions, FitReport, NonFiniteEvent, Selection, TrainError, fit,
};
use sswnp::{Scene, Sswnp};

use crate::datasource::{self, Splits};
use crate::experiment::Experiment;
use crate::registry::{DataShape, EvalRequest, Model, ModelVisitor, Registry};
use crate::report::EvalJson;

mod eval;
mod train;

pub use eval::*;
pub use train::*;

/// What `train` leaves in `summary.json`; `reproduce` builds its tables from these.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainSummary {
    /// The fit (absent when the run diverged).
    pub fit: Option<FitReport>,
    /// Where the run diverged, when it stopped on a non-finite value.
    #[serde(default)]
    pub diverged: Option<NonFiniteEvent>,
    /// The test evaluation with the model's own protocol (absent when the run diverged).
    pub test: Option<EvalJson>,
    /// Wall time of training and evaluation in this process (s).
    pub wall_s: f64,
    /// Mean wall time of one epoch (s), training and validation: over the epochs of
    /// `epoch-times.csv` (every process that trained the run, across resumes), else over this
    /// process's epochs.
    #[serde(default)]
    pub epoch_s: f64,
    /// Where the scenes came from (e.g. `eth-ucy/zara1`, `socialvae-rebound`).
    #[serde(default)]
    pub data: String,
    /// The same test evaluation of the model the other selection rule keeps
    /// (`FitReport::best_by`), so a table can be rebuilt under either rule.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub test_by: Vec<SelectedTest>,
}
/// The test evaluation of one selection rule's model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SelectedTest {
    pub selection: Selection,
    pub epoch: usize,
    pub test: EvalJson,
}
impl TrainSummary {
    /// The test numbers of the model that `selection` keeps (`None`: the run's own rule).
    pub fn test_under(&self, selection: Option<Selection>) -> Option<&EvalJson> {
        let own = self.fit.as_ref().map(|f| f.selection);
        match selection {
            None => self.test.as_ref(),
            Some(s) if Some(s) == own => self.test.as_ref(),
            Some(s) => self
                .test_by
                .iter()
                .find(|t| t.selection == s)
                .map(|t| &t.test),
        }
    }

    /// The best epoch under `selection` (`None`: the run's own rule).
    pub fn best_epoch_under(&self, selection: Option<Selection>) -> Option<usize> {
        let fit = self.fit.as_ref()?;
        match selection {
            None => Some(fit.best_epoch),
            Some(s) => fit
                .best_by
                .iter()
                .find(|b| b.selection == s)
                .map(|b| b.epoch),
        }
    }
}
/// Reads `summary.json` of a run directory, if the run has finished.
pub fn read_summary(run_dir: &Path) -> Option<TrainSummary> {
    let text = std::fs::read_to_string(run_dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}
fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
/// `--selection`: `loss` or `min-ade`.
pub fn parse_selection(s: &str) -> Result<Selection, String> {
    match s {
        "loss" => Ok(Selection::ValidLoss),
        "min-ade" => Ok(Selection::ValidMinAde),
        _ => Err(format!("`{s}`: expected loss or min-ade")),
    }
}
/// Parses `--min-reduction`.
pub fn parse_reduction(s: &str) -> Result<sswnp::metrics::MinReduction, String> {
    s.parse()
}

#[cfg(test)]
pub(crate) mod test_runs {
    use super::*;
    use crate::testing::ModelSpec;

    /// A one-epoch run of the synthetic GRU config (32 training scenes), in `dir`.
    pub(crate) fn tiny_run(dir: &Path, device: &Device) {
        tiny_train(dir, device, "synthetic-gru-sswnp.ron", 1);
    }

    /// `epochs` epochs of a synthetic config of `configs/` on 32 training scenes, in `dir`.
    fn tiny_train(dir: &Path, device: &Device, config: &str, epochs: usize) -> TrainSummary {
        tiny_train_with(dir, device, config, epochs, |_| {})
    }

    /// [`tiny_train`] with the training section changed by `tweak`.
    fn tiny_train_with(
        dir: &Path,
        device: &Device,
        config: &str,
        epochs: usize,
        tweak: impl FnOnce(&mut sswnp::train::TrainingConfig),
    ) -> TrainSummary {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../configs")
                .join(config),
        )
        .unwrap();
        let mut exp = crate::experiment::parse::<ModelSpec>(&text, config).unwrap();
        if let crate::datasource::DataSpec::Synthetic(s) = &mut exp.data {
            s.train = 32;
            s.valid = 8;
            s.test = 6;
        }
        exp.training.as_mut().unwrap().epochs = epochs;
        tweak(exp.training.as_mut().unwrap());
        train(TrainArgs {
            exp: &exp,
            data_dir: dir,
            run_dir: dir,
            resume: false,
            device,
            label: "test-run".into(),
            lines: true,
            kill_after_epoch: None,
        })
        .unwrap()
    }

    /// `train` of `exp` in a run directory that already holds a run (its own data folder).
    fn train_again(
        run: &Path,
        exp: &Experiment<ModelSpec>,
        resume: bool,
        device: &Device,
    ) -> Result<TrainSummary> {
        train(TrainArgs {
            exp,
            data_dir: run,
            run_dir: run,
            resume,
            device,
            label: "test-run".into(),
            lines: true,
            kill_after_epoch: None,
        })
    }

    /// Two epochs of the synthetic GRU in a temporary directory (kept alive by the guard).
    fn two_epoch_run() -> (Device, tempfile::TempDir, PathBuf, TrainSummary) {
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let summary = tiny_train(&run, &device, "synthetic-gru.ron", 2);
        (device, tmp, run, summary)
    }

    /// `eval --epoch N` reads `checkpoint/model-N.bpk`; an epoch the run does not keep is an
    /// error naming the file and the epochs kept.
    #[test]
    fn a_run_is_evaluated_at_a_kept_epoch_and_refused_at_another() {
        let _rng = crate::device_rng_lock();
        let (device, _tmp, run, summary) = two_epoch_run();
        let args = |source| EvalArgs {
            source,
            part: "test".into(),
            req: EvalRequest::default(),
            test_noise: vec![0.0],
            save_predictions: None,
            data_dir: run.clone(),
        };
        let at = |epoch| {
            eval::<ModelSpec>(
                &args(EvalSource::RunEpoch {
                    dir: run.clone(),
                    epoch,
                }),
                &device,
            )
        };
        let best = eval::<ModelSpec>(&args(EvalSource::Run(run.clone())), &device).unwrap();
        let best_epoch = summary.fit.unwrap().best_epoch;
        let (e1, e2) = (at(1).unwrap(), at(2).unwrap());
        assert_ne!(e1[0].min_ade, e2[0].min_ade, "two epochs, two models");
        let same = if best_epoch == 1 { &e1 } else { &e2 };
        assert_eq!(same[0].min_ade, best[0].min_ade);
        let msg = format!("{:#}", at(7).unwrap_err());
        assert!(
            msg.contains("model-7.bpk") && msg.contains("[1, 2]"),
            "{msg}"
        );
    }

    /// Both selection rules' models are kept and tested: each rule's epoch is the minimum of
    /// its own validation curve, `best.bpk` is the training rule's model, and the summary's
    /// other-rule test numbers are that model's.
    #[test]
    fn both_selection_rules_are_kept_and_each_picks_its_curves_minimum() {
        let _rng = crate::device_rng_lock();
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let summary = tiny_train_with(&run, &device, "synthetic-gru.ron", 4, |t| {
            t.selection = Selection::ValidMinAde;
            t.valid_k = 5;
        });
        let fit = summary.fit.clone().unwrap();
        assert_eq!(fit.selection, Selection::ValidMinAde);
        let curves = sswnp::train::read_curves(&run);
        let argmin = |metric: &str| {
            let c = curves
                .iter()
                .find(|c| c.split == "valid" && c.metric == metric)
                .unwrap_or_else(|| panic!("no valid {metric} curve"));
            c.points
                .iter()
                .min_by(|a, b| a.value.total_cmp(&b.value))
                .unwrap()
                .epoch
        };
        let by = |sel| fit.best_by.iter().find(|b| b.selection == sel).unwrap();
        assert_eq!(by(Selection::ValidLoss).epoch, argmin("Loss"));
        assert_eq!(by(Selection::ValidMinAde).epoch, argmin("minADE@5"));
        assert_eq!(fit.best_epoch, by(Selection::ValidMinAde).epoch);
        // best.bpk is the minADE rule's model; the loss rule's is its own file, tested at
        // its own epoch. (Files, not sampled numbers: tests running beside this one draw from
        // the same process-wide RNG, so two evaluations here need not draw alike.)
        let bytes = |f: &str| std::fs::read(run.join(f)).unwrap();
        assert_eq!(bytes("best.bpk"), bytes(Selection::ValidMinAde.file_name()));
        let loss = by(Selection::ValidLoss);
        let ck = |e: usize| bytes(&format!("checkpoint/model-{e}.bpk"));
        if run
            .join(format!("checkpoint/model-{}.bpk", loss.epoch))
            .exists()
        {
            assert_eq!(bytes(Selection::ValidLoss.file_name()), ck(loss.epoch));
        }
        let other = &summary.test_by;
        assert_eq!(other.len(), 1, "the loss rule's test");
        assert_eq!(
            (other[0].selection, other[0].epoch),
            (Selection::ValidLoss, loss.epoch)
        );
        assert_eq!(
            summary.best_epoch_under(Some(Selection::ValidLoss)),
            Some(loss.epoch)
        );
        assert_eq!(
            summary
                .test_under(Some(Selection::ValidLoss))
                .map(|t| t.min_ade),
            Some(other[0].test.min_ade)
        );
        if loss.epoch == fit.best_epoch {
            assert_eq!(
                other[0].test.min_ade,
                summary.test.as_ref().unwrap().min_ade
            );
        }
        // `eval --selection` reads each rule's file.
        let args = |selection| EvalArgs {
            source: EvalSource::RunSelected {
                dir: run.clone(),
                selection,
            },
            part: "test".into(),
            req: EvalRequest::default(),
            test_noise: vec![0.0],
            save_predictions: None,
            data_dir: run.clone(),
        };
        for sel in [Selection::ValidLoss, Selection::ValidMinAde] {
            assert!(eval::<ModelSpec>(&args(sel), &device).is_ok());
        }
        std::fs::remove_file(run.join(Selection::ValidLoss.file_name())).unwrap();
        let e = format!(
            "{:#}",
            eval::<ModelSpec>(&args(Selection::ValidLoss), &device).unwrap_err()
        );
        assert!(e.contains("best-valid-loss.bpk: no such file"), "{e}");
        // Without the metric there is no minADE rule to select by.
        let mut bad = sswnp::train::TrainingConfig {
            selection: Selection::ValidMinAde,
            valid_k: 0,
            ..Default::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("selection")
        );
        bad.valid_k = 20;
        assert!(bad.validate().is_ok());
    }

    /// Each epoch leaves a line in `epoch-times.csv`, and the summary's epoch time is their mean.
    #[test]
    fn epochs_are_timed_into_the_run_directory() {
        let _rng = crate::device_rng_lock();
        let (_, _tmp, run, summary) = two_epoch_run();
        let times = read_epoch_times(&run);
        assert_eq!(times.iter().map(|t| t.epoch).collect::<Vec<_>>(), [1, 2]);
        assert_eq!(
            times.iter().map(|t| t.first_in_process).collect::<Vec<_>>(),
            [true, false]
        );
        assert!(times.iter().all(|t| t.seconds > 0.0), "{times:?}");
        let mean = (times[0].seconds + times[1].seconds) / 2.0;
        assert!(
            (summary.epoch_s - mean).abs() < 1e-9,
            "{} vs {mean}",
            summary.epoch_s
        );
    }

    /// While one process trains a run directory, a second `train` on it is refused with an
    /// error naming the directory, and the first run's files are left as they were.
    #[test]
    fn a_run_directory_is_trained_by_one_process_at_a_time() {
        let _rng = crate::device_rng_lock();
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        tiny_run(&run, &device);
        let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
        let exp = crate::experiment::load::<ModelSpec>(&run.join("config.ron")).unwrap();
        // The lock of a training in progress (another process's, as far as `train` can tell:
        // the lock is per open file).
        let held = lock_run_dir(&run).unwrap();
        let e = train_again(&run, &exp, true, &device).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("another process is training") && msg.contains(&run.display().to_string()),
            "{msg}"
        );
        assert_eq!(
            std::fs::read_to_string(run.join("summary.json")).unwrap(),
            summary
        );
        drop(held);
        assert!(lock_run_dir(&run).is_ok(), "released with its file");
    }

    /// A run directory with results of one config is never trained over with another.
    #[test]
    fn a_run_of_another_config_is_not_overwritten() {
        let _rng = crate::device_rng_lock();
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        tiny_run(&run, &device);
        let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
        let mut other = crate::experiment::load::<ModelSpec>(&run.join("config.ron")).unwrap();
        other.training.as_mut().unwrap().batch_size += 1;
        let e = train_again(&run, &other, false, &device).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("another config"), "{msg}");
        assert!(msg.contains("batch_size"), "{msg}");
        let resumed = train(TrainArgs {
            exp: &other,
            data_dir: &run,
            run_dir: &run,
            resume: true,
            device: &device,
            label: "test-run".into(),
            lines: true,
            kill_after_epoch: None,
        })
        .unwrap_err();
        let msg = format!("{resumed:#}");
        assert!(
            msg.contains("--resume") && msg.contains("batch_size"),
            "{msg}"
        );
        assert_eq!(
            std::fs::read_to_string(run.join("summary.json")).unwrap(),
            summary
        );
    }

    #[test]
    fn the_decode_protocol_scores_collisions_and_matches_the_generic_numbers() {
        let _rng = crate::device_rng_lock();
        let device = Device::flex();
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        tiny_run(&run, &device);
        let eval_with = |protocol: Option<&str>| {
            eval::<ModelSpec>(
                &EvalArgs {
                    source: EvalSource::Run(run.clone()),
                    part: "test".into(),
                    req: EvalRequest {
                        protocol: protocol.map(str::to_string),
                        ..Default::default()
                    },
                    test_noise: vec![0.0],
                    save_predictions: None,
                    data_dir: tmp.path().to_path_buf(),
                },
                &device,
            )
            .unwrap()
            .pop()
            .unwrap()
        };
        let decode = eval_with(Some(DECODE_PROTOCOL));
        let own = eval_with(None);
        // The GRU's own protocol is the generic one: the same numbers, now with collisions.
        assert_eq!((decode.min_ade, decode.min_fde), (own.min_ade, own.min_fde));
        let c = decode.collisions.expect("synthetic scenes have neighbours");
        assert!(c.primaries > 0 && (0.0..=100.0).contains(&c.col_i_percent));
        assert!(decode.protocol.starts_with("decode"));
    }
}
