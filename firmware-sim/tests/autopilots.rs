//! The autopilot profiles at the vehicles' MAVLink boundary: each simulated autopilot acts
//! only on what the real one acts on, answers mode and flight commands as the real one
//! does, reports its modes in HEARTBEAT as the real one encodes them, and both profiles
//! fly the mission.

mod common;

use firmware_sim::brain::{default_model, PolicyBrain};
use firmware_sim::computer::HostComputer;
use firmware_sim::mavlink::dialects::common::{
    MavCmd, MavFrame, MavMessage, MavResult, COMMAND_INT_DATA,
};
use firmware_sim::sim::{self, Attached, Computer, Flight, Model};
use firmware_sim::vehicle::{self, Airframe, Channel, Vehicle};
use firmware_sim::wire::{self, decode_datagram, encode, header, Frame, SetpointFields};
use mission_computer::autopilot::{arduplane, px4};
use mission_computer::command::command_long;
use mission_computer::{Autopilot, Home, Profile};
use runtime::Vec2;
use world::scenario::Scenario;

const MC: (u8, u8) = (1, 191);

fn from(src: (u8, u8), msg: &MavMessage) -> Frame {
    decode_datagram(&encode(header(src.0, src.1, 0), msg))
        .frames
        .remove(0)
}

fn vehicle(a: Autopilot) -> Vehicle {
    let air = Airframe {
        pos: Vec2::new(50.0, 50.0),
        psi: 0.0, // east
        airspeed_mps: 125.0,
        turn_rate: 0.0,
        attitude: None,
        bank_rad: 0.0,
        envelope: None,
        roll: Default::default(),
    };
    Vehicle::flown_by(1, air, 0, a, Home::default())
}

fn long(cmd: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(command_long(cmd, p, 1, 0))
}

fn reposition(lat_e7: i32, lon_e7: i32, change_mode: bool) -> MavMessage {
    MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        param1: -1.0,
        param2: if change_mode { 1.0 } else { 0.0 },
        param3: 0.0,
        param4: 0.0,
        x: lat_e7,
        y: lon_e7,
        z: 5000.0,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        current: 0,
        autocontinue: 0,
    })
}

fn set_mode(mode: f32) -> MavMessage {
    long(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, mode, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// The COMMAND_ACK result `v` answers to `msg` from `src` on `ch` at `now_us`.
fn result(v: &mut Vehicle, src: (u8, u8), msg: &MavMessage, ch: Channel, now_us: u64) -> u8 {
    let out = v
        .request_at(&from(src, msg), ch, now_us)
        .expect("a request");
    let ack = decode_datagram(&out[0]).frames.remove(0);
    assert!(
        matches!(ack.msg, MavMessage::COMMAND_ACK(_)),
        "{:?}",
        ack.msg
    );
    wire::payload(&ack.bytes)[2]
}

/// Today's stream: a position + velocity setpoint 200 m ahead along `heading` (math
/// convention), at 200 m/s, from where `v` is.
fn todays_setpoint(v: &Vehicle, heading: f32, t_ms: u32) -> MavMessage {
    let dir = Vec2::from_heading(heading);
    let p = v.air.pos + dir * 0.2;
    wire::setpoint(SetpointFields {
        time_boot_ms: t_ms,
        target_system: v.sysid,
        pos_ned_m: [p.y * 1000.0, p.x * 1000.0, -5000.0],
        vel_ned_mps: [dir.y * 200.0, dir.x * 200.0, 0.0],
    })
}

/// Flies `v` for `secs` s at 20 Hz, feeding it today's stream toward north.
fn feed_todays_stream(v: &mut Vehicle, t0_us: u64, secs: u64) -> f32 {
    let mut farthest = 0.0f32;
    let start = v.air.pos;
    for k in 0..secs * 20 {
        let now = t0_us + k * 50_000;
        let sp = todays_setpoint(v, std::f32::consts::FRAC_PI_2, (now / 1000) as u32);
        v.handle(&from(MC, &sp), now);
        v.advance(now, now + 50_000, Vec2::new(0.0, 0.0));
        farthest = farthest.max((v.air.pos - start).norm());
    }
    farthest
}

#[test]
fn an_arduplane_fed_todays_setpoint_stream_keeps_loitering_where_a_px4_follows_it() {
    // ArduPlane, put in GUIDED (the mode its setpoints would need): circles where it was.
    let mut ap = vehicle(Autopilot::ArduPlane);
    assert_eq!(result(&mut ap, MC, &set_mode(15.0), Channel::Link, 0), 0);
    let centre = ap.air.pos;
    let far = feed_todays_stream(&mut ap, 0, 60);
    // The tightest circle at 125 m/s and 0.6 rad/s is 219 m; it overshoots capture a
    // little while settling onto it. 60 s of the stream would have flown 12 km north.
    assert!(far < 1.0, "the ArduPlane left its loiter: {far} km");
    assert!((ap.air.pos - centre).norm() < 0.6);
    assert_eq!(
        ap.ignored, 1200,
        "every setpoint dropped, as ArduPlane drops them"
    );
    assert_eq!((ap.accepted, ap.mode), (0, arduplane::GUIDED));

    // PX4 in OFFBOARD with the same stream: follows it north.
    let mut p = vehicle(Autopilot::Px4);
    p.handle(
        &from(MC, &todays_setpoint(&p, std::f32::consts::FRAC_PI_2, 0)),
        0,
    );
    assert_eq!(result(&mut p, MC, &set_mode(6.0), Channel::Link, 0), 0);
    let start = p.air.pos;
    feed_todays_stream(&mut p, 0, 60);
    let moved = p.air.pos - start;
    assert!(
        moved.y > 10.0 && moved.x.abs() < 2.0,
        "PX4 followed: {moved:?}"
    );
}

#[test]
fn px4_enters_offboard_only_once_setpoints_stream() {
    let mut v = vehicle(Autopilot::Px4);
    assert_eq!(v.mode, px4::POSCTL, "starts in Position mode");
    let rejected = MavResult::MAV_RESULT_TEMPORARILY_REJECTED as u8;
    assert_eq!(
        result(&mut v, MC, &set_mode(6.0), Channel::Link, 0),
        rejected
    );
    assert_eq!(v.mode, px4::POSCTL);
    for k in 0..10u64 {
        let sp = todays_setpoint(&v, 0.0, (k * 50) as u32);
        assert!(v.handle(&from(MC, &sp), k * 50_000));
    }
    // From a ground station on the mirror: denied, nothing obeyed.
    let denied = MavResult::MAV_RESULT_DENIED as u8;
    assert_eq!(
        result(&mut v, (255, 190), &set_mode(6.0), Channel::Gcs, 500_000),
        denied
    );
    assert_eq!(
        result(&mut v, MC, &set_mode(6.0), Channel::Link, 500_000),
        0
    );
    assert_eq!(v.mode, px4::OFFBOARD);
    // The stream stops: after COM_OF_LOSS_T (3 s) Position mode, said in STATUSTEXT.
    let said = v.advance(500_000, 3_500_000, Vec2::new(0.0, 0.0));
    assert_eq!(
        (said.len(), v.mode, v.in_failsafe()),
        (1, px4::POSCTL, true)
    );
    // And it is refused again until the stream is back.
    assert_eq!(
        result(&mut v, MC, &set_mode(6.0), Channel::Link, 3_500_000),
        rejected
    );
}

#[test]
fn arduplane_guided_reposition_and_speed_answered_as_arduplane_does() {
    let mut v = vehicle(Autopilot::ArduPlane);
    let home = v.home;
    assert_eq!(v.mode, arduplane::CRUISE);
    let failed = MavResult::MAV_RESULT_FAILED as u8;
    let speed = |s: f32| {
        long(
            MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            [0.0, s, -1.0, 0.0, 0.0, 0.0, 0.0],
        )
    };
    // Not in GUIDED: a speed change fails, a reposition without the change-mode flag fails.
    assert_eq!(result(&mut v, MC, &speed(80.0), Channel::Link, 0), failed);
    let (lat, lon) = home.to_global(53_000.0, 50_000.0); // 3 km north of it
    assert_eq!(
        result(&mut v, MC, &reposition(lat, lon, false), Channel::Link, 0),
        failed
    );
    // Bad latitude: denied.
    let denied = MavResult::MAV_RESULT_DENIED as u8;
    assert_eq!(
        result(
            &mut v,
            MC,
            &reposition(950_000_000, lon, true),
            Channel::Link,
            0
        ),
        denied
    );
    // As COMMAND_LONG: ArduPlane has no COMMAND_LONG handler for it.
    let as_long = long(
        MavCmd::MAV_CMD_DO_REPOSITION,
        [-1.0, 1.0, 0.0, 0.0, -35.0, 149.0, 5000.0],
    );
    let unsupported = MavResult::MAV_RESULT_UNSUPPORTED as u8;
    assert_eq!(result(&mut v, MC, &as_long, Channel::Link, 0), unsupported);
    // GUIDED by DO_SET_MODE, then the reposition and the speed.
    assert_eq!(result(&mut v, MC, &set_mode(15.0), Channel::Link, 0), 0);
    assert_eq!(
        result(&mut v, MC, &reposition(lat, lon, true), Channel::Link, 0),
        0
    );
    assert_eq!(result(&mut v, MC, &speed(80.0), Channel::Link, 0), 0);
    assert_eq!(v.params.cruise_airspeed_mps, 80.0);
    let g = v.guided().unwrap();
    assert!((g.to - Vec2::new(50.0, 53.0)).norm() < 1e-3, "{:?}", g.to);
    // A mode it does not have (17..: QuadPlane) fails.
    assert_eq!(
        result(&mut v, MC, &set_mode(99.0), Channel::Link, 0),
        failed
    );
    // The L1 controller turns it from east to the point's bearing (north) and slows it.
    for k in 0..200u64 {
        v.advance(k * 50_000, (k + 1) * 50_000, Vec2::new(0.0, 0.0));
        assert!(v.air.turn_rate.abs() <= 0.6 + 1e-6);
    }
    let to_point = (g.to - v.air.pos).heading();
    let err = runtime::geometry::wrap_angle(v.air.psi - to_point).abs();
    assert!(err < 0.1, "heading {} vs bearing {to_point}", v.air.psi);
    assert!((v.air.airspeed_mps - 80.0).abs() < 1.0);
}

#[test]
fn heartbeats_carry_each_autopilots_own_mode_encoding() {
    // Golden values by hand: PX4 custom_mode = main << 16 | sub << 24, OFFBOARD main 6;
    // ArduPlane custom_mode = Mode::Number, GUIDED 15.
    let hb = |a, mode| match vehicle::heartbeat(a, mode, false) {
        MavMessage::HEARTBEAT(h) => (
            h.autopilot as u8,
            h.mavtype as u8,
            h.custom_mode,
            h.base_mode.bits(),
        ),
        _ => unreachable!(),
    };
    assert_eq!(hb(Autopilot::Px4, px4::OFFBOARD).0, 12, "MAV_AUTOPILOT_PX4");
    assert_eq!(
        hb(Autopilot::Px4, px4::OFFBOARD).1,
        1,
        "MAV_TYPE_FIXED_WING"
    );
    assert_eq!(hb(Autopilot::Px4, px4::OFFBOARD).2, 393_216);
    assert_eq!(hb(Autopilot::Px4, px4::POSCTL).2, 196_608);
    assert_eq!(hb(Autopilot::Px4, px4::HOLD).2, 50_593_792); // 4 << 16 | 3 << 24
    assert_eq!(
        hb(Autopilot::ArduPlane, arduplane::GUIDED).0,
        3,
        "ARDUPILOTMEGA"
    );
    assert_eq!(hb(Autopilot::ArduPlane, arduplane::GUIDED).2, 15);
    for (a, m) in [(Autopilot::Px4, px4::OFFBOARD), (Autopilot::ArduPlane, 15)] {
        let bits = hb(a, m).3;
        assert_eq!(bits & 0x81, 0x81, "CUSTOM_MODE_ENABLED and SAFETY_ARMED");
    }
}

#[test]
fn pymavlink_names_the_modes() {
    if !common::has_pymavlink() {
        eprintln!("skipped: pymavlink not installed");
        return;
    }
    let mut hex = Vec::new();
    for (a, m) in [
        (Autopilot::Px4, px4::POSCTL),
        (Autopilot::Px4, px4::OFFBOARD),
        (Autopilot::Px4, px4::HOLD),
        (Autopilot::ArduPlane, arduplane::CRUISE),
        (Autopilot::ArduPlane, arduplane::GUIDED),
        (Autopilot::ArduPlane, arduplane::LOITER),
    ] {
        let b = encode(header(1, 1, 0), &vehicle::heartbeat(a, m, false));
        hex.push(b.iter().map(|x| format!("{x:02x}")).collect::<String>());
    }
    let script = r#"
import sys
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav
m = mav.MAVLink(None)
for h in sys.argv[1:]:
    msg = m.parse_char(bytes.fromhex(h))
    print(mavutil.mode_string_v10(msg))
"#;
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(&hex)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let names: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect();
    assert_eq!(
        names,
        ["POSCTL", "OFFBOARD", "LOITER", "CRUISE", "GUIDED", "LOITER"]
    );
}

/// Paper-3 flown by the embedded policy, the vehicles flown by `profile`'s autopilots.
fn paper_3(profile: Profile) -> Flight {
    let model = Model::Blob(default_model().expect("embedded policy").into());
    Flight {
        profile,
        ..Flight::new(Scenario::resolve("paper-3").unwrap(), Computer::Host(model))
    }
}

fn fly(profile: Profile) -> firmware_sim::sim::Debrief {
    sim::fly(&paper_3(profile), Attached::default()).expect("run")
}

#[test]
fn both_profiles_fly_paper_3_to_success() {
    let p = fly(Profile::both(Autopilot::Px4));
    let a = fly(Profile::both(Autopilot::ArduPlane));
    for r in [&p, &a] {
        assert_eq!(r.report.outcome, "success", "{:?}", r.report);
        assert_eq!(r.computer.commands_refused, 0);
        assert_eq!(r.computer.command_timeouts, 0);
    }
    // PX4: the stream, and one DO_SET_MODE per vehicle, accepted.
    assert_eq!(p.computer.commands_sent, 2);
    assert_eq!(p.computer.commands_accepted, 2);
    assert!(p.report.setpoints_sent > 15_000);
    // ArduPlane: no stream; one DO_SET_MODE GUIDED per vehicle at the start, then per
    // decision a reposition and a speed per vehicle, every one accepted.
    let decisions = a.computer.decisions;
    assert_eq!(a.report.setpoints_sent, 0);
    // All but the last decision's four, sent as the mission ended (the vehicles fall
    // silent at the outcome).
    assert_eq!(a.computer.commands_accepted + 4, a.computer.commands_sent);
    assert!(
        a.computer.commands_sent >= 4 * decisions,
        "{}",
        a.computer.commands_sent
    );
    assert!(a.computer.commands_sent <= 4 * decisions + 2);
}

#[test]
fn mixed_profiles_fly_together() {
    let r = fly(Profile {
        autopilots: [Autopilot::ArduPlane, Autopilot::Px4],
        home: Home::from_deg(47.397742, 8.545594).unwrap(), // PX4 SITL's Zurich default
    });
    assert_eq!(r.report.outcome, "success", "{:?}", r.report);
}

#[test]
fn a_computer_whose_profile_is_not_the_vehicles_autopilot_says_so() {
    // The computer speaks PX4, the vehicles are ArduPlanes: they drop its stream, and it
    // sees MAV_AUTOPILOT_ARDUPILOTMEGA in their heartbeats.
    let vehicles = paper_3(Profile::both(Autopilot::ArduPlane));
    let computer = Flight {
        profile: Profile::both(Autopilot::Px4),
        ..vehicles.clone()
    };
    let brain = PolicyBrain::from_bytes(default_model().expect("embedded policy")).unwrap();
    let brief = vehicles.briefing().unwrap();
    let mut mc = HostComputer::new(computer.computer_config(0), brief, brain);
    let attached = Attached {
        companion: Some(&mut mc),
        ..Attached::default()
    };
    let r = sim::fly(&vehicles, attached).expect("run");
    assert!(r.report.autopilot_mismatches > 0);
    assert!(
        r.report.setpoints_ignored > 0,
        "the ArduPlanes dropped the stream"
    );
    let said = frames_text(r.tlog.bytes(), "MC vehicle autopilot is not");
    assert_eq!(said, 2, "once per vehicle");
}

fn frames_text(tlog: &[u8], prefix: &str) -> usize {
    firmware_sim::tlog::parse(tlog)
        .unwrap()
        .into_iter()
        .flat_map(|(_, p)| decode_datagram(p).frames)
        .filter(|f| match &f.msg {
            MavMessage::STATUSTEXT(t) => wire::statustext_str(t).starts_with(prefix),
            _ => false,
        })
        .count()
}
