//! The Gaussian actor-critic every learner builds on, and the policy math around it.
//!
//! - [`ActorCritic`]: separate actor and critic MLPs and a state-independent log-std, with
//!   the one initialisation ([`new_actor`], [`new_critic`]: orthogonal, head gains 0.01 and 1).
//!   The actor outputs the mean of a diagonal Gaussian over the 4 unit actions; samples are
//!   clipped to `[-1, 1]` only at the environment (log-probabilities are those of the
//!   unclipped sample).
//! - The diagonal-Gaussian density, entropy, KL and the policy-gradient output gradient
//!   ([`pg_grads`]).
//! - Flat parameter views of an [`Mlp`] for Adam and TRPO, the one gradient-norm clip
//!   ([`clip_grad_norm`]), and two kernels `nn` does not offer: a forward-mode
//!   Jacobian-vector product (TRPO's Fisher-vector product) and the gradient of a network's
//!   output with respect to its *input* (TD3's actor update through the critic), both built
//!   on the public [`Tape`] activations and checked against finite differences below.

use crate::checkpoint::PolicySnapshot;
use crate::nn::batch::dot;
use crate::nn::init::{normal, orthogonal_mlp, InitGains};
use crate::nn::{Adam, Forward, Grads, Mlp, Prepared, Tape};
use rand::Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};

/// `0.5 * ln(2 pi)`.
pub const HALF_LN_2PI: f32 = 0.918_938_5;

/// Actor, critic and log-std.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActorCritic {
    /// Observation -> action mean (pre-clip).
    pub actor: Mlp,
    /// Observation -> value.
    pub critic: Mlp,
    /// Log standard deviation per action component.
    pub log_std: Vec<f32>,
}

impl ActorCritic {
    /// [`new_actor`] then [`new_critic`] from `rng`, every log-std at `log_std_init`.
    pub fn new<R: Rng + ?Sized>(
        actor_hidden: &[usize],
        critic_hidden: &[usize],
        log_std_init: f32,
        rng: &mut R,
    ) -> ActorCritic {
        let actor = new_actor(actor_hidden, rng);
        let critic = new_critic(OBS_DIM, critic_hidden, rng);
        ActorCritic {
            actor,
            critic,
            log_std: vec![log_std_init; ACTION_DIM],
        }
    }

    /// The deployable policy: the actor and the log-std.
    pub fn policy(&self) -> PolicySnapshot {
        PolicySnapshot::new(&self.actor, &self.log_std)
    }

    /// The lengths of its parameter slices in the order one Adam state over all of it
    /// steps them: the actor's layers (weights, bias), the critic's, then the log-std.
    pub fn adam_lens(&self) -> Vec<usize> {
        let mut lens = slice_lens(&self.actor);
        lens.extend(slice_lens(&self.critic));
        lens.push(self.log_std.len());
        lens
    }

    /// Whether every parameter is finite.
    pub fn finite(&self) -> bool {
        finite(&self.actor) && finite(&self.critic) && self.log_std.iter().all(|v| v.is_finite())
    }

    /// Total number of trainable parameters.
    pub fn param_count(&self) -> usize {
        param_count(&self.actor) + param_count(&self.critic) + self.log_std.len()
    }
}

/// A restored learner does not fit the run's config.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ShapeError(pub String);

impl ShapeError {
    /// Fails unless `m` has the widths `inputs, hidden.., outputs`.
    pub fn net(
        what: &str,
        m: &Mlp,
        inputs: usize,
        hidden: &[usize],
        outputs: usize,
    ) -> Result<(), ShapeError> {
        let mut got = vec![m.inputs()];
        got.extend(m.layers.iter().map(|l| l.outputs));
        let want = sizes(inputs, hidden, outputs);
        if got != want {
            return Err(ShapeError(format!(
                "{what} has widths {got:?}, the config says {want:?}"
            )));
        }
        Ok(())
    }

    /// Fails unless the optimiser state `a` is for parameter slices of lengths `lens`.
    pub fn adam(what: &str, a: &Adam, lens: &[usize]) -> Result<(), ShapeError> {
        if a.lens() != lens {
            return Err(ShapeError(format!(
                "{what}: optimiser state does not match its networks"
            )));
        }
        Ok(())
    }
}

/// Log-density of `a` under `N(mean, exp(log_std)^2)` (diagonal).
pub fn log_prob(mean: &[f32], log_std: &[f32], a: &[f32]) -> f32 {
    mean.iter()
        .zip(log_std)
        .zip(a)
        .map(|((m, ls), a)| {
            let z = (a - m) * (-ls).exp();
            -0.5 * z * z - ls - HALF_LN_2PI
        })
        .sum()
}

/// Entropy of the diagonal Gaussian.
pub fn entropy(log_std: &[f32]) -> f32 {
    log_std.iter().map(|ls| ls + 0.5 + HALF_LN_2PI).sum()
}

/// One rollout decision: the sampled (unclipped) action, its log-probability and the value.
#[derive(Clone, Copy, Debug)]
pub struct Decision {
    /// Unclipped Gaussian sample.
    pub action: [f32; ACTION_DIM],
    /// Its log-probability under the current policy.
    pub log_prob: f32,
    /// Critic value of the observation.
    pub value: f32,
}

/// The actor-critic prepared for fast single-sample inference (once per rollout).
#[derive(Clone, Debug, Default)]
pub struct Inference {
    actor: Prepared,
    critic: Prepared,
    log_std: Vec<f32>,
}

impl Inference {
    /// Prepares `ac`.
    pub fn new(ac: &ActorCritic) -> Inference {
        Inference {
            actor: Prepared::new(&ac.actor),
            critic: Prepared::new(&ac.critic),
            log_std: ac.log_std.clone(),
        }
    }
}

/// Reusable scratch for rollout inference.
#[derive(Clone, Debug, Default)]
pub struct Sampler {
    fwd: Forward,
}

impl Sampler {
    /// Samples an action for `obs` with noise from `rng`.
    pub fn decide<R: Rng + ?Sized>(&mut self, p: &Inference, obs: &[f32], rng: &mut R) -> Decision {
        let mut mean = [0.0; ACTION_DIM];
        mean.copy_from_slice(p.actor.run(obs, &mut self.fwd));
        let mut action = [0.0; ACTION_DIM];
        for ((a, m), ls) in action.iter_mut().zip(&mean).zip(&p.log_std) {
            *a = m + ls.exp() * normal(rng);
        }
        let log_prob = log_prob(&mean, &p.log_std, &action);
        let value = self.value(p, obs);
        Decision {
            action,
            log_prob,
            value,
        }
    }

    /// The critic's value of `obs`.
    pub fn value(&mut self, p: &Inference, obs: &[f32]) -> f32 {
        p.critic.run(obs, &mut self.fwd)[0]
    }
}

/// Layer widths `inputs, hidden.., outputs`.
pub fn sizes(inputs: usize, hidden: &[usize], outputs: usize) -> Vec<usize> {
    let mut s = vec![inputs];
    s.extend_from_slice(hidden);
    s.push(outputs);
    s
}

/// An actor MLP (observation -> 4 action means), orthogonal, policy-head gain 0.01.
pub fn new_actor<R: Rng + ?Sized>(hidden: &[usize], rng: &mut R) -> Mlp {
    orthogonal_mlp(
        &sizes(OBS_DIM, hidden, ACTION_DIM),
        InitGains {
            hidden: std::f32::consts::SQRT_2,
            output: 0.01,
        },
        rng,
    )
}

/// A value or Q network (`inputs` -> 1), orthogonal, value-head gain 1.
pub fn new_critic<R: Rng + ?Sized>(inputs: usize, hidden: &[usize], rng: &mut R) -> Mlp {
    orthogonal_mlp(
        &sizes(inputs, hidden, 1),
        InitGains {
            hidden: std::f32::consts::SQRT_2,
            output: 1.0,
        },
        rng,
    )
}

/// `KL(N(m0, s0) || N(m1, s1))` for one state, diagonal, `s` as log standard deviations.
pub fn kl(m0: &[f32], ls0: &[f32], m1: &[f32], ls1: &[f32]) -> f64 {
    let mut k = 0.0f64;
    for j in 0..m0.len() {
        let (s0, s1) = (ls0[j] as f64, ls1[j] as f64);
        let d = m0[j] as f64 - m1[j] as f64;
        k += s1 - s0 + ((2.0 * s0).exp() + d * d) / (2.0 * (2.0 * s1).exp()) - 0.5;
    }
    k
}

/// Whether every parameter of `m` is finite.
pub fn finite(m: &Mlp) -> bool {
    m.layers
        .iter()
        .all(|l| l.weights.iter().chain(&l.bias).all(|v| v.is_finite()))
}

/// Output gradient of `-mean(w * log pi(a|s))` with respect to the actor's means
/// (`n * ACTION_DIM`), and its gradient with respect to the log-std (added to `dls`).
pub fn pg_grads(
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

/// Number of parameters of `m`.
pub fn param_count(m: &Mlp) -> usize {
    slice_lens(m).iter().sum()
}

/// The parameters of `m` as one vector, per layer weights then biases.
pub fn flat(m: &Mlp) -> Vec<f32> {
    m.layers
        .iter()
        .flat_map(|l| l.weights.iter().chain(&l.bias).copied())
        .collect()
}

/// Copies `v` into `slices` in order; returns the rest of `v`.
fn fill<'v>(slices: Vec<&mut [f32]>, mut v: &'v [f32]) -> &'v [f32] {
    for s in slices {
        let (head, rest) = v.split_at(s.len());
        s.copy_from_slice(head);
        v = rest;
    }
    v
}

/// Sets the parameters of `m` from a vector laid out as [`flat`]; returns the rest of `v`.
pub fn set_flat<'v>(m: &mut Mlp, v: &'v [f32]) -> &'v [f32] {
    fill(param_slices(m), v)
}

/// Gradients as one vector laid out as [`flat`].
pub fn grads_flat(g: &Grads) -> Vec<f32> {
    grad_slices(g).concat()
}

/// Gradients shaped like `m` from a vector laid out as [`flat`].
pub fn grads_from_flat(m: &Mlp, v: &[f32]) -> Grads {
    let mut g = Grads::zeros_like(m);
    let slices = g
        .layers
        .iter_mut()
        .flat_map(|(w, b)| [w.as_mut_slice(), b.as_mut_slice()])
        .collect();
    fill(slices, v);
    g
}

/// The scale of the global gradient-norm clip: `max_norm / (norm + 1e-6)` above
/// `max_norm`, else 1 (the epsilon of the PPO reference implementations; PPO's update, which
/// applies the scale inside its pipelined Adam step, and [`clip_grad_norm`] both use this).
pub fn clip_scale(norm: f32, max_norm: f32) -> f32 {
    if norm > max_norm {
        max_norm / (norm + 1e-6)
    } else {
        1.0
    }
}

/// Scales `g` so that its global norm is at most `max_norm` ([`clip_scale`]); returns the
/// norm before.
pub fn clip_grad_norm(gs: &mut [&mut Grads], extra: &mut [f32], max_norm: f32) -> f32 {
    let sq: f64 = gs.iter().map(|g| g.sq_norm()).sum::<f64>()
        + extra.iter().map(|v| (*v as f64) * (*v as f64)).sum::<f64>();
    let norm = sq.sqrt() as f32;
    let s = clip_scale(norm, max_norm);
    if s != 1.0 {
        for g in gs.iter_mut() {
            g.scale(s);
        }
        extra.iter_mut().for_each(|v| *v *= s);
    }
    norm
}

/// Parameter and gradient slices of `m` for [`crate::nn::Adam`], in [`flat`] order.
pub fn param_slices(m: &mut Mlp) -> Vec<&mut [f32]> {
    m.layers
        .iter_mut()
        .flat_map(|l| [l.weights.as_mut_slice(), l.bias.as_mut_slice()])
        .collect()
}

/// Gradient slices in the order of [`param_slices`].
pub fn grad_slices(g: &Grads) -> Vec<&[f32]> {
    g.layers
        .iter()
        .flat_map(|(w, b)| [w.as_slice(), b.as_slice()])
        .collect()
}

/// Slice lengths of `m` in the order of [`param_slices`] (for [`crate::nn::Adam::new`]).
pub fn slice_lens(m: &Mlp) -> Vec<usize> {
    m.layers
        .iter()
        .flat_map(|l| [l.weights.len(), l.bias.len()])
        .collect()
}

/// Forward-mode Jacobian-vector product: for the last [`crate::nn::forward_batch`] of `m` on
/// `tape`, the directional derivative of every output along the parameter direction `v`
/// (shaped like `m`), `n * outputs` values.
pub fn jvp(m: &Mlp, tape: &Tape, v: &Grads) -> Vec<f32> {
    let n = tape.n;
    let depth = m.layers.len();
    // Tangent of layer k's input; the network input has none.
    let mut t: Vec<f32> = vec![0.0; n * m.inputs()];
    for (k, l) in m.layers.iter().enumerate() {
        let h = &tape.acts[k];
        let out = &tape.acts[k + 1];
        let (dw, db) = &v.layers[k];
        let hidden = k + 1 < depth;
        let mut next = vec![0.0f32; n * l.outputs];
        for b in 0..n {
            let hb = &h[b * l.inputs..(b + 1) * l.inputs];
            let tb = &t[b * l.inputs..(b + 1) * l.inputs];
            for o in 0..l.outputs {
                let w = &l.weights[o * l.inputs..(o + 1) * l.inputs];
                let dwo = &dw[o * l.inputs..(o + 1) * l.inputs];
                let mut dz = db[o] + dot(dwo, hb);
                if k > 0 {
                    dz += dot(w, tb);
                }
                if hidden {
                    let y = out[b * l.outputs + o];
                    dz *= 1.0 - y * y;
                }
                next[b * l.outputs + o] = dz;
            }
        }
        t = next;
    }
    t
}

/// The gradient of `sum_b sum_o dout[b][o] * y[b][o]` with respect to the *inputs* of the
/// last [`crate::nn::forward_batch`] of `m` on `tape`, `n * inputs` values.
pub fn input_grad(m: &Mlp, tape: &Tape, dout: &[f32]) -> Vec<f32> {
    let n = tape.n;
    let mut delta = dout[..n * m.outputs()].to_vec();
    for k in (0..m.layers.len()).rev() {
        let l = &m.layers[k];
        let mut prev = vec![0.0f32; n * l.inputs];
        for b in 0..n {
            let db = &delta[b * l.outputs..(b + 1) * l.outputs];
            let pb = &mut prev[b * l.inputs..(b + 1) * l.inputs];
            for (o, d) in db.iter().enumerate() {
                let w = &l.weights[o * l.inputs..(o + 1) * l.inputs];
                crate::nn::batch::axpy(pb, *d, w);
            }
            if k > 0 {
                let h = &tape.acts[k][b * l.inputs..(b + 1) * l.inputs];
                for (p, h) in pb.iter_mut().zip(h) {
                    *p *= 1.0 - h * h;
                }
            }
        }
        delta = prev;
    }
    delta
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{backward_batch, forward_batch};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn log_prob_and_entropy_golden() {
        // Standard normal in 1-D at 0: -0.5 ln(2 pi); entropy 0.5 ln(2 pi e).
        assert!((log_prob(&[0.0], &[0.0], &[0.0]) + HALF_LN_2PI).abs() < 1e-6);
        assert!((entropy(&[0.0]) - 1.418_938_5).abs() < 1e-6);
        // N(1, e^2) at 3: z = 2/e; -0.5 z^2 - 1 - 0.5 ln 2 pi.
        let e = std::f32::consts::E;
        let want = -0.5 * (2.0 / e) * (2.0 / e) - 1.0 - HALF_LN_2PI;
        assert!((log_prob(&[1.0], &[1.0], &[3.0]) - want).abs() < 1e-5);
    }

    #[test]
    fn init_shapes_and_head_gains() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let ac = ActorCritic::new(&[64, 32], &[64, 64], -0.5, &mut rng);
        assert_eq!(ac.actor.inputs(), OBS_DIM);
        assert_eq!(ac.actor.outputs(), ACTION_DIM);
        assert_eq!(ac.critic.outputs(), 1);
        // Policy head rows have norm 0.01 (orthonormal rows times the gain).
        let head = ac.actor.layers.last().unwrap();
        let row0: f32 = head.weights[..32].iter().map(|w| w * w).sum::<f32>().sqrt();
        assert!((row0 - 0.01).abs() < 1e-5, "{row0}");
        assert_eq!(
            ac.param_count(),
            (OBS_DIM * 64 + 64)
                + (64 * 32 + 32)
                + (32 * 4 + 4)
                + (OBS_DIM * 64 + 64)
                + (64 * 64 + 64)
                + (64 + 1)
                + 4
        );
    }

    fn net(seed: u64) -> Mlp {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut m = orthogonal_mlp(
            &[5, 6, 4, 3],
            InitGains {
                hidden: 1.3,
                output: 0.9,
            },
            &mut rng,
        );
        for l in &mut m.layers {
            l.bias
                .iter_mut()
                .for_each(|b| *b = rng.gen_range(-0.5..0.5));
        }
        m
    }

    fn vals(n: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()
    }

    fn out(m: &Mlp, x: &[f32]) -> Vec<f64> {
        x.chunks_exact(m.inputs())
            .flat_map(|xi| m.forward_reference(xi))
            .map(|v| v as f64)
            .collect()
    }

    #[test]
    fn jvp_matches_finite_differences() {
        let m = net(1);
        let n = 3;
        let x = vals(n * 5, 2);
        let mut tape = Tape::default();
        forward_batch(&m, &x, n, &mut tape);
        let dir = vals(param_count(&m), 3);
        let v = grads_from_flat(&m, &dir);
        let got = jvp(&m, &tape, &v);
        let h = 1e-2f32;
        let base = flat(&m);
        let shifted = |s: f32| {
            let mut p = m.clone();
            let w: Vec<f32> = base.iter().zip(&dir).map(|(a, d)| a + s * d).collect();
            set_flat(&mut p, &w);
            out(&p, &x)
        };
        let (up, dn) = (shifted(h), shifted(-h));
        for (i, g) in got.iter().enumerate() {
            let fd = (up[i] - dn[i]) / (2.0 * h as f64);
            assert!(
                (fd - *g as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                "{i}: {fd} vs {g}"
            );
        }
    }

    #[test]
    fn jvp_is_the_transpose_of_backward() {
        // <J v, u> = <v, J^T u> for any v, u: ties the forward-mode kernel to nn's backward.
        let m = net(4);
        let n = 5;
        let x = vals(n * 5, 5);
        let mut tape = Tape::default();
        forward_batch(&m, &x, n, &mut tape);
        let v = grads_from_flat(&m, &vals(param_count(&m), 6));
        let u = vals(n * 3, 7);
        let jv = jvp(&m, &tape, &v);
        let mut jtu = Grads::zeros_like(&m);
        backward_batch(&m, &mut tape, &u, &mut jtu);
        let lhs: f64 = jv
            .iter()
            .zip(&u)
            .map(|(a, b)| (*a as f64) * (*b as f64))
            .sum();
        let rhs: f64 = grads_flat(&v)
            .iter()
            .zip(grads_flat(&jtu))
            .map(|(a, b)| (*a as f64) * (b as f64))
            .sum();
        assert!(
            (lhs - rhs).abs() < 1e-4 * (1.0 + lhs.abs()),
            "{lhs} vs {rhs}"
        );
    }

    #[test]
    fn input_grad_matches_finite_differences() {
        let m = net(8);
        let n = 2;
        let x = vals(n * 5, 9);
        let c = vals(n * 3, 10);
        let mut tape = Tape::default();
        forward_batch(&m, &x, n, &mut tape);
        let g = input_grad(&m, &tape, &c);
        let loss =
            |x: &[f32]| -> f64 { out(&m, x).iter().zip(&c).map(|(y, c)| y * *c as f64).sum() };
        let h = 1e-2f32;
        for i in 0..x.len() {
            let mut p = x.clone();
            let mut q = x.clone();
            p[i] += h;
            q[i] -= h;
            let fd = (loss(&p) - loss(&q)) / (2.0 * h as f64);
            assert!(
                (fd - g[i] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                "{i}: {fd} vs {}",
                g[i]
            );
        }
    }

    #[test]
    fn flat_round_trips_and_kl_golden() {
        let mut m = net(11);
        let v = flat(&m);
        let doubled: Vec<f32> = v.iter().map(|x| 2.0 * x).collect();
        assert!(set_flat(&mut m, &doubled).is_empty());
        assert_eq!(flat(&m), doubled);
        // KL(N(0,1) || N(1, e^2)) = 1 + (1 + 1) / (2 e^2) - 0.5.
        let want = 1.0 + 2.0 / (2.0 * (2.0f64).exp()) - 0.5;
        assert!((kl(&[0.0], &[0.0], &[1.0], &[1.0]) - want).abs() < 1e-6);
        assert_eq!(
            kl(&[0.3, -0.2], &[-0.5, 0.1], &[0.3, -0.2], &[-0.5, 0.1]),
            0.0
        );
        assert!((log_prob(&[0.0], &[0.0], &[0.0]) + HALF_LN_2PI).abs() < 1e-6);
    }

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
                        * log_prob(&mu[b * 4..b * 4 + 4], ls, &a[b * 4..b * 4 + 4]) as f64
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
}
