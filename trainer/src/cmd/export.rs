//! `trainer export` and `trainer inspect` (issue 4). Not implemented yet.
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `trainer export`.
#[derive(Args)]
pub struct ExportArgs {
    /// Checkpoint to export.
    #[arg(long)]
    pub checkpoint: PathBuf,
}

/// Arguments of `trainer inspect`.
#[derive(Args)]
pub struct InspectArgs {
    /// Model blob to inspect.
    pub model: PathBuf,
}

/// Runs `trainer export`.
pub fn run_export(_a: ExportArgs) -> Result<()> {
    anyhow::bail!("trainer export is not implemented yet")
}

/// Runs `trainer inspect`.
pub fn run_inspect(_a: InspectArgs) -> Result<()> {
    anyhow::bail!("trainer inspect is not implemented yet")
}
