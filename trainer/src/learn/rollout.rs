//! Environment slots and on-policy rollouts, shared by every learner.
//!
//! Each of a run's `num_envs` slots owns one environment per training scenario, its own
//! random stream and its own buffers, so slots can run on any thread in any order and give
//! the same bits (the policy is fixed during a rollout).
//!
//! # Random streams
//!
//! One seed feeds everything: stream 0 of `ChaCha8(seed)` belongs to the learner (network
//! initialisation, then minibatch shuffles, replay sampling, target noise); stream `1 + i`
//! belongs to slot `i` (action noise, scenario picks, episode seeds).
//!
//! # Seeds
//!
//! Training episodes use seeds `>= TRAIN_SEED_BASE` (2^32); the periodic validation that
//! picks the best checkpoint uses seeds from [`super::driver::EVAL_SEED_BASE`]; the reported
//! evaluation (`trainer eval`) uses 0..999. The three sets are disjoint.
//!
//! # Replay of failures
//!
//! With `run.replay_failures = p > 0` each slot queues the layouts it failed (scenario and
//! episode seed: a drawn belt is a function of the seed) and starts its next episode, with
//! probability `p`, on the oldest of them instead of a fresh draw, up to
//! `run.replay_limit` times while it keeps failing. The queue is the slot's own, so slots
//! stay independent and the run deterministic; with `p = 0` no random number is drawn for
//! it and a run is the same as before replay existed.

use super::gaussian::{ActorCritic, Inference, Sampler};
use super::schema::{Curriculum, RunConfig};
use crate::env::{Env, StepResult};
use crate::reward::RewardConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use runtime::{Action, Observation, Outcome};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use world::scenario::{Scenario, ScenarioError};

/// First seed of training episodes.
pub const TRAIN_SEED_BASE: u64 = 1 << 32;

/// The learner's stream of a run's generator.
pub const LEARNER_STREAM: u64 = 0;

/// A finished training episode, for the learning curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Finished {
    /// Unscaled return.
    pub ret: f32,
    /// Whether it ended in `success`.
    pub success: bool,
}

/// Stream `stream` of `ChaCha8(seed)`.
pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Failed layouts a slot keeps for replay at most; a newer failure pushes out the oldest.
pub const REPLAY_QUEUE: usize = 64;

/// A failed layout queued for replay.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FailedLayout {
    /// Index of its scenario in the training set.
    pub scenario: u32,
    /// Its episode seed.
    pub episode_seed: u64,
    /// Replays left.
    pub left: u32,
}

/// What a slot saves: its generator and the episode in flight (replayed on restore).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlotState {
    /// The slot's generator, at its exact position (rand_chacha's serde form: seed,
    /// stream, word position).
    pub rng: ChaCha8Rng,
    /// Index of the current episode's scenario in the training set.
    pub scenario: u32,
    /// The current episode's seed.
    pub episode_seed: u64,
    /// Actions applied so far in the current episode.
    pub actions: Vec<[f32; ACTION_DIM]>,
    /// Replays left of the current episode's layout should it fail (`None`: a fresh one).
    pub replays_left: Option<u32>,
    /// Failed layouts queued for replay, oldest first.
    pub failed: Vec<FailedLayout>,
}

/// Picks the scenario of the next episode: by `mix_weights`, among the scenarios the
/// curriculum has unlocked at training `progress` (0..1).
pub fn pick(rng: &mut ChaCha8Rng, run: &RunConfig, k: usize, progress: f32) -> usize {
    let in_play = match run.curriculum {
        Curriculum::Mixture => k,
        Curriculum::Progressive => {
            let p = (progress / run.curriculum_ramp).min(1.0);
            (1 + (p * (k.saturating_sub(1)) as f32).floor() as usize).min(k)
        }
    };
    pick_weighted(rng, in_play, |i| {
        run.mix_weights.get(i).copied().unwrap_or(1.0)
    })
}

/// Index `i < n` drawn with probability proportional to `w(i)` (zero weights never).
pub fn pick_weighted(rng: &mut ChaCha8Rng, n: usize, w: impl Fn(usize) -> f32) -> usize {
    let total: f32 = (0..n).map(&w).sum();
    let u: f32 = rng.gen::<f32>() * total;
    let mut acc = 0.0;
    for i in 0..n {
        acc += w(i);
        if u < acc && w(i) > 0.0 {
            return i;
        }
    }
    (0..n).rev().find(|&i| w(i) > 0.0).unwrap_or(0)
}

/// What one environment step of a slot gives the learner.
#[derive(Clone, Copy, Debug)]
pub struct Transition {
    /// Observation after the step (of the final state when the episode ended).
    pub next_obs: Observation,
    /// Unscaled reward.
    pub reward: f32,
    /// A terminal state: no bootstrap.
    pub terminated: bool,
    /// Cut by the time limit (and not terminal): bootstrap from `next_obs`.
    pub truncated: bool,
    /// The episode that just ended, if one did.
    pub finished: Option<Finished>,
}

/// A training slot: its environments, generator, the record of the episode in flight, and
/// the scratch and buffers an on-policy rollout fills.
pub struct Slot {
    envs: Vec<Env>,
    rng: ChaCha8Rng,
    scenario: usize,
    episode_seed: u64,
    actions: Vec<[f32; ACTION_DIM]>,
    replays_left: Option<u32>,
    failed: VecDeque<FailedLayout>,
    sampler: Sampler,
    /// The last rollout.
    pub buf: Batch,
}

impl Slot {
    fn with_envs(
        scenarios: &[Scenario],
        reward: &RewardConfig,
        rng: ChaCha8Rng,
    ) -> Result<Slot, ScenarioError> {
        let envs = scenarios
            .iter()
            .map(|s| Env::new(s.clone(), reward.clone(), 0))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Slot {
            envs,
            rng,
            scenario: 0,
            episode_seed: 0,
            actions: Vec::new(),
            replays_left: None,
            failed: VecDeque::new(),
            sampler: Sampler::default(),
            buf: Batch::default(),
        })
    }

    /// Slot `i` of a run seeded `seed` (stream `1 + i`), at its first episode.
    pub fn new(
        scenarios: &[Scenario],
        reward: &RewardConfig,
        run: &RunConfig,
        seed: u64,
        i: usize,
    ) -> Result<Slot, ScenarioError> {
        let mut s = Slot::with_envs(scenarios, reward, stream_rng(seed, 1 + i as u64))?;
        s.next_episode(run, 0.0)?;
        Ok(s)
    }

    /// The slot as it was saved: its current episode is replayed up to where it stopped.
    pub fn restore(
        scenarios: &[Scenario],
        reward: &RewardConfig,
        st: &SlotState,
    ) -> Result<Slot, ScenarioError> {
        let mut s = Slot::with_envs(scenarios, reward, st.rng.clone())?;
        s.scenario = (st.scenario as usize).min(scenarios.len().saturating_sub(1));
        s.episode_seed = st.episode_seed;
        let env = &mut s.envs[s.scenario];
        env.reset(st.episode_seed)?;
        for a in &st.actions {
            env.step(Action(*a));
        }
        s.actions = st.actions.clone();
        s.replays_left = st.replays_left;
        s.failed = st.failed.iter().copied().collect();
        Ok(s)
    }

    /// What [`Slot::restore`] takes back.
    pub fn state(&self) -> SlotState {
        SlotState {
            rng: self.rng.clone(),
            scenario: self.scenario as u32,
            episode_seed: self.episode_seed,
            actions: self.actions.clone(),
            replays_left: self.replays_left,
            failed: self.failed.iter().copied().collect(),
        }
    }

    /// The slot's generator (exploration noise).
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Failed layouts queued for replay, oldest first.
    pub fn failed(&self) -> impl Iterator<Item = &FailedLayout> {
        self.failed.iter()
    }

    /// The current episode's scenario index and seed.
    pub fn episode(&self) -> (usize, u64) {
        (self.scenario, self.episode_seed)
    }

    /// Queues the episode that just ended for replay if it failed and has replays left.
    fn queue_failure(&mut self, run: &RunConfig, success: bool) {
        if run.replay_failures <= 0.0 || success {
            return;
        }
        let left = self.replays_left.unwrap_or(run.replay_limit);
        if left == 0 {
            return;
        }
        if self.failed.len() == REPLAY_QUEUE {
            self.failed.pop_front();
        }
        self.failed.push_back(FailedLayout {
            scenario: self.scenario as u32,
            episode_seed: self.episode_seed,
            left,
        });
    }

    fn next_episode(&mut self, run: &RunConfig, progress: f32) -> Result<(), ScenarioError> {
        let replay = run.replay_failures > 0.0
            && !self.failed.is_empty()
            && self.rng.gen::<f32>() < run.replay_failures;
        let queued = if replay {
            self.failed.pop_front()
        } else {
            None
        };
        match queued {
            Some(r) => {
                self.scenario = (r.scenario as usize).min(self.envs.len() - 1);
                self.episode_seed = r.episode_seed;
                self.replays_left = Some(r.left - 1);
            }
            None => {
                let k = pick(&mut self.rng, run, self.envs.len(), progress);
                self.scenario = k;
                self.episode_seed = TRAIN_SEED_BASE + (self.rng.gen::<u64>() >> 16);
                self.replays_left = None;
            }
        }
        self.envs[self.scenario].reset(self.episode_seed)?;
        self.actions.clear();
        Ok(())
    }

    /// The environment of the episode in flight (what an expert reads to label a state).
    pub fn env(&self) -> &Env {
        &self.envs[self.scenario]
    }

    /// The current observation.
    pub fn observation(&self) -> Observation {
        self.envs[self.scenario].observation()
    }

    /// Applies `action` (sanitised as the runtime would); when the episode ends, starts the
    /// next one, picked at training `progress`.
    pub fn step(
        &mut self,
        action: [f32; ACTION_DIM],
        run: &RunConfig,
        progress: f32,
    ) -> Result<Transition, ScenarioError> {
        let applied = Action(action).sanitized();
        self.actions.push(applied.0);
        let r: StepResult = self.envs[self.scenario].step(applied);
        let mut finished = None;
        if r.terminated || r.truncated {
            let env = &self.envs[self.scenario];
            let success = env.outcome() == Some(Outcome::Success);
            finished = Some(Finished {
                ret: env.stats().episode_return,
                success,
            });
            self.queue_failure(run, success);
            self.next_episode(run, progress)?;
        }
        Ok(Transition {
            next_obs: r.obs,
            reward: r.reward,
            terminated: r.terminated,
            truncated: r.truncated && !r.terminated,
            finished,
        })
    }

    /// `steps` steps with the Gaussian policy into [`Slot::buf`], then GAE.
    fn rollout(
        &mut self,
        p: &Inference,
        cfg: &RolloutCfg,
        run: &RunConfig,
        progress: f32,
    ) -> Result<(), ScenarioError> {
        self.buf.clear();
        for _ in 0..cfg.steps {
            let o = self.observation();
            self.buf.obs.extend_from_slice(&o.0);
            let d = self.sampler.decide(p, &o.0, &mut self.rng);
            self.buf.act.extend_from_slice(&d.action);
            self.buf.logp.push(d.log_prob);
            self.buf.val.push(d.value);
            let tr = self.step(d.action, run, progress)?;
            let mut rew = tr.reward * cfg.reward_scale;
            if tr.truncated {
                // Time limit: the state still had a future; bootstrap from its value.
                rew += cfg.gamma * self.sampler.value(p, &tr.next_obs.0);
            }
            self.buf.rew.push(rew);
            let ended = tr.terminated || tr.truncated;
            self.buf.done.push(if ended { 1.0 } else { 0.0 });
            if let Some(f) = tr.finished {
                self.buf.finished.push(f);
            }
        }
        let last_value = self.sampler.value(p, &self.observation().0);
        self.buf.gae(cfg.gamma, cfg.lambda, last_value);
        Ok(())
    }
}

/// The constants of an on-policy rollout.
#[derive(Clone, Copy, Debug)]
pub struct RolloutCfg {
    /// Steps per slot.
    pub steps: usize,
    /// Discount.
    pub gamma: f32,
    /// GAE lambda.
    pub lambda: f32,
    /// Learning-side reward multiplier.
    pub reward_scale: f32,
}

/// Rollout buffers: one slot's rollout, or (flattened in slot order) every slot's, what
/// an on-policy update learns from.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Observations, `n * OBS_DIM`.
    pub obs: Vec<f32>,
    /// Unclipped actions, `n * ACTION_DIM`.
    pub act: Vec<f32>,
    /// Log-probabilities at sampling time.
    pub logp: Vec<f32>,
    /// Learning-scale rewards (time-limit bootstrap included).
    pub rew: Vec<f32>,
    /// 1 where an episode ended after the step.
    pub done: Vec<f32>,
    /// Values at sampling time.
    pub val: Vec<f32>,
    /// GAE advantages.
    pub adv: Vec<f32>,
    /// Value targets (`adv + val`).
    pub ret: Vec<f32>,
    /// Episodes that finished during the rollout.
    pub finished: Vec<Finished>,
}

impl Batch {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.logp.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.logp.is_empty()
    }

    fn columns(&mut self) -> [&mut Vec<f32>; 8] {
        [
            &mut self.obs,
            &mut self.act,
            &mut self.logp,
            &mut self.rew,
            &mut self.done,
            &mut self.val,
            &mut self.adv,
            &mut self.ret,
        ]
    }

    /// Empties every buffer for the next rollout.
    pub fn clear(&mut self) {
        self.columns().into_iter().for_each(Vec::clear);
        self.finished.clear();
    }

    /// Appends `other`'s samples and finished episodes.
    fn extend(&mut self, other: &mut Batch) {
        for (a, b) in self.columns().into_iter().zip(other.columns()) {
            a.extend_from_slice(b);
        }
        self.finished.extend_from_slice(&other.finished);
    }

    /// Fills `adv` (GAE) and `ret` from `rew`, `val`, `done` and the value after the last
    /// step.
    pub fn gae(&mut self, gamma: f32, lambda: f32, last_value: f32) {
        gae(
            &self.rew,
            &self.val,
            &self.done,
            gamma,
            lambda,
            last_value,
            &mut self.adv,
        );
        self.ret.clear();
        self.ret
            .extend(self.adv.iter().zip(&self.val).map(|(a, v)| a + v));
    }
}

/// One rollout of `cfg.steps` from every slot (in parallel) with the policy `ac`, gathered
/// into `b` in slot order.
pub fn collect(
    slots: &mut [Slot],
    ac: &ActorCritic,
    cfg: &RolloutCfg,
    run: &RunConfig,
    progress: f32,
    b: &mut Batch,
) -> Result<(), ScenarioError> {
    let p = &Inference::new(ac);
    slots
        .par_iter_mut()
        .try_for_each(|s| s.rollout(p, cfg, run, progress))?;
    b.clear();
    for s in slots.iter_mut() {
        b.extend(&mut s.buf);
    }
    debug_assert_eq!(b.obs.len(), b.len() * OBS_DIM);
    Ok(())
}

/// Generalised advantage estimation over one slot's rollout, cut at episode ends.
pub fn gae(
    rew: &[f32],
    val: &[f32],
    done: &[f32],
    gamma: f32,
    lambda: f32,
    last_value: f32,
    adv: &mut Vec<f32>,
) {
    let t = rew.len();
    adv.clear();
    adv.resize(t, 0.0);
    let mut last = 0.0;
    for i in (0..t).rev() {
        let next_value = if i + 1 == t { last_value } else { val[i + 1] };
        let nonterminal = 1.0 - done[i];
        let delta = rew[i] + gamma * next_value * nonterminal - val[i];
        last = delta + gamma * lambda * nonterminal * last;
        adv[i] = last;
    }
}

/// Normalises `v` to zero mean and unit standard deviation (in f64; no-op below 2 values).
pub fn normalize(v: &mut [f32]) {
    let n = v.len();
    if n < 2 {
        return;
    }
    let mean = v.iter().map(|x| *x as f64).sum::<f64>() / n as f64;
    let var = v.iter().map(|x| (*x as f64 - mean).powi(2)).sum::<f64>() / n as f64;
    let sd = var.sqrt() + 1e-8;
    v.iter_mut()
        .for_each(|x| *x = ((*x as f64 - mean) / sd) as f32);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_golden_with_termination_cut() {
        // Three steps, the second ends an episode.
        let mut s = Batch {
            rew: vec![1.0, 2.0, 3.0],
            val: vec![0.5, 0.25, 1.0],
            done: vec![0.0, 1.0, 0.0],
            ..Batch::default()
        };
        let (g, l) = (0.9f32, 0.8f32);
        s.gae(g, l, 2.0);
        let d2 = 3.0 + g * 2.0 - 1.0;
        let d1 = 2.0 - 0.25;
        let d0 = 1.0 + g * 0.25 - 0.5;
        let a2 = d2;
        let a1 = d1;
        let a0 = d0 + g * l * a1;
        for (x, y) in s.adv.iter().zip([a0, a1, a2]) {
            assert!((x - y).abs() < 1e-6, "{:?}", s.adv);
        }
        assert!((s.ret[0] - (a0 + 0.5)).abs() < 1e-6);
        assert!((s.ret[2] - (a2 + 1.0)).abs() < 1e-6);
        // clear() empties every buffer for the next rollout.
        s.finished.push(Finished {
            ret: 1.0,
            success: true,
        });
        s.clear();
        assert!(s.rew.is_empty() && s.adv.is_empty() && s.ret.is_empty() && s.finished.is_empty());
    }

    #[test]
    fn a_saved_generator_continues_mid_stream() {
        let mut r = stream_rng(7, 3);
        let _: [u64; 5] = r.gen();
        let bytes = postcard::to_allocvec(&r).unwrap();
        let mut back: ChaCha8Rng = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(r.gen::<u64>(), back.gen::<u64>());
    }

    #[test]
    fn progressive_curriculum_unlocks_in_order() {
        let run = RunConfig {
            curriculum: Curriculum::Progressive,
            curriculum_ramp: 0.5,
            ..RunConfig::default()
        };
        let mut r = stream_rng(1, 1);
        assert!((0..200).all(|_| pick(&mut r, &run, 4, 0.0) == 0));
        assert!((0..200).all(|_| pick(&mut r, &run, 4, 0.2) <= 1));
        let late: Vec<usize> = (0..400).map(|_| pick(&mut r, &run, 4, 0.9)).collect();
        assert!((0..4).all(|k| late.contains(&k)));
    }

    #[test]
    fn weighted_picks_follow_the_weights() {
        let mut r = stream_rng(1, 0);
        let w = [1.0f32, 0.0, 3.0];
        let mut n = [0usize; 3];
        for _ in 0..4000 {
            n[pick_weighted(&mut r, 3, |i| w[i])] += 1;
        }
        assert_eq!(n[1], 0);
        assert!((n[2] as f64 / n[0] as f64 - 3.0).abs() < 0.4, "{n:?}");
    }

    #[test]
    fn normalize_gives_zero_mean_unit_std() {
        let mut v = vec![1.0, 2.0, 3.0, 10.0];
        normalize(&mut v);
        let m: f32 = v.iter().sum::<f32>() / 4.0;
        let s: f32 = (v.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / 4.0).sqrt();
        assert!(m.abs() < 1e-6 && (s - 1.0).abs() < 1e-5);
    }

    #[test]
    fn a_restored_slot_continues_as_the_original() {
        let scen = [
            Scenario::by_name("paper-1").unwrap(),
            Scenario::by_name("random-2").unwrap(),
        ];
        let (reward, run) = (RewardConfig::default(), RunConfig::default());
        let mut a = Slot::new(&scen, &reward, &run, 9, 2).unwrap();
        for k in 0..700 {
            let x = (k as f32 * 0.37).sin();
            a.step([x, 0.5, -x, 0.2], &run, 0.0).unwrap();
        }
        let mut b = Slot::restore(&scen, &reward, &a.state()).unwrap();
        for _ in 0..300 {
            let (ta, tb) = (
                a.step([0.1, 0.9, 0.3, 0.9], &run, 0.0).unwrap(),
                b.step([0.1, 0.9, 0.3, 0.9], &run, 0.0).unwrap(),
            );
            assert_eq!(ta.next_obs.0, tb.next_obs.0);
            assert_eq!(ta.finished, tb.finished);
        }
        assert_eq!(a.state(), b.state());
    }

    /// Steps `slot` with `action` until an episode ends; that episode's result.
    fn fly_to_the_end(slot: &mut Slot, run: &RunConfig, action: [f32; ACTION_DIM]) -> Finished {
        for _ in 0..100_000 {
            if let Some(f) = slot.step(action, run, 0.0).unwrap().finished {
                return f;
            }
        }
        panic!("no episode ended");
    }

    #[test]
    fn a_failed_layout_is_replayed_up_to_the_limit_then_a_fresh_one_is_drawn() {
        let scen = [
            Scenario::by_name("paper-1").unwrap(),
            Scenario::by_name("random-2").unwrap(),
        ];
        let reward = RewardConfig::default();
        let run = RunConfig {
            replay_failures: 1.0,
            replay_limit: 2,
            ..RunConfig::default()
        };
        // Full throttle away from everything: every episode fails.
        let away = [-1.0, 1.0, -1.0, 1.0];
        let mut a = Slot::new(&scen, &reward, &run, 4, 0).unwrap();
        let first = a.episode();
        let mut seen = vec![first];
        for _ in 0..3 {
            assert!(!fly_to_the_end(&mut a, &run, away).success);
            seen.push(a.episode());
        }
        // The failure is flown twice more (the limit), then a fresh layout is drawn.
        assert_eq!(&seen[..3], &[first, first, first]);
        assert_ne!(seen[3], first);
        assert_eq!(a.failed().count(), 0);
        // The fresh layout fails too and is queued; the state carries the queue.
        assert!(!fly_to_the_end(&mut a, &run, away).success);
        assert_eq!(a.episode(), seen[3]);
        let st = a.state();
        assert_eq!(st.replays_left, Some(1));
        let b = Slot::restore(&scen, &reward, &st).unwrap();
        assert_eq!(b.state(), st);
    }

    #[test]
    fn without_replay_a_failure_is_not_queued_and_the_draws_are_unchanged() {
        let scen = [Scenario::by_name("random-2").unwrap()];
        let reward = RewardConfig::default();
        let off = RunConfig::default();
        assert_eq!(off.replay_failures, 0.0);
        let mut a = Slot::new(&scen, &reward, &off, 4, 0).unwrap();
        // The draws of the fresh episodes, computed as next_episode makes them.
        let mut r = stream_rng(4, 1);
        let mut want = Vec::new();
        for _ in 0..3 {
            let k = pick(&mut r, &off, 1, 0.0);
            want.push((k, TRAIN_SEED_BASE + (r.gen::<u64>() >> 16)));
        }
        let mut got = vec![a.episode()];
        for _ in 0..2 {
            assert!(!fly_to_the_end(&mut a, &off, [-1.0, 1.0, -1.0, 1.0]).success);
            got.push(a.episode());
        }
        assert_eq!(got, want);
        assert_eq!(a.failed().count(), 0);
    }
}
