//! The host side of the mission planner: environment, training, evaluation, plots, export.
//!
//! It builds on the `world` crate (scenarios, shortest safe paths, the paper's metrics,
//! atomic writes), which the firmware simulator shares without the learning code.
//!
//! - [`env`]: the mission environment (kinematics and rules from the `runtime` crate,
//!   reward from [`reward`], termination kept apart from truncation).
//! - [`pilot`], [`planner`]: the `straight` probe and the classical cooperative planner.
//! - [`eval`]: the paper's metrics over seeded, parallel evaluations; [`bench`]: the fixed
//!   benchmark suite flown by several policies, per radar count.
//! - [`plot`]: trajectory figures in the style of the paper's Fig. 7; [`report`]: learning
//!   curves, metric tables and metric-versus-radar-count figures (Figs. 6 and 9).
//! - [`nn`]: MLPs, their gradients and Adam; [`learn`]: one learner interface, one setup, one
//!   driver, and PPO, A2C, TRPO, TD3 and DAgger (the planner distilled into the actor) on it;
//!   [`checkpoint`]: the checkpoint frame; [`export`]: model blobs for the runtime.
//!
//! It does not speak MAVLink (that is `firmware-sim`) and does not run on the MCU (that is
//! `runtime`).

pub mod bench;
pub mod checkpoint;
pub mod env;
pub mod eval;
pub mod export;
pub mod learn;
pub mod nn;
pub mod pilot;
pub mod planner;
pub mod plot;
pub mod policies;
pub mod report;
pub mod reward;
