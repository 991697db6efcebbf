//! The one learner interface: what differs between algorithms, and nothing else.
//!
//! A [`Learner`] advances by rounds: it takes environment steps from the run's slots (a
//! rollout for the on-policy learners, one step per slot for TD3) and learns from them. The
//! driver ([`super::driver`]) does everything else the same way for every algorithm:
//! budget, validation and best-checkpoint selection, the curve, checkpoints, progress,
//! resume and the divergence check. A learner's saved state is its own serde struct;
//! [`AnyLearner`] names which one a checkpoint holds.

use super::a2c::A2c;
pub use super::gaussian::ShapeError;
use super::ppo::Ppo;
use super::rollout::{Finished, Slot};
use super::td3::Td3;
use super::trpo::Trpo;
use super::Config;
use crate::checkpoint::PolicySnapshot;
use serde::{Deserialize, Serialize};
use world::scenario::ScenarioError;

/// A training algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// Proximal policy optimisation (clipped surrogate).
    Ppo,
    /// Advantage actor-critic (synchronous, n-step).
    A2c,
    /// Trust-region policy optimisation.
    Trpo,
    /// Twin delayed deep deterministic policy gradient.
    Td3,
}

impl Algo {
    /// Every algorithm.
    pub const ALL: [Algo; 4] = [Algo::Ppo, Algo::A2c, Algo::Trpo, Algo::Td3];

    /// The lower-case name used on the command line, in files and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Ppo => "ppo",
            Algo::A2c => "a2c",
            Algo::Trpo => "trpo",
            Algo::Td3 => "td3",
        }
    }

    /// Parses `ppo`, `a2c`, `trpo` or `td3`.
    pub fn parse(s: &str) -> Result<Algo, UnknownAlgo> {
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAlgo(s.to_string()))
    }

    /// Environment slots this algorithm runs under `cfg`.
    pub fn num_envs(self, cfg: &Config) -> usize {
        match self {
            Algo::Ppo => cfg.ppo.num_envs,
            Algo::A2c => cfg.a2c.num_envs,
            Algo::Trpo => cfg.trpo.num_envs,
            Algo::Td3 => cfg.td3.num_envs,
        }
    }

    /// A fresh learner, its networks from the learner stream of `seed`.
    pub fn learner(self, cfg: &Config, seed: u64) -> AnyLearner {
        match self {
            Algo::Ppo => AnyLearner::Ppo(Box::new(Ppo::new(&cfg.ppo, seed))),
            Algo::A2c => AnyLearner::A2c(Box::new(A2c::new(&cfg.a2c, seed))),
            Algo::Trpo => AnyLearner::Trpo(Box::new(Trpo::new(&cfg.trpo, seed))),
            Algo::Td3 => AnyLearner::Td3(Box::new(Td3::new(&cfg.td3, seed))),
        }
    }
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Not one of the algorithms.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{0}`: expected ppo, a2c, trpo or td3")]
pub struct UnknownAlgo(pub String);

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
    /// One round from `slots` at `at`: environment steps, then learning.
    fn round(
        &mut self,
        slots: &mut [Slot],
        cfg: &Config,
        at: Progress,
    ) -> Result<Round, ScenarioError>;
    /// The deployable policy now.
    fn policy(&self, cfg: &Config) -> PolicySnapshot;
    /// Whether every learned parameter is finite.
    fn finite(&self) -> bool;
    /// Whether a restored state fits `cfg` (network widths, optimiser slices, buffers).
    fn check(&self, cfg: &Config) -> Result<(), ShapeError>;
}

/// Any algorithm's learner, as a training state saves it.
#[derive(Serialize, Deserialize)]
pub enum AnyLearner {
    /// PPO.
    Ppo(Box<Ppo>),
    /// A2C.
    A2c(Box<A2c>),
    /// TRPO.
    Trpo(Box<Trpo>),
    /// TD3.
    Td3(Box<Td3>),
}

impl AnyLearner {
    /// Which algorithm.
    pub fn algo(&self) -> Algo {
        match self {
            AnyLearner::Ppo(_) => Algo::Ppo,
            AnyLearner::A2c(_) => Algo::A2c,
            AnyLearner::Trpo(_) => Algo::Trpo,
            AnyLearner::Td3(_) => Algo::Td3,
        }
    }

    /// The learner behind the interface.
    pub fn get(&self) -> &dyn Learner {
        match self {
            AnyLearner::Ppo(l) => &**l,
            AnyLearner::A2c(l) => &**l,
            AnyLearner::Trpo(l) => &**l,
            AnyLearner::Td3(l) => &**l,
        }
    }

    /// The learner behind the interface, mutably.
    pub fn get_mut(&mut self) -> &mut dyn Learner {
        match self {
            AnyLearner::Ppo(l) => &mut **l,
            AnyLearner::A2c(l) => &mut **l,
            AnyLearner::Trpo(l) => &mut **l,
            AnyLearner::Td3(l) => &mut **l,
        }
    }
}
