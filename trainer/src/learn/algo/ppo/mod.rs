//! PPO-clip (Schulman et al. 2017; the paper's Algorithm 1 and eq. 7).
//!
//! - [`config`]: every hyperparameter (the `[ppo]` table), validated.
//! - [`update`]: the [`Ppo`] learner: one rollout of the Gaussian actor-critic from every
//!   slot, then epochs of the clipped-surrogate update with gradients of our own
//!   ([`crate::nn`]) and Adam pipelined over two threads.
//!
//! docs/training.md describes the method, the defaults and how to reproduce the shipped
//! policy.
pub mod config;
pub mod update;

pub use config::{PpoConfig, Schedule};
pub use update::Ppo;
