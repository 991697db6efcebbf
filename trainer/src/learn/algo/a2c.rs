//! Advantage actor-critic (Mnih et al. 2016, synchronous form as in OpenAI Baselines and
//! Stable-Baselines3): `num_envs` slots each fly `n_steps`, advantages by GAE (lambda 1 is
//! the classic n-step return), then *one* gradient step on
//! `-mean(A log pi(a|s)) + vf_coef * mean((V - R)^2) - ent_coef * H`.
//!
//! The networks, initialisation, rollout and optimiser are the ones every learner shares
//! ([`crate::learn::setup`], [`crate::learn::gaussian`], [`crate::learn::rollout`],
//! [`crate::nn`]); Adam instead of RMSprop (SB3's default) so that all learners share one
//! optimiser.

use crate::checkpoint::PolicySnapshot;
use crate::learn::gaussian::{clip_grad_norm, grad_slices, param_slices, pg_grads, ActorCritic};
use crate::learn::learner::{Learner, Progress, Round, ShapeError, Stats};
use crate::learn::rollout::{collect, normalize, Batch, RolloutCfg, Slot};
use crate::learn::schema::{
    check_nonneg, check_pos, check_range, check_unit, ConfigError, RunConfig,
};
use crate::learn::setup::{AdamOver, AdamSettings, Fresh, Networks};
use crate::nn::{backward_batch, forward_batch, Adam, Grads, Tape};
use runtime::action::ACTION_DIM;
use serde::{Deserialize, Serialize};
use world::scenario::ScenarioError;

/// A2C hyperparameters (the `[a2c]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct A2cConfig {
    /// Parallel environment slots.
    pub num_envs: usize,
    /// Steps per slot per update (SB3: 5; 16 here so that an update sees 128 samples).
    pub n_steps: usize,
    /// Discount (PPO's).
    pub gamma: f32,
    /// GAE lambda (1 = n-step returns, the classic A2C estimator).
    pub gae_lambda: f32,
    /// Adam learning rate (SB3: 7e-4).
    pub lr: f32,
    /// Value-loss coefficient.
    pub vf_coef: f32,
    /// Entropy coefficient (the paper's 0.01).
    pub ent_coef: f32,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Normalise advantages per update (SB3: off).
    pub norm_adv: bool,
    /// The actor-critic (`actor_hidden`, `critic_hidden`, `log_std_init`), PPO's defaults.
    #[serde(flatten)]
    pub net: Networks,
    /// Learning-side reward multiplier (PPO's).
    pub reward_scale: f32,
}

impl Default for A2cConfig {
    fn default() -> Self {
        A2cConfig {
            num_envs: 8,
            n_steps: 16,
            gamma: 0.995,
            gae_lambda: 1.0,
            lr: 7e-4,
            vf_coef: 0.5,
            ent_coef: 0.01,
            max_grad_norm: 0.5,
            norm_adv: false,
            net: Networks::default(),
            reward_scale: 0.1,
        }
    }
}

impl A2cConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("a2c.num_envs", self.num_envs, 1, 1024)?;
        check_range("a2c.n_steps", self.n_steps, 1, 1 << 16)?;
        check_unit("a2c.gamma", self.gamma)?;
        check_unit("a2c.gae_lambda", self.gae_lambda)?;
        check_pos("a2c.lr", self.lr)?;
        check_nonneg("a2c.vf_coef", self.vf_coef)?;
        check_nonneg("a2c.ent_coef", self.ent_coef)?;
        check_pos("a2c.max_grad_norm", self.max_grad_norm)?;
        self.net.validate("a2c")?;
        check_pos("a2c.reward_scale", self.reward_scale)
    }
}

/// The A2C learner: the actor-critic and Adam over all of it (scratch not saved).
#[derive(Serialize, Deserialize)]
pub struct A2c {
    /// Networks.
    pub ac: ActorCritic,
    opt: Adam,
    #[serde(skip)]
    tape_a: Tape,
    #[serde(skip)]
    tape_c: Tape,
    #[serde(skip)]
    batch: Batch,
}

impl A2c {
    /// Fresh networks from the learner's stream of `seed`, Adam over all of them with the
    /// PPO reference implementations' constants.
    pub fn new(cfg: &A2cConfig, seed: u64) -> A2c {
        let Fresh { ac, adam, .. } =
            cfg.net
                .fresh(seed, AdamSettings::PPO_REFERENCE, AdamOver::ActorCritic);
        A2c {
            opt: adam,
            ac,
            tape_a: Tape::default(),
            tape_c: Tape::default(),
            batch: Batch::default(),
        }
    }

    /// One gradient step on a batch of `n` samples.
    pub fn update(&mut self, cfg: &A2cConfig, obs: &[f32], act: &[f32], adv: &[f32], ret: &[f32]) {
        let n = adv.len();
        let mut adv = adv.to_vec();
        if cfg.norm_adv {
            normalize(&mut adv);
        }
        let ActorCritic {
            actor,
            critic,
            log_std,
        } = &mut self.ac;
        forward_batch(actor, obs, n, &mut self.tape_a);
        let mut dls = vec![-cfg.ent_coef; ACTION_DIM];
        let dout = pg_grads(self.tape_a.output(), act, log_std, &adv, &mut dls);
        let mut ga = Grads::zeros_like(actor);
        backward_batch(actor, &mut self.tape_a, &dout, &mut ga);
        forward_batch(critic, obs, n, &mut self.tape_c);
        let dv: Vec<f32> = self
            .tape_c
            .output()
            .iter()
            .zip(ret)
            .map(|(v, r)| cfg.vf_coef * 2.0 * (v - r) / n as f32)
            .collect();
        let mut gc = Grads::zeros_like(critic);
        backward_batch(critic, &mut self.tape_c, &dv, &mut gc);
        clip_grad_norm(&mut [&mut ga, &mut gc], &mut dls, cfg.max_grad_norm);
        let mut params = param_slices(actor);
        params.extend(param_slices(critic));
        params.push(log_std);
        let mut grads = grad_slices(&ga);
        grads.extend(grad_slices(&gc));
        grads.push(&dls);
        self.opt.step(&mut params, &grads, cfg.lr);
        // Keep the exploration noise in a sane range (std 0.007 .. 2.7).
        log_std.iter_mut().for_each(|v| *v = v.clamp(-5.0, 1.0));
    }
}

impl Learner for A2c {
    type Config = A2cConfig;

    fn round(
        &mut self,
        slots: &mut [Slot],
        run: &RunConfig,
        c: &A2cConfig,
        at: Progress,
    ) -> Result<Round, ScenarioError> {
        let rc = RolloutCfg {
            steps: c.n_steps,
            gamma: c.gamma,
            lambda: c.gae_lambda,
            reward_scale: c.reward_scale,
        };
        let mut b = std::mem::take(&mut self.batch);
        collect(slots, &self.ac, &rc, run, at.fraction(), &mut b)?;
        self.update(c, &b.obs, &b.act, &b.adv, &b.ret);
        let round = Round {
            steps: b.len() as u64,
            finished: std::mem::take(&mut b.finished),
            stats: Stats {
                lr: Some(c.lr),
                ..Stats::default()
            },
        };
        self.batch = b;
        Ok(round)
    }

    fn policy(&self, _: &Self::Config) -> PolicySnapshot {
        self.ac.policy()
    }

    fn finite(&self) -> bool {
        self.ac.finite()
    }

    fn check(&self, c: &Self::Config) -> Result<(), ShapeError> {
        c.net
            .check(&self.ac, "a2c", &self.opt, AdamOver::ActorCritic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::gaussian;
    use runtime::observation::OBS_DIM;

    #[test]
    fn update_raises_the_log_prob_of_positive_advantage_actions() {
        let cfg = A2cConfig {
            ent_coef: 0.0,
            ..A2cConfig::default()
        };
        let mut l = A2c::new(&cfg, 3);
        let obs: Vec<f32> = (0..OBS_DIM).map(|i| (i as f32 * 0.37).sin()).collect();
        let act = [0.5f32, -0.5, 0.5, -0.5];
        let logp = |l: &A2c| {
            let m = l.ac.actor.forward_reference(&obs);
            gaussian::log_prob(&m, &l.ac.log_std, &act)
        };
        let before = logp(&l);
        for _ in 0..20 {
            l.update(&cfg, &obs, &act, &[1.0], &[0.0]);
        }
        assert!(logp(&l) > before + 0.1, "{} -> {}", before, logp(&l));
    }
}
