//! TrajNet++ collision rates (Col-I / Col-II, `sswnp::metrics::collision`) of the official
//! Graph-TERN ETH checkpoint on the ETH test windows, with the paper's AAAI sampler and, through
//! `sswnp::eval::evaluate`, with the i.i.d. sampler of `Predictor::decode`. ETH-UCY names no
//! primary agent, so every pedestrian-window is scored as primary in turn (181 on ETH).
//!
//! Prints the numbers (`--nocapture`); checks what must hold whatever the model: the ground
//! truth scored as a prediction has Col-I = Col-II (both compare against the ground truth), the
//! rates are percentages of the 181 pedestrian-windows, and the K-sample mean is a mean.
//!
//! Inputs as in `graph_tern_parity.rs` (`SSWNP_CHECKPOINT_DIR`, `SSWNP_DATA_DIR`); skips without
//! them. About 5 s.

use burn::prelude::*;
use sswnp::eval::{EvalOptions, evaluate};
use sswnp::metrics::{CollisionSums, collisions};
use sswnp::{SceneBatcher, SswnpConfig};
use sswnp_baselines::graph_tern::eval::{PackedScenes, batches, sample_trajectories};
use sswnp_baselines::graph_tern::{EvalConfig, GraphTernConfig, Protocol, load_checkpoint};
use sswnp_datasets::eth_ucy::{self, EthSplit, EthUcyConfig, Part};
use sswnp_tests::path_from_env as from_env;

fn show(label: &str, c: &CollisionSums) {
    eprintln!(
        "{label:<34} primaries {:>4} (with neighbours {:>4})  Col-I {:6.2}%  Col-II {:6.2}%  \
         | mean over K: Col-I {:6.2}%  Col-II {:6.2}%",
        c.primaries,
        c.with_neighbours,
        c.col1_percent(),
        c.col2_percent(),
        c.col1_mean_percent(),
        c.col2_mean_percent()
    );
}

#[test]
fn graph_tern_eth_collision_rates() {
    let ckpt = from_env("SSWNP_CHECKPOINT_DIR", "../shared/checkpoints").join("graph-tern");
    let data = from_env("SSWNP_DATA_DIR", "../shared/datasets");
    if !ckpt.join("eth_best.pth").is_file() || !data.join("eth_ucy").is_dir() {
        eprintln!(
            "skipping: needs {} and {}/eth_ucy",
            ckpt.join("eth_best.pth").display(),
            data.display()
        );
        return;
    }
    let device = Device::flex();
    let scenes = eth_ucy::load_part(&data, EthSplit::Eth, Part::Test, &EthUcyConfig::default())
        .expect("ETH test windows")
        .scenes;
    let model = load_checkpoint(
        GraphTernConfig::new().init(&device),
        &ckpt.join("eth_best.pth"),
    )
    .expect("checkpoint");
    let batcher = SceneBatcher::default();

    // The ground truth as a one-sample prediction: the dataset's own collision rate.
    let mut gt = CollisionSums::default();
    for chunk in scenes.chunks(64) {
        let b = batcher.batch_scenes(chunk, &device);
        let prim: Vec<Option<usize>> = b.meta.iter().map(|m| m.primary).collect();
        gt += collisions(
            b.target.future.clone().unsqueeze_dim::<5>(2),
            b.target.future,
            b.target.future_mask,
            b.observed.past_mask,
            b.observed.agent_mask,
            &prim,
        );
    }
    show("ground truth as prediction", &gt);
    assert_eq!(gt.primaries, 181);
    assert_eq!(gt.col1_first, gt.col2_first);

    // The paper's sampler (AAAI: top-4 pruning, most diverse of 20 rounds), one repeat.
    device.seed(7);
    let cfg = EvalConfig::new(Protocol::Aaai);
    let mut aaai = CollisionSums::default();
    for chunk in batches(&scenes, cfg.max_peds, cfg.max_pairs) {
        let packed = PackedScenes::new(chunk, &device).expect("pack");
        let traj = sample_trajectories(
            &model,
            &packed.obs,
            &cfg,
            &mut sswnp_baselines::graph_tern::draws::DeviceDraws,
        );
        let [k, t, p, _] = traj.refined.dims();
        let layout = &packed.obs.layout;
        let samples = layout
            .unpack(traj.refined.permute([2, 0, 1, 3]).reshape([p, k * t * 2]))
            .reshape([layout.scenes(), layout.width(), k, t, 2]);
        let b = batcher.batch_scenes(chunk, &device);
        let prim: Vec<Option<usize>> = b.meta.iter().map(|m| m.primary).collect();
        aaai += collisions(
            samples,
            b.target.future,
            b.target.future_mask,
            b.observed.past_mask,
            b.observed.agent_mask,
            &prim,
        );
    }
    show("Graph-TERN eth_best, AAAI, K=20", &aaai);
    assert_eq!(aaai.primaries, 181);

    // The i.i.d. sampler through the core's evaluation (the path `cargo xtask eval` takes).
    let wrapped = SswnpConfig::baseline()
        .init(model, 8, &device)
        .expect("baseline wrapper");
    let opts = EvalOptions {
        k: 20,
        seed: 7,
        ..Default::default()
    };
    let r = evaluate::<_, std::io::Sink>(&wrapped, &scenes, &opts, &device, None).expect("eval");
    eprintln!(
        "sswnp::eval iid K=20 seed 7: minADE {:.4} minFDE {:.4}",
        r.overall.min_ade(),
        r.overall.min_fde()
    );
    show("Graph-TERN eth_best, iid, K=20", &r.collisions);
    assert_eq!(r.collisions.primaries, 181);
    for c in [&aaai, &r.collisions] {
        assert!(c.col1_first <= c.primaries && c.col2_first <= c.primaries);
        assert!((0.0..=c.primaries as f64).contains(&c.col1_mean));
        assert!((0.0..=c.primaries as f64).contains(&c.col2_mean));
    }
}
