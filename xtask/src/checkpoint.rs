//! Loading a saved module without panicking: a missing, truncated or corrupt `.bpk` is an
//! error that names the file.

use std::path::Path;

use anyhow::{Result, anyhow};
use burn::prelude::*;

/// Loads the weights in `path` into `module` (built with the same architecture).
pub fn load_module<M: Module>(module: M, path: &Path) -> Result<M> {
    let record = burn::store::ModuleRecord::load(path)
        .map_err(|e| anyhow!("{}: not a readable model checkpoint ({e})", path.display()))?;
    module.try_load_record(record).map_err(|e| {
        anyhow!(
            "{}: checkpoint does not fit this model's architecture ({e})",
            path.display()
        )
    })
}
