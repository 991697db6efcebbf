//! Learning: the framework every algorithm runs on (one learner interface, one setup, one
//! driver), and the algorithms on it.
//!
//! The framework, bottom up (each module uses only those above it in this list):
//!
//! - [`schema`]: the config errors, the range checks and the `[run]` table.
//! - [`gaussian`]: the Gaussian actor-critic, its one initialisation and the policy math.
//! - [`rollout`]: environment slots (scenario picks, seeded episodes, the replay of failed
//!   layouts, exact save and restore), on-policy rollouts and GAE.
//! - [`setup`]: the network and Adam settings the algorithms' tables flatten, with their
//!   range checks, and the one constructor of a fresh actor-critic and its Adam state.
//! - [`replay_buffer`]: the replay buffer of an off-policy learner (TD3).
//! - [`curve`]: the curve schema and the best validation.
//! - [`learner`]: the [`Learner`] trait (what differs: a round, the policy, a finiteness and
//!   a shape check).
//! - [`algo`]: the registry: [`Algo`], the config schema [`Config`] (`[run]`, one table per
//!   algorithm, `[reward]`) and the learner of any algorithm; its children are the
//!   algorithms, each its config table and its distinctive update, nothing else:
//!   [`algo::ppo`], [`algo::a2c`], [`algo::trpo`], [`algo::td3`], and [`algo::dagger`] (the
//!   classical planner, [`crate::planner`], distilled into the same actor).
//! - [`config`]: reading, checking and writing a config file, with what to rename in files
//!   of the earlier schemas.
//! - [`driver`]: the one [`Run`]: budget, validation and best checkpoint, curve, checkpoints,
//!   progress, resume, divergence.
//!
//! docs/training.md describes the methods, the defaults and how to reproduce the shipped
//! policy; docs/architecture.md says what adding a learner takes.
pub mod algo;
pub mod config;
pub mod curve;
pub mod driver;
pub mod gaussian;
pub mod learner;
pub mod replay_buffer;
pub mod rollout;
pub mod schema;
pub mod setup;

pub use algo::{Algo, AnyLearner, Config};
pub use curve::{Best, CurveRow, CURVE_HEADER};
pub use driver::{validation_score, Run, RunOptions, RunSpec, Status, TrainError, EVAL_SEED_BASE};
pub use learner::Learner;
pub use schema::{ConfigError, Curriculum, RunConfig};
