//! A small reference predictor: a GRU encoder and an MLP decoder with Gaussian samples.
//!
//! It exists to show (and test) the [`sswnp::Predictor`] trait end to end with a real model
//! that trains in seconds: every agent's observed displacements go through a GRU (`Θ_fe`, the
//! final hidden state is the per-agent feature the noise head reads), and an MLP (`Θ_sup`) maps
//! it to a mean and a log standard deviation of each future offset from the last observed
//! point. `L_tp` is the Gaussian negative log-likelihood; samples are `μ + σ·ε`.
//! Agents do not interact: this is a baseline for the framework, not for the benchmarks.

mod model;
mod predictor;

pub use model::{GruFeatures, GruPredictor, GruPredictorConfig};

#[cfg(test)]
mod tests {
    use super::*;
    use burn::prelude::*;
    use sswnp::{Predictor, SceneBatcher, SswnpConfig};

    fn scenes() -> Vec<sswnp::Scene> {
        let walk = |x0: f32, n: usize| {
            sswnp::Scene::complete(
                8,
                12,
                0.4,
                (0..n * 8)
                    .map(|i| [x0 + 0.4 * (i % 8) as f32, (i / 8) as f32])
                    .collect(),
                (0..n * 12)
                    .map(|i| [x0 + 0.4 * (8 + i % 12) as f32, (i / 12) as f32])
                    .collect(),
                sswnp::SceneMeta::default(),
            )
        };
        vec![walk(0.0, 2), walk(1.0, 1)]
    }

    #[test]
    fn batched_views_equal_separate_passes() {
        let device = Device::flex();
        let p = GruPredictorConfig::new().with_hidden(16).init(&device);
        let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
        let noisy = batch
            .observed
            .with_past(batch.observed.past.clone().add_scalar(0.3));
        let (a, b) = p.encode_views(&batch.observed, &noisy).into_pair();
        let (a2, b2) = (p.encode(&batch.observed), p.encode(&noisy));
        for (x, y) in [
            (a.mean, a2.mean),
            (b.mean, b2.mean),
            (a.log_std, a2.log_std),
        ] {
            x.into_data()
                .assert_approx_eq::<f32>(&y.into_data(), burn::tensor::Tolerance::absolute(1e-5));
        }
    }

    #[test]
    fn shapes_and_gradients() {
        let device = Device::flex().autodiff();
        let p = GruPredictorConfig::new().with_hidden(16).init(&device);
        let batch = SceneBatcher::default().batch_scenes(&scenes(), &device);
        let f = p.encode(&batch.observed);
        assert_eq!(p.agent_features(&f).dims(), [2, 2, 16]);
        assert_eq!(p.decode(&f, 5).dims(), [2, 2, 5, 12, 2]);
        let m = SswnpConfig::new(0.1, 0.1).init(p, 8, &device).unwrap();
        let l = m.forward_train(batch);
        let g = l.total.backward();
        let w = m
            .predictor
            .dec2
            .weight
            .val()
            .grad(&g)
            .expect("decoder gradient");
        assert!(w.abs().sum().into_scalar::<f32>() > 0.0);
    }
}
