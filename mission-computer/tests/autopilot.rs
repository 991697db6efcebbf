//! The autopilot profiles through the computer's bytes-in / bytes-out interface: what it
//! sends a PX4 and an ArduPlane vehicle for the same decision, and its mode entry.

mod common;
use common::{brief, straight, telemetry};
use mission_computer::autopilot::arduplane::REPOSITION_LEAD_M;
use mission_computer::autopilot::{px4, Profile};
use mission_computer::frame::encode;
use mission_computer::mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavModeFlag, MavState, MavType, COMMAND_INT_DATA, COMMAND_LONG_DATA,
    HEARTBEAT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mission_computer::mavlink::{MavlinkVersion, MessageData};
use mission_computer::{Autopilot, Config, MissionComputer};

fn heartbeat(sys: u8, custom_mode: u32) -> Vec<u8> {
    let d = HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    };
    encode(sys, 1, 0, &d).raw_bytes().to_vec()
}

/// COMMAND_ACK (command, result) as a vehicle sends it (extensions truncated).
fn ack(sys: u8, command: MavCmd, result: u8) -> Vec<u8> {
    let d = mission_computer::mavlink::dialects::common::COMMAND_ACK_DATA {
        command,
        result: if result == 0 {
            mission_computer::mavlink::dialects::common::MavResult::MAV_RESULT_ACCEPTED
        } else {
            mission_computer::mavlink::dialects::common::MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        },
    };
    encode(sys, 1, 0, &d).raw_bytes().to_vec()
}

#[derive(Debug, Default)]
struct Sent {
    setpoints: Vec<SET_POSITION_TARGET_LOCAL_NED_DATA>,
    longs: Vec<COMMAND_LONG_DATA>,
    ints: Vec<COMMAND_INT_DATA>,
}

fn poll<B: mission_computer::Brain>(mc: &mut MissionComputer<B>, now: u64) -> Sent {
    let mut s = Sent::default();
    mc.poll(now, |f| {
        let id = u32::from_le_bytes([f[7], f[8], f[9], 0]);
        let p = &f[10..10 + usize::from(f[1])];
        let v2 = MavlinkVersion::V2;
        match id {
            SET_POSITION_TARGET_LOCAL_NED_DATA::ID => s
                .setpoints
                .push(SET_POSITION_TARGET_LOCAL_NED_DATA::deser(v2, p).unwrap()),
            COMMAND_LONG_DATA::ID => s.longs.push(COMMAND_LONG_DATA::deser(v2, p).unwrap()),
            COMMAND_INT_DATA::ID => s.ints.push(COMMAND_INT_DATA::deser(v2, p).unwrap()),
            _ => {}
        }
    });
    s
}

/// A computer for `a`'s vehicles under `paper` (the commands' hand-computed geometry is the
/// decoded action's, with no envelope shaping it).
fn computer(a: Autopilot) -> MissionComputer<fn(&runtime::Observation) -> runtime::Action> {
    let cfg = Config {
        profile: Profile::both(a),
        airframe: runtime::Airframe::Paper,
        ..Config::default()
    };
    MissionComputer::new(cfg, brief(), straight)
}

#[test]
fn arduplane_gets_a_reposition_on_the_commanded_heading_and_a_speed_not_a_stream() {
    let mut mc = computer(Autopilot::ArduPlane);
    mc.receive(&telemetry(1, 1, 0, 30.0, 30.0), 0);
    mc.receive(&telemetry(2, 1, 0, 28.0, 28.0), 0);
    let s = poll(&mut mc, 0);
    assert!(
        s.setpoints.is_empty(),
        "ArduPlane drops setpoints: none sent"
    );
    // One DO_SET_MODE GUIDED and one DO_CHANGE_SPEED per vehicle, one DO_REPOSITION each.
    let modes: Vec<_> = s
        .longs
        .iter()
        .filter(|c| c.command == MavCmd::MAV_CMD_DO_SET_MODE)
        .map(|c| (c.target_system, c.param1, c.param2))
        .collect();
    assert_eq!(modes, [(1, 1.0, 15.0), (2, 1.0, 15.0)]);
    let speeds: Vec<_> = s
        .longs
        .iter()
        .filter(|c| c.command == MavCmd::MAV_CMD_DO_CHANGE_SPEED)
        .map(|c| (c.param1, c.param2))
        .collect();
    assert_eq!(speeds.len(), 2);
    for (kind, v) in speeds {
        // Airspeed; the mid-range action, as the norm of the setpoint velocity.
        assert!(kind == 0.0 && (v - 125.0).abs() < 1e-3, "{kind} {v}");
    }
    assert_eq!(s.ints.len(), 2);
    let home = Profile::both(Autopilot::ArduPlane).home;
    let r = &s.ints[0];
    assert_eq!(
        (r.command, r.target_system, r.param2),
        (MavCmd::MAV_CMD_DO_REPOSITION, 1, 1.0)
    );
    assert_eq!(r.z, 5000.0);
    // Straight on (north-east) from (30, 30) km: 125 m for the decision, then the lead.
    let (n, e) = home.to_local(r.x, r.y);
    let ahead = (125.0 + REPOSITION_LEAD_M) / std::f32::consts::SQRT_2;
    assert!((n - (30_000.0 + ahead)).abs() < 1.0, "north {n}");
    assert!((e - (30_000.0 + ahead)).abs() < 1.0, "east {e}");
    // Between decisions nothing is resent once acknowledged.
    for (sys, c) in [
        (1, MavCmd::MAV_CMD_DO_SET_MODE),
        (1, MavCmd::MAV_CMD_DO_REPOSITION),
    ] {
        mc.receive(&ack(sys, c, 0), 50_000);
    }
    let s = poll(&mut mc, 250_000);
    assert!(
        s.ints.iter().all(|c| c.target_system == 2),
        "only the unanswered ones"
    );
    assert_eq!(mc.stats().commands_accepted, 2);
}

#[test]
fn px4_asks_for_offboard_after_the_stream_ran_and_again_when_it_falls_out() {
    let mut mc = computer(Autopilot::Px4);
    let mut requests = Vec::new();
    for k in 0..10u64 {
        let now = k * 50_000;
        mc.receive(&telemetry(1, 1, (now / 1000) as u32, 30.0, 30.0), now);
        mc.receive(&telemetry(2, 1, (now / 1000) as u32, 28.0, 28.0), now);
        mc.receive(&heartbeat(1, px4::POSCTL), now);
        let s = poll(&mut mc, now);
        assert_eq!(
            s.setpoints.len(),
            2,
            "the stream, from the first decision on"
        );
        requests.extend(
            s.longs
                .iter()
                .map(|c| (k, c.target_system, c.param2, c.param3)),
        );
    }
    // Ten setpoints each by 450 ms: then DO_SET_MODE, main mode 6, sub mode 0.
    assert_eq!(requests, [(9, 1, 6.0, 0.0), (9, 2, 6.0, 0.0)]);
    mc.receive(&ack(1, MavCmd::MAV_CMD_DO_SET_MODE, 0), 500_000);
    mc.receive(&ack(2, MavCmd::MAV_CMD_DO_SET_MODE, 0), 500_000);
    assert_eq!(mc.link(0).unwrap().mode, Some(px4::OFFBOARD));
    // The recon's heartbeat says Position mode (its offboard-loss failsafe): asked again,
    // not before a second after the last request.
    mc.receive(&heartbeat(1, px4::POSCTL), 1_000_000);
    let mut again = Vec::new();
    for k in 10..40u64 {
        let now = k * 50_000;
        mc.receive(&telemetry(1, 1, (now / 1000) as u32, 30.0, 30.0), now);
        mc.receive(&telemetry(2, 1, (now / 1000) as u32, 28.0, 28.0), now);
        let s = poll(&mut mc, now);
        again.extend(
            s.longs
                .iter()
                .filter(|c| c.target_system == 1)
                .map(|c| (now, c.confirmation)),
        );
    }
    // A second after the first request, then unanswered: resent twice, 200 ms apart.
    assert_eq!(again, [(1_450_000, 0), (1_650_000, 1), (1_850_000, 2)]);
    assert_eq!(mc.stats().command_timeouts, 0, "given up only at 2.05 s");
}
