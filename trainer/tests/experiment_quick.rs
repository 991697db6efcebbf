//! `trainer experiment ... --quick` as CI runs it: both experiments end to end on tiny
//! budgets, their own output checks, and clear errors for bad arguments.
mod common;

use anyhow::{bail, ensure, Context, Result};
use common::trainer;
use std::path::{Path, PathBuf};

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
    ok(&[
        "experiment",
        "convergence",
        "--quick",
        "--quiet",
        "--out",
        o,
    ]);
    check_convergence_outputs(&out, &["ppo", "a2c", "trpo", "td3"], 0, 2).unwrap();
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
    ok(&[
        "experiment",
        "generalization",
        "--quick",
        "--quiet",
        "--runs",
        o,
        "--out",
        g,
    ]);
    let labels: Vec<String> = ["ppo", "a2c", "trpo", "td3", "planner"]
        .map(String::from)
        .into();
    let figures: Vec<PathBuf> = (1..=4)
        .map(|n| gen.join(format!("trajectories-paper-{n}.png")))
        .collect();
    check_generalization_outputs(&gen, &labels, &[1, 2, 3, 4], &figures).unwrap();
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

fn check_png(path: &Path) -> Result<()> {
    let b = std::fs::read(path).with_context(|| format!("{} missing", path.display()))?;
    ensure!(
        b.starts_with(b"\x89PNG\r\n\x1a\n") && b.len() > 1000,
        "{} is not a PNG",
        path.display()
    );
    Ok(())
}

fn check_convergence_outputs(out: &Path, algos: &[&str], seed0: u64, seeds: u64) -> Result<()> {
    let text = std::fs::read_to_string(out.join("curves.csv"))?;
    let mut lines = text.lines();
    ensure!(
        lines.next() == Some("algo,seed,steps,mean_return"),
        "curves.csv: bad header"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for l in algos {
        for s in 0..seeds {
            let seed = (seed0 + s).to_string();
            let n = rows.iter().filter(|r| r[0] == *l && r[1] == seed).count();
            ensure!(n > 0, "curves.csv: no rows for {l} seed {s}");
        }
    }
    for r in &rows {
        ensure!(r.len() == 4, "curves.csv: a row has {} fields", r.len());
        let v: f64 = r[3].parse().context("curves.csv: mean_return")?;
        ensure!(v.is_finite(), "curves.csv: non-finite return");
    }
    check_png(&out.join("convergence.png"))?;
    let runs = std::fs::read_to_string(out.join("runs.csv"))?;
    ensure!(
        runs.lines().count() as u64 == 1 + algos.len() as u64 * seeds,
        "runs.csv: wrong row count"
    );
    Ok(())
}

fn check_generalization_outputs(
    out: &Path,
    labels: &[String],
    radars: &[usize],
    figures: &[PathBuf],
) -> Result<()> {
    let csv = std::fs::read_to_string(out.join("table.csv"))?;
    let mut lines = csv.lines();
    ensure!(
        lines.next()
            == Some(
                "algo,scenario,radars,episodes,mcr_pct,rt_pct,prc_pct,fl_km,fl_ratio,mean_steps"
            ),
        "table.csv: bad header"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for lab in labels {
        for n in radars {
            let ok = rows
                .iter()
                .any(|r| r[0] == lab && r[1] == format!("random-{n}") && r[2] == n.to_string());
            ensure!(ok, "table.csv: no row for {lab} at {n} radars");
        }
    }
    for r in &rows {
        ensure!(r.len() == 10, "table.csv: a row has {} fields", r.len());
        let mcr: f64 = r[4].parse().context("table.csv: mcr_pct")?;
        ensure!(
            (0.0..=100.0).contains(&mcr),
            "table.csv: MCR {mcr} out of range"
        );
    }
    let md = std::fs::read_to_string(out.join("table.md"))?;
    ensure!(
        md.contains("| algorithm |") && md.contains("| planner |"),
        "table.md malformed"
    );
    check_png(&out.join("metrics.png"))?;
    for f in figures {
        check_png(f)?;
    }
    if figures.is_empty() && radars.iter().any(|&n| n <= 4) {
        bail!("no trajectory figures written");
    }
    Ok(())
}
