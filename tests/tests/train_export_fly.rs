//! The whole chain in one test: train a tiny policy, export it as int8, fly it in
//! firmware-sim over the in-memory link, and check that the tlog (decoded by our parser and,
//! when available, by pymavlink through tools/tlog_check.py) and the report agree.

use firmware_sim::computer::setpoint_in_envelope;
use firmware_sim::mavlink::dialects::common::MavMessage;
use firmware_sim::sim::{fly, Attached, Computer, Flight, Model};
use firmware_sim::tlog::{parse, EPOCH_US};
use firmware_sim::wire::{decode_datagram, source, statustext_str, SetpointFields};
use runtime::model::{Policy, Quantization};
use std::process::Command;
use world::scenario::Scenario;

#[test]
fn train_tiny_export_int8_fly_in_firmware_sim_and_decode_the_tlog() {
    let blob = mission_tests::tiny_int8_blob("paper-1", 3, 2);
    let policy = Policy::from_bytes(&blob).expect("the runtime accepts the exported blob");
    assert_eq!(policy.quantization(), Quantization::Int8);

    let model = Model::Blob(blob.as_slice().into());
    let flight = Flight::new(Scenario::resolve("paper-1").unwrap(), Computer::Host(model));
    let r = fly(&flight, Attached::default()).expect("flight");
    let rep = &r.report;
    assert!(rep.steps >= 1 && rep.steps <= 500, "{rep:?}");
    assert_ne!(rep.outcome, "unfinished");
    assert_eq!(rep.packets_rejected, 0);

    // Our own decoding of the tlog.
    let records = parse(r.tlog.bytes()).expect("tlog structure");
    assert_eq!(records.len() as u64, rep.tlog_records);
    assert_eq!(records[0].0, EPOCH_US);
    assert!(records.windows(2).all(|w| w[0].0 <= w[1].0));
    let last_s = (records.last().unwrap().0 - EPOCH_US) as f64 * 1e-6;
    assert!(
        (last_s - f64::from(rep.steps)).abs() < 1e-9,
        "{last_s} s vs {} steps",
        rep.steps
    );
    let (mut setpoints, mut end) = (0u64, None);
    for (_, p) in &records {
        let d = decode_datagram(p);
        assert_eq!(
            (d.frames.len(), d.skipped_bytes),
            (1, 0),
            "one clean frame per record"
        );
        let f = &d.frames[0];
        match &f.msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => {
                setpoints += 1;
                assert_eq!(source(&f.header), Some((1, 191)));
                assert_eq!((s.type_mask.bits(), s.coordinate_frame as u32), (3520, 1));
                assert!(setpoint_in_envelope(&SetpointFields {
                    time_boot_ms: s.time_boot_ms,
                    target_system: s.target_system,
                    pos_ned_m: [s.x, s.y, s.z],
                    vel_ned_mps: [s.vx, s.vy, s.vz],
                }));
            }
            MavMessage::STATUSTEXT(t) if statustext_str(t).starts_with("MISSION END") => {
                end = Some(statustext_str(t));
            }
            _ => {}
        }
    }
    assert_eq!(setpoints, rep.setpoints_sent);
    assert_eq!(
        end.as_deref(),
        Some(format!("MISSION END {} step {}", rep.outcome, rep.steps).as_str())
    );

    // pymavlink's decoding of the same bytes (tools/tlog_check.py).
    let dir = std::env::temp_dir().join(format!("mission-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (tlog, json) = (dir.join("e2e.tlog"), dir.join("e2e.json"));
    std::fs::write(&tlog, r.tlog.bytes()).unwrap();
    std::fs::write(&json, serde_json::to_vec(rep).unwrap()).unwrap();
    let has_pymavlink = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .status()
        .is_ok_and(|s| s.success());
    if !has_pymavlink {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have pymavlink (tools/ci-deps installs it)"
        );
        eprintln!("pymavlink not installed: skipping the tools/tlog_check.py part");
        return;
    }
    let check = concat!(env!("CARGO_MANIFEST_DIR"), "/../tools/tlog_check.py");
    let out = Command::new("python3")
        .arg(check)
        .arg(&tlog)
        .arg("--report")
        .arg(&json)
        .output()
        .expect("run tools/tlog_check.py");
    assert!(
        out.status.success(),
        "tlog_check failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
