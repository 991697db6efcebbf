//! The `trainer` binary as a user runs it: exit codes, JSON shape, clear errors.
mod common;

use common::{trainer, trainer_command};
use std::process::Command;

fn json(args: &[&str]) -> serde_json::Value {
    let out = trainer(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        text.trim().lines().count(),
        1,
        "exactly one JSON line: {text}"
    );
    serde_json::from_str(&text).unwrap()
}

#[test]
fn straight_on_exact_paper_3_matches_the_hand_computed_rules() {
    // The worked case of docs/mission.md: detected on step 74 (first exposed on step 70, 5-step track).
    let v = json(&[
        "eval",
        "--policy",
        "straight",
        "--scenario",
        "scenarios/paper-3-exact.toml",
        "--episodes",
        "1",
        "--json",
    ]);
    assert_eq!(v["scenario"], "paper-3-exact");
    assert_eq!(v["episodes"], 1);
    assert_eq!(v["mean_steps"], 74.0);
    assert_eq!(v["outcomes"]["recon_detected"], 1);
    assert_eq!(v["mcr_pct"], 0.0);
    assert!(v["fl_km"].is_null() && v["fl_ratio"].is_null());
    // 5 exposed steps out of 74.
    assert!((v["rt_pct"].as_f64().unwrap() - 500.0 / 74.0).abs() < 1e-9);
    for key in ["prc_pct", "outcomes"] {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert_eq!(v["outcomes"].as_object().unwrap().len(), 7);
}

#[test]
fn planner_completes_the_paper_layouts() {
    for s in ["paper-1", "paper-3", "paper-4", "random-4"] {
        let v = json(&[
            "eval",
            "--policy",
            "planner",
            "--scenario",
            s,
            "--episodes",
            "20",
            "--seed",
            "500",
            "--json",
        ]);
        assert!(v["mcr_pct"].as_f64().unwrap() >= 95.0, "{s}: {v}");
        assert!(v["fl_ratio"].as_f64().unwrap() <= 1.15, "{s}: {v}");
    }
}

/// Bad `eval` arguments the trainer itself refuses (not the argument parser): each with a
/// piece of its message.
const EVAL_USER_ERRORS: [(&[&str], &str); 2] = [
    (
        &["eval", "--policy", "straight", "--scenario", "missing.toml"],
        "missing.toml",
    ),
    (
        &["eval", "--policy", "straight", "--episodes", "0"],
        "--episodes",
    ),
];

#[test]
fn bad_arguments_fail_with_a_clear_message() {
    let more: [(&[&str], &str); 3] = [
        (
            &["eval", "--policy", "nope", "--scenario", "paper-3"],
            "unknown policy",
        ),
        (
            &["eval", "--policy", "straight", "--scenario", "paper-9"],
            "unknown scenario",
        ),
        (
            &["eval", "--policy", "straight", "--episodes", "many"],
            "invalid value",
        ),
    ];
    for (args, needle) in EVAL_USER_ERRORS.into_iter().chain(more) {
        let out = trainer(args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn plot_writes_a_png_and_rejects_other_extensions() {
    let dir = std::env::temp_dir().join(format!("trainer-plot-{}", std::process::id()));
    let png = dir.join("p3.png");
    let out = trainer(&[
        "plot",
        "--policy",
        "planner",
        "--scenario",
        "paper-3",
        "--seed",
        "1",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let out = trainer(&[
        "plot",
        "--policy",
        "planner",
        "--out",
        dir.join("p.jpg").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(".png or .svg"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn export_and_inspect_both_format_versions_and_reject_damage() {
    let dir = std::env::temp_dir().join(format!("trainer-cli-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let (v1, v2, bad) = (path("v1.bin"), path("v2.bin"), path("bad.bin"));
    for (version, out) in [("1", &v1), ("2", &v2)] {
        let o = trainer(&[
            "export",
            "--synthetic",
            "16",
            "--calibration-obs",
            "0",
            "--format-version",
            version,
            "--out",
            out,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = trainer(&["inspect", &v2]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("format version     2 (int8 layout PairedWords)"),
        "{text}"
    );
    assert!(text.contains("checksum           ok"), "{text}");
    assert!(
        text.contains("verdict            accepted by the runtime"),
        "{text}"
    );
    let o = trainer(&["inspect", &v1]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("format version     1 (int8 layout RowBlocks)"),
        "{text}"
    );
    // Both versions fly the same: identical evaluation through runtime::Policy.
    let eval = |blob: &str| {
        json(&[
            "eval",
            "--policy",
            blob,
            "--scenario",
            "paper-3",
            "--episodes",
            "3",
            "--json",
        ])
    };
    let (e1, e2) = (eval(&v1), eval(&v2));
    assert!(e1["mean_steps"].as_f64().unwrap() > 0.0, "{e1}");
    assert_eq!(e1, e2);
    // A damaged blob: exit status 1, the verdict on stdout, one line of reason on stderr.
    let mut bytes = std::fs::read(&v2).unwrap();
    bytes[100] ^= 0x10;
    std::fs::write(&bad, &bytes).unwrap();
    let o = trainer(&["inspect", &bad]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains("verdict            REJECTED"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("rejected: envelope: CRC-32 mismatch"), "{err}");
    // Arguments the exporter refuses, and a missing file: clear errors, no panic.
    let o = trainer(&[
        "export",
        "--synthetic",
        "16",
        "--format-version",
        "4",
        "--out",
        &bad,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("4 is not in 1..=3"),
        "{err}"
    );
    let o = trainer(&["inspect", &path("missing.bin")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("missing.bin") && !err.contains("panicked"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The trainer with `RUST_BACKTRACE=1`: user errors must still be one line.
fn trainer_bt(args: &[&str]) -> std::process::Output {
    trainer_command(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("trainer runs")
}

/// Asserts a failure with exactly one line `error: ...` on stderr containing every needle.
fn one_line_error(o: &std::process::Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(
        !err.contains("acktrace") && !err.contains("panicked"),
        "{err}"
    );
    for n in needles {
        assert!(err.contains(n), "{n:?} missing: {err}");
    }
    err
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("trainer-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A PPO config small enough for a run of 512 steps in well under a second.
const TINY_CONFIG: &str = "[run]\neval_every = 512\neval_episodes = 1\ncheckpoint_every = 512\ncurve_every = 256\ncurve_window = 10\n[ppo]\nnum_envs = 2\nrollout_steps = 256\nminibatch = 64\nepochs = 1\nactor_hidden = [8]\ncritic_hidden = [8]\n";

#[test]
fn user_errors_are_one_line_without_a_backtrace_even_with_rust_backtrace_1() {
    let more: [(&[&str], &str); 2] = [
        (
            &[
                "train",
                "--scenario",
                "paper-9",
                "--out",
                "/nonexistent-dir",
            ],
            "paper-9",
        ),
        (&["inspect", "missing.bin"], "missing.bin"),
    ];
    for (args, needle) in EVAL_USER_ERRORS.into_iter().chain(more) {
        one_line_error(&trainer_bt(args), &[needle]);
    }
}

#[test]
fn train_refuses_a_directory_that_holds_a_run_unless_resume_or_force() {
    let d = temp_dir("train-existing");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY_CONFIG).unwrap();
    let out = d.join("run");
    let run = |seed: &str, extra: &[&str]| {
        let mut args = tiny_train(&cfg, &out, seed, "512");
        args.extend(extra.iter().map(|a| a.to_string()));
        trainer_bt(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = run("1", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files = ["config.toml", "curve.csv", "policy.ckpt", "last.ckpt"];
    let before: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    // No [reward] approach in the config: the default, the shaped form, is recorded.
    let saved = String::from_utf8(before[0].clone()).unwrap();
    assert!(saved.contains("approach = \"shaped\""), "{saved}");
    // Again without --resume or --force (another seed): refused, nothing touched.
    let shown = out.display().to_string();
    one_line_error(&run("2", &[]), &[&shown, "--resume", "--force"]);
    for (f, b) in files.iter().zip(&before) {
        assert_eq!(&std::fs::read(out.join(f)).unwrap(), b, "{f} changed");
    }
    // Any one of the run's files is enough to refuse.
    for f in files {
        let lone = d.join(format!("lone-{f}"));
        std::fs::create_dir_all(&lone).unwrap();
        std::fs::write(lone.join(f), b"x").unwrap();
        let o = trainer_bt(&["train", "--steps", "512", "--out", lone.to_str().unwrap()]);
        one_line_error(&o, &[&lone.display().to_string(), f]);
    }
    // --resume of the finished run trains nothing; --force replaces it with the new run.
    let o = run("1", &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already complete"));
    let o = run("2", &["--resume", "--force"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("'--resume' cannot be used with '--force'"));
    let o = run("2", &["--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let saved = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(saved.contains("--seed 2"), "{saved}");
    assert_ne!(std::fs::read(out.join("last.ckpt")).unwrap(), before[3]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn export_writes_the_blob_only_after_the_parity_gate_and_refuses_bad_arguments() {
    let d = temp_dir("export-gate");
    let blob = d.join("m.bin");
    let blob_s = blob.to_str().unwrap();
    let base = [
        "export",
        "--synthetic",
        "16",
        "--calibration-obs",
        "0",
        "--out",
        blob_s,
    ];
    let with = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        trainer_bt(&a)
    };
    // int8 cannot match f32 exactly: a gate of 0 fails and writes no blob.
    one_line_error(
        &with(&["--parity-obs", "40", "--max-diff", "0"]),
        &["exceeds --max-diff 0", blob_s, "not written"],
    );
    assert!(!blob.exists(), "a blob that failed its gate was written");
    // An earlier blob at --out is kept, byte for byte, when the gate fails.
    let o = with(&["--parity-obs", "40"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let good = std::fs::read(&blob).unwrap();
    one_line_error(
        &with(&["--parity-obs", "40", "--max-diff", "0", "--seed", "2"]),
        &["exceeds"],
    );
    assert_eq!(std::fs::read(&blob).unwrap(), good);
    // A gate that is not a number >= 0 is refused before anything is done.
    for bad in ["NaN", "inf", "-inf", "-0.5"] {
        std::fs::remove_file(&blob).ok();
        let arg = format!("--max-diff={bad}");
        one_line_error(&with(&["--parity-obs", "40", &arg]), &["--max-diff", bad]);
        assert!(!blob.exists());
    }
    // --fixtures naming an existing file: refused, naming it, nothing written.
    let file = d.join("not-a-dir");
    std::fs::write(&file, b"keep").unwrap();
    let f = file.to_str().unwrap();
    one_line_error(&with(&["--fixtures", f]), &[f, "not a directory"]);
    assert!(!blob.exists());
    assert_eq!(std::fs::read(&file).unwrap(), b"keep");
    // An existing directory is fine: the vectors go into it.
    let o = with(&["--fixtures", d.to_str().unwrap(), "--fixture-obs", "4"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(d.join("obs.bin").exists() && d.join("expected.bin").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn inspect_on_a_checkpoint_says_so_and_names_the_export_command() {
    let o = trainer_bt(&["inspect", "models/default/final.ckpt"]);
    one_line_error(
        &o,
        &[
            "models/default/final.ckpt",
            "checkpoint",
            "not a model blob",
            "trainer export --checkpoint models/default/final.ckpt",
        ],
    );
}

#[test]
fn a_scenario_name_with_terminal_escapes_is_printed_escaped() {
    let d = temp_dir("escape-name");
    let file = d.join("evil.toml");
    std::fs::write(&file, "name = \"evil\\u001b[2J\\u0007\\u009b31m\"\n").unwrap();
    let f = file.to_str().unwrap();
    let o = trainer_bt(&[
        "eval",
        "--policy",
        "straight",
        "--scenario",
        f,
        "--episodes",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        !text.chars().any(|c| c.is_control() && c != '\n'),
        "control characters reached the terminal: {text:?}"
    );
    assert!(text.contains(r"evil\u{1b}[2J\u{7}\u{9b}31m"), "{text}");
    // JSON carries the name as read (serde escapes it).
    let v = json(&[
        "eval",
        "--policy",
        "straight",
        "--scenario",
        f,
        "--episodes",
        "1",
        "--json",
    ]);
    assert_eq!(v["scenario"], "evil\u{1b}[2J\u{7}\u{9b}31m");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bench_quick_flies_the_suite_writes_json_and_a_figure_and_refuses_bad_arguments() {
    let dir = temp_dir("bench");
    let json_out = dir.join("bench.json");
    let png = dir.join("bench.png");
    let o = trainer(&[
        "bench",
        "--policy",
        "models/default.bin",
        "--policy",
        "straight",
        "--quick",
        "--quiet",
        "--json",
        json_out.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("| MCR % by radars | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 | all |"),
        "{stdout}"
    );
    assert!(stdout.contains("recon_detected") && stdout.contains("| 8 | planner |"));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_out).unwrap()).unwrap();
    assert_eq!(j["layouts"], 40);
    assert_eq!(j["episodes_per_layout"], 2);
    let labels: Vec<&str> = j["policies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["label"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["models/default.bin", "straight", "planner"]);
    for p in j["policies"].as_array().unwrap() {
        let by = p["by_radars"].as_array().unwrap();
        assert_eq!(by.len(), 8);
        assert!(by.iter().all(|c| c["summary"]["episodes"] == 10));
    }
    // The planner is the reference the suite is built for (its route check).
    assert!(j["policies"][2]["all"]["mcr_pct"].as_f64().unwrap() >= 95.0);
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    // The same seed gives the same numbers.
    let again = dir.join("again.json");
    let o = trainer(&[
        "bench",
        "--policy",
        "models/default.bin",
        "--policy",
        "straight",
        "--quick",
        "--quiet",
        "--json",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let k: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&again).unwrap()).unwrap();
    assert_eq!(j["policies"], k["policies"]);
    // Bad arguments: one line naming what is wrong.
    one_line_error(
        &trainer_bt(&["bench", "--policy", "nope/missing.bin", "--quick"]),
        &["nope/missing.bin"],
    );
    one_line_error(
        &trainer_bt(&[
            "bench",
            "--policy",
            "straight",
            "--suite",
            "nope/suite",
            "--quick",
        ]),
        &["nope/suite"],
    );
    one_line_error(
        &trainer_bt(&[
            "bench", "--policy", "straight", "--plot", "x.gif", "--quick",
        ]),
        &["x.gif", ".png"],
    );
    one_line_error(
        &trainer_bt(&["bench", "--policy", "straight", "--policy", "straight"]),
        &["straight", "twice"],
    );
    let o = trainer_bt(&["bench-generate", "--check"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs the binary with its standard output a pipe whose reader is already gone.
fn with_stdout_closed(mut c: std::process::Command) -> std::process::Output {
    let mut child = c
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    child.wait_with_output().expect("wait")
}

#[test]
fn a_reader_that_closes_stdout_early_ends_the_command_quietly() {
    // `trainer eval ... | head -0`: before, println! panicked with a backtrace.
    for args in [
        &["eval", "--policy", "straight", "--episodes", "1", "--json"][..],
        &["eval", "--policy", "straight", "--episodes", "1"][..],
        &["inspect", "models/default.bin"][..],
    ] {
        let o = with_stdout_closed(trainer_command(args));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(141), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.trim().is_empty(), "{args:?}: {err}");
    }
}

/// The trainer with `RUST_BACKTRACE=1`, killed if it has not ended after a minute (an input
/// that blocks, a FIFO before, must fail the test rather than hang it).
fn trainer_within_a_minute(args: &[&str]) -> std::process::Output {
    let child = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("trainer runs");
    let pid = child.id().to_string();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(child.wait_with_output()));
    match rx.recv_timeout(std::time::Duration::from_secs(60)) {
        Ok(o) => o.expect("trainer ends"),
        Err(_) => {
            let _ = Command::new("kill").args(["-9", &pid]).status();
            panic!("trainer {args:?} still running after a minute");
        }
    }
}

#[test]
fn counts_are_bounded_before_allocation_with_the_flag_and_its_limit() {
    // Before: "memory allocation of 63200000000 bytes failed" (an abort) or a
    // "capacity overflow" panic.
    let d = temp_dir("counts");
    let out = d.join("m.bin");
    let out = out.to_str().unwrap();
    let limit = trainer::export::MAX_RECORDED_OBS.to_string();
    for flag in ["--calibration-obs", "--parity-obs", "--fixture-obs"] {
        for n in ["100000000", "18446744073709551615"] {
            let o = trainer_within_a_minute(&[
                "export",
                "--synthetic",
                "8",
                "--fixtures",
                d.to_str().unwrap(),
                flag,
                n,
                "--out",
                out,
            ]);
            one_line_error(&o, &[flag, n, &limit]);
        }
    }
    let o = trainer_within_a_minute(&["export", "--synthetic", "100000000", "--out", out]);
    one_line_error(&o, &["--synthetic", "1..=64"]);
    let o =
        trainer_within_a_minute(&["eval", "--policy", "straight", "--episodes", "100000000000"]);
    one_line_error(&o, &["--episodes", "100000"]);
    assert!(!std::path::Path::new(out).exists());
    // At the limit a count is accepted (checked with the cheapest one, an f32 parity).
    let o = trainer_within_a_minute(&[
        "export",
        "--synthetic",
        "8",
        "--quantize",
        "none",
        "--parity-obs",
        &limit,
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&d);
}

/// Makes a FIFO (no writer ever opens it).
fn fifo(path: &std::path::Path) {
    let _ = std::fs::remove_file(path);
    let made = Command::new("mkfifo").arg(path).status().expect("mkfifo");
    assert!(made.success());
}

#[test]
fn every_input_file_refuses_fifos_and_devices_at_once_and_blobs_over_their_cap() {
    let d = temp_dir("inputs");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let (toml, bin, ckpt) = (d.join("f.toml"), d.join("f.bin"), d.join("f.ckpt"));
    for p in [&toml, &bin, &ckpt] {
        fifo(p);
    }
    let suite = d.join("suite");
    std::fs::create_dir_all(&suite).unwrap();
    fifo(&suite.join("radars-1-000.toml"));
    let out = d.join("run");
    let cases: Vec<Vec<String>> = vec![
        vec![
            "eval".into(),
            "--policy".into(),
            "straight".into(),
            "--scenario".into(),
            s(&toml),
        ],
        vec![
            "eval".into(),
            "--policy".into(),
            "straight".into(),
            "--config".into(),
            s(&toml),
        ],
        vec!["eval".into(), "--policy".into(), s(&bin)],
        vec!["eval".into(), "--policy".into(), s(&ckpt)],
        vec!["inspect".into(), s(&bin)],
        vec![
            "train".into(),
            "--config".into(),
            s(&toml),
            "--out".into(),
            s(&out),
        ],
        vec![
            "bench".into(),
            "--policy".into(),
            "straight".into(),
            "--suite".into(),
            s(&suite),
            "--quick".into(),
        ],
        vec![
            "export".into(),
            "--checkpoint".into(),
            s(&ckpt),
            "--out".into(),
            s(&d.join("m.bin")),
        ],
    ];
    for args in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        // Before: blocked forever on the FIFO.
        one_line_error(
            &trainer_within_a_minute(&args),
            &["FIFO", "not a regular file"],
        );
    }
    // Before: read until memory ran out.
    one_line_error(
        &trainer_within_a_minute(&["inspect", "/dev/zero"]),
        &["/dev/zero", "character device"],
    );
    one_line_error(
        &trainer_within_a_minute(&["eval", "--policy", "straight", "--config", "/dev/zero"]),
        &["/dev/zero", "character device"],
    );
    // A 1 GiB "blob" (sparse): refused from its size, not read whole first.
    let big = d.join("big.bin");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(1 << 30)
        .unwrap();
    let cap = world::files::MAX_BLOB_BYTES.to_string();
    one_line_error(
        &trainer_within_a_minute(&["inspect", &s(&big)]),
        &["big.bin", &cap],
    );
    one_line_error(
        &trainer_within_a_minute(&["eval", "--policy", &s(&big)]),
        &["big.bin", &cap],
    );
    // The cap leaves room: the largest network the runtime loads, in f32, is far below it.
    let largest = d.join("largest.bin");
    let o = trainer(&[
        "export",
        "--synthetic",
        "64,64,64",
        "--quantize",
        "none",
        "--calibration-obs",
        "0",
        "--out",
        &s(&largest),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let len = std::fs::metadata(&largest).unwrap().len();
    assert!(len * 8 < world::files::MAX_BLOB_BYTES, "{len}");
    assert!(trainer(&["inspect", &s(&largest)]).status.success());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn eval_config_is_validated_like_train_and_long_inputs_are_cut() {
    let d = temp_dir("eval-config");
    let file = |name: &str, text: String| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let nan = file("nan.toml", "[reward]\nw1 = nan\n".into());
    let long = file(
        "long.toml",
        format!("[reward]\nw1 = \"{}\"\n", "x".repeat(100_000)),
    );
    let out = d.join("r");
    let out_s = out.to_str().unwrap();
    let commands = |cfg: &str| {
        [
            vec![
                "eval",
                "--policy",
                "straight",
                "--episodes",
                "1",
                "--config",
            ],
            vec!["bench", "--policy", "straight", "--quick", "--config"],
            vec!["train", "--steps", "512", "--out", out_s, "--config"],
        ]
        .map(|mut c| {
            c.push(cfg);
            trainer_bt(&c)
        })
    };
    // Before: eval and bench accepted `w1 = nan` and flew with it; train refused it.
    for o in commands(&nan) {
        one_line_error(&o, &["reward.w1", "NaN"]);
    }
    // A 100 KB line quoted back in the parser's message: cut with an ellipsis.
    for o in commands(&long) {
        let err = one_line_error(&o, &["long.toml", "…", "chars]"]);
        assert!(err.len() < 2_000, "{} bytes: {err}", err.len());
    }
    // A refused train leaves no output directory it created.
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// `train` arguments of a tiny PPO run on paper-1 (`cfg` holds [`TINY_CONFIG`]).
fn tiny_train(
    cfg: &std::path::Path,
    out: &std::path::Path,
    seed: &str,
    steps: &str,
) -> Vec<String> {
    [
        "train",
        "--scenario",
        "paper-1",
        "--steps",
        steps,
        "--seed",
        seed,
        "--quiet",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec()
}

/// A tiny run of 10^8 steps (it never ends by itself), once `started` holds of its output
/// (waited for at most two minutes); the caller kills it.
fn endless_train(
    cfg: &std::path::Path,
    out: &std::path::Path,
    seed: &str,
    extra: &[&str],
    started: impl Fn() -> bool,
) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(tiny_train(cfg, out, seed, "100000000"))
        .args(extra)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !started() && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(started(), "the endless run never started");
    child
}

#[test]
fn a_run_directory_in_use_is_refused_with_status_75_and_a_dead_holder_is_taken_over() {
    let d = temp_dir("run-lock");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY_CONFIG).unwrap();
    let out = d.join("run");
    let out_s = out.to_str().unwrap().to_string();
    let train = |seed: &str, extra: &[&str]| {
        let mut args = tiny_train(&cfg, &out, seed, "512");
        args.extend(extra.iter().map(|a| a.to_string()));
        trainer_within_a_minute(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let busy = |o: &std::process::Output| {
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(75), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains(&out_s) && err.contains("in use by another process"),
            "{err}"
        );
        err
    };
    {
        // Held by this process, as a running trainer holds it: a second trainer (fresh or
        // --force) and a convergence writing there are all refused at once.
        let held = world::lock::DirLock::acquire(&out).unwrap();
        let err = busy(&train("1", &[]));
        assert!(
            err.contains(&format!("pid {}", std::process::id())),
            "{err}"
        );
        busy(&train("2", &["--force"]));
        busy(&trainer_within_a_minute(&[
            "experiment",
            "convergence",
            "--quick",
            "--algos",
            "ppo",
            "--quiet",
            "--out",
            &out_s,
        ]));
        assert!(
            !out.join("config.toml").exists(),
            "nothing written while it was held"
        );
        drop(held);
    }
    // Two trainers on one directory: the second is refused while the first trains (before,
    // both exited 0 with the config of one and the checkpoint of the other).
    let mut first = endless_train(&cfg, &out, "1", &[], || out.join("last.ckpt").exists());
    let err = busy(&train("2", &["--force"]));
    assert!(err.contains(&format!("pid {}", first.id())), "{err}");
    // Killed while training, it leaves its lock file; the kernel released the lock.
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(
        out.join(world::lock::LOCK_FILE).exists(),
        "a killed holder leaves its file"
    );
    let o = train("2", &["--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !out.join(world::lock::LOCK_FILE).exists(),
        "released on exit"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn force_removes_every_artefact_of_the_old_run_before_writing() {
    let d = temp_dir("force-all");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY_CONFIG).unwrap();
    let out = d.join("run");
    let args = tiny_train(&cfg, &out, "1", "512");
    let o = trainer_bt(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("final.ckpt").exists());
    // Notes other tools leave about the run, and a write a crash interrupted.
    let old = [
        "final.ckpt",
        "done.txt",
        "done.json",
        "eval.json",
        ".last.ckpt.tmp4242",
    ];
    for f in &old[1..] {
        std::fs::write(out.join(f), b"old").unwrap();
    }
    std::fs::write(out.join("notes.md"), b"mine").unwrap();
    // A forced run of another seed, killed before it ends: before, the old seed's
    // final.ckpt (and done.txt) stayed beside the new config.toml.
    let mut forced = endless_train(&cfg, &out, "2", &["--force"], || {
        std::fs::read_to_string(out.join("config.toml")).is_ok_and(|c| c.contains("--seed 2"))
    });
    forced.kill().unwrap();
    forced.wait().unwrap();
    for f in old {
        assert!(!out.join(f).exists(), "{f} of the old run survived --force");
    }
    assert_eq!(
        std::fs::read(out.join("notes.md")).unwrap(),
        b"mine",
        "not a run file: kept"
    );
    // Any of them alone marks a run: refused without --resume or --force.
    for f in ["final.ckpt", "done.json"] {
        let lone = d.join(format!("lone-{f}"));
        std::fs::create_dir_all(&lone).unwrap();
        std::fs::write(lone.join(f), b"x").unwrap();
        let o = trainer_bt(&["train", "--steps", "512", "--out", lone.to_str().unwrap()]);
        one_line_error(&o, &[&lone.display().to_string(), f]);
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn eval_takes_a_reward_only_config_and_its_airframe_table() {
    // A file of reward keys alone is a config `eval` has taken all along, and a file of
    // `[reward]` and `[airframe]` tables alone is not a whole training config either:
    // reading the `[airframe]` table must require neither to be one.
    let d = temp_dir("reward-only");
    let f = d.join("reward.toml");
    std::fs::write(&f, "approach = \"shaped\"\n").unwrap();
    let p = f.to_str().unwrap();
    let o = trainer(&[
        "eval",
        "--policy",
        "straight",
        "--scenario",
        "paper-3",
        "--episodes",
        "1",
        "--config",
        p,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(
        &f,
        "[reward]\napproach = \"shaped\"\n[airframe]\nname = \"fixed-wing\"\n",
    )
    .unwrap();
    let o = trainer(&[
        "eval",
        "--policy",
        "straight",
        "--scenario",
        "paper-3",
        "--episodes",
        "1",
        "--config",
        p,
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("fixed-wing"));
}
