//! MAVLink 2 signing end to end: a signed lock-step mission flies exactly like the unsigned
//! one; hostile traffic on a signed link (forged with a wrong key, replayed genuine frames,
//! unsigned frames) in both directions is counted by kind and never acted on; the binary's
//! `--signing-key`, its errors, the GCS mirror and the tlog keep the signatures.
//! Loopback only, bounded counts and time.

mod common;
use common::*;
use firmware_sim::link::Direction;
use firmware_sim::mavlink::dialects::common::{
    MavSeverity, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, STATUSTEXT_DATA,
};
use firmware_sim::mavlink::MessageData;
use firmware_sim::signing::{Refusals, SecretKey};
use firmware_sim::sim::{self, Attached, Debrief, Flight};
use firmware_sim::wire::{decode_datagram, SetpointFields};
use mission_computer::frame::{encode, encode_signed};
use mission_computer::signing::{Signing, SigningConfig};
use std::time::Duration;

const KEY: SecretKey = SecretKey::new([0x3C; 32]);
const WRONG: SecretKey = SecretKey::new([0x3D; 32]);

/// The homing flight of seed 3 over a clean memory link, signed with `signing`.
fn flight(signing: Option<SecretKey>) -> Flight {
    Flight {
        signing,
        ..homing_flight(3)
    }
}

fn fly(signing: Option<SecretKey>) -> Debrief {
    sim::fly(&flight(signing), Attached::default()).expect("run")
}

#[test]
fn a_signed_mission_has_the_unsigned_outcome_and_decisions() {
    let plain = fly(None);
    let signed = fly(Some(KEY));
    let (p, s) = (&plain.report, &signed.report);
    assert_eq!(p.outcome, "success");
    assert_eq!(
        (&s.outcome, s.steps, s.setpoints_sent),
        (&p.outcome, p.steps, p.setpoints_sent)
    );
    assert_eq!(
        (s.exposed_steps, s.ring_steps, s.loiter_entries),
        (p.exposed_steps, p.ring_steps, p.loiter_entries)
    );
    assert!(s.signed && !p.signed);
    assert_eq!(s.refused_by_computer, Refusals::default());
    assert_eq!(s.refused_by_vehicles, Refusals::default());
    assert_eq!(
        signed.computer.signing.accepted,
        plain.computer.parser.frames
    );
    // Every frame in the signed tlog is signed, and 13 bytes longer than its unsigned twin.
    let records =
        |t: &firmware_sim::tlog::Tlog| firmware_sim::tlog::parse(t.bytes()).unwrap().len();
    assert_eq!(records(&signed.tlog), records(&plain.tlog));
    assert_eq!(
        signed.tlog.bytes().len(),
        plain.tlog.bytes().len() + 13 * records(&plain.tlog)
    );
    for (_, p) in firmware_sim::tlog::parse(signed.tlog.bytes()).unwrap() {
        assert_eq!(p[2] & 1, 1, "unsigned frame in a signed tlog");
    }
}

/// Adds hostile frames to what the link carries, both ways.
struct Hostile {
    forger: Signing,
    tick: u64,
    genuine_down: Vec<Vec<u8>>,
    genuine_up: Vec<Vec<u8>>,
    injected_down: Refusals,
    injected_up: Refusals,
}

impl Hostile {
    fn link() -> Tampered<Hostile> {
        let hostile = Hostile {
            forger: Signing::new(SigningConfig {
                key: WRONG,
                link_id: 2,
                unix_start_us: Some(firmware_sim::sim::unix_now_us()),
            }),
            tick: 0,
            genuine_down: Vec::new(),
            genuine_up: Vec::new(),
            injected_down: Refusals::default(),
            injected_up: Refusals::default(),
        };
        Tampered::new(hostile, 3)
    }

    /// `msg` from `sys`/`comp` twice: signed with the wrong key, and unsigned.
    fn forged_and_unsigned<D: MessageData>(
        &mut self,
        sys: u8,
        comp: u8,
        msg: &D,
        now_us: u64,
    ) -> [Vec<u8>; 2] {
        let seq = self.tick as u8;
        [
            encode_signed(sys, comp, seq, msg, &mut self.forger, now_us)
                .raw_bytes()
                .to_vec(),
            encode(sys, comp, seq, msg).raw_bytes().to_vec(),
        ]
    }

    fn towards_computer(&mut self, now_us: u64) -> Vec<Vec<u8>> {
        let far = LOCAL_POSITION_NED_DATA {
            time_boot_ms: u32::MAX,
            x: 95_000.0,
            y: 5_000.0,
            z: -5000.0,
            vx: 0.0,
            vy: 150.0,
            vz: 0.0,
        };
        let end = STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_NOTICE,
            text: "MISSION END success step 1 FORGED".into(),
        };
        let hb = match firmware_sim::vehicle::heartbeat(mission_computer::Autopilot::Px4, 0, false)
        {
            firmware_sim::mavlink::dialects::common::MavMessage::HEARTBEAT(h) => h,
            _ => HEARTBEAT_DATA::default(),
        };
        let mut out = Vec::new();
        for sys in [1u8, 2] {
            out.extend(self.forged_and_unsigned(sys, 1, &far, now_us));
        }
        out.extend(self.forged_and_unsigned(1, 1, &end, now_us));
        out.extend(self.forged_and_unsigned(2, 1, &hb, now_us));
        self.injected_down.bad_signature += 4;
        self.injected_down.unsigned += 4;
        out
    }

    fn towards_vehicles(&mut self, now_us: u64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        for target_system in [1u8, 2] {
            let sp = mission_computer::computer::setpoint(&SetpointFields {
                time_boot_ms: (now_us / 1000) as u32,
                target_system,
                // Back to the south-west corner, southbound: obeyed, it would turn them round.
                pos_ned_m: [1_000.0, 1_000.0, -5000.0],
                vel_ned_mps: [-200.0, 0.0, 0.0],
            });
            out.extend(self.forged_and_unsigned(1, 191, &sp, now_us));
        }
        self.injected_up.bad_signature += 2;
        self.injected_up.unsigned += 2;
        out
    }
}

impl Tamper for Hostile {
    const NAME: &'static str = "hostile";

    fn after(&mut self, dir: Direction, out: &mut Vec<Vec<u8>>) {
        let now_us = self.tick * firmware_sim::sim::TICK_US;
        // Hostile from tick 10 to 210 (0.5 s .. 10.5 s simulated): 200 ticks of each kind.
        let active = (10..210).contains(&self.tick);
        // Genuine frames heard at least a tick ago: telemetry 8 frames back, setpoints 4.
        let (genuine, injected, back) = match dir {
            Direction::Down => (&mut self.genuine_down, &mut self.injected_down, 8),
            Direction::Up => (&mut self.genuine_up, &mut self.injected_up, 4),
        };
        if active {
            // Replay two of them, then the forged and unsigned frames.
            for f in genuine.iter().rev().skip(back).take(2) {
                out.push(f.clone());
                injected.replay += 1;
            }
            out.extend(match dir {
                Direction::Down => self.towards_computer(now_us),
                Direction::Up => self.towards_vehicles(now_us),
            });
        } else {
            genuine.extend(out.iter().cloned());
        }
        if dir == Direction::Up {
            self.tick += 1;
        }
    }
}

#[test]
fn forged_replayed_and_unsigned_frames_are_counted_by_kind_and_never_acted_on() {
    let clean = fly(Some(KEY));
    let mut link = Hostile::link();
    let attached = Attached {
        link: Some(&mut link),
        ..Attached::default()
    };
    let hostile = sim::fly(&flight(Some(KEY)), attached).expect("run");
    let (c, h) = (&clean.report, &hostile.report);
    assert_eq!(c.outcome, "success");
    assert_eq!(
        (&h.outcome, h.steps, h.setpoints_sent),
        (&c.outcome, c.steps, c.setpoints_sent)
    );
    assert_eq!(
        (h.exposed_steps, h.loiter_entries, h.failsafe_events),
        (c.exposed_steps, c.loiter_entries, c.failsafe_events)
    );
    // Every hostile frame refused, each under its kind, on both sides.
    let injected = &link.tamper;
    assert!(injected.injected_down.replay >= 200 && injected.injected_up.replay >= 200);
    assert_eq!(h.refused_by_computer, injected.injected_down);
    assert_eq!(h.refused_by_vehicles, injected.injected_up);
    // The vehicles obeyed only genuine setpoints: they flew exactly the clean run's track
    // (the simulation is deterministic), as their own telemetry in the tlog shows.
    let track = genuine_track(&hostile);
    assert_eq!(track.len(), genuine_track(&clean).len());
    assert!(
        track == genuine_track(&clean),
        "the vehicles' track differs under attack"
    );
    assert_eq!(h.fl_km, c.fl_km);
    assert!(
        !hostile.events.iter().any(|e| e.contains("FORGED")),
        "{:?}",
        hostile.events
    );
    assert_eq!(
        hostile.computer.stale, clean.computer.stale,
        "no forged sample reached the tracks"
    );
}

/// The vehicles' reported positions in a run's tlog, leaving out the forged ones and the
/// replays (byte-identical to a frame logged before).
fn genuine_track(r: &Debrief) -> Vec<(u32, u32, u32, u32)> {
    let mut seen = std::collections::HashSet::new();
    firmware_sim::tlog::parse(r.tlog.bytes())
        .unwrap()
        .into_iter()
        .filter(|(_, p)| seen.insert(p.to_vec()))
        .flat_map(|(_, p)| decode_datagram(p).frames)
        .filter_map(|f| match f.msg {
            firmware_sim::mavlink::dialects::common::MavMessage::LOCAL_POSITION_NED(d)
                if d.time_boot_ms != u32::MAX =>
            {
                Some((
                    f.header.system_id,
                    d.time_boot_ms,
                    d.x.to_bits(),
                    d.y.to_bits(),
                ))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn the_binary_signs_with_a_key_file_and_names_a_bad_one_without_its_content() {
    let key = tmp("k.hex");
    std::fs::write(&key, format!("{}\n", "c3".repeat(32))).unwrap();
    let json = |extra: &[&str]| -> serde_json::Value {
        let o = bin()
            .arg("run")
            .args(homing())
            .arg("--json")
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let tlog = tmp("signed.tlog");
    let gcs = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let gcs_addr = format!("udpout:{}", gcs.local_addr().unwrap());
    let s = json(&[
        "--signing-key",
        key.to_str().unwrap(),
        "--tlog",
        tlog.to_str().unwrap(),
        "--gcs",
        &gcs_addr,
    ]);
    let u = json(&[]);
    assert_eq!((&s["outcome"], &s["steps"]), (&u["outcome"], &u["steps"]));
    assert_eq!(s["signed"], true);
    assert_eq!(s["refused_by_computer"]["unsigned"], 0);
    let bytes = std::fs::read(&tlog).unwrap();
    let recs = firmware_sim::tlog::parse(&bytes).unwrap();
    assert!(!recs.is_empty() && recs.iter().all(|(_, p)| p[2] & 1 == 1));
    // The ground station got signed frames, as logged.
    gcs.set_nonblocking(true).unwrap();
    let mut buf = [0u8; 2048];
    let mut mirrored = 0;
    while let Ok(n) = gcs.recv(&mut buf) {
        for f in decode_datagram(&buf[..n]).frames {
            assert_eq!(f.bytes[2] & 1, 1, "unsigned frame mirrored");
            mirrored += 1;
        }
    }
    assert!(mirrored >= 50, "{mirrored}");
    // Bad key files: one line naming the file and the problem, never the content.
    let short = tmp("short.hex");
    std::fs::write(&short, "c3c3c3c3deadbeef").unwrap();
    let nothex = tmp("nothex.hex");
    std::fs::write(&nothex, "g".repeat(64)).unwrap();
    let missing = tmp("missing.hex");
    for (file, want) in [
        (&short, "64 hex"),
        (&nothex, "not a hex digit"),
        (&missing, "No such file"),
    ] {
        for cmd in ["run", "eval", "vehicles", "companion"] {
            let o = bin()
                .arg(cmd)
                .args(homing())
                .args(["--signing-key", file.to_str().unwrap()])
                .args(if cmd == "vehicles" || cmd == "companion" {
                    &["--wait", "0.1"][..]
                } else {
                    &[][..]
                })
                .output()
                .unwrap();
            let e = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{cmd} {file:?}");
            assert!(
                e.contains(file.file_name().unwrap().to_str().unwrap()) && e.contains(want),
                "{cmd}: {e}"
            );
            assert!(
                !e.contains("deadbeef") && !e.contains("gggg"),
                "{cmd}: key content in {e}"
            );
            assert_eq!(e.trim().lines().count(), 1, "{cmd}: {e}");
        }
    }
}

#[test]
fn split_mode_signs_both_ways_and_the_companion_refuses_nothing_genuine() {
    // Real time sped up 20x for a few simulated seconds, both processes with the key.
    let key = tmp("split.hex");
    std::fs::write(&key, "5e".repeat(32)).unwrap();
    let key = key.to_str().unwrap().to_string();
    let addr = format!("127.0.0.1:{}", free_port());
    let signed = ["--signing-key", key.as_str(), "--duration", "6"];
    let vehicles = homing_side(
        "20",
        &[&["vehicles", "--listen", &addr, "--json"][..], &signed].concat(),
    );
    let tlog = tmp("split-signed.tlog");
    let tlog_flag = ["--tlog", tlog.to_str().unwrap()];
    let companion = homing_side(
        "20",
        &[&["companion", "--connect", &addr][..], &signed, &tlog_flag].concat(),
    );
    let companion = finish(companion, Duration::from_secs(60), "companion");
    let out = String::from_utf8_lossy(&companion.stdout).into_owned();
    assert!(
        companion.status.success(),
        "{}",
        String::from_utf8_lossy(&companion.stderr)
    );
    let report = report(vehicles, Duration::from_secs(30), "vehicles");
    assert_eq!(report["signed"], true);
    assert!(
        report["setpoints_accepted"].as_u64().unwrap() > 50,
        "{report}"
    );
    let refused = &report["refused_by_vehicles"];
    assert_eq!(refused["unsigned"], 0, "{report}");
    assert_eq!(refused["bad_signature"], 0, "{report}");
    // The hellos and the computer share one stream: its clock starts past theirs.
    assert_eq!(refused["replay"], 0, "{report}");
    assert_eq!(refused["stale"], 0, "{report}");
    assert!(out.contains("signed: refused 0 "), "{out}");
    let bytes = std::fs::read(&tlog).unwrap();
    let recs = firmware_sim::tlog::parse(&bytes).unwrap();
    assert!(recs.len() > 100 && recs.iter().all(|(_, p)| p[2] & 1 == 1));
}
