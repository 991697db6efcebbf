//! Training checkpoints (issue 3 owns the full format). The part every consumer needs is
//! [`PolicySnapshot`]: what the exported model and evaluation use.
use crate::nn::Mlp;
use std::path::Path;

/// The deployable part of a checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicySnapshot {
    /// Observation encoder version the policy was trained against.
    pub encoder_version: u16,
    /// Actor network: observation in, mean action (pre-clip) out.
    pub actor: Mlp,
    /// State-independent log standard deviation per action component.
    pub log_std: Vec<f32>,
}

/// Why a checkpoint could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Not implemented yet.
    #[error("{0}: checkpoint loading is not implemented yet")]
    NotYet(String),
}

/// Loads the deployable policy of a checkpoint file.
pub fn load_policy(path: &Path) -> Result<PolicySnapshot, CheckpointError> {
    Err(CheckpointError::NotYet(path.display().to_string()))
}
