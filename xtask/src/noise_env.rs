//! The paper's noisy test environment: Gaussian noise of scale ω added to the observed past at
//! test time, seeded, never on padding or missing points, never on the future.

use sswnp::Scene;
use sswnp::rng::{mix_seed, splitmix64};

/// `scenes` with `N(0, ω²)` added to every present observed coordinate (ω = 0: unchanged).
/// The draws depend only on `seed` and each scene's position in `scenes`.
pub fn noisy_scenes(scenes: &[Scene], omega: f64, seed: u64) -> Vec<Scene> {
    if omega == 0.0 {
        return scenes.to_vec();
    }
    scenes
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut s = s.clone();
            let mut rng = Normal::new(mix_seed(seed, &[i as u64, 0x7e57]));
            for (p, &valid) in s.past.iter_mut().zip(&s.past_valid) {
                if valid {
                    p[0] += (omega * rng.next()) as f32;
                    p[1] += (omega * rng.next()) as f32;
                }
            }
            s
        })
        .collect()
}

/// Standard normal draws (Box–Muller on SplitMix64), stable across crate versions.
struct Normal {
    state: u64,
    spare: Option<f64>,
}

impl Normal {
    fn new(seed: u64) -> Self {
        Self {
            state: seed,
            spare: None,
        }
    }
    fn uniform(&mut self) -> f64 {
        self.state = splitmix64(self.state);
        // (0, 1]: never 0, so the log below is finite.
        ((self.state >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        if let Some(x) = self.spare.take() {
            return x;
        }
        let (u, v) = (self.uniform(), self.uniform());
        let r = (-2.0 * u.ln()).sqrt();
        let t = 2.0 * std::f64::consts::PI * v;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        let mut s = Scene::complete(
            4,
            2,
            0.4,
            vec![[1.0, 2.0]; 8],
            vec![[5.0, 5.0]; 4],
            Default::default(),
        );
        s.past_valid[5] = false;
        s
    }

    #[test]
    fn zero_noise_is_the_clean_environment_and_noise_is_seeded() {
        let s = vec![scene(); 3];
        assert_eq!(noisy_scenes(&s, 0.0, 1)[1].past, s[1].past);
        let a = noisy_scenes(&s, 0.1, 1);
        assert_eq!(a[2].past, noisy_scenes(&s, 0.1, 1)[2].past);
        assert_ne!(a[2].past, noisy_scenes(&s, 0.1, 2)[2].past);
        // Scenes get different draws.
        assert_ne!(a[0].past, a[1].past);
    }

    #[test]
    fn only_present_observed_points_move_and_the_spread_is_omega() {
        let s = vec![scene(); 2000];
        let n = noisy_scenes(&s, 0.5, 3);
        let mut d = Vec::new();
        for (a, b) in s.iter().zip(&n) {
            assert_eq!(a.future, b.future, "the future is never noised");
            assert_eq!(a.past[5], b.past[5], "a missing point is never noised");
            for (i, (p, q)) in a.past.iter().zip(&b.past).enumerate() {
                if i != 5 {
                    d.push((q[0] - p[0]) as f64);
                    d.push((q[1] - p[1]) as f64);
                }
            }
        }
        let m = d.iter().sum::<f64>() / d.len() as f64;
        let sd = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
        assert!(
            m.abs() < 0.01 && (sd - 0.5).abs() < 0.01,
            "mean {m}, sd {sd}"
        );
    }
}
