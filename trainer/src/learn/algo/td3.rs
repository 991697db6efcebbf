//! Twin delayed deep deterministic policy gradient (Fujimoto et al. 2018):
//!
//! - a deterministic actor `mu(s)` and **twin critics** `Q1`, `Q2` with target copies;
//! - the target `y = r + gamma (1 - terminal) min(Q1'(s', a'), Q2'(s', a'))` with
//!   **target policy smoothing** `a' = clamp(mu'(s') + clamp(sigma eps, -c, c), -1, 1)`
//!   ([`target_value`], [`smoothed_action`]);
//! - **delayed** actor and target updates: once every `policy_delay` critic updates;
//! - a **replay buffer** ([`ReplayBuffer`]) filled by `num_envs` slots, uniformly
//!   random actions for the first `learning_starts` steps, then `mu(s)` plus Gaussian
//!   exploration noise.
//!
//! The actor is the shared [`Mlp`] layout with a linear head, because that is what a
//! checkpoint and the runtime carry (evaluation clamps the mean action to `[-1, 1]`). TD3's
//! usual tanh head is replaced by feeding `clamp(mu(s))` to the critic and a quadratic
//! penalty `bound_penalty * mean(relu(|mu| - 1)^2)` that pulls the mean back into range
//! where the clamp has no gradient.

use crate::checkpoint::PolicySnapshot;
use crate::learn::gaussian::{
    clip_grad_norm, finite, grad_slices, input_grad, new_actor, new_critic, param_slices,
    slice_lens,
};
use crate::learn::learner::{Learner, Progress, Round, ShapeError, Stats};
use crate::learn::replay_buffer::{ReplayBuffer, Sample};
use crate::learn::rollout::{stream_rng, Slot, LEARNER_STREAM};
use crate::learn::schema::{
    check_hidden, check_nonneg, check_pos, check_range, check_unit, invalid, ConfigError, RunConfig,
};
use crate::learn::setup::AdamSettings;
use crate::nn::init::normal;
use crate::nn::{backward_batch, forward_batch, Adam, Forward, Grads, Mlp, Tape};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};
use world::scenario::ScenarioError;

/// Critic input width: observation then action.
pub const Q_IN: usize = OBS_DIM + ACTION_DIM;

/// TD3 hyperparameters (the `[td3]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// Environment slots stepped in turn.
    pub num_envs: usize,
    /// Replay capacity, transitions.
    pub buffer: usize,
    /// Minibatch size.
    pub batch: usize,
    /// Uniformly random actions for this many environment steps before learning.
    pub learning_starts: u64,
    /// Do `gradient_steps` updates every this many environment steps (over all slots).
    pub train_every: u64,
    /// Critic updates per training round.
    pub gradient_steps: usize,
    /// Discount (PPO's).
    pub gamma: f32,
    /// Target soft-update rate.
    pub tau: f32,
    /// Actor Adam learning rate.
    pub actor_lr: f32,
    /// Critic Adam learning rate.
    pub critic_lr: f32,
    /// Target smoothing noise std sigma.
    pub policy_noise: f32,
    /// Target smoothing noise clip c.
    pub noise_clip: f32,
    /// Actor and target updates once every this many critic updates (d).
    pub policy_delay: usize,
    /// Exploration noise std.
    pub expl_noise: f32,
    /// Weight of the out-of-range penalty on the actor's mean.
    pub bound_penalty: f32,
    /// Global gradient-norm clip per network (0 = none).
    pub max_grad_norm: f32,
    /// Actor hidden widths.
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths.
    pub critic_hidden: Vec<usize>,
    /// Learning-side reward multiplier (PPO's).
    pub reward_scale: f32,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            num_envs: 4,
            buffer: 200_000,
            // The paper's TD3 values (Fujimoto et al.) but a batch of 128 instead of 256
            // and one update per 4 environment steps: the compute budget of the 2-core
            // machine (see docs/results.md).
            batch: 128,
            learning_starts: 10_000,
            train_every: 4,
            gradient_steps: 1,
            gamma: 0.995,
            tau: 0.005,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            policy_noise: 0.2,
            noise_clip: 0.5,
            policy_delay: 2,
            expl_noise: 0.1,
            bound_penalty: 1.0,
            max_grad_norm: 10.0,
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            reward_scale: 0.1,
        }
    }
}

impl Td3Config {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("td3.num_envs", self.num_envs, 1, 1024)?;
        check_range("td3.buffer", self.buffer, 1, 10_000_000)?;
        check_range("td3.batch", self.batch, 1, 65_536)?;
        if self.train_every == 0 {
            return Err(invalid("td3.train_every", self.train_every, "must be >= 1"));
        }
        check_range("td3.gradient_steps", self.gradient_steps, 1, 1000)?;
        check_range("td3.policy_delay", self.policy_delay, 1, 1000)?;
        check_unit("td3.gamma", self.gamma)?;
        check_unit("td3.tau", self.tau)?;
        check_pos("td3.actor_lr", self.actor_lr)?;
        check_pos("td3.critic_lr", self.critic_lr)?;
        check_nonneg("td3.policy_noise", self.policy_noise)?;
        check_nonneg("td3.noise_clip", self.noise_clip)?;
        check_pos("td3.expl_noise", self.expl_noise)?;
        check_nonneg("td3.bound_penalty", self.bound_penalty)?;
        check_nonneg("td3.max_grad_norm", self.max_grad_norm)?;
        check_hidden("td3.actor_hidden", &self.actor_hidden)?;
        check_hidden("td3.critic_hidden", &self.critic_hidden)?;
        check_pos("td3.reward_scale", self.reward_scale)
    }
}

/// Target policy smoothing for one action component: `clamp(mu + clamp(sigma * eps, -c, c),
/// -1, 1)` for a standard normal draw `eps`.
pub fn smoothed_action(mu: f32, eps: f32, sigma: f32, clip: f32) -> f32 {
    (mu + (sigma * eps).clamp(-clip, clip)).clamp(-1.0, 1.0)
}

/// The clipped double-Q target: `r + gamma (1 - terminal) min(q1, q2)`.
pub fn target_value(r: f32, terminal: f32, gamma: f32, q1: f32, q2: f32) -> f32 {
    r + gamma * (1.0 - terminal) * q1.min(q2)
}

fn soft_update(target: &mut Mlp, src: &Mlp, tau: f32) {
    for (t, s) in target.layers.iter_mut().zip(&src.layers) {
        for (a, b) in t.weights.iter_mut().zip(&s.weights) {
            *a += tau * (b - *a);
        }
        for (a, b) in t.bias.iter_mut().zip(&s.bias) {
            *a += tau * (b - *a);
        }
    }
}

fn concat(obs: &[f32], act: &[f32], n: usize, out: &mut Vec<f32>) {
    out.clear();
    for b in 0..n {
        out.extend_from_slice(&obs[b * OBS_DIM..(b + 1) * OBS_DIM]);
        out.extend_from_slice(&act[b * ACTION_DIM..(b + 1) * ACTION_DIM]);
    }
}

/// Counters of what the learner did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    /// Critic updates.
    pub critic: u64,
    /// Actor updates.
    pub actor: u64,
    /// Target soft updates.
    pub target: u64,
}

/// The TD3 learner: actor, twin critics, their targets, three Adam states, counters, the
/// learner's generator (replay sampling, target noise), the replay buffer and the steps
/// since the last training round; scratch not saved.
#[derive(Serialize, Deserialize)]
pub struct Td3 {
    /// Actor.
    pub actor: Mlp,
    /// Target actor.
    pub actor_t: Mlp,
    /// Twin critics.
    pub q: [Mlp; 2],
    /// Their targets.
    pub q_t: [Mlp; 2],
    opt_a: Adam,
    opt_q: [Adam; 2],
    /// What was done so far.
    pub counts: Counts,
    rng: ChaCha8Rng,
    replay: ReplayBuffer,
    since_train: u64,
    #[serde(skip)]
    tapes: [Tape; 4],
    #[serde(skip)]
    sample: Sample,
    #[serde(skip)]
    x: Vec<f32>,
    #[serde(skip)]
    f: Forward,
}

impl Td3 {
    /// Fresh networks (targets equal to them) from the learner's stream of `seed`, which
    /// then samples the replay buffer and the target noise.
    pub fn new(cfg: &Td3Config, seed: u64) -> Td3 {
        let mut rng = stream_rng(seed, LEARNER_STREAM);
        let actor = new_actor(&cfg.actor_hidden, &mut rng);
        let q = [
            new_critic(Q_IN, &cfg.critic_hidden, &mut rng),
            new_critic(Q_IN, &cfg.critic_hidden, &mut rng),
        ];
        let adam = |m: &Mlp| AdamSettings::TORCH.state(&slice_lens(m));
        Td3 {
            opt_a: adam(&actor),
            opt_q: [adam(&q[0]), adam(&q[1])],
            actor_t: actor.clone(),
            q_t: q.clone(),
            actor,
            q,
            counts: Counts::default(),
            rng,
            replay: ReplayBuffer::new(cfg.buffer),
            since_train: 0,
            tapes: Default::default(),
            sample: Sample::default(),
            x: Vec::new(),
            f: Forward::default(),
        }
    }

    /// One critic update from a minibatch of `replay`, and every `policy_delay`-th time an
    /// actor update and target soft updates.
    pub fn update(&mut self, cfg: &Td3Config) {
        self.replay
            .sample(&mut self.rng, cfg.batch, &mut self.sample);
        let n = self.sample.n;
        if n == 0 {
            return;
        }
        let s = &self.sample;
        // Targets.
        let [ta, tq1, tq2, _] = &mut self.tapes;
        forward_batch(&self.actor_t, &s.next, n, ta);
        let mut a_next = ta.output().to_vec();
        for a in a_next.iter_mut() {
            *a = smoothed_action(*a, normal(&mut self.rng), cfg.policy_noise, cfg.noise_clip);
        }
        concat(&s.next, &a_next, n, &mut self.x);
        forward_batch(&self.q_t[0], &self.x, n, tq1);
        forward_batch(&self.q_t[1], &self.x, n, tq2);
        let y: Vec<f32> = (0..n)
            .map(|b| {
                target_value(
                    s.rew[b],
                    s.terminal[b],
                    cfg.gamma,
                    tq1.output()[b],
                    tq2.output()[b],
                )
            })
            .collect();
        // Twin critics on (s, a): loss mean (Q - y)^2 each.
        concat(&s.obs, &s.act, n, &mut self.x);
        for k in 0..2 {
            let tape = &mut self.tapes[k];
            forward_batch(&self.q[k], &self.x, n, tape);
            let d: Vec<f32> = tape
                .output()
                .iter()
                .zip(&y)
                .map(|(q, y)| 2.0 * (q - y) / n as f32)
                .collect();
            let mut g = Grads::zeros_like(&self.q[k]);
            backward_batch(&self.q[k], tape, &d, &mut g);
            if cfg.max_grad_norm > 0.0 {
                clip_grad_norm(&mut [&mut g], &mut [], cfg.max_grad_norm);
            }
            let mut p = param_slices(&mut self.q[k]);
            self.opt_q[k].step(&mut p, &grad_slices(&g), cfg.critic_lr);
        }
        self.counts.critic += 1;
        if self.counts.critic % cfg.policy_delay as u64 != 0 {
            return;
        }
        // Delayed actor update: maximise Q1(s, clamp(mu(s))) with the range penalty.
        let s = &self.sample;
        let [ta, tq, _, _] = &mut self.tapes;
        forward_batch(&self.actor, &s.obs, n, ta);
        let mu = ta.output().to_vec();
        let clamped: Vec<f32> = mu.iter().map(|m| m.clamp(-1.0, 1.0)).collect();
        concat(&s.obs, &clamped, n, &mut self.x);
        forward_batch(&self.q[0], &self.x, n, tq);
        let dq = vec![-1.0 / n as f32; n];
        let dx = input_grad(&self.q[0], tq, &dq);
        let mut dmu = vec![0.0f32; n * ACTION_DIM];
        for b in 0..n {
            for j in 0..ACTION_DIM {
                let k = b * ACTION_DIM + j;
                let m = mu[k];
                dmu[k] = if m.abs() <= 1.0 {
                    dx[b * Q_IN + OBS_DIM + j]
                } else {
                    2.0 * cfg.bound_penalty * (m.abs() - 1.0) * m.signum() / n as f32
                };
            }
        }
        let mut g = Grads::zeros_like(&self.actor);
        backward_batch(&self.actor, ta, &dmu, &mut g);
        if cfg.max_grad_norm > 0.0 {
            clip_grad_norm(&mut [&mut g], &mut [], cfg.max_grad_norm);
        }
        let mut p = param_slices(&mut self.actor);
        self.opt_a.step(&mut p, &grad_slices(&g), cfg.actor_lr);
        self.counts.actor += 1;
        soft_update(&mut self.actor_t, &self.actor, cfg.tau);
        soft_update(&mut self.q_t[0], &self.q[0], cfg.tau);
        soft_update(&mut self.q_t[1], &self.q[1], cfg.tau);
        self.counts.target += 1;
    }
}

impl Learner for Td3 {
    type Config = Td3Config;

    /// One environment step per slot, then the training rounds that are due.
    fn round(
        &mut self,
        slots: &mut [Slot],
        run: &RunConfig,
        c: &Td3Config,
        at: Progress,
    ) -> Result<Round, ScenarioError> {
        let mut steps = at.steps;
        let mut finished = Vec::new();
        for slot in slots.iter_mut() {
            let o = slot.observation();
            let mut a = [0.0f32; ACTION_DIM];
            if steps < c.learning_starts {
                for v in a.iter_mut() {
                    *v = slot.rng().gen_range(-1.0..=1.0);
                }
            } else {
                let mu = self.f.run(&self.actor, &o.0);
                for (v, m) in a.iter_mut().zip(mu) {
                    *v = (m + c.expl_noise * normal(slot.rng())).clamp(-1.0, 1.0);
                }
            }
            let tr = slot.step(a, run, at.fraction())?;
            self.replay.push(
                &o.0,
                &a,
                tr.reward * c.reward_scale,
                &tr.next_obs.0,
                tr.terminated,
            );
            finished.extend(tr.finished);
            steps += 1;
            self.since_train += 1;
        }
        if steps >= c.learning_starts && self.since_train >= c.train_every {
            let rounds = self.since_train / c.train_every;
            self.since_train %= c.train_every;
            for _ in 0..rounds as usize * c.gradient_steps {
                self.update(c);
            }
        }
        Ok(Round {
            steps: steps - at.steps,
            finished,
            stats: Stats {
                lr: Some(c.actor_lr),
                ..Stats::default()
            },
        })
    }

    /// The actor; the log-std is the exploration noise, for the record only.
    fn policy(&self, c: &Td3Config) -> PolicySnapshot {
        PolicySnapshot::new(&self.actor, &[c.expl_noise.ln(); ACTION_DIM])
    }

    fn finite(&self) -> bool {
        finite(&self.actor) && finite(&self.q[0]) && finite(&self.q[1])
    }

    fn check(&self, c: &Self::Config) -> Result<(), ShapeError> {
        for (what, m) in [("actor", &self.actor), ("target actor", &self.actor_t)] {
            ShapeError::net(what, m, OBS_DIM, &c.actor_hidden, ACTION_DIM)?;
        }
        for m in self.q.iter().chain(&self.q_t) {
            ShapeError::net("critic", m, Q_IN, &c.critic_hidden, 1)?;
        }
        ShapeError::adam("td3 actor", &self.opt_a, &slice_lens(&self.actor))?;
        for (o, m) in self.opt_q.iter().zip(&self.q) {
            ShapeError::adam("td3 critic", o, &slice_lens(m))?;
        }
        if self.replay.capacity() != c.buffer.max(1) {
            return Err(ShapeError(format!(
                "replay buffer of capacity {}, the config says {}",
                self.replay.capacity(),
                c.buffer
            )));
        }
        Ok(())
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn target_uses_the_min_of_the_twin_critics_and_cuts_at_terminals() {
        assert_eq!(target_value(1.0, 0.0, 0.5, 4.0, 2.0), 2.0);
        assert_eq!(target_value(1.0, 0.0, 0.5, -3.0, 2.0), -0.5);
        assert_eq!(target_value(1.0, 1.0, 0.5, 4.0, 2.0), 1.0);
    }

    #[test]
    fn smoothing_noise_is_clipped_and_actions_stay_in_range() {
        // A huge draw moves the action by at most the clip, and never past [-1, 1].
        assert_eq!(smoothed_action(0.0, 100.0, 0.2, 0.5), 0.5);
        assert_eq!(smoothed_action(0.0, -100.0, 0.2, 0.5), -0.5);
        assert_eq!(smoothed_action(0.9, 100.0, 0.2, 0.5), 1.0);
        assert!((smoothed_action(0.1, 1.0, 0.2, 0.5) - 0.3).abs() < 1e-6);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..10_000 {
            let mu: f32 = rng.gen_range(-1.5..1.5);
            let a = smoothed_action(mu, normal(&mut rng), 0.2, 0.5);
            assert!((-1.0..=1.0).contains(&a));
            assert!((a - mu.clamp(-1.0, 1.0)).abs() <= 0.5 + 1e-6);
        }
    }

    fn filled_replay(n: usize) -> ReplayBuffer {
        let mut r = ReplayBuffer::new(n);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..n {
            let o: Vec<f32> = (0..OBS_DIM).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let a: Vec<f32> = (0..ACTION_DIM).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let next: Vec<f32> = (0..OBS_DIM).map(|_| rng.gen_range(-1.0..1.0)).collect();
            r.push(&o, &a, a[0] - a[1], &next, rng.gen_bool(0.1));
        }
        r
    }

    #[test]
    fn actor_and_targets_update_every_d_critic_updates() {
        let cfg = Td3Config {
            policy_delay: 3,
            batch: 16,
            ..Td3Config::default()
        };
        let mut l = Td3::new(&cfg, 1);
        l.replay = filled_replay(64);
        for k in 1..=10u64 {
            let actor_before = l.actor.clone();
            let target_before = l.q_t[0].clone();
            let q_before = l.q[0].clone();
            l.update(&cfg);
            assert_eq!(l.counts.critic, k);
            assert_ne!(l.q[0], q_before, "critics learn every update");
            let due = k % 3 == 0;
            assert_eq!(l.actor != actor_before, due, "update {k}");
            assert_eq!(l.q_t[0] != target_before, due, "update {k}");
        }
        assert_eq!(l.counts.actor, 3);
        assert_eq!(l.counts.target, 3);
    }

    #[test]
    fn critics_fit_a_fixed_reward() {
        // Rewards r = a0 - a1 and gamma 0: both critics should regress onto r.
        let cfg = Td3Config {
            gamma: 0.0,
            batch: 64,
            critic_lr: 3e-3,
            ..Td3Config::default()
        };
        let mut l = Td3::new(&cfg, 2);
        l.replay = filled_replay(256);
        let mut s = Sample::default();
        let mse = |l: &Td3, s: &Sample| -> f64 {
            (0..s.n)
                .map(|b| {
                    let mut x = s.obs[b * OBS_DIM..(b + 1) * OBS_DIM].to_vec();
                    x.extend_from_slice(&s.act[b * ACTION_DIM..(b + 1) * ACTION_DIM]);
                    (l.q[1].forward_reference(&x)[0] as f64 - s.rew[b] as f64).powi(2)
                })
                .sum::<f64>()
                / s.n as f64
        };
        l.replay
            .sample(&mut ChaCha8Rng::seed_from_u64(9), 256, &mut s);
        let before = mse(&l, &s);
        for _ in 0..600 {
            l.update(&cfg);
        }
        let after = mse(&l, &s);
        assert!(after < 0.25 * before, "{before} -> {after}");
    }
}
