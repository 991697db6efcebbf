//! The ArduPlane profile: ArduPlane in GUIDED (`ArduPlane/GCS_Mavlink.cpp`), and
//! ArduPlane's `custom_mode` numbers (`ArduPlane/mode.h`, `Mode::Number`).
//!
//! - Per tick: nothing. ArduPlane ignores horizontal `SET_POSITION_TARGET_*`.
//! - Per decision: `MAV_CMD_DO_REPOSITION` as `COMMAND_INT` to [`guided_point`] (a point
//!   [`REPOSITION_LEAD_M`] ahead along the commanded heading, latitude/longitude from the
//!   [`Home`] of the map origin, the change-mode flag set) and `MAV_CMD_DO_CHANGE_SPEED`
//!   (airspeed). The safe loiter is a reposition to the last reported position (radius
//!   `WP_LOITER_RAD`) at the minimum speed. Without commands ArduPlane keeps flying to the
//!   last point and loiters there.
//! - Mode entry: `MAV_CMD_DO_SET_MODE` GUIDED at once, the mode number in param2.
//! - Limits read at start-up under an airframe envelope (ArduPlane 4.5 names; before 4.5
//!   `LIM_ROLL_CD` in centidegrees and `ARSPD_FBW_MIN` / `ARSPD_FBW_MAX`):
//!   `ROLL_LIMIT_DEG`, `AIRSPEED_MIN`, `AIRSPEED_MAX`.
//! - Expected back: `MAV_AUTOPILOT_ARDUPILOTMEGA`, `COMMAND_ACK` per command. ArduPlane
//!   has no stream-loss failsafe in GUIDED (it flies on to the last point and circles).
//!
//! What it does not do: simulate an ArduPlane (firmware-sim's side of the link).

use super::profile::AutopilotProfile;
use crate::command::Cmd;
use crate::envelope::LimitParams;
use crate::home::Home;
use crate::protocol::{setpoint_in_envelope, SetpointFields};
use mavlink::dialects::common::MavAutopilot;
use runtime::action::SPEED_MIN_MPS;
use runtime::Envelope;
use runtime::mission::ALTITUDE_KM;

/// MANUAL.
pub const MANUAL: u32 = 0;
/// CIRCLE.
pub const CIRCLE: u32 = 1;
/// CRUISE: holds course, altitude and `AIRSPEED_CRUISE` (the simulated start mode).
pub const CRUISE: u32 = 7;
/// AUTO.
pub const AUTO: u32 = 10;
/// RTL.
pub const RTL: u32 = 11;
/// LOITER: orbit the current position at `WP_LOITER_RAD`.
pub const LOITER: u32 = 12;
/// GUIDED: fly to the guided point and loiter there.
pub const GUIDED: u32 = 15;
/// The highest fixed-wing mode number of `Mode::Number` this project knows (THERMAL);
/// 17..=25 are QuadPlane modes.
pub const HIGHEST: u32 = 24;

/// How far ahead along the commanded heading the reposition point lies, m.
///
/// ArduPlane's L1 controller tracks the line from where the command arrived to the point
/// (`set_guided_WP` makes the current location the previous waypoint), so a point on the
/// new heading makes it fly that heading. It must stay farther than the L1 distance
/// (about 0.75 * period * speed / pi: 0.8 km at 200 m/s with a 17 s period) and than one
/// decision's flight (at most 200 m), so the vehicle never reaches it between decisions
/// and starts to loiter. 3 km is both with margin; after a lost link the vehicle flies at
/// most 3 km on before it circles.
pub const REPOSITION_LEAD_M: f32 = 3_000.0;

/// The ArduPlane profile.
pub const PROFILE: AutopilotProfile = AutopilotProfile {
    name: "ardupilot",
    aliases: &["arduplane"],
    mav_autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA as u8,
    flight_mode: GUIDED,
    flight_mode_name: "GUIDED",
    setpoints_before_mode: 0,
    set_mode_params,
    streams_setpoints: false,
    commands_in_envelope,
    decision_commands,
    limit_params: LimitParams {
        roll_limit_deg: "ROLL_LIMIT_DEG",
        airspeed_min: "AIRSPEED_MIN",
        airspeed_max: "AIRSPEED_MAX",
    },
};

/// ArduPlane reads param2 as the mode number.
fn set_mode_params(custom_mode: u32) -> [f32; 2] {
    [custom_mode as f32, 0.0]
}

/// Whether the guided point lies in the envelope.
fn commands_in_envelope(f: &SetpointFields, envelope: Option<&Envelope>) -> bool {
    setpoint_in_envelope(&guided_point(f, envelope))
}

/// A reposition to the guided point and the setpoint's speed (the minimum for a loiter),
/// if the guided point lies in the envelope.
fn decision_commands(
    f: &SetpointFields,
    home: &Home,
    envelope: Option<&Envelope>,
    queue: &mut dyn FnMut(Cmd),
) {
    let p = guided_point(f, envelope);
    if !setpoint_in_envelope(&p) {
        return;
    }
    let (lat_e7, lon_e7) = home.to_global(p.pos_ned_m[0], p.pos_ned_m[1]);
    let [vn, ve, _] = f.vel_ned_mps;
    let speed = libm::sqrtf(vn * vn + ve * ve);
    // Radius 0: the vehicle's WP_LOITER_RAD once it is there.
    queue(Cmd::Reposition {
        lat_e7,
        lon_e7,
        alt_m: ALTITUDE_KM * 1000.0,
        radius_m: 0.0,
    });
    queue(Cmd::Speed(if speed > 0.0 { speed } else { SPEED_MIN_MPS }));
}

/// Where a vehicle is sent for setpoint `f`: [`reposition_lead_m`] beyond the setpoint
/// position along its velocity (the commanded heading), or the setpoint position itself
/// for a loiter (velocity zero). Same velocity, so the envelope check applies to it as to
/// the setpoint.
pub fn guided_point(f: &SetpointFields, envelope: Option<&Envelope>) -> SetpointFields {
    let [vn, ve, _] = f.vel_ned_mps;
    let speed = libm::sqrtf(vn * vn + ve * ve);
    let lead = reposition_lead_m(envelope);
    let mut p = *f;
    if speed > 0.0 {
        p.pos_ned_m[0] += vn / speed * lead;
        p.pos_ned_m[1] += ve / speed * lead;
    }
    p
}

/// How far ahead the guided point lies, m: [`REPOSITION_LEAD_M`] under `paper`; under an
/// airframe envelope that plus twice the full-bank turn radius at the envelope's top speed
/// (11.2 km for `fixed-wing`: 3 + 2 * 4.08). L1 circles a point closer than its loiter
/// radius plus the L1 distance, and a bank-limited ArduPlane's loiter radius is at least
/// its full-bank radius (4.1 km at 200 m/s), so a 3 km point would be circled, not flown
/// toward.
pub fn reposition_lead_m(envelope: Option<&Envelope>) -> f32 {
    match envelope {
        None => REPOSITION_LEAD_M,
        Some(e) => REPOSITION_LEAD_M + 2.0 * e.min_turn_radius_m(e.speed_max_mps),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::command::{encode, Wire};

    fn setpoint(north_m: f32, vel: [f32; 2]) -> SetpointFields {
        SetpointFields {
            time_boot_ms: 0,
            target_system: 2,
            pos_ned_m: [north_m, 50_000.0, -5_000.0],
            vel_ned_mps: [vel[0], vel[1], 0.0],
        }
    }

    #[test]
    fn guided_is_mode_fifteen_in_param2() {
        assert_eq!(PROFILE.flight_mode, 15);
        assert_eq!(PROFILE.mav_autopilot, 3);
        let Wire::Long(a) = encode(&Cmd::SetMode(PROFILE.set_mode(15)), 2, 1) else {
            panic!()
        };
        assert_eq!(
            (a.param2, a.param3, a.target_system, a.confirmation),
            (15.0, 0.0, 2, 1)
        );
    }

    fn commands(f: &SetpointFields) -> Vec<Cmd> {
        let mut c = Vec::new();
        decision_commands(f, &Home::default(), None, &mut |cmd| c.push(cmd));
        c
    }

    #[test]
    fn a_decision_is_a_reposition_ahead_and_a_speed_a_loiter_the_point_at_minimum_speed() {
        let home = Home::default();
        let c = commands(&setpoint(40_000.0, [100.0, 0.0]));
        let Cmd::Reposition { lat_e7, alt_m, .. } = c[0] else {
            panic!("{c:?}")
        };
        let (north, _) = home.to_local(lat_e7, home.lon_e7);
        assert!((north - 43_000.0).abs() < 0.05, "{north}");
        assert_eq!(alt_m, 5_000.0);
        assert_eq!(c[1..], [Cmd::Speed(100.0)]);
        let c = commands(&setpoint(40_000.0, [0.0, 0.0]));
        let Cmd::Reposition { lat_e7, .. } = c[0] else {
            panic!("{c:?}")
        };
        assert!((home.to_local(lat_e7, home.lon_e7).0 - 40_000.0).abs() < 0.05);
        assert_eq!(c[1..], [Cmd::Speed(SPEED_MIN_MPS)]);
    }

    #[test]
    fn a_guided_point_outside_the_envelope_refuses_the_setpoint() {
        // 19 km past the north edge is inside the 20 km margin; 3 km further is not.
        let edge = 100_000.0 + 19_000.0;
        assert!(setpoint_in_envelope(&setpoint(edge, [100.0, 0.0])));
        assert!(!commands_in_envelope(&setpoint(edge, [100.0, 0.0]), None));
        assert!(commands(&setpoint(edge, [100.0, 0.0])).is_empty());
        assert!(commands_in_envelope(&setpoint(edge, [-100.0, 0.0]), None));
        assert_eq!(commands(&setpoint(edge, [-100.0, 0.0])).len(), 2);
    }
}
