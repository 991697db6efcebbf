//! Trust-region policy optimisation (Schulman et al. 2015), in the form of OpenAI Baselines
//! and Stable-Baselines3:
//!
//! 1. roll out `rollout_steps` with the Gaussian policy, GAE advantages (normalised);
//! 2. `g`, the gradient of the surrogate `L = mean(ratio * A)` at the old policy;
//! 3. `x = F^-1 g` by conjugate gradient ([`conjugate_gradient`]) on the Fisher-vector
//!    product of the mean `KL(old || new)` ([`Fisher`]: exact, the Gauss-Newton form
//!    `J^T diag(1 / sigma^2) J` for the means plus `2 I` for the log-stds, plus damping);
//! 3. the full step `sqrt(2 delta / x^T F x) x`, then a backtracking line search
//!    ([`line_search`]) that accepts the first fraction whose *measured* KL is within
//!    `max_kl` and whose surrogate improves; none accepted leaves the policy unchanged;
//! 4. the critic by Adam on the squared error to the GAE returns.

use crate::checkpoint::PolicySnapshot;
use crate::learn::gaussian::{
    self, flat, grad_slices, grads_flat, grads_from_flat, jvp, param_slices, pg_grads, set_flat,
    ActorCritic,
};
use crate::learn::learner::{Learner, Progress, Round, ShapeError, Stats};
use crate::learn::rollout::{collect, normalize, Batch, RolloutCfg, Slot};
use crate::learn::schema::{
    check_nonneg, check_pos, check_range, check_rollout_steps, check_unit, invalid, ConfigError,
    RunConfig,
};
use crate::learn::setup::{AdamOver, AdamSettings, Fresh, Networks};
use crate::nn::{backward_batch, forward_batch, Adam, Grads, Mlp, Tape};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};
use world::scenario::ScenarioError;

/// TRPO hyperparameters (the `[trpo]` table; defaults from Stable-Baselines3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrpoConfig {
    /// Parallel environment slots.
    pub num_envs: usize,
    /// Environment steps per update, over all slots.
    pub rollout_steps: usize,
    /// Discount (PPO's).
    pub gamma: f32,
    /// GAE lambda.
    pub gae_lambda: f32,
    /// KL bound delta of the trust region.
    pub max_kl: f32,
    /// Conjugate-gradient iterations.
    pub cg_iters: usize,
    /// Conjugate-gradient residual tolerance (squared norm).
    pub cg_tol: f64,
    /// Damping added to the Fisher-vector product.
    pub cg_damping: f32,
    /// Line-search fractions tried (1, s, s^2, ...).
    pub line_search_steps: usize,
    /// Line-search shrink factor s.
    pub line_search_shrink: f32,
    /// Critic Adam learning rate.
    pub vf_lr: f32,
    /// Critic epochs per update.
    pub vf_epochs: usize,
    /// Critic minibatch size.
    pub vf_minibatch: usize,
    /// Normalise advantages per update.
    pub norm_adv: bool,
    /// The actor-critic (`actor_hidden`, `critic_hidden`, `log_std_init`), PPO's defaults.
    #[serde(flatten)]
    pub net: Networks,
    /// Learning-side reward multiplier (PPO's).
    pub reward_scale: f32,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        TrpoConfig {
            num_envs: 8,
            rollout_steps: 2048,
            gamma: 0.995,
            gae_lambda: 0.95,
            max_kl: 0.01,
            cg_iters: 15,
            cg_tol: 1e-10,
            cg_damping: 0.1,
            line_search_steps: 10,
            line_search_shrink: 0.8,
            vf_lr: 1e-3,
            vf_epochs: 10,
            vf_minibatch: 128,
            norm_adv: true,
            net: Networks::default(),
            reward_scale: 0.1,
        }
    }
}

impl TrpoConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("trpo.num_envs", self.num_envs, 1, 1024)?;
        check_rollout_steps("trpo.rollout_steps", self.rollout_steps, self.num_envs)?;
        check_unit("trpo.gamma", self.gamma)?;
        check_unit("trpo.gae_lambda", self.gae_lambda)?;
        check_pos("trpo.max_kl", self.max_kl)?;
        check_range("trpo.cg_iters", self.cg_iters, 1, 1000)?;
        if !(self.cg_tol.is_finite() && self.cg_tol >= 0.0) {
            return Err(invalid(
                "trpo.cg_tol",
                self.cg_tol,
                "must be finite and >= 0",
            ));
        }
        check_nonneg("trpo.cg_damping", self.cg_damping)?;
        check_range("trpo.line_search_steps", self.line_search_steps, 1, 100)?;
        if !(self.line_search_shrink > 0.0 && self.line_search_shrink < 1.0) {
            return Err(invalid(
                "trpo.line_search_shrink",
                self.line_search_shrink,
                "must be in (0, 1)",
            ));
        }
        check_pos("trpo.vf_lr", self.vf_lr)?;
        check_range("trpo.vf_epochs", self.vf_epochs, 0, 1000)?;
        check_range(
            "trpo.vf_minibatch",
            self.vf_minibatch,
            1,
            self.rollout_steps,
        )?;
        self.net.validate("trpo")?;
        check_pos("trpo.reward_scale", self.reward_scale)
    }
}

fn dot64(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves `A x = b` for a symmetric positive-definite `A` given as a product `fvp(v) = A v`,
/// by at most `iters` conjugate-gradient iterations, stopping once the squared residual is
/// below `tol`. Starts from `x = 0`.
pub fn conjugate_gradient(
    mut fvp: impl FnMut(&[f64]) -> Vec<f64>,
    b: &[f64],
    iters: usize,
    tol: f64,
) -> Vec<f64> {
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut p = b.to_vec();
    let mut rr = dot64(&r, &r);
    for _ in 0..iters {
        if rr < tol {
            break;
        }
        let ap = fvp(&p);
        let pap = dot64(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            break;
        }
        let alpha = rr / pap;
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let rr_new = dot64(&r, &r);
        let beta = rr_new / rr;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        rr = rr_new;
    }
    x
}

/// What the line search found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accepted {
    /// Fraction of the full step taken.
    pub frac: f64,
    /// Surrogate improvement there.
    pub gain: f64,
    /// Measured mean KL there.
    pub kl: f64,
}

/// Backtracking line search: tries fractions `1, shrink, shrink^2, ..` (`steps` of them) of
/// the full step and accepts the first whose measured KL is at most `max_kl` and whose
/// surrogate gain is positive (`eval(frac) -> (gain, kl)`). `None` when no fraction
/// qualifies: the caller keeps the old policy.
pub fn line_search(
    max_kl: f64,
    steps: usize,
    shrink: f64,
    mut eval: impl FnMut(f64) -> (f64, f64),
) -> Option<Accepted> {
    let mut frac = 1.0;
    for _ in 0..steps {
        let (gain, kl) = eval(frac);
        if kl.is_finite() && gain.is_finite() && kl <= max_kl && gain > 0.0 {
            return Some(Accepted { frac, gain, kl });
        }
        frac *= shrink;
    }
    None
}

/// The Fisher information of the Gaussian policy over a batch of states, as a product.
pub struct Fisher<'a> {
    actor: &'a Mlp,
    tape: Tape,
    log_std: &'a [f32],
    damping: f64,
}

impl<'a> Fisher<'a> {
    /// The Fisher of `(actor, log_std)` at the `n` observations `obs`.
    pub fn new(
        actor: &'a Mlp,
        log_std: &'a [f32],
        obs: &[f32],
        n: usize,
        damping: f32,
    ) -> Fisher<'a> {
        let mut tape = Tape::default();
        forward_batch(actor, obs, n, &mut tape);
        Fisher {
            actor,
            tape,
            log_std,
            damping: damping as f64,
        }
    }

    /// `(F + damping I) v`, `v` over `[actor parameters (flat), log-std]`.
    pub fn product(&mut self, v: &[f64]) -> Vec<f64> {
        let np = v.len() - ACTION_DIM;
        let v32: Vec<f32> = v[..np].iter().map(|x| *x as f32).collect();
        let dir = grads_from_flat(self.actor, &v32);
        let jv = jvp(self.actor, &self.tape, &dir);
        let n = self.tape.n;
        let u: Vec<f32> = jv
            .iter()
            .enumerate()
            .map(|(k, x)| x * (-2.0 * self.log_std[k % ACTION_DIM]).exp() / n as f32)
            .collect();
        let mut g = Grads::zeros_like(self.actor);
        backward_batch(self.actor, &mut self.tape, &u, &mut g);
        let mut out: Vec<f64> = grads_flat(&g).into_iter().map(|x| x as f64).collect();
        out.extend(v[np..].iter().map(|x| 2.0 * x));
        for (o, x) in out.iter_mut().zip(v) {
            *o += self.damping * x;
        }
        out
    }
}

/// Mean `KL(old || new)` and surrogate `mean(ratio * adv)` of `(actor, log_std)` on a batch.
pub fn kl_and_surrogate(
    actor: &Mlp,
    log_std: &[f32],
    old_means: &[f32],
    old_log_std: &[f32],
    batch: (&[f32], &[f32], &[f32], &[f32]),
    tape: &mut Tape,
) -> (f64, f64) {
    let (obs, act, logp_old, adv) = batch;
    let n = adv.len();
    forward_batch(actor, obs, n, tape);
    let means = tape.output();
    let (mut kl, mut sur) = (0.0f64, 0.0f64);
    for b in 0..n {
        let r = b * ACTION_DIM..(b + 1) * ACTION_DIM;
        kl += gaussian::kl(
            &old_means[r.clone()],
            old_log_std,
            &means[r.clone()],
            log_std,
        );
        let lp = gaussian::log_prob(&means[r.clone()], log_std, &act[r]);
        sur += ((lp - logp_old[b]) as f64).exp() * adv[b] as f64;
    }
    (kl / n as f64, sur / n as f64)
}

/// One policy update's diagnostics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    /// The accepted step, if any.
    pub accepted: Option<Accepted>,
    /// `g . full_step`, the first-order predicted improvement of the full step.
    pub expected: f64,
}

/// The TRPO learner: the actor-critic, the critic's Adam, the learner's generator (critic
/// minibatches); scratch not saved.
#[derive(Serialize, Deserialize)]
pub struct Trpo {
    /// Networks.
    pub ac: ActorCritic,
    vf_opt: Adam,
    rng: ChaCha8Rng,
    #[serde(skip)]
    tape: Tape,
    #[serde(skip)]
    batch: Batch,
}

impl Trpo {
    /// Fresh networks from the learner's stream of `seed`, which then shuffles the critic's
    /// minibatches; Adam over the critic with the PPO reference implementations' constants.
    pub fn new(cfg: &TrpoConfig, seed: u64) -> Trpo {
        let Fresh { ac, adam, rng } =
            cfg.net
                .fresh(seed, AdamSettings::PPO_REFERENCE, AdamOver::Critic);
        Trpo {
            vf_opt: adam,
            ac,
            rng,
            tape: Tape::default(),
            batch: Batch::default(),
        }
    }

    /// The natural-gradient policy step with the KL line search on a batch.
    pub fn policy_step(
        &mut self,
        cfg: &TrpoConfig,
        obs: &[f32],
        act: &[f32],
        logp_old: &[f32],
        adv: &[f32],
    ) -> StepInfo {
        let n = adv.len();
        forward_batch(&self.ac.actor, obs, n, &mut self.tape);
        let old_means = self.tape.output().to_vec();
        let old_ls = self.ac.log_std.clone();
        // Gradient of -L at the old policy (ratio = 1): pg_grads of -mean(adv * logp).
        let mut dls = vec![0.0f32; ACTION_DIM];
        let dout = pg_grads(&old_means, act, &old_ls, adv, &mut dls);
        let mut ga = Grads::zeros_like(&self.ac.actor);
        backward_batch(&self.ac.actor, &mut self.tape, &dout, &mut ga);
        let mut g: Vec<f64> = grads_flat(&ga).into_iter().map(|x| -(x as f64)).collect();
        g.extend(dls.iter().map(|x| -(*x as f64)));
        let theta_old = flat(&self.ac.actor);
        let step = {
            let mut fisher = Fisher::new(&self.ac.actor, &old_ls, obs, n, cfg.cg_damping);
            let x = conjugate_gradient(|v| fisher.product(v), &g, cfg.cg_iters, cfg.cg_tol);
            let fx = fisher.product(&x);
            let shs = dot64(&x, &fx);
            if !(shs.is_finite() && shs > 0.0) {
                return StepInfo {
                    accepted: None,
                    expected: 0.0,
                };
            }
            let lm = (2.0 * cfg.max_kl as f64 / shs).sqrt();
            x.iter().map(|v| v * lm).collect::<Vec<f64>>()
        };
        let expected = dot64(&g, &step);
        let np = theta_old.len();
        let sur_old = adv.iter().map(|a| *a as f64).sum::<f64>() / n as f64;
        let mut cand = self.ac.actor.clone();
        let mut tape = Tape::default();
        let accepted = line_search(
            cfg.max_kl as f64,
            cfg.line_search_steps,
            cfg.line_search_shrink as f64,
            |frac| {
                let th: Vec<f32> = theta_old
                    .iter()
                    .zip(&step)
                    .map(|(t, s)| t + (frac * s) as f32)
                    .collect();
                set_flat(&mut cand, &th);
                let ls: Vec<f32> = old_ls
                    .iter()
                    .zip(&step[np..])
                    .map(|(t, s)| t + (frac * s) as f32)
                    .collect();
                let (kl, sur) = kl_and_surrogate(
                    &cand,
                    &ls,
                    &old_means,
                    &old_ls,
                    (obs, act, logp_old, adv),
                    &mut tape,
                );
                (sur - sur_old, kl)
            },
        );
        if let Some(a) = accepted {
            let th: Vec<f32> = theta_old
                .iter()
                .zip(&step)
                .map(|(t, s)| t + (a.frac * s) as f32)
                .collect();
            set_flat(&mut self.ac.actor, &th);
            for (l, s) in self.ac.log_std.iter_mut().zip(&step[np..]) {
                *l += (a.frac * s) as f32;
            }
        }
        StepInfo { accepted, expected }
    }

    /// Critic regression on the returns.
    pub fn value_step(&mut self, cfg: &TrpoConfig, obs: &[f32], ret: &[f32]) {
        let n = ret.len();
        let mut idx: Vec<usize> = (0..n).collect();
        let mut mb_obs = Vec::with_capacity(cfg.vf_minibatch * OBS_DIM);
        let mut g = Grads::zeros_like(&self.ac.critic);
        for _ in 0..cfg.vf_epochs {
            idx.shuffle(&mut self.rng);
            for chunk in idx.chunks(cfg.vf_minibatch) {
                mb_obs.clear();
                for &i in chunk {
                    mb_obs.extend_from_slice(&obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
                }
                let m = chunk.len();
                forward_batch(&self.ac.critic, &mb_obs, m, &mut self.tape);
                let dv: Vec<f32> = self
                    .tape
                    .output()
                    .iter()
                    .zip(chunk)
                    .map(|(v, &i)| 2.0 * (v - ret[i]) / m as f32)
                    .collect();
                g.clear();
                backward_batch(&self.ac.critic, &mut self.tape, &dv, &mut g);
                let mut params = param_slices(&mut self.ac.critic);
                self.vf_opt.step(&mut params, &grad_slices(&g), cfg.vf_lr);
            }
        }
    }
}

impl Learner for Trpo {
    type Config = TrpoConfig;

    fn round(
        &mut self,
        slots: &mut [Slot],
        run: &RunConfig,
        c: &TrpoConfig,
        at: Progress,
    ) -> Result<Round, ScenarioError> {
        let rc = RolloutCfg {
            steps: c.rollout_steps / c.num_envs,
            gamma: c.gamma,
            lambda: c.gae_lambda,
            reward_scale: c.reward_scale,
        };
        let mut b = std::mem::take(&mut self.batch);
        collect(slots, &self.ac, &rc, run, at.fraction(), &mut b)?;
        let mut adv = std::mem::take(&mut b.adv);
        if c.norm_adv {
            normalize(&mut adv);
        }
        let step = self.policy_step(c, &b.obs, &b.act, &b.logp, &adv);
        self.value_step(c, &b.obs, &b.ret);
        let round = Round {
            steps: b.len() as u64,
            finished: std::mem::take(&mut b.finished),
            stats: Stats {
                approx_kl: step.accepted.map(|a| a.kl as f32),
                lr: Some(c.vf_lr),
                ..Stats::default()
            },
        };
        b.adv = adv;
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
            .check(&self.ac, "trpo critic", &self.vf_opt, AdamOver::Critic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn cg_solves_a_small_spd_system_to_tolerance() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let d = 6;
        let m: Vec<f64> = (0..d * d).map(|_| rng.gen_range(-1.0..1.0)).collect();
        // A = M M^T + 0.5 I.
        let mut a = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                a[i * d + j] = (0..d).map(|k| m[i * d + k] * m[j * d + k]).sum::<f64>()
                    + if i == j { 0.5 } else { 0.0 };
            }
        }
        let b: Vec<f64> = (0..d).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mul = |v: &[f64]| -> Vec<f64> {
            (0..d)
                .map(|i| (0..d).map(|j| a[i * d + j] * v[j]).sum())
                .collect()
        };
        let mut calls = 0;
        let x = conjugate_gradient(
            |v| {
                calls += 1;
                mul(v)
            },
            &b,
            50,
            1e-20,
        );
        let r: f64 = mul(&x).iter().zip(&b).map(|(ax, b)| (ax - b).powi(2)).sum();
        assert!(r.sqrt() < 1e-9, "residual {}", r.sqrt());
        // Exact arithmetic needs at most d iterations; allow rounding a couple more.
        assert!(calls <= d + 2, "{calls} products");
    }

    fn batch(n: usize, seed: u64) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let obs = (0..n * OBS_DIM).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let act = (0..n * ACTION_DIM)
            .map(|_| rng.gen_range(-1.0..1.0))
            .collect();
        let adv = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        (obs, act, adv)
    }

    #[test]
    fn fisher_quadratic_form_is_twice_the_kl_of_a_small_step() {
        // KL(theta || theta + eps v) = eps^2 / 2 v^T F v + O(eps^3).
        let cfg = TrpoConfig::default();
        let l = Trpo::new(&cfg, 5);
        let n = 16;
        let (obs, _, _) = batch(n, 6);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let dim = gaussian::param_count(&l.ac.actor) + ACTION_DIM;
        let v: Vec<f64> = (0..dim).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut f = Fisher::new(&l.ac.actor, &l.ac.log_std, &obs, n, 0.0);
        let vfv = dot64(&v, &f.product(&v));
        let eps = 1e-2;
        let mut cand = l.ac.actor.clone();
        let th: Vec<f32> = flat(&l.ac.actor)
            .iter()
            .zip(&v)
            .map(|(t, d)| t + (eps * d) as f32)
            .collect();
        set_flat(&mut cand, &th);
        let ls: Vec<f32> =
            l.ac.log_std
                .iter()
                .zip(&v[dim - ACTION_DIM..])
                .map(|(t, d)| t + (eps * d) as f32)
                .collect();
        let mut tape = Tape::default();
        forward_batch(&l.ac.actor, &obs, n, &mut tape);
        let old = tape.output().to_vec();
        let zeros = vec![0.0; n];
        let (kl, _) = kl_and_surrogate(
            &cand,
            &ls,
            &old,
            &l.ac.log_std,
            (&obs, &old, &zeros, &zeros),
            &mut tape,
        );
        let want = 0.5 * eps * eps * vfv;
        assert!((kl - want).abs() < 0.05 * want, "kl {kl} vs {want}");
    }

    #[test]
    fn line_search_never_accepts_a_step_beyond_the_kl_bound() {
        // Synthetic: the KL grows as frac^2 * k, the gain is positive only for small steps;
        // whatever the constants, an accepted step has KL <= bound and a positive gain.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..2000 {
            let k: f64 = rng.gen_range(0.0..1.0);
            let peak: f64 = rng.gen_range(0.0..1.5);
            let bound = 0.01;
            let r = line_search(bound, 10, 0.8, |f| (f * (peak - f), k * f * f));
            if let Some(a) = r {
                assert!(a.kl <= bound && a.gain > 0.0, "{a:?}");
                assert!((k * a.frac * a.frac - a.kl).abs() < 1e-12);
            }
        }
        // Never accepts NaN.
        assert_eq!(line_search(0.01, 5, 0.5, |_| (1.0, f64::NAN)), None);
    }

    #[test]
    fn policy_step_respects_the_trust_region_and_improves_the_surrogate() {
        let cfg = TrpoConfig::default();
        let mut l = Trpo::new(&cfg, 11);
        let n = 256;
        let (obs, act, mut adv) = batch(n, 12);
        normalize(&mut adv);
        for round in 0..5 {
            let mut tape = Tape::default();
            forward_batch(&l.ac.actor, &obs, n, &mut tape);
            let old_means = tape.output().to_vec();
            let old_ls = l.ac.log_std.clone();
            let logp: Vec<f32> = (0..n)
                .map(|b| {
                    let r = b * ACTION_DIM..(b + 1) * ACTION_DIM;
                    gaussian::log_prob(&old_means[r.clone()], &old_ls, &act[r])
                })
                .collect();
            let info = l.policy_step(&cfg, &obs, &act, &logp, &adv);
            let a = info.accepted.expect("a step on a fresh policy is accepted");
            // Measured independently of the line search's own numbers.
            let (kl, sur) = kl_and_surrogate(
                &l.ac.actor,
                &l.ac.log_std,
                &old_means,
                &old_ls,
                (&obs, &act, &logp, &adv),
                &mut tape,
            );
            assert!(
                kl <= cfg.max_kl as f64 * (1.0 + 1e-6),
                "round {round}: kl {kl}"
            );
            assert!(
                sur > adv.iter().map(|a| *a as f64).sum::<f64>() / n as f64,
                "round {round}"
            );
            assert!((kl - a.kl).abs() < 1e-6);
            assert!(info.expected > 0.0);
        }
    }
}
