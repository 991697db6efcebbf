//! `trainer experiment ... --quick` as CI runs it: both experiments end to end on tiny
//! budgets, their own output checks, and clear errors for bad arguments.
use std::path::PathBuf;
use std::process::Command;

fn trainer(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("trainer runs")
}

fn ok(args: &[&str]) -> String {
    let out = trainer(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {err}");
    err
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("experiment-quick-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn quick_convergence_then_generalization_write_well_formed_outputs() {
    let out = tmp("ok");
    let o = out.to_str().unwrap();
    let err = ok(&[
        "experiment",
        "convergence",
        "--quick",
        "--quiet",
        "--out",
        o,
    ]);
    assert!(err.contains("quick check passed"), "{err}");
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    for algo in ["ppo", "a2c", "trpo", "td3"] {
        assert!(
            curves.lines().any(|l| l.starts_with(&format!("{algo},0,"))),
            "{algo}"
        );
        for f in ["policy.ckpt", "last.ckpt", "curve.csv", "config.toml"] {
            let p = out.join("runs").join(algo).join("seed1").join(f);
            assert!(p.exists(), "{}", p.display());
        }
    }
    let gen = out.join("gen");
    let g = gen.to_str().unwrap();
    let err = ok(&[
        "experiment",
        "generalization",
        "--quick",
        "--quiet",
        "--runs",
        o,
        "--out",
        g,
    ]);
    assert!(err.contains("quick check passed"), "{err}");
    let table = std::fs::read_to_string(gen.join("table.csv")).unwrap();
    // 5 algorithms (4 learned + planner) x 4 radar counts x (random-N, paper-N).
    assert_eq!(table.lines().count(), 1 + 5 * 4 * 2, "{table}");
    assert!(table.contains("\nplanner,random-4,4,5,"), "{table}");
    for n in 1..=4 {
        assert!(gen.join(format!("trajectories-paper-{n}.png")).exists());
    }
    // Reusing finished runs gives the same curves without training again.
    ok(&[
        "experiment",
        "convergence",
        "--quick",
        "--quiet",
        "--reuse",
        "--out",
        o,
    ]);
    assert_eq!(
        std::fs::read_to_string(out.join("curves.csv")).unwrap(),
        curves
    );
    assert!(std::fs::read_to_string(out.join("runs.csv"))
        .unwrap()
        .contains(",true\n"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_arguments_are_clear_errors() {
    let out = tmp("bad");
    let o = out.to_str().unwrap();
    for (args, want) in [
        (
            vec![
                "experiment",
                "convergence",
                "--algos",
                "ppo,sac",
                "--out",
                o,
            ],
            "sac",
        ),
        (
            vec!["experiment", "convergence", "--seeds", "0", "--out", o],
            "--seeds",
        ),
        (
            vec![
                "experiment",
                "convergence",
                "--scenario",
                "paper-9",
                "--out",
                o,
            ],
            "paper-9",
        ),
        (
            vec![
                "experiment",
                "generalization",
                "--radars",
                "3..1",
                "--runs",
                o,
                "--out",
                o,
            ],
            "--radars",
        ),
        (
            vec![
                "experiment",
                "generalization",
                "--runs",
                "/nonexistent-runs",
                "--out",
                o,
            ],
            "experiment convergence",
        ),
    ] {
        let r = trainer(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} should fail");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
