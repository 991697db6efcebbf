//! Pilots: anything that flies the mission, learned or not, behind one small trait.
//!
//! A pilot sees the whole [`Env`] so that a planner may use the map it is briefed with; a
//! learned policy reads only [`Env::observation`], exactly what the runtime will give it.

use crate::env::Env;
use crate::nn::{DeployedActor, Mlp};
use runtime::action::DPSI_MAX;
use runtime::geometry::wrap_angle;
use runtime::{Action, Uav, Vec2};

/// Something that chooses the next action.
pub trait Pilot: Send {
    /// Called once at the start of each episode.
    fn reset(&mut self, _env: &Env) {}
    /// The action for the current state of `env`.
    fn act(&mut self, env: &Env) -> Action;
}

/// Builds a fresh pilot per episode or per thread.
pub type PilotFactory = dyn Fn() -> Box<dyn Pilot> + Sync;

/// The probe of the rules: both UAVs keep their initial heading at 200 m/s.
#[derive(Clone, Copy, Debug, Default)]
pub struct Straight;

impl Pilot for Straight {
    fn act(&mut self, _env: &Env) -> Action {
        Action([0.0, 1.0, 0.0, 1.0])
    }
}

/// The unit turn command that steers `uav` toward `to` as fast as the turn limit allows.
pub fn steer_toward(uav: &Uav, to: Vec2) -> f32 {
    let want = (to - uav.pos).heading();
    (wrap_angle(want - uav.psi) / DPSI_MAX).clamp(-1.0, 1.0)
}

/// Unit speed command for a speed in m/s.
pub fn speed_unit(speed_mps: f32) -> f32 {
    runtime::Command {
        dpsi: 0.0,
        speed_mps,
    }
    .to_unit()
    .1
}

/// Flies a trained actor deterministically: the mean action, clamped to `[-1, 1]`, computed
/// by the runtime's own f32 kernels ([`DeployedActor`]), so evaluation and checkpoint
/// selection fly the exact function of the f32 blob exported from the same actor.
#[derive(Clone, Debug)]
pub struct MeanPilot {
    actor: DeployedActor,
}

impl MeanPilot {
    /// A pilot for `actor` (observation in, 4 action means out).
    pub fn new(actor: Mlp) -> MeanPilot {
        MeanPilot {
            actor: DeployedActor::new(&actor),
        }
    }

    /// The clamped mean action for an observation (bit for bit what
    /// [`runtime::Policy::act`] returns for the f32 blob of this actor).
    pub fn act_on(&mut self, obs: &[f32]) -> Action {
        self.actor.act(obs)
    }
}

impl Pilot for MeanPilot {
    fn act(&mut self, env: &Env) -> Action {
        self.act_on(&env.observation().0)
    }
}
