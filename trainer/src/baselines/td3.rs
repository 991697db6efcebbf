//! Twin delayed deep deterministic policy gradient (Fujimoto et al. 2018):
//!
//! - a deterministic actor `mu(s)` and **twin critics** `Q1`, `Q2` with target copies;
//! - the target `y = r + gamma (1 - terminal) min(Q1'(s', a'), Q2'(s', a'))` with
//!   **target policy smoothing** `a' = clamp(mu'(s') + clamp(sigma eps, -c, c), -1, 1)`
//!   ([`target_value`], [`smoothed_action`]);
//! - **delayed** actor and target updates: once every `policy_delay` critic updates;
//! - a **replay buffer** ([`super::replay::Replay`]) filled by `num_envs` slots, uniformly
//!   random actions for the first `learning_starts` steps, then `mu(s)` plus Gaussian
//!   exploration noise.
//!
//! The actor is the shared [`Mlp`] layout with a linear head, because that is what a
//! checkpoint and the runtime carry (evaluation clamps the mean action to `[-1, 1]`). TD3's
//! usual tanh head is replaced by feeding `clamp(mu(s))` to the critic and a quadratic
//! penalty `bound_penalty * mean(relu(|mu| - 1)^2)` that pulls the mean back into range
//! where the clamp has no gradient.

use super::a2c::{check_hidden, check_nonneg, check_pos, check_unit};
use super::common::{finite, invalid, snapshot, BaselineError, Recorder, Resumable};
use super::gaussian::{
    clip_grad_norm, grad_slices, input_grad, new_actor, new_critic, param_slices, slice_lens,
};
use super::replay::{Replay, Sample};
use super::rollout::{stream_rng, Finished, Slot};
use super::state::{check_adam, check_net};
use crate::checkpoint::{Dec, Enc, PolicySnapshot, R};
use crate::nn::init::normal;
use crate::nn::{backward_batch, forward_batch, Adam, Forward, Grads, Mlp, Tape};
use crate::ppo::rollout::RngState;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};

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
    pub fn validate(&self) -> Result<(), BaselineError> {
        if self.num_envs == 0 || self.num_envs > 1024 {
            return Err(invalid("td3.num_envs", self.num_envs, "must be 1..=1024"));
        }
        if self.buffer == 0 || self.buffer > 10_000_000 {
            return Err(invalid("td3.buffer", self.buffer, "must be 1..=10000000"));
        }
        if self.batch == 0 || self.batch > 65_536 {
            return Err(invalid("td3.batch", self.batch, "must be 1..=65536"));
        }
        if self.train_every == 0 {
            return Err(invalid("td3.train_every", self.train_every, "must be >= 1"));
        }
        if self.gradient_steps == 0 || self.gradient_steps > 1000 {
            return Err(invalid(
                "td3.gradient_steps",
                self.gradient_steps,
                "must be 1..=1000",
            ));
        }
        if self.policy_delay == 0 || self.policy_delay > 1000 {
            return Err(invalid(
                "td3.policy_delay",
                self.policy_delay,
                "must be 1..=1000",
            ));
        }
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
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Critic updates.
    pub critic: u64,
    /// Actor updates.
    pub actor: u64,
    /// Target soft updates.
    pub target: u64,
}

/// The TD3 learner state.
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
    tapes: [Tape; 4],
    sample: Sample,
    x: Vec<f32>,
}

impl Td3 {
    /// Fresh networks (targets equal to them) from the run's network stream.
    pub fn new(cfg: &Td3Config, seed: u64) -> Td3 {
        let mut rng = stream_rng(seed, super::NET_STREAM);
        let actor = new_actor(&cfg.actor_hidden, &mut rng);
        let q = [
            new_critic(Q_IN, &cfg.critic_hidden, &mut rng),
            new_critic(Q_IN, &cfg.critic_hidden, &mut rng),
        ];
        let adam = |m: &Mlp| Adam::new(&slice_lens(m), 0.9, 0.999, 1e-8);
        Td3 {
            opt_a: adam(&actor),
            opt_q: [adam(&q[0]), adam(&q[1])],
            actor_t: actor.clone(),
            q_t: q.clone(),
            actor,
            q,
            counts: Counts::default(),
            rng: stream_rng(seed, super::LEARN_STREAM),
            tapes: Default::default(),
            sample: Sample::default(),
            x: Vec::new(),
        }
    }

    /// Reads TD3's part of a training state ([`super::state`]): targets, critics, the three
    /// Adam states, counters, the learner generator; then the steps since the last training
    /// round and the replay buffer.
    pub(crate) fn load(
        d: &mut Dec,
        policy: PolicySnapshot,
        cfg: &Td3Config,
    ) -> R<(Td3, Replay, u64)> {
        let actor_t = d.mlp("target actor")?;
        let q = [d.mlp("critic 1")?, d.mlp("critic 2")?];
        let q_t = [d.mlp("target critic 1")?, d.mlp("target critic 2")?];
        let opt_a = d.adam("actor adam")?;
        let opt_q = [d.adam("critic 1 adam")?, d.adam("critic 2 adam")?];
        let counts = Counts {
            critic: d.u64("counters")?,
            actor: d.u64("counters")?,
            target: d.u64("counters")?,
        };
        let rng = d.rng("learner rng")?.restore();
        let since_train = d.u64("steps since training")?;
        let replay = Replay::load(d, cfg.buffer)?;
        for (what, m) in [("actor", &policy.actor), ("target actor", &actor_t)] {
            check_net(what, m, OBS_DIM, &cfg.actor_hidden, ACTION_DIM)?;
        }
        for m in q.iter().chain(&q_t) {
            check_net("critic", m, Q_IN, &cfg.critic_hidden, 1)?;
        }
        check_adam("td3 actor", &opt_a, &slice_lens(&policy.actor))?;
        for (o, m) in opt_q.iter().zip(&q) {
            check_adam("td3 critic", o, &slice_lens(m))?;
        }
        let l = Td3 {
            actor: policy.actor,
            actor_t,
            q,
            q_t,
            opt_a,
            opt_q,
            counts,
            rng,
            tapes: Default::default(),
            sample: Sample::default(),
            x: Vec::new(),
        };
        Ok((l, replay, since_train))
    }

    /// One critic update from a minibatch of `replay`, and every `policy_delay`-th time an
    /// actor update and target soft updates.
    pub fn update(&mut self, cfg: &Td3Config, replay: &Replay) {
        replay.sample(&mut self.rng, cfg.batch, &mut self.sample);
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

    /// The current policy (log-std = the exploration noise, for the record only).
    pub fn snapshot(&self, cfg: &Td3Config) -> PolicySnapshot {
        snapshot(&self.actor, &[cfg.expl_noise.ln(); ACTION_DIM])
    }
}

/// A TD3 run: the learner, its environment slots, the replay buffer and the steps taken
/// since the last training round.
pub(crate) struct Td3Run {
    learner: Td3,
    slots: Vec<Slot>,
    replay: Replay,
    since_train: u64,
    cfg: Td3Config,
    f: Forward,
    finished: Vec<Finished>,
}

impl Td3Run {
    pub(crate) fn new(
        cfg: &Td3Config,
        learner: Td3,
        slots: Vec<Slot>,
        replay: Replay,
        since_train: u64,
    ) -> Td3Run {
        Td3Run {
            learner,
            slots,
            replay,
            since_train,
            cfg: cfg.clone(),
            f: Forward::default(),
            finished: Vec::new(),
        }
    }
}

impl Resumable for Td3Run {
    fn snapshot(&self) -> PolicySnapshot {
        self.learner.snapshot(&self.cfg)
    }

    fn slots(&self) -> &[Slot] {
        &self.slots
    }

    fn save(&self, e: &mut Enc) {
        let l = &self.learner;
        for m in [&l.actor_t, &l.q[0], &l.q[1], &l.q_t[0], &l.q_t[1]] {
            e.mlp(m);
        }
        for o in [&l.opt_a, &l.opt_q[0], &l.opt_q[1]] {
            e.adam(o);
        }
        e.u64(l.counts.critic);
        e.u64(l.counts.actor);
        e.u64(l.counts.target);
        e.rng(&RngState::of(&l.rng));
        e.u64(self.since_train);
        self.replay.save(e);
    }

    /// One environment step per slot, then the training rounds that are due.
    fn round(&mut self, start: u64, rec: &mut Recorder) -> Result<u64, BaselineError> {
        let (cfg, learner) = (&self.cfg, &mut self.learner);
        let mut steps = start;
        self.finished.clear();
        for slot in self.slots.iter_mut() {
            let o = slot.observation();
            let mut a = [0.0f32; ACTION_DIM];
            if steps < cfg.learning_starts {
                for v in a.iter_mut() {
                    *v = slot.rng().gen_range(-1.0..=1.0);
                }
            } else {
                let mu = self.f.run(&learner.actor, &o.0);
                for (v, m) in a.iter_mut().zip(mu) {
                    *v = (m + cfg.expl_noise * normal(slot.rng())).clamp(-1.0, 1.0);
                }
            }
            let tr = slot.step(a)?;
            self.replay.push(
                &o.0,
                &a,
                tr.reward * cfg.reward_scale,
                &tr.next_obs.0,
                tr.terminated,
            );
            if let Some(e) = tr.finished {
                self.finished.push(e);
            }
            steps += 1;
            self.since_train += 1;
        }
        rec.finished(&self.finished);
        if steps >= cfg.learning_starts && self.since_train >= cfg.train_every {
            let rounds = self.since_train / cfg.train_every;
            self.since_train %= cfg.train_every;
            for _ in 0..rounds as usize * cfg.gradient_steps {
                learner.update(cfg, &self.replay);
            }
            if !finite(&learner.actor, &[])
                || !finite(&learner.q[0], &[])
                || !finite(&learner.q[1], &[])
            {
                return Err(BaselineError::Diverged { algo: "td3", steps });
            }
        }
        Ok(steps - start)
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

    fn filled_replay(n: usize) -> Replay {
        let mut r = Replay::new(n);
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
        let replay = filled_replay(64);
        let mut l = Td3::new(&cfg, 1);
        for k in 1..=10u64 {
            let actor_before = l.actor.clone();
            let target_before = l.q_t[0].clone();
            let q_before = l.q[0].clone();
            l.update(&cfg, &replay);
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
        let replay = filled_replay(256);
        let mut l = Td3::new(&cfg, 2);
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
        replay.sample(&mut ChaCha8Rng::seed_from_u64(9), 256, &mut s);
        let before = mse(&l, &s);
        for _ in 0..600 {
            l.update(&cfg, &replay);
        }
        let after = mse(&l, &s);
        assert!(after < 0.25 * before, "{before} -> {after}");
    }
}
