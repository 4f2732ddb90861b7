//! Tests on the real files of the data directory (`SSWNP_DATA_DIR`; skipped when unset).

mod common;

use std::path::Path;

use common::{ETH_UCY_README, ETH_UCY_TEST_MIN_PED_0, SOCIALVAE_WINDOWS, TRAJNET_README, data_dir};
use sswnp_datasets::eth_ucy::{self, EthSplit, EthUcyConfig, Part};
use sswnp_datasets::nba::{self, NbaConfig, NbaPart, NbaUnits};
use sswnp_datasets::stats::{self, StatsOptions};
use sswnp_datasets::trajnet::{self, AutobotsPrep, TrajnetConfig};
use sswnp_datasets::{DataError, DatasetId, verify};

#[test]
fn eth_ucy_stats_equal_the_readme() {
    let Some(dir) = data_dir("eth_ucy_stats_equal_the_readme") else {
        return;
    };
    let rows = stats::stats(&dir, DatasetId::EthUcy, &StatsOptions::default()).unwrap();
    assert_eq!(rows.len(), ETH_UCY_README.len());
    for (row, want) in rows.iter().zip(ETH_UCY_README.iter()) {
        let id = format!("{}/{}", want.split, want.part);
        assert_eq!(
            (row.split.as_str(), row.part.as_str()),
            (want.split, want.part)
        );
        assert_eq!(row.files, want.files, "{id} files");
        assert_eq!(row.sequences, want.sequences, "{id} sequences");
        assert_eq!(row.agents, want.agents, "{id} agent-trajectories");
        assert_eq!(row.max_agents, want.max_agents, "{id} max agents");
        assert!(
            (row.mean_agents - want.mean_agents).abs() <= 0.05,
            "{id} mean {} vs {}",
            row.mean_agents,
            want.mean_agents
        );
        // README point 4: no fully present pedestrian window crosses a frame-id gap, and sgan
        // would crash on a gapped track, so both must be absent.
        assert!(
            !row.dropped.contains_key("gapped_tracks"),
            "{id}: {:?}",
            row.dropped
        );
    }
}

#[test]
fn eth_ucy_single_pedestrian_variant_equals_the_readme() {
    let Some(dir) = data_dir("eth_ucy_single_pedestrian_variant_equals_the_readme") else {
        return;
    };
    let cfg = EthUcyConfig {
        min_ped: 0,
        ..Default::default()
    };
    for (split, seqs, agents) in ETH_UCY_TEST_MIN_PED_0 {
        let p = eth_ucy::load_part(&dir, EthSplit::from_name(split).unwrap(), Part::Test, &cfg)
            .unwrap();
        assert_eq!(p.scenes.len(), seqs, "{split}");
        assert_eq!(
            p.scenes.iter().map(|s| s.agents).sum::<usize>(),
            agents,
            "{split}"
        );
        assert_eq!(p.report.windows_across_time_gaps, 0, "{split}");
    }
}

#[test]
fn eth_ucy_scenes_follow_the_protocol() {
    let Some(dir) = data_dir("eth_ucy_scenes_follow_the_protocol") else {
        return;
    };
    let p = eth_ucy::load_part(&dir, EthSplit::Eth, Part::Test, &EthUcyConfig::default()).unwrap();
    for s in &p.scenes {
        assert_eq!((s.t_obs, s.t_pred, s.dt), (8, 12, 0.4));
        assert!(
            s.meta.agent_ids.windows(2).all(|w| w[0] < w[1]),
            "ids not ascending: {:?}",
            s.meta.agent_ids
        );
        assert!(s.agents >= 2);
        assert_eq!(s.meta.source, "biwi_eth");
    }
    // biwi_eth starts at frame 780 with ped 1 at (8.46, 3.59) (first line of the file).
    let first = p
        .scenes
        .iter()
        .find(|s| s.meta.agent_ids.contains(&1) && s.meta.start_frame == 780);
    if let Some(s) = first {
        let a = s.meta.agent_ids.iter().position(|&i| i == 1).unwrap();
        assert_eq!(s.past_at(a, 0), [8.46, 3.59]);
    }
    let rows = p.rows;
    assert_eq!(rows, 5492, "README: biwi_eth has 5,492 rows");
}

#[test]
fn verify_passes_on_the_data_dir() {
    let Some(dir) = data_dir("verify_passes_on_the_data_dir") else {
        return;
    };
    for which in DatasetId::ALL {
        let r = verify::verify(&dir, which).unwrap_or_else(|e| panic!("{which}: {e}"));
        assert_eq!(r.checked, verify::checksums(which).len());
        println!(
            "{which}: {} files ok, optional present {:?}, optional missing {:?}",
            r.checked, r.optional_checked, r.optional_missing
        );
    }
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &dest);
        } else {
            std::fs::copy(e.path(), &dest).unwrap();
            // shared/ is read-only; the copy must be writable to corrupt it.
            let mut perm = std::fs::metadata(&dest).unwrap().permissions();
            #[allow(clippy::permissions_set_readonly_false)]
            perm.set_readonly(false);
            std::fs::set_permissions(&dest, perm).unwrap();
        }
    }
}

#[test]
fn verify_names_a_corrupted_file_in_a_copy() {
    let Some(dir) = data_dir("verify_names_a_corrupted_file_in_a_copy") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    copy_tree(
        &DatasetId::EthUcy.dir(&dir),
        &DatasetId::EthUcy.dir(tmp.path()),
    );
    verify::verify(tmp.path(), DatasetId::EthUcy).expect("a fresh copy verifies");

    let victim = DatasetId::EthUcy
        .dir(tmp.path())
        .join("zara1/val/students003_val.txt");
    let mut bytes = std::fs::read(&victim).unwrap();
    bytes[1000] ^= 0x01;
    std::fs::write(&victim, &bytes).unwrap();
    let err = verify::verify(tmp.path(), DatasetId::EthUcy).unwrap_err();
    let DataError::Verify { failures, .. } = &err else {
        panic!("{err}")
    };
    assert_eq!(failures.len(), 1, "{err}");
    let text = err.to_string();
    assert!(
        text.contains("zara1/val/students003_val.txt: sha256 mismatch"),
        "{text}"
    );

    std::fs::remove_file(
        DatasetId::EthUcy
            .dir(tmp.path())
            .join("eth/test/biwi_eth.txt"),
    )
    .unwrap();
    let text = verify::verify(tmp.path(), DatasetId::EthUcy)
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("2 file(s) failed") && text.contains("eth/test/biwi_eth.txt: missing"),
        "{text}"
    );
}

#[test]
fn nba_groupnet_and_socialvae_load() {
    let Some(dir) = data_dir("nba_groupnet_and_socialvae_load") else {
        return;
    };
    let cfg = NbaConfig::default();
    for part in NbaPart::ALL {
        let g = nba::load_groupnet(&dir, part, &cfg).unwrap();
        assert!(!g.scenes.is_empty());
        let s = &g.scenes[0];
        assert_eq!((s.agents, s.t_obs, s.t_pred, s.dt), (11, 5, 10, 0.4));
        // Court 94 x 50 ft is 28 x 14.9 GroupNet metres; players may step slightly outside.
        for p in s.past.iter().chain(&s.future) {
            assert!(
                p[0] > -2.0 && p[0] < 30.0 && p[1] > -2.0 && p[1] < 17.0,
                "{p:?}"
            );
        }
        let feet = nba::load_groupnet(
            &dir,
            part,
            &NbaConfig {
                units: NbaUnits::Feet,
                ..cfg.clone()
            },
        )
        .unwrap();
        assert_eq!(
            feet.scenes[0].past[0][0] / (94.0f64 / 28.0) as f32,
            s.past[0][0]
        );
        println!(
            "groupnet ({}) {}: {} of {} samples",
            g.source,
            part.name(),
            g.scenes.len(),
            g.available
        );
    }
    // GroupNet's selection keeps at most 32500 / 12500; smaller files load whole.
    let t = nba::load_groupnet(
        &dir,
        NbaPart::Train,
        &NbaConfig {
            train_take: Some(3),
            ..cfg.clone()
        },
    )
    .unwrap();
    assert_eq!(t.scenes.len(), 3);
    assert_eq!(t.not_selected, t.available - 3);

    for (part, files, windows) in SOCIALVAE_WINDOWS {
        let part = if part == "train" {
            NbaPart::Train
        } else {
            NbaPart::Test
        };
        let l = nba::load_socialvae(&dir, part, &cfg).unwrap();
        assert_eq!(l.files.len(), files);
        assert_eq!(l.scenes.len(), windows, "SocialVAE {} windows", part.name());
        let s = &l.scenes[0];
        assert_eq!(s.meta.dataset, "nba-socialvae");
        assert_eq!(*s.meta.agent_ids.last().unwrap(), -1, "ball last");
        assert_eq!(s.agents, 11);
    }
}

#[test]
fn trajnet_files_load_with_the_readme_counts() {
    let Some(dir) = data_dir("trajnet_files_load_with_the_readme_counts") else {
        return;
    };
    let root = DatasetId::Trajnet.dir(&dir).join(trajnet::REAL_TRAIN_DIR);
    let all = TrajnetConfig {
        keep_future_only: true,
        ..Default::default()
    };
    for (stem, scenes, mean, max) in TRAJNET_README {
        let path = root.join(format!("{stem}.ndjson"));
        let (s, rep) = trajnet::load_file(&path, &all).unwrap();
        assert_eq!(s.len(), scenes, "{stem}");
        let agents: usize = s.iter().map(|s| s.agents).sum();
        assert!(
            (agents as f64 / scenes as f64 - mean).abs() <= 0.05,
            "{stem} mean"
        );
        assert_eq!(s.iter().map(|s| s.agents).max(), Some(max), "{stem} max");
        assert_eq!(rep.without_ground_truth, 0);
        // Default: the same scenes minus the future-only neighbours, which are counted.
        let (d, drep) = trajnet::load_file(&path, &TrajnetConfig::default()).unwrap();
        assert_eq!(
            d.iter().map(|s| s.agents).sum::<usize>() + drep.future_only_dropped,
            agents,
            "{stem}"
        );
        for sc in &d {
            assert_eq!(sc.meta.primary, Some(0));
            assert!(
                sc.past_valid[..9]
                    .iter()
                    .chain(&sc.future_valid[..12])
                    .all(|&v| v),
                "primary complete"
            );
        }
        let (train, val) = trajnet::autobots_split(d);
        assert_eq!(val.len(), scenes / 10, "{stem}");
        assert_eq!(train.len() + val.len(), scenes);
        // Splitting the scene lines first gives the same scenes, with per-part drop counts.
        let ((t, rt), (v, rv)) =
            trajnet::load_file_split(&path, &TrajnetConfig::default()).unwrap();
        assert!(t == train && v == val, "{stem}");
        assert_eq!(
            rt.future_only_dropped + rv.future_only_dropped,
            drep.future_only_dropped,
            "{stem}"
        );
    }
    // AutoBots preparation: at most 6 agents, primary at the origin heading +y.
    let cfg = TrajnetConfig {
        autobots: Some(AutobotsPrep::default()),
        ..Default::default()
    };
    let (s, _) = trajnet::load_file(&root.join("crowds_zara01.ndjson"), &cfg).unwrap();
    for sc in &s {
        assert!(sc.agents <= 6);
        assert_eq!(sc.past_at(0, 8), [0.0, 0.0]);
        let p = sc.past_at(0, 7);
        assert!(p[0].abs() < 1e-4 && p[1] <= 1e-6, "{p:?}");
    }
    // The collision test layout loads without ground truth.
    let ct = DatasetId::Trajnet
        .dir(&dir)
        .join(trajnet::COLLISION_TEST[0].1);
    let (s, rep) = trajnet::load_file(&ct, &TrajnetConfig::default()).unwrap();
    assert_eq!((s.len(), rep.without_ground_truth), (1, 1));
}

#[test]
fn print_nba_and_trajnet_stats() {
    let Some(dir) = data_dir("print_nba_and_trajnet_stats") else {
        return;
    };
    for which in [DatasetId::Nba, DatasetId::Trajnet] {
        let rows = stats::stats(&dir, which, &StatsOptions::default()).unwrap();
        assert!(
            rows.iter().all(|r| r.sequences > 0 || r.part == "val"),
            "{rows:?}"
        );
        println!("{}", stats::format_table(&rows));
    }
}

#[test]
fn fetch_keeps_present_files_and_ensure_sees_them() {
    let Some(dir) = data_dir("fetch_keeps_present_files_and_ensure_sees_them") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    copy_tree(
        &DatasetId::Trajnet.dir(&dir),
        &DatasetId::Trajnet.dir(tmp.path()),
    );
    // Every file is present and correct, so nothing is downloaded (this runs offline).
    let opts = sswnp_datasets::fetch::FetchOptions::default();
    let r = sswnp_datasets::fetch::fetch(tmp.path(), DatasetId::Trajnet, &opts).unwrap();
    assert_eq!((r.downloaded, r.present), (0, 9));
    assert!(
        !DatasetId::Trajnet
            .dir(tmp.path())
            .join(".download")
            .exists()
    );
    let e = sswnp_datasets::ensure_dataset(tmp.path(), DatasetId::Trajnet, &opts).unwrap();
    assert!(!e.fetched);
    assert_eq!(e.dir, DatasetId::Trajnet.dir(tmp.path()));
}
