//! EMITTER_REPORT at the mission computer: a genuine report from a vehicle puts the emitter
//! in the observation's entity slots (through the runtime's one encoder); hostile ones
//! (unknown id, off the map, non-finite, out of order, and with a key unsigned, forged or
//! replayed) are refused, counted and change nothing.

mod common;
use common::{brief, signing, straight, KEY};
use mission_computer::dialect::{EmitterKind, EmitterState, EMITTER_REPORT_DATA};
use mission_computer::frame::{encode, encode_signed};
use mission_computer::mavlink::dialects::common::LOCAL_POSITION_NED_DATA;
use mission_computer::protocol::{COMPANION_LINK_ID, VEHICLES_LINK_ID};
use mission_computer::signing::Signing;
use mission_computer::{Config, MissionComputer, SecretKey};
use runtime::{Action, Observation, Vec2};

fn computer(signed: bool) -> MissionComputer<fn(&Observation) -> Action> {
    let cfg = Config {
        signing: signed.then(|| signing(KEY, COMPANION_LINK_ID)),
        ..Config::default()
    };
    MissionComputer::new(cfg, brief(), straight)
}

fn position(t_ms: u32) -> LOCAL_POSITION_NED_DATA {
    LOCAL_POSITION_NED_DATA {
        time_boot_ms: t_ms,
        x: 23_000.0,
        y: 23_000.0,
        z: -5000.0,
        vx: 88.0,
        vy: 88.0,
        vz: 0.0,
    }
}

fn report(t_ms: u32, id: u8, east_km: f32, north_km: f32) -> EMITTER_REPORT_DATA {
    EMITTER_REPORT_DATA {
        time_boot_ms: t_ms,
        north: north_km * 1000.0,
        east: east_km * 1000.0,
        radius: 15_000.0,
        position_error: 500.0,
        emitter_id: id,
        kind: EmitterKind::EMITTER_KIND_RADAR,
        state: EmitterState::EMITTER_STATE_ACTIVE,
    }
}

/// Telemetry from both vehicles, then one decision at `now`.
fn decide(
    mc: &mut MissionComputer<fn(&Observation) -> Action>,
    now: u64,
    key: Option<&mut Signing>,
) {
    let t = (now / 1000) as u32 + 1;
    match key {
        Some(s) => {
            for sys in [1u8, 2] {
                mc.receive(
                    encode_signed(sys, 1, t as u8, &position(t), s, now).raw_bytes(),
                    now,
                );
            }
        }
        None => {
            for sys in [1u8, 2] {
                mc.receive(encode(sys, 1, t as u8, &position(t)).raw_bytes(), now);
            }
        }
    }
    mc.poll(now, |_| {});
}

fn radars(mc: &MissionComputer<fn(&Observation) -> Action>) -> Vec<Vec2> {
    mc.state()
        .unwrap()
        .threats
        .radars()
        .iter()
        .map(|r| r.centre)
        .collect()
}

#[test]
fn a_reported_radar_enters_the_state_and_the_observation_and_hostile_reports_do_not() {
    let mut mc = computer(false);
    decide(&mut mc, 0, None);
    let briefed = radars(&mc);
    let obs_before = runtime::encode(mc.state().unwrap());
    // Hostile: an id out of range, off the map, NaN, a SAM kind for a radar id, a stranger.
    let mut nan = report(10, 3, 30.0, 60.0);
    nan.radius = f32::NAN;
    let mut wrong_kind = report(10, 3, 30.0, 60.0);
    wrong_kind.kind = EmitterKind::EMITTER_KIND_SAM;
    for (sys, d) in [
        (1u8, report(10, 9, 30.0, 60.0)),
        (1, report(10, 3, 130.0, 60.0)),
        (1, nan),
        (1, wrong_kind),
        (7, report(10, 3, 30.0, 60.0)),
    ] {
        mc.receive(encode(sys, 1, 0, &d).raw_bytes(), 10_000);
    }
    // A payload whose enum does not decode: malformed at the parser, never a report.
    let mut off = report(10, 3, 30.0, 60.0);
    off.state = EmitterState::EMITTER_STATE_INACTIVE; // the last byte, 1: not truncated
    let mut raw = encode(1, 1, 0, &off).raw_bytes().to_vec();
    let len = usize::from(raw[1]);
    assert_eq!(len, 23);
    raw[10 + len - 1] = 7; // `state` 7: no such EMITTER_STATE
    let crc = mission_computer::signing::crc16(&raw[1..10 + len], 130);
    raw[10 + len..12 + len].copy_from_slice(&crc.to_le_bytes());
    mc.receive(&raw, 10_000);
    decide(&mut mc, 1_000_000, None);
    let s = mc.stats();
    assert_eq!((s.emitter_reports, s.emitter_refused), (0, 4), "{s:?}");
    assert_eq!(s.rejected, 1, "the stranger");
    assert_eq!(s.parser.malformed, 1);
    assert_eq!(radars(&mc), briefed);
    // Genuine: the jammer hears a radar at (30, 60).
    mc.receive(
        encode(2, 1, 1, &report(1500, 3, 30.0, 60.0)).raw_bytes(),
        1_500_000,
    );
    decide(&mut mc, 2_000_000, None);
    assert_eq!(mc.stats().emitter_reports, 1);
    let mut want = briefed.clone();
    want.push(Vec2::new(30.0, 60.0));
    assert_eq!(radars(&mc), want);
    assert_ne!(runtime::encode(mc.state().unwrap()), obs_before);
    // Out of order: an older report of the same emitter from the same vehicle is stale.
    mc.receive(
        encode(2, 1, 2, &report(1400, 3, 40.0, 60.0)).raw_bytes(),
        2_100_000,
    );
    decide(&mut mc, 3_000_000, None);
    assert_eq!(mc.stats().emitter_refused, 5);
    assert_eq!(radars(&mc), want);
}

#[test]
fn with_a_key_unsigned_forged_and_replayed_reports_are_refused() {
    let mut mc = computer(true);
    let mut vehicles = Signing::new(signing(KEY, VEHICLES_LINK_ID));
    let mut forger = Signing::new(signing(SecretKey::new([0x5B; 32]), VEHICLES_LINK_ID));
    decide(&mut mc, 0, Some(&mut vehicles));
    let briefed = radars(&mc);
    let genuine = encode_signed(1, 1, 9, &report(500, 3, 30.0, 60.0), &mut vehicles, 500_000)
        .raw_bytes()
        .to_vec();
    mc.receive(
        encode(1, 1, 10, &report(600, 4, 60.0, 30.0)).raw_bytes(),
        600_000,
    );
    mc.receive(
        encode_signed(1, 1, 11, &report(700, 4, 60.0, 30.0), &mut forger, 700_000).raw_bytes(),
        700_000,
    );
    let before = mc.stats().signing;
    mc.receive(&genuine, 800_000);
    mc.receive(&genuine, 900_000); // replayed
    decide(&mut mc, 1_000_000, Some(&mut vehicles));
    let s = mc.stats();
    assert_eq!(s.emitter_reports, 1, "only the genuine report, once");
    assert_eq!(
        s.emitter_refused, 0,
        "refused by signing, before any report logic"
    );
    assert_eq!(
        (
            s.signing.unsigned - before.unsigned,
            s.signing.bad_signature - before.bad_signature,
            s.signing.replay - before.replay
        ),
        (0, 0, 1)
    );
    assert_eq!((before.unsigned, before.bad_signature), (1, 1));
    let mut want = briefed;
    want.push(Vec2::new(30.0, 60.0));
    assert_eq!(radars(&mc), want);
}
