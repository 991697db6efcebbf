//! The algorithm registry: which algorithms there are ([`Algo`]), the config table each one
//! reads ([`Config`]: `[run]`, one table per algorithm, `[reward]`) and the learner of any of
//! them, as a training state saves it ([`AnyLearner`]), which hands each round the
//! algorithm's own table.
//!
//! The algorithms are this module's children, one file each (PPO a folder): each holds its
//! config table and what is distinctive about its learner, nothing else; what they share is
//! the framework around them ([`super`]). Adding one takes its own file and its entry here:
//! the `pub mod` line, a variant of [`Algo`] (with its name), a table of [`Config`], a variant
//! of [`AnyLearner`] and its arms in the matches below. A new variant goes last: a training
//! state names its learner by the variant's position.

pub mod a2c;
pub mod dagger;
pub mod ppo;
pub mod td3;
pub mod trpo;

use super::learner::{Learner, Progress, Round, ShapeError};
use super::rollout::Slot;
use super::schema::{ConfigError, RunConfig};
use crate::checkpoint::PolicySnapshot;
use crate::reward::RewardConfig;
use a2c::{A2c, A2cConfig};
use dagger::{Dagger, DaggerConfig};
use ppo::{Ppo, PpoConfig};
use serde::{Deserialize, Serialize};
use td3::{Td3, Td3Config};
use trpo::{Trpo, TrpoConfig};
use world::airframe::AirframeTable;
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
    /// Imitation of the classical planner (DAgger).
    Dagger,
}

impl Algo {
    /// Every algorithm.
    pub const ALL: [Algo; 5] = [Algo::Ppo, Algo::A2c, Algo::Trpo, Algo::Td3, Algo::Dagger];

    /// The lower-case name used on the command line, in files and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Ppo => "ppo",
            Algo::A2c => "a2c",
            Algo::Trpo => "trpo",
            Algo::Td3 => "td3",
            Algo::Dagger => "dagger",
        }
    }

    /// Parses `ppo`, `a2c`, `trpo`, `td3` or `dagger`.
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
            Algo::Dagger => cfg.dagger.num_envs,
        }
    }

    /// A fresh learner, its networks from the learner stream of `seed`.
    pub fn learner(self, cfg: &Config, seed: u64) -> AnyLearner {
        match self {
            Algo::Ppo => AnyLearner::Ppo(Box::new(Ppo::new(&cfg.ppo, seed))),
            Algo::A2c => AnyLearner::A2c(Box::new(A2c::new(&cfg.a2c, seed))),
            Algo::Trpo => AnyLearner::Trpo(Box::new(Trpo::new(&cfg.trpo, seed))),
            Algo::Td3 => AnyLearner::Td3(Box::new(Td3::new(&cfg.td3, seed))),
            Algo::Dagger => AnyLearner::Dagger(Box::new(Dagger::new(&cfg.dagger, seed))),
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
#[error("unknown algorithm `{0}`: expected ppo, a2c, trpo, td3 or dagger")]
pub struct UnknownAlgo(pub String);

/// A whole training config: `[run]`, one table per algorithm, `[reward]` (read, checked and
/// written by [`super::config`]). A run reads the `[run]` table, its own algorithm's table and
/// `[reward]`; the other tables may be present (one file can serve a comparison) and are
/// validated all the same.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// The driver's schedule and the training mixture.
    pub run: RunConfig,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// A2C hyperparameters.
    pub a2c: A2cConfig,
    /// TRPO hyperparameters.
    pub trpo: TrpoConfig,
    /// TD3 hyperparameters.
    pub td3: Td3Config,
    /// DAgger hyperparameters.
    pub dagger: DaggerConfig,
    /// Reward constants.
    pub reward: RewardConfig,
    /// The airframe every training scenario is flown with (`[airframe]`, docs/spec.md
    /// section 2a; `trainer train --airframe` sets it); absent: each scenario's own.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub airframe: Option<AirframeTable>,
}

impl Config {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.run.validate()?;
        self.ppo.validate(&self.run)?;
        self.a2c.validate()?;
        self.trpo.validate()?;
        self.td3.validate()?;
        self.dagger.validate()?;
        self.airframe_override()?;
        Ok(self.reward.validate()?)
    }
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
    /// DAgger.
    Dagger(Box<Dagger>),
}

impl AnyLearner {
    /// Which algorithm.
    pub fn algo(&self) -> Algo {
        match self {
            AnyLearner::Ppo(_) => Algo::Ppo,
            AnyLearner::A2c(_) => Algo::A2c,
            AnyLearner::Trpo(_) => Algo::Trpo,
            AnyLearner::Td3(_) => Algo::Td3,
            AnyLearner::Dagger(_) => Algo::Dagger,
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
            AnyLearner::Dagger(l) => l.round(slots, run, &cfg.dagger, at),
        }
    }

    /// The deployable policy now.
    pub fn policy(&self, cfg: &Config) -> PolicySnapshot {
        match self {
            AnyLearner::Ppo(l) => l.policy(&cfg.ppo),
            AnyLearner::A2c(l) => l.policy(&cfg.a2c),
            AnyLearner::Trpo(l) => l.policy(&cfg.trpo),
            AnyLearner::Td3(l) => l.policy(&cfg.td3),
            AnyLearner::Dagger(l) => l.policy(&cfg.dagger),
        }
    }

    /// Whether every learned parameter is finite.
    pub fn finite(&self) -> bool {
        match self {
            AnyLearner::Ppo(l) => l.finite(),
            AnyLearner::A2c(l) => l.finite(),
            AnyLearner::Trpo(l) => l.finite(),
            AnyLearner::Td3(l) => l.finite(),
            AnyLearner::Dagger(l) => l.finite(),
        }
    }

    /// Sets the actor of a fresh learner to `init`'s (its critic, if any, stays fresh): the
    /// start of a fine-tuning run. Fails with the reason when the policy was trained against
    /// another observation encoder, the widths differ or the algorithm cannot start from a
    /// policy.
    pub fn start_from(&mut self, init: &PolicySnapshot, cfg: &Config) -> Result<(), String> {
        if init.encoder_version != runtime::observation::ENCODER_VERSION {
            return Err(format!(
                "trained against observation encoder version {}, this build has {}",
                init.encoder_version,
                runtime::observation::ENCODER_VERSION
            ));
        }
        let (actor, hidden) = match self {
            AnyLearner::Ppo(l) => (&mut l.ac.actor, &cfg.ppo.net.actor_hidden),
            AnyLearner::A2c(l) => (&mut l.ac.actor, &cfg.a2c.net.actor_hidden),
            AnyLearner::Trpo(l) => (&mut l.ac.actor, &cfg.trpo.net.actor_hidden),
            AnyLearner::Dagger(l) => (&mut l.actor, &cfg.dagger.actor_hidden),
            AnyLearner::Td3(_) => {
                return Err("td3 starts from fresh networks only (its target networks and critics would not match)".into())
            }
        };
        ShapeError::net(
            "its actor",
            &init.actor,
            runtime::observation::OBS_DIM,
            hidden,
            runtime::action::ACTION_DIM,
        )
        .map_err(|e| e.0)?;
        *actor = init.actor.clone();
        if let AnyLearner::Ppo(l) = self {
            // The anchor `ppo.anchor_coef` pulls toward.
            l.anchor = Some(init.actor.clone());
        }
        Ok(())
    }

    /// Whether a restored state fits `cfg`.
    pub fn check(&self, cfg: &Config) -> Result<(), ShapeError> {
        match self {
            AnyLearner::Ppo(l) => l.check(&cfg.ppo),
            AnyLearner::A2c(l) => l.check(&cfg.a2c),
            AnyLearner::Trpo(l) => l.check(&cfg.trpo),
            AnyLearner::Td3(l) => l.check(&cfg.td3),
            AnyLearner::Dagger(l) => l.check(&cfg.dagger),
        }
    }
}
