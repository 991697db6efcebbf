//! `trainer train` (issue 3). Not implemented yet.
use anyhow::Result;
use clap::Args;

/// Arguments of `trainer train`.
#[derive(Args)]
pub struct TrainArgs {
    /// Algorithm.
    #[arg(long, default_value = "ppo")]
    pub algo: String,
}

/// Runs `trainer train`.
pub fn run(_a: TrainArgs) -> Result<()> {
    anyhow::bail!("trainer train is not implemented yet")
}
