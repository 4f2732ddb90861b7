//! `cargo xtask graph-tern-views`: Graph-TERN's training loss `L_tp` of the clean and the noisy
//! view of the same windows, with the same weights and the same random draws, term by term.
//!
//! In B+SSWNP's eth training the noisy view's `L_tp` came out below the clean view's in most
//! steps, which a view that only adds error to the input should not do. Inside one training
//! step the two views also draw different DropEdge masks and guided samples, so a step's two
//! values differ by chance as well; here both views take their random numbers from one host
//! stream restarted at the same seed ([`HostDraws`]), so the input is the only difference
//! left, and the `ω = 0` row must show none at all (a check of the comparison itself).
//!
//! Per window and repeat the training-mode loss (DropEdge, guided endpoints, outlier cut) is
//! split into `r_loss` (the control-point GMM NLL) and `m_loss` (the refinement's MSE), the
//! noisy view anchored at the clean last position ([`DecoderAnchor::Clean`], the default).
//!
//! [`DecoderAnchor::Clean`]: sswnp_baselines::graph_tern::DecoderAnchor

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use burn::prelude::*;
use sswnp_baselines::common::draws::Draws;
use sswnp_baselines::graph_tern::draws::HostDraws;
use sswnp_baselines::graph_tern::eval::PackedScenes;
use sswnp_baselines::graph_tern::{GraphTern, GraphTernConfig, PackedObs};
use sswnp_datasets::eth_ucy::{EthSplit, Part};

use crate::bench::{eth_part, evenly_picked};
use crate::device_check::floats;

/// Flags of `graph-tern-views`.
#[derive(clap::Args)]
pub struct ViewsRun {
    #[arg(long, env = "SSWNP_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
    #[arg(long, default_value = "eth")]
    pub split: String,
    /// `train`, `valid` or `test` windows of the split, drawn evenly.
    #[arg(long, default_value = "train")]
    pub part: String,
    #[arg(long, default_value_t = 256)]
    pub windows: usize,
    /// Weights: a run's checkpoint (`model-N.bpk`, `best.bpk`; B or B+SSWNP) or official
    /// Graph-TERN weights (`.pth`, `.safetensors`); the seeded initialisation when absent.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Noise scales ω (m) to compare with the clean view; 0 is the check that the comparison
    /// itself adds no difference.
    #[arg(long, value_delimiter = ',', default_value = "0,0.01,0.1")]
    pub omega: Vec<f64>,
    /// Draws of the noise and of the model's random numbers per window.
    #[arg(long, default_value_t = 4)]
    pub repeats: usize,
    /// Windows per forward pass (memory).
    #[arg(long, default_value_t = 64)]
    pub batch_windows: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Windows listed whose L_tp moves most between the views.
    #[arg(long, default_value_t = 5)]
    pub top: usize,
}

/// Loads `path` into a default Graph-TERN: official weights by extension, else a checkpoint
/// of this project's training (the wrapped module, with or without the noise head).
pub(crate) fn load_weights(
    path: &std::path::Path,
    t_obs: usize,
    device: &Device,
) -> Result<GraphTern> {
    let fresh = || GraphTernConfig::new().init(device);
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if ext == "pth" || ext == "safetensors" {
        return sswnp_baselines::graph_tern::load_checkpoint(fresh(), path)
            .with_context(|| format!("loading {}", path.display()));
    }
    let with_head = sswnp::SswnpConfig::new(0.0, 0.0).init(fresh(), t_obs, device)?;
    match sswnp::train::load_module_checked(with_head, path) {
        Ok(m) => Ok(m.predictor),
        Err(_) => {
            let plain = sswnp::SswnpConfig::baseline().init(fresh(), t_obs, device)?;
            Ok(sswnp::train::load_module_checked(plain, path)?.predictor)
        }
    }
}

/// `[total, r_loss, m_loss]` per window (packed order) of one view.
fn window_terms(
    model: &GraphTern,
    obs: &PackedObs,
    anchor: Tensor<2>,
    future: Tensor<3>,
    seed: u64,
) -> Result<Vec<[f64; 3]>> {
    let mut draws = HostDraws::new(seed);
    let features = model.control_features(obs, true, &mut draws);
    let l = model.loss_from_features(features, obs, anchor, future, true, &mut draws);
    let per_window = floats(l.per_window)?;
    let r = floats(l.r_per_window)?;
    Ok(per_window
        .iter()
        .zip(&r)
        .map(|(&t, &r)| [t as f64, r as f64, (t - r) as f64])
        .collect())
}

/// Pedestrians with at least one observed step of exactly zero displacement.
fn still_pedestrians(s: &sswnp::Scene) -> usize {
    s.past
        .chunks(s.t_obs.max(1))
        .filter(|track| track.windows(2).any(|p| p[0] == p[1]))
        .count()
}

/// Pedestrians whose observed positions are all the same point.
fn standing_pedestrians(s: &sswnp::Scene) -> usize {
    s.past
        .chunks(s.t_obs.max(1))
        .filter(|track| track.windows(2).all(|p| p[0] == p[1]))
        .count()
}

/// Paired differences noisy − clean of one term.
#[derive(Default)]
struct Paired {
    clean: Vec<f64>,
    noisy: Vec<f64>,
}

impl Paired {
    fn push(&mut self, clean: f64, noisy: f64) {
        if clean.is_finite() && noisy.is_finite() {
            self.clean.push(clean);
            self.noisy.push(noisy);
        }
    }

    fn line(&self, label: &str) -> String {
        let n = self.clean.len().max(1) as f64;
        let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
        let d: Vec<f64> = self
            .noisy
            .iter()
            .zip(&self.clean)
            .map(|(a, b)| a - b)
            .collect();
        let md = mean(&d);
        let sd = (d.iter().map(|x| (x - md).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        let lower = d.iter().filter(|&&x| x < 0.0).count();
        let mut sorted = d.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
        let equal = d.iter().filter(|&&x| x == 0.0).count();
        format!(
            "{label:>7}: clean {:>9.4}  noisy {:>9.4}  diff {:>+9.4} ± {:.4} (s.e.), median {:>+8.4}  noisy lower in {lower}/{} ({equal} equal)",
            mean(&self.clean),
            mean(&self.noisy),
            md,
            sd / n.sqrt(),
            median,
            self.clean.len()
        )
    }
}

/// The three terms of every window and repeat, clean and noisy, and per window the mean over
/// repeats of `L_tp(noisy) − L_tp(clean)`.
fn compare_views(
    model: &GraphTern,
    scenes: &[sswnp::Scene],
    omega: f64,
    repeats: usize,
    batch_windows: usize,
    seed: u64,
    device: &Device,
) -> Result<([Paired; 3], Vec<f64>)> {
    let mut terms: [Paired; 3] = Default::default();
    let mut by_window = vec![0f64; scenes.len()];
    for (b, chunk) in scenes.chunks(batch_windows).enumerate() {
        let first = b * batch_windows;
        let packed = PackedScenes::new(chunk, device)?;
        let [p, t, _] = packed.obs.abs.dims();
        for r in 0..repeats {
            let seed = seed ^ ((b as u64) << 32 | r as u64).wrapping_mul(0x9E37_79B9);
            let phi = HostDraws::new(seed ^ 0x5EED).normal([p, t, 2], device);
            let noisy = PackedObs::new(
                packed.obs.abs.clone() + phi.mul_scalar(omega),
                packed.obs.layout.clone(),
            );
            let anchor = packed.obs.last();
            let c = window_terms(
                model,
                &packed.obs,
                anchor.clone(),
                packed.future.clone(),
                seed,
            )?;
            let n = window_terms(model, &noisy, anchor, packed.future.clone(), seed)?;
            for ((c, n), &w) in c.iter().zip(&n).zip(packed.obs.layout.order()) {
                for i in 0..3 {
                    terms[i].push(c[i], n[i]);
                }
                by_window[first + w] += (n[0] - c[0]) / repeats as f64;
            }
        }
    }
    Ok((terms, by_window))
}

/// `windows` windows drawn evenly from `part` (train, valid, test) of an ETH-UCY split.
pub(crate) fn load_windows(
    data_dir: &std::path::Path,
    split_name: &str,
    part_name: &str,
    windows: usize,
) -> Result<Vec<sswnp::Scene>> {
    let split = EthSplit::from_name(split_name).context("unknown split")?;
    let part = match part_name {
        "train" => Part::Train,
        "valid" | "val" => Part::Val,
        "test" => Part::Test,
        other => bail!("--part {other}: expected train, valid or test"),
    };
    Ok(evenly_picked(&eth_part(data_dir, split, part)?, windows))
}

pub fn run(a: &ViewsRun) -> Result<()> {
    if a.batch_windows == 0 || a.repeats == 0 {
        bail!("--batch-windows and --repeats must be > 0");
    }
    if let Some(w) = a.omega.iter().find(|w| !w.is_finite() || **w < 0.0) {
        bail!("--omega {w}: must be a finite value ≥ 0");
    }
    let scenes = load_windows(&a.data_dir, &a.split, &a.part, a.windows)?;
    let t_obs = scenes.first().context("no windows")?.t_obs;
    let device = Device::flex();
    device.seed(a.seed);
    let model = match &a.weights {
        Some(p) => load_weights(p, t_obs, &device)?,
        None => GraphTernConfig::new().init(&device),
    };
    println!(
        "graph-tern training-mode L_tp per window, clean vs noisy view (anchor: clean last \
         position), same host draws for both: {} {}, {} windows ({} pedestrians), weights {}, {} \
         repeat(s), seed {}",
        a.split,
        a.part,
        scenes.len(),
        scenes.iter().map(|s| s.agents).sum::<usize>(),
        a.weights
            .as_ref()
            .map_or("seeded initialisation".into(), |p| p.display().to_string()),
        a.repeats,
        a.seed
    );
    for &omega in &a.omega {
        let (terms, by_window) = compare_views(
            &model,
            &scenes,
            omega,
            a.repeats,
            a.batch_windows,
            a.seed,
            &device,
        )?;
        println!("ω = {omega} m (per window, over windows × repeats):");
        for (i, label) in ["L_tp", "r_loss", "m_loss"].iter().enumerate() {
            println!("  {}", terms[i].line(label));
        }
        // A window whose loss is non-finite in some repeat (skipped in training, as the
        // original skips it) has no difference to rank.
        let mut order: Vec<usize> = (0..scenes.len())
            .filter(|&w| by_window[w].is_finite())
            .collect();
        order.sort_by(|&x, &y| by_window[y].abs().total_cmp(&by_window[x].abs()));
        let total: f64 = order.iter().map(|&w| by_window[w]).sum();
        println!(
            "  the windows that move most (L_tp noisy − clean, mean over repeats; the {} finite \
             windows sum to {total:+.3}, {} non-finite in some repeat):",
            order.len(),
            scenes.len() - order.len()
        );
        for &w in order.iter().take(a.top) {
            let s = &scenes[w];
            println!(
                "    {:+9.4}  window {w:>4} ({} frame {}), {} pedestrians: {} standing (every \
                 observed displacement exactly 0), {} with some zero step",
                by_window[w],
                s.meta.source,
                s.meta.start_frame,
                s.agents,
                standing_pedestrians(s),
                still_pedestrians(s)
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walkers(n: usize) -> Vec<sswnp::Scene> {
        (0..n)
            .map(|w| {
                let agents = 2 + w % 3;
                let track = |a: usize, t: usize| {
                    let (a, t, w) = (a as f32, t as f32, w as f32);
                    [0.4 * t + a + 0.1 * w, 0.3 * a * t - w]
                };
                let past = (0..agents)
                    .flat_map(|a| (0..8).map(move |t| track(a, t)))
                    .collect();
                let future = (0..agents)
                    .flat_map(|a| (8..20).map(move |t| track(a, t)))
                    .collect();
                sswnp::Scene::complete(8, 12, 0.4, past, future, Default::default())
            })
            .collect()
    }

    #[test]
    fn without_noise_the_two_views_agree_exactly_and_with_noise_they_differ() {
        let device = Device::flex();
        device.seed(3);
        let model = GraphTernConfig::new().init(&device);
        let scenes = walkers(5);
        let (same, by_window) = compare_views(&model, &scenes, 0.0, 2, 2, 7, &device).unwrap();
        assert_eq!(same[0].clean.len(), 10, "5 windows × 2 repeats");
        assert_eq!(same[0].clean, same[0].noisy);
        assert!(by_window.iter().all(|&d| d == 0.0));
        let (moved, _) = compare_views(&model, &scenes, 0.1, 2, 2, 7, &device).unwrap();
        assert_eq!(
            moved[0].clean, same[0].clean,
            "the clean view does not depend on ω"
        );
        assert!(
            moved[0]
                .clean
                .iter()
                .zip(&moved[0].noisy)
                .all(|(c, n)| c != n)
        );
    }

    #[test]
    fn a_pedestrian_with_one_repeated_point_counts_as_still() {
        let mut s = walkers(1).remove(0);
        assert_eq!(still_pedestrians(&s), 0);
        s.past[3] = s.past[2];
        assert_eq!(still_pedestrians(&s), 1);
        assert_eq!(standing_pedestrians(&s), 0);
        for t in 1..8 {
            s.past[8 + t] = s.past[8];
        }
        assert_eq!((still_pedestrians(&s), standing_pedestrians(&s)), (2, 1));
    }
}
