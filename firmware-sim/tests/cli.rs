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

/// `args` run with RUST_BACKTRACE=1: its status and standard error.
fn run_with_backtrace(args: &[&str]) -> (Option<i32>, String) {
    let o = bin()
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("spawn firmware-sim");
    (o.status.code(), stderr(&o))
}

#[test]
fn every_refusal_is_one_line_whatever_rust_backtrace_says() {
    // Before: clap's errors came with a usage block and a "For more information" line, a
    // --gcs address error named the flag twice, and port 0, multicast and broadcast ground
    // stations were accepted (a mission flown into nowhere, or to a whole segment).
    let long = format!("udpout:{}:1", "h".repeat(5000));
    let cases: [(&[&str], i32, &str); 9] = [
        (
            &["run", "--seed", "abc"],
            2,
            "invalid value 'abc' for '--seed",
        ),
        (&["run", "--no-such-flag"], 2, "--no-such-flag"),
        (&["fly"], 2, "unrecognized subcommand"),
        (
            &["run", "--model", "homing", "--gcs", "udpout:127.0.0.1:0"],
            1,
            "--gcs udpout:127.0.0.1:0: port 0",
        ),
        (
            &[
                "run",
                "--model",
                "homing",
                "--gcs",
                "udpout:239.1.2.3:14550",
            ],
            1,
            "multicast",
        ),
        (
            &[
                "run",
                "--model",
                "homing",
                "--gcs",
                "udpout:255.255.255.255:14550",
            ],
            1,
            "broadcast",
        ),
        (
            &["run", "--model", "homing", "--gcs", "tcp:127.0.0.1:5"],
            1,
            "--gcs tcp:127.0.0.1:5: expects udpout:HOST:PORT",
        ),
        (&["run", "--model", "homing", "--gcs", &long], 1, "…"),
        (
            &["companion", "--model", "homing", "--connect", "127.0.0.1:0"],
            1,
            "--connect 127.0.0.1:0: port 0",
        ),
    ];
    for (args, code, want) in cases {
        let (status, e) = run_with_backtrace(args);
        assert_eq!(status, Some(code), "{args:?}: {e}");
        assert_eq!(e.lines().count(), 1, "{args:?}: {e}");
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(e.len() < 2500, "{args:?}: {} bytes", e.len());
        assert!(
            !e.contains("acktrace") && !e.contains("Caused by"),
            "{args:?}: {e}"
        );
    }
    // Help still prints whole, and succeeds.
    let o = run(&["run", "--help"]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).lines().count() > 5);
}

#[test]
fn a_scenario_name_with_terminal_escapes_is_printed_escaped() {
    let dir = tmp("escape-name");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("evil.toml");
    let paper = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/bench/dense-8-40.toml"),
    )
    .unwrap();
    let evil = paper.replace(
        "name = \"bench-dense-8-40\"",
        "name = \"evil\\u001b[2J\\nsecond line\"",
    );
    assert_ne!(evil, paper);
    std::fs::write(&file, evil).unwrap();
    let scenario = file.to_str().unwrap();
    for cmd in [&["run"][..], &["eval", "--episodes", "1"]] {
        let o = run(&[cmd, &["--model", "homing", "--scenario", scenario]].concat());
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{cmd:?}: {}", stderr(&o));
        assert!(!out.contains('\u{1b}'), "{cmd:?}: {out}");
        assert!(
            out.contains("evil\\u{1b}[2J\\nsecond line"),
            "{cmd:?}: {out}"
        );
    }
}

#[test]
fn a_pil_run_whose_key_the_image_does_not_embed_refuses_to_start() {
    // Before: 11,378 frames refused as unsigned, the recon detected, status 0, no warning.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let elf = root.join("firmware/target/thumbv7em-none-eabihf/release/mission");
    let qemu = std::process::Command::new("qemu-system-arm")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !elf.is_file() || !qemu {
        eprintln!("no mission image or qemu-system-arm: the PIL key check not exercised");
        return;
    }
    let key = tmp("pil.key");
    std::fs::write(&key, "5a".repeat(32)).unwrap();
    let elf_s = elf.to_str().unwrap();
    let with_key = run_with_backtrace(&[
        "pil",
        "--elf",
        elf_s,
        "--signing-key",
        key.to_str().unwrap(),
    ]);
    // A key of 0x5a bytes is no image's key: with it, every image is refused.
    assert_eq!(with_key.0, Some(1), "{}", with_key.1);
    assert_eq!(with_key.1.lines().count(), 1, "{}", with_key.1);
    assert!(
        with_key.1.contains("--signing-key: the image") && with_key.1.contains("MC_SIGNING_KEY"),
        "{}",
        with_key.1
    );
}
