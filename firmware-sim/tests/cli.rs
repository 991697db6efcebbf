//! The `firmware-sim` binary: tiny runs, JSON output, atomic tlog, clear errors on bad input.

mod common;
use common::*;
use std::process::Output;
use std::time::Duration;

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("spawn firmware-sim")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn run_json_prints_one_object_with_the_report_fields_and_writes_the_tlog() {
    let tlog = tmp("run.tlog");
    let o = run(&[
        &["run"][..],
        &homing(),
        &["--seed", "2", "--json", "--tlog", tlog.to_str().unwrap()],
    ]
    .concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    assert_eq!(out.lines().count(), 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for k in [
        "outcome",
        "steps",
        "exposed_steps",
        "ring_steps",
        "fl_km",
        "setpoints_sent",
        "packets_rejected",
        "max_tick_us",
        "deadline_misses",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {out}");
    }
    assert_eq!(v["outcome"], "success");
    assert_eq!(v["transport"], "udp");
    let bytes = std::fs::read(&tlog).unwrap();
    let records = firmware_sim::tlog::parse(&bytes).unwrap();
    assert_eq!(records.len() as u64, v["tlog_records"].as_u64().unwrap());
    // Atomic write: no temporary left beside it.
    let dir = tlog.parent().unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn the_readable_summary_names_the_outcome() {
    let o = run(&[
        &["run"][..],
        &homing(),
        &["--transport", "memory", "--loss", "0.1"],
    ]
    .concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(out.contains("-> success after"), "{out}");
    assert!(out.contains("setpoints sent"), "{out}");
}

#[test]
fn the_default_run_flies_the_embedded_policy_or_says_why_not() {
    let o = run(&["run", "--json"]);
    if firmware_sim::brain::DEFAULT_MODEL.is_empty() {
        assert!(!o.status.success());
        assert!(stderr(&o).contains("models/default.bin"), "{}", stderr(&o));
    } else {
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["scenario"], "paper-3");
    }
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let garbage = tmp("garbage.bin");
    std::fs::write(&garbage, b"definitely not a model").unwrap();
    let cases: [(&[&str], &str); 13] = [
        (
            &["run", "--loss", "1.5"],
            "--loss must be in [0, 1], got 1.5",
        ),
        (
            &["run", "--loss", "nan"],
            "--loss must be in [0, 1], got NaN",
        ),
        (
            &["run", "--transport", "memory", "--garbage", "2"],
            "--garbage must be in [0, 1], got 2",
        ),
        // The UDP link injects loss only: other faults are refused, not ignored.
        (&["run", "--corrupt", "0.1"], "in-memory link"),
        (&["run", "--scenario", "paper-9"], "unknown scenario"),
        (
            &["run", "--model", "/nonexistent/model.bin"],
            "reading model",
        ),
        (
            &["run", "--model", garbage.to_str().unwrap()],
            "model rejected",
        ),
        (&["run", "--model", "homing", "--wind=-3"], "--wind"),
        (
            &["run", "--model", "homing", "--gcs", "tcp:1.2.3.4:5"],
            "udpout",
        ),
        (
            &["run", "--autopilot", "inav"],
            "--autopilot: \"inav\" is not px4 or ardupilot",
        ),
        (
            &["eval", "--autopilot", "px4,px4,px4"],
            "--autopilot takes one autopilot or RECON,JAMMER",
        ),
        (&["run", "--home", "47.3,abc"], "--home takes LAT,LON"),
        (
            &["run", "--home=89.5,8.5"],
            "--home 89.5,8.5: home must be finite",
        ),
    ];
    for (args, want) in cases {
        let o = run(args);
        let e = stderr(&o);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{args:?} panicked: {e}");
    }
}

#[test]
fn split_mode_vehicles_and_companion_talk_over_udp() {
    // Real time sped up 20x for a few simulated seconds: a smoke test of the two processes
    // (how much of that time overlaps depends on process start-up, so the bounds are loose).
    let addr = format!("127.0.0.1:{}", free_port());
    let vehicles = homing_side(
        "20",
        &["vehicles", "--listen", &addr, "--duration", "6", "--json"],
    );
    let tlog = tmp("split.tlog");
    let companion = homing_side(
        "20",
        &[
            "companion",
            "--connect",
            &addr,
            "--duration",
            "6",
            "--tlog",
            tlog.to_str().unwrap(),
        ],
    );
    let companion = finish(companion, Duration::from_secs(60), "companion");
    assert!(companion.status.success(), "{}", stderr(&companion));
    let report = report(vehicles, Duration::from_secs(30), "vehicles");
    assert!(
        report["setpoints_accepted"].as_u64().unwrap() > 50,
        "{report}"
    );
    assert_eq!(report["packets_rejected"], 0);
    let bytes = std::fs::read(&tlog).unwrap();
    let telemetry = firmware_sim::tlog::parse(&bytes)
        .unwrap()
        .into_iter()
        .flat_map(|(_, p)| firmware_sim::wire::decode_datagram(p).frames)
        .filter(|f| {
            matches!(
                f.msg,
                firmware_sim::mavlink::dialects::common::MavMessage::LOCAL_POSITION_NED(_)
            )
        })
        .count();
    assert!(
        telemetry > 50,
        "companion heard {telemetry} telemetry frames"
    );
}

#[test]
fn gcs_mirror_sends_every_logged_frame_to_a_ground_station() {
    let gcs = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = format!("udpout:{}", gcs.local_addr().unwrap());
    let o = run(&[
        &["run"][..],
        &homing(),
        &["--transport", "memory", "--gcs", &addr, "--json"],
    ]
    .concat());
    assert!(o.status.success(), "{}", stderr(&o));
    // The run has finished: whatever the socket buffer kept is queued. Read it all.
    gcs.set_nonblocking(true).unwrap();
    let mut buf = [0u8; 2048];
    let (mut frames, mut senders) = (0, std::collections::BTreeSet::new());
    while let Ok(n) = gcs.recv(&mut buf) {
        for f in firmware_sim::wire::decode_datagram(&buf[..n]).frames {
            frames += 1;
            senders.insert(firmware_sim::wire::source(&f.header));
        }
    }
    assert!(frames >= 50, "the GCS got {frames} frames");
    assert!(senders.contains(&Some((1, 191))), "{senders:?}");
    assert!(senders.contains(&Some((2, 1))), "{senders:?}");
}

#[test]
fn a_reader_that_closes_stdout_early_ends_the_command_quietly() {
    // `firmware-sim run --json | head -0`: before, println! panicked with a backtrace.
    for args in [
        &["run", "--transport", "memory", "--json"][..],
        &["run", "--transport", "memory"][..],
    ] {
        let mut child = bin()
            .args(args)
            .args(homing())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn firmware-sim");
        drop(child.stdout.take());
        let o = child.wait_with_output().expect("wait");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(141), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn input_files_that_are_not_regular_files_are_refused_in_one_line_even_with_rust_backtrace() {
    // Before: `--model /dev/zero` read until memory ran out, a FIFO as key or scenario
    // blocked forever, and with RUST_BACKTRACE=1 every error printed a stack trace.
    let fifo = tmp("input.toml");
    let _ = std::fs::remove_file(&fifo);
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let f = fifo.to_str().unwrap();
    for (args, want) in [
        (&["run", "--model", "/dev/zero"][..], "character device"),
        (
            &["run", "--model", "homing", "--signing-key", f][..],
            "FIFO",
        ),
        (&["run", "--model", "homing", "--scenario", f][..], "FIFO"),
    ] {
        let child = bin()
            .args(args)
            .env("RUST_BACKTRACE", "1")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let o = finish(child, std::time::Duration::from_secs(60), "a refused input");
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert_eq!(e.lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.contains(want) && e.contains("not a regular file"),
            "{args:?}: {e}"
        );
        assert!(!e.contains("acktrace"), "{args:?}: {e}");
    }
    std::fs::remove_file(&fifo).unwrap();
}
