//! The command side of a vehicle link: the MAVLink command protocol (COMMAND_LONG /
//! COMMAND_INT out, COMMAND_ACK back) for the mode entry and arming sequence and for the
//! profiles' per-decision commands.
//!
//! Each vehicle has one slot per kind of command ([`Slot`]); a newer command of a kind
//! replaces an unanswered older one (the newer decision wins). An unanswered command is
//! sent again every [`RETRY_US`] with `confirmation` counting up, as the command protocol
//! says, at most [`TRIES`] times in all; a COMMAND_ACK for its command id ends it, whatever
//! the result. The mode is what the vehicle last said in its HEARTBEAT, or what an
//! accepted DO_SET_MODE made it.
//!
//! What it does not do: know autopilots. Which commands a vehicle gets, which mode it is
//! asked into and how DO_SET_MODE's parameters spell that mode come from its profile
//! ([`crate::autopilot`]).

use crate::protocol::AUTOPILOT_COMPID;
use mavlink::dialects::common::{MavCmd, MavFrame, COMMAND_INT_DATA, COMMAND_LONG_DATA};

/// Resend period of an unanswered command, µs.
pub const RETRY_US: u64 = 200_000;
/// Sends of one command before it is given up (counted in `command_timeouts`).
pub const TRIES: u8 = 3;
/// Least time between two mode requests to one vehicle, µs (a refused request is not
/// hammered; the HEARTBEAT that shows the result comes at 1 Hz).
pub const MODE_REQUEST_US: u64 = 1_000_000;
/// `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`: DO_SET_MODE's param1 when param2 is a custom mode.
pub const CUSTOM_MODE_ENABLED: f32 = 1.0;
/// `MAV_DO_REPOSITION_FLAGS_CHANGE_MODE`: DO_REPOSITION's param2 bit that lets ArduPlane
/// enter GUIDED for it.
pub const REPOSITION_CHANGE_MODE: f32 = 1.0;
/// `MAV_RESULT_ACCEPTED`.
pub const RESULT_ACCEPTED: u8 = 0;

/// A mode as a DO_SET_MODE asks for it: the `custom_mode` the vehicle will report, and the
/// command's param2 and param3 as that vehicle's autopilot reads them (its profile's
/// `set_mode_params`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeChange {
    /// The `custom_mode` asked for.
    pub custom_mode: u32,
    /// DO_SET_MODE's param2 and param3.
    pub params: [f32; 2],
}

/// A command the computer sends a vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cmd {
    /// `MAV_CMD_DO_SET_MODE` (COMMAND_LONG), param1 [`CUSTOM_MODE_ENABLED`].
    SetMode(ModeChange),
    /// `MAV_CMD_COMPONENT_ARM_DISARM` 1 (COMMAND_LONG).
    Arm,
    /// `MAV_CMD_DO_REPOSITION` (COMMAND_INT, `MAV_FRAME_GLOBAL_RELATIVE_ALT`: the `_INT` name is superseded, same meaning).
    Reposition {
        /// Latitude, 1e-7 degree.
        lat_e7: i32,
        /// Longitude, 1e-7 degree.
        lon_e7: i32,
        /// Altitude above home, m.
        alt_m: f32,
        /// Loiter radius once there, m (0: the vehicle's `WP_LOITER_RAD`).
        radius_m: f32,
    },
    /// `MAV_CMD_DO_CHANGE_SPEED`, airspeed in m/s (COMMAND_LONG).
    Speed(f32),
}

/// One slot per kind of command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// DO_SET_MODE.
    Mode = 0,
    /// ARM_DISARM.
    Arm = 1,
    /// DO_REPOSITION.
    Reposition = 2,
    /// DO_CHANGE_SPEED.
    Speed = 3,
}

impl Cmd {
    /// The slot this command occupies.
    pub const fn slot(&self) -> Slot {
        match self {
            Cmd::SetMode(_) => Slot::Mode,
            Cmd::Arm => Slot::Arm,
            Cmd::Reposition { .. } => Slot::Reposition,
            Cmd::Speed(_) => Slot::Speed,
        }
    }

    /// The MAVLink command id.
    pub const fn id(&self) -> MavCmd {
        match self {
            Cmd::SetMode(_) => MavCmd::MAV_CMD_DO_SET_MODE,
            Cmd::Arm => MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            Cmd::Reposition { .. } => MavCmd::MAV_CMD_DO_REPOSITION,
            Cmd::Speed(_) => MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        }
    }
}

/// A command as it goes on the wire.
#[derive(Clone, Debug, PartialEq)]
pub enum Wire {
    /// COMMAND_LONG.
    Long(COMMAND_LONG_DATA),
    /// COMMAND_INT.
    Int(COMMAND_INT_DATA),
}

/// COMMAND_LONG `command` with `params` (param1..param7) to `target_system`'s autopilot,
/// the `confirmation`-th resend.
pub fn command_long(
    command: MavCmd,
    params: [f32; 7],
    target_system: u8,
    confirmation: u8,
) -> COMMAND_LONG_DATA {
    let [param1, param2, param3, param4, param5, param6, param7] = params;
    COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system,
        target_component: AUTOPILOT_COMPID,
        confirmation,
    }
}

/// `cmd` to `target_system`, the `confirmation`-th resend.
pub fn encode(cmd: &Cmd, target_system: u8, confirmation: u8) -> Wire {
    let long = |p: [f32; 7]| Wire::Long(command_long(cmd.id(), p, target_system, confirmation));
    match *cmd {
        Cmd::SetMode(m) => {
            let [p2, p3] = m.params;
            long([CUSTOM_MODE_ENABLED, p2, p3, 0.0, 0.0, 0.0, 0.0])
        }
        Cmd::Arm => long([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        // Airspeed (speed type 0), throttle unchanged (-1).
        Cmd::Speed(v) => long([0.0, v, -1.0, 0.0, 0.0, 0.0, 0.0]),
        Cmd::Reposition {
            lat_e7,
            lon_e7,
            alt_m,
            radius_m,
        } => Wire::Int(COMMAND_INT_DATA {
            param1: -1.0, // ground speed: unchanged (DO_CHANGE_SPEED says it)
            param2: REPOSITION_CHANGE_MODE,
            param3: radius_m,
            param4: 0.0, // ArduPlane: 0 = loiter clockwise
            x: lat_e7,
            y: lon_e7,
            z: alt_m,
            command: cmd.id(),
            target_system,
            target_component: AUTOPILOT_COMPID,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            current: 0,
            autocontinue: 0,
        }),
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Pending {
    cmd: Cmd,
    due_us: u64,
    sent: u8,
}

/// What a [`VehicleLink`] did with a COMMAND_ACK.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ack {
    /// It answered a pending command: accepted.
    Accepted,
    /// It answered a pending command with another result.
    Refused,
    /// No command of that id was pending (a late duplicate): ignored.
    Unexpected,
}

/// The command state of one vehicle (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleLink {
    /// Its `custom_mode`, as last heard (HEARTBEAT or an accepted DO_SET_MODE).
    pub mode: Option<u32>,
    /// Whether its last HEARTBEAT said armed.
    pub armed: bool,
    /// Setpoints streamed to it so far.
    pub streamed: u32,
    next_request_us: u64,
    pending: [Option<Pending>; 4],
}

impl VehicleLink {
    /// A link to a vehicle, nothing heard yet.
    pub const fn new() -> VehicleLink {
        VehicleLink {
            mode: None,
            armed: true,
            streamed: 0,
            next_request_us: 0,
            pending: [None; 4],
        }
    }

    /// Queues `cmd` to go out with the next poll, replacing an older one of its kind.
    pub fn queue(&mut self, cmd: Cmd, now_us: u64) {
        self.pending[cmd.slot() as usize] = Some(Pending {
            cmd,
            due_us: now_us,
            sent: 0,
        });
    }

    /// Whether a command of this kind is waiting for its answer.
    pub fn is_pending(&self, slot: Slot) -> bool {
        self.pending[slot as usize].is_some()
    }

    /// A HEARTBEAT from the vehicle.
    pub fn heard(&mut self, custom_mode: u32, armed: bool) {
        self.mode = Some(custom_mode);
        self.armed = armed;
    }

    /// The mode entry and arming sequence, at `now_us`, once the computer commands the
    /// vehicle: arm if it says disarmed, then ask for `want` (the profile's mode; `None`
    /// while its mode entry waits, PX4's for the setpoint stream) when it is in another
    /// one, at most once per [`MODE_REQUEST_US`].
    pub fn engage(&mut self, now_us: u64, want: Option<ModeChange>) {
        if now_us < self.next_request_us {
            return;
        }
        if !self.armed && !self.is_pending(Slot::Arm) {
            self.queue(Cmd::Arm, now_us);
            self.next_request_us = now_us + MODE_REQUEST_US;
        } else if let Some(m) = want {
            if self.mode != Some(m.custom_mode) && !self.is_pending(Slot::Mode) {
                self.queue(Cmd::SetMode(m), now_us);
                self.next_request_us = now_us + MODE_REQUEST_US;
            }
        }
    }

    /// A COMMAND_ACK from the vehicle for `command` with `result`.
    pub fn acked(&mut self, command: u16, result: u8) -> Ack {
        let hit = self
            .pending
            .iter_mut()
            .find(|p| p.is_some_and(|p| p.sent > 0 && p.cmd.id() as u16 == command));
        let Some(slot) = hit else {
            return Ack::Unexpected;
        };
        let Some(p) = slot.take() else {
            return Ack::Unexpected;
        };
        if result != RESULT_ACCEPTED {
            return Ack::Refused;
        }
        match p.cmd {
            Cmd::SetMode(m) => self.mode = Some(m.custom_mode),
            Cmd::Arm => self.armed = true,
            _ => {}
        }
        Ack::Accepted
    }

    /// The commands due at `now_us`, handed to `out` with their resend count; returns how
    /// many were given up unanswered.
    pub fn due(&mut self, now_us: u64, mut out: impl FnMut(&Cmd, u8)) -> u64 {
        let mut given_up = 0;
        for slot in self.pending.iter_mut() {
            let Some(p) = slot else { continue };
            if now_us < p.due_us {
                continue;
            }
            if p.sent >= TRIES {
                *slot = None;
                given_up += 1;
                continue;
            }
            out(&p.cmd, p.sent);
            p.sent += 1;
            p.due_us = now_us + RETRY_US;
        }
        given_up
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unanswered_command_is_resent_then_given_up() {
        let mut l = VehicleLink::new();
        l.queue(Cmd::Speed(80.0), 0);
        let mut confirmations = Vec::new();
        let mut given_up = 0;
        // Sends at 0, 200 and 400 ms; given up at 600 ms.
        for k in 0..20u64 {
            given_up += l.due(k * 50_000, |_, n| confirmations.push(n));
        }
        assert_eq!(confirmations, [0, 1, 2]);
        assert_eq!(given_up, 1);
        assert!(!l.is_pending(Slot::Speed));
    }

    #[test]
    fn a_disarmed_vehicle_is_armed_before_its_mode_is_asked_for() {
        let want = ModeChange {
            custom_mode: 15,
            params: [15.0, 0.0],
        };
        let mut l = VehicleLink::new();
        l.heard(7, false);
        l.engage(0, Some(want));
        assert!(l.is_pending(Slot::Arm) && !l.is_pending(Slot::Mode));
        assert_eq!(
            l.acked(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM as u16, 0),
            Ack::Unexpected,
            "not sent yet"
        );
        l.due(0, |_, _| {});
        assert_eq!(
            l.acked(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM as u16, 0),
            Ack::Accepted
        );
        l.engage(500_000, Some(want));
        assert!(!l.is_pending(Slot::Mode), "at most one request a second");
        l.engage(MODE_REQUEST_US, None);
        assert!(!l.is_pending(Slot::Mode), "the profile's mode entry waits");
        l.engage(MODE_REQUEST_US, Some(want));
        let mut sent = Vec::new();
        l.due(MODE_REQUEST_US, |c, _| sent.push(*c));
        assert_eq!(sent, [Cmd::SetMode(want)]);
        let Wire::Long(p) = encode(&sent[0], 2, 1) else {
            panic!()
        };
        assert_eq!(
            (
                p.param1,
                p.param2,
                p.param3,
                p.target_system,
                p.confirmation
            ),
            (CUSTOM_MODE_ENABLED, 15.0, 0.0, 2, 1)
        );
    }
}
