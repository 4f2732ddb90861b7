//! Experiment configs under fire: mutated copies of the committed `configs/*.ron` (truncations,
//! byte flips, huge numbers, NaN/inf, lines deleted/duplicated/swapped, garbage) must load or
//! fail with an error that names the file and a position (`file:line:column`) or a field
//! (`training.lr`, `sswnp.omega`, …); nothing panics.
//!
//! A unit-test module of the binary (the experiment module needs the registry around it).
//! CI runs the default count; the full one: `SSWNP_FUZZ_CASES=100000 cargo test --workspace
//! --bins config_under_fire -- --nocapture`.

#[path = "../../datasets/tests/common/mutate.rs"]
mod mutate;

use std::path::{Path, PathBuf};

use mutate::{mutate_text, run_cases};
use sswnp_lab::experiment;

/// `origin:line:col` somewhere in the message.
fn has_position(msg: &str, origin: &str) -> bool {
    msg.match_indices(origin).any(|(i, _)| {
        let rest = &msg[i + origin.len()..];
        let mut parts = rest.splitn(3, ':');
        let _ = parts.next(); // "" before the first colon
        let line = parts.next().unwrap_or("");
        let col = parts
            .next()
            .map(|r| {
                r.chars()
                    .take_while(char::is_ascii_digit)
                    .collect::<String>()
            })
            .unwrap_or_default();
        rest.starts_with(':')
            && !line.is_empty()
            && line.chars().all(|c| c.is_ascii_digit())
            && !col.is_empty()
    })
}

/// A field path the validation names (`training.`, `sswnp.`), after the file name.
fn names_a_field(msg: &str) -> bool {
    [
        "training.",
        "sswnp.",
        "sswnp config",
        "omega",
        "lambda",
        "data.",
        "data:",
        "model.",
        "name:",
    ]
    .iter()
    .any(|f| msg.contains(f))
}

fn check(path: &Path) -> Result<(), String> {
    match experiment::load::<crate::models::ModelSpec>(path) {
        Ok(_) => Ok(()),
        Err(e) => {
            let msg = format!("{e:#}");
            let origin = path.display().to_string();
            if !msg.contains(&origin) {
                return Err(format!("the error does not name the file: {msg}"));
            }
            // The file name itself (`…-sswnp.ron`) must not pass for a field name.
            if has_position(&msg, &origin) || names_a_field(&msg.replace(&origin, "")) {
                Ok(())
            } else {
                Err(format!("the error names no position or field: {msg}"))
            }
        }
    }
}

#[test]
fn ron_configs_under_fire() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut files = Vec::new();
    let mut todo = vec![dir.clone()];
    while let Some(d) = todo.pop() {
        for p in std::fs::read_dir(&d).unwrap().flatten().map(|e| e.path()) {
            if p.is_dir() {
                todo.push(p);
            } else if p.extension().is_some_and(|x| x == "ron") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(!files.is_empty(), "no configs in {}", dir.display());
    // The unmutated files load.
    for p in &files {
        experiment::load::<crate::models::ModelSpec>(p).unwrap();
    }
    let bases: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|p: &PathBuf| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(p).unwrap(),
            )
        })
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    run_cases("ron configs", 5, |rng, what| {
        let (name, bytes) = rng.pick(&bases);
        let (m, w) = mutate_text(bytes, b',', rng);
        *what = format!("{name}: {w}");
        let p = tmp.path().join(name);
        std::fs::write(&p, &m).unwrap();
        check(&p)
    });
}

#[test]
fn the_check_rejects_vague_errors() {
    assert!(has_position("a.ron:3:14: Unexpected", "a.ron"));
    assert!(!has_position("a.ron: Unexpected", "a.ron"));
    assert!(!has_position(
        "reading a.ron: stream did not contain valid UTF-8",
        "a.ron"
    ));
    assert!(names_a_field(
        "a.ron: invalid value: training.lr: must be > 0"
    ));
    let origin = "/tmp/x/synthetic-gru-sswnp.ron";
    let vague = format!("reading {origin}: something");
    assert!(!names_a_field(&vague.replace(origin, "")));
}
