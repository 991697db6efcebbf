//! The one training-config schema, shared by every algorithm (its shared parts, the range
//! checks and the `[run]` table, are [`super::schema`]).
//!
//! A config file is TOML with a `[run]` table ([`RunConfig`]: what the driver does the same
//! way for every algorithm, counted in environment steps), one table per algorithm (`[ppo]`,
//! `[a2c]`, `[trpo]`, `[td3]`, `[dagger]`: what is distinctive about it) and `[reward]`. A run reads the
//! `[run]` table, its own algorithm's table and `[reward]`; the other tables may be present
//! (one file can serve a comparison) and are validated all the same. Unknown keys are
//! errors; missing keys take the documented defaults. Files written for the earlier two
//! schemas (a `[common]` table, or PPO's schedule keys inside `[ppo]` counted in updates)
//! are refused with a message that says what to rename.

use super::a2c::A2cConfig;
use super::dagger::DaggerConfig;
use super::ppo::PpoConfig;
use super::schema::invalid;
pub use super::schema::{ConfigError, Curriculum, RunConfig};
use super::td3::Td3Config;
use super::trpo::TrpoConfig;
use crate::reward::RewardConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;
use world::airframe::AirframeTable;
use world::scenario::Scenario;

/// The largest config file read (the shipped ones are under 3 KiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// A whole training config: `[run]`, one table per algorithm, `[reward]`.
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

/// Keys of the earlier schemas and what became of them.
const MOVED_FROM_PPO: [(&str, &str); 7] = [
    (
        "eval_every",
        "counted in environment steps: updates x rollout_steps",
    ),
    (
        "checkpoint_every",
        "counted in environment steps: updates x rollout_steps",
    ),
    ("eval_episodes", "unchanged"),
    ("curve_window", "unchanged"),
    ("curriculum", "unchanged"),
    ("curriculum_ramp", "unchanged"),
    ("mix_weights", "unchanged"),
];

/// A message for a key of an earlier schema, if `value` has one.
fn renamed(value: &toml::Value) -> Option<String> {
    let t = value.as_table()?;
    if t.contains_key("common") {
        return Some(
            "the `[common]` table is now `[run]` (same keys, all in environment steps)".into(),
        );
    }
    let ppo = t.get("ppo")?.as_table()?;
    MOVED_FROM_PPO.iter().find_map(|(k, how)| {
        ppo.get(*k)
            .map(|v| format!("`ppo.{k}` = {v} moved to the `[run]` table as `run.{k}` ({how})"))
    })
}

impl Config {
    /// Parses and validates a TOML config (`path` only names it in errors).
    pub fn parse(text: &str, path: Option<&Path>) -> Result<Config, ConfigError> {
        let path = path.map(|p| p.display().to_string());
        if let Ok(v) = text.parse::<toml::Value>() {
            if let Some(why) = renamed(&v) {
                return Err(ConfigError::Parse { path, why });
            }
        }
        let c: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path,
            why: e.message().to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Reads and validates a config file.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let bytes = world::files::read_capped(path, MAX_CONFIG_BYTES)?;
        let text = String::from_utf8(bytes).map_err(|_| ConfigError::Parse {
            path: Some(path.display().to_string()),
            why: "not UTF-8 text".into(),
        })?;
        Config::parse(&text, Some(path))
    }

    /// The config as TOML (every key, so a run's config.toml records all values used).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every config value is representable in TOML")
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.run.validate()?;
        self.ppo.validate()?;
        if self.ppo.anchor_coef > 0.0 && self.run.init.is_empty() {
            return Err(invalid(
                "ppo.anchor_coef",
                self.ppo.anchor_coef,
                "needs run.init, the policy to anchor to",
            ));
        }
        self.a2c.validate()?;
        self.trpo.validate()?;
        self.td3.validate()?;
        self.dagger.validate()?;
        self.airframe_override()?;
        Ok(self.reward.validate()?)
    }

    /// The `[airframe]` table's airframe, validated (none without the table).
    pub fn airframe_override(&self) -> Result<Option<runtime::Airframe>, ConfigError> {
        self.airframe
            .as_ref()
            .map(|t| t.resolve())
            .transpose()
            .map_err(|e| ConfigError::Parse {
                path: None,
                why: e.to_string(),
            })
    }

    /// Flies every training scenario with the `[airframe]` table's airframe, if any (the
    /// config overrides the scenario file).
    pub fn apply_airframe(&self, scenarios: &mut [Scenario]) -> Result<(), ConfigError> {
        Scenario::fly_all_with(scenarios.iter_mut(), self.airframe_override()?);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_bad_values_are_errors_naming_the_key() {
        let c = Config::default();
        assert_eq!(Config::parse(&c.to_toml(), None).unwrap(), c);
        let p = Config::parse("[trpo]\nmax_kl = 0.02\n[run]\neval_every = 4096\n", None).unwrap();
        assert_eq!(p.trpo.max_kl, 0.02);
        assert_eq!(p.run.eval_every, 4096);
        for (bad, key) in [
            ("[trpo]\nmax_kl = -1.0\n", "trpo.max_kl"),
            ("[td3]\npolicy_delay = 0\n", "td3.policy_delay"),
            ("[a2c]\nnum_envs = 0\n", "a2c.num_envs"),
            ("[run]\ncurve_every = 0\n", "run.curve_every"),
            ("[run]\nmix_weights = [0.0, 0.0]\n", "run.mix_weights"),
            ("[run]\neval_weights = [1.0, -1.0]\n", "run.eval_weights"),
            ("[run]\nreplay_failures = 1.5\n", "run.replay_failures"),
            ("[run]\nreplay_limit = 0\n", "run.replay_limit"),
            ("[ppo]\nanchor_coef = -1.0\n", "ppo.anchor_coef"),
            ("[ppo]\nanchor_coef = 1.0\n", "ppo.anchor_coef"),
            ("[td3]\nbatch = 0\n", "td3.batch"),
            ("[ppo]\nlr = 2.0\n", "ppo.lr"),
            ("[ppo]\nactor_hidden = []\n", "ppo.actor_hidden"),
        ] {
            let e = Config::parse(bad, None).unwrap_err().to_string();
            assert!(e.contains(key), "{bad}: {e}");
        }
        let e = Config::parse("[ppo]\nlearning_rate = 1e-3\n", None).unwrap_err();
        assert!(e.to_string().contains("learning_rate"), "{e}");
    }

    #[test]
    fn earlier_schemas_are_refused_with_what_to_rename() {
        let e = Config::parse("[common]\neval_every = 2048\n", Some(Path::new("old.toml")))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "config old.toml: the `[common]` table is now `[run]` (same keys, all in environment steps)"
        );
        let e = Config::parse("[ppo]\neval_every = 50\n", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`ppo.eval_every` = 50 moved to the `[run]` table as `run.eval_every` (counted in environment steps: updates x rollout_steps)"),
            "{e}"
        );
        let e = Config::parse("[ppo]\nmix_weights = [1.0]\n", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("run.mix_weights"), "{e}");
    }

    #[test]
    fn shipped_configs_load() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        for f in [
            "configs/paper3.toml",
            "configs/mixture.toml",
            "configs/mixture-random.toml",
            "configs/baselines/paper3.toml",
            "configs/baselines/mixture.toml",
            "configs/dense.toml",
            "configs/default-dagger.toml",
            "configs/default.toml",
        ] {
            Config::from_file(&root.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        }
    }
}
