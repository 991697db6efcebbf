//! The one training-config schema, shared by every algorithm.
//!
//! A config file is TOML with a `[run]` table ([`RunConfig`]: what the driver does the same
//! way for every algorithm, counted in environment steps), one table per algorithm (`[ppo]`,
//! `[a2c]`, `[trpo]`, `[td3]`: what is distinctive about it) and `[reward]`. A run reads the
//! `[run]` table, its own algorithm's table and `[reward]`; the other tables may be present
//! (one file can serve a comparison) and are validated all the same. Unknown keys are
//! errors; missing keys take the documented defaults. Files written for the earlier two
//! schemas (a `[common]` table, or PPO's schedule keys inside `[ppo]` counted in updates)
//! are refused with a message that says what to rename.

use super::a2c::A2cConfig;
use super::ppo::PpoConfig;
use super::td3::Td3Config;
use super::trpo::TrpoConfig;
use crate::reward::RewardConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The largest config file read (the shipped ones are under 3 KiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// How a training set picks the scenario of each episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Curriculum {
    /// Every episode picks from all scenarios of the set, by `mix_weights`.
    Mixture,
    /// Scenarios are unlocked in the order given (e.g. random-1, then -2, ...): at training
    /// progress `p` the first `1 + floor(p / curriculum_ramp * (K - 1))` are in play
    /// (all of them from `p = curriculum_ramp` on), weighted by `mix_weights`.
    Progressive,
}

/// What every run does the same way (the `[run]` table). Step counts are environment
/// steps over all slots; a schedule point falls at the end of the first round that reaches it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Validate the deterministic policy every this many steps (0 = only at the end); the
    /// best validation is kept as policy.ckpt.
    pub eval_every: u64,
    /// Validation episodes per training scenario (seeds `EVAL_SEED_BASE ..`).
    pub eval_episodes: usize,
    /// Rewrite last.ckpt and curve.csv every this many steps (and at the end).
    pub checkpoint_every: u64,
    /// Add a learning-curve row every this many steps (and at the end).
    pub curve_every: u64,
    /// Training episodes in the curve's moving window of return and success.
    pub curve_window: usize,
    /// How scenarios of a training set are picked.
    pub curriculum: Curriculum,
    /// Fraction of training over which the progressive curriculum unlocks every scenario.
    pub curriculum_ramp: f32,
    /// Relative weight of each scenario of the set, in its order (empty = equal).
    pub mix_weights: Vec<f32>,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            // Every 10 rollouts of the paper's 2048 steps.
            eval_every: 20_480,
            eval_episodes: 50,
            checkpoint_every: 20_480,
            // One row per PPO rollout of the paper's size.
            curve_every: 2048,
            curve_window: 100,
            curriculum: Curriculum::Mixture,
            curriculum_ramp: 0.5,
            mix_weights: Vec::new(),
        }
    }
}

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
    /// Reward constants.
    pub reward: RewardConfig,
}

/// A config that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read, or is larger than [`MAX_CONFIG_BYTES`].
    #[error("config {0}")]
    File(#[from] world::files::FileError),
    /// TOML syntax, unknown key or wrong type.
    #[error("config{}: {why}", at(.path))]
    Parse {
        /// The file, when read from one.
        path: Option<String>,
        /// The parser's message.
        why: String,
    },
    /// A key of an earlier schema.
    #[error("config{}: {why}", at(.path))]
    Renamed {
        /// The file, when read from one.
        path: Option<String>,
        /// What to rename.
        why: String,
    },
    /// A value outside its allowed range.
    #[error("config: `{field}` = {value}: {why}")]
    Invalid {
        /// The key, `table.key`.
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        why: &'static str,
    },
    /// A reward constant out of range.
    #[error(transparent)]
    Reward(#[from] crate::reward::RewardError),
    /// `mix_weights` of another length than the training set.
    #[error("mix_weights has {given} entries but the training set has {scenarios} scenarios ({names}): give one weight per scenario in that order, or none for equal weights")]
    MixWeights {
        /// Weights given.
        given: usize,
        /// Scenarios in the set.
        scenarios: usize,
        /// Their names, comma-separated.
        names: String,
    },
}

fn at(path: &Option<String>) -> String {
    path.as_ref().map(|p| format!(" {p}")).unwrap_or_default()
}

/// A [`ConfigError::Invalid`].
pub fn invalid(
    field: &'static str,
    value: impl std::fmt::Display,
    why: &'static str,
) -> ConfigError {
    ConfigError::Invalid {
        field,
        value: value.to_string(),
        why,
    }
}

/// `v` in `[0, 1]`.
pub fn check_unit(field: &'static str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
        return Err(invalid(field, v, "must be in [0, 1]"));
    }
    Ok(())
}

/// `v` finite and `> 0`.
pub fn check_pos(field: &'static str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(invalid(field, v, "must be finite and > 0"));
    }
    Ok(())
}

/// `v` finite and `>= 0`.
pub fn check_nonneg(field: &'static str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(invalid(field, v, "must be finite and >= 0"));
    }
    Ok(())
}

/// `v` in `lo..=hi`.
pub fn check_range(
    field: &'static str,
    v: usize,
    lo: usize,
    hi: usize,
    why: &'static str,
) -> Result<(), ConfigError> {
    if !(lo..=hi).contains(&v) {
        return Err(invalid(field, v, why));
    }
    Ok(())
}

/// Hidden widths: 1 to 8 layers of width 1..=4096.
pub fn check_hidden(field: &'static str, h: &[usize]) -> Result<(), ConfigError> {
    if h.is_empty() || h.len() > 8 || h.iter().any(|&w| w == 0 || w > 4096) {
        return Err(invalid(
            field,
            format!("{h:?}"),
            "1..=8 layers of width 1..=4096",
        ));
    }
    Ok(())
}

/// The initial log-std, in `[-5, 2]`.
pub fn check_log_std(field: &'static str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && (-5.0..=2.0).contains(&v)) {
        return Err(invalid(field, v, "must be in [-5, 2]"));
    }
    Ok(())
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
                return Err(ConfigError::Renamed { path, why });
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
        self.a2c.validate()?;
        self.trpo.validate()?;
        self.td3.validate()?;
        Ok(self.reward.validate()?)
    }
}

impl RunConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "run.eval_episodes",
            self.eval_episodes,
            1,
            100_000,
            "must be 1..=100000",
        )?;
        if self.checkpoint_every == 0 {
            return Err(invalid("run.checkpoint_every", 0, "must be >= 1"));
        }
        if self.curve_every == 0 {
            return Err(invalid("run.curve_every", 0, "must be >= 1"));
        }
        check_range(
            "run.curve_window",
            self.curve_window,
            1,
            1 << 20,
            "must be 1..=1048576",
        )?;
        if !(self.curriculum_ramp.is_finite()
            && self.curriculum_ramp > 0.0
            && self.curriculum_ramp <= 1.0)
        {
            return Err(invalid(
                "run.curriculum_ramp",
                self.curriculum_ramp,
                "must be in (0, 1]",
            ));
        }
        if self.mix_weights.iter().any(|w| !w.is_finite() || *w < 0.0)
            || (!self.mix_weights.is_empty() && self.mix_weights.iter().all(|w| *w == 0.0))
        {
            return Err(invalid(
                "run.mix_weights",
                format!("{:?}", self.mix_weights),
                "finite, >= 0, not all zero",
            ));
        }
        Ok(())
    }

    /// Refuses `mix_weights` of another length than the training set.
    pub fn check_mix_weights(
        &self,
        scenarios: &[world::scenario::Scenario],
    ) -> Result<(), ConfigError> {
        let w = &self.mix_weights;
        if w.is_empty() || w.len() == scenarios.len() {
            return Ok(());
        }
        Err(ConfigError::MixWeights {
            given: w.len(),
            scenarios: scenarios.len(),
            names: scenarios
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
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
        ] {
            Config::from_file(&root.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        }
    }
}
