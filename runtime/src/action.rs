//! From the policy's four numbers to commands ([`crate::kinematics`] flies them) and
//! autopilot setpoints.
//!
//! The action is `(dpsi_recon, v_recon, dpsi_jammer, v_jammer)`, each in `[-1, 1]`, mapped
//! linearly onto a heading change in `[-pi/4, pi/4]` and a speed in `[50, 200]` m/s
//! (docs/spec.md section 2). Values outside `[-1, 1]` are clamped and non-finite values read as
//! 0 (straight ahead at 125 m/s): an action is never trusted.

use crate::geometry::{wrap_angle, Vec2};
use crate::kinematics::{clamp_unit, Uav, ALTITUDE_KM};
use core::f32::consts::FRAC_PI_2;

// The command envelope lives in `kinematics` (the mission rules need it too); re-exported
// here so that `runtime::action::{Command, DPSI_MAX, ..}` keep naming it.
pub use crate::kinematics::{Command, DPSI_MAX, SPEED_MAX_MPS, SPEED_MIN_MPS};

/// Number of action components.
pub const ACTION_DIM: usize = 4;

/// The policy's output: `(dpsi_recon, v_recon, dpsi_jammer, v_jammer)` in `[-1, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Action(pub [f32; ACTION_DIM]);

impl Action {
    /// The same action with every component sanitised (see [`clamp_unit`]).
    pub fn sanitized(self) -> Action {
        Action(self.0.map(clamp_unit))
    }

    /// Decodes into `(recon, jammer)` commands.
    pub fn decode(self) -> (Command, Command) {
        let a = self.sanitized().0;
        (
            Command::from_unit(a[0], a[1]),
            Command::from_unit(a[2], a[3]),
        )
    }
}

/// A position + velocity setpoint in MAVLink local NED (metres, m/s, origin at the map's
/// south-west corner): where the vehicle should be at the next decision and how fast it
/// should be moving there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// North, m.
    pub north_m: f32,
    /// East, m.
    pub east_m: f32,
    /// Down, m (negative: above the origin).
    pub down_m: f32,
    /// North velocity, m/s.
    pub vn_mps: f32,
    /// East velocity, m/s.
    pub ve_mps: f32,
    /// Down velocity, m/s (0: the altitude is held).
    pub vd_mps: f32,
    /// Yaw in NED (clockwise from north), rad, for reference: the setpoint type mask
    /// tells the autopilot to ignore it.
    pub yaw_ned: f32,
}

impl Setpoint {
    /// The setpoint that asks `uav` to fly `cmd` for one decision period.
    pub fn for_command(uav: &Uav, cmd: Command) -> Setpoint {
        let mut next = *uav;
        next.advance(cmd);
        Setpoint::reaching(&next, cmd.speed_mps)
    }

    /// The setpoint at `next` (where the vehicle should be at the next decision), moving
    /// along its heading at `speed_mps`.
    pub fn reaching(next: &Uav, speed_mps: f32) -> Setpoint {
        let dir = Vec2::from_heading(next.psi);
        Setpoint {
            north_m: next.pos.y * 1000.0,
            east_m: next.pos.x * 1000.0,
            down_m: -ALTITUDE_KM * 1000.0,
            vn_mps: speed_mps * dir.y,
            ve_mps: speed_mps * dir.x,
            vd_mps: 0.0,
            yaw_ned: wrap_angle(FRAC_PI_2 - next.psi),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::FRAC_PI_4;
    use proptest::prelude::*;

    #[test]
    fn decoding_maps_the_unit_box_onto_the_envelope() {
        let (r, j) = Action([1.0, -1.0, -1.0, 1.0]).decode();
        assert_eq!(
            r,
            Command {
                dpsi: FRAC_PI_4,
                speed_mps: 50.0
            }
        );
        assert_eq!(
            j,
            Command {
                dpsi: -FRAC_PI_4,
                speed_mps: 200.0
            }
        );
        let (r, _) = Action([0.0, 0.0, 0.0, 0.0]).decode();
        assert_eq!(
            r,
            Command {
                dpsi: 0.0,
                speed_mps: 125.0
            }
        );
    }

    #[test]
    fn out_of_range_and_nan_actions_are_clamped() {
        let (r, j) = Action([7.0, f32::NAN, f32::NEG_INFINITY, f32::INFINITY]).decode();
        assert_eq!(
            r,
            Command {
                dpsi: FRAC_PI_4,
                speed_mps: 125.0
            }
        );
        assert_eq!(
            j,
            Command {
                dpsi: -FRAC_PI_4,
                speed_mps: 200.0
            }
        );
    }

    #[test]
    fn setpoint_is_next_position_in_ned() {
        // Heading north (psi = pi/2) at 200 m/s from (10 km E, 20 km N).
        let u = Uav {
            pos: Vec2::new(10.0, 20.0),
            psi: FRAC_PI_2,
            speed_mps: 200.0,
        };
        let sp = Setpoint::for_command(
            &u,
            Command {
                dpsi: 0.0,
                speed_mps: 200.0,
            },
        );
        assert!((sp.north_m - 20_200.0).abs() < 0.01);
        assert!((sp.east_m - 10_000.0).abs() < 0.01);
        assert_eq!(sp.down_m, -5000.0);
        assert!((sp.vn_mps - 200.0).abs() < 1e-3 && sp.ve_mps.abs() < 1e-3);
        assert!(sp.yaw_ned.abs() < 1e-6);
    }

    proptest! {
        #[test]
        fn any_action_decodes_inside_the_envelope(a in proptest::array::uniform4(proptest::num::f32::ANY)) {
            let (r, j) = Action(a).decode();
            for c in [r, j] {
                prop_assert!(c.dpsi.abs() <= DPSI_MAX);
                prop_assert!(c.speed_mps >= SPEED_MIN_MPS && c.speed_mps <= SPEED_MAX_MPS);
            }
        }

        #[test]
        fn to_unit_inverts_from_unit(t in -1.0f32..1.0, s in -1.0f32..1.0) {
            let (t2, s2) = Command::from_unit(t, s).to_unit();
            prop_assert!((t - t2).abs() < 1e-5 && (s - s2).abs() < 1e-5);
        }
    }
}
