//! A config file: read (size-capped, UTF-8, TOML), checked and written. The schema itself,
//! [`Config`] (`[run]`, one table per algorithm, `[reward]`), is the algorithm registry's
//! ([`super::algo`]); its shared parts, the range checks and the `[run]` table, are
//! [`super::schema`], the network and Adam settings the algorithms' tables flatten are
//! [`super::setup`].
//!
//! Unknown keys are errors, naming the keys the table takes; missing keys take the
//! documented defaults. Files written for the earlier two schemas (a `[common]` table, or
//! PPO's schedule keys inside `[ppo]` counted in updates) are refused with a message that
//! says what to rename.

use super::algo::{Algo, Config};
use super::schema::ConfigError;
use std::path::Path;
use world::scenario::Scenario;

/// The largest config file read (the shipped ones are under 3 KiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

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

/// The first key of an algorithm's table that the table does not take, in serde's words:
/// unknown field \`x\`, expected one of \`a\`, \`b\`, .. serde names the keys it expected
/// only for a table without flattened parts, and the algorithms' tables flatten the shared
/// settings ([`super::setup`]); this names them again, in the order a written config (the
/// defaults') lists them.
fn unknown_key(value: &toml::Value) -> Option<String> {
    let given = value.as_table()?;
    let written = Config::default().to_toml();
    Algo::ALL.into_iter().find_map(|algo| {
        let table = given.get(algo.name())?.as_table()?;
        let header = format!("[{}]", algo.name());
        let known: Vec<&str> = written
            .lines()
            .skip_while(|l| *l != header)
            .skip(1)
            .take_while(|l| !l.starts_with('['))
            .filter_map(|l| l.split_once(" = ").map(|(k, _)| k))
            .collect();
        let key = table.keys().find(|k| !known.contains(&k.as_str()))?;
        let expected: Vec<String> = known.iter().map(|k| format!("`{k}`")).collect();
        Some(format!(
            "unknown field `{key}`, expected one of {}",
            expected.join(", ")
        ))
    })
}

impl Config {
    /// Parses and validates a TOML config (`path` only names it in errors).
    pub fn parse(text: &str, path: Option<&Path>) -> Result<Config, ConfigError> {
        let path = path.map(|p| p.display().to_string());
        if let Ok(v) = text.parse::<toml::Value>() {
            if let Some(why) = renamed(&v).or_else(|| unknown_key(&v)) {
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
    fn an_unknown_key_names_the_keys_of_its_table_flattened_parts_included() {
        // The message serde gave before the shared settings were flattened into the table.
        let e = Config::parse("[a2c]\nlr = 1e-3\nlearning_rate = 1e-3\n", None)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "config: unknown field `learning_rate`, expected one of `num_envs`, `n_steps`, \
             `gamma`, `gae_lambda`, `lr`, `vf_coef`, `ent_coef`, `max_grad_norm`, `norm_adv`, \
             `actor_hidden`, `critic_hidden`, `log_std_init`, `reward_scale`"
        );
        let e = Config::parse("[ppo]\nadam_beta3 = 0.5\n", Some(Path::new("c.toml")))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("config c.toml: unknown field `adam_beta3`, expected one of `num_envs`, `rollout_steps`,")
                && e.contains("`max_grad_norm`, `adam_beta1`, `adam_beta2`, `adam_eps`, `norm_adv`")
                && e.ends_with("`reward_scale`, `anchor_coef`, `quant_aware`"),
            "{e}"
        );
        // A table without flattened parts gets serde's own message, the same.
        let e = Config::parse("[td3]\nlog_std_init = -1.0\n", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(
                "config: unknown field `log_std_init`, expected one of `num_envs`, `buffer`,"
            ),
            "{e}"
        );
        // Every key a written config holds is known.
        let c = Config::default();
        assert_eq!(Config::parse(&c.to_toml(), None).unwrap(), c);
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
            "models/default/config.toml",
            "models/default-dagger/config.toml",
            "models/dense/config.toml",
        ] {
            Config::from_file(&root.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        }
        // A run of this schema's writes its config back key for key, in the order it was
        // written: the flattened settings ([`super::setup`]) stand where their keys always
        // stood. (models/dense predates the replay keys, so its written form has more.)
        for f in [
            "models/default/config.toml",
            "models/default-dagger/config.toml",
        ] {
            let text = std::fs::read_to_string(root.join(f)).unwrap();
            let body: String = text
                .lines()
                .skip_while(|l| l.starts_with('#'))
                .map(|l| format!("{l}\n"))
                .collect();
            assert_eq!(Config::parse(&text, None).unwrap().to_toml(), body, "{f}");
        }
        // Written for the earlier schema: refused with what to rename.
        let e = Config::from_file(&root.join("models/ppo-mixture/config.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("moved to the `[run]` table"), "{e}");
    }
}
