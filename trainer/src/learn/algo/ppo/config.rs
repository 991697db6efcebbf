//! Every PPO hyperparameter in one place (the `[ppo]` table of [`crate::learn::Config`]),
//! with its default and the reason for it (docs/training.md explains how each default was
//! read from the paper's Table 1). The schedule of evaluations, checkpoints and the curve,
//! and the training mixture, are the `[run]` table every algorithm shares.

pub use crate::learn::schema::Schedule;
use crate::learn::schema::{
    check_nonneg, check_pos, check_range, check_rollout_steps, check_unit, invalid, ConfigError,
    RunConfig,
};
use crate::learn::setup::{AdamSettings, Networks};
use serde::{Deserialize, Serialize};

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
    /// Adam's constants (`adam_beta1`, `adam_beta2`, `adam_eps`).
    #[serde(flatten)]
    pub adam: AdamSettings,
    /// Normalise advantages per minibatch.
    pub norm_adv: bool,
    /// Stop the epochs of an update early once the approximate KL exceeds this (0 = never).
    pub target_kl: f32,
    /// The actor-critic (`actor_hidden`, `critic_hidden`, `log_std_init`).
    #[serde(flatten)]
    pub net: Networks,
    /// Rewards are multiplied by this for learning (returns of about +-100 become +-10);
    /// reported returns are unscaled.
    pub reward_scale: f32,
    /// Weight of the anchor: the squared distance between the actor's mean and the mean of
    /// the policy the run started from (`run.init`), summed over the action components and
    /// averaged over the minibatch (0 = none). With both policies' standard deviation
    /// `sigma` it is `2 sigma^2` times their KL divergence. A fine-tuning run otherwise
    /// forgets what the distillation taught on the layouts it draws least (the anchored
    /// fine-tunings in docs/log/training-runs.md).
    pub anchor_coef: f32,
    /// Quantisation-aware training: the actor flies, and its gradients are taken, with its
    /// weights rounded onto the int8 grid of `trainer export --quantize int8` (the float
    /// weights take the step: the straight-through estimator), and the saved policy is the
    /// rounded one, so what the run selects is what the blob flies.
    pub quant_aware: bool,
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
            adam: AdamSettings::PPO_REFERENCE,
            norm_adv: true,
            target_kl: 0.0,
            net: Networks::default(),
            reward_scale: 0.1,
            anchor_coef: 0.0,
            quant_aware: false,
        }
    }
}

impl PpoConfig {
    /// Checks every value's range, and that an anchor has the policy `run.init` to anchor
    /// to.
    pub fn validate(&self, run: &RunConfig) -> Result<(), ConfigError> {
        check_range("ppo.num_envs", self.num_envs, 1, 1024)?;
        check_rollout_steps("ppo.rollout_steps", self.rollout_steps, self.num_envs)?;
        check_range("ppo.minibatch", self.minibatch, 1, self.rollout_steps)?;
        check_range("ppo.epochs", self.epochs, 1, 1000)?;
        check_unit("ppo.gamma", self.gamma)?;
        check_unit("ppo.gae_lambda", self.gae_lambda)?;
        check_pos("ppo.lr", self.lr)?;
        if self.lr > 1.0 {
            return Err(invalid("ppo.lr", self.lr, "must be in (0, 1]"));
        }
        check_unit("ppo.lr_final_frac", self.lr_final_frac)?;
        if !(self.clip.is_finite() && self.clip > 0.0 && self.clip < 1.0) {
            return Err(invalid("ppo.clip", self.clip, "must be in (0, 1)"));
        }
        check_unit("ppo.clip_final_frac", self.clip_final_frac)?;
        if self.clip_final_frac == 0.0 {
            return Err(invalid(
                "ppo.clip_final_frac",
                self.clip_final_frac,
                "must be in (0, 1]",
            ));
        }
        check_nonneg("ppo.vf_coef", self.vf_coef)?;
        check_nonneg("ppo.ent_coef", self.ent_coef)?;
        check_nonneg("ppo.target_kl", self.target_kl)?;
        check_pos("ppo.max_grad_norm", self.max_grad_norm)?;
        self.adam.validate("ppo")?;
        self.net.validate("ppo")?;
        check_nonneg("ppo.anchor_coef", self.anchor_coef)?;
        check_pos("ppo.reward_scale", self.reward_scale)?;
        if self.anchor_coef > 0.0 && run.init.is_empty() {
            return Err(invalid(
                "ppo.anchor_coef",
                self.anchor_coef,
                "needs run.init, the policy to anchor to",
            ));
        }
        Ok(())
    }
}
#[cfg(test)]
mod tests {
    use crate::learn::Config;

    #[test]
    fn partial_config_fills_defaults_and_bad_values_are_errors() {
        let c = Config::parse(
            "[ppo]\nlr = 1e-3\nactor_hidden = [48, 48]\n[reward]\napproach = \"shaped\"\n",
            None,
        )
        .unwrap();
        assert_eq!(c.ppo.lr, 1e-3);
        assert_eq!(c.ppo.net.actor_hidden, vec![48, 48]);
        assert_eq!(c.ppo.minibatch, super::PpoConfig::default().minibatch);
        let e = Config::parse("[ppo]\nrollout_steps = 100\nnum_envs = 8\n", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ppo.rollout_steps"), "{e}");
        for bad in [
            "[ppo]\ngamma = 1.5\n",
            "[ppo]\nminibatch = 0\n",
            "[ppo]\nactor_hidden = [0]\n",
            "[ppo]\nadam_beta2 = 1.0\n",
            "[ppo]\nclip = nan\n",
        ] {
            assert!(Config::parse(bad, None).is_err(), "{bad}");
        }
    }
}
