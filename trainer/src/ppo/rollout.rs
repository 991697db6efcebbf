//! Rollouts: each of `num_envs` slots owns an environment per scenario, its own random
//! stream and its own buffers, so slots can run on any thread in any order and give the same
//! bits (the policy is fixed during a rollout). GAE runs per slot.

use super::config::{Curriculum, PpoConfig};
use super::policy::{Inference, Sampler};
use crate::env::{Env, StepResult};
use crate::reward::RewardConfig;
use crate::scenario::{Scenario, ScenarioError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::action::ACTION_DIM;
use runtime::{Action, Outcome};

/// Training episode seeds are `TRAIN_SEED_BASE + (draw mod 2^48)`: disjoint from the
/// evaluation seeds 0..999 and from the validation seeds at [`super::EVAL_SEED_BASE`].
pub const TRAIN_SEED_BASE: u64 = 1 << 32;

/// A finished training episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Finished {
    /// Unscaled episode return.
    pub ret: f32,
    /// Ended in success.
    pub success: bool,
}

/// Saved random-generator position (ChaCha8: seed, stream, word position).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RngState {
    /// 32-byte key.
    pub seed: [u8; 32],
    /// Stream id.
    pub stream: u64,
    /// Word position in the stream.
    pub word_pos: u128,
}

impl RngState {
    /// The position of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> RngState {
        RngState {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }

    /// A generator at this position.
    pub fn restore(&self) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::from_seed(self.seed);
        r.set_stream(self.stream);
        r.set_word_pos(self.word_pos);
        r
    }
}

/// The generator for stream `stream` of the run seeded by `seed`.
pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// What a slot needs to be rebuilt exactly: its generator, the current episode's scenario
/// and seed, and the actions flown so far in it (replayed on restore; the environment is
/// deterministic).
#[derive(Clone, Debug, PartialEq)]
pub struct SlotState {
    /// The slot's generator.
    pub rng: RngState,
    /// Index of the current episode's scenario in the training set.
    pub scenario: u32,
    /// The current episode's seed.
    pub episode_seed: u64,
    /// Actions (clipped, as the environment received them) flown in the current episode.
    pub actions: Vec<[f32; ACTION_DIM]>,
}

/// One slot's rollout buffers, `T` steps: what PPO's and the baselines' on-policy
/// rollouts fill and their updates read.
#[derive(Clone, Debug, Default)]
pub struct Buffers {
    /// Observations, `T * OBS_DIM`.
    pub obs: Vec<f32>,
    /// Unclipped sampled actions, `T * ACTION_DIM`.
    pub act: Vec<f32>,
    /// Log-probabilities at sampling time.
    pub logp: Vec<f32>,
    /// Scaled rewards, the truncation bootstrap folded in.
    pub rew: Vec<f32>,
    /// 1 where the episode ended at this step.
    pub done: Vec<f32>,
    /// Critic values at sampling time.
    pub val: Vec<f32>,
    /// GAE advantages.
    pub adv: Vec<f32>,
    /// Returns, advantage + value.
    pub ret: Vec<f32>,
    /// Episodes finished during the rollout.
    pub finished: Vec<Finished>,
}

impl Buffers {
    /// Empties every buffer, keeping the allocations.
    pub fn clear(&mut self) {
        for v in [
            &mut self.obs,
            &mut self.act,
            &mut self.logp,
            &mut self.rew,
            &mut self.done,
            &mut self.val,
            &mut self.adv,
            &mut self.ret,
        ] {
            v.clear();
        }
        self.finished.clear();
    }

    /// Generalised advantage estimation ([`gae`]) into `adv` and `ret`; `last_value` is the
    /// value of the state after the last step (ignored when that step ended an episode).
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

/// One environment slot and its rollout buffers.
pub struct Slot {
    course: Course,
    sampler: Sampler,
    /// The last rollout.
    pub buf: Buffers,
}

/// Picks a scenario index for a new episode.
fn pick(rng: &mut ChaCha8Rng, cfg: &PpoConfig, k: usize, progress: f32) -> usize {
    let in_play = match cfg.curriculum {
        Curriculum::Mixture => k,
        Curriculum::Progressive => {
            let p = (progress / cfg.curriculum_ramp).min(1.0);
            (1 + (p * (k.saturating_sub(1)) as f32).floor() as usize).min(k)
        }
    };
    pick_weighted(rng, in_play, |i| {
        cfg.mix_weights.get(i).copied().unwrap_or(1.0)
    })
}

/// Index `i < n` drawn with probability proportional to `w(i)` (one uniform draw from
/// `rng`); the last positive weight when rounding leaves the draw past the total, 0 when
/// every weight is 0. PPO's mixture and the baselines' slots both pick episodes with it.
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

/// Checks mixture weights against the training scenarios: none (equal weights) or exactly
/// one per scenario, in the set's order. A list of another length is a configuration
/// mistake (weights meant for another set), never silently cut or padded.
pub fn check_mix_weights(weights: &[f32], scenarios: &[Scenario]) -> Result<(), String> {
    if weights.is_empty() || weights.len() == scenarios.len() {
        return Ok(());
    }
    let names: Vec<&str> = scenarios.iter().map(|s| s.name.as_str()).collect();
    Err(format!(
        "mix_weights has {} entries but the training set has {} scenarios ({}): give one weight per scenario in that order, or none for equal weights",
        weights.len(),
        scenarios.len(),
        names.join(", ")
    ))
}

/// A slot's environments (one per training scenario), its random stream, and the episode
/// in flight: its scenario, its seed and every action flown in it, so that
/// [`Course::state`] and [`Course::restore`] rebuild it exactly (the environment is
/// deterministic). PPO's slots and the baselines' slots both fly through one.
pub struct Course {
    envs: Vec<Env>,
    /// The slot's random stream (scenario picks, episode seeds, action noise).
    pub rng: ChaCha8Rng,
    scenario: usize,
    episode_seed: u64,
    actions: Vec<[f32; ACTION_DIM]>,
}

impl Course {
    /// The environments for `scenarios`, no episode started yet ([`Course::start`]).
    pub fn new(
        scenarios: &[Scenario],
        reward: &RewardConfig,
        rng: ChaCha8Rng,
    ) -> Result<Course, ScenarioError> {
        let envs = scenarios
            .iter()
            .map(|s| Env::new(s.clone(), reward.clone(), 0))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Course {
            envs,
            rng,
            scenario: 0,
            episode_seed: 0,
            actions: Vec::new(),
        })
    }

    /// Starts an episode of scenario `scenario` with a seed drawn from the stream.
    pub fn start(&mut self, scenario: usize) -> Result<(), ScenarioError> {
        self.scenario = scenario;
        self.episode_seed = TRAIN_SEED_BASE + (self.rng.gen::<u64>() >> 16);
        self.envs[scenario].reset(self.episode_seed)?;
        self.actions.clear();
        Ok(())
    }

    /// Number of training scenarios.
    pub fn scenarios(&self) -> usize {
        self.envs.len()
    }

    /// The environment of the episode in flight.
    pub fn env(&self) -> &Env {
        &self.envs[self.scenario]
    }

    /// Flies `action`, clamped to `[-1, 1]` as the environment receives it, and records it.
    pub fn step(&mut self, action: [f32; ACTION_DIM]) -> StepResult {
        let applied = Action(action).sanitized();
        self.actions.push(applied.0);
        self.envs[self.scenario].step(applied)
    }

    /// What rebuilds this course exactly.
    pub fn state(&self) -> SlotState {
        SlotState {
            rng: RngState::of(&self.rng),
            scenario: self.scenario as u32,
            episode_seed: self.episode_seed,
            actions: self.actions.clone(),
        }
    }

    /// Rebuilds a course from [`Course::state`] by replaying its episode. The caller checks
    /// `st.scenario` against the set (an index outside it takes the last scenario).
    pub fn restore(
        scenarios: &[Scenario],
        reward: &RewardConfig,
        st: &SlotState,
    ) -> Result<Course, ScenarioError> {
        let mut c = Course::new(scenarios, reward, st.rng.restore())?;
        c.scenario = (st.scenario as usize).min(scenarios.len().saturating_sub(1));
        c.episode_seed = st.episode_seed;
        let env = &mut c.envs[c.scenario];
        env.reset(st.episode_seed)?;
        for a in &st.actions {
            env.step(Action(*a));
        }
        c.actions = st.actions.clone();
        Ok(c)
    }
}

impl Slot {
    /// A slot with generator `rng`, starting its first episode.
    pub fn new(
        scenarios: &[Scenario],
        reward: &RewardConfig,
        cfg: &PpoConfig,
        rng: ChaCha8Rng,
        progress: f32,
    ) -> Result<Slot, ScenarioError> {
        let mut course = Course::new(scenarios, reward, rng)?;
        let k = pick(&mut course.rng, cfg, scenarios.len(), progress);
        course.start(k)?;
        Ok(Slot::around(course))
    }

    fn around(course: Course) -> Slot {
        Slot {
            course,
            sampler: Sampler::default(),
            buf: Buffers::default(),
        }
    }

    /// The slot's state for a checkpoint.
    pub fn state(&self) -> SlotState {
        self.course.state()
    }

    /// Rebuilds a slot from its saved state by replaying the current episode.
    pub fn restore(
        scenarios: &[Scenario],
        reward: &RewardConfig,
        st: &SlotState,
    ) -> Result<Slot, ScenarioError> {
        Ok(Slot::around(Course::restore(scenarios, reward, st)?))
    }

    /// Flies `t` steps with the current policy, then computes GAE.
    pub fn rollout(
        &mut self,
        ac: &Inference,
        cfg: &PpoConfig,
        t: usize,
        progress: f32,
    ) -> Result<(), ScenarioError> {
        self.buf.clear();
        let k = self.course.scenarios();
        for _ in 0..t {
            let o = self.course.env().observation();
            self.buf.obs.extend_from_slice(&o.0);
            let d = self.sampler.decide(ac, &o.0, &mut self.course.rng);
            self.buf.act.extend_from_slice(&d.action);
            self.buf.logp.push(d.log_prob);
            self.buf.val.push(d.value);
            let r = self.course.step(d.action);
            let mut rew = r.reward * cfg.reward_scale;
            if r.truncated && !r.terminated {
                // Time limit: the state still had a future; bootstrap from its value.
                rew += cfg.gamma * self.sampler.value(ac, &r.obs.0);
            }
            self.buf.rew.push(rew);
            let ended = r.terminated || r.truncated;
            self.buf.done.push(if ended { 1.0 } else { 0.0 });
            if ended {
                let env = self.course.env();
                self.buf.finished.push(Finished {
                    ret: env.stats().episode_return,
                    success: env.outcome() == Some(Outcome::Success),
                });
                let next = pick(&mut self.course.rng, cfg, k, progress);
                self.course.start(next)?;
            }
        }
        let last_obs = self.course.env().observation();
        let last_value = self.sampler.value(ac, &last_obs.0);
        self.buf.gae(cfg.gamma, cfg.gae_lambda, last_value);
        Ok(())
    }
}

/// Generalised advantage estimation (Schulman et al., 2016) over one stream of steps, the
/// one implementation every learner uses: fills `adv`; `done[i]` is 1 where step `i` ended
/// an episode (by termination, or by truncation with the bootstrap already folded into
/// `rew[i]`); `last_value` is the value of the state after the last step.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_golden_with_termination_cut() {
        // Three steps, the second ends an episode.
        let mut s = Buffers {
            rew: vec![1.0, 2.0, 3.0],
            val: vec![0.5, 0.25, 1.0],
            done: vec![0.0, 1.0, 0.0],
            ..Buffers::default()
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
    fn rng_state_round_trips_mid_stream() {
        let mut r = stream_rng(7, 3);
        let _: [u64; 5] = r.gen();
        let st = RngState::of(&r);
        let mut back = st.restore();
        assert_eq!(r.gen::<u64>(), back.gen::<u64>());
    }

    #[test]
    fn progressive_curriculum_unlocks_in_order() {
        let cfg = PpoConfig {
            curriculum: Curriculum::Progressive,
            curriculum_ramp: 0.5,
            ..PpoConfig::default()
        };
        let mut r = stream_rng(1, 1);
        assert!((0..200).all(|_| pick(&mut r, &cfg, 4, 0.0) == 0));
        assert!((0..200).all(|_| pick(&mut r, &cfg, 4, 0.2) <= 1));
        let late: Vec<usize> = (0..400).map(|_| pick(&mut r, &cfg, 4, 0.9)).collect();
        assert!((0..4).all(|k| late.contains(&k)));
    }
}
