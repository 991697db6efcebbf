//! The PPO-clip update (paper Algorithm 1, eq. 7): epochs over shuffled minibatches of the
//! rollout, clipped surrogate, value loss, entropy bonus, global gradient-norm clip, Adam.
//!
//! Per minibatch the actor side (surrogate, entropy, log-std) and the critic side (value
//! loss) run on two threads (`rayon::join`); each side's arithmetic is sequential, so the
//! result does not depend on the number of threads. Each side also owns its parameters'
//! share of Adam: the step decided after minibatch `i` (it needs both sides' gradient norms
//! for the global clip) is applied by each side at the start of minibatch `i + 1`, so one
//! join per minibatch does all the work and no core waits while the other runs Adam.

use super::config::PpoConfig;
use crate::checkpoint::PolicySnapshot;
use crate::learn::gaussian::{clip_scale, entropy, ActorCritic, HALF_LN_2PI};
use crate::learn::learner::{Learner, Progress, Round, ShapeError, Stats};
use crate::learn::rollout::{collect, Batch, RolloutCfg, Slot};
use crate::learn::schema::RunConfig;
use crate::learn::setup::{AdamOver, Fresh};
use crate::nn::quant::{as_trained, on_weight_grid, round_onto_grid};
use crate::nn::{backward_batch, forward_batch, Adam, AdamStep, Grads, Mlp, Tape};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};
use world::scenario::ScenarioError;

/// The PPO learner: the actor-critic, Adam, the learner's generator (minibatch shuffles),
/// and scratch that is not saved.
#[derive(Serialize, Deserialize)]
pub struct Ppo {
    /// Networks.
    pub ac: ActorCritic,
    /// Optimiser state.
    pub adam: Adam,
    rng: ChaCha8Rng,
    /// The actor the run started from (`run.init`), which `anchor_coef` pulls toward.
    pub anchor: Option<Mlp>,
    #[serde(skip)]
    update: Update,
    #[serde(skip)]
    batch: Batch,
}

impl Ppo {
    /// Fresh networks from the learner's stream of `seed`, which then shuffles the
    /// minibatches; Adam over all of them.
    pub fn new(cfg: &PpoConfig, seed: u64) -> Ppo {
        let Fresh { ac, adam, rng } = cfg.net.fresh(seed, cfg.adam, AdamOver::ActorCritic);
        Ppo {
            ac,
            adam,
            rng,
            anchor: None,
            update: Update::default(),
            batch: Batch::default(),
        }
    }
}

impl Learner for Ppo {
    type Config = PpoConfig;

    fn round(
        &mut self,
        slots: &mut [Slot],
        run: &RunConfig,
        c: &PpoConfig,
        at: Progress,
    ) -> Result<Round, ScenarioError> {
        let p = c;
        // Schedules run over updates: the budget rounded up to whole rollouts.
        let total = at.budget.div_ceil(p.rollout_steps as u64).max(1);
        let progress = at.updates as f32 / total as f32;
        let lr = p.lr_schedule.at(p.lr, p.lr_final_frac, progress);
        let clip = p.clip_schedule.at(p.clip, p.clip_final_frac, progress);
        let rc = RolloutCfg {
            steps: p.rollout_steps / p.num_envs,
            gamma: p.gamma,
            lambda: p.gae_lambda,
            reward_scale: p.reward_scale,
        };
        // A quantisation-aware run collects with the actor it will deploy.
        let on_grid;
        let flown = if p.quant_aware {
            on_grid = ActorCritic {
                actor: on_weight_grid(&self.ac.actor),
                ..self.ac.clone()
            };
            &on_grid
        } else {
            &self.ac
        };
        collect(slots, flown, &rc, run, progress, &mut self.batch)?;
        let anchor = self.anchor.as_ref().filter(|_| p.anchor_coef > 0.0);
        let st = self.update.run(
            &mut self.ac,
            &mut self.adam,
            &self.batch,
            anchor,
            p,
            lr,
            clip,
            &mut self.rng,
        );
        Ok(Round {
            steps: p.rollout_steps as u64,
            finished: std::mem::take(&mut self.batch.finished),
            stats: Stats {
                policy_loss: Some(st.policy_loss),
                value_loss: Some(st.value_loss),
                entropy: Some(st.entropy),
                approx_kl: Some(st.approx_kl),
                clip_frac: Some(st.clip_frac),
                lr: Some(lr),
                clip: Some(clip),
            },
        })
    }

    fn policy(&self, c: &Self::Config) -> PolicySnapshot {
        let mut p = self.ac.policy();
        if c.quant_aware {
            round_onto_grid(&mut p.actor);
        }
        p
    }

    fn finite(&self) -> bool {
        self.ac.finite()
    }

    fn check(&self, c: &Self::Config) -> Result<(), ShapeError> {
        c.net
            .check(&self.ac, "ppo", &self.adam, AdamOver::ActorCritic)
    }
}

/// Losses and diagnostics of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Mean clipped-surrogate loss over minibatches.
    pub policy_loss: f32,
    /// Mean value loss (0.5 * squared error, before `vf_coef`).
    pub value_loss: f32,
    /// Policy entropy (nats).
    pub entropy: f32,
    /// Approximate KL (`(r - 1) - ln r`), mean over the last epoch's minibatches.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio left `[1 - clip, 1 + clip]`.
    pub clip_frac: f32,
    /// Mean anchor loss over minibatches (before `anchor_coef`; 0 without an anchor).
    pub anchor_loss: f32,
    /// Epochs actually run (fewer when `target_kl` stopped early).
    pub epochs: usize,
}

#[derive(Default)]
struct ActorSide {
    tape: Tape,
    /// The actor on the int8 weight grid (quantisation-aware runs).
    grid: Mlp,
    grads: Option<Grads>,
    dmean: Vec<f32>,
    dlog_std: [f32; ACTION_DIM],
}

#[derive(Default)]
struct CriticSide {
    tape: Tape,
    grads: Option<Grads>,
    dv: Vec<f32>,
}

/// Reusable scratch of the update (nothing here needs saving).
#[derive(Default)]
pub struct Update {
    actor: ActorSide,
    critic: CriticSide,
    idx: Vec<usize>,
    obs: Vec<f32>,
    /// The anchor's mean action for every sample of the batch (empty without an anchor).
    anchor_mu: Vec<f32>,
    anchor_tape: Tape,
}

/// Minibatch samples, gathered.
struct Mb<'a> {
    obs: &'a [f32],
    idx: &'a [usize],
    b: &'a Batch,
    /// The anchor's means over the whole batch, indexed as the batch (empty: no anchor).
    anchor_mu: &'a [f32],
}

struct ActorOut {
    loss: f32,
    anchor: f32,
    kl: f32,
    clipped: usize,
    /// Squared norm of this minibatch's actor and log-std gradients.
    sq_norm: f64,
}

/// One side's slices of the Adam moments, in the order of [`ActorCritic::adam_lens`].
struct Moments<'a> {
    m: &'a mut [Vec<f32>],
    v: &'a mut [Vec<f32>],
}

/// Applies `step` to `net` from `grads` (weights then bias per layer, as
/// [`ActorCritic::adam_lens`]).
fn adam_mlp(step: &AdamStep, net: &mut Mlp, grads: &Grads, mo: &mut Moments) {
    for (k, (l, (gw, gb))) in net.layers.iter_mut().zip(&grads.layers).enumerate() {
        step.apply(&mut l.weights, gw, &mut mo.m[2 * k], &mut mo.v[2 * k]);
        step.apply(&mut l.bias, gb, &mut mo.m[2 * k + 1], &mut mo.v[2 * k + 1]);
    }
}

/// The actor side's share of the actor-critic and of its Adam moments.
struct ActorParams<'a> {
    net: &'a mut Mlp,
    log_std: &'a mut [f32],
    net_mo: Moments<'a>,
    log_std_mo: Moments<'a>,
}

/// The critic side's share.
struct CriticParams<'a> {
    net: &'a mut Mlp,
    mo: Moments<'a>,
}

/// Splits `ac` and `adam` (laid out as [`ActorCritic::adam_lens`]) into the two sides'
/// shares, so that each side applies Adam to its own parameters.
fn split<'a>(ac: &'a mut ActorCritic, adam: &'a mut Adam) -> (ActorParams<'a>, CriticParams<'a>) {
    let layers = (2 * ac.actor.layers.len(), 2 * ac.critic.layers.len());
    let (am, cm, lm) = split_moments(&mut adam.m, layers);
    let (av, cv, lv) = split_moments(&mut adam.v, layers);
    let ActorCritic {
        actor,
        critic,
        log_std,
    } = ac;
    (
        ActorParams {
            net: actor,
            log_std,
            net_mo: Moments { m: am, v: av },
            log_std_mo: Moments { m: lm, v: lv },
        },
        CriticParams {
            net: critic,
            mo: Moments { m: cm, v: cv },
        },
    )
}

impl ActorSide {
    /// Applies Adam's `pending` step to the actor and log-std (from the gradients this side
    /// kept from the previous minibatch).
    fn apply(&mut self, pending: Option<AdamStep>, p: &mut ActorParams) {
        let (Some(step), Some(grads)) = (pending, self.grads.as_ref()) else {
            return;
        };
        adam_mlp(&step, p.net, grads, &mut p.net_mo);
        step.apply(
            p.log_std,
            &self.dlog_std,
            &mut p.log_std_mo.m[0],
            &mut p.log_std_mo.v[0],
        );
    }

    /// Gradients of the clipped surrogate and entropy bonus on `mb`.
    fn run(
        &mut self,
        actor: &Mlp,
        log_std: &[f32],
        mb: &Mb,
        clip: f32,
        cfg: &PpoConfig,
    ) -> ActorOut {
        let n = mb.idx.len();
        let grads = self.grads.get_or_insert_with(|| Grads::zeros_like(actor));
        grads.clear();
        // Quantisation-aware: forward and backward through the rounded weights; their
        // gradients update the float ones (straight-through).
        let net = as_trained(actor, cfg.quant_aware, &mut self.grid);
        forward_batch(net, mb.obs, n, &mut self.tape);
        // Advantage normalisation over the minibatch (unbiased std, as torch's .std()).
        let advs: Vec<f32> = mb.idx.iter().map(|&i| mb.b.adv[i]).collect();
        let (mean, std) = if cfg.norm_adv && n > 1 {
            let m = advs.iter().map(|&a| a as f64).sum::<f64>() / n as f64;
            let v = advs.iter().map(|&a| (a as f64 - m).powi(2)).sum::<f64>() / (n - 1) as f64;
            (m as f32, v.sqrt() as f32)
        } else {
            (0.0, 1.0)
        };
        let inv_std: Vec<f32> = log_std.iter().map(|l| (-l).exp()).collect();
        self.dmean.clear();
        self.dmean.resize(n * ACTION_DIM, 0.0);
        self.dlog_std = [0.0; ACTION_DIM];
        let (mut loss, mut kl, mut clipped) = (0.0f64, 0.0f64, 0usize);
        let mut anchor = 0.0f64;
        let out = self.tape.output();
        for (j, &i) in mb.idx.iter().enumerate() {
            let a = &mb.b.act[i * ACTION_DIM..(i + 1) * ACTION_DIM];
            let mu = &out[j * ACTION_DIM..(j + 1) * ACTION_DIM];
            let mut logp = 0.0f32;
            let mut z = [0.0f32; ACTION_DIM];
            for k in 0..ACTION_DIM {
                z[k] = (a[k] - mu[k]) * inv_std[k];
                logp += -0.5 * z[k] * z[k] - log_std[k] - HALF_LN_2PI;
            }
            let log_ratio = logp - mb.b.logp[i];
            let ratio = log_ratio.exp();
            let adv = if cfg.norm_adv && n > 1 {
                (advs[j] - mean) / (std + 1e-8)
            } else {
                advs[j]
            };
            let s1 = ratio * adv;
            let s2 = ratio.clamp(1.0 - clip, 1.0 + clip) * adv;
            loss += -(s1.min(s2)) as f64;
            kl += ((ratio - 1.0) - log_ratio) as f64;
            let outside = (ratio - 1.0).abs() > clip;
            if outside {
                clipped += 1;
            }
            // d(min(s1, s2))/d logp: ratio * adv where the unclipped term is the active one
            // (s1 <= s2, or the ratio is inside the clip range), else 0.
            let g = if s1 <= s2 || !outside {
                ratio * adv
            } else {
                0.0
            };
            // Loss is -mean(min): dL/dlogp = -g / n.
            let dlogp = -g / n as f32;
            for k in 0..ACTION_DIM {
                // dlogp/dmu = z / sigma; dlogp/dlog_std = z^2 - 1.
                self.dmean[j * ACTION_DIM + k] = dlogp * z[k] * inv_std[k];
                self.dlog_std[k] += dlogp * (z[k] * z[k] - 1.0);
            }
            if !mb.anchor_mu.is_empty() {
                // coef * mean_j sum_k (mu - mu_anchor)^2.
                let r = &mb.anchor_mu[i * ACTION_DIM..(i + 1) * ACTION_DIM];
                for k in 0..ACTION_DIM {
                    let d = mu[k] - r[k];
                    anchor += (d * d) as f64;
                    self.dmean[j * ACTION_DIM + k] += 2.0 * cfg.anchor_coef * d / n as f32;
                }
            }
        }
        // Entropy bonus: loss -= ent_coef * H, dH/dlog_std = 1.
        for d in &mut self.dlog_std {
            *d -= cfg.ent_coef;
        }
        backward_batch(net, &mut self.tape, &self.dmean, grads);
        let sq_norm = grads.sq_norm() + crate::nn::batch::sq_sum(&self.dlog_std);
        ActorOut {
            loss: (loss / n as f64) as f32,
            anchor: (anchor / n as f64) as f32,
            kl: (kl / n as f64) as f32,
            clipped,
            sq_norm,
        }
    }
}

impl CriticSide {
    /// Applies Adam's `pending` step to the critic.
    fn apply(&mut self, pending: Option<AdamStep>, p: &mut CriticParams) {
        if let (Some(step), Some(grads)) = (pending, self.grads.as_ref()) {
            adam_mlp(&step, p.net, grads, &mut p.mo);
        }
    }

    /// Gradients of the value loss on `mb`: the loss and the gradients' squared norm.
    fn run(&mut self, critic: &Mlp, mb: &Mb, clip: f32, cfg: &PpoConfig) -> (f32, f64) {
        let n = mb.idx.len();
        let grads = self.grads.get_or_insert_with(|| Grads::zeros_like(critic));
        grads.clear();
        forward_batch(critic, mb.obs, n, &mut self.tape);
        self.dv.clear();
        let mut loss = 0.0f64;
        for (j, &i) in mb.idx.iter().enumerate() {
            let v = self.tape.output()[j];
            let (ret, old) = (mb.b.ret[i], mb.b.val[i]);
            let e1 = v - ret;
            let (l, g) = if cfg.clip_value_loss {
                let vc = old + (v - old).clamp(-clip, clip);
                let e2 = vc - ret;
                if e1 * e1 >= e2 * e2 {
                    (0.5 * e1 * e1, e1)
                } else if (v - old).abs() < clip {
                    (0.5 * e2 * e2, e2)
                } else {
                    (0.5 * e2 * e2, 0.0)
                }
            } else {
                (0.5 * e1 * e1, e1)
            };
            loss += l as f64;
            self.dv.push(cfg.vf_coef * g / n as f32);
        }
        backward_batch(critic, &mut self.tape, &self.dv, grads);
        ((loss / n as f64) as f32, grads.sq_norm())
    }
}

impl Update {
    /// Runs the epochs of one update over `b`, shuffling with `rng`; `anchor` (the actor
    /// the run started from) adds `cfg.anchor_coef` times the anchor loss.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &mut self,
        ac: &mut ActorCritic,
        adam: &mut Adam,
        b: &Batch,
        anchor: Option<&Mlp>,
        cfg: &PpoConfig,
        lr: f32,
        clip: f32,
        rng: &mut ChaCha8Rng,
    ) -> UpdateStats {
        let n = b.len();
        let mut st = UpdateStats::default();
        let (mut pl, mut vl, mut mbs, mut clipped, mut seen) =
            (0.0f64, 0.0f64, 0usize, 0usize, 0usize);
        let mut al = 0.0f64;
        let mut pending: Option<AdamStep> = None;
        self.anchor_mu.clear();
        if let Some(net) = anchor {
            // The anchor is fixed: its means are computed once per update, not per epoch.
            forward_batch(net, &b.obs, n, &mut self.anchor_tape);
            self.anchor_mu.extend_from_slice(self.anchor_tape.output());
        }
        for epoch in 0..cfg.epochs {
            self.idx.clear();
            self.idx.extend(0..n);
            // Fisher-Yates with the run's generator.
            for i in (1..n).rev() {
                let j = rng.gen_range(0..=i);
                self.idx.swap(i, j);
            }
            let (mut kl_sum, mut kl_n) = (0.0f64, 0usize);
            let idx = std::mem::take(&mut self.idx);
            for chunk in idx.chunks(cfg.minibatch) {
                self.obs.clear();
                for &i in chunk {
                    self.obs
                        .extend_from_slice(&b.obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
                }
                let mb = Mb {
                    obs: &self.obs,
                    idx: chunk,
                    b,
                    anchor_mu: &self.anchor_mu,
                };
                let (a_side, c_side) = (&mut self.actor, &mut self.critic);
                let (mut ap, mut cp) = split(ac, adam);
                let (ao, (vloss, c_sq)) = rayon::join(
                    || {
                        a_side.apply(pending, &mut ap);
                        a_side.run(ap.net, ap.log_std, &mb, clip, cfg)
                    },
                    || {
                        c_side.apply(pending, &mut cp);
                        c_side.run(cp.net, &mb, clip, cfg)
                    },
                );
                pl += ao.loss as f64;
                al += ao.anchor as f64;
                vl += vloss as f64;
                kl_sum += ao.kl as f64;
                kl_n += 1;
                clipped += ao.clipped;
                seen += chunk.len();
                mbs += 1;
                // Global gradient-norm clip over actor, critic and log-std together.
                let norm = (ao.sq_norm + c_sq).sqrt() as f32;
                pending = Some(adam.next_step(lr, clip_scale(norm, cfg.max_grad_norm)));
            }
            self.idx = idx;
            st.approx_kl = (kl_sum / kl_n.max(1) as f64) as f32;
            st.epochs = epoch + 1;
            if cfg.target_kl > 0.0 && st.approx_kl > cfg.target_kl {
                break;
            }
        }
        self.flush(pending, ac, adam);
        st.policy_loss = (pl / mbs.max(1) as f64) as f32;
        st.value_loss = (vl / mbs.max(1) as f64) as f32;
        st.anchor_loss = (al / mbs.max(1) as f64) as f32;
        st.clip_frac = clipped as f32 / seen.max(1) as f32;
        st.entropy = entropy(&ac.log_std);
        st
    }

    /// Applies a step decided after the last minibatch (each side on its own parameters).
    fn flush(&mut self, pending: Option<AdamStep>, ac: &mut ActorCritic, adam: &mut Adam) {
        let (mut ap, mut cp) = split(ac, adam);
        self.actor.apply(pending, &mut ap);
        self.critic.apply(pending, &mut cp);
    }
}

/// Per-slice optimiser state (one vector per parameter slice).
type Slices<'a> = &'a mut [Vec<f32>];

/// Splits per-slice optimiser state laid out as [`ActorCritic::adam_lens`] into the actor's
/// slices, the critic's and the log-std's, given how many slices the actor and the critic have.
fn split_moments(
    all: &mut [Vec<f32>],
    (actor, critic): (usize, usize),
) -> (Slices<'_>, Slices<'_>, Slices<'_>) {
    let (actor, rest) = all.split_at_mut(actor);
    let (critic, log_std) = rest.split_at_mut(critic);
    (actor, critic, log_std)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::schema::Schedule;
    use crate::learn::setup::AdamSettings;

    #[test]
    fn schedules_anneal_linearly() {
        assert_eq!(Schedule::Constant.at(1.0, 0.1, 0.7), 1.0);
        assert!((Schedule::Linear.at(1.0, 0.1, 0.0) - 1.0).abs() < 1e-7);
        assert!((Schedule::Linear.at(1.0, 0.1, 0.5) - 0.55).abs() < 1e-6);
        assert!((Schedule::Linear.at(1.0, 0.1, 1.0) - 0.1).abs() < 1e-6);
    }
    use crate::learn::gaussian::log_prob;
    use rand::SeedableRng;

    /// The PPO loss of the whole minibatch computed directly (f64), for finite differences.
    fn loss(ac: &ActorCritic, b: &Batch, cfg: &PpoConfig, clip: f32) -> f64 {
        anchored_loss(ac, b, None, cfg, clip)
    }

    /// [`loss`] plus `anchor_coef` times the mean squared distance to `anchor`'s means.
    fn anchored_loss(
        ac: &ActorCritic,
        b: &Batch,
        anchor: Option<&Mlp>,
        cfg: &PpoConfig,
        clip: f32,
    ) -> f64 {
        let n = b.len();
        let m = b.adv.iter().map(|&a| a as f64).sum::<f64>() / n as f64;
        let sd =
            (b.adv.iter().map(|&a| (a as f64 - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let mut pl = 0.0;
        let mut vl = 0.0;
        for i in 0..n {
            let o = &b.obs[i * OBS_DIM..(i + 1) * OBS_DIM];
            let mu = ac.actor.forward_reference(o);
            let lp = log_prob(&mu, &ac.log_std, &b.act[i * 4..i * 4 + 4]) as f64;
            let r = (lp - b.logp[i] as f64).exp();
            let a = (b.adv[i] as f64 - m) / (sd + 1e-8);
            let c = r.clamp(1.0 - clip as f64, 1.0 + clip as f64);
            pl += -(r * a).min(c * a);
            let v = ac.critic.forward_reference(o)[0] as f64;
            vl += 0.5 * (v - b.ret[i] as f64).powi(2);
            if let Some(net) = anchor {
                let r = net.forward_reference(o);
                let d2: f64 = mu
                    .iter()
                    .zip(&r)
                    .map(|(m, r)| (*m as f64 - *r as f64).powi(2))
                    .sum();
                pl += cfg.anchor_coef as f64 * d2;
            }
        }
        pl / n as f64 + cfg.vf_coef as f64 * vl / n as f64
            - cfg.ent_coef as f64 * entropy(&ac.log_std) as f64
    }

    /// The anchor's means over `b` (what [`Update::run`] computes once per update).
    fn anchor_means(net: &Mlp, b: &Batch) -> Vec<f32> {
        let mut tape = Tape::default();
        forward_batch(net, &b.obs, b.len(), &mut tape);
        tape.output().to_vec()
    }

    fn setup() -> (ActorCritic, Batch) {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut ac = ActorCritic::new(&[8], &[8], -0.3, &mut rng);
        // A larger policy head so the surrogate's gradient is not tiny.
        for w in &mut ac.actor.layers.last_mut().unwrap().weights {
            *w *= 50.0;
        }
        let n = 6;
        let mut b = Batch::default();
        for _ in 0..n {
            let o: Vec<f32> = (0..OBS_DIM).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let mu = ac.actor.forward_reference(&o);
            let a: Vec<f32> = mu.iter().map(|m| m + rng.gen_range(-0.5..0.5)).collect();
            // Old log-probs near the current ones so ratios sit inside and outside the clip.
            let lp = log_prob(&mu, &ac.log_std, &a) + rng.gen_range(-0.3..0.3);
            b.obs.extend_from_slice(&o);
            b.act.extend_from_slice(&a);
            b.logp.push(lp);
            b.adv.push(rng.gen_range(-2.0..2.0));
            b.ret.push(rng.gen_range(-1.0..1.0));
            b.val.push(0.0);
        }
        (ac, b)
    }

    #[test]
    fn ppo_gradients_match_finite_differences() {
        check_gradients(None, 0.0);
    }

    #[test]
    fn anchored_gradients_match_finite_differences() {
        // Another actor of the same widths: the anchor the run started from.
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let anchor = ActorCritic::new(&[8], &[8], -0.3, &mut rng).actor;
        check_gradients(Some(&anchor), 0.7);
    }

    fn check_gradients(anchor: Option<&Mlp>, coef: f32) {
        let (ac, b) = setup();
        let cfg = PpoConfig {
            minibatch: b.len(),
            anchor_coef: coef,
            ..PpoConfig::default()
        };
        let clip = 0.2;
        let idx: Vec<usize> = (0..b.len()).collect();
        let anchor_mu = anchor.map(|net| anchor_means(net, &b)).unwrap_or_default();
        let loss = |ac: &ActorCritic, b: &Batch, cfg: &PpoConfig, clip: f32| {
            anchored_loss(ac, b, anchor, cfg, clip)
        };
        let mb = Mb {
            obs: &b.obs,
            idx: &idx,
            b: &b,
            anchor_mu: &anchor_mu,
        };
        let mut a = ActorSide::default();
        let mut c = CriticSide::default();
        a.run(&ac.actor, &ac.log_std, &mb, clip, &cfg);
        c.run(&ac.critic, &mb, clip, &cfg);
        let ga = a.grads.unwrap();
        let gc = c.grads.unwrap();
        let h = 1e-3f32;
        let mut checked = 0;
        // log-std
        for k in 0..ACTION_DIM {
            let mut p = ac.clone();
            let mut q = ac.clone();
            p.log_std[k] += h;
            q.log_std[k] -= h;
            let num = (loss(&p, &b, &cfg, clip) - loss(&q, &b, &cfg, clip)) / (2.0 * h as f64);
            assert!(
                (num - a.dlog_std[k] as f64).abs() < 2e-3 * (1.0 + num.abs()),
                "log_std {k}: {num} vs {}",
                a.dlog_std[k]
            );
            checked += 1;
        }
        // A sample of actor and critic weights and biases.
        for (which, g) in [(0, &ga), (1, &gc)] {
            for li in 0..2 {
                for i in (0..g.layers[li].0.len()).step_by(7) {
                    let mut p = ac.clone();
                    let mut q = ac.clone();
                    let (pm, qm) = if which == 0 {
                        (&mut p.actor, &mut q.actor)
                    } else {
                        (&mut p.critic, &mut q.critic)
                    };
                    pm.layers[li].weights[i] += h;
                    qm.layers[li].weights[i] -= h;
                    let num =
                        (loss(&p, &b, &cfg, clip) - loss(&q, &b, &cfg, clip)) / (2.0 * h as f64);
                    let an = g.layers[li].0[i] as f64;
                    assert!(
                        (num - an).abs() < 3e-3 * (1.0 + num.abs()),
                        "net {which} layer {li} w{i}: {num} vs {an}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 50);
    }

    #[test]
    fn an_update_improves_the_surrogate_and_is_deterministic() {
        let (ac0, b) = setup();
        let cfg = PpoConfig {
            minibatch: 3,
            epochs: 4,
            ..PpoConfig::default()
        };
        let run = || {
            let mut ac = ac0.clone();
            let mut adam = AdamSettings::PPO_REFERENCE.state(&ac.adam_lens());
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let st = Update::default().run(&mut ac, &mut adam, &b, None, &cfg, 1e-3, 0.2, &mut rng);
            (ac, st)
        };
        let (a1, s1) = run();
        let (a2, s2) = run();
        assert_eq!(a1, a2);
        assert_eq!(s1, s2);
        assert!(loss(&a1, &b, &cfg, 0.2) < loss(&ac0, &b, &cfg, 0.2));
        assert_eq!(s1.epochs, 4);
        assert_eq!(s1.anchor_loss, 0.0);
    }

    #[test]
    fn the_anchor_pulls_the_actor_toward_the_policy_it_started_from() {
        let (ac0, mut b) = setup();
        // No advantage: without the anchor the surrogate has no gradient to follow.
        b.adv.iter_mut().for_each(|a| *a = 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(78);
        let anchor = ActorCritic::new(&[8], &[8], -0.3, &mut rng).actor;
        let dist = |ac: &ActorCritic| {
            (0..b.len())
                .map(|i| {
                    let o = &b.obs[i * OBS_DIM..(i + 1) * OBS_DIM];
                    let (m, r) = (ac.actor.forward_reference(o), anchor.forward_reference(o));
                    m.iter().zip(&r).map(|(m, r)| (m - r).powi(2)).sum::<f32>()
                })
                .sum::<f32>()
                / b.len() as f32
        };
        let fly = |coef: f32| {
            let cfg = PpoConfig {
                minibatch: 3,
                epochs: 20,
                norm_adv: false,
                ent_coef: 0.0,
                anchor_coef: coef,
                ..PpoConfig::default()
            };
            let mut ac = ac0.clone();
            let mut adam = AdamSettings::PPO_REFERENCE.state(&ac.adam_lens());
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let st = Update::default().run(
                &mut ac,
                &mut adam,
                &b,
                Some(&anchor),
                &cfg,
                1e-2,
                0.2,
                &mut rng,
            );
            (ac, st)
        };
        let (free, st0) = fly(0.0);
        let (held, st1) = fly(1.0);
        // Coefficient 0 leaves the actor where it was; 1 halves the distance at least.
        assert_eq!(free.actor, ac0.actor);
        assert!(
            st0.anchor_loss > 0.0,
            "the anchor loss is reported even at 0"
        );
        assert!(
            dist(&held) < 0.5 * dist(&ac0),
            "{} vs {}",
            dist(&held),
            dist(&ac0)
        );
        assert!(st1.anchor_loss < st0.anchor_loss);
    }

    #[test]
    fn pipelined_adam_equals_the_plain_sequence() {
        // The learner applies each Adam step one minibatch late, split across the two
        // sides. Here the same epochs run the textbook way: gradients, global clip, one Adam
        // step over every parameter, next minibatch. The parameters must agree bit for bit.
        let (ac0, b) = setup();
        let cfg = PpoConfig {
            minibatch: 2,
            epochs: 3,
            // Small enough that some minibatches are clipped and some are not.
            max_grad_norm: 2.0,
            ..PpoConfig::default()
        };
        let (lr, clip) = (1e-3, 0.2);
        let mut ac1 = ac0.clone();
        let mut adam1 = AdamSettings::PPO_REFERENCE.state(&ac1.adam_lens());
        let mut rng1 = ChaCha8Rng::seed_from_u64(3);
        Update::default().run(&mut ac1, &mut adam1, &b, None, &cfg, lr, clip, &mut rng1);

        let mut ac2 = ac0.clone();
        let mut adam2 = AdamSettings::PPO_REFERENCE.state(&ac2.adam_lens());
        let mut rng2 = ChaCha8Rng::seed_from_u64(3);
        let (mut a, mut c) = (ActorSide::default(), CriticSide::default());
        let (mut clipped_steps, mut plain_steps) = (0, 0);
        for _ in 0..cfg.epochs {
            let mut idx: Vec<usize> = (0..b.len()).collect();
            for i in (1..idx.len()).rev() {
                let j = rng2.gen_range(0..=i);
                idx.swap(i, j);
            }
            for chunk in idx.chunks(cfg.minibatch) {
                let obs: Vec<f32> = chunk
                    .iter()
                    .flat_map(|&i| b.obs[i * OBS_DIM..(i + 1) * OBS_DIM].to_vec())
                    .collect();
                let mb = Mb {
                    obs: &obs,
                    idx: chunk,
                    b: &b,
                    anchor_mu: &[],
                };
                a.run(&ac2.actor, &ac2.log_std, &mb, clip, &cfg);
                c.run(&ac2.critic, &mb, clip, &cfg);
                let mut ga = a.grads.clone().unwrap();
                let mut gc = c.grads.clone().unwrap();
                let mut gl = a.dlog_std;
                let sq: f64 = ga.sq_norm() + gc.sq_norm() + crate::nn::batch::sq_sum(&gl);
                let norm = sq.sqrt() as f32;
                if norm > cfg.max_grad_norm {
                    let s = cfg.max_grad_norm / (norm + 1e-6);
                    ga.scale(s);
                    gc.scale(s);
                    gl.iter_mut().for_each(|v| *v *= s);
                    clipped_steps += 1;
                } else {
                    plain_steps += 1;
                }
                let mut params: Vec<&mut [f32]> = Vec::new();
                for l in ac2
                    .actor
                    .layers
                    .iter_mut()
                    .chain(ac2.critic.layers.iter_mut())
                {
                    params.push(&mut l.weights);
                    params.push(&mut l.bias);
                }
                params.push(&mut ac2.log_std);
                let mut grads: Vec<&[f32]> = Vec::new();
                for (w, bias) in ga.layers.iter().chain(&gc.layers) {
                    grads.push(w);
                    grads.push(bias);
                }
                grads.push(&gl);
                adam2.step(&mut params, &grads, lr);
            }
        }
        assert!(
            clipped_steps > 0 && plain_steps > 0,
            "{clipped_steps} {plain_steps}"
        );
        assert_eq!(adam1, adam2);
        assert_eq!(ac1, ac2);
    }
}
