//! The PX4 profile: PX4 fixed-wing in OFFBOARD (`docs/en/flight_modes/offboard.md`), and
//! PX4's `custom_mode` encoding (`src/modules/commander/px4_custom_mode.h`).
//!
//! - Per tick: `SET_POSITION_TARGET_LOCAL_NED` position + velocity at 20 Hz (velocity is
//!   the path tangent: fixed-wing offboard takes no velocity alone).
//! - Per decision: nothing more; the streamed setpoint changes. The safe loiter is the
//!   setpoint at the last reported position with velocity 0.
//! - Mode entry: once the stream has run for [`STREAM_BEFORE_OFFBOARD`] setpoints,
//!   `MAV_CMD_DO_SET_MODE` to OFFBOARD, main mode in param2 and sub mode in param3
//!   (Commander's `VEHICLE_CMD_DO_SET_MODE`); PX4 refuses OFFBOARD without a live stream.
//! - Limits read at start-up under an airframe envelope: `FW_R_LIM` (degrees),
//!   `FW_AIRSPD_MIN`, `FW_AIRSPD_MAX` (m/s).
//! - Expected back: `MAV_AUTOPILOT_PX4`, `COMMAND_ACK` per command. Its failsafe: the
//!   stream lost for `COM_OF_LOSS_T` puts the vehicle in `COM_OBL_RC_ACT` (Position mode by
//!   default) and it does not come back by itself; the computer asks for OFFBOARD again
//!   once it sees another mode in the HEARTBEAT.
//!
//! What it does not do: simulate a PX4 vehicle (firmware-sim's side of the link).

use super::profile::AutopilotProfile;
use crate::command::Cmd;
use crate::envelope::LimitParams;
use crate::home::Home;
use crate::protocol::SetpointFields;
use runtime::Envelope;
use mavlink::dialects::common::MavAutopilot;

/// `PX4_CUSTOM_MAIN_MODE_POSCTL`.
pub const MAIN_POSCTL: u8 = 3;
/// `PX4_CUSTOM_MAIN_MODE_AUTO`.
pub const MAIN_AUTO: u8 = 4;
/// `PX4_CUSTOM_MAIN_MODE_OFFBOARD`.
pub const MAIN_OFFBOARD: u8 = 6;
/// `PX4_CUSTOM_SUB_MODE_AUTO_LOITER` (Hold).
pub const SUB_AUTO_LOITER: u8 = 3;

/// `custom_mode` of a main and sub mode: main mode in bits 16..24, sub mode in bits 24..32.
pub const fn custom_mode(main: u8, sub: u8) -> u32 {
    (main as u32) << 16 | (sub as u32) << 24
}

/// The main and sub mode of a `custom_mode`.
pub const fn split(custom_mode: u32) -> (u8, u8) {
    ((custom_mode >> 16) as u8, (custom_mode >> 24) as u8)
}

/// Position mode: with centred sticks a fixed-wing holds course and altitude (the
/// simulated vehicle's start mode and its offboard-loss fallback, `COM_OBL_RC_ACT` 0).
pub const POSCTL: u32 = custom_mode(MAIN_POSCTL, 0);
/// Hold (AUTO_LOITER): orbit the current position.
pub const HOLD: u32 = custom_mode(MAIN_AUTO, SUB_AUTO_LOITER);
/// Offboard: 6 << 16 = 393216.
pub const OFFBOARD: u32 = custom_mode(MAIN_OFFBOARD, 0);

/// Setpoints streamed before the computer asks for OFFBOARD (0.5 s at 20 Hz; PX4 wants the
/// stream running, at more than 2 Hz, before the switch).
pub const STREAM_BEFORE_OFFBOARD: u32 = 10;

/// The PX4 profile.
pub const PROFILE: AutopilotProfile = AutopilotProfile {
    name: "px4",
    aliases: &[],
    mav_autopilot: MavAutopilot::MAV_AUTOPILOT_PX4 as u8,
    flight_mode: OFFBOARD,
    flight_mode_name: "OFFBOARD",
    setpoints_before_mode: STREAM_BEFORE_OFFBOARD,
    set_mode_params,
    streams_setpoints: true,
    commands_in_envelope: |_, _| true,
    decision_commands,
    limit_params: LimitParams {
        roll_limit_deg: "FW_R_LIM",
        airspeed_min: "FW_AIRSPD_MIN",
        airspeed_max: "FW_AIRSPD_MAX",
    },
};

/// Commander reads the main mode from param2 and the sub mode from param3, as numbers.
fn set_mode_params(custom_mode: u32) -> [f32; 2] {
    let (main, sub) = split(custom_mode);
    [f32::from(main), f32::from(sub)]
}

/// Nothing beyond the stream: the new setpoint goes out with the next tick.
fn decision_commands(_: &SetpointFields, _: &Home, _: Option<&Envelope>, _: &mut dyn FnMut(Cmd)) {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::command::{encode, Ack, Slot, VehicleLink, Wire};
    use mavlink::dialects::common::MavCmd;

    #[test]
    fn custom_modes_are_px4s_encoding() {
        assert_eq!(OFFBOARD, 393_216);
        assert_eq!(POSCTL, 196_608);
        assert_eq!(HOLD, 4 << 16 | 3 << 24);
        assert_eq!(split(HOLD), (4, 3));
        assert_eq!(PROFILE.mav_autopilot, 12);
    }

    #[test]
    fn px4_asks_for_offboard_only_after_the_stream_ran() {
        let mut l = VehicleLink::new();
        l.heard(POSCTL, true);
        l.engage(0, PROFILE.mode_request(l.streamed));
        assert!(!l.is_pending(Slot::Mode), "no stream yet");
        l.streamed = STREAM_BEFORE_OFFBOARD;
        l.engage(0, PROFILE.mode_request(l.streamed));
        let mut sent = 0;
        l.due(0, |c, n| {
            assert_eq!((*c, n), (Cmd::SetMode(PROFILE.set_mode(OFFBOARD)), 0));
            sent += 1;
        });
        assert_eq!(sent, 1);
        assert_eq!(
            l.acked(MavCmd::MAV_CMD_DO_SET_MODE as u16, 0),
            Ack::Accepted
        );
        assert_eq!(l.mode, Some(OFFBOARD));
        assert_eq!(
            l.acked(MavCmd::MAV_CMD_DO_SET_MODE as u16, 0),
            Ack::Unexpected
        );
    }

    #[test]
    fn set_mode_params_are_main_and_sub_mode() {
        let Wire::Long(p) = encode(&Cmd::SetMode(PROFILE.set_mode(OFFBOARD)), 1, 0) else {
            panic!()
        };
        assert_eq!((p.param1, p.param2, p.param3), (1.0, 6.0, 0.0));
        let Wire::Long(p) = encode(&Cmd::SetMode(PROFILE.set_mode(HOLD)), 1, 0) else {
            panic!()
        };
        assert_eq!((p.param2, p.param3), (4.0, 3.0));
    }
}
