//! `cargo xtask bench`: criterion benches (train-step time) plus a peak-memory probe, with the
//! B+SSWNP / B ratios computed from one run.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use burn::optim::AdamConfig;
use burn::train::TrainStep;
use sswnp::{SceneBatcher, SswnpConfig};
use sswnp_baselines::gru::GruPredictorConfig;
use sswnp_datasets::synthetic::{SyntheticConfig, generate};
use sswnp_lab::datasource::evenly_spaced;

/// Criterion benches run by `cargo xtask bench`: (package, bench target).
const BENCHES: &[(&str, &str)] = &[("sswnp-baselines", "train_step")];

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask sits in the workspace")
        .to_path_buf()
}

/// Mean time in ns of one criterion benchmark id, from its `new/estimates.json`.
fn criterion_mean(root: &Path, group: &str, id: &str) -> Option<f64> {
    let p = root
        .join("target/criterion")
        .join(group)
        .join(id.replace('/', "_"))
        .join("new/estimates.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()?;
    v["mean"]["point_estimate"].as_f64()
}

/// Runs the benches and prints the table.
pub fn run(filter: Option<&str>, quick: bool) -> Result<()> {
    let root = workspace_root();
    for (pkg, bench) in BENCHES {
        // The dev profile already optimises every dependency: benching with it reuses the test
        // build instead of compiling Burn a second time in release.
        let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        cmd.current_dir(&root).args([
            "bench",
            "--profile",
            "dev",
            "-p",
            pkg,
            "--bench",
            bench,
            "--",
        ]);
        if let Some(f) = filter {
            cmd.arg(f);
        }
        if quick {
            cmd.arg("--quick");
        }
        let st = cmd.status().context("running cargo bench")?;
        if !st.success() {
            bail!("cargo bench -p {pkg} --bench {bench} failed");
        }
    }
    println!(
        "\n== train step, reference GRU predictor, 32 synthetic scenes (<=4 agents) per batch =="
    );
    println!(
        "{:<10} {:>12} {:>14} {:>8}",
        "backend", "B (ms)", "B+SSWNP (ms)", "ratio"
    );
    let mut fastest: Option<(String, f64)> = None;
    for backend in ["flex", "ndarray"] {
        let b = criterion_mean(&root, "train_step", &format!("gru/{backend}/B"));
        let s = criterion_mean(&root, "train_step", &format!("gru/{backend}/B+SSWNP"));
        if let (Some(b), Some(s)) = (b, s) {
            println!(
                "{backend:<10} {:>12.3} {:>14.3} {:>7.2}x",
                b / 1e6,
                s / 1e6,
                s / b
            );
            if fastest.as_ref().is_none_or(|(_, t)| b < *t) {
                fastest = Some((backend.to_string(), b));
            }
        }
    }
    if let Some((name, _)) = fastest {
        println!("fastest CPU backend for B: {name}");
    }
    println!("\n== peak memory (VmHWM of a fresh process running 30 train steps) ==");
    println!(
        "{:<10} {:<9} {:>14} {:>14} {:>12}",
        "backend", "model", "before (MiB)", "peak (MiB)", "ms/step"
    );
    let exe = std::env::current_exe()?;
    for backend in ["flex", "ndarray"] {
        for variant in ["B", "B+SSWNP"] {
            let out = Command::new(&exe)
                .args(["bench-memory", "--backend", backend, "--variant", variant])
                .output()?;
            if !out.status.success() {
                bail!(
                    "memory probe failed: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            print!("{}", String::from_utf8_lossy(&out.stdout));
        }
    }
    Ok(())
}

fn vm_hwm_mib() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

/// The hidden `bench-memory` probe: one configuration in a fresh process.
pub fn memory_probe(backend: &str, variant: &str) -> Result<()> {
    let (_, device) = sswnp_lab::device::resolve(Some(backend))?;
    let ad = device.autodiff();
    ad.seed(0);
    let scenes = generate(&SyntheticConfig {
        scenes: 32,
        max_agents: 4,
        ..Default::default()
    });
    let batch = SceneBatcher::default().batch_scenes(&scenes, &ad);
    let cfg = if variant == "B" {
        SswnpConfig::baseline()
    } else {
        SswnpConfig::new(0.05, 0.1)
    };
    let mut model = cfg.init(GruPredictorConfig::new().init(&ad), 8, &ad)?;
    let mut opt = AdamConfig::new().init();
    let before = vm_hwm_mib();
    let mut t = std::time::Duration::ZERO;
    for i in 0..30 {
        let start = std::time::Instant::now();
        let out = TrainStep::step(&model, batch.clone());
        model = opt.step(1e-3, model.clone(), out.grads);
        let _ = out.item.clean.into_scalar::<f32>();
        if i >= 5 {
            t += start.elapsed();
        }
    }
    println!(
        "{backend:<10} {variant:<9} {before:>14.1} {:>14.1} {:>12.3}",
        vm_hwm_mib(),
        t.as_secs_f64() * 1e3 / 25.0
    );
    Ok(())
}

/// The items at [`evenly_spaced`] indices: `n` of `all` drawn evenly (all when `n >= len`).
pub fn evenly_picked<T: Clone>(all: &[T], n: usize) -> Vec<T> {
    evenly_spaced(all.len(), n)
        .into_iter()
        .map(|i| all[i].clone())
        .collect()
}

/// Every window of `part` of an ETH-UCY split, the error naming split, part and directory.
pub fn eth_part(
    data_dir: &Path,
    split: sswnp_datasets::eth_ucy::EthSplit,
    part: sswnp_datasets::eth_ucy::Part,
) -> Result<Vec<sswnp::Scene>> {
    let cfg = sswnp_datasets::eth_ucy::EthUcyConfig::default();
    Ok(
        sswnp_datasets::eth_ucy::load_part(data_dir, split, part, &cfg)
            .with_context(|| {
                format!(
                    "{} {} windows under {}",
                    split.name(),
                    part.name(),
                    data_dir.display()
                )
            })?
            .scenes,
    )
}

/// What one Graph-TERN probe process measured (one JSON line on stdout).
#[derive(serde::Serialize, serde::Deserialize, Debug)]
pub struct GraphTernProbe {
    /// `B` or `B+SSWNP`.
    pub variant: String,
    /// Windows per step (one original accumulation group).
    pub windows: usize,
    /// Backward passes per step (the windows in that many consecutive groups, gradients summed).
    #[serde(default = "one")]
    pub passes: usize,
    /// Pedestrians in those windows.
    pub pedestrians: usize,
    /// Largest window.
    pub max_per_window: usize,
    /// Windows of the whole training part the windows were drawn from.
    pub train_windows: usize,
    /// Pedestrians of the whole training part.
    pub train_pedestrians: usize,
    /// Timed steps (after the warm-up), wall ms each.
    pub step_ms: Vec<f64>,
    /// The same steps' CPU time of this process (user + system, all threads), ms each: less
    /// sensitive than the wall time to other processes sharing the cores.
    #[serde(default)]
    pub step_cpu_ms: Vec<f64>,
    /// VmHWM before the first step (MiB).
    pub rss_before_mib: f64,
    /// VmHWM after the last step (MiB).
    pub rss_peak_mib: f64,
    /// Whether each pass's two halves were back-propagated at the same time.
    #[serde(default)]
    pub concurrent_halves: bool,
    /// How the windows were dealt to the passes: `shuffled` (a seeded permutation, as training's
    /// shuffled batches) or `consecutive` (the evenly drawn order, before session 20).
    #[serde(default = "consecutive")]
    pub order: String,
    /// Mean number of distinct window sizes per pass: the packed layout runs its graph ops once
    /// per size, so this is what makes a pass of few windows cost more or less.
    #[serde(default)]
    pub size_groups: f64,
}

impl GraphTernProbe {
    /// Adds another process's timed steps of the same configuration (a later round); the peak
    /// is the larger of the two processes'.
    fn pool(&mut self, other: GraphTernProbe) {
        self.step_ms.extend(other.step_ms);
        self.step_cpu_ms.extend(other.step_cpu_ms);
        self.rss_before_mib = self.rss_before_mib.max(other.rss_before_mib);
        self.rss_peak_mib = self.rss_peak_mib.max(other.rss_peak_mib);
    }
}

fn one() -> usize {
    1
}

fn consecutive() -> String {
    "consecutive".into()
}

/// How `bench-graph-tern` deals its windows to the passes of a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PassOrder {
    /// A seeded random permutation first: each pass holds windows from all over the part, as a
    /// shuffled training batch does.
    Shuffled,
    /// The evenly drawn order: neighbouring windows (similar sizes) share a pass.
    Consecutive,
}

impl PassOrder {
    fn name(self) -> &'static str {
        match self {
            Self::Shuffled => "shuffled",
            Self::Consecutive => "consecutive",
        }
    }
}

/// Mean over `chunks` of the number of distinct values in each.
fn mean_distinct(chunks: &[Vec<usize>]) -> f64 {
    let distinct = |c: &Vec<usize>| {
        let mut c = c.clone();
        c.sort_unstable();
        c.dedup();
        c.len()
    };
    chunks.iter().map(distinct).sum::<usize>() as f64 / chunks.len().max(1) as f64
}

/// The hidden `bench-graph-tern` probe: Graph-TERN's training step (augment, forward, backward,
/// SGD step) on `windows` windows drawn evenly over the eth split's training part, as `passes`
/// packed batches of consecutive windows whose gradients are summed before the one SGD step
/// (what `grad_accumulation` does in training), in a fresh process so that VmHWM is this
/// configuration's peak. `order` says which windows share a pass.
#[allow(clippy::too_many_arguments)]
pub fn graph_tern_probe(
    data_dir: &Path,
    variant: &str,
    windows: usize,
    warmup: usize,
    steps: usize,
    passes: usize,
    order: PassOrder,
    concurrent_halves: bool,
    device: Option<&str>,
) -> Result<()> {
    use burn::optim::GradientsAccumulator;
    use burn::optim::SgdConfig;
    use sswnp_baselines::graph_tern::GraphTernConfig;
    use sswnp_datasets::eth_ucy::{EthSplit, Part};
    let all = eth_part(data_dir, EthSplit::Eth, Part::Train)?;
    let mut picked = evenly_picked(&all, windows);
    if order == PassOrder::Shuffled {
        picked = sswnp::rng::permutation(picked.len(), 0)
            .into_iter()
            .map(|i| picked[i].clone())
            .collect();
    }
    let (_, device) = sswnp_lab::device::resolve(device)?;
    let ad = device.autodiff();
    ad.seed(0);
    if passes == 0 || passes > picked.len() {
        bail!(
            "--passes {passes}: expected 1 to {} (the windows)",
            picked.len()
        );
    }
    let per_pass = picked.len().div_ceil(passes);
    let sizes: Vec<Vec<usize>> = picked
        .chunks(per_pass)
        .map(|c| c.iter().map(|s| s.agents).collect())
        .collect();
    let batches: Vec<_> = picked
        .chunks(per_pass)
        .map(|c| SceneBatcher::default().batch_scenes(c, &ad))
        .collect();
    // The paper's ETH ω/λ.
    let cfg = match variant {
        "B" => SswnpConfig::baseline(),
        "B+SSWNP" => SswnpConfig::new(0.01, 0.1),
        other => bail!("unknown variant {other} (B, B+SSWNP)"),
    };
    let mut model = cfg
        .init(GraphTernConfig::new().init(&ad), 8, &ad)?
        .with_concurrent_halves(concurrent_halves);
    let mut opt = SgdConfig::new().init();
    let before = vm_hwm_mib();
    let mut step_ms = Vec::new();
    let mut step_cpu_ms = Vec::new();
    for i in 0..warmup + steps {
        let start = std::time::Instant::now();
        let cpu0 = cpu_ms();
        // The training loop's own step (one backward pass per view where the model allows),
        // once per group; the loss value read forces the lazy backend to finish each pass.
        let mut acc = GradientsAccumulator::new();
        for batch in &batches {
            let out = TrainStep::step(&model, batch.clone());
            let _ = out.item.clean.into_scalar::<f32>();
            acc.accumulate(&model, out.grads);
        }
        model = opt.step(1e-4, model.clone(), acc.grads());
        if i >= warmup {
            step_ms.push(start.elapsed().as_secs_f64() * 1e3);
            step_cpu_ms.push(cpu_ms() - cpu0);
        }
    }
    let probe = GraphTernProbe {
        variant: variant.into(),
        windows: picked.len(),
        passes: batches.len(),
        pedestrians: picked.iter().map(|s| s.agents).sum(),
        max_per_window: picked.iter().map(|s| s.agents).max().unwrap_or(0),
        train_windows: all.len(),
        train_pedestrians: all.iter().map(|s| s.agents).sum(),
        step_ms,
        step_cpu_ms,
        rss_before_mib: before,
        rss_peak_mib: vm_hwm_mib(),
        order: order.name().into(),
        size_groups: mean_distinct(&sizes),
        concurrent_halves,
    };
    println!("{}", serde_json::to_string(&probe)?);
    Ok(())
}

/// CPU time of this process so far (user + system), ms, from `/proc/self/stat` (NaN elsewhere).
fn cpu_ms() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which may hold spaces) start after the last ')'.
    let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name and state.
    match (f.get(11), f.get(12)) {
        (Some(u), Some(st)) => {
            let ticks =
                u.parse::<f64>().unwrap_or(f64::NAN) + st.parse::<f64>().unwrap_or(f64::NAN);
            ticks * 10.0 // USER_HZ is 100 on Linux
        }
        _ => f64::NAN,
    }
}

pub(crate) fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// One fresh `bench-graph-tern` process: one variant, `passes` passes per step.
#[allow(clippy::too_many_arguments)]
fn probe_process(
    data_dir: &Path,
    device_name: &str,
    variant: &str,
    windows: usize,
    passes: usize,
    order: PassOrder,
    concurrent_halves: bool,
    warmup: usize,
    steps: usize,
) -> Result<GraphTernProbe> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(["bench-graph-tern", "--variant", variant]);
    if concurrent_halves {
        cmd.arg("--concurrent-halves");
    }
    let out = cmd
        .args(["--device", device_name])
        .args(["--windows", &windows.to_string()])
        .args(["--passes", &passes.to_string()])
        .args(["--order", order.name()])
        .args([
            "--warmup",
            &warmup.to_string(),
            "--steps",
            &steps.to_string(),
        ])
        .arg("--data-dir")
        .arg(data_dir)
        .output()?;
    if !out.status.success() {
        bail!(
            "graph-tern probe failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let line = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(line.trim())
        .with_context(|| format!("reading the probe's output {line:?}"))
}

/// The variants' order in round `round`: B first in even rounds, B+SSWNP first in odd ones, so
/// that a drift of the machine's speed over the rounds (ABBA) does not bias their ratio.
fn round_order(round: usize) -> [&'static str; 2] {
    if round % 2 == 0 {
        ["B", "B+SSWNP"]
    } else {
        ["B+SSWNP", "B"]
    }
}

/// Runs the Graph-TERN probe for B and B+SSWNP (fresh processes, `rounds` of each, alternating
/// which goes first) and prints the table: each row pools its variant's timed steps of all
/// rounds; the B+SSWNP / B ratio of each round (its two processes back to back) is listed too.
#[allow(clippy::too_many_arguments)]
pub fn run_graph_tern(
    data_dir: &Path,
    windows: usize,
    warmup: usize,
    steps: usize,
    rounds: usize,
    passes: &[usize],
    order: PassOrder,
    concurrent_halves: bool,
    device: Option<&str>,
) -> Result<()> {
    if passes.is_empty() {
        bail!("--graph-tern-passes: give at least one pass count");
    }
    if rounds == 0 {
        bail!("--graph-tern-rounds: expected at least 1");
    }
    let (device_name, _) = sswnp_lab::device::resolve(device)?;
    let mut rows: Vec<GraphTernProbe> = Vec::new();
    let mut round_ratios: Vec<(usize, Vec<f64>)> = Vec::new();
    for &n in passes {
        let mut ratios = Vec::new();
        for round in 0..rounds {
            let mut ms = [f64::NAN; 2];
            for variant in round_order(round) {
                let p = probe_process(
                    data_dir,
                    &device_name,
                    variant,
                    windows,
                    n,
                    order,
                    concurrent_halves,
                    warmup,
                    steps,
                )?;
                ms[usize::from(variant != "B")] = median(&p.step_ms);
                match rows
                    .iter_mut()
                    .find(|r| r.variant == p.variant && r.passes == p.passes)
                {
                    Some(row) => row.pool(p),
                    None => rows.push(p),
                }
            }
            ratios.push(ms[1] / ms[0]);
        }
        round_ratios.push((n, ratios));
    }
    let p0 = &rows[0];
    println!(
        "\n== Graph-TERN train step (augment, forward, backward, SGD), eth training part: {} windows \
         drawn evenly of {}, {} pedestrians (max {} per window), packed in `passes` batches of \
         {} windows, gradients summed{}, one SGD step; median of {} \
         step(s) after {} warm-up in each of {} fresh process(es) per variant; device {}, {} CPU \
         thread(s) available; figures under the machine's load ==",
        p0.windows,
        p0.train_windows,
        p0.pedestrians,
        p0.max_per_window,
        match order {
            PassOrder::Shuffled => "shuffled (seeded permutation, as training's batches)",
            PassOrder::Consecutive => "consecutive",
        },
        if concurrent_halves {
            " (each pass's two halves back-propagated at once)"
        } else {
            ""
        },
        steps,
        warmup,
        rounds,
        device_name,
        std::thread::available_parallelism().map_or(1, |n| n.get()),
    );
    println!(
        "{:<9} {:>6} {:>11} {:>9} {:>12} {:>8} {:>10} {:>9} {:>7} {:>15} {:>14}",
        "variant",
        "passes",
        "sizes/pass",
        "step (s)",
        "CPU s/step",
        "ms/ped",
        "windows/s",
        "peak MiB",
        "vs B",
        "eth epoch (min)",
        "512 epochs (h)"
    );
    for p in &rows {
        let b_ms = rows
            .iter()
            .find(|b| b.variant == "B" && b.passes == p.passes)
            .map_or(f64::NAN, |b| median(&b.step_ms));
        let ms = median(&p.step_ms);
        let per_ped = ms / p.pedestrians.max(1) as f64;
        // One epoch: every training pedestrian once at this per-pedestrian cost (validation not
        // included).
        let epoch_s = per_ped * p.train_pedestrians as f64 / 1e3;
        println!(
            "{:<9} {:>6} {:>11.1} {:>9.2} {:>12.2} {:>8.2} {:>10.2} {:>9.0} {:>6.2}x {:>15.1} {:>14.1}",
            p.variant,
            p.passes,
            p.size_groups,
            ms / 1e3,
            median(&p.step_cpu_ms) / 1e3,
            per_ped,
            p.windows as f64 / (ms / 1e3),
            p.rss_peak_mib,
            ms / b_ms,
            epoch_s / 60.0,
            epoch_s * 512.0 / 3600.0,
        );
    }
    println!(
        "(ms/ped, windows/s and the estimates use the wall time; CPU s/step is user + system time \
         of all threads. Epoch estimate: ms/ped × the training part's {} pedestrians in {} \
         windows, training steps only, no validation; vs B: against B with as many passes; \
         sizes/pass: distinct window sizes in a pass, the packed layout's groups)",
        p0.train_pedestrians, p0.train_windows
    );
    for (n, ratios) in &round_ratios {
        let listed: Vec<String> = ratios.iter().map(|r| format!("{r:.3}")).collect();
        println!(
            "B+SSWNP / B, {n} pass(es), per round (each round's two processes back to back, \
             alternating which runs first): {}; median {:.3}",
            listed.join(", "),
            median(ratios)
        );
    }
    println!("(split estimates: {} pass(es) per step)", passes[0]);
    print_split_estimates(data_dir, &rows[..2])?;
    Ok(())
}

/// Every ETH-UCY split's epoch and schedule at the measured per-pedestrian cost: the original's
/// 512 epochs and the 32 that early stopping needs on ETH (Graph-TERN's maintainer).
fn print_split_estimates(data_dir: &Path, rows: &[GraphTernProbe]) -> Result<()> {
    use sswnp_datasets::eth_ucy::{EthSplit, EthUcyConfig, Part, load_part};
    println!(
        "\nEstimated per split at these ms/ped (the training part's pedestrians; splits with larger \
         windows cost somewhat more per pedestrian):"
    );
    println!(
        "{:<7} {:>11} {:>14} {:>14} {:>18} {:>18}",
        "split",
        "train peds",
        "B epoch (min)",
        "S epoch (min)",
        "B + S 32 ep. (h)",
        "B + S 512 ep. (h)"
    );
    let per_ped: Vec<f64> = rows
        .iter()
        .map(|p| median(&p.step_ms) / p.pedestrians.max(1) as f64)
        .collect();
    for split in EthSplit::ALL {
        let part = load_part(data_dir, split, Part::Train, &EthUcyConfig::default()).with_context(
            || {
                format!(
                    "{} training windows under {}",
                    split.name(),
                    data_dir.display()
                )
            },
        )?;
        let peds: usize = part.scenes.iter().map(|s| s.agents).sum();
        let min: Vec<f64> = per_ped.iter().map(|ms| ms * peds as f64 / 6e4).collect();
        let both: f64 = min.iter().sum();
        println!(
            "{:<7} {:>11} {:>14.1} {:>14.1} {:>18.1} {:>18.1}",
            split.name(),
            peds,
            min[0],
            min.get(1).copied().unwrap_or(f64::NAN),
            both * 32.0 / 60.0,
            both * 512.0 / 60.0
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A warm-up round of every variant, then `rounds` timed ones, the first variant
    /// alternating (variant 0 first in the first timed round); one time per variant and round.
    #[test]
    fn alternating_rounds_order_and_counts() {
        let mut calls = Vec::new();
        let secs = alternating_rounds(2, 3, |i| {
            calls.push(i);
            Ok(())
        })
        .unwrap();
        assert_eq!(calls, [1, 0, 0, 1, 1, 0, 0, 1]);
        assert_eq!(secs.iter().map(Vec::len).collect::<Vec<_>>(), [3, 3]);
        let one = alternating_rounds(1, 2, |_| Ok(())).unwrap();
        assert_eq!(one[0].len(), 2);
        assert!(
            alternating_rounds(2, 1, |i| if i == 0 { anyhow::bail!("x") } else { Ok(()) }).is_err()
        );
    }

    /// An `.npy` file (read back with npyz, as numpy's `np.load` reads it) of `<f4` values
    /// `[scene, step, agent, xy]`, NaN where a point is missing or the agent slot is empty.
    #[test]
    fn autobots_npy_layout() {
        let mut s = sswnp::Scene::complete(
            2,
            1,
            0.4,
            vec![[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]],
            vec![[9.0, 10.0], [11.0, 12.0]],
            Default::default(),
        );
        s.past_valid[2] = false; // agent 1, step 0
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.npy");
        write_autobots_npy(&path, &[s], 3).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..6], b"\x93NUMPY");
        let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
        assert_eq!(npy.shape(), &[1, 3, 3, 2]);
        assert_eq!(npy.dtype().descr(), "'<f4'");
        let v: Vec<f32> = npy.into_vec().unwrap();
        assert_eq!(v.len(), 3 * 3 * 2);
        let at = |t: usize, a: usize| [v[(t * 3 + a) * 2], v[(t * 3 + a) * 2 + 1]];
        assert_eq!(at(0, 0), [1.0, 2.0]);
        assert_eq!(at(1, 0), [3.0, 4.0]);
        assert!(at(0, 1)[0].is_nan() && at(0, 1)[1].is_nan());
        assert_eq!(at(1, 1), [7.0, 8.0]);
        assert_eq!(at(2, 0), [9.0, 10.0]);
        assert_eq!(at(2, 1), [11.0, 12.0]);
        for t in 0..3 {
            assert!(
                at(t, 2).iter().all(|x| x.is_nan()),
                "empty slot at step {t}"
            );
        }
    }

    #[test]
    fn permutation_is_a_fixed_permutation_that_mixes() {
        let p = sswnp::rng::permutation(128, 0);
        let mut sorted = p.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..128).collect::<Vec<_>>());
        assert_eq!(p, sswnp::rng::permutation(128, 0));
        assert_ne!(p, sswnp::rng::permutation(128, 1));
        // A pass of 16 draws from all over the order, not from one stretch of it.
        let first: Vec<usize> = p[..16].to_vec();
        assert!(first.iter().max().unwrap() - first.iter().min().unwrap() > 64);
    }

    #[test]
    fn distinct_sizes_per_pass() {
        let chunks = vec![vec![3, 3, 4], vec![5, 5, 5], vec![1, 2, 3]];
        assert_eq!(mean_distinct(&chunks), (2.0 + 1.0 + 3.0) / 3.0);
        assert!(mean_distinct(&[]).abs() < 1e-12);
    }

    #[test]
    fn rounds_alternate_which_variant_runs_first() {
        assert_eq!(round_order(0), ["B", "B+SSWNP"]);
        assert_eq!(round_order(1), ["B+SSWNP", "B"]);
        assert_eq!(round_order(2), round_order(0));
    }

    #[test]
    fn pooling_keeps_every_step_and_the_larger_peak() {
        let probe = |ms: f64, peak: f64| GraphTernProbe {
            variant: "B".into(),
            windows: 4,
            passes: 1,
            pedestrians: 9,
            max_per_window: 3,
            train_windows: 10,
            train_pedestrians: 30,
            step_ms: vec![ms, ms + 1.0],
            step_cpu_ms: vec![2.0 * ms],
            rss_before_mib: 1.0,
            rss_peak_mib: peak,
            concurrent_halves: false,
            order: "shuffled".into(),
            size_groups: 2.0,
        };
        let mut a = probe(10.0, 500.0);
        a.pool(probe(20.0, 400.0));
        assert_eq!(a.step_ms, vec![10.0, 11.0, 20.0, 21.0]);
        assert_eq!(a.step_cpu_ms, vec![20.0, 40.0]);
        assert_eq!(a.rss_peak_mib, 500.0);
        assert_eq!(median(&a.step_ms), 15.5);
    }
}

/// Times `rounds` rounds of `run(i)` for each of `variants` variants after one untimed warm-up
/// round, the variant that runs first alternating from round to round (the first timed round
/// starts with variant 0) so that a drift of the machine's speed does not bias their ratio.
/// Returns each variant's timed seconds, one per round.
fn alternating_rounds(
    variants: usize,
    rounds: usize,
    mut run: impl FnMut(usize) -> Result<()>,
) -> Result<Vec<Vec<f64>>> {
    let mut secs = vec![Vec::new(); variants];
    for round in 0..=rounds {
        let mut order: Vec<usize> = (0..variants).collect();
        if round % 2 == 0 {
            order.reverse();
        }
        for i in order {
            let t0 = std::time::Instant::now();
            run(i)?;
            if round > 0 {
                secs[i].push(t0.elapsed().as_secs_f64());
            }
        }
    }
    Ok(secs)
}

/// The closing line of a two-variant bench: B+SSWNP / B per round and of the means (variant 0
/// is B, 1 is B+SSWNP), and the process's peak RSS; one variant: the peak RSS only.
fn print_ratios_and_peak(secs: &[Vec<f64>], rss0: f64, what: &str) {
    let peak = format!(
        "peak RSS {:.0} MiB (before the {what} {rss0:.0})",
        vm_hwm_mib()
    );
    let [b, s] = secs else {
        println!("{peak}");
        return;
    };
    let ratios: Vec<String> = b
        .iter()
        .zip(s)
        .map(|(b, s)| format!("{:.3}", s / b))
        .collect();
    println!(
        "B+SSWNP / B per round: {}; of the means {:.3}; {peak}",
        ratios.join(", "),
        s.iter().sum::<f64>() / b.iter().sum::<f64>(),
    );
}

/// `bench --only groupnet`: GroupNet's train step (the training loop's `TrainStep`: forward of
/// both views in one pass, one backward pass, Adam at lr 1e-4; with `concurrent_halves` the
/// batch's two halves of 16 at once, exact because GroupNet's loss is joined from both halves'
/// sums), B and B+SSWNP (ω 0.05, λ 0.01) alternating
/// step by step after one warm-up step each, in this process, so with the allocator `xtask`
/// trains with (mimalloc, freed memory kept). The 32 scenes are the 20 GroupNet NBA samples
/// of `nba/groupnet_subset` (10 train, then 10 test) cycled to 32, the scenes the original
/// PyTorch step was timed on (`results/benches/groupnet-step-2026-12-17.md`).
pub fn run_groupnet(data_dir: &Path, rounds: usize, concurrent_halves: bool) -> Result<()> {
    use burn::prelude::*;
    use sswnp_baselines::groupnet::{GroupNetConfig, PAPER_LAMBDA, PAPER_OMEGA};
    use sswnp_datasets::nba::{NbaConfig, NbaPart, load_groupnet};
    const SCENES: usize = 32;
    if rounds == 0 {
        bail!("--groupnet-rounds: expected at least 1");
    }
    let cfg = NbaConfig::default();
    let mut all = load_groupnet(data_dir, NbaPart::Train, &cfg)
        .with_context(|| format!("GroupNet bench: NBA data under {}", data_dir.display()))?
        .scenes;
    all.extend(load_groupnet(data_dir, NbaPart::Test, &cfg)?.scenes);
    if all.is_empty() {
        bail!("GroupNet bench: no NBA scenes under {}", data_dir.display());
    }
    let scenes: Vec<_> = (0..SCENES).map(|i| all[i % all.len()].clone()).collect();
    let ad = Device::flex().autodiff();
    ad.seed(0);
    let batch = SceneBatcher::default().batch_scenes(&scenes, &ad);
    let variants = [
        ("B", SswnpConfig::baseline()),
        ("B+SSWNP", SswnpConfig::new(PAPER_OMEGA, PAPER_LAMBDA)),
    ];
    let mut models = Vec::new();
    for (_, c) in &variants {
        models.push(
            c.clone()
                .init(GroupNetConfig::new().init(&ad), 5, &ad)?
                .with_concurrent_halves(concurrent_halves),
        );
    }
    let mut opts: Vec<_> = variants.iter().map(|_| AdamConfig::new().init()).collect();
    let rss0 = vm_hwm_mib();
    let secs = alternating_rounds(variants.len(), rounds, |i| {
        let (m, o) = (&mut models[i], &mut opts[i]);
        // The training loop's own step (both views' forward in one pass, one backward; with
        // the halves, the two halves' at once); the loss read makes it finish.
        let out = TrainStep::step(&*m, batch.clone());
        *m = o.step(1e-4, m.clone(), out.grads);
        let _ = out.item.clean.into_scalar::<f32>();
        Ok(())
    })?;
    let halves = if concurrent_halves {
        ", the two halves of 16 at once (concurrent_halves)"
    } else {
        ""
    };
    println!(
        "\n== GroupNet train step (TrainStep: both views' forward, one backward, Adam){halves}, {SCENES} NBA scenes (the GroupNet subset's 20 cycled), {rounds} round(s) after one warm-up step each, the first variant alternating; device flex, xtask's allocator =="
    );
    println!("{:<9} {:>10} {:>10}", "variant", "mean (ms)", "per agent");
    let agents: usize = scenes.iter().map(|s| s.agents).sum();
    for ((label, _), s) in variants.iter().zip(&secs) {
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        println!(
            "{label:<9} {:>10.1} {:>10.2}",
            1e3 * mean,
            1e3 * mean / agents as f64
        );
    }
    print_ratios_and_peak(&secs, rss0, "steps");
    Ok(())
}

/// `bench --only ssagcn`: one full epoch of SSAGCN training on the eth split's training part
/// as `reproduce` trains it (the windows in file order, never shuffled, batches of 64 with the
/// original's 63/64 quirk, plain SGD at lr 0.01), B and B+SSWNP (eth's ω 0.01, λ 0.1) in this
/// process after one untimed warm-up epoch each, the variant that goes first alternating from
/// round to round. An epoch, not a few batches: the first windows are small scenes, the
/// crowded UNIV ones come later.
pub fn run_ssagcn(data_dir: &Path, rounds: usize) -> Result<()> {
    use burn::optim::{GradientsParams, SgdConfig};
    use burn::prelude::*;
    use sswnp_baselines::ssagcn::SsagcnConfig;
    use sswnp_datasets::eth_ucy::{EthSplit, EthUcyConfig, Part, load_part};
    const BATCH: usize = 64;
    if rounds == 0 {
        bail!("--ssagcn-rounds: expected at least 1");
    }
    let scenes = load_part(
        data_dir,
        EthSplit::Eth,
        Part::Train,
        &EthUcyConfig::default(),
    )
    .with_context(|| {
        format!(
            "SSAGCN bench: eth training part under {}",
            data_dir.display()
        )
    })?
    .scenes;
    if scenes.is_empty() {
        bail!(
            "SSAGCN bench: no eth training windows under {}",
            data_dir.display()
        );
    }
    let ad = Device::flex().autodiff();
    ad.seed(0);
    let batches: Vec<_> = scenes
        .chunks(BATCH)
        .map(|c| SceneBatcher::default().batch_scenes(c, &ad))
        .collect();
    let variants = [
        ("B", SswnpConfig::baseline()),
        ("B+SSWNP", SswnpConfig::new(0.01, 0.1)),
    ];
    let mut models = Vec::new();
    for (_, c) in &variants {
        let base = SsagcnConfig::new()
            .with_batch_quirk(Some(BATCH))
            .init(&ad)?;
        models.push(c.clone().init(base, 8, &ad)?);
    }
    let mut opts: Vec<_> = variants.iter().map(|_| SgdConfig::new().init()).collect();
    let rss0 = vm_hwm_mib();
    let secs = alternating_rounds(variants.len(), rounds, |i| {
        let (m, o) = (&mut models[i], &mut opts[i]);
        for b in &batches {
            let l = m.forward_train(b.clone());
            let g = GradientsParams::from_grads(l.total.backward(), &*m);
            *m = o.step(0.01, m.clone(), g);
            // Reading a value makes the step finish before the next one is queued.
            let _ = l.clean.into_scalar::<f32>();
        }
        Ok(())
    })?;
    let peds: usize = scenes.iter().map(|s| s.agents).sum();
    println!(
        "\n== SSAGCN training epoch (forward, backward, SGD per batch of {BATCH}), eth training part: {} windows, {} batches, {peds} pedestrian-windows (max {} per window); {rounds} round(s) after one warm-up epoch each, the first variant alternating; device flex, xtask's allocator ==",
        scenes.len(),
        batches.len(),
        scenes.iter().map(|s| s.agents).max().unwrap_or(0)
    );
    println!(
        "{:<9} {:>28} {:>12} {:>14}",
        "variant", "epoch per round (s)", "ms/window", "ms/pedestrian"
    );
    for ((label, _), s) in variants.iter().zip(&secs) {
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        let per: Vec<String> = s.iter().map(|x| format!("{x:.2}")).collect();
        println!(
            "{label:<9} {:>28} {:>12.3} {:>14.3}",
            per.join(", "),
            1e3 * mean / scenes.len() as f64,
            1e3 * mean / peds as f64
        );
    }
    print_ratios_and_peak(&secs, rss0, "epochs");
    Ok(())
}

/// The scenes of `bench --only autobot`, as `[scenes, T_obs + T_pred, 6, 2]` little-endian f32
/// in `.npy` layout with NaN where a point is missing (agents beyond a scene's count included):
/// the layout of AutoBots' TrajNet++ files (`create_data_npys.py`), so that the original's own
/// loader code reads the very batch this bench times.
fn write_autobots_npy(path: &Path, scenes: &[sswnp::Scene], slots: usize) -> Result<()> {
    let t = scenes.first().map(|s| s.t_obs + s.t_pred).unwrap_or(0);
    let mut values = Vec::with_capacity(scenes.len() * t * slots * 2);
    for s in scenes {
        if s.t_obs + s.t_pred != t || s.agents > slots {
            bail!("--autobot-npy: scenes of unequal length or more than {slots} agents");
        }
        for step in 0..t {
            for a in 0..slots {
                let p = if a >= s.agents {
                    None
                } else if step < s.t_obs {
                    let i = a * s.t_obs + step;
                    s.past_valid[i].then(|| s.past[i])
                } else {
                    let i = a * s.t_pred + step - s.t_obs;
                    s.future_valid[i].then(|| s.future[i])
                };
                values.extend(p.unwrap_or([f32::NAN; 2]));
            }
        }
    }
    let file = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    let shape = [scenes.len() as u64, t as u64, slots as u64, 2];
    use npyz::WriterBuilder;
    let mut w = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(&shape)
        .writer(file)
        .begin_nd()
        .with_context(|| format!("writing {}", path.display()))?;
    w.extend(values)
        .and_then(|_| w.finish())
        .with_context(|| format!("writing {}", path.display()))
}

/// `bench --only autobot`: AutoBot-Joint's train step as `reproduce trajnet` trains it (forward,
/// the full loss, backward, global-norm clip 5, Adam), B and B+SSWNP (ω = λ = 0.1) on 64
/// TrajNet++ training scenes drawn evenly over the training part (AutoBots' preparation; the
/// paper's `synth` group when present, else the real files), alternating step by step after one
/// warm-up step each, the variant that goes first alternating from round to round.
/// `npy`: also write those scenes for the original's loader (see [`write_autobots_npy`]).
pub fn run_autobot(data_dir: &Path, rounds: usize, npy: Option<&Path>, b_only: bool) -> Result<()> {
    use burn::optim::GradientsParams;
    use burn::prelude::*;
    use sswnp_baselines::autobot::AutobotConfig;
    use sswnp_baselines::autobot::train::{GRAD_CLIP_NORM, LEARNING_RATE, optimizer};
    use sswnp_lab::datasource::{DataSpec, TrajnetSpec, load};
    const SCENES: usize = 64;
    const SLOTS: usize = 6;
    if rounds == 0 {
        bail!("--autobot-rounds: expected at least 1");
    }
    let spec = |group: &str| {
        DataSpec::Trajnet(TrajnetSpec {
            group: group.into(),
            ..Default::default()
        })
    };
    let (group, splits) = match load(&spec("synth"), data_dir) {
        Ok(s) => ("synth", s),
        Err(_) => (
            "real",
            load(&spec("real"), data_dir).with_context(|| {
                format!("AutoBot bench: TrajNet++ data under {}", data_dir.display())
            })?,
        ),
    };
    let scenes = evenly_picked(&splits.train, SCENES);
    if let Some(p) = npy {
        write_autobots_npy(p, &scenes, SLOTS)?;
        println!("wrote the {} scenes to {}", scenes.len(), p.display());
    }
    let ad = Device::flex().autodiff();
    let batch = SceneBatcher { min_agents: SLOTS }.batch_scenes(&scenes, &ad);
    let mut variants = vec![("B", SswnpConfig::baseline())];
    if !b_only {
        variants.push(("B+SSWNP", SswnpConfig::new(0.1, 0.1)));
    }
    let mut models = Vec::new();
    for (_, c) in &variants {
        ad.seed(1);
        models.push(Some(c.clone().init(
            AutobotConfig::new().init(&ad)?,
            9,
            &ad,
        )?));
    }
    let mut opts: Vec<_> = variants.iter().map(|_| optimizer()).collect();
    let rss0 = vm_hwm_mib();
    let secs = alternating_rounds(variants.len(), rounds, |i| {
        let m = models[i].take().expect("model");
        let l = m.forward_train(batch.clone());
        let mut g = GradientsParams::from_grads(l.total.backward(), &m);
        sswnp::train::clip_grad_global_norm(&m, &mut g, GRAD_CLIP_NORM);
        models[i] = Some(opts[i].step(LEARNING_RATE, m, g));
        let _ = l.clean.into_scalar::<f32>();
        Ok(())
    })?;
    let agents: usize = scenes.iter().map(|s| s.agents).sum();
    println!(
        "\n== AutoBot-Joint train step (forward, loss, backward, clip 5, Adam), {} TrajNet++ training scenes of group `{group}` drawn evenly of {} ({agents} agents, {SLOTS} slots each); {rounds} round(s) after one warm-up step each, the first variant alternating; device flex, xtask's allocator ==",
        scenes.len(),
        splits.train.len()
    );
    println!(
        "{:<9} {:>30} {:>10} {:>12}",
        "variant", "step per round (ms)", "mean (ms)", "ms/scene"
    );
    for ((label, _), s) in variants.iter().zip(&secs) {
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        let per: Vec<String> = s.iter().map(|x| format!("{:.0}", 1e3 * x)).collect();
        println!(
            "{label:<9} {:>30} {:>10.1} {:>12.2}",
            per.join(", "),
            1e3 * mean,
            1e3 * mean / scenes.len() as f64
        );
    }
    print_ratios_and_peak(&secs, rss0, "steps");
    Ok(())
}
