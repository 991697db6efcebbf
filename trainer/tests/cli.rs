//! The `trainer` binary as a user runs it: exit codes, JSON shape, clear errors.
use std::process::Command;

fn trainer(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("trainer runs")
}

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
    // README worked case: detected on step 74 (first exposed on step 70, 5-step track).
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

#[test]
fn bad_arguments_fail_with_a_clear_message() {
    let cases: [(&[&str], &str); 5] = [
        (
            &["eval", "--policy", "nope", "--scenario", "paper-3"],
            "unknown policy",
        ),
        (
            &["eval", "--policy", "straight", "--scenario", "paper-9"],
            "unknown scenario",
        ),
        (
            &["eval", "--policy", "straight", "--scenario", "missing.toml"],
            "missing.toml",
        ),
        (
            &["eval", "--policy", "straight", "--episodes", "0"],
            "--episodes",
        ),
        (
            &["eval", "--policy", "straight", "--episodes", "many"],
            "invalid value",
        ),
    ];
    for (args, needle) in cases {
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
        "3",
        "--out",
        &bad,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("3 is not in 1..=2"),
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
