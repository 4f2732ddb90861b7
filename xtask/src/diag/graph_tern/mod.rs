//! Graph-TERN's open probes.

pub mod conv_probe;
pub mod device_check;

use anyhow::Result;
use clap::Subcommand;

/// One Graph-TERN probe.
#[derive(Subcommand)]
pub enum Probe {
    /// Graph-TERN on two devices (e.g. wgpu against flex) from the same weights, windows and
    /// random draws: trajectories, losses and gradients compared, and the time of each. Open
    /// until a GPU has run it (passed on lavapipe: results/devices/).
    DeviceCheck(device_check::DeviceCheck),
    /// Flex's rate on Graph-TERN's costliest conv shape against a matmul (issue 26: open until
    /// the convolutions run at matmul speed).
    ConvProbe {
        #[arg(long, default_value_t = 40)]
        batch: usize,
        #[arg(long, default_value_t = 16)]
        channels: usize,
        #[arg(long, default_value_t = 20)]
        rows: usize,
        #[arg(long, default_value_t = 500)]
        width: usize,
        #[arg(long, default_value_t = 7)]
        kernel: usize,
        #[arg(long, default_value_t = 3)]
        reps: usize,
    },
}

/// Runs one probe.
pub fn run(p: Probe) -> Result<()> {
    match p {
        Probe::DeviceCheck(a) => device_check::run(a),
        Probe::ConvProbe {
            batch,
            channels,
            rows,
            width,
            kernel,
            reps,
        } => conv_probe::run(batch, channels, rows, width, kernel, reps),
    }
}
