//! The learner setup the algorithms share: the settings of the Gaussian actor-critic's
//! networks ([`Networks`]) and of Adam ([`AdamSettings`]), each with its one set of range
//! checks, and the one constructor of a fresh actor-critic learner ([`Networks::fresh`]:
//! the networks from the learner's stream of the run's seed, then the Adam state over the
//! parameters it steps, [`AdamOver`]) with the check a restored one must pass
//! ([`Networks::check`]).
//!
//! Both settings are serde-flattened into the algorithms' tables (`[ppo]`, `[a2c]` and
//! `[trpo]` hold [`Networks`], `[ppo]` also [`AdamSettings`]), so their keys, and the range
//! errors that name them (`ppo.actor_hidden`), are each table's own, as written files have
//! them. The learners whose Adam constants are not keys take theirs from the constants
//! here ([`AdamSettings::PPO_REFERENCE`], [`AdamSettings::TORCH`]).
//!
//! TD3's actor and twin Q networks and DAgger's student are built by the same initialisation
//! ([`new_actor`](super::gaussian::new_actor), [`new_critic`](super::gaussian::new_critic))
//! but are not this actor-critic: TD3's actor has no log-std, DAgger's student has no critic
//! and narrower default widths, so their tables keep their own width keys.
//!
//! It does not train, roll out or save anything: the learners do.

use super::gaussian::{slice_lens, ActorCritic, ShapeError};
use super::rollout::{stream_rng, LEARNER_STREAM};
use super::schema::{check_hidden, check_log_std, check_pos, invalid, ConfigError};
use crate::nn::Adam;
use rand_chacha::ChaCha8Rng;
use runtime::action::ACTION_DIM;
use serde::{Deserialize, Serialize};

/// The Gaussian actor-critic's networks: the keys `actor_hidden`, `critic_hidden` and
/// `log_std_init` of the table that flattens it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Networks {
    /// Actor hidden widths (tanh).
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths (tanh).
    pub critic_hidden: Vec<usize>,
    /// Initial state-independent log standard deviation of every action component.
    pub log_std_init: f32,
}

impl Default for Networks {
    fn default() -> Self {
        Networks {
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            // std 0.61: actions live in [-1, 1], a unit std would saturate half the samples.
            log_std_init: -0.5,
        }
    }
}

/// Which parameters of an actor-critic a learner's Adam state steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdamOver {
    /// All of them, in the order of [`ActorCritic::adam_lens`] (PPO, A2C).
    ActorCritic,
    /// The critic's only (TRPO: its actor moves by the natural gradient).
    Critic,
}

impl AdamOver {
    /// The parameter-slice lengths of `ac` the Adam state is laid out for.
    pub fn lens(self, ac: &ActorCritic) -> Vec<usize> {
        match self {
            AdamOver::ActorCritic => ac.adam_lens(),
            AdamOver::Critic => slice_lens(&ac.critic),
        }
    }
}

/// A fresh actor-critic learner: what [`Networks::fresh`] gives.
pub struct Fresh {
    /// The networks.
    pub ac: ActorCritic,
    /// Adam's state over the parameters it steps.
    pub adam: Adam,
    /// The learner's stream of the run's seed, where drawing the networks left it (a
    /// learner that shuffles minibatches goes on with it).
    pub rng: ChaCha8Rng,
}

impl Networks {
    /// Checks every value's range; `table` names the table in the errors (`ppo`).
    pub fn validate(&self, table: &str) -> Result<(), ConfigError> {
        check_hidden(&format!("{table}.actor_hidden"), &self.actor_hidden)?;
        check_hidden(&format!("{table}.critic_hidden"), &self.critic_hidden)?;
        check_log_std(&format!("{table}.log_std_init"), self.log_std_init)
    }

    /// A fresh learner of a run seeded `seed`: the actor then the critic from the learner's
    /// stream ([`ActorCritic::new`]), and `adam`'s state over the parameters `over` names.
    pub fn fresh(&self, seed: u64, adam: AdamSettings, over: AdamOver) -> Fresh {
        let mut rng = stream_rng(seed, LEARNER_STREAM);
        let ac = ActorCritic::new(
            &self.actor_hidden,
            &self.critic_hidden,
            self.log_std_init,
            &mut rng,
        );
        Fresh {
            adam: adam.state(&over.lens(&ac)),
            ac,
            rng,
        }
    }

    /// Fails unless a restored `ac` has these widths and one log-std per action component,
    /// and `adam` (named `what` in the error) is laid out for the parameters `over` names.
    pub fn check(
        &self,
        ac: &ActorCritic,
        what: &str,
        adam: &Adam,
        over: AdamOver,
    ) -> Result<(), ShapeError> {
        let obs = runtime::observation::OBS_DIM;
        ShapeError::net("actor", &ac.actor, obs, &self.actor_hidden, ACTION_DIM)?;
        ShapeError::net("critic", &ac.critic, obs, &self.critic_hidden, 1)?;
        if ac.log_std.len() != ACTION_DIM {
            return Err(ShapeError(format!(
                "the log-std has {} components, the actions have {ACTION_DIM}",
                ac.log_std.len()
            )));
        }
        ShapeError::adam(what, adam, &over.lens(ac))
    }
}

/// Adam's constants: the keys `adam_beta1`, `adam_beta2` and `adam_eps` of the table that
/// flattens it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AdamSettings {
    /// First-moment decay.
    #[serde(rename = "adam_beta1")]
    pub beta1: f32,
    /// Second-moment decay.
    #[serde(rename = "adam_beta2")]
    pub beta2: f32,
    /// Denominator epsilon.
    #[serde(rename = "adam_eps")]
    pub eps: f32,
}

impl AdamSettings {
    /// As in the PPO reference implementations (epsilon 1e-5, not torch's 1e-8): PPO's
    /// default, A2C's and TRPO's critic's.
    pub const PPO_REFERENCE: AdamSettings = AdamSettings {
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-5,
    };

    /// torch's defaults (epsilon 1e-8), as the TD3 reference implementation uses them: TD3's
    /// and DAgger's.
    pub const TORCH: AdamSettings = AdamSettings {
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
    };

    /// Checks every value's range; `table` names the table in the errors (`ppo`).
    pub fn validate(&self, table: &str) -> Result<(), ConfigError> {
        for (key, b) in [("adam_beta1", self.beta1), ("adam_beta2", self.beta2)] {
            if !(b.is_finite() && (0.0..1.0).contains(&b)) {
                return Err(invalid(&format!("{table}.{key}"), b, "must be in [0, 1)"));
            }
        }
        check_pos(&format!("{table}.adam_eps"), self.eps)
    }

    /// A fresh Adam state with these constants for parameter slices of lengths `lens`.
    pub fn state(&self, lens: &[usize]) -> Adam {
        Adam::new(lens, self.beta1, self.beta2, self.eps)
    }
}

impl Default for AdamSettings {
    fn default() -> Self {
        AdamSettings::PPO_REFERENCE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_key_of_the_table_that_flattens_the_settings() {
        let bad = Networks {
            critic_hidden: vec![],
            ..Networks::default()
        };
        let e = bad.validate("trpo").unwrap_err().to_string();
        assert_eq!(
            e,
            "config: `trpo.critic_hidden` = []: 1..=8 layers of width 1..=4096"
        );
        let e = Networks {
            log_std_init: 3.0,
            ..Networks::default()
        }
        .validate("a2c")
        .unwrap_err()
        .to_string();
        assert_eq!(e, "config: `a2c.log_std_init` = 3: must be in [-5, 2]");
        let e = AdamSettings {
            beta2: 1.0,
            ..AdamSettings::default()
        }
        .validate("ppo")
        .unwrap_err()
        .to_string();
        assert_eq!(e, "config: `ppo.adam_beta2` = 1: must be in [0, 1)");
        let e = AdamSettings {
            eps: 0.0,
            ..AdamSettings::TORCH
        }
        .validate("ppo")
        .unwrap_err()
        .to_string();
        assert_eq!(e, "config: `ppo.adam_eps` = 0: must be finite and > 0");
        assert!(Networks::default().validate("ppo").is_ok());
        assert!(AdamSettings::TORCH.validate("ppo").is_ok());
    }

    #[test]
    fn a_fresh_learner_is_laid_out_for_what_its_adam_steps_and_checks_out() {
        let net = Networks {
            actor_hidden: vec![8],
            critic_hidden: vec![6, 5],
            log_std_init: -1.0,
        };
        for over in [AdamOver::ActorCritic, AdamOver::Critic] {
            let f = net.fresh(7, AdamSettings::TORCH, over);
            assert_eq!(f.adam.lens(), over.lens(&f.ac));
            assert_eq!(f.adam.eps, 1e-8);
            assert_eq!(f.ac.log_std, vec![-1.0; ACTION_DIM]);
            assert!(net.check(&f.ac, "x", &f.adam, over).is_ok());
        }
        // The networks come first from the learner's stream, so the same seed draws the same.
        let (a, b) = (
            net.fresh(7, AdamSettings::TORCH, AdamOver::Critic),
            net.fresh(7, AdamSettings::PPO_REFERENCE, AdamOver::ActorCritic),
        );
        assert_eq!(a.ac, b.ac);
        assert_eq!(a.rng, b.rng);
        let f = net.fresh(7, AdamSettings::TORCH, AdamOver::Critic);
        assert_eq!(
            f.adam.lens(),
            vec![6 * runtime::observation::OBS_DIM, 6, 30, 5, 5, 1]
        );
        // Adam over the actor-critic does not fit a critic-only layout, nor other widths.
        let e = net
            .check(&f.ac, "trpo critic", &f.adam, AdamOver::ActorCritic)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "trpo critic: optimiser state does not match its networks"
        );
        let wider = Networks {
            actor_hidden: vec![9],
            ..net.clone()
        };
        let e = wider
            .check(&f.ac, "x", &f.adam, AdamOver::Critic)
            .unwrap_err();
        assert!(e.to_string().starts_with("actor has widths"), "{e}");
        // A log-std of another length than the actions is refused before Adam is looked at.
        let mut short = f.ac.clone();
        short.log_std.pop();
        let e = net
            .check(&short, "x", &f.adam, AdamOver::Critic)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "the log-std has 3 components, the actions have 4"
        );
    }
}
