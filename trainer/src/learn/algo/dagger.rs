//! Distillation of the classical planner into the deployable actor: DAgger (Ross, Gordon
//! and Bagnell 2011) with the [`Planner`] as the expert.
//!
//! Each round every slot flies `rollout_steps` steps. At every step the planner labels the
//! state with its action; the step itself is flown by the planner with probability `beta`
//! and by the student (its mean action plus Gaussian noise of `explore_std`) otherwise.
//! `beta` falls linearly from `beta_start` to `beta_end` over the first `beta_fraction` of
//! the run, so the data move from the expert's states to the student's own, which is what
//! DAgger is for: a student that only imitated the expert's states would never learn how to
//! come back from its own mistakes (the gap a policy aims at and the planner goes around).
//! The labelled pairs go into a ring of the last `buffer` samples, and the round ends with
//! `updates` Adam steps on the mean squared error between the actor's mean and the label
//! over minibatches drawn from the ring.
//!
//! The student is the same actor MLP every learner deploys, so its snapshot exports, runs
//! in `runtime` and on the MCU like any other. No reward is used (the curve still shows the
//! return of the flown episodes). The planner knows the map; the student only sees the
//! observation, so it learns what of the planner's choice the observation can carry.
//!
//! When the student has flown the recon more than `replan_km` from where the planner's path
//! says it should be, the planner replans from the recon's position before it labels: its
//! pure pursuit would otherwise steer back to a path point behind, often across a radar, and
//! teach the student just that.
//!
//! Each slot's planner (path and progress) is part of the saved state, so a resumed run
//! continues bit for bit.

use crate::checkpoint::PolicySnapshot;
use crate::learn::gaussian::{
    clip_grad_norm, finite, grad_slices, new_actor, param_slices, slice_lens,
};
use crate::learn::learner::{Learner, Progress, Round, ShapeError, Stats};
use crate::learn::rollout::{stream_rng, Finished, Slot, LEARNER_STREAM};
use crate::learn::schema::{
    check_hidden, check_log_std, check_nonneg, check_pos, check_range, check_unit, ConfigError,
    RunConfig, Schedule,
};
use crate::learn::setup::AdamSettings;
use crate::nn::quant::{as_trained, round_onto_grid};
use crate::nn::{
    backward_batch, forward_batch, init::normal, Adam, Forward, Grads, Mlp, Prepared, Tape,
};
use crate::pilot::Pilot;
use crate::planner::{Planner, PlannerState};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};
use world::scenario::ScenarioError;

/// DAgger hyperparameters (the `[dagger]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaggerConfig {
    /// Parallel environment slots.
    pub num_envs: usize,
    /// Steps per slot per round.
    pub rollout_steps: usize,
    /// Probability that the planner flies a step, at the start of the run.
    pub beta_start: f32,
    /// ... and from `beta_fraction` of the run on.
    pub beta_end: f32,
    /// Fraction of the run over which `beta` falls linearly.
    pub beta_fraction: f32,
    /// Standard deviation of the noise added to the student's action when it flies (wider
    /// state coverage around its own path; 0 flies its mean).
    pub explore_std: f32,
    /// Labelled samples kept (a ring: the oldest go first).
    pub buffer: usize,
    /// Adam steps per round.
    pub updates: usize,
    /// Samples per Adam step.
    pub minibatch: usize,
    /// Adam learning rate at the start (annealed linearly to `lr_final_frac` of it, as
    /// PPO's `lr_schedule = "linear"`).
    pub lr: f32,
    /// Learning rate at the end of the run, as a fraction of `lr` (PPO's key).
    pub lr_final_frac: f32,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Weight of the two turn components in the loss against the two speeds (the turn is
    /// what avoids a radar; the speed mostly saturates).
    pub turn_weight: f32,
    /// Replan when the recon is farther than this from its planned position, km (0 never
    /// replans).
    pub replan_km: f32,
    /// L2 penalty on the weights (not the biases), added to the gradient: imitation of the
    /// planner's bang-bang turns otherwise grows large weights, which int8 rounds coarsely.
    pub weight_decay: f32,
    /// Actor hidden widths.
    pub actor_hidden: Vec<usize>,
    /// Log standard deviation recorded in the snapshot (the deployed policy is its mean;
    /// this only matters to a learner that continues from it).
    pub log_std: f32,
    /// Quantisation-aware training, as PPO's key: the student flies and takes its gradients
    /// with its weights on the int8 grid of the exporter, and the saved policy is the
    /// rounded one.
    pub quant_aware: bool,
}

impl Default for DaggerConfig {
    fn default() -> Self {
        DaggerConfig {
            num_envs: 32,
            rollout_steps: 256,
            beta_start: 1.0,
            beta_end: 0.0,
            beta_fraction: 0.3,
            explore_std: 0.1,
            buffer: 1 << 19,
            updates: 64,
            minibatch: 512,
            lr: 1e-3,
            lr_final_frac: 0.1,
            max_grad_norm: 1.0,
            turn_weight: 1.0,
            replan_km: 2.0,
            weight_decay: 0.0,
            actor_hidden: vec![64, 32],
            log_std: -1.0,
            quant_aware: false,
        }
    }
}

impl DaggerConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("dagger.num_envs", self.num_envs, 1, 1024)?;
        check_range("dagger.rollout_steps", self.rollout_steps, 1, 1 << 16)?;
        check_unit("dagger.beta_start", self.beta_start)?;
        check_unit("dagger.beta_end", self.beta_end)?;
        check_unit("dagger.beta_fraction", self.beta_fraction)?;
        check_nonneg("dagger.explore_std", self.explore_std)?;
        check_range("dagger.buffer", self.buffer, 1, 1 << 24)?;
        check_range("dagger.updates", self.updates, 1, 1 << 16)?;
        check_range("dagger.minibatch", self.minibatch, 1, 1 << 16)?;
        check_pos("dagger.lr", self.lr)?;
        check_unit("dagger.lr_final_frac", self.lr_final_frac)?;
        check_pos("dagger.max_grad_norm", self.max_grad_norm)?;
        check_pos("dagger.turn_weight", self.turn_weight)?;
        check_nonneg("dagger.replan_km", self.replan_km)?;
        check_nonneg("dagger.weight_decay", self.weight_decay)?;
        check_hidden("dagger.actor_hidden", &self.actor_hidden)?;
        check_log_std("dagger.log_std", self.log_std)
    }

    /// `beta` at training progress `p` (0..1).
    pub fn beta(&self, p: f32) -> f32 {
        let t = if self.beta_fraction > 0.0 {
            (p / self.beta_fraction).min(1.0)
        } else {
            1.0
        };
        self.beta_start + (self.beta_end - self.beta_start) * t
    }
}

/// The labelled states, a ring of at most `buffer` samples.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Labels {
    /// Observations, `len * OBS_DIM`.
    obs: Vec<f32>,
    /// The planner's actions, `len * ACTION_DIM`.
    act: Vec<f32>,
    /// Where the next sample goes once the ring is full.
    next: usize,
}

impl Labels {
    fn len(&self) -> usize {
        self.act.len() / ACTION_DIM
    }

    fn push(&mut self, obs: &[f32], act: &[f32], cap: usize) {
        if self.len() < cap {
            self.obs.extend_from_slice(obs);
            self.act.extend_from_slice(act);
        } else {
            let i = self.next;
            self.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(obs);
            self.act[i * ACTION_DIM..(i + 1) * ACTION_DIM].copy_from_slice(act);
            self.next = (i + 1) % cap;
        }
    }
}

/// One slot's round: its labelled samples in step order and the episodes that ended.
#[derive(Default)]
struct SlotRound {
    obs: Vec<f32>,
    act: Vec<f32>,
    finished: Vec<Finished>,
}

/// The DAgger learner: the student actor, Adam, the labelled ring and the learner's
/// generator; the slots' planners are rebuilt from their saved progress.
#[derive(Serialize, Deserialize)]
pub struct Dagger {
    /// The student.
    pub actor: Mlp,
    opt: Adam,
    rng: ChaCha8Rng,
    labels: Labels,
    /// Each slot's planner as saved ([`Dagger::round`] works on `experts`).
    saved: Vec<PlannerState>,
    #[serde(skip)]
    experts: Vec<Planner>,
    #[serde(skip)]
    tape: Tape,
    /// The student on the int8 grid (quantisation-aware runs; rebuilt before each use).
    #[serde(skip)]
    grid: Mlp,
}

impl Dagger {
    /// A fresh student from the learner's stream of `seed`.
    pub fn new(cfg: &DaggerConfig, seed: u64) -> Dagger {
        let mut rng = stream_rng(seed, LEARNER_STREAM);
        let actor = new_actor(&cfg.actor_hidden, &mut rng);
        Dagger {
            opt: AdamSettings::TORCH.state(&slice_lens(&actor)),
            actor,
            rng,
            labels: Labels::default(),
            saved: Vec::new(),
            experts: Vec::new(),
            tape: Tape::default(),
            grid: Mlp::default(),
        }
    }

    /// The planners of `slots`: fresh for a new run, as saved after a restore.
    fn experts_for(&mut self, slots: &[Slot]) {
        if self.experts.len() == slots.len() {
            return;
        }
        self.experts = if self.saved.len() == slots.len() {
            self.saved.iter().map(Planner::from_state).collect()
        } else {
            slots
                .iter()
                .map(|s| {
                    let mut e = Planner::default();
                    e.reset(s.env());
                    e
                })
                .collect()
        };
    }

    /// One Adam step on `n` samples: minimises the weighted squared error between the
    /// actor's mean and the labels. Returns the loss.
    pub fn update(&mut self, cfg: &DaggerConfig, obs: &[f32], act: &[f32], lr: f32) -> f32 {
        let n = act.len() / ACTION_DIM;
        // Quantisation-aware: the rounded weights' gradients update the float ones.
        let net = as_trained(&self.actor, cfg.quant_aware, &mut self.grid);
        forward_batch(net, obs, n, &mut self.tape);
        let w = [cfg.turn_weight, 1.0, cfg.turn_weight, 1.0];
        let inv_n = 1.0 / n as f32;
        let mut loss = 0.0f64;
        let dout: Vec<f32> = self
            .tape
            .output()
            .iter()
            .zip(act)
            .enumerate()
            .map(|(k, (m, a))| {
                let d = m - a;
                let wj = w[k % ACTION_DIM];
                loss += (wj * d * d) as f64;
                2.0 * wj * d * inv_n
            })
            .collect();
        let mut g = Grads::zeros_like(&self.actor);
        backward_batch(net, &mut self.tape, &dout, &mut g);
        if cfg.weight_decay > 0.0 {
            for (l, (gw, _)) in self.actor.layers.iter().zip(&mut g.layers) {
                for (d, w) in gw.iter_mut().zip(&l.weights) {
                    *d += 2.0 * cfg.weight_decay * w;
                }
            }
        }
        clip_grad_norm(&mut [&mut g], &mut [], cfg.max_grad_norm);
        let mut params = param_slices(&mut self.actor);
        self.opt.step(&mut params, &grad_slices(&g), lr);
        (loss * inv_n as f64) as f32
    }
}

/// `steps` steps of one slot: the planner labels each state; it flies with probability
/// `beta`, the student (mean plus noise) otherwise.
fn fly(
    slot: &mut Slot,
    expert: &mut Planner,
    student: &Prepared,
    c: &DaggerConfig,
    beta: f32,
    run: &RunConfig,
    progress: f32,
) -> Result<SlotRound, ScenarioError> {
    let mut out = SlotRound::default();
    let mut fwd = Forward::default();
    for _ in 0..c.rollout_steps {
        let o = slot.observation();
        if c.replan_km > 0.0 && expert.off_path_km(slot.env()) > c.replan_km {
            expert.replan(slot.env());
        }
        let label = expert.act(slot.env()).0;
        out.obs.extend_from_slice(&o.0);
        out.act.extend_from_slice(&label);
        let expert_flies = slot.rng().gen::<f32>() < beta;
        let action = if expert_flies {
            label
        } else {
            let mut a = [0.0; ACTION_DIM];
            a.copy_from_slice(student.run(&o.0, &mut fwd));
            for x in &mut a {
                *x += c.explore_std * normal(slot.rng());
            }
            a
        };
        let tr = slot.step(action, run, progress)?;
        if let Some(f) = tr.finished {
            out.finished.push(f);
            expert.reset(slot.env());
        }
    }
    Ok(out)
}

impl Learner for Dagger {
    type Config = DaggerConfig;

    fn round(
        &mut self,
        slots: &mut [Slot],
        run: &RunConfig,
        c: &DaggerConfig,
        at: Progress,
    ) -> Result<Round, ScenarioError> {
        self.experts_for(slots);
        let progress = at.fraction();
        let beta = c.beta(progress);
        let student = Prepared::new(as_trained(&self.actor, c.quant_aware, &mut self.grid));
        let rounds: Vec<SlotRound> = slots
            .par_iter_mut()
            .zip(self.experts.par_iter_mut())
            .map(|(s, e)| fly(s, e, &student, c, beta, run, progress))
            .collect::<Result<_, _>>()?;
        self.saved = self.experts.iter().map(Planner::state).collect();
        let mut round = Round::default();
        for r in rounds {
            for (o, a) in r.obs.chunks(OBS_DIM).zip(r.act.chunks(ACTION_DIM)) {
                self.labels.push(o, a, c.buffer);
            }
            round.steps += (r.act.len() / ACTION_DIM) as u64;
            round.finished.extend(r.finished);
        }
        let lr = Schedule::Linear.at(c.lr, c.lr_final_frac, progress);
        let n = self.labels.len();
        let mb = c.minibatch.min(n);
        let (mut obs, mut act) = (
            Vec::with_capacity(mb * OBS_DIM),
            Vec::with_capacity(mb * ACTION_DIM),
        );
        let mut loss = 0.0;
        for _ in 0..c.updates {
            obs.clear();
            act.clear();
            for _ in 0..mb {
                let i = self.rng.gen_range(0..n);
                obs.extend_from_slice(&self.labels.obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
                act.extend_from_slice(&self.labels.act[i * ACTION_DIM..(i + 1) * ACTION_DIM]);
            }
            loss += self.update(c, &obs, &act, lr);
        }
        round.stats = Stats {
            policy_loss: Some(loss / c.updates as f32),
            lr: Some(lr),
            ..Stats::default()
        };
        Ok(round)
    }

    fn policy(&self, c: &Self::Config) -> PolicySnapshot {
        let mut p = PolicySnapshot::new(&self.actor, &[c.log_std; ACTION_DIM]);
        if c.quant_aware {
            round_onto_grid(&mut p.actor);
        }
        p
    }

    fn finite(&self) -> bool {
        finite(&self.actor)
    }

    fn check(&self, c: &Self::Config) -> Result<(), ShapeError> {
        ShapeError::net(
            "dagger actor",
            &self.actor,
            OBS_DIM,
            &c.actor_hidden,
            ACTION_DIM,
        )?;
        ShapeError::adam("dagger", &self.opt, &slice_lens(&self.actor))?;
        if !self.saved.is_empty() && self.saved.len() != c.num_envs {
            return Err(ShapeError(format!(
                "dagger: {} planner states saved for {} slots",
                self.saved.len(),
                c.num_envs
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beta_falls_linearly_then_holds() {
        let c = DaggerConfig {
            beta_start: 1.0,
            beta_end: 0.2,
            beta_fraction: 0.5,
            ..DaggerConfig::default()
        };
        assert_eq!(c.beta(0.0), 1.0);
        assert!((c.beta(0.25) - 0.6).abs() < 1e-6);
        assert!((c.beta(0.5) - 0.2).abs() < 1e-6);
        assert!((c.beta(0.9) - 0.2).abs() < 1e-6);
    }

    #[test]
    fn the_ring_keeps_the_newest_samples() {
        let mut l = Labels::default();
        for k in 0..5 {
            let o = [k as f32; OBS_DIM];
            let a = [k as f32; ACTION_DIM];
            l.push(&o, &a, 3);
        }
        assert_eq!(l.len(), 3);
        // 0, 1, 2 went in; 3 replaced 0 and 4 replaced 1.
        let firsts: Vec<f32> = l.act.chunks(ACTION_DIM).map(|a| a[0]).collect();
        assert_eq!(firsts, vec![3.0, 4.0, 2.0]);
        assert_eq!(l.obs[OBS_DIM], 4.0);
    }

    #[test]
    fn updates_fit_the_labels() {
        let c = DaggerConfig {
            actor_hidden: vec![16],
            ..DaggerConfig::default()
        };
        let mut l = Dagger::new(&c, 1);
        let mut r = stream_rng(2, 0);
        let obs: Vec<f32> = (0..64 * OBS_DIM).map(|_| r.gen_range(-1.0..1.0)).collect();
        // A label the network can represent: a fixed function of two features.
        let act: Vec<f32> = obs
            .chunks(OBS_DIM)
            .flat_map(|o| [0.5 * o[0], o[1].tanh(), -0.3, 0.8])
            .collect();
        let first = l.update(&c, &obs, &act, 3e-3);
        let mut last = first;
        for _ in 0..300 {
            last = l.update(&c, &obs, &act, 3e-3);
        }
        assert!(last < 0.05 * first, "{first} -> {last}");
    }

    #[test]
    fn weight_decay_keeps_the_weights_smaller() {
        let mut r = stream_rng(4, 0);
        let obs: Vec<f32> = (0..32 * OBS_DIM).map(|_| r.gen_range(-1.0..1.0)).collect();
        let act: Vec<f32> = obs
            .chunks(OBS_DIM)
            .flat_map(|o| [3.0 * o[0], -2.0 * o[1], 1.0, -1.0])
            .collect();
        let norm = |l: &Dagger| -> f32 {
            l.actor
                .layers
                .iter()
                .flat_map(|x| &x.weights)
                .map(|w| w * w)
                .sum()
        };
        let run = |wd: f32| {
            let c = DaggerConfig {
                actor_hidden: vec![16],
                weight_decay: wd,
                ..DaggerConfig::default()
            };
            let mut l = Dagger::new(&c, 1);
            for _ in 0..200 {
                l.update(&c, &obs, &act, 3e-3);
            }
            l
        };
        let (plain, decayed) = (run(0.0), run(0.05));
        assert!(
            norm(&decayed) < 0.8 * norm(&plain),
            "{} vs {}",
            norm(&decayed),
            norm(&plain)
        );
    }
}
