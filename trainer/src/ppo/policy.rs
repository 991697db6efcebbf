//! The Gaussian actor-critic: separate actor and critic MLPs and a state-independent log-std.
//!
//! The actor outputs the mean of a diagonal Gaussian over the 4 unit actions; samples are
//! clipped to `[-1, 1]` only at the environment (the learner's log-probabilities are those
//! of the unclipped sample). The critic outputs one value.

use crate::nn::init::{normal, orthogonal_mlp, InitGains};
use crate::nn::{Forward, Mlp, Prepared};
use rand::Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;

/// `0.5 * ln(2 pi)`.
pub const HALF_LN_2PI: f32 = 0.918_938_5;

/// Actor, critic and log-std.
#[derive(Clone, Debug, PartialEq)]
pub struct ActorCritic {
    /// Observation -> action mean (pre-clip).
    pub actor: Mlp,
    /// Observation -> value.
    pub critic: Mlp,
    /// Log standard deviation per action component.
    pub log_std: Vec<f32>,
}

fn sizes(inputs: usize, hidden: &[usize], outputs: usize) -> Vec<usize> {
    let mut s = vec![inputs];
    s.extend_from_slice(hidden);
    s.push(outputs);
    s
}

impl ActorCritic {
    /// Orthogonal initialisation: gain sqrt 2 on hidden layers, 0.01 on the policy head, 1 on
    /// the value head, zero biases, every log-std at `log_std_init`.
    pub fn new<R: Rng + ?Sized>(
        actor_hidden: &[usize],
        critic_hidden: &[usize],
        log_std_init: f32,
        rng: &mut R,
    ) -> ActorCritic {
        let s2 = std::f32::consts::SQRT_2;
        let actor = orthogonal_mlp(
            &sizes(OBS_DIM, actor_hidden, ACTION_DIM),
            InitGains {
                hidden: s2,
                output: 0.01,
            },
            rng,
        );
        let critic = orthogonal_mlp(
            &sizes(OBS_DIM, critic_hidden, 1),
            InitGains {
                hidden: s2,
                output: 1.0,
            },
            rng,
        );
        ActorCritic {
            actor,
            critic,
            log_std: vec![log_std_init; ACTION_DIM],
        }
    }

    /// Total number of trainable parameters.
    pub fn param_count(&self) -> usize {
        let n = |m: &Mlp| {
            m.layers
                .iter()
                .map(|l| l.weights.len() + l.bias.len())
                .sum::<usize>()
        };
        n(&self.actor) + n(&self.critic) + self.log_std.len()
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

#[cfg(test)]
mod tests {
    use super::*;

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
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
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
            (50 * 64 + 64)
                + (64 * 32 + 32)
                + (32 * 4 + 4)
                + (50 * 64 + 64)
                + (64 * 64 + 64)
                + (64 + 1)
                + 4
        );
    }
}
