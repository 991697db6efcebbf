//! The host side of the mission planner: environment, training, evaluation, plots, export.
//!
//! - [`scenario`], [`path`], [`metrics`], [`write_atomic`]: re-exported from the `world`
//!   crate (scenarios, shortest safe paths, the paper's metrics, atomic writes).
//! - [`env`]: the mission environment (kinematics and rules from the `runtime` crate,
//!   reward from [`reward`], termination kept apart from truncation).
//! - [`pilot`], [`planner`]: the `straight` probe and the classical cooperative planner.
//! - [`eval`]: the paper's metrics over seeded, parallel evaluations.
//! - [`plot`]: trajectory figures in the style of the paper's Fig. 7; [`report`]: learning
//!   curves, metric tables and metric-versus-radar-count figures (Figs. 6 and 9).
//!
//! It does not speak MAVLink (that is `firmware-sim`) and does not run on the MCU (that is
//! `runtime`).

pub mod baselines;
pub mod checkpoint;
pub mod env;
pub mod eval;
pub mod export;
pub mod nn;
pub mod pilot;
pub mod planner;
pub mod plot;
pub mod policies;
pub mod ppo;
pub mod report;
pub mod reward;

// The world that is not learning lives in the `world` crate; re-exported under the old
// names so `crate::scenario`, `crate::path`, `crate::metrics` and `crate::write_atomic`
// (and `trainer::...` in the binaries) keep resolving.
pub use world::files::write_atomic;
pub use world::{metrics, path, scenario};
