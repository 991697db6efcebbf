//! Turning a `--policy` argument into a pilot factory: `straight`, `planner`, or a path to
//! a trained checkpoint (`.ckpt`) or an exported model blob (`.bin`).

use crate::pilot::{Pilot, PilotFactory, Straight};
use crate::planner::Planner;

/// Why a `--policy` argument could not be used.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// Neither a known name nor a usable file.
    #[error(
        "unknown policy `{0}`: expected straight, planner, a .ckpt checkpoint or a .bin model blob"
    )]
    Unknown(String),
    /// A file that could not be loaded.
    #[error("policy {path}: {why}")]
    Load {
        /// The file.
        path: String,
        /// Why.
        why: String,
    },
}

/// The pilot factory for a `--policy` argument.
pub fn resolve(arg: &str) -> Result<Box<PilotFactory>, PolicyError> {
    match arg {
        "straight" => Ok(Box::new(|| Box::new(Straight) as Box<dyn Pilot>)),
        "planner" => Ok(Box::new(|| Box::new(Planner::default()) as Box<dyn Pilot>)),
        _ if arg.ends_with(".ckpt") || arg.ends_with(".bin") => Err(PolicyError::Load {
            path: arg.to_string(),
            why: "learned policies are not loadable yet (issues 3 and 4)".into(),
        }),
        _ => Err(PolicyError::Unknown(arg.to_string())),
    }
}
