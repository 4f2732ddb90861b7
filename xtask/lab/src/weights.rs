//! `cargo xtask weights [DIR]`: the trained weights behind the committed tables, with their
//! SHA-256, so that a user can take the exact model a table cites and check that it is intact.
//!
//! Every finished run directory under `DIR` (one with a `summary.json` and a `best.bpk`) is one
//! line; `--write` keeps them in `DIR/WEIGHTS.sha256` (the `sha256sum -c` format, paths relative
//! to `DIR`), `--check` verifies the files that manifest lists.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// The manifest's file name, in the folder it describes.
pub const MANIFEST: &str = "WEIGHTS.sha256";

/// One finished run's selected weights.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    /// `best.bpk`, relative to the folder searched.
    pub path: PathBuf,
    /// Its SHA-256 (hex).
    pub sha256: String,
    /// Bytes.
    pub bytes: u64,
    /// The run's test minADE / minFDE, as its summary has them.
    pub test: Option<(f64, f64)>,
}

/// Every finished run's `best.bpk` under `root`, in path order.
pub fn list(root: &Path) -> Result<Vec<Weights>> {
    let mut out = Vec::new();
    for dir in crate::status::find_runs(root)? {
        let Some(summary) = crate::run::read_summary(&dir) else {
            continue;
        };
        let best = dir.join("best.bpk");
        if !best.is_file() {
            continue;
        }
        let sha256 = sswnp_datasets::verify::sha256_file(&best)
            .with_context(|| format!("hashing {}", best.display()))?;
        let bytes = std::fs::metadata(&best)
            .with_context(|| format!("reading {}", best.display()))?
            .len();
        out.push(Weights {
            path: best.strip_prefix(root).unwrap_or(&best).to_path_buf(),
            sha256,
            bytes,
            test: summary.test.map(|t| (t.min_ade, t.min_fde)),
        });
    }
    out.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(out)
}

/// The manifest text of `weights` (`<sha256>  <path>` per line).
pub fn manifest(weights: &[Weights]) -> String {
    weights
        .iter()
        .map(|w| format!("{}  {}\n", w.sha256, w.path.display()))
        .collect()
}

/// Checks every file `root/WEIGHTS.sha256` lists; the error names each missing or changed one.
pub fn check(root: &Path) -> Result<usize> {
    let path = root.join(MANIFEST);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut bad = Vec::new();
    let mut n = 0;
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let Some((want, file)) = line.split_once("  ") else {
            bail!("{}:{}: expected `<sha256>  <path>`", path.display(), i + 1);
        };
        n += 1;
        let f = root.join(file);
        match sswnp_datasets::verify::sha256_file(&f) {
            Ok(got) if got == want => {}
            Ok(got) => bad.push(format!(
                "{}: sha256 {got}, the manifest says {want}",
                f.display()
            )),
            Err(e) => bad.push(format!("{}: {e}", f.display())),
        }
    }
    if !bad.is_empty() {
        bail!(
            "{} of {n} weights do not match {}:\n{}",
            bad.len(),
            path.display(),
            bad.join("\n")
        );
    }
    Ok(n)
}

/// `weights`: lists (and with `write` keeps) the weights under `root`, or checks its manifest.
pub fn run(root: &Path, write: bool, verify: bool) -> Result<()> {
    if verify {
        let n = check(root)?;
        println!("{n} weights match {}", root.join(MANIFEST).display());
        return Ok(());
    }
    let weights = list(root)?;
    println!(
        "{:<64}  {:>9}  {:>13}  path",
        "sha256", "bytes", "test ADE/FDE"
    );
    for w in &weights {
        let test = w
            .test
            .map_or_else(|| "–".to_string(), |(a, f)| format!("{a:.3}/{f:.3}"));
        println!(
            "{}  {:>9}  {:>13}  {}",
            w.sha256,
            w.bytes,
            test,
            w.path.display()
        );
    }
    if write {
        let path = root.join(MANIFEST);
        std::fs::write(&path, manifest(&weights))
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {} ({} weights)", path.display(), weights.len());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A finished run's weights are listed with the SHA-256 of their bytes (by hand: the known
    /// digest of "abc"), an unfinished run's are not, and the manifest catches a changed file.
    #[test]
    fn the_manifest_lists_finished_runs_and_catches_a_changed_file() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        let config = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/synthetic-gru.ron"),
        )
        .unwrap();
        for (run, finished) in [("a/B-seed0", true), ("a/S-seed0", false)] {
            let d = root.join(run);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("config.ron"), &config).unwrap();
            std::fs::write(d.join("best.bpk"), "abc").unwrap();
            if finished {
                let s = r#"{"fit": null, "test": null, "wall_s": 1.0}"#;
                std::fs::write(d.join("summary.json"), s).unwrap();
            }
        }
        let w = list(root).unwrap();
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].path, Path::new("a/B-seed0/best.bpk"));
        assert_eq!(
            w[0].sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        run(root, true, false).unwrap();
        assert_eq!(check(root).unwrap(), 1);
        std::fs::write(root.join("a/B-seed0/best.bpk"), "abd").unwrap();
        let e = format!("{:#}", check(root).unwrap_err());
        assert!(
            e.contains("a/B-seed0/best.bpk") && e.contains("1 of 1"),
            "{e}"
        );
    }
}
