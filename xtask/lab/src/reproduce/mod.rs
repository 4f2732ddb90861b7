//! `cargo xtask reproduce <target>`: for every (model, split, variant, seed) generate an
//! experiment config and train it through the same code path as `train --config`, then rebuild
//! the paper's table beside ours from every finished run.
//!
//! Resumable: a run whose `summary.json` matches its config is skipped, an interrupted one
//! resumes from its last complete epoch, so a long table can be produced over several sessions
//! (`--splits`, `--seeds`) and is always rebuilt from all finished runs. Quick runs live in
//! their own run and results folders and never overwrite a full table.
//!
//! Adding a target: one entry in [`TARGETS`].

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burn::prelude::*;

use crate::datasource::{DataSpec, EthUcySpec, NbaSpec, TrajnetSpec, WindowCap};
use crate::experiment::{EvalSection, Experiment, SswnpSection};
use crate::paper::{self, PaperRow};
use crate::registry::Registry;
use crate::run::{TrainArgs, TrainSummary, read_summary};
use sswnp::train::Selection;
use sswnp::{NoisyAnchor, ViewWeighting};

mod extra;
mod runner;
mod tables;
mod targets;

use extra::*;
pub use runner::*;
use tables::*;
pub use targets::*;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::ModelSpec;

    /// The SSWNP study's profile (`e100-p15-clip10-selade`).
    fn study_profile() -> Profile {
        Profile {
            epochs: Some(100),
            patience: Some(15),
            grad_clip_norm: Some(10.0),
            selection: Some(Selection::ValidMinAde),
            ..Default::default()
        }
    }

    fn quick() -> Profile {
        Profile {
            quick: true,
            ..Default::default()
        }
    }

    #[test]
    fn nba_ablation_and_omega_variants_change_only_their_sswnp_settings() {
        let t = target("nba").unwrap();
        let names: Vec<_> = variants(t).iter().map(|v| v.name).collect();
        assert_eq!(names, ["B", "B+SSWNP", "B+SC", "omega1", "omega0.1"]);
        let exp = |v: &str| experiment::<ModelSpec>(t, "groupnet", "nba", v, 3, &quick()).unwrap();
        let (b, s, sc, w1) = (exp("B"), exp("B+SSWNP"), exp("B+SC"), exp("omega1"));
        assert!(b.sswnp.is_none());
        let s_cfg = s.sswnp.clone().unwrap();
        assert_eq!((s_cfg.omega, s_cfg.lambda), (Some(0.05), Some(0.01)));
        assert!(s_cfg.consistency && s_cfg.noise_prediction);
        let sc_cfg = sc.sswnp.clone().unwrap();
        assert!(sc_cfg.consistency && !sc_cfg.noise_prediction);
        assert_eq!(sc_cfg.omega, Some(0.05));
        assert_eq!(w1.sswnp.clone().unwrap().omega, Some(1.0));
        // Same data, schedule and seed for every variant.
        for e in [&s, &sc, &w1] {
            assert_eq!(e.data, b.data);
            assert_eq!(e.training, b.training);
        }
        assert!(experiment::<ModelSpec>(t, "groupnet", "nba", "omega7", 0, &quick()).is_err());
        // Other targets train B and B+SSWNP only.
        assert_eq!(variants(target("eth").unwrap()).len(), 2);
    }

    /// The study's variants differ from B and B+SSWNP in exactly the setting they name, and a
    /// selection profile turns the validation minADE on and names its own run folder.
    #[test]
    fn study_variants_change_only_what_they_name() {
        let t = target("eth-study").unwrap();
        let names: Vec<_> = variants(t).iter().map(|v| v.name).collect();
        assert_eq!(
            names,
            [
                "B",
                "B+SSWNP",
                "B-lr2x",
                "S-Mean",
                "S-Mean-CleanLast",
                "B+SC-Mean"
            ]
        );
        let p = study_profile();
        assert_eq!(p.tag(), "e100-p15-clip10-selade");
        let exp = |v: &str| experiment::<ModelSpec>(t, "ssagcn", "zara1", v, 2, &p).unwrap();
        let (b, b2, s, mean, clean_last, sc) = (
            exp("B"),
            exp("B-lr2x"),
            exp("B+SSWNP"),
            exp("S-Mean"),
            exp("S-Mean-CleanLast"),
            exp("B+SC-Mean"),
        );
        let tb = b.training.clone().unwrap();
        assert_eq!(tb.selection, Selection::ValidMinAde);
        assert_eq!(
            tb.valid_k, 20,
            "SSAGCN's schedule has none: the profile turns it on"
        );
        assert_eq!(tb.early_stopping_patience, Some(15));
        let t2 = b2.training.clone().unwrap();
        assert_eq!(t2.lr, 2.0 * tb.lr);
        assert_eq!(sswnp::train::TrainingConfig { lr: tb.lr, ..t2 }, tb);
        assert!(b2.sswnp.is_none());
        let paper = s.sswnp.clone().unwrap();
        assert_eq!(
            (paper.views, paper.anchor),
            (ViewWeighting::Sum, NoisyAnchor::Noisy)
        );
        assert_eq!((paper.omega, paper.lambda), (Some(0.1), Some(0.1)));
        let m = mean.sswnp.clone().unwrap();
        assert_eq!(
            SswnpSection {
                views: ViewWeighting::Sum,
                ..m.clone()
            },
            paper
        );
        assert_eq!(m.views, ViewWeighting::Mean);
        let c = clean_last.sswnp.clone().unwrap();
        assert_eq!(
            SswnpSection {
                anchor: NoisyAnchor::Noisy,
                ..c.clone()
            },
            m
        );
        let n = sc.sswnp.clone().unwrap();
        assert_eq!(
            SswnpSection {
                noise_prediction: true,
                ..n.clone()
            },
            m
        );
        for e in [&s, &mean, &clean_last, &sc] {
            assert_eq!(e.training, b.training);
            assert_eq!(e.data, b.data);
        }
        // The study's tables are not eth's: they live in their own folder.
        assert_eq!(t.results, "eth/study");
    }

    /// The committed config of the study's best recipe trains exactly what the study's
    /// S-Mean-CleanLast trains (all but the name), so the ω sweep from it is that variant at
    /// other ω: a config that shuffled its batches (the original never does) once made the
    /// sweep a different experiment.
    #[test]
    fn the_best_recipe_config_trains_the_studys_variant() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../configs/eth/ssagcn-sswnp-mean-cleanlast.ron");
        let p = study_profile();
        let t = target("eth-study").unwrap();
        for split in ["eth", "zara1"] {
            let mut config = crate::experiment::load::<ModelSpec>(&path).unwrap();
            config.data.set_split(split).unwrap();
            let study = experiment::<ModelSpec>(t, "ssagcn", split, "S-Mean-CleanLast", 0, &p)
                .unwrap()
                .resolved()
                .unwrap();
            let mut config = config.resolved().unwrap();
            config.name = study.name.clone();
            assert_eq!(config, study, "{split}");
        }
    }

    /// The head's skill is the training L_ss of the selected epoch over ω², by hand; runs
    /// without a head have none.
    #[test]
    fn head_skill_is_the_epochs_l_ss_over_omega_squared() {
        let tmp = tempfile::tempdir().unwrap();
        let t = target("eth-study").unwrap();
        let write = |variant: &str| {
            let dir = tmp.path().join(variant);
            std::fs::create_dir_all(&dir).unwrap();
            let exp =
                experiment::<ModelSpec>(t, "ssagcn", "zara1", variant, 0, &Profile::default())
                    .unwrap();
            std::fs::write(
                dir.join("config.ron"),
                crate::experiment::to_ron(&exp.resolved().unwrap()),
            )
            .unwrap();
            std::fs::write(
                dir.join(sswnp::train::CURVES_CSV),
                "split,metric,epoch,value\ntrain,L_ss,1,0.05\ntrain,L_ss,2,0.004\n",
            )
            .unwrap();
            dir
        };
        // zara1: ω = 0.1, so ω² = 0.01.
        let s = write("S-Mean");
        assert!((head_skill::<ModelSpec>(&s, 2).unwrap() - 0.4).abs() < 1e-12);
        assert!((head_skill::<ModelSpec>(&s, 1).unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(head_skill::<ModelSpec>(&s, 3), None);
        assert_eq!(head_skill::<ModelSpec>(&write("B+SC-Mean"), 2), None);
        assert_eq!(head_skill::<ModelSpec>(&write("B"), 2), None);
    }

    /// The run count of a table's header, in the current wording and the older one.
    #[test]
    fn a_tables_header_says_how_many_runs_it_cites() {
        assert_eq!(
            cited_runs(
                "- written at commit x by `y` (the processes that finished the 12 runs below: 3502 s"
            ),
            Some(12)
        );
        assert_eq!(
            cited_runs("(training and test evaluation of the 30 runs below: 6711 s in all"),
            Some(30)
        );
        assert_eq!(cited_runs("# no header"), None);
    }

    /// `--plan` trains nothing and writes nothing; each printed command names one run, with the
    /// profile's flags, and reproduces that run's directory.
    #[test]
    fn a_plan_trains_nothing_and_names_one_run_per_command() {
        let tmp = tempfile::tempdir().unwrap();
        let (device_name, device) = crate::device::resolve(Some("flex")).unwrap();
        let a = Args {
            target: target("eth-study").unwrap(),
            models: vec!["ssagcn".into()],
            splits: vec!["zara1".into()],
            seeds: vec![0, 1],
            variants: vec!["B".into(), "S-Mean".into()],
            profile: Profile {
                epochs: Some(100),
                selection: Some(Selection::ValidMinAde),
                ..Default::default()
            },
            tables_only: false,
            table_selection: None,
            plan: true,
            retry_diverged: false,
            data_dir: tmp.path().join("no-data"),
            out_dir: tmp.path().join("results"),
            runs_dir: tmp.path().join("runs"),
            device,
            device_name,
            models_of: std::marker::PhantomData::<fn() -> ModelSpec>,
        };
        let cmd = plan_command(&a, "ssagcn", "zara1", "S-Mean", 1);
        assert!(
            cmd.starts_with("cargo xtask reproduce eth-study --epochs 100 --selection min-ade ")
                && cmd.contains("--splits zara1 --variants S-Mean --seed 1 "),
            "{cmd}"
        );
        // No data directory is read: a plan needs none.
        run(a).unwrap();
        assert!(!tmp.path().join("runs").exists() && !tmp.path().join("results").exists());
    }

    /// `--passes` splits Graph-TERN's 128-window step and keeps its scene count; it names its
    /// own run folder; a model whose loss is a mean refuses it.
    #[test]
    fn passes_split_a_summed_step_and_only_a_summed_one() {
        let t = target("eth").unwrap();
        let training = |passes| {
            let p = Profile {
                epochs: Some(32),
                grad_clip_norm: Some(100.0),
                passes,
                ..Default::default()
            };
            experiment::<ModelSpec>(t, "graph-tern", "eth", "B", 0, &p).map(|e| {
                let c = e.training();
                (c.batch_size, c.grad_accumulation, p.tag())
            })
        };
        assert_eq!(training(None).unwrap(), (16, 8, "e32-clip100".into()));
        assert_eq!(
            training(Some(1)).unwrap(),
            (128, 1, "e32-clip100-pass1".into())
        );
        assert_eq!(training(Some(4)).unwrap().0, 32);
        assert!(training(Some(3)).is_err());
        assert!(training(Some(0)).is_err());
        let gru = Profile {
            passes: Some(2),
            ..Default::default()
        };
        let e = experiment::<ModelSpec>(target("eth-gru").unwrap(), "gru", "eth", "B", 0, &gru)
            .unwrap_err();
        assert!(format!("{e:#}").contains("mean"), "{e:#}");
    }

    /// `--concurrent-halves` turns the step's halves on for a summed loss or one written as
    /// sums, in a folder of its own (its draws differ), and is refused for a plain mean.
    #[test]
    fn concurrent_halves_name_their_folder_and_need_a_summed_loss() {
        let halves = Profile {
            epochs: Some(32),
            passes: Some(4),
            concurrent_halves: true,
            ..Default::default()
        };
        assert_eq!(halves.tag(), "e32-pass4-halves");
        let e =
            experiment::<ModelSpec>(target("eth").unwrap(), "graph-tern", "eth", "B", 0, &halves)
                .unwrap();
        let c = e.training();
        assert_eq!(
            (c.batch_size, c.grad_accumulation, c.concurrent_halves),
            (32, 4, true)
        );
        let plain = Profile {
            epochs: Some(32),
            ..Default::default()
        };
        let e =
            experiment::<ModelSpec>(target("eth").unwrap(), "graph-tern", "eth", "B", 0, &plain)
                .unwrap();
        assert!(!e.training().concurrent_halves);
        let gru = Profile {
            concurrent_halves: true,
            ..Default::default()
        };
        let e = experiment::<ModelSpec>(target("eth-gru").unwrap(), "gru", "eth", "B", 0, &gru)
            .unwrap_err();
        assert!(format!("{e:#}").contains("--concurrent-halves"), "{e:#}");
        // GroupNet's mean loss is written as sums over scenes: its halves are exact.
        let e = experiment::<ModelSpec>(target("nba").unwrap(), "groupnet", "nba", "B", 0, &gru)
            .unwrap();
        assert!(e.training().concurrent_halves);
    }

    #[test]
    fn a_window_capped_profile_caps_every_part_and_names_its_own_tables() {
        let t = target("nba").unwrap();
        let cap = WindowCap {
            train: 1024,
            valid: 128,
            test: 256,
        };
        let p = Profile {
            quick: false,
            epochs: Some(12),
            max_windows: Some(cap),
            ..quick()
        };
        assert_eq!(p.tag(), "w1024-e12");
        assert_eq!(profile_flags(&p), " --max-windows 1024,128,256 --epochs 12");
        let e = experiment::<ModelSpec>(t, "groupnet", "nba", "B", 0, &p).unwrap();
        assert_eq!(e.data, {
            let mut d = (t.data)("nba");
            d.set_max_windows(Some(cap));
            d
        });
        assert_eq!(e.training().epochs, 12);
        // The full profile is untouched: its runs stay valid.
        let full = experiment::<ModelSpec>(
            t,
            "groupnet",
            "nba",
            "B",
            0,
            &Profile {
                quick: false,
                ..quick()
            },
        );
        assert_eq!(full.unwrap().data, (t.data)("nba"));
        assert!(WindowCap::from_flag(&[1024, 0, 5]).is_err());
        assert!(WindowCap::from_flag(&[1024, 5]).is_err());
    }

    /// A run that stopped on a non-finite value counts as finished, unless `--retry-diverged`
    /// asks for it again: then it is trained (from its last complete epoch) and its old
    /// summary is kept aside. Real data: the reference GRU's quick eth profile (seconds).
    fn walk_files(dir: &Path) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk_files(&p));
            } else {
                out.push(p);
            }
        }
        out
    }

    #[test]
    fn a_diverged_run_is_skipped_unless_retried() {
        let _rng = crate::device_rng_lock();
        let Some(data_dir) = std::env::var_os("SSWNP_DATA_DIR").map(PathBuf::from) else {
            eprintln!("SSWNP_DATA_DIR not set: skipping (needs the ETH-UCY files)");
            return;
        };
        let tmp = tempfile::tempdir().unwrap();
        let (device_name, device) = crate::device::resolve(Some("flex")).unwrap();
        let t = target("eth-gru").unwrap();
        let args = |retry: bool| Args {
            target: t,
            models: vec!["gru".into()],
            splits: vec!["eth".into()],
            seeds: vec![0],
            variants: vec!["B".into()],
            profile: quick(),
            tables_only: false,
            table_selection: None,
            plan: false,
            retry_diverged: retry,
            data_dir: data_dir.clone(),
            out_dir: tmp.path().join("results"),
            runs_dir: tmp.path().join("runs"),
            device: device.clone(),
            device_name: device_name.clone(),
            models_of: std::marker::PhantomData::<fn() -> ModelSpec>,
        };
        // A committed table of more runs than this reproduction has is never replaced.
        let committed = tmp.path().join("results/eth/quick/gru.md");
        std::fs::create_dir_all(committed.parent().unwrap()).unwrap();
        let text = "# gru\n- written (the processes that finished the 99 runs below: 1 s)\n";
        std::fs::write(&committed, text).unwrap();
        run::<ModelSpec>(args(false)).unwrap();
        assert_eq!(std::fs::read_to_string(&committed).unwrap(), text);
        let beside = tmp.path().join("runs/eth-gru/quick/gru.md");
        assert_eq!(
            cited_runs(&std::fs::read_to_string(&beside).unwrap()),
            Some(1)
        );
        // Without it the table lands in results/ (the finished run is skipped, not retrained).
        std::fs::remove_file(&committed).unwrap();
        run::<ModelSpec>(args(false)).unwrap();
        // The tables come with one validation plot per logged metric.
        let pngs: Vec<String> = walk_files(&tmp.path().join("results"))
            .into_iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .filter(|n| n.ends_with(".png"))
            .collect();
        assert!(
            pngs.iter().any(|n| n.ends_with("-eth-valid.png")),
            "{pngs:?}"
        );
        assert!(
            pngs.iter().any(|n| n.contains("-eth-valid-minADE")),
            "{pngs:?}"
        );
        // The GRU is no paper model: its paper columns are Graph-TERN's, and say so.
        let results = tmp.path().join("results").join("eth").join("quick");
        let md = std::fs::read_to_string(results.join("gru.md")).unwrap();
        assert!(md.contains("| paper Graph-TERN B | paper Graph-TERN B+SSWNP |"));
        assert!(md.contains("| 0.42 / 0.58 | 0.38 / 0.48 |"), "{md}");
        let csv = std::fs::read_to_string(results.join("gru.csv")).unwrap();
        let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
        let col = |name: &str| rows[0].iter().position(|c| *c == name).unwrap();
        assert_eq!(rows[1].len(), rows[0].len(), "{csv}");
        assert_eq!(rows[1][col("paper_b_ade")], "0.42");
        assert_eq!(rows[1][col("paper_s_fde")], "0.48");
        assert_eq!(rows[1][col("paper_model")], "Graph-TERN");
        assert!(rows[1][col("paper_source")].contains("reference only"));
        let dir = run_dir(&args(false), "gru", "eth", "B", 0);
        let summary = dir.join("summary.json");
        let mut s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        assert!(s["fit"].is_object(), "the run trained: {s}");
        // As a run stopped by the guard writes it.
        s["fit"] = serde_json::Value::Null;
        s["test"] = serde_json::Value::Null;
        s["diverged"] = serde_json::json!({"epoch": 1, "step": 1, "term": "Gradient"});
        std::fs::write(&summary, s.to_string()).unwrap();
        run::<ModelSpec>(args(false)).unwrap();
        assert!(
            read_summary(&dir).unwrap().diverged.is_some(),
            "skipped, not retrained"
        );
        assert!(!dir.join("summary-diverged.json").exists());
        run::<ModelSpec>(args(true)).unwrap();
        let again = read_summary(&dir).unwrap();
        assert!(again.diverged.is_none() && again.fit.is_some());
        assert!(dir.join("summary-diverged.json").exists());
    }
}
