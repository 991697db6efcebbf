//! The envelope guard through the computer's bytes-in / bytes-out interface: under
//! `paper` it reads nothing; under `fixed-wing` it asks each vehicle for its roll and
//! airspeed limits by name, says which vehicle cannot fly the envelope and flies it within
//! what it can, and refuses the mission when a vehicle's limits exclude the envelope.

mod common;
use common::{brief, telemetry};
use mission_computer::frame::{encode, Msg, Parser, Received};
use mission_computer::mavlink::dialects::common::{MavParamType, PARAM_VALUE_DATA};
use mission_computer::{Autopilot, Config, MissionComputer, Profile};
use runtime::{Action, Airframe, Observation};

/// Full left bank and top speed for both vehicles, every decision.
fn hard_left(_: &Observation) -> Action {
    Action([1.0, 1.0, 1.0, 1.0])
}

fn fixed_wing(profile: Profile) -> Config {
    Config {
        airframe: Airframe::FIXED_WING,
        profile,
        ..Config::default()
    }
}

/// A frame the computer sent: parsed, and its payload (zero-padded to 64 bytes, the
/// trailing zeros MAVLink 2 cuts restored).
struct Sent {
    r: Received,
    payload: [u8; 64],
}

/// Everything one poll sends, parsed back.
fn poll<B: mission_computer::Brain>(mc: &mut MissionComputer<B>, now: u64) -> Vec<Sent> {
    let mut p = Parser::new();
    let mut out = Vec::new();
    mc.poll(now, |f| {
        let mut payload = [0u8; 64];
        let n = usize::from(f[1]).min(64);
        payload[..n].copy_from_slice(&f[10..10 + n]);
        p.feed(f, |r| out.push(Sent { r, payload }));
    });
    out
}

/// Ticks `from..=to` (50 ms each) of telemetry from both vehicles, flying north-east at
/// (23, 23) and (20, 20) km: what the computer sent, with when.
fn fly<B: mission_computer::Brain>(
    mc: &mut MissionComputer<B>,
    from: u64,
    to: u64,
) -> Vec<(u64, Sent)> {
    let mut out = Vec::new();
    for k in from..=to {
        let now = k * 50_000;
        mc.receive(&telemetry(1, 1, (now / 1000) as u32, 23.0, 23.0), now);
        mc.receive(&telemetry(2, 1, (now / 1000) as u32, 20.0, 20.0), now);
        out.extend(poll(mc, now).into_iter().map(|s| (now, s)));
    }
    out
}

/// A REAL32 of a payload at byte `i`.
fn real(p: &[u8; 64], i: usize) -> f32 {
    f32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]])
}

/// `PARAM_VALUE` of `name` = `value` from vehicle `sys`'s autopilot.
fn param_value(sys: u8, name: &str, value: f32) -> Vec<u8> {
    let mut id = [0u8; 16];
    id[..name.len()].copy_from_slice(name.as_bytes());
    let d = PARAM_VALUE_DATA {
        param_value: value,
        param_count: 7,
        param_index: 0,
        param_id: id.into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    };
    encode(sys, 1, 0, &d).raw_bytes().to_vec()
}

/// The names asked for with PARAM_REQUEST_READ (message 20) in `frames`, with the target.
fn reads(frames: &[Sent]) -> Vec<(u8, String)> {
    frames
        .iter()
        .filter(|s| s.r.message_id == 20)
        .map(|s| {
            // PARAM_REQUEST_READ: param_index (i16), target_system, target_component,
            // param_id[16].
            let p = &s.payload;
            let id: Vec<u8> = p[4..20].iter().copied().take_while(|&b| b != 0).collect();
            assert_eq!(i16::from_le_bytes([p[0], p[1]]), -1, "by name");
            (p[2], String::from_utf8(id).unwrap())
        })
        .collect()
}

fn texts(frames: &[Sent]) -> Vec<String> {
    frames
        .iter()
        .filter_map(|s| match &s.r.msg {
            Msg::Statustext(t) => {
                let b: &[u8] = &t.text[..];
                let n = b.iter().position(|&c| c == 0).unwrap_or(b.len());
                Some(String::from_utf8_lossy(&b[..n]).into_owned())
            }
            _ => None,
        })
        .collect()
}

#[test]
fn paper_reads_nothing() {
    let cfg = Config {
        airframe: Airframe::Paper,
        ..Config::default()
    };
    let mut mc = MissionComputer::new(cfg, brief(), hard_left);
    for k in 0..40u64 {
        assert!(reads(&poll(&mut mc, k * 50_000)).is_empty());
    }
}

#[test]
fn fixed_wing_reads_each_profiles_limits_by_name_and_resends_until_answered() {
    let profile = Profile {
        autopilots: [Autopilot::Px4, Autopilot::ArduPlane],
        ..Profile::default()
    };
    let mut mc = MissionComputer::new(fixed_wing(profile), brief(), hard_left);
    let asked = reads(&poll(&mut mc, 0));
    let want: Vec<(u8, String)> = [
        (1, "FW_R_LIM"),
        (1, "FW_AIRSPD_MIN"),
        (1, "FW_AIRSPD_MAX"),
        (2, "ROLL_LIMIT_DEG"),
        (2, "AIRSPEED_MIN"),
        (2, "AIRSPEED_MAX"),
    ]
    .iter()
    .map(|(s, n)| (*s, n.to_string()))
    .collect();
    assert_eq!(asked, want);
    // The recon answers; a second later only the jammer is asked again.
    for (n, v) in [
        ("FW_R_LIM", 50.0),
        ("FW_AIRSPD_MIN", 50.0),
        ("FW_AIRSPD_MAX", 200.0),
    ] {
        mc.receive(&param_value(1, n, v), 100_000);
    }
    let again: Vec<u8> = reads(&poll(&mut mc, 1_000_000))
        .iter()
        .map(|r| r.0)
        .collect();
    assert_eq!(again, [2, 2, 2]);
    assert_eq!(mc.stats().envelope_unfit, [false, false]);
}

#[test]
fn a_vehicle_with_fw_r_lim_20_is_said_and_flown_within_20_degrees() {
    let mut mc = MissionComputer::new(fixed_wing(Profile::default()), brief(), hard_left);
    poll(&mut mc, 0);
    for (n, v) in [
        ("FW_R_LIM", 20.0),
        ("FW_AIRSPD_MIN", 50.0),
        ("FW_AIRSPD_MAX", 200.0),
    ] {
        mc.receive(&param_value(1, n, v), 50_000);
    }
    for (n, v) in [
        ("FW_R_LIM", 50.0),
        ("FW_AIRSPD_MIN", 50.0),
        ("FW_AIRSPD_MAX", 200.0),
    ] {
        mc.receive(&param_value(2, n, v), 50_000);
    }
    let said = texts(&poll(&mut mc, 100_000));
    assert_eq!(said, ["MC recon limits below envelope: adapted"]);
    assert_eq!(mc.stats().envelope_unfit, [true, false]);
    // Full left bank for 20 decisions from a straight start: the recon's setpoints turn at
    // most g tan(20 deg) / v per second, the jammer's up to g tan(45 deg) / v.
    let mut headings = [Vec::new(), Vec::new()];
    for (now, s) in fly(&mut mc, 2, 400) {
        if s.r.message_id == 84 && now % 1_000_000 == 0 {
            // vx (north) at 16, vy (east) at 20; target_system at 50.
            let p = &s.payload;
            headings[usize::from(p[50]) - 1].push(real(p, 16).atan2(real(p, 20)));
        }
    }
    // The telemetry flies north-east at 124.5 m/s, heading 45 degrees.
    let start = std::f32::consts::FRAC_PI_4;
    let turn = |h: &Vec<f32>| h.iter().map(|x| (x - start).abs()).fold(0.0f32, f32::max);
    let g = runtime::airframe::G_MPS2;
    // The setpoint speed rises toward 200 m/s; its slowest is the track's 124.5 m/s.
    let max20 = g * 20f32.to_radians().tan() / 124.5;
    assert!(!headings[0].is_empty() && turn(&headings[0]) <= max20 * 1.001);
    assert!(turn(&headings[1]) > 1.5 * max20, "the jammer banks further");
    assert_eq!(
        mc.stats().envelope_shaped,
        0,
        "its own setpoints need no shaping"
    );
}

#[test]
fn limits_that_exclude_the_envelope_refuse_the_mission() {
    let mut mc = MissionComputer::new(fixed_wing(Profile::default()), brief(), hard_left);
    poll(&mut mc, 0);
    // A vehicle that flies no slower than 250 m/s cannot fly the envelope's 50..200 m/s.
    for (n, v) in [
        ("FW_R_LIM", 50.0),
        ("FW_AIRSPD_MIN", 250.0),
        ("FW_AIRSPD_MAX", 260.0),
    ] {
        mc.receive(&param_value(2, n, v), 50_000);
    }
    assert_eq!(
        texts(&poll(&mut mc, 100_000)),
        ["MC vehicle limits exclude envelope: loiter"]
    );
    let mut loiter = 0;
    for (_, s) in fly(&mut mc, 3, 60) {
        if s.r.message_id == 84 {
            assert_eq!(real(&s.payload, 16), 0.0, "only the loiter");
            loiter += 1;
        }
    }
    assert!(loiter > 0 && mc.loitering());
    assert_eq!(mc.stats().envelope_unfit, [false, true]);
}
