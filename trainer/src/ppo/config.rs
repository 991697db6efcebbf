//! Every PPO hyperparameter in one place, with its default and the reason for it
//! (docs/training.md explains how each default was read from the paper's Table 1).
//!
//! A training config is TOML: a `[ppo]` table (this struct) and a `[reward]` table
//! ([`RewardConfig`]). Unknown keys are errors; missing keys take the defaults below.

use crate::reward::RewardConfig;
use serde::{Deserialize, Serialize};

/// How the learning rate and the clip value move over training (the paper's "adaptive
/// learning rate and adaptive clip value": kept high early, reduced later).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// Constant at the initial value.
    Constant,
    /// Linear from the initial value at step 0 to `initial * final_frac` at the last step.
    Linear,
}

/// How the training mixture picks a scenario for each episode.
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

/// PPO hyperparameters (the `[ppo]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Parallel environments; the rollout is split evenly over them.
    pub num_envs: usize,
    /// Environment steps per rollout, over all environments (paper: 2048).
    pub rollout_steps: usize,
    /// Optimisation epochs over each rollout.
    pub epochs: usize,
    /// Minibatch size (paper: 64).
    pub minibatch: usize,
    /// Discount.
    pub gamma: f32,
    /// GAE lambda.
    pub gae_lambda: f32,
    /// Initial Adam learning rate (paper: 3e-4).
    pub lr: f32,
    /// Learning-rate schedule.
    pub lr_schedule: Schedule,
    /// Final learning rate as a fraction of `lr` (linear schedule).
    pub lr_final_frac: f32,
    /// Initial PPO clip value epsilon (paper: 0.2).
    pub clip: f32,
    /// Clip-value schedule.
    pub clip_schedule: Schedule,
    /// Final clip value as a fraction of `clip` (linear schedule).
    pub clip_final_frac: f32,
    /// Clip the value loss around the old value estimate (PPO2 style).
    pub clip_value_loss: bool,
    /// Value-loss coefficient.
    pub vf_coef: f32,
    /// Entropy bonus coefficient (paper: 0.01).
    pub ent_coef: f32,
    /// Global gradient-norm clip over actor, critic and log-std.
    pub max_grad_norm: f32,
    /// Adam beta1.
    pub adam_beta1: f32,
    /// Adam beta2.
    pub adam_beta2: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Normalise advantages per minibatch.
    pub norm_adv: bool,
    /// Stop the epochs of an update early once the approximate KL exceeds this (0 = never).
    pub target_kl: f32,
    /// Actor hidden widths (tanh).
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths (tanh).
    pub critic_hidden: Vec<usize>,
    /// Initial state-independent log standard deviation of every action component.
    pub log_std_init: f32,
    /// Rewards are multiplied by this for learning (returns of about +-100 become +-10);
    /// reported returns are unscaled.
    pub reward_scale: f32,
    /// Evaluate the deterministic policy every this many updates (0 = only at the end).
    pub eval_every: usize,
    /// Evaluation episodes per scenario (seeds `EVAL_SEED_BASE ..`).
    pub eval_episodes: usize,
    /// Write last.ckpt and curve.csv every this many updates (and at the end).
    pub checkpoint_every: usize,
    /// Episodes in the moving window of the curve's mean return and MCR.
    pub curve_window: usize,
    /// How scenarios of a mixture are picked.
    pub curriculum: Curriculum,
    /// Fraction of training over which the progressive curriculum unlocks every scenario.
    pub curriculum_ramp: f32,
    /// Relative weight of each scenario of the set (empty = equal).
    pub mix_weights: Vec<f32>,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            // Two cores: 8 environments of 256 steps each keep both busy and the rollout at
            // the paper's 2048 steps.
            num_envs: 8,
            rollout_steps: 2048,
            // CleanRL's continuous-control default; the paper's table shows no epoch count
            // that can be read as one with confidence.
            epochs: 10,
            minibatch: 64,
            // Episodes last up to 500 steps and the success bonus comes at the end of
            // ~400: a horizon of 1 / (1 - 0.995) = 200 steps still sees it from the ring.
            gamma: 0.995,
            gae_lambda: 0.95,
            lr: 3e-4,
            lr_schedule: Schedule::Linear,
            lr_final_frac: 0.1,
            clip: 0.2,
            clip_schedule: Schedule::Linear,
            clip_final_frac: 0.5,
            clip_value_loss: false,
            vf_coef: 0.5,
            ent_coef: 0.01,
            max_grad_norm: 0.5,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            // As in the PPO reference implementations (not torch's 1e-8).
            adam_eps: 1e-5,
            norm_adv: true,
            target_kl: 0.0,
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            // std 0.61: actions live in [-1, 1], a unit std would saturate half the samples.
            log_std_init: -0.5,
            reward_scale: 0.1,
            eval_every: 10,
            eval_episodes: 50,
            checkpoint_every: 10,
            curve_window: 100,
            curriculum: Curriculum::Mixture,
            curriculum_ramp: 0.5,
            mix_weights: Vec::new(),
        }
    }
}

/// A whole training config file: `[ppo]` and `[reward]`.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// Reward constants.
    pub reward: RewardConfig,
}

/// A config value that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// TOML syntax, unknown key or wrong type.
    #[error("training config: {0}")]
    Parse(String),
    /// A value outside its allowed range.
    #[error("training config: `{field}` = {value}: {why}")]
    Invalid {
        /// The key.
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        why: &'static str,
    },
}

impl TrainConfig {
    /// Parses and validates a TOML config.
    pub fn from_toml_str(text: &str) -> Result<TrainConfig, ConfigError> {
        let c: TrainConfig = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// The config as TOML (every key, so the file records all values used).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# unserialisable config: {e}\n"))
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let p = &self.ppo;
        let bad = |field, value: &dyn std::fmt::Display, why| {
            Err(ConfigError::Invalid {
                field,
                value: value.to_string(),
                why,
            })
        };
        let unit = |v: f32| v.is_finite() && (0.0..=1.0).contains(&v);
        let pos = |v: f32| v.is_finite() && v > 0.0;
        if p.num_envs == 0 || p.num_envs > 1024 {
            return bad("num_envs", &p.num_envs, "must be 1..=1024");
        }
        if p.rollout_steps == 0 || p.rollout_steps % p.num_envs != 0 {
            return bad(
                "rollout_steps",
                &p.rollout_steps,
                "must be a positive multiple of num_envs",
            );
        }
        if p.rollout_steps > 1 << 22 {
            return bad("rollout_steps", &p.rollout_steps, "must be at most 4194304");
        }
        if p.minibatch == 0 || p.minibatch > p.rollout_steps {
            return bad("minibatch", &p.minibatch, "must be 1..=rollout_steps");
        }
        if p.epochs == 0 || p.epochs > 1000 {
            return bad("epochs", &p.epochs, "must be 1..=1000");
        }
        if !unit(p.gamma) {
            return bad("gamma", &p.gamma, "must be in [0, 1]");
        }
        if !unit(p.gae_lambda) {
            return bad("gae_lambda", &p.gae_lambda, "must be in [0, 1]");
        }
        if !pos(p.lr) || p.lr > 1.0 {
            return bad("lr", &p.lr, "must be in (0, 1]");
        }
        if !unit(p.lr_final_frac) {
            return bad("lr_final_frac", &p.lr_final_frac, "must be in [0, 1]");
        }
        if !pos(p.clip) || p.clip >= 1.0 {
            return bad("clip", &p.clip, "must be in (0, 1)");
        }
        if !unit(p.clip_final_frac) || p.clip_final_frac == 0.0 {
            return bad("clip_final_frac", &p.clip_final_frac, "must be in (0, 1]");
        }
        for (f, v) in [
            ("vf_coef", p.vf_coef),
            ("ent_coef", p.ent_coef),
            ("target_kl", p.target_kl),
        ] {
            if !v.is_finite() || v < 0.0 {
                return bad(f, &v, "must be finite and >= 0");
            }
        }
        if !pos(p.max_grad_norm) {
            return bad("max_grad_norm", &p.max_grad_norm, "must be > 0");
        }
        if !unit(p.adam_beta1) || p.adam_beta1 == 1.0 {
            return bad("adam_beta1", &p.adam_beta1, "must be in [0, 1)");
        }
        if !unit(p.adam_beta2) || p.adam_beta2 == 1.0 {
            return bad("adam_beta2", &p.adam_beta2, "must be in [0, 1)");
        }
        if !pos(p.adam_eps) {
            return bad("adam_eps", &p.adam_eps, "must be > 0");
        }
        for (f, h) in [
            ("actor_hidden", &p.actor_hidden),
            ("critic_hidden", &p.critic_hidden),
        ] {
            if h.len() > 8 || h.iter().any(|&w| w == 0 || w > 4096) {
                return bad(f, &format!("{h:?}"), "at most 8 layers of width 1..=4096");
            }
        }
        if !p.log_std_init.is_finite() || !(-5.0..=2.0).contains(&p.log_std_init) {
            return bad("log_std_init", &p.log_std_init, "must be in [-5, 2]");
        }
        if !pos(p.reward_scale) {
            return bad("reward_scale", &p.reward_scale, "must be > 0");
        }
        if p.eval_episodes == 0 || p.eval_episodes > 100_000 {
            return bad("eval_episodes", &p.eval_episodes, "must be 1..=100000");
        }
        if p.checkpoint_every == 0 {
            return bad("checkpoint_every", &p.checkpoint_every, "must be >= 1");
        }
        if p.curve_window == 0 {
            return bad("curve_window", &p.curve_window, "must be >= 1");
        }
        if !pos(p.curriculum_ramp) || p.curriculum_ramp > 1.0 {
            return bad("curriculum_ramp", &p.curriculum_ramp, "must be in (0, 1]");
        }
        if p.mix_weights.iter().any(|w| !w.is_finite() || *w < 0.0)
            || (!p.mix_weights.is_empty() && p.mix_weights.iter().all(|w| *w == 0.0))
        {
            return bad(
                "mix_weights",
                &format!("{:?}", p.mix_weights),
                "finite, >= 0, not all zero",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let c = TrainConfig::default();
        let back = TrainConfig::from_toml_str(&c.to_toml()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn partial_config_fills_defaults_and_bad_values_are_errors() {
        let c = TrainConfig::from_toml_str(
            "[ppo]\nlr = 1e-3\nactor_hidden = [48, 48]\n[reward]\napproach = \"shaped\"\n",
        )
        .unwrap();
        assert_eq!(c.ppo.lr, 1e-3);
        assert_eq!(c.ppo.actor_hidden, vec![48, 48]);
        assert_eq!(c.ppo.minibatch, PpoConfig::default().minibatch);
        assert!(TrainConfig::from_toml_str("[ppo]\nlearning_rate = 1.0\n").is_err());
        let e = TrainConfig::from_toml_str("[ppo]\nrollout_steps = 100\nnum_envs = 8\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rollout_steps"), "{e}");
        assert!(TrainConfig::from_toml_str("[ppo]\ngamma = 1.5\n").is_err());
        assert!(TrainConfig::from_toml_str("[ppo]\nminibatch = 0\n").is_err());
        assert!(TrainConfig::from_toml_str("[ppo]\nactor_hidden = [0]\n").is_err());
    }
}
