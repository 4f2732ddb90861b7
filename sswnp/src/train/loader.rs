//! A DataLoader that knows which epoch it is serving.
//!
//! burn-train asks the loader for a fresh iterator every epoch but does not say which epoch,
//! and a resumed run starts with a new loader. Counting `iter()` calls from the resumed epoch
//! gives every epoch the same shuffle and every step the same seed as in an uninterrupted run.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use burn::data::dataloader::{DataLoader, DataLoaderIterator, Progress};
use burn::data::dataset::DatasetError;
use burn::prelude::*;

use crate::rng::{mix_seed, permutation};
use crate::scene::{Scene, SceneBatch, SceneBatcher};

/// Serves [`SceneBatch`]es of a fixed scene list, shuffled per epoch from a seed.
pub struct EpochLoader {
    scenes: Arc<Vec<Scene>>,
    range: (usize, usize),
    batch_size: usize,
    seed: u64,
    shuffle: bool,
    next_epoch: Arc<AtomicUsize>,
    batcher: SceneBatcher,
    device: Device,
}

impl EpochLoader {
    /// A loader whose first `iter()` serves epoch `first_epoch` (0-based).
    pub fn new(
        scenes: Arc<Vec<Scene>>,
        batch_size: usize,
        seed: u64,
        shuffle: bool,
        first_epoch: usize,
        device: &Device,
    ) -> Self {
        let n = scenes.len();
        Self {
            scenes,
            range: (0, n),
            batch_size: batch_size.max(1),
            seed,
            shuffle,
            next_epoch: Arc::new(AtomicUsize::new(first_epoch)),
            batcher: SceneBatcher::default(),
            device: device.clone(),
        }
    }

    /// The scene indices of `epoch`, in serving order.
    pub fn epoch_order(&self, epoch: usize) -> Vec<usize> {
        let (a, b) = self.range;
        let mut idx: Vec<usize> = (a..b).collect();
        if self.shuffle {
            let p = permutation(idx.len(), mix_seed(self.seed, &[epoch as u64]));
            idx = p.into_iter().map(|i| idx[i]).collect();
        }
        idx
    }
}

struct EpochIter<'a> {
    loader: &'a EpochLoader,
    order: Vec<usize>,
    epoch: usize,
    pos: usize,
    batch: usize,
}

impl Iterator for EpochIter<'_> {
    type Item = Result<SceneBatch, DatasetError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.order.len() {
            return None;
        }
        let end = (self.pos + self.loader.batch_size).min(self.order.len());
        let scenes: Vec<Scene> = self.order[self.pos..end]
            .iter()
            .map(|&i| self.loader.scenes[i].clone())
            .collect();
        self.pos = end;
        let mut batch = self
            .loader
            .batcher
            .batch_scenes(&scenes, &self.loader.device);
        batch.step_seed = Some(mix_seed(
            self.loader.seed,
            &[self.epoch as u64, self.batch as u64, 0x57e9],
        ));
        batch.step_index = Some((self.epoch, self.batch));
        self.batch += 1;
        Some(Ok(batch))
    }
}

impl DataLoaderIterator<SceneBatch> for EpochIter<'_> {
    fn progress(&self) -> Progress {
        Progress::new(self.pos, self.order.len(), Some("scenes".into()))
    }
}

impl DataLoader<SceneBatch> for EpochLoader {
    fn iter<'a>(&'a self) -> Box<dyn DataLoaderIterator<SceneBatch> + 'a> {
        let epoch = self.next_epoch.fetch_add(1, Ordering::SeqCst);
        Box::new(EpochIter {
            loader: self,
            order: self.epoch_order(epoch),
            epoch,
            pos: 0,
            batch: 0,
        })
    }

    fn num_items(&self) -> usize {
        self.range.1 - self.range.0
    }

    fn to_device(&self, device: &Device) -> Arc<dyn DataLoader<SceneBatch>> {
        Arc::new(Self {
            scenes: self.scenes.clone(),
            range: self.range,
            batch_size: self.batch_size,
            seed: self.seed,
            shuffle: self.shuffle,
            next_epoch: self.next_epoch.clone(),
            batcher: self.batcher.clone(),
            device: device.clone(),
        })
    }

    fn slice(&self, start: usize, end: usize) -> Arc<dyn DataLoader<SceneBatch>> {
        let (a, b) = self.range;
        Arc::new(Self {
            scenes: self.scenes.clone(),
            range: ((a + start).min(b), (a + end).min(b)),
            batch_size: self.batch_size,
            seed: self.seed,
            shuffle: self.shuffle,
            next_epoch: self.next_epoch.clone(),
            batcher: self.batcher.clone(),
            device: self.device.clone(),
        })
    }
}
