//! The mission loop over links with faults: determinism, loss, duplication, reordering,
//! corruption, garbage, spoofing, blackouts both ways, and fuzzed bytes on both parsers.

mod common;
use common::*;
use firmware_sim::brain::Homing;
use firmware_sim::computer::{setpoint_in_envelope, Config, HostComputer};
use firmware_sim::fleet::{Environment, Fleet};
use firmware_sim::link::{Direction, Faults, Transport};
use firmware_sim::mavlink::dialects::common::MavMessage;
use firmware_sim::sim::{self, Attached, Debrief, Flight, Model, TICK_US};
use firmware_sim::wire::{self, decode_datagram, SetpointFields};
use proptest::prelude::*;
use world::scenario::Scenario;

/// The homing brain over open sky, episode `seed`, in memory with `faults`.
fn fly(faults: Faults, seed: u64) -> Debrief {
    let flight = Flight {
        faults,
        ..homing_flight(seed)
    };
    sim::fly(&flight, Attached::default()).expect("run")
}

/// The same flight over a test's own link.
fn fly_over<T: Tamper>(link: &mut Tampered<T>, seed: u64) -> Debrief {
    let attached = Attached {
        link: Some(link),
        ..Attached::default()
    };
    sim::fly(&homing_flight(seed), attached).expect("run")
}

fn sent_setpoints(tlog: &[u8]) -> Vec<SetpointFields> {
    frames(tlog)
        .into_iter()
        .filter_map(|f| match f.msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => Some(SetpointFields {
                time_boot_ms: d.time_boot_ms,
                target_system: d.target_system,
                pos_ned_m: [d.x, d.y, d.z],
                vel_ned_mps: [d.vx, d.vy, d.vz],
            }),
            _ => None,
        })
        .collect()
}

fn texts(tlog: &[u8]) -> Vec<String> {
    frames(tlog)
        .into_iter()
        .filter_map(|f| match &f.msg {
            MavMessage::STATUSTEXT(d) => Some(wire::statustext_str(d)),
            _ => None,
        })
        .collect()
}

#[test]
fn the_same_seed_gives_a_byte_identical_tlog_over_memory_and_udp() {
    let a = fly(Faults::loss(0.1), 3);
    let b = fly(Faults::loss(0.1), 3);
    let udp = Flight {
        faults: Faults::loss(0.1),
        transport: Transport::Udp,
        ..homing_flight(3)
    };
    let c = sim::fly(&udp, Attached::default()).expect("run");
    assert_eq!(a.tlog.bytes(), b.tlog.bytes());
    assert_eq!(a.tlog.bytes(), c.tlog.bytes(), "UDP and memory differ");
    assert_eq!(c.report.transport, "udp");
    let d = fly(Faults::loss(0.1), 4);
    assert_ne!(
        a.tlog.bytes(),
        d.tlog.bytes(),
        "another seed flies another mission"
    );
}

#[test]
fn a_clean_link_completes_the_mission_and_the_tlog_matches_the_report() {
    let r = fly(Faults::default(), 0);
    assert_eq!(r.report.outcome, "success");
    assert_eq!(r.report.ring_steps, 90);
    assert_eq!(r.report.packets_rejected, 0);
    let sps = sent_setpoints(r.tlog.bytes());
    assert_eq!(sps.len() as u64, r.report.setpoints_sent);
    // 20 Hz to each vehicle over the whole mission (t = 0 .. steps s inclusive).
    let per_vehicle = |s| sps.iter().filter(|f| f.target_system == s).count() as u64;
    let ticks = u64::from(r.report.steps) * 1_000_000 / TICK_US + 1;
    assert_eq!((per_vehicle(1), per_vehicle(2)), (ticks, ticks));
    let end = format!("MISSION END success step {}", r.report.steps);
    assert!(texts(r.tlog.bytes()).contains(&end));
}

#[test]
fn loss_both_ways_still_flies_and_never_sends_a_bad_setpoint() {
    let r = fly(Faults::loss(0.2), 11);
    assert!(r.report.packets_dropped > 0);
    assert_eq!(r.report.outcome, "success", "{:?}", r.report);
    let sps = sent_setpoints(r.tlog.bytes());
    assert!(!sps.is_empty());
    assert!(sps.iter().all(setpoint_in_envelope));
}

/// The mission computer keeps its own envelope margin (it does not read the vehicle
/// simulator's); a guarded setpoint must still be one the vehicles accept. Checked when
/// this test crate compiles.
const _: () = assert!(
    firmware_sim::computer::ENVELOPE_MARGIN_M <= firmware_sim::vehicle::SETPOINT_MARGIN_M,
    "the mission computer's envelope guard is wider than what the vehicles accept"
);

#[test]
fn duplicates_reordering_corruption_and_garbage_are_survived() {
    let faults = Faults {
        loss: 0.05,
        duplicate: 0.1,
        reorder: 0.1,
        corrupt: 0.05,
        garbage: 0.1,
    };
    let r = fly(faults, 5);
    let (down, up) = (r.faults.0, r.faults.1);
    for f in [down, up] {
        assert!(f.duplicated > 0 && f.reordered > 0 && f.corrupted > 0 && f.garbaged > 0);
    }
    assert!(r.report.garbage_bytes > 0);
    assert!(r.computer.stale > 0, "duplicated telemetry is recognised");
    assert_eq!(r.report.outcome, "success", "{:?}", r.report);
    assert!(sent_setpoints(r.tlog.bytes())
        .iter()
        .all(setpoint_in_envelope));
}

/// Adds spoofed setpoints on the way up, and blacks out one direction in a window of ticks.
#[derive(Default)]
struct Hostile {
    tick: u64,
    spoof: bool,
    blackout: Option<(Direction, u64, u64)>,
    spoofed: u64,
}

impl Hostile {
    fn link(spoof: bool, blackout: Option<(Direction, u64, u64)>) -> Tampered<Hostile> {
        Tampered::new(
            Hostile {
                spoof,
                blackout,
                ..Hostile::default()
            },
            0,
        )
    }
}

impl Tamper for Hostile {
    const NAME: &'static str = "hostile";

    fn before(&mut self, dir: Direction, datagrams: &mut Vec<Vec<u8>>) {
        if dir == Direction::Down {
            self.tick += 1;
        }
        if let Some((d, from, to)) = self.blackout {
            if d == dir && (from..to).contains(&self.tick) {
                datagrams.clear();
            }
        }
        if self.spoof && dir == Direction::Up {
            // A ground station, the recon's autopilot id and the jammer's own id all try to
            // steer vehicle 2 out of the map.
            for (sys, comp) in [(255u8, 190u8), (1, 1), (2, 1)] {
                let msg = wire::setpoint(SetpointFields {
                    time_boot_ms: 0,
                    target_system: 2,
                    pos_ned_m: [0.0, 0.0, -5000.0],
                    vel_ned_mps: [-200.0, 0.0, 0.0],
                });
                datagrams.push(wire::encode(wire::header(sys, comp, 0), &msg));
                self.spoofed += 1;
            }
        }
    }
}

#[test]
fn spoofed_setpoints_are_counted_and_change_nothing() {
    let clean = fly(Faults::default(), 0);
    let mut link = Hostile::link(true, None);
    let r = fly_over(&mut link, 0);
    assert_eq!(r.report.packets_rejected, link.tamper.spoofed);
    assert!(link.tamper.spoofed > 1000);
    assert_eq!(
        r.tlog.bytes(),
        clean.tlog.bytes(),
        "the flight is unchanged"
    );
}

#[test]
fn a_telemetry_blackout_commands_the_safe_loiter_and_says_so() {
    // Ticks 1200..1300: t = 60 s .. 65 s without telemetry (timeout 2 s).
    let mut link = Hostile::link(false, Some((Direction::Down, 1200, 1300)));
    let r = fly_over(&mut link, 0);
    assert_eq!(r.report.loiter_entries, 1);
    let t = texts(r.tlog.bytes());
    assert!(
        t.iter().any(|s| s == "MC telemetry lost: safe loiter"),
        "{t:?}"
    );
    assert!(
        t.iter().any(|s| s.starts_with("MC telemetry restored")),
        "{t:?}"
    );
    assert_eq!(
        r.report.failsafe_events, 0,
        "the loiter kept setpoints flowing"
    );
    // During the loiter, setpoints are stationary at the last known positions.
    let sps = sent_setpoints(r.tlog.bytes());
    let loiter: Vec<_> = sps
        .iter()
        .filter(|f| (62_500..64_000).contains(&f.time_boot_ms))
        .collect();
    assert!(!loiter.is_empty());
    assert!(loiter
        .iter()
        .all(|f| f.vel_ned_mps == [0.0, 0.0, 0.0] && setpoint_in_envelope(f)));
    assert_eq!(r.report.outcome, "success", "{:?}", r.report);
}

#[test]
fn an_uplink_blackout_puts_the_vehicles_in_failsafe_and_they_say_so() {
    // t = 60 s .. 65 s without setpoints: failsafe at 63 s (3 s), released at 65 s.
    let mut link = Hostile::link(false, Some((Direction::Up, 1200, 1300)));
    let r = fly_over(&mut link, 0);
    assert_eq!(r.report.failsafe_events, 2, "both vehicles");
    let t = texts(r.tlog.bytes());
    assert_eq!(t.iter().filter(|s| s.starts_with("FAILSAFE")).count(), 2);
    assert_eq!(
        t.iter()
            .filter(|s| s.starts_with("setpoints restored"))
            .count(),
        2
    );
    // PX4 falls back to Position mode and stays there when the stream returns; the
    // computer sees it in the heartbeat and asks for OFFBOARD again (the requests sent
    // into the blackout are given up): two entries per vehicle, every vehicle back in
    // OFFBOARD by the end.
    assert_eq!(r.computer.commands_accepted, 4);
    let last_modes: Vec<u32> = [1u8, 2]
        .iter()
        .map(|&sys| {
            frames(r.tlog.bytes())
                .into_iter()
                .rev()
                .filter(|f| wire::source(&f.header) == Some((sys, 1)))
                .find_map(|f| match f.msg {
                    MavMessage::HEARTBEAT(h) => Some(h.custom_mode),
                    _ => None,
                })
                .unwrap()
        })
        .collect();
    assert_eq!(last_modes, [393_216, 393_216], "OFFBOARD again");
    assert_eq!(r.report.outcome, "success");
}

/// A recorded stream of real frames, both directions.
fn recorded() -> &'static [u8] {
    static STREAM: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    STREAM.get_or_init(|| {
        let r = fly(Faults::default(), 0);
        firmware_sim::tlog::parse(r.tlog.bytes())
            .unwrap()
            .into_iter()
            .take(600)
            .flat_map(|(_, p)| p.to_vec())
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn mutated_bytes_never_panic_either_side(
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..40),
        junk in proptest::collection::vec(any::<u8>(), 0..200),
        cut in any::<usize>(),
    ) {
        let mut stream: Vec<u8> = recorded().to_vec();
        for (i, b) in flips {
            let n = stream.len();
            stream[i % n] ^= b;
        }
        let at = cut % stream.len();
        stream.splice(at..at, junk);
        let flight = homing_flight(0);
        let ep = flight.scenario.episode(0).unwrap();
        let mut fleet = Fleet::new(&ep.state, 0, Environment::default());
        let brief = flight.briefing().unwrap();
        let mut mc = HostComputer::new(Config::default(), brief, Homing);
        for (k, chunk) in stream.chunks(97).enumerate() {
            let now = k as u64 * TICK_US;
            let d = decode_datagram(chunk);
            for f in &d.frames {
                mc.handle(f, now);
                fleet.handle(f, now);
            }
            for f in mc.poll(now) {
                prop_assert!(!f.is_empty());
            }
            fleet.poll(now);
        }
    }
}

/// Attacks on the way down in lock-step (signing off): at t = 20 s, ten spoofed
/// LOCAL_POSITION_NED as 1/1 and 2/1 with time_boot_ms = 0xFFFFFFFF at a far point, and a
/// STATUSTEXT "MISSION END success step 1" from system 255.
#[derive(Default)]
struct Spoofer {
    tick: u64,
    sent: u64,
}

impl Tamper for Spoofer {
    const NAME: &'static str = "spoofer";

    fn before(&mut self, dir: Direction, datagrams: &mut Vec<Vec<u8>>) {
        if dir == Direction::Down {
            self.tick += 1;
            if self.tick == 400 {
                for _ in 0..10 {
                    for sys in [1u8, 2] {
                        let msg =
                            wire::local_position(u32::MAX, [5_000.0, 90_000.0, -5000.0], [0.0; 3]);
                        datagrams.push(wire::encode(wire::header(sys, 1, 0), &msg));
                        self.sent += 1;
                    }
                }
                let end = wire::statustext(
                    firmware_sim::mavlink::dialects::common::MavSeverity::MAV_SEVERITY_NOTICE,
                    "MISSION END success step 1",
                );
                datagrams.push(wire::encode(wire::header(255, 190, 0), &end));
                self.sent += 1;
            }
        }
    }
}

#[test]
fn spoofed_far_future_telemetry_and_a_strangers_mission_end_change_no_outcome() {
    let blob = firmware_sim::brain::default_model().expect("the shipped policy");
    let paper3 = Flight {
        computer: firmware_sim::sim::Computer::Host(Model::Blob(blob.into())),
        scenario: Scenario::resolve("paper-3").unwrap(),
        ..homing_flight(0)
    };
    let clean = sim::fly(&paper3, Attached::default()).unwrap();
    let mut link = Tampered::new(Spoofer::default(), 0);
    let attached = Attached {
        link: Some(&mut link),
        ..Attached::default()
    };
    let r = sim::fly(&paper3, attached).unwrap();
    assert_eq!(link.tamper.sent, 21);
    assert_eq!(r.computer.clock_jumps, 20, "{:?}", r.computer);
    assert_eq!(r.report.loiter_entries, 0);
    assert_eq!(
        (r.report.outcome.as_str(), r.report.steps),
        (clean.report.outcome.as_str(), clean.report.steps)
    );
    assert_eq!(r.report.setpoints_sent, clean.report.setpoints_sent);
    assert_eq!(
        sent_setpoints(r.tlog.bytes()),
        sent_setpoints(clean.tlog.bytes()),
        "not one setpoint changed"
    );
}
