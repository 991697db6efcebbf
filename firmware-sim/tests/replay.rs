//! Replays of signed runs with signing on (loopback, bounded counts and time): a recording
//! replayed to split-mode vehicles before the real companion starts pairs with nobody; a
//! replayed frame that a lock-step run stamped minutes ahead locks out neither a keyed
//! ground station nor the mission computer; a keyed ground station that first speaks late in
//! a lock-step run is served; a lock-step run's stamps never run ahead of the wall clock.

mod common;
use common::*;
use firmware_sim::fleet::Fleet;
use firmware_sim::mavlink::dialects::common::PARAM_REQUEST_LIST_DATA;
use firmware_sim::signing::{wall_timestamp, SecretKey, FUTURE_WINDOW};
use firmware_sim::sim::{unix_now_us, Flight};
use firmware_sim::wire::{self, decode_datagram, Frame};
use mission_computer::frame::encode_signed;
use mission_computer::protocol::COMPANION_LINK_ID;
use mission_computer::signing::{Signing, SigningConfig};
use std::net::UdpSocket;
use std::time::{Duration, Instant};

const KEY: SecretKey = SecretKey::new([0x4B; 32]);

/// The signing timestamp of a signed frame.
fn stamp(f: &[u8]) -> u64 {
    let n = f.len();
    let mut t = [0u8; 8];
    t[..6].copy_from_slice(&f[n - 12..n - 6]);
    u64::from_le_bytes(t)
}

/// What a lock-step run signed before signing timestamps meant time: the mission
/// computer's heartbeats stamped at its start plus simulated time, `ahead_s` seconds in.
fn stamped_ahead(ahead_s: u64) -> Vec<u8> {
    let mut old = Signing::new(SigningConfig {
        key: KEY,
        link_id: COMPANION_LINK_ID,
        unix_start_us: Some(unix_now_us()),
    });
    let hb = mission_computer::computer::heartbeat();
    encode_signed(1, 191, 0, &hb, &mut old, ahead_s * 1_000_000)
        .raw_bytes()
        .to_vec()
}

fn frame(bytes: &[u8]) -> Frame {
    decode_datagram(bytes).frames.remove(0)
}

/// A keyed ground station's PARAM_REQUEST_LIST (255/190), signed now.
fn gcs_request(gcs: &mut Signing) -> Frame {
    let d = PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    };
    frame(encode_signed(255, 190, 0, &d, gcs, 0).raw_bytes())
}

fn ground_station() -> Signing {
    Signing::new(SigningConfig {
        key: KEY,
        link_id: 7,
        unix_start_us: Some(unix_now_us()),
    })
}

fn signed_flight() -> Flight {
    Flight {
        signing: Some(KEY),
        ..homing_flight(0)
    }
}

#[test]
fn a_replayed_frame_stamped_ahead_locks_out_neither_the_ground_station_nor_the_computer() {
    // Before: the vehicles adopted the replayed frame's clock (+400 s), signed their own
    // frames that far ahead, and refused the keyed ground station's new stream as stale.
    let flight = signed_flight();
    let ep = flight.scenario.episode(0).unwrap();
    let mut fleet = Fleet::new(&ep.state, 0, flight.environment()).with_signing(Some(KEY));
    for ahead in [400, 759, 804] {
        let f = frame(&stamped_ahead(ahead));
        assert!(fleet.handle_gcs(&f).is_empty());
        assert!(
            !fleet.handle(&f, 0),
            "+{ahead} s refused on the mission link too"
        );
    }
    assert_eq!(fleet.signing_stats().stale, 6);
    let mut gcs = ground_station();
    for _ in 0..3 {
        let answers = fleet.handle_gcs(&gcs_request(&mut gcs));
        assert!(!answers.is_empty(), "the keyed ground station is served");
        for a in &answers {
            assert!(
                stamp(a) <= wall_timestamp() + 1000,
                "the vehicles stamp the wall clock"
            );
        }
    }
    // The mission computer's stream opens at the true time and is accepted.
    let mut mc = Signing::new(SigningConfig {
        key: KEY,
        link_id: COMPANION_LINK_ID,
        unix_start_us: Some(unix_now_us()),
    });
    let hb = mission_computer::computer::heartbeat();
    assert!(fleet.handle(
        &frame(encode_signed(1, 191, 1, &hb, &mut mc, 0).raw_bytes()),
        0
    ));
}

#[test]
fn a_replayed_computer_frame_on_the_mirror_raises_no_floor_of_the_mission_link() {
    let flight = signed_flight();
    let ep = flight.scenario.episode(0).unwrap();
    let mut fleet = Fleet::new(&ep.state, 0, flight.environment()).with_signing(Some(KEY));
    let mut mc = Signing::new(SigningConfig {
        key: KEY,
        link_id: COMPANION_LINK_ID,
        unix_start_us: Some(unix_now_us()),
    });
    let hb = mission_computer::computer::heartbeat();
    // 5 s ahead: inside the future window, so accepted on the mirror, on its own stream.
    let ahead = frame(encode_signed(1, 191, 0, &hb, &mut mc, 5_000_000).raw_bytes());
    let mut now = Signing::new(SigningConfig {
        key: KEY,
        link_id: COMPANION_LINK_ID,
        unix_start_us: Some(unix_now_us()),
    });
    let _ = fleet.handle_gcs(&ahead);
    let genuine = frame(encode_signed(1, 191, 0, &hb, &mut now, 0).raw_bytes());
    assert!(
        fleet.handle(&genuine, 0),
        "the mission link's floor is its own"
    );
}

#[test]
fn a_keyed_ground_station_that_speaks_late_in_a_lock_step_run_is_served() {
    // Before: the computer stamped its start plus simulated time, the vehicles adopted it,
    // and a ground station speaking after about 78 s of simulated time was a minute behind.
    let flight = signed_flight();
    let ep = flight.scenario.episode(0).unwrap();
    let mut fleet = Fleet::new(&ep.state, 0, flight.environment()).with_signing(Some(KEY));
    let mut mc = flight.host_computer(firmware_sim::brain::Homing).unwrap();
    let wall = Instant::now();
    let mut newest = 0;
    for k in 0..=2_000u64 {
        let now = k * 50_000; // 100 s simulated, lock-step
        for d in fleet.poll(now) {
            mc.receive(&d, now);
        }
        for d in mc.poll(now) {
            newest = newest.max(stamp(&d));
            assert!(fleet.handle(&frame(&d), now), "tick {k}");
        }
    }
    assert!(wall.elapsed() < Duration::from_secs(60));
    assert!(
        newest <= wall_timestamp() + FUTURE_WINDOW / 10,
        "the computer stamps the wall clock, not simulated time: {} s ahead",
        (newest as i64 - wall_timestamp() as i64) / 100_000
    );
    let mut gcs = ground_station();
    assert!(!fleet.handle_gcs(&gcs_request(&mut gcs)).is_empty());
    assert_eq!(fleet.signing_stats().stale, 0);
}

#[test]
fn split_mode_a_replayed_signed_run_pairs_with_nobody() {
    // Before: the vehicles paired with the replayer's address on its first valid frame,
    // accepted thousands of replayed setpoints, and the real companion gave up.
    let key = tmp("replay.hex");
    std::fs::write(&key, "4b".repeat(32)).unwrap();
    let key = key.to_str().unwrap().to_string();
    // A recording of an earlier signed run (lock-step), and frames stamped ahead.
    let recorded = tmp("replay-source.tlog");
    let o = bin()
        .args([
            "run",
            "--signing-key",
            &key,
            "--tlog",
            recorded.to_str().unwrap(),
        ])
        .args(homing())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&recorded).unwrap();
    let mut replay: Vec<Vec<u8>> = firmware_sim::tlog::parse(&bytes)
        .unwrap()
        .into_iter()
        .flat_map(|(_, p)| decode_datagram(p).frames)
        .filter(|f| wire::source(&f.header) == Some((1, 191)))
        .map(|f| f.bytes)
        .take(1500)
        .collect();
    assert!(replay.len() > 100);
    replay.extend((0..40).map(|s| stamped_ahead(s * 10)));
    let vaddr = format!("127.0.0.1:{}", free_port());
    let caddr = format!("127.0.0.1:{}", free_port());
    let signed = ["--signing-key", key.as_str(), "--duration", "6"];
    let vehicles = homing_side(
        "20",
        &[&["vehicles", "--listen", &vaddr, "--json"][..], &signed].concat(),
    );
    // The replayer starts first and keeps going while the companion starts.
    let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut sent = 0;
    let started = Instant::now();
    let mut companion = None;
    for f in replay.iter().cycle().take(4000) {
        let _ = evil.send_to(f, &vaddr);
        sent += 1;
        if sent % 8 == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
        if companion.is_none() && started.elapsed() > Duration::from_millis(700) {
            companion = Some(homing_side(
                "20",
                &[
                    &["companion", "--connect", &vaddr, "--bind", &caddr][..],
                    &signed,
                ]
                .concat(),
            ));
        }
    }
    let companion = companion.unwrap_or_else(|| {
        homing_side(
            "20",
            &[
                &["companion", "--connect", &vaddr, "--bind", &caddr][..],
                &signed,
            ]
            .concat(),
        )
    });
    let c = finish(companion, Duration::from_secs(60), "companion");
    let cerr = String::from_utf8_lossy(&c.stderr);
    assert!(c.status.success(), "the real companion flew: {cerr}");
    let report = report(vehicles, Duration::from_secs(30), "vehicles");
    assert_eq!(report["companion"], caddr.as_str(), "{report}");
    assert!(
        report["setpoints_accepted"].as_u64().unwrap() > 50,
        "{report}"
    );
    assert!(
        report["foreign_datagrams"].as_u64().unwrap() > 0,
        "{report}"
    );
}
