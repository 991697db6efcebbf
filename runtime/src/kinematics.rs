//! The flight model of paper eq. 1 (the `paper` airframe; the envelopes are in
//! [`crate::airframe`]), below both the action decoder and the mission rules.
//!
//! [`crate::action`] maps the policy's numbers onto a [`Command`] and [`crate::mission`]
//! flies commands; both need the command envelope, the step length and [`Uav::advance`],
//! and neither needs the other. They live here so that the modules point one way:
//! `geometry <- kinematics <- {action, mission}`.
//!
//! A command is a heading change in `[-DPSI_MAX, DPSI_MAX]` and a speed in
//! `[SPEED_MIN_MPS, SPEED_MAX_MPS]` (docs/spec.md section 2); a decision turns first, then
//! flies one [`DECISION_PERIOD_S`] at the new heading: `v * tau / 1000` km ([`step_km`]).

use crate::geometry::{wrap_angle, Vec2};
use core::f32::consts::FRAC_PI_4;

/// Largest heading change per decision, rad.
pub const DPSI_MAX: f32 = FRAC_PI_4;
/// Slowest commanded speed, m/s.
pub const SPEED_MIN_MPS: f32 = 50.0;
/// Fastest commanded speed, m/s.
pub const SPEED_MAX_MPS: f32 = 200.0;
/// Time between two decisions, s (tau of eq. 1).
pub const DECISION_PERIOD_S: f32 = 1.0;
/// Flight altitude held by the autopilots, km.
pub const ALTITUDE_KM: f32 = 5.0;

/// Clamps to `[-1, 1]`; NaN reads as 0. The one sanitiser of the unit box: action
/// components ([`crate::Action::sanitized`], [`Command::from_unit`]), the model's f32 input
/// features and its scaled outputs all go through it, so "clamped" means the same bits
/// everywhere.
///
/// Written as two selections rather than `f32::clamp` so that the Cortex-M4F build is
/// `vcmp` + conditional moves with no panic path (`tools/mcu-check` counts it); for every
/// input, NaN and signed zeros included, it returns what `f32::clamp` would after the NaN
/// test.
#[inline(always)]
pub fn clamp_unit(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x };
    let x = if x > 1.0 { 1.0 } else { x };
    if x < -1.0 {
        -1.0
    } else {
        x
    }
}

/// Distance flown in one decision at `speed_mps`, km: `v * tau / 1000`.
#[inline]
pub fn step_km(speed_mps: f32) -> f32 {
    speed_mps * DECISION_PERIOD_S / 1000.0
}

/// A decoded command for one UAV.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Heading change, rad, in `[-DPSI_MAX, DPSI_MAX]`.
    pub dpsi: f32,
    /// Speed, m/s, in `[SPEED_MIN_MPS, SPEED_MAX_MPS]`.
    pub speed_mps: f32,
}

impl Command {
    /// The command for unit-range components (already sanitised or not).
    pub fn from_unit(turn: f32, speed: f32) -> Command {
        let (turn, speed) = (clamp_unit(turn), clamp_unit(speed));
        let mid = 0.5 * (SPEED_MIN_MPS + SPEED_MAX_MPS);
        let half = 0.5 * (SPEED_MAX_MPS - SPEED_MIN_MPS);
        Command {
            dpsi: turn * DPSI_MAX,
            speed_mps: mid + half * speed,
        }
    }

    /// The unit-range components that decode to this command (inverse of
    /// [`Command::from_unit`], clamped).
    pub fn to_unit(self) -> (f32, f32) {
        let mid = 0.5 * (SPEED_MIN_MPS + SPEED_MAX_MPS);
        let half = 0.5 * (SPEED_MAX_MPS - SPEED_MIN_MPS);
        (
            clamp_unit(self.dpsi / DPSI_MAX),
            clamp_unit((self.speed_mps - mid) / half),
        )
    }
}

/// One UAV's kinematic state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uav {
    /// Position, km.
    pub pos: Vec2,
    /// Heading, radians from +x counter-clockwise, in (-pi, pi].
    pub psi: f32,
    /// Ground speed, m/s.
    pub speed_mps: f32,
}

impl Uav {
    /// Applies one decision (paper eq. 1): turn first, then fly one period at the new heading.
    pub fn advance(&mut self, cmd: Command) {
        self.psi = wrap_angle(self.psi + cmd.dpsi);
        self.speed_mps = cmd.speed_mps;
        self.pos = self.pos + Vec2::from_heading(self.psi) * step_km(cmd.speed_mps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn one_decision_at_full_speed_is_200_m() {
        assert_eq!(step_km(200.0), 0.2);
        assert_eq!(step_km(50.0), 0.05);
        let mut u = Uav {
            pos: Vec2::new(10.0, 20.0),
            psi: 0.0,
            speed_mps: 100.0,
        };
        u.advance(Command {
            dpsi: core::f32::consts::FRAC_PI_2,
            speed_mps: 200.0,
        });
        // Turned first, then flew north.
        assert!((u.pos.x - 10.0).abs() < 1e-6 && (u.pos.y - 20.2).abs() < 1e-5);
        assert_eq!(u.speed_mps, 200.0);
    }

    #[test]
    fn clamp_unit_golden() {
        assert_eq!(clamp_unit(f32::NAN), 0.0);
        assert_eq!(clamp_unit(f32::INFINITY), 1.0);
        assert_eq!(clamp_unit(f32::NEG_INFINITY), -1.0);
        assert_eq!(clamp_unit(-3.0), -1.0);
        assert_eq!(clamp_unit(0.25), 0.25);
        assert_eq!(clamp_unit(-0.0).to_bits(), (-0.0f32).to_bits());
    }

    proptest! {
        /// The branch-free form is the textbook one, bit for bit.
        #[test]
        fn clamp_unit_is_nan_to_zero_then_clamp(bits in any::<u32>()) {
            let x = f32::from_bits(bits);
            let want = if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) };
            prop_assert_eq!(clamp_unit(x).to_bits(), want.to_bits());
        }
    }
}
