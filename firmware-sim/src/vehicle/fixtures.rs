//! Test fixtures shared by the vehicle's unit tests: a level airframe, a PX4 vehicle, frames
//! from a given sender, the mission computer's setpoint, a PX4 put in OFFBOARD the way the
//! mission computer does it, and ground-station requests and their answers decoded. No
//! assertions about behaviour beyond what a fixture needs to hold.

use super::{Airframe, Channel, Vehicle};
use crate::wire::{self, decode_datagram, encode, header, setpoint, Frame, SetpointFields};
use mavlink::dialects::common::{
    MavCmd, MavMessage, MavParamType, COMMAND_LONG_DATA, PARAM_SET_DATA,
};
use mission_computer::autopilot::px4;
use runtime::Vec2;

/// An airframe at (50, 50) km, heading `psi`, at `v` m/s, not turning.
pub fn level(psi: f32, v: f32) -> Airframe {
    Airframe {
        pos: Vec2::new(50.0, 50.0),
        psi,
        airspeed_mps: v,
        turn_rate: 0.0,
        attitude: None,
        bank_rad: 0.0,
        envelope: None,
        roll: Default::default(),
    }
}

/// A PX4 vehicle of system `sysid`, level at 125 m/s, made at time 0.
pub fn px4_vehicle(sysid: u8) -> Vehicle {
    Vehicle::new(sysid, level(0.0, 125.0), 0)
}

/// `msg` as received from system `sys`, component `comp`.
pub fn frame_from(sys: u8, comp: u8, msg: MavMessage) -> Frame {
    decode_datagram(&encode(header(sys, comp, 0), &msg))
        .frames
        .remove(0)
}

/// `v` in OFFBOARD the way the mission computer gets it there: a setpoint, then
/// DO_SET_MODE on the mission link.
pub fn offboard(v: &mut Vehicle, now_us: u64) {
    assert!(v.handle(&frame_from(1, 191, sp_to(v.sysid)), now_us));
    let mut m = command_long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0);
    if let MavMessage::COMMAND_LONG(d) = &mut m {
        d.param2 = 6.0;
        d.target_system = v.sysid;
    }
    let out = v
        .request_at(&frame_from(1, 191, m), Channel::Link, now_us)
        .unwrap();
    let ack = decode_datagram(&out[0]).frames.remove(0);
    assert_eq!(ack_of(&ack).1, 0, "OFFBOARD accepted");
    assert_eq!(v.mode, px4::OFFBOARD);
}

/// The mission computer's setpoint to `target_system`: 200 m north of (50, 50) km at
/// 200 m/s north.
pub fn sp_to(target_system: u8) -> MavMessage {
    setpoint(SetpointFields {
        time_boot_ms: 0,
        target_system,
        pos_ned_m: [50_000.0, 50_200.0, -5000.0],
        vel_ned_mps: [0.0, 200.0, 0.0],
    })
}

/// What `v` answers to `msg` from a ground station (255/190) on the mirror, decoded.
pub fn ask(v: &mut Vehicle, msg: MavMessage) -> Option<Vec<Frame>> {
    v.request(&frame_from(255, 190, msg), Channel::Gcs)
        .map(|out| out.iter().flat_map(|o| decode_datagram(o).frames).collect())
}

/// PARAM_SET of `name` to `value` on `target_system`.
pub fn param_set(target_system: u8, name: &str, value: f32) -> MavMessage {
    MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: value,
        target_system,
        target_component: 1,
        param_id: name.into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

/// COMMAND_LONG `cmd` to system 1 with `param1` (the other params 0).
pub fn command_long(cmd: MavCmd, param1: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1,
        param2: 0.0,
        param3: 0.0,
        param4: 0.0,
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: cmd,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// (command, result, target system, target component) of a COMMAND_ACK, from its bytes.
pub fn ack_of(f: &Frame) -> (u16, u8, u8, u8) {
    assert!(matches!(f.msg, MavMessage::COMMAND_ACK(_)), "{:?}", f.msg);
    let p = wire::payload(&f.bytes);
    let b = |i: usize| p.get(i).copied().unwrap_or(0);
    (u16::from_le_bytes([b(0), b(1)]), b(2), b(8), b(9))
}
