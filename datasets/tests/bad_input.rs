//! One test per kind of bad input: each must be an error naming the file and the line (or the
//! npy header field), with a message that says what is wrong.

use std::path::{Path, PathBuf};

use sswnp_datasets::DataError;
use sswnp_datasets::eth_ucy::{self, EthSplit, EthUcyConfig, Part};
use sswnp_datasets::nba::{self, NbaPart};
use sswnp_datasets::trajnet::{self, TrajnetConfig};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, bytes).unwrap();
    p
}

fn eth_err(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "rec.txt", text.as_bytes());
    let err = eth_ucy::parse_recording(&p).unwrap_err().to_string();
    assert!(err.contains("rec.txt"), "names the file: {err}");
    err
}

const GOOD: &str = "780\t1.0\t8.46\t3.59\n790\t1.0\t9.57\t3.79\n";

#[test]
fn wrong_column_count() {
    let err = eth_err(&format!("{GOOD}800\t1.0\t10.67\n"));
    assert!(
        err.ends_with("rec.txt:3: wrong column count: expected 4 fields, found 3"),
        "{err}"
    );
    // Spaces instead of TABs are one field, not four.
    let err = eth_err("780 1.0 8.46 3.59\n");
    assert!(
        err.contains("rec.txt:1: wrong column count: expected 4 fields, found 1"),
        "{err}"
    );
}

#[test]
fn non_numeric_field() {
    let err = eth_err(&format!("{GOOD}800\t1.0\tabc\t3.99\n"));
    assert!(
        err.ends_with("rec.txt:3: non-numeric field in column `x`: \"abc\""),
        "{err}"
    );
    let err = eth_err("780\tped7\t8.46\t3.59\n");
    assert!(
        err.contains("rec.txt:1: non-numeric field in column `ped_id`: \"ped7\""),
        "{err}"
    );
    let err = eth_err("780.5\t1\t8.46\t3.59\n");
    assert!(
        err.contains("rec.txt:1: id column `frame` is not an integer: \"780.5\""),
        "{err}"
    );
}

#[test]
fn nan_and_inf_coordinates() {
    let err = eth_err(&format!("{GOOD}800\t1.0\t10.67\tnan\n"));
    assert!(
        err.ends_with("rec.txt:3: non-finite coordinate in column `y`: \"nan\""),
        "{err}"
    );
    let err = eth_err("780\t1.0\tinf\t3.59\n");
    assert!(
        err.contains("rec.txt:1: non-finite coordinate in column `x`: \"inf\""),
        "{err}"
    );
    // Finite in f64 but not in f32.
    let err = eth_err("780\t1.0\t1e39\t3.59\n");
    assert!(
        err.contains("rec.txt:1: non-finite coordinate in column `x`: \"1e39\""),
        "{err}"
    );
}

#[test]
fn duplicate_frame_id_pair() {
    let err = eth_err(&format!("{GOOD}780\t1.0\t8.5\t3.6\n"));
    assert!(
        err.ends_with("rec.txt:3: duplicate (frame, id) pair (780, 1); first seen on line 1"),
        "{err}"
    );
}

#[test]
fn truncated_text_file() {
    let err = eth_err("780\t1.0\t8.46\t3.59\n790\t1.0\t9.5");
    assert!(
        err.contains("rec.txt: truncated file: line 2 has no final newline"),
        "{err}"
    );
    let err = eth_err("");
    assert!(
        err.contains("rec.txt: truncated file: the file is empty"),
        "{err}"
    );
}

#[test]
fn socialvae_rows_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "g.txt",
        b"0 -1 18.0 45.0 BALL\n0 2207 15.3 16.7 REFEREE",
    );
    let err = nba::parse_socialvae(&p).unwrap_err().to_string();
    assert!(
        err.ends_with("g.txt:2: group must be BALL or PLAYER, found \"REFEREE\""),
        "{err}"
    );
    let p = write(
        dir.path(),
        "h.txt",
        b"0 -1 18.0 45.0 BALL\n0 -1 1.0 2.0 BALL",
    );
    let err = nba::parse_socialvae(&p).unwrap_err().to_string();
    assert!(
        err.ends_with("h.txt:2: duplicate (frame, id) pair (0, -1); first seen on line 1"),
        "{err}"
    );
    // Overflowed the frame-step check of the windowing (a panic) before; found by
    // parsers_under_fire.
    let p = write(
        dir.path(),
        "j.txt",
        b"0 -1 18.0 45.0 BALL\n1e30 -1 1.0 2.0 BALL",
    );
    let err = nba::parse_socialvae(&p).unwrap_err().to_string();
    assert!(
        err.ends_with("j.txt:2: id column `frame` is not an integer: \"1e30\""),
        "{err}"
    );
    let p = write(dir.path(), "i.txt", b"0 -1 18.0 45.0");
    let err = nba::parse_socialvae(&p).unwrap_err().to_string();
    assert!(
        err.ends_with("i.txt:1: wrong column count: expected 5 fields, found 4"),
        "{err}"
    );
}

#[test]
fn non_utf8_text_names_the_line() {
    // These were an I/O error naming the file but no line before `read_text`.
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "g.txt",
        b"0 -1 18.0 45.0 BALL\n0 2207 15.\xff3 16.7 PLAYER\n",
    );
    let err = nba::parse_socialvae(&p).unwrap_err().to_string();
    assert!(err.ends_with("g.txt:2: not UTF-8 text"), "{err}");
    let p = write(
        dir.path(),
        "s.ndjson",
        b"{\"track\": 1}\n\n{\"tr\xc3ck\": 2}\n",
    );
    let err = trajnet::parse_ndjson(&p).unwrap_err().to_string();
    assert!(err.ends_with("s.ndjson:3: not UTF-8 text"), "{err}");
}

fn ndjson_err(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "s.ndjson", text.as_bytes());
    let err = trajnet::load_file(&p, &TrajnetConfig::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("s.ndjson"), "names the file: {err}");
    err
}

const SCENE: &str =
    "{\"scene\": {\"id\": 0, \"p\": 1, \"s\": 0, \"e\": 20, \"fps\": 2.5, \"tag\": [1, []]}}\n";

fn track(f: i64, p: i64, x: &str) -> String {
    format!("{{\"track\": {{\"f\": {f}, \"p\": {p}, \"x\": {x}, \"y\": 1.0}}}}\n")
}

#[test]
fn ndjson_bad_records() {
    let err = ndjson_err(&format!("{SCENE}{}", track(0, 1, "\"abc\"")));
    assert!(
        err.contains("s.ndjson:2: invalid JSON record: invalid type: string \"abc\", expected f64"),
        "{err}"
    );
    let err = ndjson_err(&format!(
        "{SCENE}{}{}",
        track(0, 1, "1.0"),
        track(0, 1, "2.0")
    ));
    assert!(
        err.ends_with("s.ndjson:3: duplicate (frame, id) pair (0, 1); first seen on line 2"),
        "{err}"
    );
    let err = ndjson_err(&format!(
        "{SCENE}{{\"track\": {{\"f\": 0, \"p\": 1, \"x\": 1.0, \"y\": 1.0, \"prediction_number\": 0}}}}\n"
    ));
    assert!(
        err.contains("s.ndjson:2: invalid JSON record: unknown field `prediction_number`"),
        "{err}"
    );
    let err = ndjson_err(&format!("{SCENE}{}", track(0, 1, "1e999")));
    assert!(err.contains("s.ndjson:2:"), "{err}");
    // A tiny fps makes dt = 1/fps infinite (found by parsers_under_fire).
    let tiny = SCENE.replace("\"fps\": 2.5", "\"fps\": 1e-320");
    let err = ndjson_err(&tiny);
    assert!(
        err.contains("s.ndjson:1: fps must be > 0 with 1/fps finite, found 1e-320"),
        "{err}"
    );
    // Finite in f64 but not in the scenes' f32 (found by parsers_under_fire).
    let err = ndjson_err(&format!("{SCENE}{}", track(0, 1, "3.5e38")));
    assert!(
        err.ends_with("s.ndjson:2: non-finite coordinate in column `x`: \"350000000000000000000000000000000000000\""),
        "{err}"
    );
    // The primary must be present in every observed frame.
    let err = ndjson_err(&format!("{SCENE}{}", track(0, 1, "1.0")));
    assert!(
        err.ends_with("s.ndjson:1: primary 1 is missing at observed frame 1"),
        "{err}"
    );
}

#[test]
fn ndjson_truncated() {
    let err = ndjson_err(&format!("{SCENE}{{\"track\": {{\"f\": 0, \"p\": 1, \"x\""));
    assert!(
        err.contains("s.ndjson: truncated file: line 2 ends inside a JSON object"),
        "{err}"
    );
}

fn npy_err(bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "train.npy", bytes);
    let err = nba::read_groupnet_npy(&p).unwrap_err().to_string();
    assert!(err.contains("train.npy"), "names the file: {err}");
    err
}

/// An npy v1.0 file with the given header fields and raw data bytes.
fn npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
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

const ONE: usize = 15 * 11 * 2;

#[test]
fn npy_sample_count_too_large_for_any_file() {
    // Overflowed the byte count computation (a panic) before; found by parsers_under_fire.
    let err = npy_err(&npy(
        "<f4",
        false,
        "(4611686018427387904, 15, 11, 2)",
        &[0u8; 16],
    ));
    assert!(
        err.ends_with("train.npy: npy header field `shape`: [4611686018427387904, 15, 11, 2]: 4611686018427387904 samples cannot fit in a file"),
        "{err}"
    );
}

#[test]
fn npy_wrong_dtype() {
    let err = npy_err(&npy("<f8", false, "(1, 15, 11, 2)", &vec![0u8; ONE * 8]));
    assert!(err.ends_with("train.npy: npy header field `descr`: expected '<f4' (little-endian float32), found '<f8'"), "{err}");
    let err = npy_err(&npy(">f4", false, "(1, 15, 11, 2)", &vec![0u8; ONE * 4]));
    assert!(
        err.contains("field `descr`") && err.contains("found '>f4'"),
        "{err}"
    );
}

#[test]
fn npy_wrong_shape_and_order() {
    let err = npy_err(&npy(
        "<f4",
        false,
        "(1, 30, 11, 2)",
        &vec![0u8; 2 * ONE * 4],
    ));
    assert!(
        err.ends_with(
            "train.npy: npy header field `shape`: expected (N, 15, 11, 2), found [1, 30, 11, 2]"
        ),
        "{err}"
    );
    let err = npy_err(&npy("<f4", true, "(1, 15, 11, 2)", &vec![0u8; ONE * 4]));
    assert!(
        err.ends_with("npy header field `fortran_order`: expected False (C order), found True"),
        "{err}"
    );
    let err = npy_err(b"PK\x03\x04 this is a zip");
    assert!(err.contains("npy header field `magic`"), "{err}");
}

#[test]
fn npy_truncated() {
    let err = npy_err(&npy(
        "<f4",
        false,
        "(2, 15, 11, 2)",
        &vec![0u8; (2 * ONE - 1) * 4],
    ));
    assert!(
        err.ends_with(
            "train.npy: truncated file: shape [2, 15, 11, 2] needs 2640 data bytes, found 2636"
        ),
        "{err}"
    );
    let full = npy("<f4", false, "(2, 15, 11, 2)", &[]);
    let err = npy_err(&full[..40]);
    assert!(
        err.contains("truncated file: the npy header is cut short"),
        "{err}"
    );
}

#[test]
fn npy_non_finite_value() {
    let mut data = vec![0u8; ONE * 4];
    // sample 0, t 3, agent 10 (the ball), y
    let i = 3 * 22 + 10 * 2 + 1;
    data[i * 4..i * 4 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let err = npy_err(&npy("<f4", false, "(1, 15, 11, 2)", &data));
    assert!(
        err.ends_with("train.npy: npy element [0, 3, 10, 1]: non-finite coordinate NaN"),
        "{err}"
    );
}

#[test]
fn empty_split() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(EthSplit::Eth.dir(dir.path(), Part::Test)).unwrap();
    let err = eth_ucy::load_part(
        dir.path(),
        EthSplit::Eth,
        Part::Test,
        &EthUcyConfig::default(),
    )
    .unwrap_err();
    assert!(matches!(err, DataError::EmptySplit { .. }), "{err}");
    assert!(
        err.to_string()
            .starts_with("empty split: eth-ucy eth/test has no .txt files ("),
        "{err}"
    );

    // A file that yields no window is an empty split too (a single pedestrian here).
    write(
        &EthSplit::Eth.dir(dir.path(), Part::Test),
        "biwi_eth.txt",
        GOOD.as_bytes(),
    );
    let err = eth_ucy::load_part(
        dir.path(),
        EthSplit::Eth,
        Part::Test,
        &EthUcyConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.starts_with("empty split: eth-ucy eth/test yields no sequence"),
        "{err}"
    );

    let err = nba::load_socialvae(dir.path(), NbaPart::Train, &Default::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("SocialVAE rebound directory missing"), "{err}");
    std::fs::create_dir_all(nba::socialvae_dir(dir.path(), NbaPart::Train)).unwrap();
    let err = nba::load_socialvae(dir.path(), NbaPart::Train, &Default::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("empty split: nba socialvae-rebound train has no files"),
        "{err}"
    );

    let err = trajnet::trajnet_files(dir.path()).unwrap_err().to_string();
    assert!(
        err.starts_with("empty split: trajnet: no .ndjson files"),
        "{err}"
    );
}

#[test]
fn split_folder_must_match_the_constants() {
    let dir = tempfile::tempdir().unwrap();
    let test_dir = EthSplit::Univ.dir(dir.path(), Part::Test);
    write(&test_dir, "students001.txt", GOOD.as_bytes());
    let err = eth_ucy::load_part(
        dir.path(),
        EthSplit::Univ,
        Part::Test,
        &EthUcyConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("students003.txt: missing file of eth-ucy univ/test"),
        "{err}"
    );
    write(&test_dir, "students003.txt", GOOD.as_bytes());
    write(&test_dir, "biwi_eth.txt", GOOD.as_bytes());
    let err = eth_ucy::load_part(
        dir.path(),
        EthSplit::Univ,
        Part::Test,
        &EthUcyConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("biwi_eth.txt: unexpected file in eth-ucy univ/test"),
        "{err}"
    );
}
