//! The one learner interface: what differs between algorithms, and nothing else.
//!
//! A [`Learner`] advances by rounds: it takes environment steps from the run's slots (a
//! rollout for the on-policy learners, one step per slot for TD3) and learns from them. The
//! driver ([`super::driver`]) does everything else the same way for every algorithm:
//! budget, validation and best-checkpoint selection, the curve, checkpoints, progress,
//! resume and the divergence check. A learner's saved state is its own serde struct;
//! [`super::algo::AnyLearner`] names which one a checkpoint holds.

pub use super::gaussian::ShapeError;
use super::rollout::{Finished, Slot};
use super::schema::RunConfig;
use crate::checkpoint::PolicySnapshot;
use serde::{Deserialize, Serialize};
use world::scenario::ScenarioError;

/// Where the run stands when a round starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// Environment steps done.
    pub steps: u64,
    /// Rounds done.
    pub updates: u64,
    /// The run's step budget.
    pub budget: u64,
}

impl Progress {
    /// Steps done as a fraction of the budget (for curricula and exploration schedules).
    pub fn fraction(&self) -> f32 {
        self.steps as f32 / self.budget.max(1) as f32
    }
}

/// A learner's diagnostics of one round, for the curve (`None`: not computed by it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Policy loss (PPO: mean clipped-surrogate loss).
    pub policy_loss: Option<f32>,
    /// Value loss.
    pub value_loss: Option<f32>,
    /// Policy entropy (nats).
    pub entropy: Option<f32>,
    /// Approximate KL between the rollout policy and the updated one.
    pub approx_kl: Option<f32>,
    /// Fraction of samples whose ratio left the clip range (PPO).
    pub clip_frac: Option<f32>,
    /// Learning rate used.
    pub lr: Option<f32>,
    /// Clip value used (PPO).
    pub clip: Option<f32>,
}

/// What one round did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Round {
    /// Environment steps taken (over all slots).
    pub steps: u64,
    /// Training episodes that finished.
    pub finished: Vec<Finished>,
    /// Diagnostics.
    pub stats: Stats,
}

/// What differs between algorithms.
pub trait Learner {
    /// The algorithm's own config table.
    type Config;
    /// One round from `slots` at `at`: environment steps, then learning.
    fn round(
        &mut self,
        slots: &mut [Slot],
        run: &RunConfig,
        cfg: &Self::Config,
        at: Progress,
    ) -> Result<Round, ScenarioError>;
    /// The deployable policy now.
    fn policy(&self, cfg: &Self::Config) -> PolicySnapshot;
    /// Whether every learned parameter is finite.
    fn finite(&self) -> bool;
    /// Whether a restored state fits `cfg` (network widths, optimiser slices, buffers).
    fn check(&self, cfg: &Self::Config) -> Result<(), ShapeError>;
}
