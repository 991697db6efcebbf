//! PPO-clip (Schulman et al. 2017; the paper's Algorithm 1 and eq. 7) for the mission.
//!
//! - [`config`]: every hyperparameter, TOML `[ppo]` + `[reward]`, validated.
//! - [`policy`]: the Gaussian actor-critic (separate actor and critic MLPs, state-independent
//!   log-std, orthogonal init).
//! - [`rollout`]: environment slots, parallel rollouts, GAE, truncation bootstrap.
//! - [`update`]: the clipped-surrogate update with gradients of our own ([`crate::nn`]).
//! - [`train`]: the loop, periodic evaluation, checkpoints, curve.csv.
//!
//! docs/training.md describes the method, the defaults and how to reproduce the shipped
//! policy.
pub mod config;
pub mod policy;
pub mod rollout;
pub mod train;
pub mod update;

pub use config::{PpoConfig, TrainConfig};
pub use train::{RunOptions, RunSpec, TrainError, Trainer, EVAL_SEED_BASE};

use crate::env::Env;
use crate::nn::{DeployedActor, Mlp};
use crate::pilot::Pilot;
use runtime::Action;

/// Flies a trained actor deterministically: the mean action, clamped to `[-1, 1]`, computed
/// by the runtime's own f32 kernels ([`DeployedActor`]), so evaluation and checkpoint
/// selection fly the exact function of the f32 blob exported from the same actor.
#[derive(Clone, Debug)]
pub struct MeanPilot {
    actor: DeployedActor,
}

impl MeanPilot {
    /// A pilot for `actor` (observation in, 4 action means out).
    pub fn new(actor: Mlp) -> MeanPilot {
        MeanPilot {
            actor: DeployedActor::new(&actor),
        }
    }

    /// The clamped mean action for an observation (bit for bit what
    /// [`runtime::Policy::act`] returns for the f32 blob of this actor).
    pub fn act_on(&mut self, obs: &[f32]) -> Action {
        self.actor.act(obs)
    }
}

impl Pilot for MeanPilot {
    fn act(&mut self, env: &Env) -> Action {
        self.act_on(&env.observation().0)
    }
}
