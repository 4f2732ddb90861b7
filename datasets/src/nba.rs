//! NBA SportVU, from two different preprocessings that must never be mixed.
//!
//! **GroupNet** (`MediaBrain-SJTU/GroupNet`, `datasets/nba/dataset.py` and `generate_dataset.py`;
//! also used by LED and MART): `train.npy`/`test.npy`, float32 `[N, 15, 11, 2]` in feet, 5 past +
//! 10 future steps 0.4 s apart, agents 0-9 the players and agent 10 the ball. GroupNet divides by
//! 94/28 ("meters"; the true factor is 3.281, so these metres are about 2.3 % short) and keeps
//! `train[:32500]` and `test[:12500]`; both are the defaults here ([`NbaConfig`]). Any number of
//! samples loads: the offline copy has 10 + 10 (`groupnet_subset/`).
//!
//! **SocialVAE rebound** (`xupei0610/SocialVAE`, `data/nba/rebound`, protocol from
//! `config/nba_rebound.py`): one scene per text file, rows `frame agent x y group` (feet, the ball
//! is agent -1). Windows of 8 + 12 frames, stride 1, over each file's unique frame ids. Its scenes
//! carry `SceneMeta::dataset = "nba-socialvae"` so that they are never reported as GroupNet's.
//!
//! Deviations: SocialVAE predicts only the players; here the ball is kept as the last agent of
//! every scene, as in GroupNet, and a model or metric that follows SocialVAE must skip it. The
//! SocialVAE frame step is 12; [`SOCIALVAE_DT`] assumes 25 Hz moment ids (the repository does not
//! say). Both sources use the same [`NbaUnits`] (default GroupNet metres).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sswnp::{Scene, SceneMeta};

use crate::error::{DataError, LineError, Result, io_err, line_err};
use crate::eth_ucy::{self, EthUcyConfig, Recording, Row, WindowReport};
use crate::text_rows::{Rows, coordinate, integer};

/// Past steps of a GroupNet sample (2 s).
pub const GROUPNET_OBS: usize = 5;
/// Future steps of a GroupNet sample (4 s).
pub const GROUPNET_PRED: usize = 10;
/// Steps per GroupNet sample: every 10th SportVU moment of a 150-moment (6 s) chunk.
pub const GROUPNET_STEPS: usize = GROUPNET_OBS + GROUPNET_PRED;
/// Agents per GroupNet sample: ten players and the ball.
pub const GROUPNET_AGENTS: usize = 11;
/// Index of the ball among the GroupNet agents.
pub const GROUPNET_BALL: usize = 10;
/// Seconds between GroupNet steps: 10 moments at 25 Hz.
pub const GROUPNET_DT: f32 = 0.4;
/// GroupNet's training selection, `train[:32500]`.
pub const GROUPNET_TRAIN_TAKE: usize = 32_500;
/// GroupNet's test selection, `test[:12500]`.
pub const GROUPNET_TEST_TAKE: usize = 12_500;
/// GroupNet's "feet per metre": the court is 94 ft long and GroupNet calls that 28 m.
pub const GROUPNET_FEET_PER_METRE: f64 = 94.0 / 28.0;
/// Feet to true metres.
pub const METRES_PER_FOOT: f64 = 0.3048;

/// Observed frames of a SocialVAE NBA window (`config/nba_rebound.py`: `OB_HORIZON = 8`).
pub const SOCIALVAE_OBS: usize = 8;
/// Predicted frames of a SocialVAE NBA window (`PRED_HORIZON = 12`).
pub const SOCIALVAE_PRED: usize = 12;
/// Frame-id step of the SocialVAE NBA files.
pub const SOCIALVAE_FRAME_STEP: i64 = 12;
/// Seconds between SocialVAE NBA frames, assuming the ids count 25 Hz moments (12 / 25).
pub const SOCIALVAE_DT: f32 = 0.48;
/// Agent id of the ball in the SocialVAE files.
pub const SOCIALVAE_BALL_ID: i64 = -1;

/// Coordinate unit of the produced scenes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NbaUnits {
    /// Feet / (94/28), as GroupNet, LED and MART report their errors.
    #[default]
    GroupnetMetres,
    /// True metres (feet * 0.3048).
    Metres,
    /// The files' feet, unchanged.
    Feet,
}

impl NbaUnits {
    /// Converts one coordinate in feet, in f32 like numpy's in-place `trajs /= (94/28)`.
    pub fn convert(self, feet: f32) -> f32 {
        match self {
            NbaUnits::GroupnetMetres => feet / GROUPNET_FEET_PER_METRE as f32,
            NbaUnits::Metres => feet * METRES_PER_FOOT as f32,
            NbaUnits::Feet => feet,
        }
    }
}

/// NBA loading options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NbaConfig {
    /// Unit of the produced scenes.
    pub units: NbaUnits,
    /// Keep the first this many training samples (`None`: all). GroupNet: 32 500.
    pub train_take: Option<usize>,
    /// Keep the first this many test samples (`None`: all). GroupNet: 12 500.
    pub test_take: Option<usize>,
}

impl Default for NbaConfig {
    fn default() -> Self {
        Self {
            units: NbaUnits::GroupnetMetres,
            train_take: Some(GROUPNET_TRAIN_TAKE),
            test_take: Some(GROUPNET_TEST_TAKE),
        }
    }
}

/// Train or test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NbaPart {
    /// Training samples.
    Train,
    /// Test samples.
    Test,
}

impl NbaPart {
    /// Both parts.
    pub const ALL: [NbaPart; 2] = [NbaPart::Train, NbaPart::Test];
    /// `train` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            NbaPart::Train => "train",
            NbaPart::Test => "test",
        }
    }
}

/// Which copy of GroupNet's arrays was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GroupnetFiles {
    /// `groupnet` (the full `nba/groupnet/{train,test}.npy`) or `groupnet-subset`
    /// (`nba/groupnet_subset/{train_nba,test_nba}.npy`, 10 + 10 samples).
    pub label: &'static str,
    /// The training array.
    pub train: PathBuf,
    /// The test array.
    pub test: PathBuf,
}

impl GroupnetFiles {
    /// Relative paths (below `nba/`) of the full GroupNet arrays.
    pub const FULL: [&'static str; 2] = ["groupnet/train.npy", "groupnet/test.npy"];
    /// Relative paths (below `nba/`) of the 10 + 10 sample subset.
    pub const SUBSET: [&'static str; 2] = [
        "groupnet_subset/train_nba.npy",
        "groupnet_subset/test_nba.npy",
    ];

    /// The full arrays if both are present, else the subset if both are present.
    pub fn find(data_dir: &Path) -> Option<Self> {
        let nba = crate::DatasetId::Nba.dir(data_dir);
        for (label, [tr, te]) in [("groupnet", Self::FULL), ("groupnet-subset", Self::SUBSET)] {
            let (train, test) = (nba.join(tr), nba.join(te));
            if train.is_file() && test.is_file() {
                return Some(Self { label, train, test });
            }
        }
        None
    }

    /// Both present copies (full first), for reports.
    pub fn find_all(data_dir: &Path) -> Vec<Self> {
        let nba = crate::DatasetId::Nba.dir(data_dir);
        [("groupnet", Self::FULL), ("groupnet-subset", Self::SUBSET)]
            .into_iter()
            .map(|(label, [tr, te])| Self {
                label,
                train: nba.join(tr),
                test: nba.join(te),
            })
            .filter(|f| f.train.is_file() && f.test.is_file())
            .collect()
    }

    /// The array of `part`.
    pub fn path(&self, part: NbaPart) -> &Path {
        match part {
            NbaPart::Train => &self.train,
            NbaPart::Test => &self.test,
        }
    }
}

/// A GroupNet array read from disk, in feet.
#[derive(Clone, Debug)]
pub struct GroupnetArray {
    /// Samples in the file.
    pub samples: usize,
    /// `samples * 15 * 11 * 2` values, C order `[sample, t, agent, xy]`.
    pub data: Vec<f32>,
}

/// Reads and validates a GroupNet `.npy`: `<f4`, C order, shape `[N, 15, 11, 2]`, finite values.
pub fn read_groupnet_npy(path: &Path) -> Result<GroupnetArray> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let hdr_err = |field: &'static str, msg: String| DataError::NpyHeader {
        path: path.into(),
        field,
        msg,
    };
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        if bytes.len() < 10 && b"\x93NUMPY".starts_with(&bytes[..bytes.len().min(6)]) {
            return Err(DataError::Truncated {
                path: path.into(),
                msg: format!("{} bytes, shorter than an npy header", bytes.len()),
            });
        }
        return Err(hdr_err(
            "magic",
            "not an npy file (expected \\x93NUMPY)".into(),
        ));
    }
    let mut cursor = std::io::Cursor::new(&bytes[..]);
    let header = npyz::NpyHeader::from_reader(&mut cursor).map_err(|e| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            DataError::Truncated {
                path: path.into(),
                msg: "the npy header is cut short".into(),
            }
        } else {
            hdr_err("header", e.to_string())
        }
    })?;
    let data_start = cursor.position() as usize;
    let descr = header.dtype().descr();
    if descr != "'<f4'" {
        return Err(hdr_err(
            "descr",
            format!("expected '<f4' (little-endian float32), found {descr}"),
        ));
    }
    if header.order() != npyz::Order::C {
        return Err(hdr_err(
            "fortran_order",
            "expected False (C order), found True".into(),
        ));
    }
    let shape = header.shape();
    let want = [GROUPNET_STEPS as u64, GROUPNET_AGENTS as u64, 2];
    if shape.len() != 4 || shape[1..] != want {
        return Err(hdr_err(
            "shape",
            format!("expected (N, 15, 11, 2), found {shape:?}"),
        ));
    }
    // A corrupt sample count must not overflow the size computation below.
    let per_sample = (GROUPNET_STEPS * GROUPNET_AGENTS * 2 * 4) as u64;
    if shape[0]
        .checked_mul(per_sample)
        .is_none_or(|b| b > isize::MAX as u64)
    {
        return Err(hdr_err(
            "shape",
            format!("{shape:?}: {} samples cannot fit in a file", shape[0]),
        ));
    }
    let samples = shape[0] as usize;
    let n_values = samples * GROUPNET_STEPS * GROUPNET_AGENTS * 2;
    let have = bytes.len() - data_start;
    if have < n_values * 4 {
        return Err(DataError::Truncated {
            path: path.into(),
            msg: format!(
                "shape {shape:?} needs {} data bytes, found {have}",
                n_values * 4
            ),
        });
    }
    if have > n_values * 4 {
        return Err(hdr_err(
            "shape",
            format!(
                "{shape:?} needs {} data bytes but the file holds {have}",
                n_values * 4
            ),
        ));
    }
    let mut data = Vec::with_capacity(n_values);
    for (i, c) in bytes[data_start..].chunks_exact(4).enumerate() {
        let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        if !v.is_finite() {
            let (sample, rest) = (
                i / (GROUPNET_STEPS * GROUPNET_AGENTS * 2),
                i % (GROUPNET_STEPS * GROUPNET_AGENTS * 2),
            );
            return Err(DataError::NpyValue {
                path: path.into(),
                sample,
                t: rest / (GROUPNET_AGENTS * 2),
                agent: rest / 2 % GROUPNET_AGENTS,
                axis: rest % 2,
                msg: format!("non-finite coordinate {v}"),
            });
        }
        data.push(v);
    }
    Ok(GroupnetArray { samples, data })
}

/// A loaded NBA part.
#[derive(Clone, Debug)]
pub struct NbaLoaded {
    /// `groupnet`, `groupnet-subset` or `socialvae-rebound`.
    pub source: &'static str,
    /// Train or test.
    pub part: NbaPart,
    /// Files read.
    pub files: Vec<PathBuf>,
    /// The scenes.
    pub scenes: Vec<Scene>,
    /// Samples in the file(s) before the `take` selection (GroupNet), or windows looked at.
    pub available: usize,
    /// Samples left out by the `take` selection (GroupNet only).
    pub not_selected: usize,
    /// What the SocialVAE windowing dropped (all zero for GroupNet).
    pub report: WindowReport,
}

/// Turns a GroupNet array into scenes: sample `s` becomes a scene with 11 agents (ball last),
/// `past`: 11 * 5 points, `future`: 11 * 10 points, `SceneMeta::start_frame = s` (the arrays
/// carry no frame ids).
pub fn groupnet_scenes(
    arr: &GroupnetArray,
    take: Option<usize>,
    units: NbaUnits,
    source: &str,
) -> Vec<Scene> {
    let n = take.map_or(arr.samples, |t| t.min(arr.samples));
    let per_t = GROUPNET_AGENTS * 2;
    let per_s = GROUPNET_STEPS * per_t;
    (0..n)
        .map(|s| {
            let mut past = Vec::with_capacity(GROUPNET_AGENTS * GROUPNET_OBS);
            let mut future = Vec::with_capacity(GROUPNET_AGENTS * GROUPNET_PRED);
            for a in 0..GROUPNET_AGENTS {
                for t in 0..GROUPNET_STEPS {
                    let i = s * per_s + t * per_t + a * 2;
                    let p = [units.convert(arr.data[i]), units.convert(arr.data[i + 1])];
                    if t < GROUPNET_OBS {
                        past.push(p)
                    } else {
                        future.push(p)
                    }
                }
            }
            let meta = SceneMeta {
                dataset: crate::DatasetId::Nba.name().to_string(),
                source: source.to_string(),
                start_frame: s as i64,
                agent_ids: (0..GROUPNET_AGENTS as i64).collect(),
                primary: None,
            };
            Scene::complete(GROUPNET_OBS, GROUPNET_PRED, GROUPNET_DT, past, future, meta)
        })
        .collect()
}

/// Loads one part of GroupNet's arrays (the full copy if present, else the subset).
pub fn load_groupnet(data_dir: &Path, part: NbaPart, cfg: &NbaConfig) -> Result<NbaLoaded> {
    let files = GroupnetFiles::find(data_dir).ok_or_else(|| DataError::Layout {
        path: crate::DatasetId::Nba.dir(data_dir),
        msg: format!(
            "no GroupNet arrays: expected nba/{} + nba/{} or nba/{} + nba/{} (run `cargo xtask data fetch nba`)",
            GroupnetFiles::FULL[0], GroupnetFiles::FULL[1], GroupnetFiles::SUBSET[0], GroupnetFiles::SUBSET[1]
        ),
    })?;
    load_groupnet_files(&files, part, cfg)
}

/// Loads one part from given GroupNet files.
pub fn load_groupnet_files(
    files: &GroupnetFiles,
    part: NbaPart,
    cfg: &NbaConfig,
) -> Result<NbaLoaded> {
    let path = files.path(part);
    let arr = read_groupnet_npy(path)?;
    if arr.samples == 0 {
        return Err(DataError::EmptySplit {
            what: format!("nba {} {} has 0 samples", files.label, part.name()),
            dir: path.into(),
        });
    }
    let take = match part {
        NbaPart::Train => cfg.train_take,
        NbaPart::Test => cfg.test_take,
    };
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let scenes = groupnet_scenes(&arr, take, cfg.units, &stem);
    Ok(NbaLoaded {
        source: files.label,
        part,
        files: vec![path.to_path_buf()],
        not_selected: arr.samples - scenes.len(),
        available: arr.samples,
        scenes,
        report: WindowReport::default(),
    })
}

/// `nba/socialvae/rebound/<part>` below `data_dir`.
pub fn socialvae_dir(data_dir: &Path, part: NbaPart) -> PathBuf {
    crate::DatasetId::Nba
        .dir(data_dir)
        .join("socialvae")
        .join("rebound")
        .join(part.name())
}

/// Reads and validates one SocialVAE NBA scene file (`frame agent x y group`, space-separated).
pub fn parse_socialvae(path: &Path) -> Result<Recording> {
    let text = crate::error::read_text(path)?;
    if text.is_empty() {
        return Err(DataError::Truncated {
            path: path.into(),
            msg: "the file is empty".into(),
        });
    }
    // Unlike ETH-UCY, the upstream files have no final newline, so a cut is only visible as a
    // short last row (column count) or a cut group name.
    let mut rows = Rows::with_capacity(text.len() / 32);
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        let f: Vec<&str> = line.split(' ').collect();
        if f.len() != 5 {
            return Err(line_err(
                path,
                ln,
                LineError::ColumnCount {
                    expected: 5,
                    found: f.len(),
                },
            ));
        }
        let frame = integer(path, ln, "frame", f[0])?;
        let id = integer(path, ln, "agent", f[1])?;
        let (x, y) = (
            coordinate(path, ln, "x", f[2])?,
            coordinate(path, ln, "y", f[3])?,
        );
        let ball = match f[4] {
            "BALL" => true,
            "PLAYER" => false,
            other => {
                return Err(line_err(
                    path,
                    ln,
                    LineError::Invalid(format!("group must be BALL or PLAYER, found {other:?}")),
                ));
            }
        };
        if ball != (id == SOCIALVAE_BALL_ID) {
            return Err(line_err(
                path,
                ln,
                LineError::Invalid(format!(
                    "agent {id} has group {} (the ball is agent -1)",
                    f[4]
                )),
            ));
        }
        rows.push(path, ln, Row { frame, id, x, y })?;
    }
    Ok(rows.into_recording(path))
}

/// Windows one SocialVAE scene: 8 + 12 frames, stride 1, agents present in all 20 frames, players
/// in ascending id order and the ball last.
pub fn socialvae_scenes(rec: &Recording, units: NbaUnits) -> Result<(Vec<Scene>, WindowReport)> {
    let cfg = EthUcyConfig {
        obs_len: SOCIALVAE_OBS,
        pred_len: SOCIALVAE_PRED,
        skip: 1,
        // Every window with any fully present agent counts: the scenes are single plays.
        min_ped: 0,
        dt: SOCIALVAE_DT,
        frame_step: SOCIALVAE_FRAME_STEP,
    };
    let (mut scenes, report) = eth_ucy::window_recording(rec, &cfg)?;
    for s in &mut scenes {
        s.meta.dataset = "nba-socialvae".to_string();
        for p in s.past.iter_mut().chain(s.future.iter_mut()) {
            *p = [units.convert(p[0]), units.convert(p[1])];
        }
        // Ascending ids put the ball (-1) first; GroupNet's order has it last.
        if s.meta.agent_ids.first() == Some(&SOCIALVAE_BALL_ID) {
            s.meta.agent_ids.rotate_left(1);
            s.past.rotate_left(s.t_obs);
            s.future.rotate_left(s.t_pred);
        }
    }
    Ok((scenes, report))
}

/// A SocialVAE window (8 + 12 frames, [`SOCIALVAE_DT`] apart) resampled to GroupNet's grid:
/// 5 past + 10 future steps [`GROUPNET_DT`] apart, starting at the window's first frame, by
/// linear interpolation between the two neighbouring frames (the 15 GroupNet steps span 5.6 s
/// of the window's 9.12 s). Only windows of exactly [`GROUPNET_AGENTS`] agents (10 players and
/// the ball, last) with every point present qualify; others give `None`.
///
/// This is the stand-in for GroupNet's arrays when those are absent: real games, but another
/// preprocessing, player order by id (not home team then visitors, so GroupNet's team one-hot
/// does not mean "team" here) and overlapping windows (stride one frame). Its numbers are not
/// comparable with GroupNet's.
pub fn socialvae_on_groupnet_grid(s: &Scene) -> Option<Scene> {
    let frames = s.t_obs + s.t_pred;
    if s.agents != GROUPNET_AGENTS
        || s.dt <= 0.0
        || !s.past_valid.iter().chain(&s.future_valid).all(|&v| v)
    {
        return None;
    }
    let ratio = GROUPNET_DT as f64 / s.dt as f64;
    if ((GROUPNET_STEPS - 1) as f64 * ratio) > (frames - 1) as f64 {
        return None;
    }
    let point = |a: usize, f: usize| -> [f32; 2] {
        if f < s.t_obs {
            s.past[a * s.t_obs + f]
        } else {
            s.future[a * s.t_pred + f - s.t_obs]
        }
    };
    let mut past = Vec::with_capacity(GROUPNET_AGENTS * GROUPNET_OBS);
    let mut future = Vec::with_capacity(GROUPNET_AGENTS * GROUPNET_PRED);
    for a in 0..GROUPNET_AGENTS {
        for k in 0..GROUPNET_STEPS {
            let t = k as f64 * ratio;
            let i = (t.floor() as usize).min(frames - 1);
            let w = (t - i as f64) as f32;
            let p0 = point(a, i);
            let p1 = point(a, (i + 1).min(frames - 1));
            let p = [p0[0] + w * (p1[0] - p0[0]), p0[1] + w * (p1[1] - p0[1])];
            if k < GROUPNET_OBS {
                past.push(p);
            } else {
                future.push(p);
            }
        }
    }
    Some(Scene::complete(
        GROUPNET_OBS,
        GROUPNET_PRED,
        GROUPNET_DT,
        past,
        future,
        s.meta.clone(),
    ))
}

/// Loads all SocialVAE rebound files of a part, in sorted file-name order.
pub fn load_socialvae(data_dir: &Path, part: NbaPart, cfg: &NbaConfig) -> Result<NbaLoaded> {
    let dir = socialvae_dir(data_dir, part);
    let rd = std::fs::read_dir(&dir).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => DataError::Layout {
            path: dir.clone(),
            msg: "SocialVAE rebound directory missing (run `cargo xtask data fetch nba`)".into(),
        },
        _ => DataError::Io {
            path: dir.clone(),
            source: e,
        },
    })?;
    let mut files = Vec::new();
    for e in rd {
        let e = e.map_err(io_err(&dir))?;
        let p = e.path();
        if p.extension().is_some_and(|x| x == "txt") {
            files.push(p);
        } else {
            return Err(DataError::Layout {
                path: p,
                msg: "unexpected file: the folder holds only .txt scenes".into(),
            });
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(DataError::EmptySplit {
            what: format!("nba socialvae-rebound {} has no files", part.name()),
            dir,
        });
    }
    let mut scenes = Vec::new();
    let mut report = WindowReport::default();
    for f in &files {
        let (s, r) = socialvae_scenes(&parse_socialvae(f)?, cfg.units)?;
        scenes.extend(s);
        report.add(&r);
    }
    if scenes.is_empty() {
        return Err(DataError::EmptySplit {
            what: format!("nba socialvae-rebound {} yields no window", part.name()),
            dir,
        });
    }
    Ok(NbaLoaded {
        source: "socialvae-rebound",
        part,
        available: report.candidate_windows,
        not_selected: 0,
        files,
        scenes,
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn socialvae_windows_resample_linearly_to_the_groupnet_grid() {
        // 11 agents moving at constant velocity (a, 2a) per SocialVAE frame: on GroupNet's
        // grid step k sits at frame k·0.4/0.48, so the x coordinate is a·k·5/6.
        let (obs, pred) = (SOCIALVAE_OBS, SOCIALVAE_PRED);
        let mut past = Vec::new();
        let mut future = Vec::new();
        for a in 0..11 {
            for f in 0..obs + pred {
                let p = [a as f32 * f as f32, 2.0 * a as f32 * f as f32];
                if f < obs {
                    past.push(p)
                } else {
                    future.push(p)
                }
            }
        }
        let s = Scene::complete(obs, pred, SOCIALVAE_DT, past, future, SceneMeta::default());
        let g = socialvae_on_groupnet_grid(&s).unwrap();
        assert_eq!(
            (g.agents, g.t_obs, g.t_pred, g.dt),
            (11, 5, 10, GROUPNET_DT)
        );
        for a in 0..11 {
            for k in 0..15 {
                let p = if k < 5 {
                    g.past[a * 5 + k]
                } else {
                    g.future[a * 10 + k - 5]
                };
                let want = a as f32 * k as f32 * 5.0 / 6.0;
                assert!((p[0] - want).abs() < 1e-4 && (p[1] - 2.0 * want).abs() < 2e-4);
            }
        }
        // Ten agents do not qualify.
        let mut ten = s.clone();
        ten.agents = 10;
        ten.past.truncate(10 * obs);
        ten.future.truncate(10 * pred);
        ten.past_valid.truncate(10 * obs);
        ten.future_valid.truncate(10 * pred);
        assert!(socialvae_on_groupnet_grid(&ten).is_none());
    }

    /// An npy v1.0 file with the given header fields and raw data bytes.
    pub(crate) fn npy_bytes(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let f = if fortran { "True" } else { "False" };
        let mut h = format!("{{'descr': '{descr}', 'fortran_order': {f}, 'shape': {shape}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(h.len() as u16).to_le_bytes());
        out.extend_from_slice(h.as_bytes());
        out.extend_from_slice(data);
        out
    }

    /// `[n, 15, 11, 2]` `<f4` values `s*1000 + t*100 + a*2 + xy`, as raw bytes.
    pub(crate) fn sample_data(n: usize) -> Vec<u8> {
        let mut data = Vec::new();
        for s in 0..n {
            for t in 0..15 {
                for a in 0..11 {
                    for xy in 0..2 {
                        data.extend_from_slice(
                            &((s * 1000 + t * 100 + a * 2 + xy) as f32).to_le_bytes(),
                        );
                    }
                }
            }
        }
        data
    }

    pub(crate) fn write_npy(path: &Path, n: usize) {
        let shape = format!("({n}, 15, 11, 2)");
        std::fs::write(path, npy_bytes("<f4", false, &shape, &sample_data(n))).unwrap();
    }

    #[test]
    fn groupnet_layout_units_and_take() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("train.npy");
        write_npy(&p, 3);
        let arr = read_groupnet_npy(&p).unwrap();
        assert_eq!(arr.samples, 3);
        let scenes = groupnet_scenes(&arr, Some(2), NbaUnits::Feet, "train");
        assert_eq!(scenes.len(), 2);
        let s = &scenes[1];
        assert_eq!((s.agents, s.t_obs, s.t_pred), (11, 5, 10));
        // agent 10 (the ball), t = 5 is the first future step: 1000 + 500 + 20.
        assert_eq!(s.future_at(10, 0), [1520.0, 1521.0]);
        assert_eq!(s.past_at(3, 4), [1406.0, 1407.0]);
        let m = groupnet_scenes(&arr, None, NbaUnits::GroupnetMetres, "train");
        assert_eq!(m.len(), 3);
        // GroupNet: feet / (94/28) in float32 (numpy casts the Python float to f32).
        assert_eq!(m[0].past_at(0, 0)[1], 1.0f32 / 3.357_143_f32);
        assert_eq!(m[0].past_at(0, 0)[1], 0.297_872_33);
    }
}
