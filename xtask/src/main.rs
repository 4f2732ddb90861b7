//! `cargo xtask`: the sswnp command line ([`sswnp_lab::cli`]) over this repository's models
//! (`models/`), plus the commands that only concern them: `bench` and `diag`.

mod alloc;
mod bench;
#[cfg(test)]
mod config_under_fire;
mod diag;
mod models;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

use models::ModelSpec;

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "sswnp: train, evaluate and reproduce SSWNP experiments"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Lab(sswnp_lab::cli::Command),
    /// Benchmarks: train-step time of B and B+SSWNP (criterion), their ratio, peak memory.
    Bench {
        /// Only benchmarks whose id contains this text.
        #[arg(long)]
        filter: Option<String>,
        /// Criterion's quick mode (fewer samples).
        #[arg(long)]
        quick: bool,
        /// Which benches: all (default), gru (criterion + memory), graph-tern, groupnet, ssagcn, autobot.
        #[arg(long, default_value = "all")]
        only: String,
        /// Graph-TERN: windows per step, drawn evenly over the eth training part.
        #[arg(long, default_value_t = 128)]
        graph_tern_windows: usize,
        /// Graph-TERN: untimed warm-up steps.
        #[arg(long, default_value_t = 1)]
        graph_tern_warmup: usize,
        /// Graph-TERN: timed steps (the median is reported).
        #[arg(long, default_value_t = 2)]
        graph_tern_steps: usize,
        /// Graph-TERN: rounds of one B and one B+SSWNP process each, alternating which runs
        /// first; each round's ratio is printed, the rows pool every round's steps.
        #[arg(long, default_value_t = 1)]
        graph_tern_rounds: usize,
        /// Graph-TERN: backward passes per step, comma-separated, one table row each: the
        /// windows split into that many consecutive groups whose gradients are summed (as
        /// `grad_accumulation`), so a pass holds fewer windows' graphs. 8 is what training
        /// does (128 windows in passes of 16); the split estimates use the first value.
        #[arg(long, value_delimiter = ',', default_value = "8")]
        graph_tern_passes: Vec<usize>,
        /// Graph-TERN: which windows share a pass: shuffled (as training's batches) or
        /// consecutive (neighbouring windows, similar sizes: fewer groups, a faster pass).
        #[arg(long, value_enum, default_value = "shuffled")]
        graph_tern_order: bench::PassOrder,
        /// Graph-TERN: back-propagate each pass's two halves at the same time
        /// (`concurrent_halves`; `--graph-tern-passes 4` then keeps training's 16-window groups).
        #[arg(long)]
        graph_tern_concurrent_halves: bool,
        /// GroupNet: rounds of one B and one B+SSWNP step, alternating.
        #[arg(long, default_value_t = 5)]
        groupnet_rounds: usize,
        /// GroupNet: back-propagate the batch's two halves at the same time
        /// (`concurrent_halves`; exact: its loss is joined from both halves' sums).
        #[arg(long)]
        groupnet_concurrent_halves: bool,
        /// SSAGCN: rounds of one B and one B+SSWNP training epoch, alternating which goes first.
        #[arg(long, default_value_t = 3)]
        ssagcn_rounds: usize,
        /// AutoBot: rounds of one B and one B+SSWNP step, alternating which goes first.
        #[arg(long, default_value_t = 3)]
        autobot_rounds: usize,
        /// AutoBot: also write the bench's scenes here in AutoBots' `.npy` layout
        /// (`[scenes, 21, 6, 2]`, NaN where missing), for timing the original on them.
        #[arg(long)]
        autobot_npy: Option<PathBuf>,
        /// AutoBot: time B alone (its peak memory without a B+SSWNP model in the process).
        #[arg(long)]
        autobot_b_only: bool,
        /// Data directory (the Graph-TERN, GroupNet, SSAGCN and AutoBot benches).
        #[arg(long, env = "SSWNP_DATA_DIR", default_value = "data")]
        data_dir: PathBuf,
        /// Device of the Graph-TERN bench (flex by default; e.g. wgpu with `--features wgpu`).
        #[arg(long)]
        device: Option<String>,
    },
    /// Graph-TERN train-step probe used by `bench` (one variant per process).
    #[command(hide = true)]
    BenchGraphTern {
        #[arg(long)]
        variant: String,
        #[arg(long, default_value_t = 128)]
        windows: usize,
        #[arg(long, default_value_t = 1)]
        warmup: usize,
        #[arg(long, default_value_t = 2)]
        steps: usize,
        #[arg(long, default_value_t = 1)]
        passes: usize,
        #[arg(long, value_enum, default_value = "shuffled")]
        order: bench::PassOrder,
        /// Back-propagate each pass's two halves at the same time (`concurrent_halves`): each
        /// pass then holds twice the windows, so `--passes 4` is `--passes 8`'s 16-window groups.
        #[arg(long)]
        concurrent_halves: bool,
        #[arg(long, env = "SSWNP_DATA_DIR", default_value = "data")]
        data_dir: PathBuf,
        #[arg(long)]
        device: Option<String>,
    },
    /// One-off investigations (`diag graph-tern device-check|conv-probe`), each deleted once
    /// answered; findings in results/diagnostics/.
    Diag {
        #[command(subcommand)]
        diag: diag::Diag,
    },
    /// Peak-memory probe used by `bench` (one configuration per process).
    #[command(hide = true)]
    BenchMemory {
        #[arg(long)]
        backend: String,
        #[arg(long)]
        variant: String,
    },
}

fn main() -> Result<()> {
    alloc::keep_freed_memory();
    sswnp_lab::cli::init_tracing();
    match Cli::parse().command {
        Command::Lab(c) => sswnp_lab::cli::run::<ModelSpec>(c),
        Command::Bench {
            filter,
            quick,
            only,
            graph_tern_windows,
            graph_tern_warmup,
            graph_tern_steps,
            graph_tern_rounds,
            graph_tern_passes,
            graph_tern_order,
            graph_tern_concurrent_halves,
            groupnet_rounds,
            groupnet_concurrent_halves,
            ssagcn_rounds,
            autobot_rounds,
            autobot_npy,
            autobot_b_only,
            data_dir,
            device,
        } => {
            if !matches!(
                only.as_str(),
                "all" | "gru" | "graph-tern" | "groupnet" | "ssagcn" | "autobot"
            ) {
                anyhow::bail!(
                    "--only {only}: expected all, gru, graph-tern, groupnet, ssagcn or autobot"
                );
            }
            if matches!(only.as_str(), "all" | "gru") {
                bench::run(filter.as_deref(), quick)?;
            }
            if matches!(only.as_str(), "all" | "groupnet") {
                bench::run_groupnet(&data_dir, groupnet_rounds, groupnet_concurrent_halves)?;
            }
            if matches!(only.as_str(), "all" | "ssagcn") {
                bench::run_ssagcn(&data_dir, ssagcn_rounds)?;
            }
            if matches!(only.as_str(), "all" | "autobot") {
                bench::run_autobot(
                    &data_dir,
                    autobot_rounds,
                    autobot_npy.as_deref(),
                    autobot_b_only,
                )?;
            }
            if matches!(only.as_str(), "all" | "graph-tern") {
                bench::run_graph_tern(
                    &data_dir,
                    graph_tern_windows,
                    graph_tern_warmup,
                    graph_tern_steps,
                    graph_tern_rounds,
                    &graph_tern_passes,
                    graph_tern_order,
                    graph_tern_concurrent_halves,
                    device.as_deref(),
                )?;
            }
            Ok(())
        }
        Command::Diag { diag } => diag::run(diag),
        Command::BenchGraphTern {
            variant,
            windows,
            warmup,
            steps,
            passes,
            order,
            concurrent_halves,
            data_dir,
            device,
        } => bench::graph_tern_probe(
            &data_dir,
            &variant,
            windows,
            warmup,
            steps,
            passes,
            order,
            concurrent_halves,
            device.as_deref(),
        ),
        Command::BenchMemory { backend, variant } => bench::memory_probe(&backend, &variant),
    }
}
