//! Which algorithm: [`Algo`] names it, [`AnyLearner`] holds its learner (as a training
//! state saves it) and hands each round the algorithm's own config table.

use super::a2c::A2c;
use super::config::Config;
use super::learner::{Learner, Progress, Round, ShapeError};
use super::ppo::Ppo;
use super::rollout::Slot;
use super::td3::Td3;
use super::trpo::Trpo;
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

    /// One round of the learner with its own table of `cfg`.
    pub fn round(
        &mut self,
        slots: &mut [Slot],
        cfg: &Config,
        at: Progress,
    ) -> Result<Round, ScenarioError> {
        let run = &cfg.run;
        match self {
            AnyLearner::Ppo(l) => l.round(slots, run, &cfg.ppo, at),
            AnyLearner::A2c(l) => l.round(slots, run, &cfg.a2c, at),
            AnyLearner::Trpo(l) => l.round(slots, run, &cfg.trpo, at),
            AnyLearner::Td3(l) => l.round(slots, run, &cfg.td3, at),
        }
    }

    /// The deployable policy now.
    pub fn policy(&self, cfg: &Config) -> PolicySnapshot {
        match self {
            AnyLearner::Ppo(l) => l.policy(&cfg.ppo),
            AnyLearner::A2c(l) => l.policy(&cfg.a2c),
            AnyLearner::Trpo(l) => l.policy(&cfg.trpo),
            AnyLearner::Td3(l) => l.policy(&cfg.td3),
        }
    }

    /// Whether every learned parameter is finite.
    pub fn finite(&self) -> bool {
        match self {
            AnyLearner::Ppo(l) => l.finite(),
            AnyLearner::A2c(l) => l.finite(),
            AnyLearner::Trpo(l) => l.finite(),
            AnyLearner::Td3(l) => l.finite(),
        }
    }

    /// Whether a restored state fits `cfg`.
    pub fn check(&self, cfg: &Config) -> Result<(), ShapeError> {
        match self {
            AnyLearner::Ppo(l) => l.check(&cfg.ppo),
            AnyLearner::A2c(l) => l.check(&cfg.a2c),
            AnyLearner::Trpo(l) => l.check(&cfg.trpo),
            AnyLearner::Td3(l) => l.check(&cfg.td3),
        }
    }
}
