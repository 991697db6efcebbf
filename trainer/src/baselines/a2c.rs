//! Advantage actor-critic (Mnih et al. 2016, synchronous form as in OpenAI Baselines and
//! Stable-Baselines3): `num_envs` slots each fly `n_steps`, advantages by GAE (lambda 1 is
//! the classic n-step return), then *one* gradient step on
//! `-mean(A log pi(a|s)) + vf_coef * mean((V - R)^2) - ent_coef * H`.
//!
//! The networks, initialisation and optimiser are PPO's ([`crate::nn`]); Adam instead of
//! RMSprop (SB3's default) so that all learners share one optimiser.

use super::common::{invalid, snapshot, BaselineError, OnPolicyLearner};
use super::gaussian::{
    clip_grad_norm, grad_slices, new_actor, new_critic, param_slices, slice_lens,
};
use super::rollout::{normalize, stream_rng, Batch, RolloutCfg};
use super::state::{check_adam, check_net};
use crate::checkpoint::{Dec, Enc, PolicySnapshot, R};
use crate::nn::{backward_batch, forward_batch, Adam, Grads, Mlp, Tape};
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};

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
    /// Actor hidden widths.
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths.
    pub critic_hidden: Vec<usize>,
    /// Initial log standard deviation.
    pub log_std_init: f32,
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
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            log_std_init: -0.5,
            reward_scale: 0.1,
        }
    }
}

pub(crate) fn check_hidden(field: &'static str, h: &[usize]) -> Result<(), BaselineError> {
    if h.is_empty() || h.len() > 8 || h.iter().any(|&w| w == 0 || w > 4096) {
        return Err(invalid(
            field,
            format!("{h:?}"),
            "1..=8 layers of width 1..=4096",
        ));
    }
    Ok(())
}

pub(crate) fn check_unit(field: &'static str, v: f32) -> Result<(), BaselineError> {
    if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
        return Err(invalid(field, v, "must be in [0, 1]"));
    }
    Ok(())
}

pub(crate) fn check_pos(field: &'static str, v: f32) -> Result<(), BaselineError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(invalid(field, v, "must be finite and > 0"));
    }
    Ok(())
}

pub(crate) fn check_nonneg(field: &'static str, v: f32) -> Result<(), BaselineError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(invalid(field, v, "must be finite and >= 0"));
    }
    Ok(())
}

impl A2cConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), BaselineError> {
        if self.num_envs == 0 || self.num_envs > 1024 {
            return Err(invalid("a2c.num_envs", self.num_envs, "must be 1..=1024"));
        }
        if self.n_steps == 0 || self.n_steps > 1 << 16 {
            return Err(invalid("a2c.n_steps", self.n_steps, "must be 1..=65536"));
        }
        check_unit("a2c.gamma", self.gamma)?;
        check_unit("a2c.gae_lambda", self.gae_lambda)?;
        check_pos("a2c.lr", self.lr)?;
        check_nonneg("a2c.vf_coef", self.vf_coef)?;
        check_nonneg("a2c.ent_coef", self.ent_coef)?;
        check_pos("a2c.max_grad_norm", self.max_grad_norm)?;
        check_hidden("a2c.actor_hidden", &self.actor_hidden)?;
        check_hidden("a2c.critic_hidden", &self.critic_hidden)?;
        if !(self.log_std_init.is_finite() && (-5.0..=2.0).contains(&self.log_std_init)) {
            return Err(invalid(
                "a2c.log_std_init",
                self.log_std_init,
                "must be in [-5, 2]",
            ));
        }
        check_pos("a2c.reward_scale", self.reward_scale)
    }
}

/// Output gradient of `-mean(w * log pi(a|s))` with respect to the actor's means
/// (`n * ACTION_DIM`), and its gradient with respect to the log-std (added to `dls`).
pub(crate) fn pg_grads(
    means: &[f32],
    act: &[f32],
    log_std: &[f32],
    w: &[f32],
    dls: &mut [f32],
) -> Vec<f32> {
    let n = w.len();
    let inv_n = 1.0 / n as f32;
    let mut dout = vec![0.0f32; n * ACTION_DIM];
    for (b, wb) in w.iter().enumerate() {
        for j in 0..ACTION_DIM {
            let k = b * ACTION_DIM + j;
            let inv_var = (-2.0 * log_std[j]).exp();
            let d = act[k] - means[k];
            // d logp / d mu = d / var;  d logp / d ls = d^2 / var - 1.
            dout[k] = -wb * inv_n * d * inv_var;
            dls[j] += -wb * inv_n * (d * d * inv_var - 1.0);
        }
    }
    dout
}

/// The A2C learner state.
pub struct A2c {
    /// Actor.
    pub actor: Mlp,
    /// Log standard deviations.
    pub log_std: Vec<f32>,
    /// Critic.
    pub critic: Mlp,
    opt: Adam,
    tape_a: Tape,
    tape_c: Tape,
}

impl A2c {
    /// Fresh networks from the run's network stream.
    pub fn new(cfg: &A2cConfig, seed: u64) -> A2c {
        let mut rng = stream_rng(seed, super::NET_STREAM);
        let actor = new_actor(&cfg.actor_hidden, &mut rng);
        let critic = new_critic(OBS_DIM, &cfg.critic_hidden, &mut rng);
        A2c {
            opt: Adam::new(&adam_lens(&actor, &critic), 0.9, 0.999, 1e-5),
            actor,
            critic,
            log_std: vec![cfg.log_std_init; ACTION_DIM],
            tape_a: Tape::default(),
            tape_c: Tape::default(),
        }
    }

    /// Reads A2C's part of a training state ([`super::state`]): the critic and Adam.
    pub(crate) fn load(d: &mut Dec, policy: PolicySnapshot, cfg: &A2cConfig) -> R<A2c> {
        let critic = d.mlp("critic")?;
        let opt = d.adam("adam")?;
        check_net(
            "actor",
            &policy.actor,
            OBS_DIM,
            &cfg.actor_hidden,
            ACTION_DIM,
        )?;
        check_net("critic", &critic, OBS_DIM, &cfg.critic_hidden, 1)?;
        check_adam("a2c", &opt, &adam_lens(&policy.actor, &critic))?;
        Ok(A2c {
            actor: policy.actor,
            log_std: policy.log_std,
            critic,
            opt,
            tape_a: Tape::default(),
            tape_c: Tape::default(),
        })
    }

    /// One gradient step on a batch of `n` samples.
    pub fn update(&mut self, cfg: &A2cConfig, obs: &[f32], act: &[f32], adv: &[f32], ret: &[f32]) {
        let n = adv.len();
        let mut adv = adv.to_vec();
        if cfg.norm_adv {
            normalize(&mut adv);
        }
        forward_batch(&self.actor, obs, n, &mut self.tape_a);
        let mut dls = vec![-cfg.ent_coef; ACTION_DIM];
        let dout = pg_grads(self.tape_a.output(), act, &self.log_std, &adv, &mut dls);
        let mut ga = Grads::zeros_like(&self.actor);
        backward_batch(&self.actor, &mut self.tape_a, &dout, &mut ga);
        forward_batch(&self.critic, obs, n, &mut self.tape_c);
        let dv: Vec<f32> = self
            .tape_c
            .output()
            .iter()
            .zip(ret)
            .map(|(v, r)| cfg.vf_coef * 2.0 * (v - r) / n as f32)
            .collect();
        let mut gc = Grads::zeros_like(&self.critic);
        backward_batch(&self.critic, &mut self.tape_c, &dv, &mut gc);
        clip_grad_norm(&mut [&mut ga, &mut gc], &mut dls, cfg.max_grad_norm);
        let mut params = param_slices(&mut self.actor);
        params.extend(param_slices(&mut self.critic));
        params.push(&mut self.log_std);
        let mut grads = grad_slices(&ga);
        grads.extend(grad_slices(&gc));
        grads.push(&dls);
        self.opt.step(&mut params, &grads, cfg.lr);
        // Keep the exploration noise in a sane range (std 0.007 .. 2.7).
        self.log_std
            .iter_mut()
            .for_each(|v| *v = v.clamp(-5.0, 1.0));
    }

    /// The current policy.
    pub fn snapshot(&self) -> PolicySnapshot {
        snapshot(&self.actor, &self.log_std)
    }
}

/// Adam's slices: the actor's, the critic's, then the log-std.
fn adam_lens(actor: &Mlp, critic: &Mlp) -> Vec<usize> {
    let mut lens = slice_lens(actor);
    lens.extend(slice_lens(critic));
    lens.push(ACTION_DIM);
    lens
}

impl OnPolicyLearner for A2c {
    const ALGO: &'static str = "a2c";
    type Config = A2cConfig;

    fn rollout_cfg(cfg: &A2cConfig) -> RolloutCfg {
        RolloutCfg {
            steps: cfg.n_steps,
            gamma: cfg.gamma,
            lambda: cfg.gae_lambda,
            reward_scale: cfg.reward_scale,
        }
    }

    fn nets(&self) -> (&Mlp, &[f32], &Mlp) {
        (&self.actor, &self.log_std, &self.critic)
    }

    fn learn(&mut self, cfg: &A2cConfig, b: &mut Batch) {
        self.update(cfg, &b.obs, &b.act, &b.adv, &b.ret);
    }

    fn snapshot(&self) -> PolicySnapshot {
        A2c::snapshot(self)
    }

    fn save(&self, e: &mut Enc) {
        e.mlp(&self.critic);
        e.adam(&self.opt);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::gaussian;

    #[test]
    fn pg_grads_match_finite_differences_of_the_loss() {
        // Loss = -mean(w * logp(a | mu, ls)); check d/dmu and d/dls numerically.
        let mu = [0.1f32, -0.3, 0.5, 0.0, 0.2, 0.2, -0.1, 0.4];
        let a = [0.4f32, -0.1, 0.2, 0.3, -0.5, 0.1, 0.0, 0.9];
        let ls = [-0.5f32, -0.2, 0.1, -1.0];
        let w = [1.5f32, -0.7];
        let loss = |mu: &[f32], ls: &[f32]| -> f64 {
            (0..2)
                .map(|b| {
                    -(w[b] as f64)
                        * gaussian::log_prob(&mu[b * 4..b * 4 + 4], ls, &a[b * 4..b * 4 + 4]) as f64
                })
                .sum::<f64>()
                / 2.0
        };
        let mut dls = [0.0f32; 4];
        let d = pg_grads(&mu, &a, &ls, &w, &mut dls);
        let h = 1e-3f32;
        for i in 0..8 {
            let (mut p, mut q) = (mu, mu);
            p[i] += h;
            q[i] -= h;
            let fd = (loss(&p, &ls) - loss(&q, &ls)) / (2.0 * h as f64);
            assert!((fd - d[i] as f64).abs() < 1e-3, "mu {i}: {fd} vs {}", d[i]);
        }
        for j in 0..4 {
            let (mut p, mut q) = (ls, ls);
            p[j] += h;
            q[j] -= h;
            let fd = (loss(&mu, &p) - loss(&mu, &q)) / (2.0 * h as f64);
            assert!(
                (fd - dls[j] as f64).abs() < 1e-3,
                "ls {j}: {fd} vs {}",
                dls[j]
            );
        }
    }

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
            let m = l.actor.forward_reference(&obs);
            gaussian::log_prob(&m, &l.log_std, &act)
        };
        let before = logp(&l);
        for _ in 0..20 {
            l.update(&cfg, &obs, &act, &[1.0], &[0.0]);
        }
        assert!(logp(&l) > before + 0.1, "{} -> {}", before, logp(&l));
    }
}
