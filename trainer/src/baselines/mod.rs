//! The paper's baselines beside PPO (its section 4.3): A2C, TRPO and TD3.
//!
//! They share PPO's network layout, initialisation and optimiser ([`crate::nn`]), the
//! mission environment ([`crate::env`]), the checkpoint format ([`crate::checkpoint`]) and
//! the evaluation code ([`crate::eval`], flying [`crate::ppo::MeanPilot`]). Entry point: [`train`].
//!
//! - [`common`]: configs, [`Spec`], [`train`], the learning curve and the run's files.
//! - [`gaussian`]: Gaussian policy math, flat parameters, Jacobian-vector and input-gradient
//!   kernels on top of [`crate::nn`].
//! - [`rollout`]: environment slots, on-policy rollouts and GAE.
//! - [`a2c`], [`trpo`], [`td3`]: the learners; [`replay`]: TD3's replay buffer.
//! - [`state`]: the training state in `last.ckpt`, for an exact `--resume` ([`train_with`]).
pub mod a2c;
pub mod common;
pub mod gaussian;
pub mod replay;
pub mod rollout;
pub mod state;
pub mod td3;
pub mod trpo;

pub use common::{
    curve_csv, save_snapshot, train, train_with, Algo, BaselineConfig, BaselineError, Best,
    CommonConfig, CurvePoint, Spec, TrainOptions, TrainReport,
};
pub use rollout::{LEARN_STREAM, NET_STREAM};
