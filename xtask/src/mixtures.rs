//! `cargo xtask graph-tern-mixtures`: how much of each control-point mixture the AAAI test
//! sampler's pruning drops.
//!
//! The sampler draws only from the `M − prune` heaviest of each mixture's `M` components. On
//! eth's test scene that pruning cost the B+SSWNP run far more than the B run
//! (`results/eth/graph-tern-e32-clip100-by-epoch.md`); this prints, per set of weights, the
//! weight the pruned components carry, their spread and their distance from the kept ones.

use std::path::PathBuf;

use anyhow::{Result, bail};
use burn::prelude::*;
use sswnp_baselines::graph_tern::draws::HostDraws;
use sswnp_baselines::graph_tern::eval::PackedScenes;

use crate::device_check::floats;
use crate::views::{load_weights, load_windows};

/// Flags of `graph-tern-mixtures`.
#[derive(clap::Args)]
pub struct MixturesRun {
    #[arg(long, env = "SSWNP_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
    #[arg(long, default_value = "eth")]
    pub split: String,
    /// `train`, `valid` or `test` windows of the split, drawn evenly.
    #[arg(long, default_value = "test")]
    pub part: String,
    /// Windows drawn evenly from the part (default: all of them).
    #[arg(long)]
    pub windows: Option<usize>,
    /// Weights, one row each: run checkpoints (`model-N.bpk`, `best.bpk`) or official
    /// Graph-TERN weights (`.pth`, `.safetensors`).
    #[arg(long, value_delimiter = ',', required = true)]
    pub weights: Vec<PathBuf>,
    /// Components the sampler drops per mixture (the AAAI test's 4).
    #[arg(long, default_value_t = 4)]
    pub prune: usize,
}

/// One mixture (one pedestrian's control point): its components' weights, means and log σ.
struct Mixture<'a> {
    logits: &'a [f32],
    mu: &'a [f32],
    log_sigma: &'a [f32],
}

/// What pruning drops from one mixture.
#[derive(Debug, PartialEq)]
struct Pruned {
    /// Softmax weight of the dropped components, summed.
    mass: f64,
    /// Mean σ (geometric mean of the two axes) of the kept and of the dropped components.
    sigma_kept: f64,
    sigma_dropped: f64,
    /// Mean distance of a dropped component's mean from the kept components' weighted mean.
    distance: f64,
}

/// The `prune` lightest components of `m` (ties broken by index, as a stable sort).
fn pruned(m: &Mixture, prune: usize) -> Pruned {
    let n = m.logits.len();
    let top = m.logits.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let e: Vec<f64> = m.logits.iter().map(|&l| (l as f64 - top).exp()).collect();
    let z: f64 = e.iter().sum();
    let w: Vec<f64> = e.iter().map(|x| x / z).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| w[a].total_cmp(&w[b]));
    let (dropped, kept) = order.split_at(prune.min(n - 1));
    let sigma =
        |c: usize| ((m.log_sigma[2 * c] as f64 + m.log_sigma[2 * c + 1] as f64) / 2.0).exp();
    let mean_sigma = |cs: &[usize]| cs.iter().map(|&c| sigma(c)).sum::<f64>() / cs.len() as f64;
    let kept_w: f64 = kept.iter().map(|&c| w[c]).sum();
    let centre = [0, 1].map(|d| {
        kept.iter()
            .map(|&c| w[c] * m.mu[2 * c + d] as f64)
            .sum::<f64>()
            / kept_w
    });
    let distance = dropped
        .iter()
        .map(|&c| (m.mu[2 * c] as f64 - centre[0]).hypot(m.mu[2 * c + 1] as f64 - centre[1]))
        .sum::<f64>()
        / dropped.len().max(1) as f64;
    Pruned {
        mass: dropped.iter().map(|&c| w[c]).sum(),
        sigma_kept: mean_sigma(kept),
        sigma_dropped: if dropped.is_empty() {
            f64::NAN
        } else {
            mean_sigma(dropped)
        },
        distance,
    }
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

pub fn run(a: &MixturesRun) -> Result<()> {
    let scenes = load_windows(
        &a.data_dir,
        &a.split,
        &a.part,
        a.windows.unwrap_or(usize::MAX),
    )?;
    let Some(first) = scenes.first() else {
        bail!("{} {}: no windows", a.split, a.part);
    };
    let t_obs = first.t_obs;
    let device = Device::flex();
    let packed = PackedScenes::new(&scenes, &device)?;
    println!(
        "graph-tern control-point mixtures, {} {}: {} windows, {} pedestrians; per mixture (pedestrian × control point) what \
         dropping its {} lightest components removes; σ: geometric mean of the two axes; distance: a dropped \
         component's mean from the kept components' weighted mean (units of μ)",
        a.split,
        a.part,
        scenes.len(),
        scenes.iter().map(|s| s.agents).sum::<usize>(),
        a.prune
    );
    println!(
        "{:<48} {:>9} {:>9} {:>9} {:>9} {:>11} {:>13} {:>9}",
        "weights", "mixtures", "mass", "median", "q90", "σ kept", "σ dropped", "distance"
    );
    for path in &a.weights {
        let model = load_weights(path, t_obs, &device)?;
        // No DropEdge, so nothing is drawn.
        let features = model.control_features(&packed.obs, false, &mut HostDraws::new(0));
        let (_, gmm) = model.control_points(features, &packed.obs.layout);
        let [p, k, m] = gmm.logits.dims();
        let (logits, mu, log_sigma) =
            (floats(gmm.logits)?, floats(gmm.mu)?, floats(gmm.log_sigma)?);
        let rows: Vec<Pruned> = (0..p * k)
            .map(|i| {
                pruned(
                    &Mixture {
                        logits: &logits[i * m..(i + 1) * m],
                        mu: &mu[2 * i * m..2 * (i + 1) * m],
                        log_sigma: &log_sigma[2 * i * m..2 * (i + 1) * m],
                    },
                    a.prune,
                )
            })
            .collect();
        let n = rows.len() as f64;
        let mean = |f: &dyn Fn(&Pruned) -> f64| rows.iter().map(f).sum::<f64>() / n;
        let mut mass: Vec<f64> = rows.iter().map(|r| r.mass).collect();
        println!(
            "{:<48} {:>9} {:>9.4} {:>9.4} {:>9.4} {:>11.4} {:>13.4} {:>9.4}",
            path.display().to_string(),
            rows.len(),
            mean(&|r| r.mass),
            quantile(&mut mass, 0.5),
            quantile(&mut mass, 0.9),
            mean(&|r| r.sigma_kept),
            mean(&|r| r.sigma_dropped),
            mean(&|r| r.distance),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four components, weights ∝ e^logit = 1, 2, 3, 4 (sum 10); dropping two removes the
    /// first two: mass 0.3, and the kept ones' weighted mean is (3·3 + 4·(−1)) / 7 on x.
    #[test]
    fn pruning_drops_the_lightest_components_by_hand() {
        let logits = [1f32, 2., 3., 4.].map(f32::ln);
        let mu = [0., 0., 10., 0., 3., 0., -1., 0.];
        let log_sigma = [0., 0., 2f32.ln(), 2f32.ln(), 0., 0., 0., 0.];
        let r = pruned(
            &Mixture {
                logits: &logits,
                mu: &mu,
                log_sigma: &log_sigma,
            },
            2,
        );
        let centre = (3.0 * 3.0 - 4.0) / 7.0;
        assert!((r.mass - 0.3).abs() < 1e-6, "{r:?}");
        assert!((r.sigma_kept - 1.0).abs() < 1e-6, "{r:?}");
        assert!((r.sigma_dropped - 1.5).abs() < 1e-6, "{r:?}");
        let want = ((0.0f64 - centre).abs() + (10.0 - centre)) / 2.0;
        assert!((r.distance - want).abs() < 1e-5, "{r:?}");
        // Nothing pruned: no mass, no dropped σ.
        let none = pruned(
            &Mixture {
                logits: &logits,
                mu: &mu,
                log_sigma: &log_sigma,
            },
            0,
        );
        assert_eq!(none.mass, 0.0);
        assert!(none.sigma_dropped.is_nan());
    }
}
