//! The mission computer through its public, bytes-in / bytes-out interface: what it sends,
//! and what it does with hostile input (garbage, cut frames, strangers, random bytes):
//! counted and ignored, never a panic.

mod common;
use common::{brief, straight, telemetry};
use mission_computer::frame::{encode, Msg, Parser, Received};
use mission_computer::mavlink::dialects::common::{
    MavSeverity, SET_POSITION_TARGET_LOCAL_NED_DATA, STATUSTEXT_DATA,
};
use mission_computer::mavlink::{MavlinkVersion, MessageData};
use mission_computer::{setpoint_in_envelope, Briefing, Config, MissionComputer, SetpointFields};
use proptest::prelude::*;
use runtime::{Action, Observation, Vec2};

/// Everything one poll sends, parsed back.
fn poll<B: mission_computer::Brain>(mc: &mut MissionComputer<B>, now: u64) -> Vec<Received> {
    let mut p = Parser::new();
    let mut out = Vec::new();
    mc.poll(now, |f| p.feed(f, |r| out.push(r)));
    assert_eq!(
        p.stats().skipped_bytes,
        0,
        "the computer sends only whole frames"
    );
    out
}

/// The setpoint in a frame the computer sent, if it is one.
fn setpoint_data(f: &[u8]) -> Option<SET_POSITION_TARGET_LOCAL_NED_DATA> {
    if u32::from_le_bytes([f[7], f[8], f[9], 0]) != SET_POSITION_TARGET_LOCAL_NED_DATA::ID {
        return None;
    }
    let n = usize::from(f[1]);
    SET_POSITION_TARGET_LOCAL_NED_DATA::deser(MavlinkVersion::V2, &f[10..10 + n]).ok()
}

fn setpoints(frames: &[Received]) -> usize {
    frames.iter().filter(|r| r.message_id == 84).count()
}

#[test]
fn heartbeat_then_setpoints_to_both_vehicles_at_twenty_hertz() {
    // Under `paper`: an envelope adds its start-up limit reads to the first poll
    // (tests/envelope.rs).
    let cfg = Config {
        airframe: runtime::Airframe::Paper,
        ..Config::default()
    };
    let mut mc = MissionComputer::new(cfg, brief(), straight);
    let first = poll(&mut mc, 0);
    assert_eq!(first.len(), 1, "only a heartbeat before any telemetry");
    let Msg::Heartbeat(hb) = &first[0].msg else {
        panic!("not a heartbeat: {first:?}")
    };
    assert_eq!(hb.mavtype as u32, 18, "MAV_TYPE_ONBOARD_CONTROLLER");
    assert_eq!(hb.autopilot as u32, 8, "MAV_AUTOPILOT_INVALID");
    assert_eq!((first[0].system_id, first[0].component_id), (1, 191));
    mc.receive(&telemetry(1, 1, 100, 23.0, 23.0), 50_000);
    mc.receive(&telemetry(2, 1, 100, 20.0, 20.0), 50_000);
    let mut sent = 0;
    for k in 1..=20u64 {
        sent += setpoints(&poll(&mut mc, 50_000 * k));
    }
    // The first decision is at 1 s: the last poll sends one setpoint per vehicle.
    assert_eq!(sent, 2);
    for k in 21..=40u64 {
        let now = 50_000 * k;
        mc.receive(&telemetry(1, 1, (now / 1000) as u32, 23.0, 23.0), now);
        mc.receive(&telemetry(2, 1, (now / 1000) as u32, 20.0, 20.0), now);
        sent += setpoints(&poll(&mut mc, now));
    }
    assert_eq!(sent, 42);
    assert_eq!(mc.stats().setpoints_sent, 42);
    assert_eq!(mc.stats().decisions, 2);
}

#[test]
fn strangers_and_stale_samples_are_counted_and_ignored() {
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    mc.receive(&telemetry(7, 1, 10, 50.0, 50.0), 0);
    mc.receive(&telemetry(1, 190, 10, 50.0, 50.0), 0);
    assert_eq!(mc.stats().rejected, 2);
    mc.receive(&telemetry(1, 1, 10, 23.0, 23.0), 0);
    mc.receive(&telemetry(1, 1, 5, 90.0, 90.0), 0); // reordered: older
    mc.receive(&telemetry(1, 1, 10, 90.0, 90.0), 0); // duplicate time
    assert_eq!(mc.stats().stale, 2);
    mc.receive(&telemetry(2, 1, 10, 20.0, 20.0), 0);
    poll(&mut mc, 0);
    assert!((mc.state().unwrap().recon.pos.x - 23.0).abs() < 1e-4);
}

#[test]
fn garbage_and_cut_frames_around_telemetry_are_skipped_and_counted() {
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    let mut bytes = b"\x00\x13\x37noise".to_vec();
    let cut = telemetry(1, 1, 1, 50.0, 50.0);
    bytes.extend_from_slice(&cut[..cut.len() / 2]); // a frame cut in the middle
    bytes.extend(telemetry(1, 1, 2, 23.0, 23.0));
    bytes.extend(telemetry(2, 1, 2, 20.0, 20.0));
    bytes.extend(std::iter::repeat_n(0u8, 300)); // line noise after: the cut candidate fails
                                                 // Fed one byte at a time, as a UART delivers them.
    for b in &bytes {
        mc.receive(std::slice::from_ref(b), 0);
    }
    let s = mc.stats();
    assert_eq!(s.parser.frames, 2);
    assert!(s.parser.bad_frames >= 1);
    assert_eq!(s.parser.skipped_bytes, 8 + cut.len() as u64 / 2 + 300);
    assert_eq!(s.rejected, 0);
    poll(&mut mc, 0);
    let st = mc.state().expect("both tracks from the clean frames");
    assert!((st.recon.pos.x - 23.0).abs() < 1e-4);
}

#[test]
fn vehicle_statustext_is_queued_and_overflow_counted() {
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    let t = STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_INFO,
        text: "SAM SUPPRESSED step 7".into(),
    };
    for _ in 0..20 {
        mc.receive(encode(2, 1, 0, &t).raw_bytes(), 0);
    }
    assert_eq!(mc.stats().events_dropped, 4);
    let e = mc.pop_event().unwrap();
    assert_eq!((e.system_id, e.text()), (2, &b"SAM SUPPRESSED step 7"[..]));
}

#[test]
fn telemetry_timeout_commands_a_safe_loiter_and_says_so() {
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    mc.receive(&telemetry(1, 1, 1, 23.0, 23.0), 0);
    mc.receive(&telemetry(2, 1, 1, 20.0, 20.0), 0);
    poll(&mut mc, 0);
    let mut texts = Vec::new();
    let mut last = Vec::new();
    for k in 1..=50u64 {
        let mut sps = Vec::new();
        let mut p = Parser::new();
        mc.poll(k * 50_000, |f| {
            sps.extend(setpoint_data(f));
            p.feed(f, |r| {
                if let Msg::Statustext(d) = &r.msg {
                    texts.push(String::from_utf8_lossy(&d.text[..]).into_owned());
                }
            });
        });
        last = sps;
    }
    assert!(mc.loitering());
    assert_eq!(mc.stats().loiter_entries, 1);
    assert!(texts.iter().any(|t| t.contains("safe loiter")), "{texts:?}");
    // The loiter: orbit the last reported position at minimum speed (velocity zero).
    let d = &last[0];
    assert_eq!((d.x, d.y, d.vx, d.vy), (23_000.0, 23_000.0, 0.0, 0.0));
    assert_eq!((d.target_system, d.target_component), (1, 1));
    assert_eq!((d.type_mask.bits(), d.coordinate_frame as u32), (3520, 1));
}

proptest! {
    #[test]
    fn random_bytes_never_panic_and_never_command(
        bytes in proptest::collection::vec(any::<u8>(), 0..3000),
        chunk in 1usize..300,
    ) {
        let mut mc = MissionComputer::new(Config::default(), brief(), straight);
        for (k, c) in bytes.chunks(chunk).enumerate() {
            let now = k as u64 * 50_000;
            mc.receive(c, now);
            poll(&mut mc, now);
        }
        let s = mc.stats();
        prop_assert!(s.parser.skipped_bytes <= bytes.len() as u64);
        // Commanding needs CRC-valid telemetry from both vehicles' autopilots.
        prop_assert!(s.setpoints_sent == 0 || s.parser.frames >= 2);
    }

    #[test]
    fn real_frames_survive_random_garbage_between_them(
        junk in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..40), 4),
    ) {
        let mut mc = MissionComputer::new(Config::default(), brief(), straight);
        let mut stream = Vec::new();
        for (i, j) in junk.iter().enumerate() {
            stream.extend_from_slice(j);
            let t = i as u32 + 1;
            stream.extend(telemetry(1 + (i % 2) as u8, 1, t, 23.0, 23.0));
        }
        stream.extend(std::iter::repeat_n(0u8, 300));
        mc.receive(&stream, 0);
        // Unless the junk itself held a CRC-valid frame (1 in 65536 per candidate).
        prop_assert!(mc.stats().parser.frames >= 4);
    }

    #[test]
    fn no_action_ever_yields_an_out_of_envelope_setpoint(
        actions in proptest::collection::vec(proptest::array::uniform4(proptest::num::f32::ANY), 1..12),
        x in -5.0f32..105.0, y in -5.0f32..105.0,
    ) {
        let mut i = 0;
        let mut mc = MissionComputer::new(Config::default(), brief(), move |_: &Observation| {
            i += 1;
            Action(actions[i % actions.len()])
        });
        for k in 0..60u64 {
            let now = k * 50_000;
            mc.receive(&telemetry(1, 1, k as u32 + 1, x, y), now);
            mc.receive(&telemetry(2, 1, k as u32 + 1, y, x), now);
            let mut bad = None;
            mc.poll(now, |f| {
                if let Some(d) = setpoint_data(f) {
                    let fields = SetpointFields {
                        time_boot_ms: d.time_boot_ms,
                        target_system: d.target_system,
                        pos_ned_m: [d.x, d.y, d.z],
                        vel_ned_mps: [d.vx, d.vy, d.vz],
                    };
                    if !setpoint_in_envelope(&fields) {
                        bad = Some(fields);
                    }
                }
            });
            prop_assert!(bad.is_none(), "{bad:?}");
        }
    }
}

#[test]
fn a_briefing_round_trips_and_bad_records_are_refused() {
    let mut b = brief();
    b.threats.push_radar(Vec2::new(40.0, 50.0), 12.5).unwrap();
    b.threats.push_radar(Vec2::new(60.0, 30.0), 9.0).unwrap();
    let mut buf = [0u8; Briefing::MAX_LEN];
    let n = b.to_bytes(&mut buf);
    assert_eq!(n, mission_computer::computer::briefing_len(2));
    assert_eq!(Briefing::from_bytes(&buf[..n]), Ok(b));
    use mission_computer::computer::BriefingError;
    assert_eq!(
        Briefing::from_bytes(&buf[..n - 1]),
        Err(BriefingError::Truncated)
    );
    buf[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(Briefing::from_bytes(&buf[..n]), Err(BriefingError::Invalid));
}

proptest! {
    #[test]
    fn arbitrary_briefing_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let _ = Briefing::from_bytes(&bytes);
    }
}

/// Both vehicles report every 50 ms from `from` to `to` (ms, local clock = vehicle clock +
/// `lag_ms`), the recon at (23, 23) and the jammer at (20, 20); the computer polls each tick.
fn fly<B: mission_computer::Brain>(mc: &mut MissionComputer<B>, from: u64, to: u64, clock: i64) {
    for ms in (from..to).step_by(50) {
        let t = (ms as i64 + clock) as u32;
        mc.receive(&telemetry(1, 1, t, 23.0, 23.0), ms * 1000);
        mc.receive(&telemetry(2, 1, t, 20.0, 20.0), ms * 1000);
        poll(mc, ms * 1000);
    }
}

#[test]
fn spoofed_far_future_timestamps_are_refused_never_adopted_as_the_floor() {
    // A spoofed clock: ten LOCAL_POSITION_NED as 1/1 and 2/1 with time_boot_ms =
    // 0xFFFFFFFF at a far point. Adopted as the newest, it would make every later genuine
    // sample "not newer", and the computer would loiter at the spoofed point for the rest
    // of the flight: the clock-lead bound refuses it.
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    fly(&mut mc, 0, 3_000, 0);
    for _ in 0..10 {
        mc.receive(&telemetry(1, 1, u32::MAX, 60.0, 60.0), 3_000_000);
        mc.receive(&telemetry(2, 1, u32::MAX, 60.0, 60.0), 3_000_000);
    }
    let s = mc.stats();
    assert_eq!(s.clock_jumps, 20);
    assert_eq!(s.rejected, 20);
    fly(&mut mc, 3_000, 10_000, 0);
    let s = mc.stats();
    assert_eq!(s.stale, 0, "genuine samples are not blinded");
    assert_eq!(s.loiter_entries, 0);
    assert!(!mc.loitering());
    assert!((mc.state().unwrap().recon.pos.x - 23.0).abs() < 0.1);
}

#[test]
fn a_timestamp_just_inside_the_bound_is_accepted_and_one_beyond_refused() {
    use mission_computer::computer::MAX_CLOCK_LEAD_MS;
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    mc.receive(&telemetry(1, 1, 1_000, 23.0, 23.0), 0);
    // 500 ms of local time later, a sample 500 + MAX_CLOCK_LEAD_MS ahead: at the bound.
    let lead = MAX_CLOCK_LEAD_MS as u32;
    mc.receive(&telemetry(1, 1, 1_500 + lead, 23.0, 23.0), 500_000);
    assert_eq!(mc.stats().clock_jumps, 0);
    mc.receive(&telemetry(1, 1, 1_600 + lead + 1, 23.0, 23.0), 600_000);
    assert_eq!(mc.stats().clock_jumps, 1);
    // The refused sample did not become the floor: the next genuine one is newer.
    mc.receive(&telemetry(1, 1, 1_600 + lead, 23.0, 23.0), 600_000);
    assert_eq!(mc.stats().stale, 0);
}

#[test]
fn a_position_jump_the_airframe_cannot_fly_is_refused() {
    use mission_computer::computer::{MAX_GROUND_SPEED_MPS, POSITION_SLACK_M};
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    mc.receive(&telemetry(1, 1, 0, 23.0, 23.0), 0);
    // One second later: reach is 0.26 km + 4 km of slack.
    let reach_km = (MAX_GROUND_SPEED_MPS + POSITION_SLACK_M) / 1000.0;
    mc.receive(
        &telemetry(1, 1, 1_000, 23.0 + reach_km + 0.1, 23.0),
        1_000_000,
    );
    assert_eq!(mc.stats().position_jumps, 1);
    mc.receive(
        &telemetry(1, 1, 1_000, 23.0 + reach_km - 0.1, 23.0),
        1_000_000,
    );
    assert_eq!(mc.stats().position_jumps, 1);
    assert_eq!(
        mc.stats().stale,
        0,
        "the refused jump did not move the floor"
    );
}

#[test]
fn a_rebooted_vehicle_is_re_anchored_after_the_loiter_and_the_policy_resumes() {
    use mission_computer::computer::REANCHOR_SAMPLES;
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    fly(&mut mc, 0, 5_000, 10_000_000); // both vehicles booted long ago
    let decisions = mc.stats().decisions;
    // Both reboot: their clocks restart near 0. Everything is "older" at first, the tracks
    // go silent, the loiter is flown, then the new clocks are adopted.
    fly(&mut mc, 5_000, 12_000, -5_000);
    let s = mc.stats();
    assert_eq!(s.reanchors, 2, "{s:?}");
    assert_eq!(s.loiter_entries, 1);
    assert!(s.stale >= u64::from(REANCHOR_SAMPLES), "{s:?}");
    assert!(!mc.loitering(), "resumed");
    assert!(s.decisions > decisions + 3);
}

#[test]
fn a_spoofed_first_sample_does_not_blind_the_computer_for_good() {
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    mc.receive(&telemetry(1, 1, u32::MAX - 10, 60.0, 60.0), 0);
    fly(&mut mc, 0, 8_000, 0);
    let s = mc.stats();
    assert_eq!(s.reanchors, 1);
    assert!(!mc.loitering());
    assert!((mc.state().unwrap().recon.pos.x - 23.0).abs() < 0.1);
}

#[test]
fn statustext_and_commands_from_strangers_change_nothing() {
    // A forged end: "MISSION END success step 1" from system 255.
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    let t = STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_NOTICE,
        text: "MISSION END success step 1".into(),
    };
    for (sys, comp) in [(255, 190), (1, 190), (3, 1), (1, 191)] {
        mc.receive(encode(sys, comp, 0, &t).raw_bytes(), 0);
    }
    assert!(mc.pop_event().is_none(), "no stranger's text is queued");
    // Three strangers; our own ids are an echo, ignored.
    assert_eq!(mc.stats().rejected, 3);
    // A stranger's setpoint (a command) does nothing either.
    let sp = SET_POSITION_TARGET_LOCAL_NED_DATA::default();
    mc.receive(encode(255, 190, 0, &sp).raw_bytes(), 0);
    assert_eq!(mc.stats().rejected, 4);
    fly(&mut mc, 0, 2_000, 0);
    assert_eq!(mc.stats().loiter_entries, 0);
}

/// An ATTITUDE frame from `sys` with `roll` (rad, right wing down positive).
fn attitude(sys: u8, roll: f32) -> Vec<u8> {
    let d = mission_computer::mavlink::dialects::common::ATTITUDE_DATA {
        time_boot_ms: 100,
        roll,
        ..Default::default()
    };
    encode(sys, 1, 0, &d).raw_bytes().to_vec()
}

#[test]
fn the_bank_comes_from_attitude_negated_and_an_absurd_roll_is_refused() {
    let mut mc = MissionComputer::new(Config::default(), brief(), straight);
    mc.receive(&telemetry(1, 1, 100, 23.0, 23.0), 50_000);
    mc.receive(&telemetry(2, 1, 100, 20.0, 20.0), 50_000);
    // The recon rolls right 0.3 rad (a right turn: bank -0.3 in the runtime's convention);
    // the jammer sends nothing and is seen wings level.
    mc.receive(&attitude(1, 0.3), 60_000);
    for bad in [f32::NAN, f32::INFINITY, 1.6, -2.0] {
        mc.receive(&attitude(2, bad), 60_000);
    }
    assert_eq!(
        mc.stats().rejected,
        4,
        "NaN, inf and rolls beyond 90 degrees"
    );
    poll(&mut mc, 1_000_000); // the first decision
    let s = mc.state().expect("a mission after the first decision");
    assert_eq!(s.bank_rad, [-0.3, 0.0]);
    let o = runtime::encode(s);
    let at = runtime::observation::FLIGHT.offset;
    assert_eq!((o.0[at], o.0[at + 1]), (libm::sinf(-0.3), 0.0));
}
