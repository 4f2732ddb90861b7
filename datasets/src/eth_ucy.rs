//! ETH-UCY with the Social-GAN leave-one-scene-out splits.
//!
//! Provenance: the windowing follows `TrajectoryDataset` in `agrimgupta92/sgan`
//! (`sgan/data/trajectories.py`), which Social-STGCNN, Graph-TERN and SSAGCN copy unchanged; the
//! files are the ones those repositories ship in `datasets/` (see `DATASETS.md`).
//!
//! * A recording is windowed over its **sorted unique frame ids** (not over time), with windows
//!   of `obs_len + pred_len` frames and stride `skip`.
//! * A pedestrian enters a window only if it has a row in every one of its frames.
//! * A window becomes a [`Scene`] only if more than `min_ped` pedestrians enter it.
//! * Pedestrians are in ascending id order inside a scene: Graph-TERN's convolutions see agents in
//!   that order, so it is part of the protocol.
//! * Positions are the file's metres, unchanged (absolute, per-recording origin).
//!
//! Deviations from sgan, all of which leave the sequences identical on the real files:
//! * sgan reads `os.listdir` order; files are read here in sorted name order.
//! * sgan crashes on a pedestrian with a row in the first and the last frame of a window but a hole
//!   in between; here it is dropped from that window and counted in
//!   [`WindowReport::gapped_tracks`].
//! * Malformed rows, NaN coordinates and duplicate (frame, id) pairs are errors (sgan would load
//!   them).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sswnp::{Scene, SceneMeta};

use crate::error::{DataError, LineError, Result, io_err, line_err};
use crate::text_rows::{Rows, coordinate, integer};

/// Observed frames per window (3.2 s at 2.5 fps; Social-GAN's `obs_len`).
pub const OBS_LEN: usize = 8;
/// Predicted frames per window (4.8 s; Social-GAN's `pred_len`).
pub const PRED_LEN: usize = 12;
/// Seconds between two annotated frames: the files keep every 10th video frame at 25 fps.
pub const DT: f32 = 0.4;
/// Frame-id step between consecutive annotated frames in every file (10 video frames).
pub const FRAME_STEP: i64 = 10;
/// A window needs more than this many fully present pedestrians (Social-GAN's `min_ped = 1`).
pub const MIN_PED: usize = 1;
/// Stride between window starts, in unique frames (Social-GAN's `skip = 1`).
pub const SKIP: usize = 1;

/// Columns of a row: `frame_id ped_id x y`, TAB-separated.
const COLUMNS: usize = 4;

/// The eight full recordings; every split file is one of them or its `_train`/`_val` part.
pub const RECORDINGS: [&str; 8] = [
    "biwi_eth",
    "biwi_hotel",
    "crowds_zara01",
    "crowds_zara02",
    "crowds_zara03",
    "students001",
    "students003",
    "uni_examples",
];

/// Held-out recordings of the `eth` split.
pub const ETH_TEST: &[&str] = &["biwi_eth"];
/// Held-out recordings of the `hotel` split.
pub const HOTEL_TEST: &[&str] = &["biwi_hotel"];
/// Held-out recordings of the `univ` split: two recordings of the same place.
pub const UNIV_TEST: &[&str] = &["students001", "students003"];
/// Held-out recordings of the `zara1` split.
pub const ZARA1_TEST: &[&str] = &["crowds_zara01"];
/// Held-out recordings of the `zara2` split.
pub const ZARA2_TEST: &[&str] = &["crowds_zara02"];

/// The five leave-one-scene-out splits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EthSplit {
    /// Test on ETH (biwi_eth).
    Eth,
    /// Test on Hotel (biwi_hotel).
    Hotel,
    /// Test on UCY students001 + students003.
    Univ,
    /// Test on UCY zara01.
    Zara1,
    /// Test on UCY zara02.
    Zara2,
}

/// Which part of a split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Part {
    /// The first ~80 % of the unique frames of every other recording (`*_train.txt`).
    Train,
    /// The last ~20 % of the unique frames of every other recording (`*_val.txt`).
    Val,
    /// The held-out recording(s), complete.
    Test,
}

impl Part {
    /// All parts, in report order.
    pub const ALL: [Part; 3] = [Part::Train, Part::Val, Part::Test];

    /// `train`, `val` or `test`: the folder name.
    pub fn name(self) -> &'static str {
        match self {
            Part::Train => "train",
            Part::Val => "val",
            Part::Test => "test",
        }
    }
}

impl EthSplit {
    /// All splits, in report order.
    pub const ALL: [EthSplit; 5] = [
        EthSplit::Eth,
        EthSplit::Hotel,
        EthSplit::Univ,
        EthSplit::Zara1,
        EthSplit::Zara2,
    ];

    /// `eth`, `hotel`, `univ`, `zara1` or `zara2`: the folder name.
    pub fn name(self) -> &'static str {
        match self {
            EthSplit::Eth => "eth",
            EthSplit::Hotel => "hotel",
            EthSplit::Univ => "univ",
            EthSplit::Zara1 => "zara1",
            EthSplit::Zara2 => "zara2",
        }
    }

    /// Parses a split name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The recordings held out for testing.
    pub fn test_recordings(self) -> &'static [&'static str] {
        match self {
            EthSplit::Eth => ETH_TEST,
            EthSplit::Hotel => HOTEL_TEST,
            EthSplit::Univ => UNIV_TEST,
            EthSplit::Zara1 => ZARA1_TEST,
            EthSplit::Zara2 => ZARA2_TEST,
        }
    }

    /// The recordings whose `_train`/`_val` parts make up train and val: all the others.
    pub fn train_recordings(self) -> Vec<&'static str> {
        let test = self.test_recordings();
        RECORDINGS
            .iter()
            .copied()
            .filter(|r| !test.contains(r))
            .collect()
    }

    /// File names of a part, sorted.
    pub fn file_names(self, part: Part) -> Vec<String> {
        let mut v: Vec<String> = match part {
            Part::Test => self
                .test_recordings()
                .iter()
                .map(|r| format!("{r}.txt"))
                .collect(),
            Part::Train => self
                .train_recordings()
                .iter()
                .map(|r| format!("{r}_train.txt"))
                .collect(),
            Part::Val => self
                .train_recordings()
                .iter()
                .map(|r| format!("{r}_val.txt"))
                .collect(),
        };
        v.sort();
        v
    }

    /// `eth_ucy/<split>/<part>` below `data_dir`.
    pub fn dir(self, data_dir: &Path, part: Part) -> PathBuf {
        crate::DatasetId::EthUcy
            .dir(data_dir)
            .join(self.name())
            .join(part.name())
    }
}

/// Windowing parameters. The defaults are the Social-GAN protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EthUcyConfig {
    /// Observed frames per window.
    pub obs_len: usize,
    /// Predicted frames per window.
    pub pred_len: usize,
    /// Stride between window starts, in unique frames.
    pub skip: usize,
    /// A window needs more than this many fully present pedestrians.
    pub min_ped: usize,
    /// Seconds between two frames.
    pub dt: f32,
    /// Expected frame-id step; windows across larger steps are counted, not dropped.
    pub frame_step: i64,
}

impl Default for EthUcyConfig {
    fn default() -> Self {
        Self {
            obs_len: OBS_LEN,
            pred_len: PRED_LEN,
            skip: SKIP,
            min_ped: MIN_PED,
            dt: DT,
            frame_step: FRAME_STEP,
        }
    }
}

impl EthUcyConfig {
    fn check(&self) -> Result<()> {
        if self.obs_len == 0 || self.pred_len == 0 || self.skip == 0 {
            return Err(DataError::Config(format!(
                "eth-ucy: obs_len ({}), pred_len ({}) and skip ({}) must be at least 1",
                self.obs_len, self.pred_len, self.skip
            )));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(DataError::Config(format!(
                "eth-ucy: dt must be > 0, got {}",
                self.dt
            )));
        }
        Ok(())
    }
}

pub use crate::recording::{Recording, Row};

/// Reads and validates one `frame ped x y` file.
pub fn parse_recording(path: &Path) -> Result<Recording> {
    parse_recording_str(path, &crate::error::read_text(path)?)
}

/// Parses the text of a recording; `path` is only used in error messages.
pub fn parse_recording_str(path: &Path, text: &str) -> Result<Recording> {
    if text.is_empty() {
        return Err(DataError::Truncated {
            path: path.into(),
            msg: "the file is empty".into(),
        });
    }
    let n_lines = text.matches('\n').count();
    if !text.ends_with('\n') {
        // Every upstream file ends with a newline; a missing one means the copy was cut short.
        return Err(DataError::Truncated {
            path: path.into(),
            msg: format!("line {} has no final newline", n_lines + 1),
        });
    }
    let mut rows = Rows::with_capacity(n_lines);
    for (i, line) in text.split_terminator('\n').enumerate() {
        let ln = i + 1;
        let mut fields = [""; COLUMNS];
        let mut found = 0;
        for f in line.split('\t') {
            if found < COLUMNS {
                fields[found] = f;
            }
            found += 1;
        }
        if found != COLUMNS {
            return Err(line_err(
                path,
                ln,
                LineError::ColumnCount {
                    expected: COLUMNS,
                    found,
                },
            ));
        }
        let row = Row {
            frame: integer(path, ln, "frame", fields[0])?,
            id: integer(path, ln, "ped_id", fields[1])?,
            x: coordinate(path, ln, "x", fields[2])?,
            y: coordinate(path, ln, "y", fields[3])?,
        };
        rows.push(path, ln, row)?;
    }
    Ok(rows.into_recording(path))
}

/// What the windowing dropped, deliberately, and what it noticed.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WindowReport {
    /// Window starts looked at (`skip`-spaced starts with a full window of unique frames).
    pub candidate_windows: usize,
    /// Windows dropped because at most `min_ped` pedestrians were fully present.
    pub windows_too_few_agents: usize,
    /// (window, pedestrian) pairs left out of a kept window because the pedestrian misses some
    /// of its frames.
    pub partial_tracks: usize,
    /// Of those, pedestrians present in the first and last frame but not in between (sgan would
    /// crash on them).
    pub gapped_tracks: usize,
    /// Kept windows whose frame ids do not step by `frame_step` throughout (kept, as in sgan).
    pub windows_across_time_gaps: usize,
}

impl WindowReport {
    /// Adds another report's counts.
    pub fn add(&mut self, o: &WindowReport) {
        self.candidate_windows += o.candidate_windows;
        self.windows_too_few_agents += o.windows_too_few_agents;
        self.partial_tracks += o.partial_tracks;
        self.gapped_tracks += o.gapped_tracks;
        self.windows_across_time_gaps += o.windows_across_time_gaps;
    }
}

/// Cuts one recording into scenes (Social-GAN windowing, see the module docs).
///
/// Each scene has `agents` pedestrians in ascending id order, `past`: `agents * obs_len` points
/// and `future`: `agents * pred_len` points (agent-major), all valid, in the file's metres.
pub fn window_recording(rec: &Recording, cfg: &EthUcyConfig) -> Result<(Vec<Scene>, WindowReport)> {
    cfg.check()?;
    let seq_len = cfg.obs_len + cfg.pred_len;
    let mut frames: Vec<i64> = rec.rows.iter().map(|r| r.frame).collect();
    frames.sort_unstable();
    frames.dedup();
    let n = frames.len();
    let mut report = WindowReport::default();
    if n < seq_len {
        return Ok((Vec::new(), report));
    }
    let frame_index: HashMap<i64, usize> =
        frames.iter().enumerate().map(|(i, &f)| (f, i)).collect();

    // Per pedestrian: (frame index, row index), sorted by frame index.
    let mut tracks: HashMap<i64, Vec<(usize, usize)>> = HashMap::new();
    // Per frame index: the pedestrians with a row there (for the partial-track count).
    let mut peds_at: Vec<Vec<i64>> = vec![Vec::new(); n];
    for (ri, r) in rec.rows.iter().enumerate() {
        let fi = frame_index[&r.frame];
        tracks.entry(r.id).or_default().push((fi, ri));
        peds_at[fi].push(r.id);
    }

    // (window start, pedestrian id, row indices of its seq_len frames)
    let mut entries: Vec<(usize, i64, usize)> = Vec::new();
    let mut track_rows: Vec<usize> = Vec::new();
    let mut gapped_at: HashMap<usize, usize> = HashMap::new();
    for (&id, tr) in tracks.iter_mut() {
        tr.sort_unstable();
        for i in 0..tr.len() {
            let w = tr[i].0;
            if w % cfg.skip != 0 || w + seq_len > n {
                continue;
            }
            let last = w + seq_len - 1;
            if i + seq_len - 1 < tr.len() && tr[i + seq_len - 1].0 == last {
                entries.push((w, id, track_rows.len()));
                track_rows.extend(tr[i..i + seq_len].iter().map(|&(_, ri)| ri));
            } else if tr[i..].binary_search_by_key(&last, |&(f, _)| f).is_ok() {
                *gapped_at.entry(w).or_default() += 1;
            }
        }
    }
    entries.sort_unstable_by_key(|&(w, id, _)| (w, id));

    // Distinct pedestrians per window, by a sliding count over the frames.
    let mut distinct = vec![0usize; n];
    let mut count: HashMap<i64, usize> = HashMap::new();
    for f in 0..n {
        for &p in &peds_at[f] {
            *count.entry(p).or_default() += 1;
        }
        if f >= seq_len {
            for &p in &peds_at[f - seq_len] {
                if let Some(c) = count.get_mut(&p) {
                    *c -= 1;
                    if *c == 0 {
                        count.remove(&p);
                    }
                }
            }
        }
        if f + 1 >= seq_len {
            distinct[f + 1 - seq_len] = count.len();
        }
    }

    let stem = rec.stem();
    let mut scenes = Vec::new();
    let mut e = 0;
    for w in (0..=n - seq_len).step_by(cfg.skip) {
        report.candidate_windows += 1;
        let start = e;
        while e < entries.len() && entries[e].0 == w {
            e += 1;
        }
        let group = &entries[start..e];
        if group.len() <= cfg.min_ped {
            report.windows_too_few_agents += 1;
            continue;
        }
        report.partial_tracks += distinct[w] - group.len();
        report.gapped_tracks += gapped_at.get(&w).copied().unwrap_or(0);
        if frames[w..w + seq_len]
            .windows(2)
            .any(|p| p[1] - p[0] != cfg.frame_step)
        {
            report.windows_across_time_gaps += 1;
        }
        let mut past = Vec::with_capacity(group.len() * cfg.obs_len);
        let mut future = Vec::with_capacity(group.len() * cfg.pred_len);
        for &(_, _, off) in group {
            for (t, &ri) in track_rows[off..off + seq_len].iter().enumerate() {
                let r = rec.rows[ri];
                if t < cfg.obs_len {
                    past.push([r.x, r.y])
                } else {
                    future.push([r.x, r.y])
                }
            }
        }
        let meta = SceneMeta {
            dataset: crate::DatasetId::EthUcy.name().to_string(),
            source: stem.clone(),
            start_frame: frames[w],
            agent_ids: group.iter().map(|&(_, id, _)| id).collect(),
            primary: None,
        };
        scenes.push(Scene::complete(
            cfg.obs_len,
            cfg.pred_len,
            cfg.dt,
            past,
            future,
            meta,
        ));
    }
    Ok((scenes, report))
}

/// One loaded (split, part).
#[derive(Clone, Debug)]
pub struct LoadedPart {
    /// The split.
    pub split: EthSplit,
    /// The part.
    pub part: Part,
    /// Files read, in order.
    pub files: Vec<PathBuf>,
    /// Annotation rows read.
    pub rows: usize,
    /// Scenes of all files, in file order, then window order.
    pub scenes: Vec<Scene>,
    /// What the windowing dropped.
    pub report: WindowReport,
}

/// Checks that `dir` holds exactly the files the split constants name.
fn part_files(data_dir: &Path, split: EthSplit, part: Part) -> Result<Vec<PathBuf>> {
    let dir = split.dir(data_dir, part);
    let what = format!("eth-ucy {}/{}", split.name(), part.name());
    let listing = std::fs::read_dir(&dir).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            DataError::Layout {
                path: dir.clone(),
                msg: format!(
                    "{what}: directory missing (run `cargo xtask data fetch eth-ucy`, see DATASETS.md)"
                ),
            }
        } else {
            DataError::Io { path: dir.clone(), source: e }
        }
    })?;
    let mut present = Vec::new();
    for entry in listing {
        let entry = entry.map_err(io_err(&dir))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(".txt") {
            present.push(name);
        }
    }
    if present.is_empty() {
        return Err(DataError::EmptySplit {
            what: format!("{what} has no .txt files"),
            dir,
        });
    }
    let expected = split.file_names(part);
    for name in &present {
        if !expected.contains(name) {
            return Err(DataError::Layout {
                path: dir.join(name),
                msg: format!(
                    "unexpected file in {what}; the split holds {}",
                    expected.join(", ")
                ),
            });
        }
    }
    for name in &expected {
        if !present.contains(name) {
            return Err(DataError::Layout {
                path: dir.join(name),
                msg: format!("missing file of {what} (run `cargo xtask data verify`)"),
            });
        }
    }
    Ok(expected.iter().map(|n| dir.join(n)).collect())
}

/// Loads and windows one (split, part) from `data_dir/eth_ucy/<split>/<part>/`.
///
/// Errors on a missing, extra or malformed file and on a part with no sequence.
pub fn load_part(
    data_dir: &Path,
    split: EthSplit,
    part: Part,
    cfg: &EthUcyConfig,
) -> Result<LoadedPart> {
    let files = part_files(data_dir, split, part)?;
    let mut scenes = Vec::new();
    let mut report = WindowReport::default();
    let mut rows = 0;
    for f in &files {
        let rec = parse_recording(f)?;
        rows += rec.rows.len();
        let (s, r) = window_recording(&rec, cfg)?;
        scenes.extend(s);
        report.add(&r);
    }
    if scenes.is_empty() {
        return Err(DataError::EmptySplit {
            what: format!(
                "eth-ucy {}/{} yields no sequence",
                split.name(),
                part.name()
            ),
            dir: split.dir(data_dir, part),
        });
    }
    Ok(LoadedPart {
        split,
        part,
        files,
        rows,
        scenes,
        report,
    })
}

/// Windows of every `*.txt` recording in `dir` (sorted by file name), for folders outside the
/// split layout such as test fixtures.
pub fn load_dir(dir: &Path, cfg: &EthUcyConfig) -> Result<Vec<Scene>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(crate::error::io_err(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "txt"))
        .collect();
    files.sort();
    let mut scenes = Vec::new();
    for f in files {
        scenes.extend(window_recording(&parse_recording(&f)?, cfg)?.0);
    }
    Ok(scenes)
}

/// Loads all five splits, each with train, val and test (15 parts, report order).
pub fn load_all(data_dir: &Path, cfg: &EthUcyConfig) -> Result<Vec<LoadedPart>> {
    let mut out = Vec::with_capacity(15);
    for split in EthSplit::ALL {
        for part in Part::ALL {
            out.push(load_part(data_dir, split, part, cfg)?);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(text: &str) -> Recording {
        parse_recording_str(Path::new("t.txt"), text).unwrap()
    }

    /// `peds` pedestrians present in frames `0..frames` (ids 0..peds), x = frame, y = id.
    fn grid(frames: i64, peds: &[i64]) -> String {
        let mut s = String::new();
        for f in 0..frames {
            for &p in peds {
                s += &format!("{}\t{}.0\t{}\t{}\n", f * 10, p, f, p);
            }
        }
        s
    }

    #[test]
    fn window_count_and_order() {
        // 25 frames -> 6 windows; ids written out of order must come out ascending.
        let r = rec(&grid(25, &[7, 3, 5]));
        let (scenes, rep) = window_recording(&r, &EthUcyConfig::default()).unwrap();
        assert_eq!(scenes.len(), 6);
        assert_eq!(rep.candidate_windows, 6);
        assert_eq!(scenes[0].meta.agent_ids, vec![3, 5, 7]);
        assert_eq!(scenes[2].meta.start_frame, 20);
        // past of agent 1 (id 5) at t=0 in window 2 is frame 2: x = 2, y = 5.
        assert_eq!(scenes[2].past_at(1, 0), [2.0, 5.0]);
        assert_eq!(scenes[2].future_at(2, 11), [21.0, 7.0]);
    }

    #[test]
    fn single_pedestrian_windows_are_dropped_and_counted() {
        let r = rec(&grid(20, &[1]));
        let (scenes, rep) = window_recording(&r, &EthUcyConfig::default()).unwrap();
        assert!(scenes.is_empty());
        assert_eq!(rep.windows_too_few_agents, 1);
        let cfg = EthUcyConfig {
            min_ped: 0,
            ..Default::default()
        };
        assert_eq!(window_recording(&r, &cfg).unwrap().0.len(), 1);
    }

    #[test]
    fn partial_and_gapped_tracks_are_counted() {
        let mut s = grid(20, &[1, 2]);
        // ped 3: frames 0..19 without frame 5 -> gapped; ped 4: frames 3..19 -> partial.
        for f in 0..20 {
            if f != 5 {
                s += &format!("{}\t3\t0\t0\n", f * 10);
            }
            if f >= 3 {
                s += &format!("{}\t4\t0\t0\n", f * 10);
            }
        }
        let (scenes, rep) = window_recording(&rec(&s), &EthUcyConfig::default()).unwrap();
        assert_eq!(scenes.len(), 1);
        assert_eq!(scenes[0].meta.agent_ids, vec![1, 2]);
        assert_eq!(rep.partial_tracks, 2);
        assert_eq!(rep.gapped_tracks, 1);
    }

    #[test]
    fn time_gaps_are_reported_not_dropped() {
        let mut s = String::new();
        for f in 0..20i64 {
            let frame = if f < 10 { f * 10 } else { f * 10 + 50 };
            for p in 0..2 {
                s += &format!("{frame}\t{p}\t0\t0\n");
            }
        }
        let (scenes, rep) = window_recording(&rec(&s), &EthUcyConfig::default()).unwrap();
        assert_eq!(scenes.len(), 1);
        assert_eq!(rep.windows_across_time_gaps, 1);
    }

    #[test]
    fn split_constants_cover_every_recording_once() {
        for split in EthSplit::ALL {
            let train = split.train_recordings();
            assert_eq!(
                train.len() + split.test_recordings().len(),
                RECORDINGS.len()
            );
            assert!(split.test_recordings().iter().all(|t| !train.contains(t)));
        }
        assert_eq!(EthSplit::Univ.file_names(Part::Val).len(), 6);
        assert_eq!(EthSplit::from_name("zara2"), Some(EthSplit::Zara2));
    }
}
