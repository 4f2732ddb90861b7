//! Loading and windowing all of ETH-UCY (5 splits x train/val/test, 98 files), and one epoch of
//! padded batches of eth/train. Goal: all of ETH-UCY in under 2 s.
//!
//! Needs the data directory: `SSWNP_DATA_DIR=../shared/datasets cargo bench -p sswnp-datasets
//! --profile dev --bench load` (the dev profile shares the optimised Burn build of the tests).

use std::path::Path;
use std::sync::Arc;

use burn::data::dataloader::DataLoader;
use burn::prelude::*;
use criterion::{Criterion, criterion_group, criterion_main};
use sswnp_datasets::eth_ucy::{self, EthSplit, EthUcyConfig, Part};

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let Some(dir) = sswnp_datasets::data_dir::data_dir_from_env(&root) else {
        eprintln!("load bench: SSWNP_DATA_DIR is not set; skipping");
        return;
    };
    let cfg = EthUcyConfig::default();
    let mut g = c.benchmark_group("eth_ucy");
    g.sample_size(10);
    g.bench_function("load_and_window_all_15_parts", |b| {
        b.iter(|| {
            let parts = eth_ucy::load_all(&dir, &cfg).expect("load");
            parts.iter().map(|p| p.scenes.len()).sum::<usize>()
        })
    });

    let scenes = Arc::new(
        eth_ucy::load_part(&dir, EthSplit::Eth, Part::Train, &cfg)
            .expect("load")
            .scenes,
    );
    let device = Device::flex();
    // The training loop's own loader: a fresh shuffle every epoch, batches padded on the device.
    let loader = sswnp::train::EpochLoader::new(scenes.clone(), 64, 42, true, 0, &device);
    g.bench_function("eth_train_one_epoch_batches_64", |b| {
        b.iter(|| {
            let mut n = 0;
            for batch in loader.iter() {
                n += batch.map(|b| b.scenes()).unwrap_or(0);
            }
            n
        })
    });
    g.finish();
}

criterion_group!(load, benches);
criterion_main!(load);
