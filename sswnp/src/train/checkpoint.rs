//! Checkpoint files that may be damaged: loading a `.bpk` is an error naming the file, never a
//! panic, and resume falls back to the newest epoch whose three checkpoint files are intact.
//!
//! A burnpack file is checked as far as its format allows: the magic number, the header, the
//! metadata and that every tensor's bytes are in the file (so a truncated file fails), and for a
//! model that every tensor fits the module (names, shapes, dtypes). The format has no checksum
//! of the tensor bytes, so a flipped bit inside the weights themselves goes unnoticed.

use std::path::{Path, PathBuf};

use burn::lr_scheduler::LrSchedulerRecord;
use burn::module::Module;
use burn::optim::OptimizerRecord;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};

use super::TrainError;

/// Loads the module parameters in `path` into `module`.
///
/// Errors, each naming `path`: the file is missing or unreadable ([`TrainError::Io`]), it is not
/// an intact burnpack file (bad magic number, cut short, damaged metadata), or its tensors do not
/// fit `module` ([`TrainError::Checkpoint`]).
pub fn load_module_checked<M: Module>(module: M, path: &Path) -> Result<M, TrainError> {
    std::fs::metadata(path).map_err(|source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let record = ModuleRecord::load(path).map_err(|e| TrainError::Checkpoint {
        path: path.to_path_buf(),
        message: format!("not an intact Burn checkpoint (corrupt or truncated?): {e}"),
    })?;
    module
        .try_load_record(record)
        .map_err(|e| TrainError::Checkpoint {
            path: path.to_path_buf(),
            message: format!("the checkpoint does not fit this model: {e}"),
        })
}

/// An epoch checkpoint that resume passed over, and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkippedCheckpoint {
    /// Its epoch (1-based).
    pub epoch: usize,
    /// The first of its files that failed.
    pub path: PathBuf,
    /// What failed.
    pub reason: String,
}

/// Where a resumed run continues.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ResumePoint {
    /// The newest epoch with an intact model, optimiser and scheduler checkpoint (`None`: start
    /// from scratch).
    pub epoch: Option<usize>,
    /// Newer epochs whose checkpoints were damaged, newest first.
    pub skipped: Vec<SkippedCheckpoint>,
}

/// The epochs that have all three of `model-N.bpk`, `optim-N.bpk`, `scheduler-N.bpk` in
/// `<dir>/checkpoint`, ascending (the files are not opened).
pub fn complete_checkpoint_epochs(dir: &Path) -> Vec<usize> {
    let ck = dir.join("checkpoint");
    let epochs = |prefix: &str| -> Vec<usize> {
        std::fs::read_dir(&ck)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().into_string().ok()?;
                name.strip_prefix(prefix)?
                    .strip_suffix(".bpk")?
                    .parse()
                    .ok()
            })
            .collect()
    };
    let optim = epochs("optim-");
    let sched = epochs("scheduler-");
    let mut out: Vec<usize> = epochs("model-")
        .into_iter()
        .filter(|e| optim.contains(e) && sched.contains(e))
        .collect();
    out.sort_unstable();
    out
}

/// Checks the three checkpoint files of `epoch`: the model file must load into `model`, the
/// optimiser and scheduler files must be intact burnpack records.
pub fn check_epoch_checkpoint<M: Module + Clone>(
    dir: &Path,
    epoch: usize,
    model: &M,
) -> Result<(), SkippedCheckpoint> {
    let ck = dir.join("checkpoint");
    let fail = |path: PathBuf, reason: String| SkippedCheckpoint {
        epoch,
        path,
        reason,
    };
    let m = ck.join(format!("model-{epoch}.bpk"));
    load_module_checked(model.clone(), &m).map_err(|e| fail(m.clone(), e.to_string()))?;
    let o = ck.join(format!("optim-{epoch}.bpk"));
    OptimizerRecord::load(&o).map_err(|e| fail(o.clone(), format!("{}: {e}", o.display())))?;
    let s = ck.join(format!("scheduler-{epoch}.bpk"));
    LrSchedulerRecord::load(&s).map_err(|e| fail(s.clone(), format!("{}: {e}", s.display())))?;
    Ok(())
}

/// The newest epoch of `dir` whose checkpoints are intact for `model`, and the newer ones that
/// are not. Library code prints nothing: [`super::fit`] logs a `tracing` warning per skipped
/// epoch and reports them in [`super::FitReport::skipped_checkpoints`].
pub fn resume_point<M: Module + Clone>(dir: &Path, model: &M) -> ResumePoint {
    let mut out = ResumePoint::default();
    for epoch in complete_checkpoint_epochs(dir).into_iter().rev() {
        match check_epoch_checkpoint(dir, epoch, model) {
            Ok(()) => {
                out.epoch = Some(epoch);
                break;
            }
            Err(s) => out.skipped.push(s),
        }
    }
    out
}

/// Removes the learning-curve folders of every epoch after `epoch` (`<dir>/{train,valid}/epoch-N`,
/// N > `epoch`): those epochs are trained again.
pub fn drop_curves_after(dir: &Path, epoch: usize) -> Result<(), TrainError> {
    for split in ["train", "valid"] {
        let base = dir.join(split);
        let Ok(entries) = std::fs::read_dir(&base) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name();
            let later = name
                .to_str()
                .and_then(|n| n.strip_prefix("epoch-"))
                .and_then(|n| n.parse::<usize>().ok())
                .is_some_and(|n| n > epoch);
            if later {
                let p = e.path();
                std::fs::remove_dir_all(&p).map_err(|source| TrainError::Io { path: p, source })?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::prelude::*;

    fn model(device: &Device) -> Linear {
        let m = LinearConfig::new(3, 4).init(device);
        crate::wrapper::materialize(&m);
        m
    }

    fn saved(dir: &Path, name: &str) -> (Linear, PathBuf) {
        let device = Device::flex();
        let m = model(&device);
        let p = dir.join(name);
        m.clone().save_file(&p).unwrap();
        (m, p)
    }

    fn weights(m: &Linear) -> Vec<f32> {
        m.weight.val().into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn an_intact_file_loads_and_a_damaged_one_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        let (m, p) = saved(tmp.path(), "best.bpk");
        let fresh = model(&Device::flex());
        let loaded = load_module_checked(fresh.clone(), &p).unwrap();
        assert_eq!(weights(&loaded), weights(&m));

        let bytes = std::fs::read(&p).unwrap();
        let corrupt = tmp.path().join("corrupt.bpk");
        let mut c = bytes.clone();
        c[0] ^= 0xff;
        std::fs::write(&corrupt, &c).unwrap();
        let truncated = tmp.path().join("truncated.bpk");
        std::fs::write(&truncated, &bytes[..bytes.len() - 7]).unwrap();
        let empty = tmp.path().join("empty.bpk");
        std::fs::write(&empty, b"").unwrap();
        for bad in [&corrupt, &truncated, &empty] {
            let e = load_module_checked(fresh.clone(), bad)
                .unwrap_err()
                .to_string();
            assert!(e.contains(&bad.display().to_string()), "{e}");
            assert!(e.contains("corrupt or truncated"), "{e}");
        }
        let missing = tmp.path().join("missing.bpk");
        let e = load_module_checked(fresh.clone(), &missing).unwrap_err();
        assert!(matches!(e, TrainError::Io { .. }));
        assert!(e.to_string().contains("missing.bpk"), "{e}");

        // A file of another model is an error too, not a panic.
        let other = tmp.path().join("other.bpk");
        LinearConfig::new(5, 2)
            .init(&Device::flex())
            .save_file(&other)
            .unwrap();
        let e = load_module_checked(fresh, &other).unwrap_err().to_string();
        assert!(e.contains("other.bpk") && e.contains("does not fit"), "{e}");
    }

    #[test]
    fn every_truncation_and_header_flip_is_an_error_or_a_load_never_a_panic() {
        let tmp = tempfile::tempdir().unwrap();
        let (_, p) = saved(tmp.path(), "m.bpk");
        let bytes = std::fs::read(&p).unwrap();
        let fresh = model(&Device::flex());
        let bad = tmp.path().join("bad.bpk");
        let mut cases = 0;
        for cut in (0..bytes.len()).step_by(3) {
            std::fs::write(&bad, &bytes[..cut]).unwrap();
            let e = load_module_checked(fresh.clone(), &bad)
                .unwrap_err()
                .to_string();
            assert!(e.contains("bad.bpk"), "cut at {cut}: {e}");
            cases += 1;
        }
        // Flips in the header and metadata (the first bytes before the tensor data).
        for i in 0..bytes.len().min(256) {
            let mut c = bytes.clone();
            c[i] ^= 0x5a;
            std::fs::write(&bad, &c).unwrap();
            if let Err(e) = load_module_checked(fresh.clone(), &bad) {
                assert!(e.to_string().contains("bad.bpk"), "flip at {i}: {e}");
            }
            cases += 1;
        }
        assert!(cases > 100);
    }

    #[test]
    fn resume_point_skips_damaged_epochs_newest_first() {
        let tmp = tempfile::tempdir().unwrap();
        let ck = tmp.path().join("checkpoint");
        std::fs::create_dir_all(&ck).unwrap();
        let device = Device::flex();
        let m = model(&device);
        for e in 1..=3 {
            m.clone()
                .save_file(ck.join(format!("model-{e}.bpk")))
                .unwrap();
            OptimizerRecord::default()
                .save(ck.join(format!("optim-{e}.bpk")))
                .unwrap();
            LrSchedulerRecord::new()
                .save(ck.join(format!("scheduler-{e}.bpk")))
                .unwrap();
        }
        // Epoch 4 is incomplete (no scheduler file): not a candidate at all.
        m.clone().save_file(ck.join("model-4.bpk")).unwrap();
        assert_eq!(complete_checkpoint_epochs(tmp.path()), vec![1, 2, 3]);
        assert_eq!(resume_point(tmp.path(), &m).epoch, Some(3));

        // Epoch 3's model is cut short, epoch 2's optimiser state is garbage.
        let m3 = ck.join("model-3.bpk");
        let b = std::fs::read(&m3).unwrap();
        std::fs::write(&m3, &b[..b.len() / 2]).unwrap();
        std::fs::write(ck.join("optim-2.bpk"), b"not a burnpack file").unwrap();
        let r = resume_point(tmp.path(), &m);
        assert_eq!(r.epoch, Some(1));
        assert_eq!(
            r.skipped.iter().map(|s| s.epoch).collect::<Vec<_>>(),
            vec![3, 2]
        );
        assert_eq!(r.skipped[0].path, m3);
        assert!(
            r.skipped[0].reason.contains("model-3.bpk"),
            "{:?}",
            r.skipped[0]
        );
        assert_eq!(r.skipped[1].path, ck.join("optim-2.bpk"));
        assert!(
            r.skipped[1].reason.contains("optim-2.bpk"),
            "{:?}",
            r.skipped[1]
        );

        // Nothing intact: start from scratch, every epoch reported.
        std::fs::write(ck.join("model-1.bpk"), b"").unwrap();
        let r = resume_point(tmp.path(), &m);
        assert_eq!((r.epoch, r.skipped.len()), (None, 3));
    }

    #[test]
    fn curves_after_the_resume_epoch_are_dropped() {
        let tmp = tempfile::tempdir().unwrap();
        for split in ["train", "valid"] {
            for e in 1..=4 {
                std::fs::create_dir_all(tmp.path().join(split).join(format!("epoch-{e}"))).unwrap();
            }
        }
        drop_curves_after(tmp.path(), 2).unwrap();
        for split in ["train", "valid"] {
            for e in 1..=4 {
                let p = tmp.path().join(split).join(format!("epoch-{e}"));
                assert_eq!(p.exists(), e <= 2, "{}", p.display());
            }
        }
    }
}
