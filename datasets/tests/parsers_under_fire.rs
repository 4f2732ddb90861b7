//! Parsers under fire: every adapter gets mutated copies of real files (truncations, byte flips,
//! huge numbers, NaN/inf, deleted/duplicated/swapped lines, garbage, and for npy wrong headers and
//! bad values). Properties, per case:
//! - nothing panics, in the parser or in what turns its output into scenes;
//! - every error names the file and the line (text), or the header field / element (npy), or
//!   says the file is cut short;
//! - every scene that comes out has finite coordinates at its valid points.
//!
//! CI runs [`common::mutate::DEFAULT_CASES`] cases per adapter. The full count:
//! `SSWNP_DATA_DIR=../shared/datasets SSWNP_FUZZ_CASES=100000 cargo test --workspace --test
//! parsers_under_fire -- --nocapture` (prints counts and times; about 2 ms a case).
//! Needs the real files (`SSWNP_DATA_DIR`); skipped with a message without them. Works on copies
//! in a temporary directory.

mod common;

use std::path::{Path, PathBuf};

use common::mutate::{Rng, first_lines, mutate_text, run_cases};
use sswnp::Scene;
use sswnp_datasets::DataError;
use sswnp_datasets::eth_ucy::{self, EthUcyConfig};
use sswnp_datasets::nba::{self, NbaUnits};
use sswnp_datasets::trajnet::{self, AutobotsPrep, TrajnetConfig};

/// Checks that an error is a precise one: it names `path` and a line (within the file),
/// an npy header field or element, or says the file is cut short.
fn check_error(e: &DataError, path: &Path, bytes: &[u8]) -> Result<(), String> {
    let msg = e.to_string();
    if !msg.contains(&path.display().to_string()) {
        return Err(format!("the error does not name the file: {msg}"));
    }
    let lines = bytes.iter().filter(|&&b| b == b'\n').count() + 1;
    match e {
        DataError::Line { line, .. } if (1..=lines).contains(line) => Ok(()),
        DataError::Line { line, .. } => Err(format!(
            "line {line} outside the file's {lines} lines: {msg}"
        )),
        DataError::NpyHeader { .. } | DataError::NpyValue { .. } | DataError::Truncated { .. } => {
            Ok(())
        }
        _ => Err(format!("the error names no line, record or field: {msg}")),
    }
}

fn check_scenes(scenes: &[Scene]) -> Result<(), String> {
    for (i, s) in scenes.iter().enumerate() {
        let ok_len = s.past.len() == s.agents * s.t_obs
            && s.future.len() == s.agents * s.t_pred
            && s.past_valid.len() == s.past.len()
            && s.future_valid.len() == s.future.len();
        if !ok_len {
            return Err(format!("scene {i}: inconsistent lengths"));
        }
        let finite = s
            .past
            .iter()
            .zip(&s.past_valid)
            .chain(s.future.iter().zip(&s.future_valid))
            .all(|(p, &v)| !v || (p[0].is_finite() && p[1].is_finite()));
        if !finite {
            return Err(format!("scene {i}: a valid point is not finite"));
        }
        if !(s.dt.is_finite() && s.dt > 0.0) {
            return Err(format!("scene {i}: dt {}", s.dt));
        }
    }
    Ok(())
}

/// The mutated bytes go to `dir/name`; returns the path.
fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

struct Base {
    name: String,
    bytes: Vec<u8>,
}

fn base(path: &Path, lines: Option<usize>) -> Base {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Base {
        name: path.file_name().unwrap().to_string_lossy().into_owned(),
        bytes: lines.map_or(bytes.clone(), |n| first_lines(&bytes, n)),
    }
}

#[test]
fn eth_ucy_text_under_fire() {
    let Some(data) = common::data_dir("eth_ucy_text_under_fire") else {
        return;
    };
    let root = data.join("eth_ucy");
    let bases: Vec<Base> = [
        "eth/test/biwi_eth.txt",
        "hotel/test/biwi_hotel.txt",
        "univ/test/students001.txt",
        "zara1/test/crowds_zara01.txt",
        "zara2/train/crowds_zara03_train.txt",
    ]
    .iter()
    .map(|f| base(&root.join(f), Some(400)))
    .collect();
    let tmp = tempfile::tempdir().unwrap();
    let cfg = EthUcyConfig::default();
    run_cases("eth-ucy text", 1, |rng, what| {
        let b = rng.pick(&bases);
        let (bytes, w) = mutate_text(&b.bytes, b'\t', rng);
        *what = format!("{}: {w}", b.name);
        let p = write(tmp.path(), &b.name, &bytes);
        match eth_ucy::parse_recording(&p) {
            Err(e) => check_error(&e, &p, &bytes),
            Ok(rec) => match eth_ucy::window_recording(&rec, &cfg) {
                Ok((scenes, _)) => check_scenes(&scenes),
                Err(e) => check_error(&e, &p, &bytes),
            },
        }
    });
}

#[test]
fn nba_socialvae_text_under_fire() {
    let Some(data) = common::data_dir("nba_socialvae_text_under_fire") else {
        return;
    };
    let dir = data.join("nba/socialvae/rebound/test");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    let bases: Vec<Base> = files.iter().take(4).map(|f| base(f, None)).collect();
    let tmp = tempfile::tempdir().unwrap();
    run_cases("nba socialvae text", 2, |rng, what| {
        let b = rng.pick(&bases);
        let (bytes, w) = mutate_text(&b.bytes, b' ', rng);
        *what = format!("{}: {w}", b.name);
        let p = write(tmp.path(), &b.name, &bytes);
        match nba::parse_socialvae(&p) {
            Err(e) => check_error(&e, &p, &bytes),
            Ok(rec) => match nba::socialvae_scenes(&rec, NbaUnits::default()) {
                Ok((scenes, _)) => check_scenes(&scenes),
                Err(e) => check_error(&e, &p, &bytes),
            },
        }
    });
}

/// Rewrites the header dict of an npy file (v1, u16 header length), padded as numpy pads it
/// (`pad`) or not.
fn npy_with_header(dict: &str, body: &[u8], pad: bool) -> Vec<u8> {
    let mut h = dict.to_string();
    if pad {
        while !(10 + h.len() + 1).is_multiple_of(64) {
            h.push(' ');
        }
    }
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((h.len() as u16).to_le_bytes());
    out.extend(h.bytes());
    out.extend(body);
    out
}

fn mutate_npy(real: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    let hlen = u16::from_le_bytes([real[8], real[9]]) as usize;
    let dict = std::str::from_utf8(&real[10..10 + hlen])
        .unwrap()
        .trim_end();
    let body = &real[10 + hlen..];
    let samples = body.len() / (15 * 11 * 2 * 4);
    match rng.below(6) {
        0 => {
            let shapes = [
                format!("({samples}, 15, 11)"),
                format!("({samples}, 15, 11, 2, 1)"),
                format!("({samples}, 15, 12, 2)"),
                format!("({samples}, 11, 15, 2)"),
                "(0, 15, 11, 2)".to_string(),
                format!("({}, 15, 11, 2)", samples + 1),
                "(99999999999999999999, 15, 11, 2)".to_string(),
                "(4611686018427387904, 15, 11, 2)".to_string(),
                "(-1, 15, 11, 2)".to_string(),
                "()".to_string(),
                format!("({samples},)"),
                "(1.5, 15, 11, 2)".to_string(),
            ];
            let shape = rng.pick(&shapes);
            let start = dict.find("'shape': ").unwrap() + "'shape': ".len();
            let end = start + dict[start..].find(')').unwrap() + 1;
            let d = format!("{}{}{}", &dict[..start], shape, &dict[end..]);
            let pad = rng.below(2) == 0;
            (
                npy_with_header(&d, body, pad),
                format!("shape -> {shape} (padded {pad})"),
            )
        }
        1 => {
            let descr = *rng.pick(&[
                "'<f8'", "'>f4'", "'<i4'", "'|b1'", "'<f2'", "'f4'", "'<U4'", "7",
            ]);
            let d = dict.replace("'<f4'", descr);
            (npy_with_header(&d, body, true), format!("descr -> {descr}"))
        }
        2 => {
            let d = dict.replace("'fortran_order': False", "'fortran_order': True");
            (
                npy_with_header(&d, body, true),
                "fortran_order -> True".into(),
            )
        }
        3 => {
            // A non-finite value at a random element.
            let n = body.len() / 4;
            let i = rng.below(n);
            let v = *rng.pick(&[f32::NAN, f32::INFINITY, f32::NEG_INFINITY]);
            let mut out = real.to_vec();
            let at = 10 + hlen + 4 * i;
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
            (out, format!("element {i} -> {v}"))
        }
        4 => {
            // Truncation anywhere, or exactly at an element boundary, or extra bytes.
            let mut out = real.to_vec();
            match rng.below(3) {
                0 => {
                    let at = rng.below(out.len());
                    out.truncate(at);
                    (out, format!("truncate at {at}"))
                }
                1 => {
                    let at = 10 + hlen + 4 * rng.below(body.len() / 4);
                    out.truncate(at);
                    (out, format!("truncate at element boundary {at}"))
                }
                _ => {
                    let extra = 1 + rng.below(64);
                    out.extend(std::iter::repeat_n(0u8, extra));
                    (out, format!("{extra} extra bytes"))
                }
            }
        }
        _ => {
            // Byte flips, mostly in the magic, version, header length and header text.
            let mut out = real.to_vec();
            let mut w = Vec::new();
            for _ in 0..1 + rng.below(3) {
                let at = if rng.below(4) == 0 {
                    rng.below(out.len())
                } else {
                    rng.below(10 + hlen)
                };
                let b = rng.next() as u8;
                out[at] = b;
                w.push(format!("byte {b:#x} at {at}"));
            }
            (out, w.join(", "))
        }
    }
}

#[test]
fn nba_groupnet_npy_under_fire() {
    let Some(data) = common::data_dir("nba_groupnet_npy_under_fire") else {
        return;
    };
    let dir = data.join("nba/groupnet_subset");
    let real = std::fs::read(dir.join("test_nba.npy")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    run_cases("nba groupnet npy", 3, |rng, what| {
        let (bytes, w) = mutate_npy(&real, rng);
        *what = w;
        let p = write(tmp.path(), "test_nba.npy", &bytes);
        match nba::read_groupnet_npy(&p) {
            Err(e) => check_error(&e, &p, &bytes),
            Ok(arr) => check_scenes(&nba::groupnet_scenes(
                &arr,
                None,
                NbaUnits::default(),
                "test_nba",
            )),
        }
    });
}

/// A self-contained piece of a real TrajNet++ file: its first `n` scene lines and every track
/// line inside their frame range (in file order).
fn trajnet_piece(path: &Path, n: usize) -> Base {
    let text = std::fs::read_to_string(path).unwrap();
    let mut scenes = Vec::new();
    let (mut lo, mut hi) = (i64::MAX, i64::MIN);
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        if let Some(s) = v.get("scene")
            && scenes.len() < n
        {
            lo = lo.min(s["s"].as_i64().unwrap());
            hi = hi.max(s["e"].as_i64().unwrap());
            scenes.push(l);
        }
    }
    let mut out = String::new();
    for l in &scenes {
        out += l;
        out.push('\n');
    }
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        if let Some(t) = v.get("track")
            && (lo..=hi).contains(&t["f"].as_i64().unwrap())
        {
            out += l;
            out.push('\n');
        }
    }
    Base {
        name: path.file_name().unwrap().to_string_lossy().into_owned(),
        bytes: out.into_bytes(),
    }
}

#[test]
fn trajnet_ndjson_under_fire() {
    let Some(data) = common::data_dir("trajnet_ndjson_under_fire") else {
        return;
    };
    let root = data.join("trajnetpp/DATA_BLOCK");
    let bases = vec![
        trajnet_piece(&root.join("trajdata/train/biwi_hotel.ndjson"), 6),
        trajnet_piece(&root.join("trajdata/train/crowds_zara01.ndjson"), 4),
        base(
            &root.join("collision_test/test_private/collision_test.ndjson"),
            None,
        ),
    ];
    for b in &bases {
        assert!(b.bytes.len() > 200, "{}: piece too small", b.name);
    }
    let tmp = tempfile::tempdir().unwrap();
    let configs = [
        TrajnetConfig::default(),
        TrajnetConfig {
            autobots: Some(AutobotsPrep::default()),
            keep_future_only: false,
        },
    ];
    run_cases("trajnet++ ndjson", 4, |rng, what| {
        let b = rng.pick(&bases);
        let (bytes, w) = mutate_text(&b.bytes, b',', rng);
        let cfg = rng.pick(&configs);
        *what = format!("{}: {w} (autobots {})", b.name, cfg.autobots.is_some());
        let p = write(tmp.path(), &b.name, &bytes);
        match trajnet::parse_ndjson(&p) {
            Err(e) => check_error(&e, &p, &bytes),
            Ok(file) => match trajnet::build_scenes(&file, cfg) {
                Ok((scenes, _)) => check_scenes(&scenes),
                Err(e) => check_error(&e, &p, &bytes),
            },
        }
    });
}

#[test]
fn the_mutations_reach_every_branch_of_the_check() {
    // The property is not vacuous: unmutated real-looking input parses, and known-bad input
    // yields errors the check accepts or rejects as it should.
    let tmp = tempfile::tempdir().unwrap();
    let good = b"780\t1.0\t8.46\t3.59\n790\t1.0\t9.57\t3.79\n";
    let p = write(tmp.path(), "rec.txt", good);
    assert!(eth_ucy::parse_recording(&p).is_ok());
    let bad = b"780\t1.0\tnan\t3.59\n";
    let p = write(tmp.path(), "rec.txt", bad);
    let e = eth_ucy::parse_recording(&p).unwrap_err();
    assert!(check_error(&e, &p, bad).is_ok(), "{e}");
    let vague = DataError::Config("something".into());
    assert!(check_error(&vague, &p, bad).is_err());
    let other_file = tmp.path().join("other.txt");
    assert!(check_error(&e, &other_file, bad).is_err());
    // The mutator changes its input and is deterministic per case.
    let mut a = Rng::for_case(1, 7);
    let mut b = Rng::for_case(1, 7);
    let base = first_lines(
        &std::iter::repeat_n(&good[..], 50)
            .flatten()
            .copied()
            .collect::<Vec<_>>(),
        40,
    );
    let (ma, wa) = mutate_text(&base, b'\t', &mut a);
    let (mb, wb) = mutate_text(&base, b'\t', &mut b);
    assert_eq!((ma.clone(), wa.clone()), (mb, wb));
    assert!(ma != base || wa.is_empty(), "{wa}");
}
