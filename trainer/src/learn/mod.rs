//! Learning: one learner interface, one driver, and the paper's algorithms on it.
//!
//! Layers, bottom up (each module uses only those above it in this list):
//!
//! - [`schema`]: the config errors, the range checks and the `[run]` table.
//! - [`gaussian`]: the Gaussian actor-critic, its one initialisation and the policy math.
//! - [`rollout`]: environment slots (scenario picks, seeded episodes, exact save and
//!   restore), on-policy rollouts and GAE.
//! - [`replay`]: TD3's replay buffer.
//! - [`curve`]: the curve schema and the best validation.
//! - [`learner`]: the [`Learner`] trait (what differs: a round, the policy, a finiteness and
//!   a shape check).
//! - [`ppo`], [`a2c`], [`trpo`], [`td3`]: each algorithm's config table and its distinctive
//!   update, nothing else.
//! - [`dagger`]: distillation of the classical planner ([`crate::planner`]) into the same
//!   actor, by DAgger.
//! - [`config`]: the one config schema (`[run]`, one table per algorithm, `[reward]`),
//!   validated, with what to rename in files of the earlier schemas.
//! - [`algo`]: [`Algo`] and the learner of any algorithm.
//! - [`driver`]: the one [`Run`]: budget, validation and best checkpoint, curve, checkpoints,
//!   progress, resume, divergence.
//!
//! docs/training.md describes the methods, the defaults and how to reproduce the shipped
//! policy.
pub mod a2c;
pub mod algo;
pub mod config;
pub mod curve;
pub mod dagger;
pub mod driver;
pub mod gaussian;
pub mod learner;
pub mod ppo;
pub mod replay;
pub mod rollout;
pub mod schema;
pub mod td3;
pub mod trpo;

pub use algo::{Algo, AnyLearner};
pub use config::{Config, ConfigError, Curriculum, RunConfig};
pub use curve::{Best, CurveRow, CURVE_HEADER};
pub use driver::{validation_score, Run, RunOptions, RunSpec, Status, TrainError, EVAL_SEED_BASE};
pub use learner::Learner;
