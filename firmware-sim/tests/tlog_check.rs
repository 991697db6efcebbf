//! `tools/tlog_check.py` on a genuine tlog (passes) and on doctored copies whose story does
//! not hold (each fails with a one-line reason and a non-zero exit): a MISSION END from a
//! stranger, a telemetry gap beyond the 3 s failsafe, a setpoint from an unexpected sender,
//! a STATUSTEXT from a stranger, a vehicle under an autopilot no profile has, and one whose
//! HEARTBEATs say ArduPilot while it is spoken to as PX4 (what each profile must be sent
//! comes from tools/autopilots.json). Needs python3 with pymavlink (CI installs it);
//! without it the test says so and passes, as `tests/tests/train_export_fly.rs` does.

mod common;
use common::*;
use firmware_sim::mavlink::dialects::common::{MavAutopilot, MavMessage, MavSeverity};
use firmware_sim::tlog::{self, Tlog, EPOCH_US};
use firmware_sim::wire::{self, decode_datagram, SetpointFields};
use std::process::Command;

/// (exit code, stdout) of the checker on `bytes`.
fn check(name: &str, bytes: &[u8]) -> (i32, String) {
    let p = tmp(name);
    std::fs::write(&p, bytes).unwrap();
    let o = Command::new("python3")
        .arg(tool("tlog_check.py"))
        .arg(&p)
        .output()
        .expect("python3");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

/// Rebuilds a tlog from records, `edit` choosing what to keep and what to add after each.
fn doctor(records: &[(u64, &[u8])], mut edit: impl FnMut(u64, &[u8]) -> Vec<Vec<u8>>) -> Vec<u8> {
    let mut t = Tlog::new();
    for &(ts, p) in records {
        for q in edit(ts - EPOCH_US, p) {
            t.record(ts - EPOCH_US, &q);
        }
    }
    t.bytes().to_vec()
}

/// `p` again with the HEARTBEAT of vehicle `sys` saying `autopilot`; other packets as they were.
fn heartbeat_as(p: &[u8], sys: u8, autopilot: MavAutopilot) -> Vec<u8> {
    let frames = decode_datagram(p).frames;
    match frames.first() {
        Some(f) if wire::source(&f.header) == Some((sys, 1)) => match &f.msg {
            MavMessage::HEARTBEAT(h) => {
                let mut h = h.clone();
                h.autopilot = autopilot;
                wire::encode(f.header, &MavMessage::HEARTBEAT(h))
            }
            _ => p.to_vec(),
        },
        _ => p.to_vec(),
    }
}

fn is_telemetry_of(p: &[u8], sys: u8) -> bool {
    decode_datagram(p).frames.iter().any(|f| {
        matches!(f.msg, MavMessage::LOCAL_POSITION_NED(_))
            && wire::source(&f.header) == Some((sys, 1))
    })
}

#[test]
fn the_checker_passes_a_genuine_log_and_fails_each_doctored_story() {
    if !has_pymavlink_or_say("tools/tlog_check.py") {
        return;
    }
    let path = tmp("genuine.tlog");
    let o = bin()
        .arg("run")
        .args(homing())
        .args(["--transport", "memory", "--tlog", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&path).unwrap();
    let records = tlog::parse(&bytes).unwrap();
    let (code, out) = check(
        "genuine-copy.tlog",
        &doctor(&records, |_, p| vec![p.to_vec()]),
    );
    assert_eq!(code, 0, "{out}");

    let text = |s: &str| wire::statustext(MavSeverity::MAV_SEVERITY_NOTICE, s);
    let forged_sp = wire::setpoint(SetpointFields {
        time_boot_ms: 0,
        target_system: 2,
        pos_ned_m: [0.0, 0.0, -5000.0],
        vel_ned_mps: [-200.0, 0.0, 0.0],
    });
    let at = |t: u64, want: u64| t == want;
    type Edit = Box<dyn FnMut(u64, &[u8]) -> Vec<Vec<u8>>>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "stranger-mission-end",
            Box::new(move |t, p| {
                let mut v = vec![p.to_vec()];
                if at(t, 1_000_000) {
                    v.push(wire::encode(
                        wire::header(255, 190, 0),
                        &text("MISSION END success step 1"),
                    ));
                }
                v
            }),
            "not the recon autopilot",
        ),
        (
            "telemetry-gap",
            Box::new(|t, p| {
                if (20_000_000..24_000_000).contains(&t) && is_telemetry_of(p, 2) {
                    vec![]
                } else {
                    vec![p.to_vec()]
                }
            }),
            "beyond the 3 s failsafe",
        ),
        (
            "stranger-setpoint",
            Box::new(move |t, p| {
                let mut v = vec![p.to_vec()];
                if at(t, 5_000_000) {
                    v.push(wire::encode(wire::header(1, 190, 0), &forged_sp));
                }
                v
            }),
            "not the mission computer",
        ),
        (
            "stranger-statustext",
            Box::new(move |t, p| {
                let mut v = vec![p.to_vec()];
                if at(t, 2_000_000) {
                    v.push(wire::encode(wire::header(255, 190, 0), &text("hello")));
                }
                v
            }),
            "STATUSTEXT `hello` from unexpected sender",
        ),
        (
            "no-such-autopilot",
            Box::new(|_, p| vec![heartbeat_as(p, 2, MavAutopilot::MAV_AUTOPILOT_GENERIC)]),
            "autopilot 0, want 1 and 12 or 3",
        ),
        (
            "ardupilot-spoken-to-as-px4",
            Box::new(|_, p| {
                vec![heartbeat_as(
                    p,
                    2,
                    MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                )]
            }),
            "setpoints streamed to ardupilot vehicle 2",
        ),
    ];
    for (name, mut edit, want) in cases {
        let mut added = false;
        let doctored = doctor(&records, |t, p| {
            let v = edit(t, p);
            added |= v.len() != 1 || v[0] != p;
            v
        });
        assert!(added, "{name}: the doctoring changed nothing");
        let (code, out) = check(&format!("{name}.tlog"), &doctored);
        assert_eq!(code, 1, "{name}: {out}");
        assert!(
            out.lines().any(|l| l.contains("FAIL") && l.contains(want)),
            "{name}: no one-line FAIL reason with `{want}`: {out}"
        );
    }
}
