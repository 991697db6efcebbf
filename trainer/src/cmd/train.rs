//! `trainer train`: PPO on a scenario or a mixture, writing policy.ckpt, last.ckpt,
//! curve.csv and config.toml into `--out` (docs/training.md).
use anyhow::{bail, Context, Result};
use clap::Args;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;
use trainer::ppo::{RunOptions, RunSpec, TrainConfig, Trainer};

/// Arguments of `trainer train`.
#[derive(Args)]
pub struct TrainArgs {
    /// Algorithm: `ppo`, or the paper's baselines `a2c`, `trpo`, `td3`.
    #[arg(long, default_value = "ppo")]
    pub algo: String,
    /// Scenario: a name (`paper-3`, `random-2`), a `.toml` file, or a mixture `mix:random-1..4`.
    #[arg(long, default_value = "paper-3")]
    pub scenario: String,
    /// Environment-step budget (rounded up to whole rollouts).
    #[arg(long, default_value_t = 300_000)]
    pub steps: u64,
    /// The one seed of every random source (networks, noise, episodes, minibatches).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Training config (TOML with `[ppo]` and `[reward]` tables); defaults when absent.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue the interrupted run in `--out` from its last.ckpt, exactly.
    #[arg(long)]
    pub resume: bool,
    /// Never draw the progress bar (it is drawn only when stderr is a terminal anyway).
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `trainer train`.
pub fn run(a: TrainArgs) -> Result<()> {
    if a.algo != "ppo" {
        return run_baseline(&a);
    }
    let mut trainer = if a.resume {
        let path = a.out.join("last.ckpt");
        let st = trainer::checkpoint::load_state(&path)?;
        let s = &st.spec;
        if s.scenario != a.scenario || s.seed != a.seed || s.total_steps != a.steps {
            bail!(
                "--resume: {} was started with --scenario {} --steps {} --seed {}; give the same arguments",
                path.display(),
                s.scenario,
                s.total_steps,
                s.seed
            );
        }
        if let Some(c) = &a.config {
            let given = read_config(c)?;
            if given != s.config {
                bail!(
                    "--resume: {} differs from the config saved in {}",
                    c.display(),
                    path.display()
                );
            }
        }
        let t = Trainer::from_state(st)?;
        eprintln!(
            "resuming {} at update {} ({} steps)",
            a.out.display(),
            t.updates,
            t.steps
        );
        t
    } else {
        let config = match &a.config {
            Some(c) => read_config(c)?,
            None => TrainConfig::default(),
        };
        Trainer::new(RunSpec {
            scenario: a.scenario.clone(),
            seed: a.seed,
            total_steps: a.steps,
            config,
        })?
    };
    if trainer.finished() {
        eprintln!("{}: run already complete", a.out.display());
        return Ok(());
    }
    let total = trainer.total_updates() * trainer.spec.config.ppo.rollout_steps as u64;
    let bar =
        trainer::eval::progress_bar(total, "train", !a.quiet && std::io::stderr().is_terminal());
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:25}] {pos}/{len} steps {per_sec} eta {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar.set_position(trainer.steps);
    bar.reset_eta();
    let start = Instant::now();
    let steps_before = trainer.steps;
    let clock = move || start.elapsed().as_secs_f64();
    let mut on_update = |p: trainer::ppo::train::Progress| {
        bar.set_position(p.row.steps);
        let eval = p
            .row
            .eval_mcr
            .map(|m| format!(" eval {m:.0}%"))
            .unwrap_or_default();
        bar.set_message(format!(
            "train MCR {:.0}%{eval} ret {:.1}",
            p.row.mcr_window, p.row.mean_return
        ));
    };
    trainer.run(
        &a.out,
        RunOptions {
            clock: Some(&clock),
            on_update: Some(&mut on_update),
            stop_after: None,
        },
    )?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    let best = trainer
        .best
        .map(|b| format!("best eval MCR {:.1}% at update {}", b.mcr, b.update))
        .unwrap_or_default();
    eprintln!(
        "trained to {} steps ({} in this session, {secs:.1} s, {:.0} steps/s including evaluations); {best}; wrote {}/{{policy.ckpt,last.ckpt,curve.csv,config.toml}}",
        trainer.steps,
        trainer.steps - steps_before,
        (trainer.steps - steps_before) as f64 / secs.max(1e-9),
        a.out.display()
    );
    Ok(())
}

/// A2C, TRPO or TD3 (`trainer::baselines`): the same output files as PPO, and `--resume`
/// from the training state in `last.ckpt` (with the saved config unless `--config` is given,
/// which must then equal it).
fn run_baseline(a: &TrainArgs) -> Result<()> {
    let algo = trainer::baselines::Algo::parse(&a.algo).map_err(|_| {
        anyhow::anyhow!(
            "unknown --algo `{}`: expected ppo, a2c, trpo or td3",
            a.algo
        )
    })?;
    let config = match &a.config {
        Some(c) => trainer::baselines::BaselineConfig::from_file(c)?,
        None => trainer::baselines::BaselineConfig::default(),
    };
    let spec = trainer::baselines::Spec {
        algo,
        scenarios: a.scenario.clone(),
        steps: a.steps,
        seed: a.seed,
        config,
    };
    let bar = trainer::eval::progress_bar(
        a.steps,
        &format!("train {}", a.algo),
        !a.quiet && std::io::stderr().is_terminal(),
    );
    let start = Instant::now();
    let opts = trainer::baselines::TrainOptions {
        resume: a.resume,
        check_config: a.config.is_some(),
        stop_after: None,
    };
    let report = trainer::baselines::train_with(&spec, &a.out, &bar, &opts)?;
    bar.finish_and_clear();
    let resumed = match report.resumed_at {
        Some(at) if at >= report.steps => {
            eprintln!("{}: run already complete", a.out.display());
            return Ok(());
        }
        Some(at) => format!(" (resumed at {at})"),
        None => String::new(),
    };
    eprintln!(
        "trained {} to {} steps{resumed} in {:.1} s; wrote {}/{{policy.ckpt,last.ckpt,curve.csv,config.toml}}",
        a.algo,
        report.steps,
        start.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}

fn read_config(path: &PathBuf) -> Result<TrainConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading config {}", path.display()))?;
    TrainConfig::from_toml_str(&text).with_context(|| format!("config {}", path.display()))
}
