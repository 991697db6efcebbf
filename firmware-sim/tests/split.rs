//! Split mode end to end (two processes over UDP loopback) under attack, with signing off:
//! a stranger's MISSION END, spoofed far-future telemetry, forged setpoints and a heartbeat
//! sender trying to steal the vehicles' replies, garbage; a SIGKILLed
//! companion's streamed tlog; `--speedup` honoured; bad flags refused. Every process is
//! waited for with a deadline and killed on expiry: no test can hang.

mod common;
use common::*;
use firmware_sim::mavlink::dialects::common::{MavMessage, MavSeverity};
use firmware_sim::wire::{self, decode_datagram, SetpointFields};
use std::net::UdpSocket;
use std::time::Duration;

fn tlog_frames(path: &std::path::Path) -> Vec<wire::Frame> {
    let bytes = std::fs::read(path).unwrap();
    firmware_sim::tlog::parse(&bytes)
        .expect("the tlog parses")
        .into_iter()
        .flat_map(|(_, p)| decode_datagram(p).frames)
        .collect()
}

fn frame(sys: u8, comp: u8, msg: &MavMessage) -> Vec<u8> {
    wire::encode(wire::header(sys, comp, 0), msg)
}

#[test]
fn split_mode_survives_spoofing_forgery_and_garbage_without_signing() {
    let (vp, cp) = (free_port(), free_port());
    let (vaddr, caddr) = (format!("127.0.0.1:{vp}"), format!("127.0.0.1:{cp}"));
    let speed = "25";
    let vehicles = homing_side(speed, &["vehicles", "--listen", &vaddr, "--json"]);
    let ctlog = tmp("attacked-companion.tlog");
    let companion = homing_side(
        speed,
        &[
            "companion",
            "--connect",
            &vaddr,
            "--bind",
            &caddr,
            "--json",
            "--tlog",
            ctlog.to_str().unwrap(),
        ],
    );
    // Let them pair, then attack from another socket for about 3 s of wall time (75 s
    // simulated), a bounded number of datagrams.
    std::thread::sleep(Duration::from_millis(800));
    let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
    evil.set_nonblocking(true).unwrap();
    let mission_end = wire::statustext(
        MavSeverity::MAV_SEVERITY_NOTICE,
        "MISSION END success step 1",
    );
    let spoof = wire::local_position(u32::MAX, [5_000.0, 90_000.0, -5000.0], [0.0; 3]);
    let forged = wire::setpoint(SetpointFields {
        time_boot_ms: 0,
        target_system: 2,
        pos_ned_m: [0.0, 0.0, -5000.0],
        vel_ned_mps: [-200.0, 0.0, 0.0],
    });
    let heartbeat = wire::companion_heartbeat();
    let (mut sent, mut stolen) = (0u64, 0u64);
    let mut buf = [0u8; 2048];
    for k in 0..300u32 {
        let to_companion = [
            frame(255, 190, &mission_end), // a stranger's mission end
            frame(1, 1, &mission_end),     // the recon's ids, from the wrong address
            frame(1, 1, &spoof),           // far-future telemetry
            frame(2, 1, &spoof),
            b"\xfd\x09garbage".to_vec(),
        ];
        for d in &to_companion {
            evil.send_to(d, &caddr).unwrap();
        }
        // Forged setpoints, and a hello to steal the vehicles' replies.
        let mut to_vehicles = vec![frame(1, 191, &forged), frame(1, 191, &heartbeat)];
        if k % 3 == 0 {
            to_vehicles.push(vec![0x55; 40]);
        }
        for d in &to_vehicles {
            evil.send_to(d, &vaddr).unwrap();
        }
        sent += (to_companion.len() + to_vehicles.len()) as u64;
        while let Ok(n) = evil.recv(&mut buf) {
            stolen += u64::from(n > 0);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let c = report(companion, Duration::from_secs(60), "companion");
    let v = report(vehicles, Duration::from_secs(30), "vehicles");
    while let Ok(n) = evil.recv(&mut buf) {
        stolen += u64::from(n > 0);
    }
    assert_eq!(stolen, 0, "the vehicles answered the heartbeat sender");
    // The mission was flown to its real end: the homing brain reaches the target on open sky.
    assert_eq!(v["outcome"], "success", "{v}");
    assert!(v["steps"].as_u64().unwrap() > 300, "{v}");
    let end = c["mission_end"].as_str().unwrap_or_default();
    assert!(
        end.starts_with("MISSION END success step") && !end.ends_with(" step 1"),
        "{c}"
    );
    assert!(
        c["sim_time_s"].as_f64().unwrap() > 300.0,
        "the companion did not stop early: {c}"
    );
    // Everything from the attacker was counted, none of it acted on.
    assert!(v["foreign_datagrams"].as_u64().unwrap() >= 600, "{v}");
    assert!(v["garbage_datagrams"].as_u64().unwrap() >= 100, "{v}");
    assert!(
        c["inbound"]["foreign_datagrams"].as_u64().unwrap() >= 1_500,
        "{c}"
    );
    assert!(
        c["inbound"]["garbage_datagrams"].as_u64().unwrap() >= 300,
        "{c}"
    );
    assert_eq!(c["loiter_entries"], 0, "{c}");
    // No forged setpoint was obeyed: the vehicles took at most what the companion sent
    // (a vehicle failsafe here would be the machine's scheduling at this speed-up, not an
    // attack, so it is not asserted on).
    assert!(
        v["setpoints_accepted"].as_u64().unwrap() <= c["setpoints_sent"].as_u64().unwrap(),
        "{v} {c}"
    );
    assert_eq!(v["packets_rejected"], 0, "{v}");
    assert!(sent > 2_000);
    // The companion's telemetry is intact: about 20 Hz from each vehicle for the whole flight.
    let sim_s = v["sim_time_s"].as_f64().unwrap();
    let frames = tlog_frames(&ctlog);
    let telemetry = frames
        .iter()
        .filter(|f| matches!(f.msg, MavMessage::LOCAL_POSITION_NED(_)))
        .count() as f64;
    assert!(
        telemetry > 0.9 * 40.0 * sim_s,
        "{telemetry} telemetry samples in {sim_s} s"
    );
    assert!(
        frames
            .iter()
            .all(|f| wire::source(&f.header) != Some((255, 190))),
        "a stranger's frame is in the companion's log"
    );
}

#[test]
fn an_explicit_companion_address_is_the_only_one_paired_even_if_a_stranger_says_hello_first() {
    let (vp, cp) = (free_port(), free_port());
    let (vaddr, caddr) = (format!("127.0.0.1:{vp}"), format!("127.0.0.1:{cp}"));
    let vehicles = homing_side(
        "20",
        &[
            "vehicles",
            "--listen",
            &vaddr,
            "--companion",
            &caddr,
            "--duration",
            "5",
            "--json",
        ],
    );
    let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
    evil.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let hello = frame(1, 191, &wire::companion_heartbeat());
    std::thread::sleep(Duration::from_millis(300)); // the vehicles bind their socket
    for _ in 0..10 {
        evil.send_to(&hello, &vaddr).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut buf = [0u8; 2048];
    assert!(
        evil.recv(&mut buf).is_err(),
        "the vehicles paired with the stranger"
    );
    let companion = homing_side(
        "20",
        &[
            "companion",
            "--connect",
            &vaddr,
            "--bind",
            &caddr,
            "--duration",
            "5",
            "--json",
        ],
    );
    let c = report(companion, Duration::from_secs(30), "companion");
    let v = report(vehicles, Duration::from_secs(10), "vehicles");
    assert_eq!(v["companion"], caddr.as_str(), "{v}");
    // (the first hellos may come before the vehicles bound their socket)
    assert!(v["foreign_datagrams"].as_u64().unwrap() >= 5, "{v}");
    assert!(c["decisions"].as_u64().unwrap() >= 3, "{c}");
    assert!(evil.recv(&mut buf).is_err(), "a reply went to the stranger");
}

#[test]
fn a_sigkilled_companion_leaves_a_readable_tlog_up_to_that_moment() {
    let vp = free_port();
    let vaddr = format!("127.0.0.1:{vp}");
    let vehicles = homing_side(
        "20",
        &["vehicles", "--listen", &vaddr, "--duration", "60", "--json"],
    );
    let ctlog = tmp("killed-companion.tlog");
    let mut companion = homing_side(
        "20",
        &[
            "companion",
            "--connect",
            &vaddr,
            "--tlog",
            ctlog.to_str().unwrap(),
        ],
    );
    std::thread::sleep(Duration::from_millis(1500));
    companion.kill().unwrap(); // SIGKILL
    let _ = companion.wait();
    let frames = tlog_frames(&ctlog);
    assert!(frames.len() > 200, "{} frames", frames.len());
    assert!(frames
        .iter()
        .any(|f| matches!(f.msg, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_))));
    let v = finish(vehicles, Duration::from_secs(30), "vehicles");
    assert!(v.status.success());
}

#[test]
fn split_mode_at_speedup_ten_flies_to_the_end_and_reports_its_pace() {
    let vaddr = format!("127.0.0.1:{}", free_port());
    let vehicles = homing_side(
        "10",
        &["vehicles", "--listen", &vaddr, "--duration", "20", "--json"],
    );
    let companion = homing_side(
        "10",
        &[
            "companion",
            "--connect",
            &vaddr,
            "--duration",
            "20",
            "--json",
        ],
    );
    let c = report(companion, Duration::from_secs(30), "companion");
    let v = report(vehicles, Duration::from_secs(10), "vehicles");
    // Counts, not timings (the speedup and drift reached are measured and reported, see
    // docs/firmware-sim.md, not asserted: a loaded machine must not fail a test): both sides
    // fly the whole 20 s and report what they measured.
    assert_eq!(v["sim_time_s"].as_f64().unwrap().round(), 20.0, "{v}");
    assert!(c["decisions"].as_u64().unwrap() >= 10, "{c}");
    for side in [&v, &c] {
        assert!(side["speedup_achieved"].as_f64().unwrap() > 0.0, "{side}");
        assert!(side["drift_max_ms"].as_i64().is_some(), "{side}");
    }
}

#[test]
fn bad_split_flags_are_one_line_errors() {
    let cases: [(&[&str], &str); 8] = [
        (&["vehicles", "--wait", "nan"], "--wait"),
        (&["vehicles", "--wait", "inf"], "--wait"),
        (&["companion", "--wait=-1"], "--wait"),
        (&["vehicles", "--transport", "memory"], "--transport memory"),
        (
            &["companion", "--transport", "memory"],
            "--transport memory",
        ),
        (&["vehicles", "--listen", "0.0.0.0:14599"], "--allow-remote"),
        (&["companion", "--bind", "0.0.0.0:0"], "--allow-remote"),
        (&["vehicles", "--companion", "10.1.2.3:5"], "--allow-remote"),
    ];
    for (args, want) in cases {
        let o = finish(spawn(args), Duration::from_secs(10), &format!("{args:?}"));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(e.contains(want), "{args:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{args:?}: {e}");
    }
}
