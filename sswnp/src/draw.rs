//! Bulk random tensors from the device's seeded stream.
//!
//! `Tensor::random` on Flex builds a distribution sampler and draws an `f64` per element, on
//! one thread under a global lock: ~25 ns per normal element, 4.5 % of an SSAGCN training
//! step for SSWNP's noise alone and 6.3 % of Graph-TERN's for its DropEdge masks
//! (`results/benches/ports-vs-originals.md`). Here one small draw of the device's stream keys
//! a ChaCha12 generator (the one behind rand's `StdRng`) and the tensor is filled from it in
//! fixed chunks on Rayon's pool. A seeded device therefore still fixes every value, and the
//! values do not depend on the number of threads; they are not the values `Tensor::random`
//! would have drawn.

use burn::prelude::*;
use burn::tensor::{Distribution, TensorData};
use chacha20::ChaCha12Rng;
use rand::{Rng, RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rayon::prelude::*;

/// Elements per parallel chunk: large enough that a chunk's key setup (~100 ns) is noise,
/// small enough that a few-hundred-thousand-element tensor spreads over the pool. A multiple
/// of ChaCha's 16-word block.
const CHUNK: usize = 1 << 16;

/// A 64-bit seed from the device's stream: three of its uniform draws, so `Device::seed`
/// (which the training loop calls per step) fixes it.
///
/// AutoBot's dropout masks have been keyed this way since they left `Dropout::forward`, so
/// the fold must not change: their masks, and every AutoBot run, would.
///
/// Inside [`with_stream`] the seeds come from that call's own stream instead, and the device's
/// is not read.
pub fn device_seed(device: &Device) -> u64 {
    if let Some(seed) = STREAM.with(|s| {
        s.get().map(|(base, k)| {
            s.set(Some((base, k + 1)));
            crate::rng::mix_seed(base, &[k])
        })
    }) {
        return seed;
    }
    Tensor::<1>::random([3], Distribution::Default, device)
        .into_data()
        .iter::<f32>()
        .fold(0u64, |s, v| s.rotate_left(24) ^ u64::from(v.to_bits()))
}

thread_local! {
    /// The stream of [`with_stream`] running on this thread: its seed and the draws taken.
    static STREAM: std::cell::Cell<Option<(u64, u64)>> = const { std::cell::Cell::new(None) };
}

/// Runs `f` with every [`device_seed`] of this thread (and so every draw of this module)
/// taken from a stream of its own, keyed by `seed`, in place of the device's global one.
///
/// Why: the device's stream is one per process, so two parts of a step that run at the same
/// time on different threads would take its seeds in whatever order they get there. Under
/// `with_stream` each part draws the same numbers however the threads interleave. Calls nest
/// (the inner stream holds until it returns; the outer one then goes on where it was), which
/// also covers Rayon running one part's closure on a thread that waits inside another's.
pub fn with_stream<R>(seed: u64, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<(u64, u64)>);
    impl Drop for Restore {
        fn drop(&mut self) {
            STREAM.with(|s| s.set(self.0));
        }
    }
    let _restore = Restore(STREAM.with(|s| s.replace(Some((seed, 0)))));
    f()
}

/// `f` of each of the first `n` words of the ChaCha12 stream of `StdRng::seed_from_u64(seed)`:
/// element `i` is `f(word i)`, whatever the number of threads (each chunk jumps to its word
/// position). The uniforms here and AutoBot's dropout masks (which compare the whole word, so
/// that earlier runs keep their masks) are both this map.
pub fn map_words<F: Fn(u32) -> f32 + Sync>(seed: u64, n: usize, f: F) -> Vec<f32> {
    let mut v = vec![0f32; n];
    v.par_chunks_mut(CHUNK).enumerate().for_each(|(k, out)| {
        let mut rng = ChaCha12Rng::seed_from_u64(seed);
        rng.set_word_pos((k * CHUNK) as u128);
        for x in out.iter_mut() {
            *x = f(rng.next_u32());
        }
    });
    v
}

/// `n` values of `U[0, 1)` with 24 random bits each (exactly representable in `f32`, so
/// strictly below 1): element `i` is word `i` of the ChaCha12 stream of
/// `StdRng::seed_from_u64(seed)` (see [`map_words`]).
pub fn uniform_values(seed: u64, n: usize) -> Vec<f32> {
    map_words(seed, n, |w| (w >> 8) as f32 * (1.0 / (1u32 << 24) as f32))
}

/// `n` values of `N(0, 1)` (rand_distr's ziggurat): chunk `k` of [`CHUNK`] elements is drawn
/// in order from stream `k` of the ChaCha12 key `seed_from_u64(seed)`. A ziggurat draw uses a
/// variable number of words, so the chunks take separate streams rather than word positions
/// of one.
pub fn normal_values(seed: u64, n: usize) -> Vec<f32> {
    let mut v = vec![0f32; n];
    v.par_chunks_mut(CHUNK).enumerate().for_each(|(k, out)| {
        let mut rng = ChaCha12Rng::seed_from_u64(seed);
        rng.set_stream(k as u64);
        for x in out.iter_mut() {
            *x = rng.sample::<f64, _>(StandardNormal) as f32;
        }
    });
    v
}

/// `U[0, 1)` of `shape` on `device`, keyed by [`device_seed`] (see [`uniform_values`]).
///
/// # Shapes
/// - returns `shape`
pub fn uniform<const D: usize>(shape: [usize; D], device: &Device) -> Tensor<D> {
    keyed(shape, device, uniform_values)
}

/// `N(0, 1)` of `shape` on `device`, keyed by [`device_seed`] (see [`normal_values`]).
///
/// # Shapes
/// - returns `shape`
pub fn standard_normal<const D: usize>(shape: [usize; D], device: &Device) -> Tensor<D> {
    keyed(shape, device, normal_values)
}

/// `fill(device_seed(device), n)` as a tensor of `shape`; an empty shape draws nothing.
fn keyed<const D: usize>(
    shape: [usize; D],
    device: &Device,
    fill: fn(u64, usize) -> Vec<f32>,
) -> Tensor<D> {
    let n = shape.iter().product();
    if n == 0 {
        return Tensor::zeros(shape, device);
    }
    Tensor::from_data(TensorData::new(fill(device_seed(device), n), shape), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(v: &[f32]) -> (f64, f64) {
        let n = v.len() as f64;
        let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
        let var = v
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / n;
        (mean, var)
    }

    #[test]
    fn uniform_values_are_the_sequential_stream_word_by_word() {
        let (seed, n) = (0x5eed_0123_4567_89ab, 3 * CHUNK + 1234);
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let want: Vec<f32> = (0..n)
            .map(|_| (rng.next_u32() >> 8) as f32 / 16_777_216.0)
            .collect();
        assert_eq!(uniform_values(seed, n), want);
    }

    /// A stream fixes its seeds without reading the device's RNG (which moves on between the
    /// two calls below, so a read would show), and a nested stream hands back to the outer one
    /// where it was. Nothing here seeds the device: tests run in parallel on one process.
    #[test]
    fn a_stream_keys_the_draws_apart_from_the_device() {
        let device = Device::flex();
        let take = || {
            with_stream(7, || {
                let a = device_seed(&device);
                let inner = with_stream(8, || [device_seed(&device), device_seed(&device)]);
                let b = device_seed(&device);
                (a, inner, b)
            })
        };
        let (a, inner, b) = take();
        let _ = Tensor::<1>::random([5], Distribution::Default, &device);
        assert_eq!(
            (a, inner, b),
            take(),
            "the device's stream leaked into the stream"
        );
        assert_ne!(a, b, "successive seeds of a stream must differ");
        assert_ne!(inner[0], inner[1]);
        assert_eq!(inner[0], with_stream(8, || device_seed(&device)));
        assert_eq!(
            b,
            with_stream(7, || [device_seed(&device), device_seed(&device)])[1]
        );
        assert_ne!(
            a,
            with_stream(9, || device_seed(&device)),
            "the seed must matter"
        );
    }

    #[test]
    fn values_do_not_depend_on_the_thread_count() {
        let n = 2 * CHUNK + 77;
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let four = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        for f in [uniform_values, normal_values] {
            let a = one.install(|| f(9, n));
            let b = four.install(|| f(9, n));
            assert_eq!(a, b);
            assert_ne!(a, f(10, n), "the seed must matter");
        }
    }

    #[test]
    fn uniform_values_lie_in_the_unit_interval_with_its_moments() {
        let v = uniform_values(3, 200_000);
        assert!(v.iter().all(|x| (0.0..1.0).contains(x)));
        let (mean, var) = moments(&v);
        // Standard errors: 1/sqrt(12 n) ≈ 6.5e-4 for the mean, ≈ 2e-4 for the variance.
        assert!((mean - 0.5).abs() < 3e-3, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 1e-3, "variance {var}");
    }

    #[test]
    fn normal_values_have_the_standard_moments_and_tails() {
        let v = normal_values(4, 400_000);
        let (mean, var) = moments(&v);
        assert!(mean.abs() < 8e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 1e-2, "variance {var}");
        // P(|Z| > 2) = 0.0455; its standard error here is 3.3e-4.
        let tail = v.iter().filter(|x| x.abs() > 2.0).count() as f64 / v.len() as f64;
        assert!((tail - 0.0455).abs() < 2e-3, "two-sided tail {tail}");
        // Chunks are separate streams: the second chunk is not a copy of the first.
        assert_ne!(v[..CHUNK], v[CHUNK..2 * CHUNK]);
    }

    #[test]
    fn device_tensors_have_the_shape_and_range_asked_for() {
        // Whether a seeded device repeats them is the training loop's determinism tests'
        // business: Flex's stream is global to the process, and other tests draw from it.
        let device = Device::flex();
        let u: Vec<f32> = uniform([4, 5], &device)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(u.len(), 20);
        assert!(u.iter().all(|x| (0.0..1.0).contains(x)));
        assert_eq!(standard_normal([2, 0, 3], &device).dims(), [2, 0, 3]);
        assert_eq!(standard_normal([7], &device).dims(), [7]);
    }
}
