//! What decides: anything that maps an [`Observation`] to an [`Action`].
//!
//! The mission computer only needs [`Brain`] (defined in the `mission-computer` crate, re-exported
//! here with [`PolicyBrain`]). [`PolicyBrain`] wraps the runtime's model
//! ([`runtime::model::Policy`], f32 or int8 blobs); [`default_model`] is the shipped int8 blob
//! embedded in the binary. [`Homing`] is a hand-written brain for tests: it reads only the
//! observation, like a learned policy would.

use runtime::observation::Role;
use runtime::{Action, Observation};

pub use mission_computer::Brain;

/// A test brain that reads only the observation: both UAVs home on the target at full speed
/// and, once close to it, circle at minimum
/// speed, the recon within [`Homing::RECON_HOLD`] and the jammer within
/// [`Homing::JAMMER_HOLD`] (normalised target distance). It ignores threats: it is for scenarios
/// without radars and for testing the plumbing, not for flying missions.
#[derive(Clone, Copy, Debug, Default)]
pub struct Homing;

impl Homing {
    /// Recon circles inside this normalised target distance (about 15 km).
    pub const RECON_HOLD: f32 = 15.0 / runtime::observation::TARGET_DIST_SCALE_KM;
    /// Jammer circles inside this normalised target distance (about 21 km).
    pub const JAMMER_HOLD: f32 = 21.0 / runtime::observation::TARGET_DIST_SCALE_KM;

    fn uav(obs: &Observation, who: Role, hold: f32) -> (f32, f32) {
        let (sin_b, cos_b) = obs.target_bearing(who);
        if obs.target_distance(who) < hold {
            (1.0, -1.0)
        } else {
            let bearing = sin_b.atan2(cos_b);
            ((bearing / runtime::action::DPSI_MAX).clamp(-1.0, 1.0), 1.0)
        }
    }
}

impl Brain for Homing {
    fn act(&mut self, obs: &Observation) -> Action {
        let (rt, rs) = Self::uav(obs, Role::Recon, Self::RECON_HOLD);
        let (jt, js) = Self::uav(obs, Role::Jammer, Self::JAMMER_HOLD);
        Action([rt, rs, jt, js])
    }
}

pub use mission_computer::PolicyBrain;

/// The shipped default policy (`models/default.bin`, int8), embedded at build time.
/// Empty when the file was missing when this binary was built.
pub static DEFAULT_MODEL: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/default.bin"));

/// The embedded default model, or why there is none.
pub fn default_model() -> Result<&'static [u8], &'static str> {
    if DEFAULT_MODEL.is_empty() {
        Err(
            "no default policy is embedded in this build: models/default.bin was missing when \
             firmware-sim was built; pass --model FILE (a blob from `trainer export`)",
        )
    } else {
        Ok(DEFAULT_MODEL)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::mission::MissionState;
    use runtime::{ThreatMap, Uav, Vec2};

    #[test]
    fn homing_turns_toward_the_target_and_circles_near_it() {
        let target = Vec2::new(80.0, 80.0);
        let threats = ThreatMap::new(target, 20.0).unwrap();
        // Recon heading east at (20, 80): the target is dead ahead; jammer at (80, 20) heading
        // 1 rad: the target is 0.57 rad to its left.
        let u = |x, y, psi| Uav {
            pos: Vec2::new(x, y),
            psi,
            speed_mps: 125.0,
        };
        let m = MissionState::new(
            u(20.0, 80.0, 0.0),
            u(80.0, 20.0, 1.0),
            target,
            threats.clone(),
        );
        let a = Homing.act(&runtime::encode(&m));
        assert!(a.0[0].abs() < 1e-3 && a.0[1] == 1.0);
        let left = (std::f32::consts::FRAC_PI_2 - 1.0) / std::f32::consts::FRAC_PI_4;
        assert!(
            (a.0[2] - left).abs() < 1e-3,
            "jammer turns left: {}",
            a.0[2]
        );
        let m = MissionState::new(u(70.0, 80.0, 0.0), u(80.0, 60.0, 1.0), target, threats);
        let a = Homing.act(&runtime::encode(&m));
        assert_eq!(a.0, [1.0, -1.0, 1.0, -1.0]);
    }
}
