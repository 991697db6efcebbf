//! `trainer train`: any algorithm on a scenario or a mixture, writing policy.ckpt, last.ckpt,
//! curve.csv and config.toml into `--out` (docs/training.md).
use anyhow::{bail, Context, Result};
use clap::Args;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;
use trainer::learn::{Algo, Config, Run, RunOptions, RunSpec, Status};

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
    /// unless `--resume` continues it or `--force` replaces it.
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
    /// Replace the run in `--out`: delete its config.toml, curve.csv, policy.ckpt and
    /// last.ckpt (after the arguments are checked) and start afresh.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Never draw the progress bar (it is drawn only when stderr is a terminal anyway).
    #[arg(long)]
    pub quiet: bool,
    /// How the UAVs fly.
    #[arg(long, value_parser = crate::cmd::airframe::parse_name, help = crate::cmd::airframe::HELP)]
    pub airframe: Option<String>,
}

/// The files of a run in its output directory.
pub const RUN_FILES: [&str; 4] = ["config.toml", "curve.csv", "policy.ckpt", "last.ckpt"];

/// The run files present in `out`.
fn existing_run_files(out: &std::path::Path) -> Vec<&'static str> {
    RUN_FILES
        .into_iter()
        .filter(|f| out.join(f).symlink_metadata().is_ok())
        .collect()
}

/// Runs `trainer train`.
pub fn run(a: TrainArgs) -> Result<()> {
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
    // The flag replaces the config's [airframe] and is saved with the run's config.
    if let Some(name) = &a.airframe {
        config.airframe = Some(world::airframe::AirframeTable::named(name));
    }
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
        for f in &existing {
            let p = a.out.join(f);
            std::fs::remove_file(&p)
                .with_context(|| format!("--force: removing {}", p.display()))?;
        }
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
