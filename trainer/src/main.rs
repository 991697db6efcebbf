//! `trainer`: evaluate, plot, train and export mission policies. See `trainer --help`.

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use trainer::report::terminal_safe;
use trainer::reward::RewardConfig;
use world::lock::LockError;
use world::out;
use world::scenario::Scenario;
use world::stdout::StdoutError;
use world::terminal::error_line;

mod cmd;

#[derive(Parser)]
#[command(
    name = "trainer",
    version,
    about = "Train, evaluate, plot and export dual-UAV reconnaissance policies"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate a policy with the paper's metrics (docs/spec.md section 7).
    Eval(EvalArgs),
    /// Draw one episode's trajectories like the paper's Fig. 7.
    Plot(PlotArgs),
    /// Train a policy (PPO, or the paper's baselines).
    Train(cmd::train::TrainArgs),
    /// Export a checkpoint as a compact, versioned, checksummed model blob for the runtime.
    Export(cmd::export::ExportArgs),
    /// Print a model blob's header and sizes and verify it as the runtime would.
    Inspect(cmd::export::InspectArgs),
    /// The paper's comparison: learning curves (Fig. 6), metrics and trajectories (Figs. 8, 9).
    Experiment(cmd::experiment::ExperimentArgs),
    /// Fly every layout of the fixed benchmark suite (scenarios/bench/) with each policy and
    /// the planner: MCR, RT, FL ratio and failures per radar count, JSON, MCR figure.
    Bench(cmd::bench::BenchArgs),
    /// Write the benchmark suite (scenarios/bench/) from its documented seed, or --check it.
    BenchGenerate(cmd::bench::BenchGenerateArgs),
}

#[derive(Args)]
struct EvalArgs {
    /// `straight`, `planner`, a checkpoint (`.ckpt`) or a model blob (`.bin`).
    #[arg(long)]
    policy: String,
    /// Scenario name (`paper-1`..`paper-4`, `random-N`, `dense-N`) or a `.toml` scenario file.
    #[arg(long, default_value = "paper-3")]
    scenario: String,
    /// Number of episodes; episode i uses seed `seed + i`.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// First episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print exactly one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Reward constants (TOML, the `[reward]` table of a training config or a bare table).
    #[arg(long)]
    config: Option<PathBuf>,
    /// How the UAVs fly.
    #[arg(long, value_parser = crate::cmd::airframe::parse_name, help = crate::cmd::airframe::HELP)]
    airframe: Option<String>,
}

#[derive(Args)]
struct PlotArgs {
    /// `straight`, `planner`, a checkpoint (`.ckpt`) or a model blob (`.bin`).
    #[arg(long)]
    policy: String,
    /// Scenario name or `.toml` file.
    #[arg(long, default_value = "paper-3")]
    scenario: String,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output figure, `.png` or `.svg`.
    #[arg(long)]
    out: PathBuf,
    /// How the UAVs fly.
    #[arg(long, value_parser = crate::cmd::airframe::parse_name, help = crate::cmd::airframe::HELP)]
    airframe: Option<String>,
}

/// The reward constants of `--config` (validated as `train` validates them), or the defaults.
pub(crate) fn load_reward(path: Option<&PathBuf>) -> Result<RewardConfig> {
    match path {
        Some(p) => Ok(RewardConfig::from_file(p)?),
        None => Ok(RewardConfig::default()),
    }
}

/// The most episodes `eval`, `bench` and `experiment generalization` fly per policy and
/// scenario (their statistics are kept in memory: 100 000 take a few MB).
pub(crate) const MAX_EPISODES: usize = 100_000;

fn eval(a: EvalArgs) -> Result<()> {
    anyhow::ensure!(
        (1..=MAX_EPISODES).contains(&a.episodes),
        "--episodes {}: must be 1..={MAX_EPISODES}",
        a.episodes
    );
    let mut scenario = Scenario::resolve(&a.scenario)?;
    cmd::airframe::choose(a.airframe.as_deref(), a.config.as_deref(), [&mut scenario])?;
    // The name as a terminal shows it (progress bar, table, errors); JSON gets it as read.
    let shown = terminal_safe(&scenario.name).into_owned();
    let name = std::mem::replace(&mut scenario.name, shown);
    let reward = load_reward(a.config.as_ref())?;
    let make = trainer::policies::resolve(&a.policy)?;
    let progress = std::io::stderr().is_terminal() && a.episodes >= 20;
    let (mut s, load) = trainer::eval::summarize_with_load(
        &scenario, &reward, &*make, a.episodes, a.seed, progress,
    )?;
    if a.json {
        s.scenario = name;
        // The load factor joins the JSON when an airframe was asked for or is not `paper`,
        // so that the paper reproduction's JSON stays what it was.
        if a.airframe.is_some() || scenario.airframe != runtime::Airframe::Paper {
            #[derive(serde::Serialize)]
            struct WithLoad<'a> {
                #[serde(flatten)]
                summary: &'a world::metrics::Summary,
                load_factor: &'a trainer::eval::LoadFactors,
            }
            let w = WithLoad {
                summary: &s,
                load_factor: &load,
            };
            out!("{}", serde_json::to_string(&w)?);
        } else {
            out!("{}", serde_json::to_string(&s)?);
        }
        return Ok(());
    }
    let opt =
        |v: Option<f64>, p: usize| v.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "-".into());
    out!(
        "policy {} on {} ({} episodes, seeds {}..{})",
        terminal_safe(&a.policy),
        s.scenario,
        s.episodes,
        a.seed,
        a.seed + a.episodes as u64 - 1
    );
    out!("  {:<22} {:>8}", "metric", "value");
    out!("  {:<22} {:>8.1}", "MCR %", s.mcr_pct);
    out!("  {:<22} {:>8.2}", "RT % (exposed steps)", s.rt_pct);
    out!("  {:<22} {:>8.2}", "PRC % (dwell steps)", s.prc_pct);
    out!("  {:<22} {:>8}", "FL km", opt(s.fl_km, 1));
    out!("  {:<22} {:>8}", "FL ratio", opt(s.fl_ratio, 3));
    out!("  {:<22} {:>8.1}", "mean steps", s.mean_steps);
    out!(
        "  {:<22} {:>8.2}",
        "jammer exposure %",
        s.jammer_exposure_pct
    );
    out!("  {:<22} {:>8}", "airframe", load.airframe);
    out!("  {:<22} {:>8.2}", "recon n p95 (g)", load.recon_p95);
    out!("  {:<22} {:>8.2}", "recon n max (g)", load.recon_max);
    out!("  {:<22} {:>8.2}", "jammer n p95 (g)", load.jammer_p95);
    out!("  {:<22} {:>8.2}", "jammer n max (g)", load.jammer_max);
    out!("  outcomes:");
    for (k, v) in &s.outcomes {
        out!("    {k:<18} {v:>6}");
    }
    Ok(())
}

fn plot(a: PlotArgs) -> Result<()> {
    let mut scenario = Scenario::resolve(&a.scenario)?;
    cmd::airframe::choose(a.airframe.as_deref(), None, [&mut scenario])?;
    let make = trainer::policies::resolve(&a.policy)?;
    let t = trainer::plot::fly(&scenario, &RewardConfig::default(), &*make, a.seed)?;
    let title = format!("{}: {}", a.policy, trainer::plot::title(&t));
    trainer::plot::save_trajectories(&a.out, &[(t, title)]).map_err(anyhow::Error::msg)?;
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

/// Runs the command; an error is printed as one line (`world::terminal::error_line`: never
/// a backtrace, whatever `RUST_BACKTRACE` says; long inputs cut) and exits with status 1, or
/// 75 (`EX_TEMPFAIL`) when the run directory is in use by another process (try again
/// later; `tools/sweep.py` does); a reader that closed standard output early ends it with
/// status 141 and no message.
fn main() -> std::process::ExitCode {
    let result = match Cli::parse().command {
        Command::Eval(a) => eval(a),
        Command::Plot(a) => plot(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Export(a) => cmd::export::run_export(a),
        Command::Inspect(a) => cmd::export::run_inspect(a),
        Command::Experiment(a) => cmd::experiment::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::BenchGenerate(a) => cmd::bench::generate(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if e.chain().any(StdoutError::is_closed) => std::process::ExitCode::from(141),
        Err(e) => {
            eprintln!("error: {}", error_line(e.as_ref()));
            if e.chain().any(LockError::is_busy) {
                std::process::ExitCode::from(75)
            } else {
                std::process::ExitCode::FAILURE
            }
        }
    }
}
