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
use crate::nn::{Forward, Mlp, Prepared};
use crate::pilot::Pilot;
use runtime::Action;

/// Flies a trained actor deterministically: the mean action, clamped to `[-1, 1]`.
#[derive(Clone, Debug)]
pub struct MeanPilot {
    actor: Prepared,
    fwd: Forward,
}

impl MeanPilot {
    /// A pilot for `actor` (observation in, 4 action means out).
    pub fn new(actor: Mlp) -> MeanPilot {
        MeanPilot {
            actor: Prepared::new(&actor),
            fwd: Forward::default(),
        }
    }

    /// The clamped mean action for an observation.
    pub fn act_on(&mut self, obs: &[f32]) -> Action {
        let m = self.actor.run(obs, &mut self.fwd);
        let mut a = [0.0; 4];
        for (x, y) in a.iter_mut().zip(m) {
            *x = *y;
        }
        Action(a).sanitized()
    }
}

impl Pilot for MeanPilot {
    fn act(&mut self, env: &Env) -> Action {
        self.act_on(&env.observation().0)
    }
}
