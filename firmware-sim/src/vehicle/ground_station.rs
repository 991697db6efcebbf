//! The ground-station face: what the vehicle answers when a ground station (or the mission
//! computer) asks, as ArduPlane and PX4 do on connecting: the parameter protocol over
//! [`super::params`] (whose values the dynamics and the failsafe use), `AUTOPILOT_VERSION`
//! on `MAV_CMD_REQUEST_MESSAGE` (148) and `MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`, a
//! `COMMAND_ACK` for every `COMMAND_LONG` / `COMMAND_INT` (`UNSUPPORTED` for the commands it
//! does not act on), `MISSION_COUNT` 0 for `MISSION_REQUEST_LIST` (no mission stored) and a
//! NAK for MAVLink FTP (no file system). The telemetry schedule (`super::streams`) is
//! changed here: `MAV_CMD_SET_MESSAGE_INTERVAL`, `MAV_CMD_GET_MESSAGE_INTERVAL` (answered
//! with `MESSAGE_INTERVAL`), ArduPilot's `REQUEST_DATA_STREAM` (no answer, as ArduPilot),
//! and `MAV_CMD_REQUEST_MESSAGE` sends any report the vehicle streams once.
//!
//! Requests never steer: flight commands ([`FLIGHT_COMMANDS`]) are passed to the vehicle's
//! autopilot only from the mission computer on the mission link, and are `DENIED`
//! otherwise; nothing here reaches the setpoint path. How an autopilot answers a flight
//! command is its own file's (`super::px4`, `super::arduplane`). Each answer goes out on the
//! channel the request came in on, with that channel's own sequence numbers (a real
//! autopilot numbers each link apart), so a ground station on the `--gcs` mirror does not
//! change one byte of the mission link.

use super::autopilot::Command;
use super::params::ParamError;
use super::streams::StreamError;
use super::telemetry::{Channel, Outgoing};
use super::Vehicle;
use crate::wire::{self, Frame, COMPANION_COMPID, COMPANION_SYSID};
use mavlink::dialects::common::{
    MavCmd, MavMessage, MavParamType, MavProtocolCapability, MavResult, MavSeverity,
    AUTOPILOT_VERSION_DATA, FILE_TRANSFER_PROTOCOL_DATA, MESSAGE_INTERVAL_DATA, PARAM_VALUE_DATA,
};
use mavlink::Message;

/// The commands that steer: acted on only from the mission computer on the mission link.
const FLIGHT_COMMANDS: [MavCmd; 5] = [
    MavCmd::MAV_CMD_DO_SET_MODE,
    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
    MavCmd::MAV_CMD_DO_REPOSITION,
    MavCmd::MAV_CMD_DO_CHANGE_SPEED,
    MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
];

/// `AUTOPILOT_VERSION`'s message id, as `MAV_CMD_REQUEST_MESSAGE` names it in param1.
pub const AUTOPILOT_VERSION_ID: u32 = 148;
/// `COMMAND_ACK`'s and `MISSION_COUNT`'s message ids (sent from raw payloads: their
/// extension fields).
const COMMAND_ACK_ID: u32 = 77;
const MISSION_COUNT_ID: u32 = 44;

impl Vehicle {
    fn param_value(&mut self, index: u16, ch: Channel) -> Outgoing {
        let def = self.params.table()[usize::from(index)];
        let msg = MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: self.params.get(index).unwrap_or(f32::NAN),
            param_count: self.params.count(),
            param_index: index,
            param_id: def.name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        self.frame_on(&msg, ch)
    }

    fn autopilot_version(&mut self, ch: Channel) -> Outgoing {
        let v = |s: &str| s.parse::<u32>().unwrap_or(0).min(255);
        let sw = v(env!("CARGO_PKG_VERSION_MAJOR")) << 24
            | v(env!("CARGO_PKG_VERSION_MINOR")) << 16
            | v(env!("CARGO_PKG_VERSION_PATCH")) << 8
            | 255; // FIRMWARE_VERSION_TYPE_OFFICIAL
        let msg = MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
            uid: 0x4657_5349_4d00_0000 | u64::from(self.sysid), // "FWSIM", system id
            flight_sw_version: sw,
            middleware_sw_version: 0,
            os_sw_version: 0,
            board_version: 0,
            vendor_id: 0,
            product_id: 0,
            flight_custom_version: *b"fwsim\0\0\0",
            middleware_custom_version: [0; 8],
            os_custom_version: [0; 8],
        });
        self.frame_on(&msg, ch)
    }

    /// The answer of a vehicle without a file system to a MAVLink FTP request: NAK, with
    /// `FileNotFound` for `OpenFileRO` (so MAVProxy's `@PARAM/param.pck` download fails at
    /// once and it falls back to PARAM_REQUEST_LIST instead of timing out) and
    /// `UnknownCommand` for every other opcode.
    fn ftp_nak(&mut self, req: &[u8; 251], to: (u8, u8), ch: Channel) -> Outgoing {
        const OPEN_FILE_RO: u8 = 4;
        const NAK: u8 = 129;
        const FILE_NOT_FOUND: u8 = 10;
        const UNKNOWN_COMMAND: u8 = 7;
        let seq = u16::from_le_bytes([req[0], req[1]]).wrapping_add(1);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[2] = req[2]; // session
        payload[3] = NAK;
        payload[4] = 1; // size: one error byte
        payload[5] = req[3]; // req_opcode
        payload[12] = if req[3] == OPEN_FILE_RO {
            FILE_NOT_FOUND
        } else {
            UNKNOWN_COMMAND
        };
        let msg = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: to.0,
            target_component: to.1,
            payload,
        });
        self.frame_on(&msg, ch)
    }

    /// COMMAND_ACK with its target (an extension field) set to the sender.
    fn ack(&mut self, cmd: MavCmd, result: MavResult, to: (u8, u8), ch: Channel) -> Outgoing {
        let c = (cmd as u32 as u16).to_le_bytes();
        // command, result, progress, result_param2 (i32), target_system, target_component
        let payload = [c[0], c[1], result as u8, 0, 0, 0, 0, 0, to.0, to.1];
        self.raw_on(COMMAND_ACK_ID, &payload, ch)
    }

    /// Answers command `c` from `to` on `ch`: flight commands through the autopilot (from
    /// the mission computer on the mission link only), the rest here.
    fn command(&mut self, c: &Command, to: (u8, u8), ch: Channel, now_us: u64) -> Vec<Outgoing> {
        let cmd = c.id;
        if FLIGHT_COMMANDS.contains(&cmd) {
            // Obeyed only from the mission computer on the mission link; nothing from the
            // ground-station mirror or another sender steers (docs/spec.md section 9.1).
            let result = if ch == Channel::Link && to == (COMPANION_SYSID, COMPANION_COMPID) {
                self.fly_command(c, now_us)
            } else {
                MavResult::MAV_RESULT_DENIED
            };
            return vec![self.ack(cmd, result, to, ch)];
        }
        match cmd {
            MavCmd::MAV_CMD_REQUEST_MESSAGE if c.params[0] == AUTOPILOT_VERSION_ID as f32 => vec![
                self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED, to, ch),
                self.autopilot_version(ch),
            ],
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = c.params[0] as u32;
                match self.report_message(id, now_us, self.wind) {
                    Some(m) => vec![
                        self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED, to, ch),
                        self.frame_on(&m, ch),
                    ],
                    // A message it cannot send: ArduPilot's answer
                    // (handle_command_request_message).
                    None => vec![self.ack(cmd, MavResult::MAV_RESULT_FAILED, to, ch)],
                }
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let (id, interval) = (c.params[0] as u32, c.params[1] as i64);
                let result = match self.streams.set_interval(id, interval, now_us) {
                    Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
                    Err(StreamError::Mission) => MavResult::MAV_RESULT_DENIED,
                    Err(StreamError::Unknown) => MavResult::MAV_RESULT_UNSUPPORTED,
                };
                vec![self.ack(cmd, result, to, ch)]
            }
            // Superseded by REQUEST_MESSAGE(MESSAGE_INTERVAL), still sent and answered.
            #[allow(deprecated)]
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                let id = c.params[0] as u32;
                match self.streams.interval(id) {
                    Some(interval_us) => {
                        let m = MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                            interval_us,
                            message_id: id as u16,
                        });
                        vec![
                            self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED, to, ch),
                            self.frame_on(&m, ch),
                        ]
                    }
                    None => vec![self.ack(cmd, MavResult::MAV_RESULT_UNSUPPORTED, to, ch)],
                }
            }
            // Superseded by REQUEST_MESSAGE, still sent by MAVProxy and older ground
            // stations, still answered by ArduPlane and PX4.
            #[allow(deprecated)]
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => vec![
                self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED, to, ch),
                self.autopilot_version(ch),
            ],
            _ => vec![self.ack(cmd, MavResult::MAV_RESULT_UNSUPPORTED, to, ch)],
        }
    }

    /// Answers a ground-station request addressed to this vehicle (target system its own or
    /// 0, target component 1 or 0), on `ch`: `None` if `f` is not one (then it is for
    /// [`Vehicle::handle`], or nobody). The answers, possibly none (a parameter it does not
    /// have: no PARAM_VALUE, as ArduPlane and PX4 do), otherwise.
    pub fn request(&mut self, f: &Frame, ch: Channel) -> Option<Vec<Outgoing>> {
        self.request_at(f, ch, self.last_valid_us)
    }

    /// [`Vehicle::request`] at `now_us` (mode changes depend on how fresh the setpoint
    /// stream is).
    // REQUEST_DATA_STREAM: superseded in MAVLink, still ArduPilot's way to set stream rates.
    #[allow(deprecated)]
    pub fn request_at(&mut self, f: &Frame, ch: Channel, now_us: u64) -> Option<Vec<Outgoing>> {
        use MavMessage as M;
        let is_request = matches!(
            f.msg,
            M::PARAM_REQUEST_LIST(_)
                | M::PARAM_REQUEST_READ(_)
                | M::PARAM_SET(_)
                | M::COMMAND_LONG(_)
                | M::COMMAND_INT(_)
                | M::MISSION_REQUEST_LIST(_)
                | M::FILE_TRANSFER_PROTOCOL(_)
                | M::REQUEST_DATA_STREAM(_)
        );
        let ts = f.msg.target_system_id()?;
        let tc = f.msg.target_component_id()?;
        if !is_request
            || !(ts == self.sysid || ts == 0)
            || !(tc == wire::AUTOPILOT_COMPID || tc == 0)
        {
            return None;
        }
        let from = wire::source(&f.header)?;
        let out = match &f.msg {
            M::PARAM_REQUEST_LIST(_) => (0..self.params.count())
                .map(|i| self.param_value(i, ch))
                .collect(),
            M::PARAM_REQUEST_READ(d) => {
                let index = match u16::try_from(d.param_index) {
                    Ok(i) => Some(i).filter(|&i| i < self.params.count()),
                    Err(_) => self.params.index_of(&wire::param_name(&d.param_id[..])),
                };
                index.map(|i| self.param_value(i, ch)).into_iter().collect()
            }
            M::PARAM_SET(d) => {
                let name = wire::param_name(&d.param_id[..]);
                match self.params.set(&name, d.param_value) {
                    Ok(i) => vec![self.param_value(i, ch)],
                    Err(ParamError::Unknown) => {
                        let t = wire::statustext(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("unknown param: {name}"),
                        );
                        vec![self.frame_on(&t, ch)]
                    }
                    Err(e) => {
                        let t = wire::statustext(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("{name}: {e}"),
                        );
                        let i = self.params.index_of(&name).unwrap_or(0);
                        vec![self.frame_on(&t, ch), self.param_value(i, ch)]
                    }
                }
            }
            M::COMMAND_LONG(d) => {
                let c = Command {
                    id: d.command,
                    params: [
                        d.param1, d.param2, d.param3, d.param4, d.param5, d.param6, d.param7,
                    ],
                    int: None,
                };
                self.command(&c, from, ch, now_us)
            }
            M::COMMAND_INT(d) => {
                let c = Command {
                    id: d.command,
                    params: [d.param1, d.param2, d.param3, d.param4, 0.0, 0.0, 0.0],
                    int: Some((d.frame, d.x, d.y, d.z)),
                };
                self.command(&c, from, ch, now_us)
            }
            M::MISSION_REQUEST_LIST(_) => {
                // count 0, target = the sender, mission_type (an extension) echoed.
                let mission_type = wire::payload(&f.bytes).get(2).copied().unwrap_or(0);
                let payload = [0, 0, from.0, from.1, mission_type];
                vec![self.raw_on(MISSION_COUNT_ID, &payload, ch)]
            }
            M::FILE_TRANSFER_PROTOCOL(d) => vec![self.ftp_nak(&d.payload, from, ch)],
            M::REQUEST_DATA_STREAM(d) => {
                let start = d.start_stop != 0;
                self.streams
                    .request_group(d.req_stream_id, d.req_message_rate, start, now_us);
                Vec::new()
            }
            _ => return None,
        };
        // The mission computer's own flight commands and its start-up read of the roll and
        // airspeed limits are the mission, not a ground station's request.
        let cmd = match &f.msg {
            M::COMMAND_LONG(d) => Some(d.command),
            M::COMMAND_INT(d) => Some(d.command),
            _ => None,
        };
        let mission = ch == Channel::Link
            && from == (COMPANION_SYSID, COMPANION_COMPID)
            && (cmd.is_some_and(|c| FLIGHT_COMMANDS.contains(&c))
                || matches!(f.msg, M::PARAM_REQUEST_READ(_)));
        self.answered += u64::from(!mission);
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::fixtures::{
        ack_of, ask, command_long, frame_from, offboard, param_set, px4_vehicle, sp_to,
    };
    use crate::vehicle::px4;
    use crate::wire::{decode_datagram, encode, header};
    use mavlink::dialects::common::{
        MavFrame, COMMAND_INT_DATA, MISSION_REQUEST_LIST_DATA, PARAM_REQUEST_LIST_DATA,
        PARAM_REQUEST_READ_DATA,
    };
    use runtime::Vec2;

    /// PARAM_REQUEST_LIST to `target_system`.
    fn param_list(target_system: u8) -> MavMessage {
        MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system,
            target_component: 1,
        })
    }

    fn read(index: i16, name: &str) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        })
    }

    fn value_of(f: &Frame) -> (String, f32, u16, u16) {
        let MavMessage::PARAM_VALUE(p) = &f.msg else {
            panic!("not a PARAM_VALUE: {:?}", f.msg)
        };
        (
            wire::param_name(&p.param_id[..]),
            p.param_value,
            p.param_index,
            p.param_count,
        )
    }

    #[test]
    fn param_request_list_sends_every_parameter_with_count_and_index() {
        let mut v = px4_vehicle(1);
        let got = ask(&mut v, param_list(1)).unwrap();
        assert_eq!(got.len(), px4::PARAMS.len());
        for (i, f) in got.iter().enumerate() {
            let (name, value, index, count) = value_of(f);
            assert_eq!(name, px4::PARAMS[i].name);
            assert_eq!((index, count), (i as u16, px4::PARAMS.len() as u16));
            assert_eq!(Some(value), v.params.get(i as u16));
            assert_eq!(wire::source(&f.header), Some((1, 1)));
            assert_eq!(f.header.sequence, i as u8, "the mirror's own sequence");
        }
        assert_eq!(v.seq.link, 0, "the mission link's sequence is untouched");
        // For the jammer: not the recon's to answer.
        let mut j = px4_vehicle(2);
        assert!(ask(&mut j, param_list(1)).is_none());
    }

    #[test]
    fn param_request_read_by_name_and_by_index() {
        const N: u16 = crate::vehicle::px4::PARAMS.len() as u16;
        let mut v = px4_vehicle(1);
        let by_name = ask(&mut v, read(-1, "FW_AIRSPD_MAX")).unwrap();
        assert_eq!(value_of(&by_name[0]), ("FW_AIRSPD_MAX".into(), 200.0, 2, N));
        // By index the name is ignored.
        let by_index = ask(&mut v, read(0, "ignored")).unwrap();
        assert_eq!(value_of(&by_index[0]), ("COM_OF_LOSS_T".into(), 3.0, 0, N));
        let (_, deg, _, _) = value_of(&ask(&mut v, read(3, "")).unwrap()[0]);
        assert!((deg - 34.377).abs() < 1e-3, "FW_Y_RMAX in deg/s: {deg}");
        // Unknown name or index: no answer, as the real autopilots do.
        assert!(ask(&mut v, read(-1, "NOPE")).unwrap().is_empty());
        assert!(ask(&mut v, read(N as i16, "")).unwrap().is_empty());
    }

    #[test]
    fn param_set_takes_effect_and_is_range_checked() {
        const N: u16 = crate::vehicle::px4::PARAMS.len() as u16;
        let mut v = px4_vehicle(1);
        // In range: set, echoed, flown.
        let got = ask(&mut v, param_set(1, "FW_AIRSPD_MAX", 150.0)).unwrap();
        assert_eq!(value_of(&got[0]), ("FW_AIRSPD_MAX".into(), 150.0, 2, N));
        offboard(&mut v, 0);
        for k in 0..10u64 {
            assert!(v.handle(&frame_from(1, 191, sp_to(1)), k * 1_000_000));
            v.advance(k * 1_000_000, (k + 1) * 1_000_000, Vec2::new(0.0, 0.0));
        }
        assert!(
            (v.air.airspeed_mps - 150.0).abs() < 0.5,
            "a 200 m/s setpoint flown at FW_AIRSPD_MAX: {}",
            v.air.airspeed_mps
        );
        // Out of range: the current value echoed, a STATUSTEXT says why, nothing changes.
        let got = ask(&mut v, param_set(1, "FW_AIRSPD_MAX", 900.0)).unwrap();
        assert!(matches!(got[0].msg, MavMessage::STATUSTEXT(_)));
        assert_eq!(value_of(&got[1]), ("FW_AIRSPD_MAX".into(), 150.0, 2, N));
        for bad in [f32::NAN, f32::INFINITY] {
            let got = ask(&mut v, param_set(1, "COM_OF_LOSS_T", bad)).unwrap();
            assert_eq!(value_of(&got[1]).1, 3.0);
        }
        // FW_AIRSPD_MIN not below FW_AIRSPD_MAX: refused the same way.
        let got = ask(&mut v, param_set(1, "FW_AIRSPD_MIN", 160.0)).unwrap();
        assert_eq!(value_of(&got[1]), ("FW_AIRSPD_MIN".into(), 50.0, 1, N));
        // Unknown: a STATUSTEXT only.
        let got = ask(&mut v, param_set(1, "NOPE", 1.0)).unwrap();
        assert_eq!(got.len(), 1);
        assert!(matches!(got[0].msg, MavMessage::STATUSTEXT(_)));
        assert_eq!(v.params.max_airspeed_mps, 150.0);
    }

    #[test]
    fn autopilot_version_on_request_message_and_on_the_old_command() {
        let mut v = px4_vehicle(1);
        #[allow(deprecated)]
        let old = MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES;
        for (cmd, p1) in [(MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0), (old, 1.0)] {
            let got = ask(&mut v, command_long(cmd, p1)).unwrap();
            assert_eq!(got.len(), 2);
            assert_eq!(
                ack_of(&got[0]),
                (cmd as u16, 0, 255, 190),
                "ACCEPTED to the sender"
            );
            let MavMessage::AUTOPILOT_VERSION(a) = &got[1].msg else {
                panic!("{:?}", got[1].msg)
            };
            assert!(a
                .capabilities
                .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2));
            assert_eq!(a.uid & 0xff, 1);
        }
        // A message it does not send (ATTITUDE_QUATERNION, 31): FAILED.
        let got = ask(&mut v, command_long(MavCmd::MAV_CMD_REQUEST_MESSAGE, 31.0)).unwrap();
        assert_eq!(ack_of(&got[0]).1, MavResult::MAV_RESULT_FAILED as u8);
    }

    #[test]
    fn every_report_is_sent_once_on_request_message() {
        let mut v = px4_vehicle(1);
        for id in wire::REPORT_IDS {
            let got = ask(
                &mut v,
                command_long(MavCmd::MAV_CMD_REQUEST_MESSAGE, id as f32),
            )
            .unwrap();
            assert_eq!(got.len(), 2, "{id}");
            assert_eq!(ack_of(&got[0]).1, MavResult::MAV_RESULT_ACCEPTED as u8);
            assert_eq!(got[1].msg.message_id(), id);
        }
    }

    #[test]
    fn message_intervals_are_set_read_and_the_mission_streams_kept() {
        let mut v = px4_vehicle(1);
        let set = |v: &mut Vehicle, id: f32, us: f32| {
            let mut c = command_long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, id);
            if let MavMessage::COMMAND_LONG(d) = &mut c {
                d.param2 = us;
            }
            ack_of(&ask(v, c).unwrap()[0]).1
        };
        assert_eq!(
            set(&mut v, 30.0, 500_000.0),
            MavResult::MAV_RESULT_ACCEPTED as u8
        );
        #[allow(deprecated)]
        let got = ask(
            &mut v,
            command_long(MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL, 30.0),
        )
        .unwrap();
        let MavMessage::MESSAGE_INTERVAL(m) = &got[1].msg else {
            panic!("{:?}", got[1].msg)
        };
        assert_eq!((m.message_id, m.interval_us), (30, 500_000));
        assert_eq!(set(&mut v, 32.0, 1e6), MavResult::MAV_RESULT_DENIED as u8);
        assert_eq!(set(&mut v, 0.0, 1e6), MavResult::MAV_RESULT_DENIED as u8);
        assert_eq!(
            set(&mut v, 31.0, 1e6),
            MavResult::MAV_RESULT_UNSUPPORTED as u8
        );
        // 2 Hz ATTITUDE over 2 s of ticks: 4 (from 15 Hz).
        let n: usize = (0..40u64)
            .map(|k| {
                v.report(k * 50_000, Vec2::new(0.0, 0.0))
                    .iter()
                    .filter(|d| decode_datagram(d).frames[0].msg.message_id() == 30)
                    .count()
            })
            .sum();
        assert_eq!(n, 4);
    }

    #[test]
    #[allow(deprecated)]
    fn arduplane_takes_stream_rates_by_group_and_px4_ignores_them() {
        use crate::vehicle::fixtures::level;
        use mavlink::dialects::common::{MavDataStream, REQUEST_DATA_STREAM_DATA};
        use mission_computer::{Autopilot, Home};
        let req = MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
            req_message_rate: 10,
            target_system: 1,
            target_component: 1,
            req_stream_id: MavDataStream::MAV_DATA_STREAM_POSITION,
            start_stop: 1,
        });
        let count = |v: &mut Vehicle| -> usize {
            (0..20u64)
                .map(|k| {
                    v.report(k * 50_000, Vec2::new(0.0, 0.0))
                        .iter()
                        .filter(|d| decode_datagram(d).frames[0].msg.message_id() == 33)
                        .count()
                })
                .sum()
        };
        let mut a = Vehicle::flown_by(
            1,
            level(0.0, 125.0),
            0,
            Autopilot::ArduPlane,
            Home::default(),
        );
        assert_eq!(
            ask(&mut a, req.clone()).map(|f| f.len()),
            Some(0),
            "no answer, as ArduPilot"
        );
        assert_eq!(count(&mut a), 10, "POSITION at 10 Hz");
        let mut p = px4_vehicle(1);
        assert_eq!(ask(&mut p, req).map(|f| f.len()), Some(0));
        assert_eq!(count(&mut p), 5, "PX4 keeps its 5 Hz");
    }

    #[test]
    fn flight_commands_from_the_mirror_are_denied_and_the_rest_unsupported() {
        let mut v = px4_vehicle(1);
        assert!(v.handle(&frame_from(1, 191, sp_to(1)), 0));
        let before = (v.target(), v.params, v.mode);
        for cmd in [
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
        ] {
            let got = ask(&mut v, command_long(cmd, 1.0)).unwrap();
            assert_eq!(got.len(), 1);
            assert_eq!(ack_of(&got[0]), (cmd as u16, 2, 255, 190), "DENIED");
        }
        let got = ask(&mut v, command_long(MavCmd::MAV_CMD_DO_SET_SERVO, 1.0)).unwrap();
        assert_eq!(ack_of(&got[0]).1, MavResult::MAV_RESULT_UNSUPPORTED as u8);
        let int = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: 0.0,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            x: 0,
            y: 0,
            z: 0.0,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            current: 0,
            autocontinue: 0,
        });
        let got = ask(&mut v, int).unwrap();
        assert_eq!(ack_of(&got[0]).1, MavResult::MAV_RESULT_DENIED as u8);
        assert_eq!((v.target(), v.params, v.mode), before);
        // A setpoint is no request: request() leaves it alone (the world counts it).
        assert!(ask(&mut v, sp_to(1)).is_none());
    }

    #[test]
    fn ftp_is_refused_at_once() {
        let mut v = px4_vehicle(1);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&7u16.to_le_bytes());
        payload[2] = 3; // session
        payload[3] = 4; // OpenFileRO
        let req = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload,
        });
        let got = ask(&mut v, req).unwrap();
        let MavMessage::FILE_TRANSFER_PROTOCOL(d) = &got[0].msg else {
            panic!("{:?}", got[0].msg)
        };
        assert_eq!((d.target_system, d.target_component), (255, 190));
        let p = &d.payload;
        assert_eq!(
            (u16::from_le_bytes([p[0], p[1]]), p[2], p[3], p[5], p[12]),
            (8, 3, 129, 4, 10)
        );
    }

    #[test]
    fn mission_request_list_answers_count_zero_echoing_the_type() {
        let mut v = px4_vehicle(2);
        let req = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 2,
            target_component: 1,
        });
        let got = ask(&mut v, req.clone()).unwrap();
        let MavMessage::MISSION_COUNT(c) = &got[0].msg else {
            panic!("{:?}", got[0].msg)
        };
        assert_eq!(
            (c.count, c.target_system, c.target_component),
            (0, 255, 190)
        );
        assert_eq!(wire::payload(&got[0].bytes).get(4).copied().unwrap_or(0), 0);
        // mission_type (an extension byte) = 1, fence: echoed.
        let mut bytes = encode(header(255, 190, 0), &req);
        let mut raw = wire::payload(&bytes).to_vec();
        raw.resize(3, 0);
        raw[2] = 1;
        bytes = wire::encode_payload(header(255, 190, 0), 43, &raw).unwrap();
        let f = decode_datagram(&bytes).frames.remove(0);
        let out = v.request(&f, Channel::Gcs).unwrap();
        let c = decode_datagram(&out[0]).frames.remove(0);
        assert_eq!(wire::payload(&c.bytes), &[0, 0, 255, 190, 1]);
    }
}
