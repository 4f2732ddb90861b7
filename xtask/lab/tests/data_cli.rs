//! `cargo xtask data …` end to end on the data directory (`SSWNP_DATA_DIR`; skipped when unset).

#[path = "../../../datasets/tests/common/mod.rs"]
mod common;

use sswnp_lab::data_command;

use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: data_command::DataCommand,
}

fn run(args: &[&str]) -> (anyhow::Result<()>, String) {
    let cli = Cli::try_parse_from(std::iter::once("data").chain(args.iter().copied())).unwrap();
    let mut out = Vec::new();
    let r = data_command::run_with(cli.cmd, &mut out);
    (r, String::from_utf8(out).unwrap())
}

#[test]
fn stats_eth_ucy_json_equals_the_readme() {
    let Some(dir) = common::data_dir("stats_eth_ucy_json_equals_the_readme") else {
        return;
    };
    let (r, out) = run(&[
        "stats",
        "eth-ucy",
        "--data-dir",
        dir.to_str().unwrap(),
        "--format",
        "json",
    ]);
    r.unwrap();
    let rows: Vec<serde_json::Value> = serde_json::from_str(&out).unwrap();
    assert_eq!(rows.len(), 15);
    for (row, want) in rows.iter().zip(common::ETH_UCY_README.iter()) {
        for key in ["dataset", "split", "part", "files", "sequences", "agents"] {
            assert!(row.get(key).is_some(), "missing key {key}: {row}");
        }
        assert_eq!(row["dataset"], "eth-ucy");
        assert_eq!(
            (
                row["split"].as_str().unwrap(),
                row["part"].as_str().unwrap()
            ),
            (want.split, want.part)
        );
        assert_eq!(row["files"].as_u64().unwrap() as usize, want.files, "{row}");
        assert_eq!(
            row["sequences"].as_u64().unwrap() as usize,
            want.sequences,
            "{row}"
        );
        assert_eq!(
            row["agents"].as_u64().unwrap() as usize,
            want.agents,
            "{row}"
        );
        assert_eq!(
            row["max_agents"].as_u64().unwrap() as usize,
            want.max_agents,
            "{row}"
        );
    }
}

#[test]
fn verify_passes_and_fails_on_a_corrupted_copy() {
    let Some(dir) = common::data_dir("verify_passes_and_fails_on_a_corrupted_copy") else {
        return;
    };
    let (r, out) = run(&["verify", "--data-dir", dir.to_str().unwrap()]);
    r.unwrap();
    assert!(
        out.contains("eth-ucy: 98 files OK")
            && out.contains("nba: 4694 files OK")
            && out.contains("trajnet: 9 files OK"),
        "{out}"
    );

    let tmp = tempfile::tempdir().unwrap();
    let src = dir.join("trajnetpp/DATA_BLOCK/trajdata/train");
    let dst = tmp.path().join("trajnetpp/DATA_BLOCK/trajdata/train");
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let e = e.unwrap();
        let mut bytes = std::fs::read(e.path()).unwrap();
        if e.file_name() == "lcas.ndjson" {
            bytes[5000] = bytes[5000].wrapping_add(1);
        }
        std::fs::write(dst.join(e.file_name()), bytes).unwrap();
    }
    let (r, out) = run(&[
        "verify",
        "trajnet",
        "--data-dir",
        tmp.path().to_str().unwrap(),
    ]);
    assert!(r.is_err());
    assert!(
        out.contains("trajdata/train/lcas.ndjson: sha256 mismatch"),
        "{out}"
    );
    assert!(
        out.contains("collision_test/test/collision_test.ndjson: missing"),
        "{out}"
    );
    assert!(!out.contains("biwi_hotel.ndjson"), "{out}");
}

#[test]
fn help_text_on_every_flag() {
    use clap::CommandFactory;
    let cmd = Cli::command();
    for sub in cmd.get_subcommands() {
        for arg in sub.get_arguments() {
            if arg.get_id() == "help" {
                continue;
            }
            assert!(
                arg.get_help().is_some(),
                "`data {}` flag `{}` has no help",
                sub.get_name(),
                arg.get_id()
            );
        }
    }
}
