//! `cargo xtask device-check`: the same Graph-TERN computations on two devices, compared number
//! by number, with the time of each.
//!
//! A GPU backend is only trusted for a long run once it computes what the CPU computes. Both
//! devices load the same official checkpoint and the same test windows and draw every random
//! number from one host stream ([`HostDraws`]), so the only difference left is the backend's
//! arithmetic:
//!
//! * inference: 20 i.i.d. test trajectories per pedestrian (no DropEdge), and their
//!   minADE/minFDE;
//! * training: `Θ_fe` with DropEdge, guided endpoints, the refinement and both losses, then the
//!   backward pass: the loss terms and the gradients of one weight of each block.
//!
//! Sampling makes discrete choices (the mixture component a uniform draw falls in, DropEdge's
//! `u > keep`, the training loss's outlier cut), so a last-bit difference can flip one draw and
//! move one trajectory far; the check therefore reports, beside the largest difference, the
//! share of values off by more than the tolerance, and passes when that share is small.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burn::prelude::*;
use sswnp_baselines::graph_tern::draws::HostDraws;
use sswnp_baselines::graph_tern::eval::{PackedScenes, min_ade_fde, sample_trajectories};
use sswnp_baselines::graph_tern::{EvalConfig, GraphTern, GraphTernConfig, Protocol};
use sswnp_datasets::eth_ucy::{EthSplit, Part};

use crate::bench::{eth_part, evenly_picked};

/// Flags of `device-check`.
#[derive(clap::Args)]
pub struct DeviceCheck {
    /// The device under test (e.g. wgpu, with xtask built `--features wgpu`).
    #[arg(long)]
    pub device: String,
    /// The reference device.
    #[arg(long, default_value = "flex")]
    pub against: String,
    /// Graph-TERN state dict (the official `eth_best.pth`, or its `.safetensors`).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Test windows of the eth split, drawn evenly.
    #[arg(long, default_value_t = 32)]
    pub windows: usize,
    /// Seed of the host random stream.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Largest allowed difference: metres for trajectories, relative for losses and gradients.
    #[arg(long, default_value_t = 1e-3)]
    pub tolerance: f64,
    /// Largest allowed share of trajectory values beyond the tolerance (flipped draws).
    #[arg(long, default_value_t = 1e-3)]
    pub max_flipped: f64,
    /// Timed repeats per device after one untimed warm-up (shader compilation, caches).
    #[arg(long, default_value_t = 2)]
    pub repeats: usize,
    /// Data directory holding eth_ucy/.
    #[arg(long, env = "SSWNP_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
}

/// What one device computed.
struct Computed {
    name: String,
    trajectories: Vec<f32>,
    min_ade: f64,
    min_fde: f64,
    /// `total`, `r_loss`, `m_loss` of the training pass.
    losses: [f64; 3],
    /// `(weight, gradient)` of one weight per block.
    grads: Vec<(&'static str, Vec<f32>)>,
    infer_s: f64,
    train_s: f64,
}

pub(crate) fn floats<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec()
        .map_err(|e| anyhow::anyhow!("reading a tensor back: {e:?}"))
}

fn scalar(t: Tensor<1>) -> Result<f64> {
    Ok(floats(t)?.first().copied().unwrap_or(f32::NAN) as f64)
}

/// The weights whose gradients are compared: one per block of the network.
fn probed(model: &GraphTern) -> Vec<(&'static str, Tensor<4>)> {
    vec![
        (
            "tp_mrgcns.0.gcn.conv",
            model.tp_mrgcns[0].gcn.conv.weight.val(),
        ),
        ("tpcnns.0.c_conv", model.tpcnns[0].c_conv.weight.val()),
        ("tpcnns.5.t_conv", model.tpcnns[5].t_conv.weight.val()),
        (
            "st_mrgcns.0.tcn_conv",
            model.st_mrgcns[0].tcn_conv.weight.val(),
        ),
        ("trcnns.0.c_conv", model.trcnns[0].c_conv.weight.val()),
        ("trcnns.2.t_conv", model.trcnns[2].t_conv.weight.val()),
    ]
}

fn compute(a: &DeviceCheck, name: &str, scenes: &[sswnp::Scene]) -> Result<Computed> {
    let (name, device) = sswnp_lab::device::resolve(Some(name))?;
    let load = |device: &Device| {
        sswnp_baselines::graph_tern::load_checkpoint(
            GraphTernConfig::new().init(device),
            &a.checkpoint,
        )
        .with_context(|| format!("loading {} on {name}", a.checkpoint.display()))
    };
    let model = load(&device)?;
    let packed = PackedScenes::new(scenes, &device)?;
    let cfg = EvalConfig::new(Protocol::Iid);
    let mut infer_s = Vec::new();
    let mut last = None;
    for i in 0..=a.repeats {
        let start = Instant::now();
        let traj = sample_trajectories(&model, &packed.obs, &cfg, &mut HostDraws::new(a.seed));
        let (ade, fde) = min_ade_fde(traj.refined.clone(), packed.future.clone());
        let out = (floats(traj.refined)?, floats(ade)?, floats(fde)?);
        if i > 0 {
            infer_s.push(start.elapsed().as_secs_f64());
        }
        last = Some(out);
    }
    let (trajectories, ade, fde) = last.context("no inference pass")?;
    let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len().max(1) as f64;

    let ad = device.autodiff();
    let model = load(&ad)?;
    let packed = PackedScenes::new(scenes, &ad)?;
    let mut train_s = Vec::new();
    let mut result = None;
    for i in 0..=a.repeats {
        let start = Instant::now();
        let mut draws = HostDraws::new(a.seed + 1);
        let features = model.control_features(&packed.obs, true, &mut draws);
        let loss = model.loss_from_features(
            features,
            &packed.obs,
            packed.obs.last(),
            packed.future.clone(),
            true,
            &mut draws,
        );
        let g = loss.total.clone().backward();
        let mut grads = Vec::new();
        for (label, w) in probed(&model) {
            let grad = w
                .grad(&g)
                .with_context(|| format!("{label} has no gradient on {name}"))?;
            grads.push((label, floats(grad)?));
        }
        let losses = [
            scalar(loss.total)?,
            scalar(loss.r_loss)?,
            scalar(loss.m_loss)?,
        ];
        if i > 0 {
            train_s.push(start.elapsed().as_secs_f64());
        }
        result = Some((losses, grads));
    }
    let (losses, grads) = result.context("no training pass")?;
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    Ok(Computed {
        name,
        trajectories,
        min_ade: mean(&ade),
        min_fde: mean(&fde),
        losses,
        grads,
        infer_s: median(infer_s),
        train_s: median(train_s),
    })
}

fn max_abs(v: &[f32]) -> f64 {
    v.iter().fold(0f64, |m, &x| m.max((x as f64).abs()))
}

/// Largest absolute difference, and the share of entries differing by more than `tol` (NaN
/// where only one side is NaN counts as a difference).
fn compare(a: &[f32], b: &[f32], tol: f64) -> (f64, f64) {
    let mut worst = 0f64;
    let mut off = 0usize;
    for (&x, &y) in a.iter().zip(b) {
        let d = if x.is_nan() && y.is_nan() {
            0.0
        } else {
            (x as f64 - y as f64).abs()
        };
        let d = if d.is_nan() { f64::INFINITY } else { d };
        worst = worst.max(d);
        if d > tol {
            off += 1;
        }
    }
    (worst, off as f64 / a.len().max(1) as f64)
}

/// Runs `device-check`.
pub fn run(a: DeviceCheck) -> Result<()> {
    let scenes = evenly_picked(
        &eth_part(&a.data_dir, EthSplit::Eth, Part::Test)?,
        a.windows,
    );
    let peds: usize = scenes.iter().map(|s| s.agents).sum();
    let reference = compute(&a, &a.against, &scenes)?;
    let tested = compute(&a, &a.device, &scenes)?;
    println!(
        "== Graph-TERN on {} vs {}: {} eth test windows ({peds} pedestrians), checkpoint {}, \
         host draws seed {}, median of {} timed pass(es) after a warm-up ==",
        tested.name,
        reference.name,
        scenes.len(),
        a.checkpoint.display(),
        a.seed,
        a.repeats
    );
    let mut failures = Vec::new();
    let (worst, flipped) = compare(&reference.trajectories, &tested.trajectories, a.tolerance);
    println!(
        "trajectories [20, 12, {peds}, 2]: max |diff| {worst:.3e} m, {:.4} % of values beyond {:e} m",
        100.0 * flipped,
        a.tolerance
    );
    if flipped > a.max_flipped {
        failures.push(format!(
            "trajectories: {:.4} % of values beyond the tolerance",
            100.0 * flipped
        ));
    }
    println!(
        "minADE/minFDE@20: {} {:.5}/{:.5}, {} {:.5}/{:.5}",
        reference.name,
        reference.min_ade,
        reference.min_fde,
        tested.name,
        tested.min_ade,
        tested.min_fde
    );
    for (i, label) in ["loss total", "r_loss", "m_loss"].iter().enumerate() {
        let (r, t) = (reference.losses[i], tested.losses[i]);
        let rel = (r - t).abs() / r.abs().max(1e-12);
        println!("{label}: {r:.6} vs {t:.6} (relative diff {rel:.2e})");
        if !(rel <= a.tolerance) {
            failures.push(format!("{label}: relative diff {rel:.2e}"));
        }
    }
    for ((label, r), (_, t)) in reference.grads.iter().zip(&tested.grads) {
        let scale = max_abs(r).max(1e-12);
        let (worst, _) = compare(r, t, f64::INFINITY);
        let rel = worst / scale;
        println!("grad {label}: max |diff| / max |grad| = {rel:.2e} (max |grad| {scale:.3e})");
        if !(rel <= a.tolerance) {
            failures.push(format!("grad {label}: relative diff {rel:.2e}"));
        }
    }
    println!(
        "time: inference {:.3} s on {} vs {:.3} s on {} ({:.2}x); training pass (forward + \
         backward) {:.3} s vs {:.3} s ({:.2}x)",
        tested.infer_s,
        tested.name,
        reference.infer_s,
        reference.name,
        reference.infer_s / tested.infer_s,
        tested.train_s,
        reference.train_s,
        reference.train_s / tested.train_s
    );
    if failures.is_empty() {
        println!(
            "device check passed: {} computes what {} computes",
            tested.name, reference.name
        );
        Ok(())
    } else {
        bail!(
            "device check failed ({} vs {}): {}",
            tested.name,
            reference.name,
            failures.join("; ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flipped_draw_counts_as_a_share_and_nan_against_a_number_is_a_difference() {
        let (worst, share) = compare(&[0.0, 1.0, 2.0, 3.0], &[0.0, 1.0005, 7.0, 3.0], 1e-3);
        assert!((worst - 5.0).abs() < 1e-9 && (share - 0.25).abs() < 1e-12);
        let (worst, share) = compare(&[f32::NAN, 1.0], &[f32::NAN, f32::NAN], 1e-3);
        assert!(worst.is_infinite() && (share - 0.5).abs() < 1e-12);
    }
}
