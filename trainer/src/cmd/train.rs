//! `trainer train`: any algorithm on a scenario or a mixture, writing policy.ckpt, last.ckpt,
//! curve.csv and config.toml into `--out` (docs/training.md).
use anyhow::{bail, Context, Result};
use clap::Args;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;
use trainer::learn::{Algo, Config, Run, RunOptions, RunSpec, Status};
use world::lock::DirLock;

/// Arguments of `trainer train`.
#[derive(Args)]
pub struct TrainArgs {
    /// Algorithm: `ppo`, the paper's baselines `a2c`, `trpo`, `td3`, or `dagger` (the planner
    /// distilled into the actor; `run.init` then fine-tunes it with another algorithm).
    #[arg(long, default_value = "ppo", value_parser = |s: &str| Algo::parse(s))]
    pub algo: Algo,
    /// Scenario: a name (`paper-3`, `random-2`), a `.toml` file, or a mixture `mix:random-1..4`.
    #[arg(long, default_value = "paper-3")]
    pub scenario: String,
    /// Environment-step budget (the last round may pass it).
    #[arg(long, default_value_t = 300_000)]
    pub steps: u64,
    /// The one seed of every random source (networks, noise, episodes, minibatches).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory (created if missing). One that already holds a run is refused
    /// unless `--resume` continues it or `--force` replaces it; one that another process
    /// is writing is refused (status 75).
    #[arg(long)]
    pub out: PathBuf,
    /// Training config (TOML: `[run]`, `[ppo]`, `[a2c]`, `[trpo]`, `[td3]`, `[dagger]`,
    /// `[reward]`);
    /// the documented defaults when absent.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue the interrupted run in `--out` from its last.ckpt, exactly.
    #[arg(long)]
    pub resume: bool,
    /// Replace the run in `--out`: delete every file of it (config.toml, curve.csv,
    /// policy.ckpt, last.ckpt, final.ckpt and the done/eval notes other tools left beside
    /// it) after the arguments are checked, and start afresh.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Never draw the progress bar (it is drawn only when stderr is a terminal anyway).
    #[arg(long)]
    pub quiet: bool,
    /// How the UAVs fly.
    #[arg(long, value_parser = crate::cmd::airframe::parse_name, help = crate::cmd::airframe::HELP)]
    pub airframe: Option<String>,
}

/// The files the trainer writes into a run directory.
pub const RUN_FILES: [&str; 5] = [
    "config.toml",
    "curve.csv",
    "policy.ckpt",
    "last.ckpt",
    "final.ckpt",
];

/// What other commands write beside a run about it (`experiment convergence`'s `done.txt`,
/// `tools/sweep.py`'s `done.json` and `eval.json`): they describe the run, so a directory
/// holding one holds a run, and replacing the run removes them with it.
pub const RUN_NOTES: [&str; 3] = ["done.txt", "done.json", "eval.json"];

/// The run files and notes present in `out`.
fn existing_run_files(out: &Path) -> Vec<&'static str> {
    RUN_FILES
        .into_iter()
        .chain(RUN_NOTES)
        .filter(|f| out.join(f).symlink_metadata().is_ok())
        .collect()
}

/// Takes `out`'s lock (created if missing) for as long as the guard lives: one process
/// writes a run directory at a time, and a second one is refused at once (exit status 75)
/// instead of mixing its files with the first one's. The lock dies with its process, so a
/// killed run leaves nothing to clean up by hand.
pub fn lock_run(out: &Path) -> Result<DirLock> {
    Ok(DirLock::acquire(out)?)
}

/// Removes every artefact of the run in `out` (the run files, the notes about it, and the
/// temporary files of writes a crash interrupted), so nothing of the old run can pass for
/// the new one's: a forced run killed before its first checkpoint leaves no old
/// `final.ckpt` or `done.txt` behind. The caller holds the lock.
pub fn remove_run(out: &Path, why: &str) -> Result<()> {
    let entries = match std::fs::read_dir(out) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("{why}: reading {}", out.display())),
    };
    for entry in entries {
        let entry = entry.with_context(|| format!("{why}: reading {}", out.display()))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        // write_atomic's temporary files are `.NAME.tmpPID`.
        let artefact = |f: &str| {
            name == f
                || name
                    .strip_prefix('.')
                    .and_then(|n| n.strip_prefix(f))
                    .is_some_and(|rest| rest.starts_with(".tmp"))
        };
        if RUN_FILES.into_iter().chain(RUN_NOTES).any(artefact) {
            let p = entry.path();
            std::fs::remove_file(&p).with_context(|| format!("{why}: removing {}", p.display()))?;
        }
    }
    Ok(())
}

/// Runs `trainer train`. A refusal leaves no directory behind that it created.
pub fn run(a: TrainArgs) -> Result<()> {
    let created = a.out.symlink_metadata().is_err();
    let out = a.out.clone();
    let r = train(a);
    if r.is_err() && created {
        // Only when empty: the lock file went with the lock, and nothing was written.
        let _ = std::fs::remove_dir(&out);
    }
    r
}

fn train(a: TrainArgs) -> Result<()> {
    // Before looking at what `--out` holds: a second trainer started on the same directory
    // would otherwise see it empty too and write over the first one's files.
    let _lock = lock_run(&a.out)?;
    let existing = existing_run_files(&a.out);
    if !a.resume && !a.force && !existing.is_empty() {
        bail!(
            "{} already holds a run ({}): continue it with --resume or replace it with --force",
            a.out.display(),
            existing.join(", ")
        );
    }
    let mut config = match &a.config {
        Some(c) => Config::from_file(c)?,
        None => Config::default(),
    };
    crate::cmd::airframe::override_training(&mut config, a.airframe.as_deref());
    let spec = RunSpec {
        algo: a.algo,
        scenario: a.scenario.clone(),
        seed: a.seed,
        steps: a.steps,
        config,
    };
    let mut run = if a.resume {
        let r = Run::resume(&a.out.join("last.ckpt"), &spec, a.config.is_some())?;
        eprintln!(
            "resuming {} at update {} ({} steps)",
            a.out.display(),
            r.updates(),
            r.steps()
        );
        r
    } else {
        let r = Run::new(spec)?;
        remove_run(&a.out, "--force")?;
        r
    };
    if run.finished() {
        // Writes final.ckpt should a run of an earlier build lack it; trains nothing.
        run.run(&a.out, RunOptions::default())?;
        eprintln!("{}: run already complete", a.out.display());
        return Ok(());
    }
    let bar = trainer::eval::progress_bar(
        run.budget(),
        &format!("train {}", a.algo),
        !a.quiet && std::io::stderr().is_terminal(),
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:25}] {pos}/{len} steps {per_sec} eta {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar.set_position(run.steps());
    bar.reset_eta();
    let start = Instant::now();
    let steps_before = run.steps();
    let clock = move || start.elapsed().as_secs_f64();
    let mut on_round = |s: Status| {
        bar.set_position(s.steps);
        if let Some(row) = s.row {
            let eval = row
                .eval_mcr
                .map(|m| format!(" eval {m:.0}%"))
                .unwrap_or_default();
            bar.set_message(format!(
                "train MCR {:.0}%{eval} ret {:.1}",
                row.mcr_window, row.mean_return
            ));
        }
    };
    run.run(
        &a.out,
        RunOptions {
            clock: Some(&clock),
            on_round: Some(&mut on_round),
            stop_after: None,
        },
    )?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    let best = run
        .best()
        .map(|b| format!("best eval MCR {:.1}% at {} steps", b.mcr, b.steps))
        .unwrap_or_default();
    eprintln!(
        "trained {} to {} steps ({} in this session, {secs:.1} s, {:.0} steps/s including evaluations); {best}; wrote {}/{{policy.ckpt,last.ckpt,curve.csv,config.toml}}",
        a.algo,
        run.steps(),
        run.steps() - steps_before,
        (run.steps() - steps_before) as f64 / secs.max(1e-9),
        a.out.display()
    );
    Ok(())
}
