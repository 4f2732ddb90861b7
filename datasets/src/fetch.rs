//! Downloads from the public sources named in `DATASETS.md`, checked against the committed
//! checksums ([`crate::verify`]) before anything is moved into the data directory.
//!
//! Every source is pinned to a commit, so the bytes cannot drift:
//! * ETH-UCY: `abduallahmohamed/Social-STGCNN@333d3a57`, folder `datasets/` (98 raw files).
//! * NBA: GroupNet's full arrays `MediaBrain-SJTU/GroupNet@ad3f20f5` `datasets/nba/{train,test}.npy`
//!   (git blob ids), the 10 + 10 subset `TaliMotzkin/GroupNet@027d95d4`
//!   `datasets/nba/{train,test}_nba.npy`, and SocialVAE's rebound scenes from the
//!   `xupei0610/SocialVAE@eb23cbae` archive (`data/nba/rebound/`).
//! * TrajNet++: `vita-epfl/trajnetplusplusbaselines@99a6e9d8`, `DATA_BLOCK/` (9 raw files).
//!
//! A file already present with the right checksum is not downloaded again, so an interrupted
//! fetch resumes. Each failure says what to download by hand and where to put it.

use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};
use std::time::Duration;

use crate::DatasetId;
use crate::error::{DataError, Result, io_err};
use crate::verify::{self, ChecksumEntry, Digest};

/// Social-STGCNN commit that holds the Social-GAN ETH-UCY files.
pub const ETH_UCY_REPO: (&str, &str) = (
    "abduallahmohamed/Social-STGCNN",
    "333d3a57b4d2705e129b21aefefa09c79b2b9ae1",
);
/// GroupNet commit with the full NBA arrays.
pub const GROUPNET_REPO: (&str, &str) = (
    "MediaBrain-SJTU/GroupNet",
    "ad3f20f50ed8cf05bad19189d29bf66223f1f642",
);
/// GroupNet fork with the 10 + 10 sample subset.
pub const GROUPNET_SUBSET_REPO: (&str, &str) = (
    "TaliMotzkin/GroupNet",
    "027d95d42d76ec4aa6bfe7bd5842b901550f3f87",
);
/// SocialVAE commit with the NBA rebound scenes.
pub const SOCIALVAE_REPO: (&str, &str) = (
    "xupei0610/SocialVAE",
    "eb23cbae562bac2c2dcf0d81529e6ab2ac280962",
);
/// trajnetplusplusbaselines commit with `DATA_BLOCK/`.
pub const TRAJNET_REPO: (&str, &str) = (
    "vita-epfl/trajnetplusplusbaselines",
    "99a6e9d8675face1aeeb17227b73dd3d1267f463",
);

fn raw_url((repo, commit): (&str, &str), path: &str) -> String {
    format!("https://raw.githubusercontent.com/{repo}/{commit}/{path}")
}

fn archive_url((repo, commit): (&str, &str)) -> String {
    format!("https://codeload.github.com/{repo}/tar.gz/{commit}")
}

/// One download.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// A single file, saved as `dest` (relative to the dataset folder).
    File {
        /// Where to get it.
        url: String,
        /// Where it goes, relative to the dataset folder.
        dest: String,
        /// Expected digest.
        digest: Digest,
    },
    /// A `.tar.gz` of a repository; the members below `member_prefix` (after its top folder) are
    /// unpacked into `dest` (relative to the dataset folder).
    TarGz {
        /// Where to get it.
        url: String,
        /// Folder inside the archive, e.g. `data/nba/rebound/`.
        member_prefix: String,
        /// Where the folder's content goes, relative to the dataset folder.
        dest: String,
    },
}

/// Everything to download for `which`, in order.
pub fn sources(which: DatasetId) -> Vec<Source> {
    let file = |repo, upstream: String, e: ChecksumEntry| Source::File {
        url: raw_url(repo, &upstream),
        dest: e.path,
        digest: e.digest,
    };
    match which {
        DatasetId::EthUcy => verify::checksums(which)
            .into_iter()
            .map(|e| file(ETH_UCY_REPO, format!("datasets/{}", e.path), e))
            .collect(),
        DatasetId::Trajnet => verify::checksums(which)
            .into_iter()
            .map(|e| file(TRAJNET_REPO, e.path.clone(), e))
            .collect(),
        DatasetId::Nba => {
            let mut v: Vec<Source> = verify::checksums(which)
                .into_iter()
                .filter(|e| e.path.starts_with("groupnet_subset/"))
                .map(|e| {
                    let name = e.path.trim_start_matches("groupnet_subset/").to_string();
                    file(GROUPNET_SUBSET_REPO, format!("datasets/nba/{name}"), e)
                })
                .collect();
            v.extend(verify::optional_checksums(which).into_iter().map(|e| {
                let name = e.path.trim_start_matches("groupnet/").to_string();
                file(GROUPNET_REPO, format!("datasets/nba/{name}"), e)
            }));
            v.push(Source::TarGz {
                url: archive_url(SOCIALVAE_REPO),
                member_prefix: "data/nba/rebound/".into(),
                dest: "socialvae/rebound".into(),
            });
            v
        }
    }
}

/// What to do by hand when the download of `which` fails.
pub fn manual_instructions(which: DatasetId, data_dir: &Path) -> String {
    let dir = which.dir(data_dir);
    let d = dir.display();
    let body = match which {
        DatasetId::EthUcy => format!(
            "Fetch it by hand: get the folder `datasets/` of https://github.com/{}/tree/{} \
             (e.g. `git clone https://github.com/{0}` then `git checkout {1}`) and copy its content \
             (eth/, hotel/, univ/, zara1/, zara2/, raw/) into {d}/",
            ETH_UCY_REPO.0, ETH_UCY_REPO.1
        ),
        DatasetId::Nba => format!(
            "Fetch it by hand:\n  * {} and {} -> {d}/groupnet/train.npy and test.npy\n  \
             * {} and {} -> {d}/groupnet_subset/\n  \
             * the folder data/nba/rebound/ of {} -> {d}/socialvae/rebound/ (train/ and test/)",
            raw_url(GROUPNET_REPO, "datasets/nba/train.npy"),
            raw_url(GROUPNET_REPO, "datasets/nba/test.npy"),
            raw_url(GROUPNET_SUBSET_REPO, "datasets/nba/train_nba.npy"),
            raw_url(GROUPNET_SUBSET_REPO, "datasets/nba/test_nba.npy"),
            archive_url(SOCIALVAE_REPO),
        ),
        DatasetId::Trajnet => format!(
            "Fetch it by hand: get the folder `DATA_BLOCK/` of https://github.com/{}/tree/{} and copy \
             it to {d}/DATA_BLOCK/",
            TRAJNET_REPO.0, TRAJNET_REPO.1
        ),
    };
    format!(
        "{body}\nThen run `cargo xtask data verify --data-dir {}` (the layout is drawn in DATASETS.md).",
        data_dir.display()
    )
}

/// Where [`fetch`] reports its progress; the library draws nothing itself (the command line
/// draws bars, tests pass none).
pub trait Progress: Send + Sync {
    /// A task starts: `what` is a file or dataset name, `total` its size when known, in bytes
    /// when `bytes`, else in files.
    fn start(&self, what: &str, total: Option<u64>, bytes: bool) -> Box<dyn ProgressTask>;
    /// A one-line notice (e.g. "fetching it now, first use").
    fn notice(&self, text: &str);
}

/// One running task of a [`Progress`].
pub trait ProgressTask {
    /// `n` more bytes or files done.
    fn inc(&self, n: u64);
    /// Done.
    fn finish(&self);
}

struct Silent;
impl ProgressTask for Silent {
    fn inc(&self, _n: u64) {}
    fn finish(&self) {}
}

/// Fetch options.
#[derive(Clone, Default)]
pub struct FetchOptions {
    /// Download again even when a file is present and correct.
    pub force: bool,
    /// Where progress goes (`None`: nowhere).
    pub progress: Option<std::sync::Arc<dyn Progress>>,
}

impl std::fmt::Debug for FetchOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FetchOptions")
            .field("force", &self.force)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

impl FetchOptions {
    fn task(&self, what: &str, total: Option<u64>, bytes: bool) -> Box<dyn ProgressTask> {
        match &self.progress {
            Some(p) => p.start(what, total, bytes),
            None => Box::new(Silent),
        }
    }
}

/// What [`fetch`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FetchReport {
    /// Files downloaded (or unpacked).
    pub downloaded: usize,
    /// Files already present and correct.
    pub present: usize,
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .timeout_connect(Some(Duration::from_secs(30)))
        .timeout_per_read(Some(Duration::from_secs(120)))
        .build()
        .into()
}

/// Streams `url` into `dest`, showing a byte bar when `show_bytes`.
fn download(
    agent: &ureq::Agent,
    url: &str,
    dest: &Path,
    manual: &str,
    bar_msg: Option<String>,
    opts: &FetchOptions,
) -> Result<()> {
    let fail = |reason: String| DataError::Download {
        url: url.to_string(),
        reason,
        manual: manual.to_string(),
    };
    let mut resp = agent.get(url).call().map_err(|e| fail(e.to_string()))?;
    let len = resp.body().content_length();
    let pb = match bar_msg {
        Some(m) => opts.task(&m, len, true),
        None => Box::new(Silent),
    };
    if let Some(parent) = dest.parent() {
        std::fs::create_dir_all(parent).map_err(io_err(parent))?;
    }
    let mut out = std::io::BufWriter::new(std::fs::File::create(dest).map_err(io_err(dest))?);
    let mut reader = resp.body_mut().as_reader();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = reader.read(&mut buf).map_err(|e| fail(e.to_string()))?;
        if n == 0 {
            break;
        }
        out.write_all(&buf[..n]).map_err(io_err(dest))?;
        pb.inc(n as u64);
    }
    out.flush().map_err(io_err(dest))?;
    pb.finish();
    Ok(())
}

/// Rejects archive paths that would escape the destination.
fn safe_relative(p: &Path) -> bool {
    p.components().all(|c| matches!(c, Component::Normal(_)))
}

/// Unpacks the regular files below `member_prefix` of a GitHub-style `.tar.gz` (one top-level
/// folder, which is stripped) into `into`, keeping the paths below the prefix. Returns the files
/// written. Errors on a link or other special member below the prefix and on paths with `..`.
pub fn unpack_tar_gz(archive: &Path, member_prefix: &str, into: &Path) -> Result<usize> {
    let f = std::fs::File::open(archive).map_err(io_err(archive))?;
    let mut ar = tar::Archive::new(flate2::read::GzDecoder::new(std::io::BufReader::new(f)));
    let aerr = |msg: String| DataError::Archive {
        path: archive.to_path_buf(),
        msg,
    };
    let prefix = Path::new(member_prefix);
    let mut written = 0;
    for entry in ar.entries().map_err(|e| aerr(e.to_string()))? {
        let mut entry = entry.map_err(|e| aerr(e.to_string()))?;
        let path = entry.path().map_err(|e| aerr(e.to_string()))?.into_owned();
        // GitHub archives put everything under `<repo>-<commit>/`.
        let inner: PathBuf = path.components().skip(1).collect();
        let Ok(rel) = inner.strip_prefix(prefix) else {
            continue;
        };
        if rel.as_os_str().is_empty() {
            continue;
        }
        if !safe_relative(rel) {
            return Err(aerr(format!(
                "member {} leaves the destination",
                path.display()
            )));
        }
        match entry.header().entry_type() {
            tar::EntryType::Directory => continue,
            tar::EntryType::Regular => {}
            other => {
                return Err(aerr(format!(
                    "member {} is a {other:?}, not a regular file",
                    path.display()
                )));
            }
        }
        let dest = into.join(rel);
        if let Some(parent) = dest.parent() {
            std::fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        let mut out = std::fs::File::create(&dest).map_err(io_err(&dest))?;
        std::io::copy(&mut entry, &mut out)
            .map_err(|e| aerr(format!("{}: {e}", path.display())))?;
        written += 1;
    }
    Ok(written)
}

/// Downloads `which` into `data_dir/<folder>/`, verifies it, and reports what it did.
pub fn fetch(data_dir: &Path, which: DatasetId, opts: &FetchOptions) -> Result<FetchReport> {
    let dir = which.dir(data_dir);
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let staging = dir.join(".download");
    std::fs::create_dir_all(&staging).map_err(io_err(&staging))?;
    let result = fetch_into(data_dir, which, opts, &dir, &staging);
    // A failed download may leave a partial file; remove it so the folder holds only data.
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    result
}

fn fetch_into(
    data_dir: &Path,
    which: DatasetId,
    opts: &FetchOptions,
    dir: &Path,
    staging: &Path,
) -> Result<FetchReport> {
    let manual = manual_instructions(which, data_dir);
    let agent = agent();
    let mut report = FetchReport::default();
    let srcs = sources(which);
    let n_files = srcs
        .iter()
        .filter(|s| matches!(s, Source::File { .. }))
        .count() as u64;
    let files_bar: Box<dyn ProgressTask> = if n_files < 2 {
        Box::new(Silent)
    } else {
        opts.task(&format!("{which}"), Some(n_files), false)
    };
    for src in &srcs {
        match src {
            Source::File { url, dest, digest } => {
                let target = dir.join(dest);
                if !opts.force && target.is_file() && verify::check_file(&target, digest)?.is_none()
                {
                    report.present += 1;
                    files_bar.inc(1);
                    continue;
                }
                let part = staging.join(dest.replace('/', "__"));
                let big = n_files < 10 || matches!(digest, Digest::GitBlobSha1(_));
                download(&agent, url, &part, &manual, big.then(|| dest.clone()), opts)?;
                if let Some(problem) = verify::check_file(&part, digest)? {
                    return Err(DataError::Download {
                        url: url.clone(),
                        reason: problem,
                        manual: manual.clone(),
                    });
                }
                if let Some(parent) = target.parent() {
                    std::fs::create_dir_all(parent).map_err(io_err(parent))?;
                }
                std::fs::rename(&part, &target).map_err(io_err(&target))?;
                report.downloaded += 1;
                files_bar.inc(1);
            }
            Source::TarGz {
                url,
                member_prefix,
                dest,
            } => {
                let expected: Vec<ChecksumEntry> = verify::checksums(which)
                    .into_iter()
                    .filter(|e| e.path.starts_with(&format!("{dest}/")))
                    .collect();
                let missing = opts.force || expected.iter().any(|e| !dir.join(&e.path).is_file());
                if !missing {
                    report.present += expected.len();
                    continue;
                }
                let archive = staging.join("archive.tar.gz");
                download(
                    &agent,
                    url,
                    &archive,
                    &manual,
                    Some(format!("{which}: {dest} (archive)")),
                    opts,
                )?;
                let unpack_dir = staging.join("unpacked");
                let _ = std::fs::remove_dir_all(&unpack_dir);
                unpack_tar_gz(&archive, member_prefix, &unpack_dir)?;
                install_unpacked(&unpack_dir, &dir.join(dest), dest, &expected, url, &manual)?;
                report.downloaded += expected.len();
                let _ = std::fs::remove_file(&archive);
                let _ = std::fs::remove_dir_all(&unpack_dir);
            }
        }
    }
    files_bar.finish();
    let _ = std::fs::remove_dir(staging);
    verify::verify(data_dir, which)?;
    Ok(report)
}

/// Checks the unpacked files against `expected` (paths relative to the dataset folder, starting
/// with `dest/`) and moves them into `target`.
fn install_unpacked(
    unpacked: &Path,
    target: &Path,
    dest: &str,
    expected: &[ChecksumEntry],
    url: &str,
    manual: &str,
) -> Result<()> {
    for e in expected {
        let rel = &e.path[dest.len() + 1..];
        let src = unpacked.join(rel);
        if !src.is_file() {
            return Err(DataError::Download {
                url: url.into(),
                reason: format!("the archive lacks {rel}"),
                manual: manual.into(),
            });
        }
        if let Some(problem) = verify::check_file(&src, &e.digest)? {
            return Err(DataError::Download {
                url: url.into(),
                reason: format!("{rel}: {problem}"),
                manual: manual.into(),
            });
        }
    }
    for e in expected {
        let rel = &e.path[dest.len() + 1..];
        let to = target.join(rel);
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        std::fs::rename(unpacked.join(rel), &to).map_err(io_err(&to))?;
    }
    Ok(())
}

/// What [`ensure_dataset`] found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ensured {
    /// The dataset folder (`data_dir/<folder>`).
    pub dir: PathBuf,
    /// Whether it had to be downloaded now.
    pub fetched: bool,
}

/// Makes sure `which` is in `data_dir`, fetching it on first use (and saying so through
/// `opts.progress`).
///
/// Only checks that the files exist; `cargo xtask data verify` checks their content.
pub fn ensure_dataset(data_dir: &Path, which: DatasetId, opts: &FetchOptions) -> Result<Ensured> {
    let dir = which.dir(data_dir);
    let missing = verify::missing_files(data_dir, which);
    if missing.is_empty() {
        return Ok(Ensured {
            dir,
            fetched: false,
        });
    }
    if let Some(p) = &opts.progress {
        p.notice(&format!(
            "{which}: {} of {} files missing in {} (first: {}); fetching it now (first use)",
            missing.len(),
            verify::checksums(which).len(),
            dir.display(),
            missing[0].display()
        ));
    }
    fetch(data_dir, which, opts)?;
    Ok(Ensured { dir, fetched: true })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_cover_every_checksum_entry() {
        for which in DatasetId::ALL {
            let srcs = sources(which);
            for e in verify::checksums(which)
                .into_iter()
                .chain(verify::optional_checksums(which))
            {
                let covered = srcs.iter().any(|s| match s {
                    Source::File { dest, .. } => *dest == e.path,
                    Source::TarGz { dest, .. } => e.path.starts_with(&format!("{dest}/")),
                });
                assert!(covered, "{which}: no source for {}", e.path);
            }
        }
        let Source::File { url, .. } = &sources(DatasetId::EthUcy)[0] else {
            panic!()
        };
        assert_eq!(
            url,
            "https://raw.githubusercontent.com/abduallahmohamed/Social-STGCNN/333d3a57b4d2705e129b21aefefa09c79b2b9ae1/datasets/eth/test/biwi_eth.txt"
        );
    }

    #[test]
    fn failed_download_says_what_to_fetch_by_hand() {
        let dir = tempfile::tempdir().unwrap();
        // Port 9 (discard) on localhost refuses the connection at once, with or without network.
        let err = download(
            &agent(),
            "http://127.0.0.1:9/x",
            &dir.path().join("x"),
            &manual_instructions(DatasetId::Trajnet, Path::new("/d")),
            None,
            &FetchOptions::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.starts_with("download failed: http://127.0.0.1:9/x"),
            "{err}"
        );
        assert!(
            err.contains("DATA_BLOCK/") && err.contains("/d/trajnetpp/DATA_BLOCK/"),
            "{err}"
        );
        assert!(
            err.contains("cargo xtask data verify --data-dir /d"),
            "{err}"
        );
    }

    fn tar_gz(path: &Path, members: &[(&str, &[u8])], symlink: Option<&str>) {
        let f = std::fs::File::create(path).unwrap();
        let mut b = tar::Builder::new(flate2::write::GzEncoder::new(
            f,
            flate2::Compression::fast(),
        ));
        for (name, data) in members {
            let mut h = tar::Header::new_gnu();
            h.set_size(data.len() as u64);
            h.set_mode(0o644);
            h.set_cksum();
            b.append_data(&mut h, name, *data).unwrap();
        }
        if let Some(name) = symlink {
            let mut h = tar::Header::new_gnu();
            h.set_entry_type(tar::EntryType::Symlink);
            h.set_size(0);
            b.append_link(&mut h, name, "/etc/passwd").unwrap();
        }
        b.into_inner().unwrap().finish().unwrap();
    }

    #[test]
    fn unpack_keeps_only_the_prefix_and_rejects_links() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.tar.gz");
        tar_gz(
            &a,
            &[
                ("Repo-abc/README.md", b"x"),
                (
                    "Repo-abc/data/nba/rebound/train/g1.txt",
                    b"0 -1 1.0 2.0 BALL",
                ),
                ("Repo-abc/data/nba/rebound/test/g2.txt", b"t"),
                ("Repo-abc/data/nba/score/train/g3.txt", b"s"),
            ],
            None,
        );
        let out = dir.path().join("out");
        assert_eq!(unpack_tar_gz(&a, "data/nba/rebound/", &out).unwrap(), 2);
        assert_eq!(
            std::fs::read(out.join("train/g1.txt")).unwrap(),
            b"0 -1 1.0 2.0 BALL"
        );
        assert!(out.join("test/g2.txt").is_file() && !out.join("README.md").exists());

        let b = dir.path().join("b.tar.gz");
        tar_gz(&b, &[], Some("Repo-abc/data/nba/rebound/train/evil.txt"));
        let err = unpack_tar_gz(&b, "data/nba/rebound/", &dir.path().join("o2"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("not a regular file") && err.contains("evil.txt"),
            "{err}"
        );
    }

    #[test]
    fn unpacked_files_are_checked_before_install() {
        let dir = tempfile::tempdir().unwrap();
        let un = dir.path().join("un");
        std::fs::create_dir_all(un.join("train")).unwrap();
        std::fs::write(un.join("train/a.txt"), b"hello\n").unwrap();
        let good = ChecksumEntry {
            path: "sv/train/a.txt".into(),
            digest: Digest::Sha256(
                "5891b5b522d5df086d0ff0b110fbd9d21bb4fc7163af34d08286a2e846f6be03".into(),
            ),
        };
        let bad = ChecksumEntry {
            path: "sv/train/a.txt".into(),
            digest: Digest::Sha256("00".repeat(32)),
        };
        let target = dir.path().join("t");
        let err = install_unpacked(&un, &target, "sv", &[bad], "u", "by hand")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("train/a.txt: sha256 mismatch") && err.contains("by hand"),
            "{err}"
        );
        assert!(!target.join("train/a.txt").exists());
        install_unpacked(&un, &target, "sv", &[good], "u", "m").unwrap();
        assert_eq!(
            std::fs::read(target.join("train/a.txt")).unwrap(),
            b"hello\n"
        );
    }
}
