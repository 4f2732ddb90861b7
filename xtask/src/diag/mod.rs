//! `cargo xtask diag <model> <probe>`: one-off investigations, each kept only until its question
//! is answered; the answers stay in `results/diagnostics/` (and the results file that cites
//! them) after the probe is deleted. Probes load weights and data through the registry's and
//! the datasets' loaders.
//!
//! Deleted once answered (their findings, and the commit that still has each probe):
//! - `graph-tern-anchor` (Graph-TERN's two noisy-view anchorings on zara1):
//!   `results/diagnostics/graph-tern-anchor-zara1.txt`; last in commit 7cc98bd.
//! - `graph-tern-views` (why the noisy view's training loss is lower than the clean one's):
//!   `results/diagnostics/graph-tern-views-eth.txt`; last in commit 7cc98bd.
//! - `graph-tern-mixtures` (what the AAAI sampler's pruning drops from each mixture):
//!   `results/eth/graph-tern-e32-clip100-by-epoch.md`, "What the pruning drops"; last in
//!   commit 7cc98bd.

pub mod graph_tern;

use anyhow::Result;
use clap::Subcommand;

/// The models that have probes.
#[derive(Subcommand)]
pub enum Diag {
    /// Graph-TERN's probes.
    GraphTern {
        #[command(subcommand)]
        probe: graph_tern::Probe,
    },
}

/// Runs one probe.
pub fn run(d: Diag) -> Result<()> {
    match d {
        Diag::GraphTern { probe } => graph_tern::run(probe),
    }
}
