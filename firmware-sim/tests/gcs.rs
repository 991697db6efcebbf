//! A ground station on the `--gcs` mirror, end to end on loopback: pymavlink plays
//! MAVProxy's part (`tools/gcs_check.py`) against `run --realtime`: both vehicles'
//! parameters downloaded with no request timeout, one read, one set and echoed,
//! AUTOPILOT_VERSION both ways, an unsupported command, an empty mission. Needs python3 with
//! pymavlink (CI installs it); without it that test says so and passes, as
//! `tests/tlog_check.rs` does. Every process is waited for with a deadline and killed on
//! expiry. The same check against split-mode `vehicles`, pymavlink paired as the mission
//! computer (requests are answered from the paired address only). Also: a ground station
//! that only listens leaves the lock-step tlog byte-identical.

mod common;
use common::*;
use std::net::UdpSocket;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

/// `tools/gcs_check.py` (with `check_args`) on the mirror of a `run --realtime` of the
/// homing flight (with `run_args`); the run is stopped once the check is done (the mission
/// would go on in real time for minutes) and must still have been running.
fn on_the_mirror(run_args: &[&str], check_args: &[&str]) -> Output {
    let port = free_port();
    let mut sim = bin()
        .args(["run", "--realtime"])
        .args(homing())
        .args(run_args)
        .args(["--transport", "memory", "--json"])
        .args(["--gcs", &format!("udpout:127.0.0.1:{port}")])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn firmware-sim");
    let check = Command::new("python3")
        .arg(tool("gcs_check.py"))
        .arg(format!("udpin:127.0.0.1:{port}"))
        .args(check_args)
        .args(["--timeout", "3", "--connect-timeout", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    let o = finish(check, Duration::from_secs(90), "tools/gcs_check.py");
    let still_running = sim.try_wait().unwrap().is_none();
    let _ = sim.kill();
    let _ = sim.wait();
    assert!(still_running, "firmware-sim run stopped early");
    o
}

#[test]
fn pymavlink_as_mavproxy_gets_every_answer_from_the_mirror() {
    if !has_pymavlink_or_say("tools/gcs_check.py") {
        return;
    }
    check_report(&on_the_mirror(&[], &[]));
}

#[test]
fn a_ground_station_map_shows_arduplane_vehicles_at_their_true_positions() {
    if !has_pymavlink_or_say("tools/gcs_check.py") {
        return;
    }
    let o = on_the_mirror(
        &["--autopilot", "ardupilot", "--home", "47.397742,8.545594"],
        &["--telemetry-only"],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
    for sys in ["1", "2"] {
        let t = &v["vehicles"][sys]["telemetry"];
        assert_eq!(
            t["home"],
            serde_json::json!([473_977_420, 85_455_940]),
            "{v}"
        );
        assert!(t["position_error_m"].as_f64().unwrap() < 1.0, "{v}");
        assert!(t["groundspeed_error_mps"].as_f64().unwrap() < 1.0, "{v}");
        assert_eq!(t["landed_state"], 2, "{v}");
        assert_eq!(t["attitude_interval_us"], 500_000, "{v}");
    }
}

fn check_report(o: &Output) {
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "gcs_check failed: {out} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
    assert_eq!(v["timeouts"], 0, "{v}");
    for sys in ["1", "2"] {
        let veh = &v["vehicles"][sys];
        // PX4's table: COM_OF_LOSS_T, FW_AIRSPD_MIN/MAX, FW_Y_RMAX, FW_R_LIM, NPFG_PERIOD/DAMPING.
        assert_eq!(veh["param_count"], 7, "{v}");
        assert_eq!(veh["params"]["FW_R_LIM"], 50.0, "{v}");
        assert_eq!(veh["params"]["COM_OF_LOSS_T"], 3.0, "{v}");
        assert_eq!(veh["params"]["FW_AIRSPD_MAX"], 200.0, "{v}");
        assert_eq!(veh["set_echo"], 4.0, "{v}");
        assert_eq!(veh["unsupported_ack"], 3, "{v}");
        assert_eq!(veh["disarm_ack"], 2, "{v}");
        assert_eq!(veh["mission_count"], 0, "{v}");
        assert_eq!(veh["ftp_nak"], true, "{v}");
        let t = &veh["telemetry"];
        assert!(t["position_error_m"].as_f64().unwrap() < 1.0, "{v}");
        assert!(t["groundspeed_error_mps"].as_f64().unwrap() < 1.0, "{v}");
        assert_eq!(t["landed_state"], 2, "{v}");
    }
}

#[test]
fn split_mode_vehicles_answer_the_paired_address() {
    if !has_pymavlink_or_say("tools/gcs_check.py") {
        return;
    }
    let port = free_port();
    let mut vehicles = bin()
        .args(["vehicles", "--listen", &format!("127.0.0.1:{port}")])
        .args(homing())
        .args(["--duration", "120", "--json"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn firmware-sim vehicles");
    let check = Command::new("python3")
        .arg(tool("gcs_check.py"))
        .arg(format!("udpout:127.0.0.1:{port}"))
        .args([
            "--as-companion",
            "--timeout",
            "3",
            "--connect-timeout",
            "20",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    let o = finish(
        check,
        Duration::from_secs(90),
        "tools/gcs_check.py --as-companion",
    );
    let _ = vehicles.kill();
    let _ = vehicles.wait();
    check_report(&o);
}

#[test]
fn a_listening_ground_station_leaves_the_lock_step_tlog_unchanged() {
    let fly = |gcs: Option<&str>, name: &str| {
        let t = tmp(name);
        let mut args = vec!["run"];
        args.extend(homing());
        args.extend([
            "--transport",
            "memory",
            "--tlog",
            t.to_str().unwrap(),
            "--json",
        ]);
        if let Some(g) = gcs {
            args.extend(["--gcs", g]);
        }
        let o = bin().args(&args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (std::fs::read(&t).unwrap(), v)
    };
    let listener = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = format!("udpout:{}", listener.local_addr().unwrap());
    let (plain, a) = fly(None, "plain.tlog");
    let (mirrored, b) = fly(Some(&addr), "mirrored.tlog");
    assert_eq!(plain, mirrored, "the tlog changed with a listening GCS");
    assert_eq!(a["outcome"], b["outcome"]);
    assert_eq!(
        (b["gcs_answered"].as_u64(), b["gcs_ignored"].as_u64()),
        (Some(0), Some(0))
    );
}
