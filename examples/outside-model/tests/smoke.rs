//! The outside model's smoke job, through its own binary: train B and B+SSWNP for one epoch on
//! capped zara1 windows, evaluate with the noisy test environment, sweep ω, and `reproduce` two
//! splits (`--quick`). Reads the data directory (`SSWNP_DATA_DIR`); skips without one.

use std::path::{Path, PathBuf};
use std::process::Command;

fn data_dir() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    match std::env::var_os("SSWNP_DATA_DIR") {
        Some(d) => Some(root.join(d)),
        None => {
            eprintln!("outside-model smoke: SSWNP_DATA_DIR is not set; skipping");
            None
        }
    }
}

/// Runs the binary (with `--data-dir` where `data` is given); panics with its output when it
/// fails.
fn run(args: &[&str], data: Option<&Path>) -> String {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_outside-model"));
    cmd.args(args);
    if let Some(d) = data {
        cmd.arg("--data-dir").arg(d);
    }
    let out = cmd.output().expect("the binary runs");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{args:?} failed:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

#[test]
fn the_outside_model_gets_train_eval_sweep_and_reproduce_from_its_own_binary() {
    let Some(data) = data_dir() else { return };
    let data = Some(data.as_path());
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let runs: Vec<PathBuf> = ["mlp", "mlp-sswnp"]
        .iter()
        .map(|name| {
            let dir = t.join(name);
            let config = s(&configs.join(format!("{name}.ron")));
            let flags = ["--epochs", "1", "--max-windows", "256,64,64", "--run-dir"];
            run(
                &[&["train", "--config", &config][..], &flags, &[&s(&dir)]].concat(),
                data,
            );
            assert!(dir.join("summary.json").exists() && dir.join("best.bpk").exists());
            dir
        })
        .collect();
    // The SSWNP run's config carries the paper's zara1 setting.
    let config = std::fs::read_to_string(runs[1].join("config.ron")).unwrap();
    assert!(config.contains("omega: Some(0.1)"), "{config}");

    let eval = run(
        &[
            "eval",
            "--run-dir",
            &s(&runs[1]),
            "--test-noise",
            "0,0.1",
            "--format",
            "json",
        ],
        data,
    );
    let rows: Vec<&str> = eval.lines().filter(|l| l.starts_with('{')).collect();
    assert_eq!(rows.len(), 2, "{eval}");
    assert!(rows[1].contains("\"test_noise\":0.1") && rows[1].contains("\"model\":\"mlp\""));

    // A sweep reads its windows from the config: a capped copy of the SSWNP one.
    let capped = t.join("mlp-sswnp-capped.ron");
    let text = std::fs::read_to_string(configs.join("mlp-sswnp.ron"))
        .unwrap()
        .replace(
            r#"EthUcy((split: "zara1"))"#,
            r#"EthUcy((split: "zara1", max_windows: Some((train: 256, valid: 64, test: 64))))"#,
        );
    std::fs::write(&capped, text).unwrap();
    let sweep_dir = t.join("sweep");
    let flags = [
        "--omega",
        "0.05,0.1",
        "--lambda",
        "0.1",
        "--epochs",
        "1",
        "--run-dir",
    ];
    run(
        &[
            &["sweep", "--config", &s(&capped)][..],
            &flags,
            &[&s(&sweep_dir)],
        ]
        .concat(),
        data,
    );
    let table = std::fs::read_to_string(sweep_dir.join("sweep.md")).unwrap();
    assert!(
        table.contains("| 0.05 | 0.1 |") && table.contains("| B | B |"),
        "{table}"
    );

    let (runs_dir, out_dir) = (t.join("runs"), t.join("results"));
    run(
        &[
            "reproduce",
            "eth",
            "--models",
            "mlp",
            "--splits",
            "zara1,eth",
            "--quick",
            "--runs-dir",
            &s(&runs_dir),
            "--out-dir",
            &s(&out_dir),
        ],
        data,
    );
    let table = std::fs::read_to_string(out_dir.join("eth/quick/mlp.md")).unwrap();
    assert!(table.contains("zara1") && table.contains("eth"), "{table}");
    let status = run(&["status", &s(&runs_dir)], None);
    assert!(status.contains("zara1"), "{status}");
}
