//! Choosing the compute device at run time: `--device`, else `BURN_DEVICE`, else Flex.

use anyhow::{Result, bail};
use burn::prelude::Device;

/// Names accepted by `--device`, for help texts.
pub const DEVICE_HELP: &str = "flex (default, pure-Rust CPU) | ndarray (CPU, needs --features ndarray) | wgpu (GPU, needs --features wgpu) | cuda (needs --features cuda)";

/// Resolves a device name.
pub fn resolve(name: Option<&str>) -> Result<(String, Device)> {
    let env = std::env::var("BURN_DEVICE").ok();
    let name = name
        .map(str::to_owned)
        .or(env)
        .unwrap_or_else(|| "flex".into());
    let device = match name.as_str() {
        "flex" => Device::flex(),
        #[cfg(feature = "ndarray")]
        #[allow(deprecated)]
        "ndarray" => Device::ndarray(),
        #[cfg(feature = "wgpu")]
        "wgpu" => Device::wgpu(Default::default()),
        #[cfg(feature = "cuda")]
        "cuda" => Device::cuda(0),
        // Only the names whose feature is off reach this arm.
        #[allow(unreachable_patterns)]
        "ndarray" | "wgpu" | "cuda" => {
            bail!("device `{name}` needs xtask built with `--features {name}`")
        }
        other => bail!("unknown device `{other}`; expected {DEVICE_HELP}"),
    };
    Ok((name, device))
}
