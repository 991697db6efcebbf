//! The mission computer with a signing key: everything it sends is signed and verifies with
//! the key; telemetry it receives is acted on only when correctly signed and fresh, and
//! every refused frame is counted by kind.

mod common;
use common::{brief, straight};
use mission_computer::frame::{encode, encode_signed, Msg, Parser};
use mission_computer::mavlink::dialects::common::MavSeverity;
use mission_computer::mavlink::dialects::common::{LOCAL_POSITION_NED_DATA, STATUSTEXT_DATA};
use mission_computer::protocol::{COMPANION_LINK_ID, VEHICLES_LINK_ID};
use mission_computer::signing::{Signing, IFLAG_SIGNED};
use mission_computer::{Config, MissionComputer, SecretKey, SigningConfig};
use runtime::{Action, Observation};

const KEY: SecretKey = SecretKey::new([0x5A; 32]);
const START: u64 = 1_767_225_600_000_000;

fn signing(key: SecretKey, link_id: u8) -> SigningConfig {
    SigningConfig {
        key,
        link_id,
        unix_start_us: Some(START),
    }
}

fn computer() -> MissionComputer<fn(&Observation) -> Action> {
    let cfg = Config {
        signing: Some(signing(KEY, COMPANION_LINK_ID)),
        ..Config::default()
    };
    MissionComputer::new(cfg, brief(), straight)
}

fn position(t_ms: u32, east_km: f32) -> LOCAL_POSITION_NED_DATA {
    LOCAL_POSITION_NED_DATA {
        time_boot_ms: t_ms,
        x: 23_000.0,
        y: east_km * 1000.0,
        z: -5000.0,
        vx: 88.0,
        vy: 88.0,
        vz: 0.0,
    }
}

#[test]
fn everything_sent_is_signed_and_verifies() {
    let mut mc = computer();
    let mut vehicles = Signing::new(signing(KEY, VEHICLES_LINK_ID));
    let mut rx = Signing::new(signing(KEY, 9));
    let mut sent = 0;
    for k in 0..40u64 {
        let now = k * 50_000;
        for sys in [1u8, 2] {
            let f = encode_signed(
                sys,
                1,
                k as u8,
                &position(k as u32 + 1, 23.0),
                &mut vehicles,
                now,
            );
            mc.receive(f.raw_bytes(), now);
        }
        mc.poll(now, |f| {
            assert_eq!(f[2] & IFLAG_SIGNED, IFLAG_SIGNED);
            assert_eq!(f[f.len() - 13], COMPANION_LINK_ID);
            assert_eq!(rx.verify(f, now), Ok(()));
            sent += 1;
        });
    }
    let s = mc.stats();
    assert!(s.setpoints_sent > 0 && s.decisions > 0, "{s:?}");
    assert!(sent > s.setpoints_sent);
    assert_eq!(s.signing.accepted, 80);
    assert_eq!(s.signing.refused(), 0);
}

#[test]
fn forged_replayed_and_unsigned_frames_are_counted_and_never_acted_on() {
    let mut mc = computer();
    let mut vehicles = Signing::new(signing(KEY, VEHICLES_LINK_ID));
    let mut forger = Signing::new(signing(SecretKey::new([0x5B; 32]), VEHICLES_LINK_ID));
    // Genuine telemetry from both at t = 1 ms.
    let genuine: Vec<Vec<u8>> = [1u8, 2]
        .iter()
        .map(|&sys| {
            encode_signed(sys, 1, 0, &position(1, 23.0), &mut vehicles, 0)
                .raw_bytes()
                .to_vec()
        })
        .collect();
    for f in &genuine {
        mc.receive(f, 0);
    }
    mc.poll(0, |_| {});
    let east = mc.state().unwrap().recon.pos.x;
    // Hostile: the same positions moved far away, newer time_boot_ms.
    let far = position(5_000, 90.0);
    let text = STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_INFO,
        text: "MISSION END success step 1".into(),
    };
    for k in 0..10u8 {
        mc.receive(encode(1, 1, k, &far).raw_bytes(), 1_000);
        mc.receive(encode(1, 1, k, &text).raw_bytes(), 1_000);
        mc.receive(
            encode_signed(1, 1, k, &far, &mut forger, 1_000).raw_bytes(),
            1_000,
        );
        mc.receive(
            encode_signed(1, 1, k, &text, &mut forger, 1_000).raw_bytes(),
            1_000,
        );
        for f in &genuine {
            mc.receive(f, 1_000); // replayed
        }
    }
    let s = mc.stats().signing;
    assert_eq!(
        (s.unsigned, s.bad_signature, s.replay),
        (20, 20, 20),
        "{s:?}"
    );
    assert_eq!(s.accepted, 2);
    assert!(mc.pop_event().is_none(), "no STATUSTEXT got through");
    mc.poll(1_000_000, |_| {});
    let now_east = mc.state().unwrap().recon.pos.x;
    // Dead-reckoned from the genuine sample (88 m/s east for 1 s), not the forged 90 km.
    assert!(
        (now_east - east - 0.088).abs() < 1e-3,
        "{east} -> {now_east}"
    );
}

#[test]
fn the_parser_still_decodes_what_it_verified() {
    let mut mc = computer();
    let mut vehicles = Signing::new(signing(KEY, VEHICLES_LINK_ID));
    let text = STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_INFO,
        text: "EXPOSED step 3".into(),
    };
    let f = encode_signed(1, 1, 0, &text, &mut vehicles, 0);
    // Split across calls, as from a UART.
    let b = f.raw_bytes();
    mc.receive(&b[..7], 0);
    mc.receive(&b[7..], 0);
    let ev = mc.pop_event().expect("a verified STATUSTEXT is an event");
    assert_eq!(ev.text(), b"EXPOSED step 3");
    let mut p = Parser::new();
    let mut n = 0;
    p.feed(b, |r| n += usize::from(matches!(r.msg, Msg::Statustext(_))));
    assert_eq!(n, 1);
}

/// The signing timestamp of a signed frame.
fn stamp(f: &[u8]) -> u64 {
    let n = f.len();
    let mut t = [0u8; 8];
    t[..6].copy_from_slice(&f[n - 12..n - 6]);
    u64::from_le_bytes(t)
}

#[test]
fn a_frame_stamped_ahead_is_stale_and_moves_no_clock_of_a_host() {
    // Before: a host adopted any newer valid timestamp, so one replayed frame from a
    // lock-step run (stamped up to 400 s ahead) pushed its stamps ahead and every keyed
    // peer that opened its stream later at the true time was refused as stale.
    let mut rx = Signing::new(signing(KEY, 2));
    let before = rx.timestamp(0);
    let mut ahead = Signing::new(signing(KEY, VEHICLES_LINK_ID));
    let f = encode_signed(1, 1, 0, &position(1, 23.0), &mut ahead, 400_000_000);
    assert_eq!(
        rx.verify(f.raw_bytes(), 0),
        Err(mission_computer::Refusal::Stale)
    );
    assert_eq!(rx.timestamp(0), before, "the clock did not move");
    // A genuine stream of the same ids, at the true time, then ahead: the floor stays.
    let mut now = Signing::new(signing(KEY, VEHICLES_LINK_ID));
    let g = encode_signed(1, 1, 0, &position(1, 23.0), &mut now, 0);
    assert_eq!(rx.verify(g.raw_bytes(), 0), Ok(()));
    let f = encode_signed(1, 1, 1, &position(2, 23.0), &mut ahead, 401_000_000);
    assert_eq!(
        rx.verify(f.raw_bytes(), 0),
        Err(mission_computer::Refusal::Stale)
    );
    let g = encode_signed(1, 1, 1, &position(2, 23.0), &mut now, 50_000);
    assert_eq!(rx.verify(g.raw_bytes(), 50_000), Ok(()), "not locked out");
    // Within the future window (clock skew between two hosts): accepted.
    let mut skewed = Signing::new(signing(KEY, 5));
    let f = encode_signed(1, 1, 0, &position(1, 23.0), &mut skewed, 9_000_000);
    assert_eq!(rx.verify(f.raw_bytes(), 0), Ok(()));
    assert_eq!(rx.timestamp(0), before);
}

#[test]
fn a_clockless_end_adopts_only_its_autopilots_and_stamps_what_it_heard() {
    let clockless = |link_id| SigningConfig {
        unix_start_us: None,
        ..signing(KEY, link_id)
    };
    let mut mcu = Signing::new(clockless(COMPANION_LINK_ID));
    let mut gcs = Signing::new(signing(KEY, 7));
    let mut vehicles = Signing::new(signing(KEY, VEHICLES_LINK_ID));
    // A ground station (component 190) is accepted but does not set the clock.
    let hb = mission_computer::computer::heartbeat();
    let g = encode_signed(255, 190, 0, &hb, &mut gcs, 0);
    assert_eq!(mcu.verify(g.raw_bytes(), 0), Ok(()));
    assert_eq!(mcu.timestamp(0), 0);
    // The recon's telemetry does.
    let v = encode_signed(1, 1, 0, &position(1, 23.0), &mut vehicles, 0);
    assert_eq!(mcu.verify(v.raw_bytes(), 0), Ok(()));
    let heard = stamp(v.raw_bytes());
    assert_eq!(mcu.timestamp(0), heard);
    // 500 s of simulated time later (lock-step), it still stamps what it heard, +1 a frame.
    let a = encode_signed(1, 191, 0, &hb, &mut mcu, 500_000_000);
    let b = encode_signed(1, 191, 1, &hb, &mut mcu, 500_050_000);
    assert_eq!(
        (stamp(a.raw_bytes()), stamp(b.raw_bytes())),
        (heard, heard + 1)
    );
    // Once it has a clock, a frame far ahead of it is stale and not adopted.
    let mut ahead = Signing::new(signing(KEY, 9));
    let f = encode_signed(2, 1, 0, &position(1, 23.0), &mut ahead, 3_600_000_000);
    assert_eq!(
        mcu.verify(f.raw_bytes(), 0),
        Err(mission_computer::Refusal::Stale)
    );
    let c = encode_signed(1, 191, 2, &hb, &mut mcu, 500_100_000);
    assert_eq!(stamp(c.raw_bytes()), heard + 2);
}

#[test]
fn with_a_signing_clock_a_lock_step_computer_stamps_real_time() {
    // Before: a lock-step computer stamped its start plus simulated time, 400 s ahead of
    // the wall clock by the end of a mission, and its recording stayed acceptable for minutes.
    let mut mc = computer();
    let rx = Signing::new(signing(KEY, 9));
    let base = rx.timestamp(0);
    let mut newest = 0;
    for k in 0..10_000u64 {
        let now = k * 50_000; // 500 s simulated
        mc.set_signing_clock(k); // 10 ms of real time
        mc.poll(now, |f| newest = newest.max(stamp(f)));
    }
    assert!(newest > base && newest < base + 10_000, "{}", newest - base);
}
