//! MAVLink 2 signing end to end: a signed lock-step mission flies exactly like the unsigned
//! one; hostile traffic on a signed link (forged with a wrong key, replayed genuine frames,
//! unsigned frames) in both directions is counted by kind and never acted on; the binary's
//! `--signing-key`, its errors, the GCS mirror and the tlog keep the signatures.
//! Loopback only, bounded counts and time.

mod common;
use common::*;
use firmware_sim::brain::Homing;
use firmware_sim::link::{Direction, FaultStats, Faults, Link, LinkError, MemoryLink};
use firmware_sim::mavlink::dialects::common::{
    MavSeverity, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, STATUSTEXT_DATA,
};
use firmware_sim::signing::{Refusals, SecretKey};
use firmware_sim::sim::{run_signed, RunConfig, RunResult};
use firmware_sim::wire::{decode_datagram, SetpointFields};
use firmware_sim::world::Environment;
use mission_computer::frame::encode_signed;
use mission_computer::signing::{Signing, SigningConfig};
use world::scenario::Scenario;

const KEY: SecretKey = SecretKey::new([0x3C; 32]);
const WRONG: SecretKey = SecretKey::new([0x3D; 32]);

fn cfg() -> RunConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/open-sky.toml");
    RunConfig {
        scenario: Scenario::resolve(path).expect("open-sky scenario"),
        seed: 3,
        env: Environment {
            seed: 3,
            ..Environment::default()
        },
        realtime: false,
    }
}

fn fly(link: &mut dyn Link, key: Option<SecretKey>) -> RunResult {
    run_signed(&cfg(), Homing, link, None, key).expect("run")
}

#[test]
fn a_signed_mission_has_the_unsigned_outcome_and_decisions() {
    let plain = fly(&mut MemoryLink::new(Faults::default(), 3).unwrap(), None);
    let signed = fly(
        &mut MemoryLink::new(Faults::default(), 3).unwrap(),
        Some(KEY),
    );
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

/// A link that adds hostile frames to what a memory link carries, both ways.
struct Hostile {
    inner: MemoryLink,
    forger: Signing,
    tick: u64,
    genuine_down: Vec<Vec<u8>>,
    genuine_up: Vec<Vec<u8>>,
    injected_down: Refusals,
    injected_up: Refusals,
}

impl Hostile {
    fn new() -> Hostile {
        Hostile {
            inner: MemoryLink::new(Faults::default(), 3).unwrap(),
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
        }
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
        let seq = self.tick as u8;
        let mut out = Vec::new();
        for sys in [1u8, 2] {
            out.push(
                encode_signed(sys, 1, seq, &far, &mut self.forger, now_us)
                    .raw_bytes()
                    .to_vec(),
            );
            out.push(
                mission_computer::frame::encode(sys, 1, seq, &far)
                    .raw_bytes()
                    .to_vec(),
            );
        }
        out.push(
            encode_signed(1, 1, seq, &end, &mut self.forger, now_us)
                .raw_bytes()
                .to_vec(),
        );
        out.push(
            mission_computer::frame::encode(1, 1, seq, &end)
                .raw_bytes()
                .to_vec(),
        );
        out.push(
            encode_signed(2, 1, seq, &hb, &mut self.forger, now_us)
                .raw_bytes()
                .to_vec(),
        );
        out.push(
            mission_computer::frame::encode(2, 1, seq, &hb)
                .raw_bytes()
                .to_vec(),
        );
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
            let seq = self.tick as u8;
            out.push(
                encode_signed(1, 191, seq, &sp, &mut self.forger, now_us)
                    .raw_bytes()
                    .to_vec(),
            );
            out.push(
                mission_computer::frame::encode(1, 191, seq, &sp)
                    .raw_bytes()
                    .to_vec(),
            );
        }
        self.injected_up.bad_signature += 2;
        self.injected_up.unsigned += 2;
        out
    }
}

impl Link for Hostile {
    fn carry(
        &mut self,
        dir: Direction,
        datagrams: Vec<Vec<u8>>,
    ) -> Result<Vec<Vec<u8>>, LinkError> {
        let mut out = self.inner.carry(dir, datagrams)?;
        let now_us = self.tick * firmware_sim::sim::TICK_US;
        // Hostile from tick 10 to 210 (0.5 s .. 10.5 s simulated): 200 ticks of each kind.
        let active = (10..210).contains(&self.tick);
        match dir {
            Direction::Down => {
                if active {
                    // Replay two genuine telemetry frames heard at least a tick ago.
                    for f in self.genuine_down.iter().rev().skip(8).take(2) {
                        out.push(f.clone());
                        self.injected_down.replay += 1;
                    }
                    out.extend(self.towards_computer(now_us));
                } else {
                    self.genuine_down.extend(out.iter().cloned());
                }
            }
            Direction::Up => {
                if active {
                    for f in self.genuine_up.iter().rev().skip(4).take(2) {
                        out.push(f.clone());
                        self.injected_up.replay += 1;
                    }
                    out.extend(self.towards_vehicles(now_us));
                } else {
                    self.genuine_up.extend(out.iter().cloned());
                }
                self.tick += 1;
            }
        }
        Ok(out)
    }
    fn fault_stats(&self) -> (FaultStats, FaultStats) {
        self.inner.fault_stats()
    }
    fn name(&self) -> &'static str {
        "hostile"
    }
}

#[test]
fn forged_replayed_and_unsigned_frames_are_counted_by_kind_and_never_acted_on() {
    let clean = fly(
        &mut MemoryLink::new(Faults::default(), 3).unwrap(),
        Some(KEY),
    );
    let mut link = Hostile::new();
    let hostile = fly(&mut link, Some(KEY));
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
    assert!(link.injected_down.replay >= 200 && link.injected_up.replay >= 200);
    assert_eq!(h.refused_by_computer, link.injected_down);
    assert_eq!(h.refused_by_vehicles, link.injected_up);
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
fn genuine_track(r: &RunResult) -> Vec<(u32, u32, u32, u32)> {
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
    let scen = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/open-sky.toml");
    let json = |extra: &[&str]| -> serde_json::Value {
        let o = bin()
            .args(["run", "--model", "homing", "--scenario", scen, "--json"])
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
                .args([
                    cmd,
                    "--model",
                    "homing",
                    "--scenario",
                    scen,
                    "--signing-key",
                    file.to_str().unwrap(),
                ])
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
    let scen = open_sky();
    let addr = format!("127.0.0.1:{}", free_port());
    let common = [
        "--model",
        "homing",
        "--scenario",
        scen,
        "--speedup",
        "20",
        "--duration",
        "6",
    ];
    let vehicles = bin()
        .args([
            "vehicles",
            "--listen",
            &addr,
            "--json",
            "--signing-key",
            &key,
        ])
        .args(common)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let tlog = tmp("split-signed.tlog");
    let companion = bin()
        .args([
            "companion",
            "--connect",
            &addr,
            "--signing-key",
            &key,
            "--tlog",
            tlog.to_str().unwrap(),
        ])
        .args(common)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&companion.stdout).into_owned();
    assert!(
        companion.status.success(),
        "{}",
        String::from_utf8_lossy(&companion.stderr)
    );
    let v = vehicles.wait_with_output().unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let report: serde_json::Value = serde_json::from_slice(&v.stdout).unwrap();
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
