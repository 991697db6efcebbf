//! The parts of the config schema every algorithm's table builds on: [`ConfigError`], the
//! range checks, and the `[run]` table ([`RunConfig`]: what the driver and the slots do the
//! same way for every algorithm). The whole file's schema is [`super::algo::Config`].

use serde::{Deserialize, Serialize};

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

/// How a learning rate (or PPO's clip value) moves over training (the paper's "adaptive
/// learning rate and adaptive clip value": kept high early, reduced later).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// Constant at the initial value.
    Constant,
    /// Linear from the initial value at step 0 to `initial * final_frac` at the last step.
    Linear,
}

impl Schedule {
    /// The value at training `progress` (0..1) of one that starts at `initial`.
    pub fn at(self, initial: f32, final_frac: f32, progress: f32) -> f32 {
        match self {
            Schedule::Constant => initial,
            Schedule::Linear => initial * (1.0 - (1.0 - final_frac) * progress.clamp(0.0, 1.0)),
        }
    }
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
    /// Probability that a slot's next episode replays the oldest layout it failed (the
    /// same scenario and episode seed, so the same drawn belt) instead of a fresh draw,
    /// when it has one queued (0 = never: prioritised replay of failures off).
    pub replay_failures: f32,
    /// Times a failed layout is replayed (while it keeps failing) before it is dropped.
    pub replay_limit: u32,
    /// Relative weight of each scenario in the validation score that picks policy.ckpt, in
    /// the set's order (empty = equal).
    pub eval_weights: Vec<f32>,
    /// Start the actor from this policy (a `policy.ckpt` or `last.ckpt` of another run, e.g.
    /// a distilled one) instead of fresh weights; empty: fresh. Read when the run starts,
    /// not on resume (the state then holds the networks).
    pub init: String,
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
            replay_failures: 0.0,
            replay_limit: 3,
            eval_weights: Vec::new(),
            init: String::new(),
        }
    }
}

/// A config that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read, or is larger than [`super::config::MAX_CONFIG_BYTES`].
    #[error("config {0}")]
    File(#[from] world::files::FileError),
    /// TOML syntax, unknown key, wrong type, or a key of an earlier schema (the message
    /// says what to rename).
    #[error("config{}: {why}", at(.path))]
    Parse {
        /// The file, when read from one.
        path: Option<String>,
        /// The parser's message.
        why: String,
    },
    /// A value outside its allowed range.
    #[error("config: `{field}` = {value}: {why}")]
    Invalid {
        /// The key, `table.key`.
        field: String,
        /// The value given.
        value: String,
        /// What is allowed.
        why: String,
    },
    /// A reward constant out of range.
    #[error(transparent)]
    Reward(#[from] crate::reward::RewardError),
    /// `mix_weights` or `eval_weights` of another length than the training set.
    #[error("{key} has {given} entries but the training set has {scenarios} scenarios ({names}): give one weight per scenario in that order, or none for equal weights")]
    WeightCount {
        /// Which key, `run.mix_weights` or `run.eval_weights`.
        key: &'static str,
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
pub fn invalid(field: &str, value: impl std::fmt::Display, why: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        field: field.to_string(),
        value: value.to_string(),
        why: why.into(),
    }
}

/// `v` in `[0, 1]`.
pub fn check_unit(field: &str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
        return Err(invalid(field, v, "must be in [0, 1]"));
    }
    Ok(())
}

/// `v` finite and `> 0`.
pub fn check_pos(field: &str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(invalid(field, v, "must be finite and > 0"));
    }
    Ok(())
}

/// `v` finite and `>= 0`.
pub fn check_nonneg(field: &str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(invalid(field, v, "must be finite and >= 0"));
    }
    Ok(())
}

/// `v` in `lo..=hi` (the message says `must be lo..=hi`).
pub fn check_range(field: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    if !(lo..=hi).contains(&v) {
        return Err(invalid(field, v, format!("must be {lo}..={hi}")));
    }
    Ok(())
}

/// An on-policy rollout of `steps` over `envs` slots: a positive multiple of `envs` (each
/// slot flies the same share), at most 2^22.
pub fn check_rollout_steps(field: &str, steps: usize, envs: usize) -> Result<(), ConfigError> {
    if steps == 0 || steps % envs != 0 || steps > 1 << 22 {
        return Err(invalid(
            field,
            steps,
            "must be a positive multiple of num_envs, at most 4194304",
        ));
    }
    Ok(())
}

/// Hidden widths: 1 to 8 layers of width 1..=4096.
pub fn check_hidden(field: &str, h: &[usize]) -> Result<(), ConfigError> {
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
pub fn check_log_std(field: &str, v: f32) -> Result<(), ConfigError> {
    if !(v.is_finite() && (-5.0..=2.0).contains(&v)) {
        return Err(invalid(field, v, "must be in [-5, 2]"));
    }
    Ok(())
}

impl RunConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("run.eval_episodes", self.eval_episodes, 1, 100_000)?;
        if self.checkpoint_every == 0 {
            return Err(invalid("run.checkpoint_every", 0, "must be >= 1"));
        }
        if self.curve_every == 0 {
            return Err(invalid("run.curve_every", 0, "must be >= 1"));
        }
        check_range("run.curve_window", self.curve_window, 1, 1 << 20)?;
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
        check_weights("run.mix_weights", &self.mix_weights)?;
        check_weights("run.eval_weights", &self.eval_weights)?;
        check_unit("run.replay_failures", self.replay_failures)?;
        check_range("run.replay_limit", self.replay_limit as usize, 1, 1000)?;
        Ok(())
    }

    /// Refuses `mix_weights` or `eval_weights` of another length than the training set.
    pub fn check_weight_counts(
        &self,
        scenarios: &[world::scenario::Scenario],
    ) -> Result<(), ConfigError> {
        for (key, w) in [
            ("run.mix_weights", &self.mix_weights),
            ("run.eval_weights", &self.eval_weights),
        ] {
            if !(w.is_empty() || w.len() == scenarios.len()) {
                return Err(ConfigError::WeightCount {
                    key,
                    given: w.len(),
                    scenarios: scenarios.len(),
                    names: scenarios
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        }
        Ok(())
    }
}

/// Scenario weights: finite, `>= 0`, not all zero (or none).
fn check_weights(field: &str, w: &[f32]) -> Result<(), ConfigError> {
    if w.iter().any(|w| !w.is_finite() || *w < 0.0)
        || (!w.is_empty() && w.iter().all(|w| *w == 0.0))
    {
        return Err(invalid(
            field,
            format!("{w:?}"),
            "finite, >= 0, not all zero",
        ));
    }
    Ok(())
}
