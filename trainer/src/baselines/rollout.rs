//! On-policy rollouts for A2C and TRPO, and the environment slots TD3 steps.
//!
//! Each slot owns one environment per training scenario and its own random stream, so the
//! slots can run on any thread in any order and give the same bits (the policy is fixed
//! during a rollout). Every episode picks its scenario uniformly from the training set and
//! draws its seed from the slot's stream; training seeds start at [`TRAIN_SEED_BASE`],
//! disjoint from the evaluation seeds `0..999`.
//!
//! A slot flies through PPO's [`Course`] (the environments, the stream and the record of the
//! episode in flight that [`Slot::restore`] replays) and picks episodes with PPO's
//! [`pick_weighted`]; seeds, [`Finished`] and GAE are PPO's too. What is the baselines' own
//! is the rollout loop over their actor and critic.

use crate::nn::init::normal;
use crate::nn::{Forward, Mlp};
use crate::ppo::rollout::{pick_weighted, Course, SlotState};
pub use crate::ppo::rollout::{stream_rng, Buffers, Finished, TRAIN_SEED_BASE};
use crate::reward::RewardConfig;
use crate::scenario::{Scenario, ScenarioError};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use runtime::{Observation, Outcome};

/// Stream of a run's seed that initialises the networks (slots use streams `0..num_envs`).
pub const NET_STREAM: u64 = 1 << 20;
/// Stream of a run's seed for learner-side randomness (minibatch order, replay draws,
/// target smoothing noise).
pub const LEARN_STREAM: u64 = (1 << 20) + 1;

/// One step of a slot's environment.
#[derive(Clone, Copy, Debug)]
pub struct Transition {
    /// Observation after the step (of the final state when the episode ended).
    pub next_obs: Observation,
    /// Unscaled reward.
    pub reward: f32,
    /// A terminal state (no bootstrapping).
    pub terminated: bool,
    /// Time limit reached (bootstrap from `next_obs`).
    pub truncated: bool,
    /// The finished episode, when this step ended one (the slot has already reset).
    pub finished: Option<Finished>,
}

/// One environment slot: an environment per training scenario and a random stream.
pub struct Slot {
    course: Course,
    weights: Vec<f32>,
}

/// `n` slots over `scenarios`, slot `k` drawing from random stream `k` of `seed`: the one
/// way every baseline builds its environments.
pub fn make_slots(
    scenarios: &[Scenario],
    weights: &[f32],
    reward: &RewardConfig,
    seed: u64,
    n: usize,
) -> Result<Vec<Slot>, ScenarioError> {
    (0..n)
        .map(|k| Slot::new(scenarios, weights, reward, stream_rng(seed, k as u64)))
        .collect()
}

impl Slot {
    /// A slot over `scenarios` with generator `rng`, starting its first episode. Each
    /// episode picks scenario `i` with probability proportional to `weights[i]` (missing
    /// weights are 1; empty = uniform), as PPO's `mix_weights`.
    pub fn new(
        scenarios: &[Scenario],
        weights: &[f32],
        reward: &RewardConfig,
        rng: ChaCha8Rng,
    ) -> Result<Slot, ScenarioError> {
        let mut s = Slot::around(Course::new(scenarios, reward, rng)?, weights);
        s.next_episode()?;
        Ok(s)
    }

    fn around(course: Course, weights: &[f32]) -> Slot {
        let weights = (0..course.scenarios())
            .map(|i| weights.get(i).copied().unwrap_or(1.0))
            .collect();
        Slot { course, weights }
    }

    /// What rebuilds this slot exactly: its generator, the current episode's scenario and
    /// seed, and the (clamped) actions flown in it so far.
    pub fn state(&self) -> SlotState {
        self.course.state()
    }

    /// Rebuilds a slot from [`Slot::state`] by replaying its current episode. The caller
    /// checks `st.scenario` against the set (an index outside it takes the last scenario).
    pub fn restore(
        scenarios: &[Scenario],
        weights: &[f32],
        reward: &RewardConfig,
        st: &SlotState,
    ) -> Result<Slot, ScenarioError> {
        Ok(Slot::around(
            Course::restore(scenarios, reward, st)?,
            weights,
        ))
    }

    /// The slot's random stream (episode draws and action noise).
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.course.rng
    }

    fn next_episode(&mut self) -> Result<(), ScenarioError> {
        let w = &self.weights;
        let k = pick_weighted(&mut self.course.rng, w.len(), |i| w[i]);
        self.course.start(k)
    }

    /// The current observation.
    pub fn observation(&self) -> Observation {
        self.course.env().observation()
    }

    /// Applies `action` (clamped to `[-1, 1]` here); resets when the episode ends.
    pub fn step(&mut self, action: [f32; ACTION_DIM]) -> Result<Transition, ScenarioError> {
        let r = self.course.step(action);
        let mut finished = None;
        if r.terminated || r.truncated {
            let env = self.course.env();
            finished = Some(Finished {
                ret: env.stats().episode_return,
                success: env.outcome() == Some(Outcome::Success),
            });
            self.next_episode()?;
        }
        Ok(Transition {
            next_obs: r.obs,
            reward: r.reward,
            terminated: r.terminated,
            truncated: r.truncated && !r.terminated,
            finished,
        })
    }
}

/// Rollout settings shared by A2C and TRPO.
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

/// Flies `cfg.steps` steps of `slot` with the Gaussian policy `(actor, log_std)` and fills
/// `buf`, GAE included.
pub fn rollout(
    slot: &mut Slot,
    actor: &Mlp,
    log_std: &[f32],
    critic: &Mlp,
    cfg: &RolloutCfg,
    buf: &mut Buffers,
) -> Result<(), ScenarioError> {
    let mut fa = Forward::default();
    let mut fc = Forward::default();
    buf.clear();
    for _ in 0..cfg.steps {
        let o = slot.observation();
        buf.obs.extend_from_slice(&o.0);
        let mean = fa.run(actor, &o.0);
        let mut a = [0.0f32; ACTION_DIM];
        for ((a, m), ls) in a.iter_mut().zip(mean).zip(log_std) {
            *a = m + ls.exp() * normal(slot.rng());
        }
        buf.logp.push(super::gaussian::log_prob(mean, log_std, &a));
        buf.act.extend_from_slice(&a);
        buf.val.push(fc.run(critic, &o.0)[0]);
        let tr = slot.step(a)?;
        let mut r = tr.reward * cfg.reward_scale;
        if tr.truncated {
            r += cfg.gamma * fc.run(critic, &tr.next_obs.0)[0];
        }
        buf.rew.push(r);
        let ended = tr.terminated || tr.truncated;
        buf.done.push(if ended { 1.0 } else { 0.0 });
        if let Some(f) = tr.finished {
            buf.finished.push(f);
        }
    }
    let last = fc.run(critic, &slot.observation().0)[0];
    buf.gae(cfg.gamma, cfg.lambda, last);
    Ok(())
}

/// All slots' rollouts concatenated slot by slot (a fixed order, whatever the threads).
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Samples.
    pub n: usize,
    /// `n * OBS_DIM`.
    pub obs: Vec<f32>,
    /// `n * ACTION_DIM`.
    pub act: Vec<f32>,
    /// Log-probabilities at sampling time.
    pub logp: Vec<f32>,
    /// Advantages.
    pub adv: Vec<f32>,
    /// Value targets.
    pub ret: Vec<f32>,
    /// Finished episodes, slot by slot.
    pub finished: Vec<Finished>,
}

/// Runs every slot's rollout (in parallel) and concatenates them.
pub fn collect(
    slots: &mut [Slot],
    bufs: &mut [Buffers],
    actor: &Mlp,
    log_std: &[f32],
    critic: &Mlp,
    cfg: &RolloutCfg,
) -> Result<Batch, ScenarioError> {
    slots
        .par_iter_mut()
        .zip(bufs.par_iter_mut())
        .map(|(s, b)| rollout(s, actor, log_std, critic, cfg, b))
        .collect::<Result<Vec<()>, _>>()?;
    let mut out = Batch::default();
    for b in bufs.iter() {
        out.n += b.rew.len();
        out.obs.extend_from_slice(&b.obs);
        out.act.extend_from_slice(&b.act);
        out.logp.extend_from_slice(&b.logp);
        out.adv.extend_from_slice(&b.adv);
        out.ret.extend_from_slice(&b.ret);
        out.finished.extend_from_slice(&b.finished);
    }
    debug_assert_eq!(out.obs.len(), out.n * OBS_DIM);
    Ok(out)
}

/// Normalises `v` to zero mean and unit standard deviation (f64 sums, fixed order).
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
    fn weighted_picks_follow_the_weights() {
        let s = Scenario::by_name("paper-1").unwrap();
        let scen = [s.clone(), s.clone(), s];
        let mut slot = Slot::new(
            &scen,
            &[1.0, 0.0, 3.0],
            &RewardConfig::default(),
            stream_rng(1, 0),
        )
        .unwrap();
        let w = slot.weights.clone();
        let mut n = [0usize; 3];
        for _ in 0..4000 {
            n[pick_weighted(slot.rng(), w.len(), |i| w[i])] += 1;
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
}
