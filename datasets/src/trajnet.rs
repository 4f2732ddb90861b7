//! TrajNet++ `.ndjson` files: scenes around a primary pedestrian, observe 9 + predict 12.
//!
//! Provenance: the scene assembly follows `trajnetplusplustools.Reader` (`reader.py`,
//! `vita-epfl/trajnetplusplustools`): a scene line `{"scene": {id, p, s, e, fps, tag}}` selects
//! the track rows `{"track": {f, p, x, y}}` of frames `s..=e`, the primary pedestrian first and the
//! others in order of first appearance. The optional preparation and the split follow AutoBots
//! (`roggirg/AutoBots`, `datasets/trajnetpp/create_data_npys.py` and `dataset.py`): keep the 6
//! agents closest to the primary, centre on its last observed point, rotate its last heading to
//! +y, pad with a mask; the first 10 % of each file's scenes are the validation split.
//!
//! Deviations, each for a stated reason:
//! * Neighbours with no observed point are dropped by default and counted
//!   ([`TrajnetReport::future_only_dropped`]): their mere presence would tell a model something
//!   from after `t_obs`. `keep_future_only` restores the Reader's behaviour.
//! * AutoBots ranks neighbours by their distance over all 21 frames, which lets the future pick
//!   the input; [`Ranking::Observed`] (the default) ranks over the 9 observed frames and
//!   [`Ranking::FullWindow`] reproduces AutoBots.
//! * AutoBots' `Reader.scenes(sample=1.0)` calls the unseeded `random.sample`, so its "first
//!   10 %" is really a random 10 % that cannot be rebuilt; the file order is used here.
//! * Scenes of the test layout (tracks for the 9 observed frames only, as `collision_test`) load
//!   with an all-invalid future and are counted in [`TrajnetReport::without_ground_truth`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sswnp::{Scene, SceneBatcher, SceneMeta};

use crate::error::{DataError, LineError, Result, io_err, line_err};

/// Observed frames, the current one included (TrajNet++ protocol).
pub const OBS_LEN: usize = 9;
/// Predicted frames.
pub const PRED_LEN: usize = 12;
/// Frames of a scene: `s..=e` in 20 equal steps.
pub const SCENE_LEN: usize = OBS_LEN + PRED_LEN;
/// Agents kept by the AutoBots preparation: the primary and its 5 closest neighbours (`N = 6`).
pub const AUTOBOTS_AGENTS: usize = 6;
/// Fraction of each file's scenes that AutoBots uses for validation (`int(len(scene) * 0.1)`).
pub const AUTOBOTS_VAL_FRACTION: f64 = 0.1;
/// Frame rate assumed when a scene line has no `fps` (TrajNet++'s 2.5 fps); counted when used.
pub const DEFAULT_FPS: f64 = 2.5;

/// Real training files kept in git by trajnetplusplusbaselines (`DATA_BLOCK/trajdata/train`).
pub const REAL_TRAIN_DIR: &str = "DATA_BLOCK/trajdata/train";
/// The toy collision test, public and private halves.
pub const COLLISION_TEST: [(&str, &str); 2] = [
    (
        "test",
        "DATA_BLOCK/collision_test/test/collision_test.ndjson",
    ),
    (
        "test_private",
        "DATA_BLOCK/collision_test/test_private/collision_test.ndjson",
    ),
];
/// Where the official v4.0 `train.zip` puts the synthetic data (`orca_synth.ndjson`, the file
/// AutoBots trains on); optional, read when present.
pub const SYNTH_TRAIN_DIR: &str = "train/synth_data";

/// How the AutoBots preparation ranks neighbours.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ranking {
    /// Smallest distance to the primary over the observed frames (no future information).
    #[default]
    Observed,
    /// Smallest distance over all 21 frames, exactly as AutoBots' `drop_distant` (leaks the
    /// future into the choice of agents).
    FullWindow,
}

/// The AutoBots scene preparation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutobotsPrep {
    /// Agents kept, the primary included.
    pub agents: usize,
    /// How neighbours are ranked.
    pub ranking: Ranking,
}

impl Default for AutobotsPrep {
    fn default() -> Self {
        Self {
            agents: AUTOBOTS_AGENTS,
            ranking: Ranking::Observed,
        }
    }
}

/// TrajNet++ loading options.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrajnetConfig {
    /// Apply the AutoBots preparation (centre, rotate, keep the closest agents).
    pub autobots: Option<AutobotsPrep>,
    /// Keep neighbours that appear only after `t_obs` (as `trajnetplusplustools.Reader`).
    pub keep_future_only: bool,
}

impl TrajnetConfig {
    /// The batcher for these scenes: with the AutoBots preparation every batch is padded to
    /// `agents` agents (padding masked), as AutoBots' fixed `(21, 6, 2)` arrays.
    pub fn batcher(&self) -> SceneBatcher {
        SceneBatcher {
            min_agents: self.autobots.as_ref().map_or(0, |a| a.agents),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneRec {
    id: i64,
    p: i64,
    s: i64,
    e: i64,
    #[serde(default)]
    fps: Option<f64>,
    #[serde(default)]
    #[allow(dead_code)]
    tag: Option<serde_json::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrackRec {
    f: i64,
    p: i64,
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LineRec {
    #[serde(default)]
    scene: Option<SceneRec>,
    #[serde(default)]
    track: Option<TrackRec>,
}

/// A scene line.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneRow {
    /// Line in the file (1-based).
    pub line: usize,
    /// Scene id.
    pub id: i64,
    /// Primary pedestrian.
    pub primary: i64,
    /// First frame.
    pub start: i64,
    /// Last frame.
    pub end: i64,
    /// Frames per second, if given.
    pub fps: Option<f64>,
}

/// A track line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackRow {
    /// Frame id.
    pub frame: i64,
    /// Pedestrian id.
    pub ped: i64,
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
}

/// A parsed `.ndjson` file.
#[derive(Clone, Debug)]
pub struct TrajnetFile {
    /// The file.
    pub path: PathBuf,
    /// Scene lines, in file order.
    pub scenes: Vec<SceneRow>,
    /// Track lines, in file order.
    pub tracks: Vec<TrackRow>,
}

/// Reads and validates a TrajNet++ `.ndjson` file.
pub fn parse_ndjson(path: &Path) -> Result<TrajnetFile> {
    let text = crate::error::read_text(path)?;
    parse_ndjson_str(path, &text)
}

/// Parses the text of an `.ndjson` file; `path` is only used in error messages.
pub fn parse_ndjson_str(path: &Path, text: &str) -> Result<TrajnetFile> {
    if text.is_empty() {
        return Err(DataError::Truncated {
            path: path.into(),
            msg: "the file is empty".into(),
        });
    }
    let mut scenes = Vec::new();
    let mut tracks = Vec::new();
    let mut seen_track: HashMap<(i64, i64), usize> = HashMap::new();
    let mut seen_scene: HashMap<i64, usize> = HashMap::new();
    let n_lines = text.split_terminator('\n').count();
    for (i, line) in text.split_terminator('\n').enumerate() {
        let ln = i + 1;
        let rec: LineRec = serde_json::from_str(line).map_err(|e| {
            if e.is_eof() && ln == n_lines {
                DataError::Truncated {
                    path: path.into(),
                    msg: format!("line {ln} ends inside a JSON object: {e}"),
                }
            } else {
                line_err(path, ln, LineError::Json(e.to_string()))
            }
        })?;
        match (rec.scene, rec.track) {
            (Some(s), None) => {
                if let Some(first) = seen_scene.insert(s.id, ln) {
                    return Err(line_err(
                        path,
                        ln,
                        LineError::Invalid(format!("scene id {} repeats line {first}", s.id)),
                    ));
                }
                // The scenes' step `dt = 1/fps` is an f32: it must come out finite and > 0.
                if let Some(fps) = s.fps
                    && !(fps.is_finite() && fps > 0.0 && {
                        let dt = (1.0 / fps) as f32;
                        dt.is_finite() && dt > 0.0
                    })
                {
                    return Err(line_err(
                        path,
                        ln,
                        LineError::Invalid(format!(
                            "fps must be > 0 with 1/fps finite, found {fps:e}"
                        )),
                    ));
                }
                scenes.push(SceneRow {
                    line: ln,
                    id: s.id,
                    primary: s.p,
                    start: s.s,
                    end: s.e,
                    fps: s.fps,
                });
            }
            (None, Some(t)) => {
                for (column, v) in [("x", t.x), ("y", t.y)] {
                    // Scenes hold f32: a value beyond f32's range would become infinite.
                    if !(v as f32).is_finite() {
                        return Err(line_err(
                            path,
                            ln,
                            LineError::NonFinite {
                                column,
                                field: v.to_string(),
                            },
                        ));
                    }
                }
                if let Some(first_line) = seen_track.insert((t.f, t.p), ln) {
                    return Err(line_err(
                        path,
                        ln,
                        LineError::Duplicate {
                            frame: t.f,
                            id: t.p,
                            first_line,
                        },
                    ));
                }
                tracks.push(TrackRow {
                    frame: t.f,
                    ped: t.p,
                    x: t.x,
                    y: t.y,
                });
            }
            _ => {
                return Err(line_err(
                    path,
                    ln,
                    LineError::Json("expected exactly one of \"scene\" or \"track\"".into()),
                ));
            }
        }
    }
    if !text.ends_with('\n') && !text.ends_with('}') {
        return Err(DataError::Truncated {
            path: path.into(),
            msg: format!("line {n_lines} is cut short"),
        });
    }
    Ok(TrajnetFile {
        path: path.into(),
        scenes,
        tracks,
    })
}

/// What the assembly dropped or noticed.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrajnetReport {
    /// Scene lines read.
    pub scene_lines: usize,
    /// Neighbours left out because they have no observed point.
    pub future_only_dropped: usize,
    /// Neighbours left out by the AutoBots preparation (beyond the closest `agents`).
    pub distant_dropped: usize,
    /// Scenes whose primary has no future rows (test layout); their future is all invalid.
    pub without_ground_truth: usize,
    /// Scenes without `fps`, given [`DEFAULT_FPS`].
    pub default_fps: usize,
}

impl TrajnetReport {
    /// Adds another report's counts.
    pub fn add(&mut self, o: &TrajnetReport) {
        self.scene_lines += o.scene_lines;
        self.future_only_dropped += o.future_only_dropped;
        self.distant_dropped += o.distant_dropped;
        self.without_ground_truth += o.without_ground_truth;
        self.default_fps += o.default_fps;
    }
}

struct Agent {
    id: i64,
    pts: [Option<[f64; 2]>; SCENE_LEN],
}

impl Agent {
    fn observed(&self) -> bool {
        self.pts[..OBS_LEN].iter().any(Option::is_some)
    }
}

/// Builds the scenes of a parsed file, in file order.
///
/// Each scene: agents primary first (`SceneMeta::primary = Some(0)`), `past`: `agents * 9`
/// points, `future`: `agents * 12` points, with validity masks; metres, absolute unless the
/// AutoBots preparation is on (then centred and rotated, at most `agents` agents).
pub fn build_scenes(
    file: &TrajnetFile,
    cfg: &TrajnetConfig,
) -> Result<(Vec<Scene>, TrajnetReport)> {
    build_scene_lines(file, &file.scenes, cfg)
}

fn build_scene_lines(
    file: &TrajnetFile,
    scene_lines: &[SceneRow],
    cfg: &TrajnetConfig,
) -> Result<(Vec<Scene>, TrajnetReport)> {
    if let Some(a) = &cfg.autobots
        && a.agents == 0
    {
        return Err(DataError::Config(
            "trajnet: autobots.agents must be at least 1".into(),
        ));
    }
    let path = file.path.as_path();
    let mut by_frame: HashMap<i64, Vec<usize>> = HashMap::new();
    for (i, t) in file.tracks.iter().enumerate() {
        by_frame.entry(t.frame).or_default().push(i);
    }
    let mut by_ped: HashMap<i64, Vec<usize>> = HashMap::new();
    for (i, t) in file.tracks.iter().enumerate() {
        by_ped.entry(t.ped).or_default().push(i);
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut report = TrajnetReport {
        scene_lines: scene_lines.len(),
        ..Default::default()
    };
    let mut out = Vec::with_capacity(scene_lines.len());
    for sc in scene_lines {
        let bad = |msg: String| line_err(path, sc.line, LineError::Invalid(msg));
        let span = sc.end - sc.start;
        if span <= 0 || span % (SCENE_LEN as i64 - 1) != 0 {
            return Err(bad(format!(
                "scene frames {}..={} are not {SCENE_LEN} frames at a fixed step",
                sc.start, sc.end
            )));
        }
        let step = span / (SCENE_LEN as i64 - 1);
        let slot = |f: i64| -> Option<usize> {
            let d = f - sc.start;
            (d >= 0 && d % step == 0 && d / step < SCENE_LEN as i64).then(|| (d / step) as usize)
        };

        let mut primary = Agent {
            id: sc.primary,
            pts: [None; SCENE_LEN],
        };
        for &ti in by_ped.get(&sc.primary).map(Vec::as_slice).unwrap_or(&[]) {
            let t = file.tracks[ti];
            if t.frame < sc.start || t.frame > sc.end {
                continue;
            }
            match slot(t.frame) {
                Some(k) => primary.pts[k] = Some([t.x, t.y]),
                None => {
                    return Err(bad(format!(
                        "primary {} has a row at frame {} off the scene's frame step {step}",
                        sc.primary, t.frame
                    )));
                }
            }
        }
        if let Some(k) = primary.pts[..OBS_LEN].iter().position(Option::is_none) {
            return Err(bad(format!(
                "primary {} is missing at observed frame {}",
                sc.primary,
                sc.start + k as i64 * step
            )));
        }
        let fut = primary.pts[OBS_LEN..]
            .iter()
            .filter(|p| p.is_some())
            .count();
        if fut == 0 {
            report.without_ground_truth += 1;
        } else if fut != PRED_LEN {
            return Err(bad(format!(
                "primary {} has {fut} of {PRED_LEN} future frames (all or none expected)",
                sc.primary
            )));
        }

        // Neighbours in order of first appearance, as the Reader's `track_rows_to_paths`.
        let mut order: Vec<i64> = Vec::new();
        let mut agents: HashMap<i64, Agent> = HashMap::new();
        for k in 0..SCENE_LEN {
            let f = sc.start + k as i64 * step;
            for &ti in by_frame.get(&f).map(Vec::as_slice).unwrap_or(&[]) {
                let t = file.tracks[ti];
                if t.ped == sc.primary {
                    continue;
                }
                let a = agents.entry(t.ped).or_insert_with(|| {
                    order.push(t.ped);
                    Agent {
                        id: t.ped,
                        pts: [None; SCENE_LEN],
                    }
                });
                a.pts[k] = Some([t.x, t.y]);
            }
        }
        let mut list = vec![primary];
        list.extend(order.iter().filter_map(|id| agents.remove(id)));

        let full_window = matches!(&cfg.autobots, Some(a) if a.ranking == Ranking::FullWindow);
        if !(cfg.keep_future_only || full_window) {
            let before = list.len();
            let primary = list.remove(0);
            list.retain(Agent::observed);
            list.insert(0, primary);
            report.future_only_dropped += before - list.len();
        }
        if let Some(prep) = &cfg.autobots {
            let before = list.len();
            list = autobots_prepare(list, prep);
            report.distant_dropped += before - list.len();
        }

        let fps = sc.fps.unwrap_or_else(|| {
            report.default_fps += 1;
            DEFAULT_FPS
        });
        let n = list.len();
        let mut past = vec![[0f32; 2]; n * OBS_LEN];
        let mut future = vec![[0f32; 2]; n * PRED_LEN];
        let mut past_valid = vec![false; n * OBS_LEN];
        let mut future_valid = vec![false; n * PRED_LEN];
        for (a, ag) in list.iter().enumerate() {
            for (k, p) in ag.pts.iter().enumerate() {
                if let Some([x, y]) = *p {
                    if k < OBS_LEN {
                        past[a * OBS_LEN + k] = [x as f32, y as f32];
                        past_valid[a * OBS_LEN + k] = true;
                    } else {
                        future[a * PRED_LEN + k - OBS_LEN] = [x as f32, y as f32];
                        future_valid[a * PRED_LEN + k - OBS_LEN] = true;
                    }
                }
            }
        }
        out.push(Scene {
            agents: n,
            t_obs: OBS_LEN,
            t_pred: PRED_LEN,
            dt: (1.0 / fps) as f32,
            past,
            future,
            past_valid,
            future_valid,
            meta: SceneMeta {
                dataset: crate::DatasetId::Trajnet.name().to_string(),
                source: stem.clone(),
                start_frame: sc.start,
                agent_ids: list.iter().map(|a| a.id).collect(),
                primary: Some(0),
            },
        });
    }
    Ok((out, report))
}

/// AutoBots' `drop_distant` + `center_scene` on one scene (primary first in `list`).
fn autobots_prepare(list: Vec<Agent>, prep: &AutobotsPrep) -> Vec<Agent> {
    let frames = match prep.ranking {
        Ranking::Observed => OBS_LEN,
        Ranking::FullWindow => SCENE_LEN,
    };
    let p = &list[0];
    let dist: Vec<f64> = list
        .iter()
        .map(|a| {
            (0..frames)
                .filter_map(|k| match (a.pts[k], p.pts[k]) {
                    (Some(q), Some(r)) => Some((q[0] - r[0]).powi(2) + (q[1] - r[1]).powi(2)),
                    _ => None,
                })
                .fold(f64::NAN, f64::min)
        })
        .collect();
    let mut idx: Vec<usize> = (0..list.len()).collect();
    // numpy's argsort puts NaN (never together with the primary) last.
    idx.sort_by(|&i, &j| match (dist[i].is_nan(), dist[j].is_nan()) {
        (false, false) => dist[i].total_cmp(&dist[j]),
        (a, b) => a.cmp(&b),
    });
    idx.truncate(prep.agents);
    let mut slots: Vec<Option<Agent>> = list.into_iter().map(Some).collect();
    let mut kept: Vec<Agent> = idx.iter().filter_map(|&i| slots[i].take()).collect();

    // The primary is present at both last observed frames (checked by the caller).
    let (last, prev) = match (kept[0].pts[OBS_LEN - 1], kept[0].pts[OBS_LEN - 2]) {
        (Some(l), Some(p)) => (l, p),
        _ => return kept,
    };
    let theta = (last[1] - prev[1]).atan2(last[0] - prev[0]);
    let rotation = -theta + std::f64::consts::FRAC_PI_2;
    let (st, ct) = rotation.sin_cos();
    for a in &mut kept {
        for q in a.pts.iter_mut().flatten() {
            let (x, y) = (q[0] - last[0], q[1] - last[1]);
            *q = [x * ct - y * st, x * st + y * ct];
        }
    }
    kept
}

/// AutoBots' validation size for `n` scenes: `int(n * 0.1)`.
pub fn autobots_val_len(n: usize) -> usize {
    (n as f64 * AUTOBOTS_VAL_FRACTION) as usize
}

/// AutoBots' split: the first 10 % of a file's scenes (file order) are val, the rest train.
pub fn autobots_split(scenes: Vec<Scene>) -> (Vec<Scene>, Vec<Scene>) {
    let val_len = autobots_val_len(scenes.len());
    let mut train = scenes;
    let val: Vec<Scene> = train.drain(..val_len).collect();
    (train, val)
}

/// Scenes of one part with what their assembly dropped.
pub type PartScenes = (Vec<Scene>, TrajnetReport);

/// One training file split as AutoBots does, each part with its own report: `(train, val)`.
pub fn load_file_split(path: &Path, cfg: &TrajnetConfig) -> Result<(PartScenes, PartScenes)> {
    let f = parse_ndjson(path)?;
    if f.scenes.is_empty() {
        return Err(DataError::EmptySplit {
            what: "trajnet file has no scene line".into(),
            dir: path.into(),
        });
    }
    let (val_lines, train_lines) = f.scenes.split_at(autobots_val_len(f.scenes.len()));
    let val = build_scene_lines(&f, val_lines, cfg)?;
    let train = build_scene_lines(&f, train_lines, cfg)?;
    Ok((train, val))
}

/// A `.ndjson` file of the data directory with its role.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TrajnetFileRef {
    /// `real` (DATA_BLOCK train), `synth` (official `train/synth_data`) or `collision_test`.
    pub group: &'static str,
    /// `train` for training files (split further by [`autobots_split`]); `test`/`test_private`.
    pub part: &'static str,
    /// The file.
    pub path: PathBuf,
}

fn ndjson_in(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let p = e.map_err(io_err(dir))?.path();
        if p.extension().is_some_and(|x| x == "ndjson") {
            v.push(p);
        }
    }
    v.sort();
    Ok(v)
}

/// The TrajNet++ files present below `data_dir/trajnetpp`; errors when there is none.
pub fn trajnet_files(data_dir: &Path) -> Result<Vec<TrajnetFileRef>> {
    let root = crate::DatasetId::Trajnet.dir(data_dir);
    let mut out = Vec::new();
    let real = root.join(REAL_TRAIN_DIR);
    if real.is_dir() {
        out.extend(ndjson_in(&real)?.into_iter().map(|path| TrajnetFileRef {
            group: "real",
            part: "train",
            path,
        }));
    }
    let synth = root.join(SYNTH_TRAIN_DIR);
    if synth.is_dir() {
        out.extend(ndjson_in(&synth)?.into_iter().map(|path| TrajnetFileRef {
            group: "synth",
            part: "train",
            path,
        }));
    }
    for (part, rel) in COLLISION_TEST {
        let path = root.join(rel);
        if path.is_file() {
            out.push(TrajnetFileRef {
                group: "collision_test",
                part,
                path,
            });
        }
    }
    if out.is_empty() {
        return Err(DataError::EmptySplit {
            what: "trajnet: no .ndjson files (run `cargo xtask data fetch trajnet`)".into(),
            dir: root,
        });
    }
    Ok(out)
}

/// Loads one file into scenes; errors on a file with no scene.
pub fn load_file(path: &Path, cfg: &TrajnetConfig) -> Result<(Vec<Scene>, TrajnetReport)> {
    let f = parse_ndjson(path)?;
    if f.scenes.is_empty() {
        return Err(DataError::EmptySplit {
            what: "trajnet file has no scene line".into(),
            dir: path.into(),
        });
    }
    build_scenes(&f, cfg)
}

/// All training files of a group (`real` or `synth`), each split by [`autobots_split`]; returns
/// `(train, val)`, file by file in sorted order.
pub fn load_train_val(
    data_dir: &Path,
    group: &str,
    cfg: &TrajnetConfig,
) -> Result<(Vec<Scene>, Vec<Scene>, TrajnetReport)> {
    let files: Vec<_> = trajnet_files(data_dir)?
        .into_iter()
        .filter(|f| f.group == group && f.part == "train")
        .collect();
    if files.is_empty() {
        return Err(DataError::EmptySplit {
            what: format!("trajnet group `{group}` has no training file"),
            dir: crate::DatasetId::Trajnet.dir(data_dir),
        });
    }
    let (mut train, mut val, mut report) = (Vec::new(), Vec::new(), TrajnetReport::default());
    for f in files {
        let ((t, rt), (v, rv)) = load_file_split(&f.path, cfg)?;
        train.extend(t);
        val.extend(v);
        report.add(&rt);
        report.add(&rv);
    }
    Ok((train, val, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> TrajnetFile {
        parse_ndjson_str(Path::new("t.ndjson"), text).unwrap()
    }

    /// A scene of primary 1 walking +x and neighbours 2 (close, observed), 3 (far, observed)
    /// and 4 (future only).
    pub(crate) fn toy() -> String {
        let mut s = String::from(
            "{\"scene\": {\"id\": 0, \"p\": 1, \"s\": 0, \"e\": 20, \"fps\": 2.5, \"tag\": [3, [2]]}}\n",
        );
        for f in 0..21 {
            s += &format!(
                "{{\"track\": {{\"f\": {f}, \"p\": 1, \"x\": {}, \"y\": 1.0}}}}\n",
                f as f64 * 0.5
            );
            s += &format!("{{\"track\": {{\"f\": {f}, \"p\": 3, \"x\": 0.0, \"y\": 9.0}}}}\n");
            s += &format!(
                "{{\"track\": {{\"f\": {f}, \"p\": 2, \"x\": {}, \"y\": 2.0}}}}\n",
                f as f64 * 0.5
            );
            if f >= 12 {
                s += &format!("{{\"track\": {{\"f\": {f}, \"p\": 4, \"x\": 5.0, \"y\": 1.0}}}}\n");
            }
        }
        s
    }

    #[test]
    fn reader_order_and_future_only_drop() {
        let (scenes, rep) = build_scenes(&file(&toy()), &TrajnetConfig::default()).unwrap();
        assert_eq!(scenes.len(), 1);
        assert_eq!(scenes[0].meta.agent_ids, vec![1, 3, 2]);
        assert_eq!(scenes[0].meta.primary, Some(0));
        assert_eq!(rep.future_only_dropped, 1);
        let cfg = TrajnetConfig {
            keep_future_only: true,
            ..Default::default()
        };
        let (s2, _) = build_scenes(&file(&toy()), &cfg).unwrap();
        assert_eq!(s2[0].meta.agent_ids, vec![1, 3, 2, 4]);
        assert!(s2[0].past_valid[3 * OBS_LEN..].iter().all(|v| !v));
    }

    #[test]
    fn autobots_centres_rotates_and_ranks() {
        let cfg = TrajnetConfig {
            autobots: Some(AutobotsPrep {
                agents: 2,
                ..Default::default()
            }),
            ..Default::default()
        };
        let (scenes, rep) = build_scenes(&file(&toy()), &cfg).unwrap();
        let s = &scenes[0];
        assert_eq!(s.meta.agent_ids, vec![1, 2]);
        assert_eq!(rep.distant_dropped, 1);
        // Last observed primary point is the origin; heading +x becomes +y.
        assert_eq!(s.past_at(0, OBS_LEN - 1), [0.0, 0.0]);
        let p = s.past_at(0, OBS_LEN - 2);
        assert!(p[0].abs() < 1e-6 && (p[1] + 0.5).abs() < 1e-6, "{p:?}");
        let f = s.future_at(0, 0);
        assert!(f[0].abs() < 1e-6 && (f[1] - 0.5).abs() < 1e-6, "{f:?}");
        // Neighbour 2 walks 1 m to the primary's left (+y in the file, -x after the turn).
        let q = s.past_at(1, OBS_LEN - 1);
        assert!((q[0] + 1.0).abs() < 1e-6 && q[1].abs() < 1e-6, "{q:?}");
        assert_eq!(cfg.batcher().min_agents, 2);
    }

    #[test]
    fn full_window_ranking_lets_the_future_choose() {
        // Agent 4 is only in the future, where it meets the primary (x = 6 at frame 12).
        let mut cfg = TrajnetConfig {
            autobots: Some(AutobotsPrep {
                agents: 2,
                ranking: Ranking::FullWindow,
            }),
            ..Default::default()
        };
        let text = toy().replace("\"p\": 4, \"x\": 5.0", "\"p\": 4, \"x\": 6.0");
        let (s, _) = build_scenes(&file(&text), &cfg).unwrap();
        assert_eq!(s[0].meta.agent_ids, vec![1, 4]);
        cfg.autobots.as_mut().unwrap().ranking = Ranking::Observed;
        let (s, _) = build_scenes(&file(&text), &cfg).unwrap();
        assert_eq!(s[0].meta.agent_ids, vec![1, 2]);
    }

    #[test]
    fn test_layout_has_no_ground_truth() {
        let mut s = String::from(
            "{\"scene\": {\"id\": 0, \"p\": 1, \"s\": 1, \"e\": 21, \"fps\": 2.5, \"tag\": 0}}\n",
        );
        for f in 1..=9 {
            s += &format!(
                "{{\"track\": {{\"f\": {f}, \"p\": 1, \"x\": 0.1, \"y\": {}}}}}\n",
                f as f64
            );
        }
        let (scenes, rep) = build_scenes(&file(&s), &TrajnetConfig::default()).unwrap();
        assert_eq!(rep.without_ground_truth, 1);
        assert!(scenes[0].future_valid.iter().all(|v| !v));
    }

    #[test]
    fn split_is_first_tenth() {
        let mk = |i: i64| {
            let mut s = Scene::complete(
                1,
                1,
                0.4,
                vec![[0.0; 2]],
                vec![[0.0; 2]],
                SceneMeta::default(),
            );
            s.meta.start_frame = i;
            s
        };
        let (train, val) = autobots_split((0..229).map(mk).collect());
        assert_eq!((train.len(), val.len()), (207, 22));
        assert_eq!(val[0].meta.start_frame, 0);
        assert_eq!(train[0].meta.start_frame, 22);
    }
}
