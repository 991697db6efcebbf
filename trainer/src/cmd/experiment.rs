//! `trainer experiment`: the paper's comparison (its section 4.3 and 4.5, Figs. 6, 8 and 9)
//! on our environment.
//!
//! - `convergence` trains every algorithm for every seed (all runs in parallel over the
//!   cores, one progress bar each) into `OUT/runs/<algo>/seed<k>/` and writes `curves.csv`,
//!   `convergence.png` (mean ± std over seeds), `runs.csv` and `convergence.md`.
//! - `generalization` evaluates every trained policy of `--runs` (and the classical planner)
//!   at each radar count on `random-N` (the table and `metrics.png`) and `paper-N` (the
//!   table and one trajectory figure per radar count, one panel per algorithm), and writes
//!   `table.csv`, `table.md`, `per_seed.csv`, `metrics.png`, `metrics-paper.png` and
//!   `trajectories-paper-N.png`.
//!
//! `--quick` shrinks every budget for CI (trainer/tests/experiment_quick.rs checks the
//! outputs).
use anyhow::{bail, ensure, Context, Result};
use clap::{Args, Subcommand};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;
use trainer::eval::run_episode;
use trainer::learn::{Algo, Config, Run, RunOptions, RunSpec, Status};
use trainer::pilot::{Pilot, PilotFactory};
use trainer::planner::Planner;
use trainer::policies::resolve;
use trainer::report::DrawError;
use trainer::report::{self, Curve, Row};
use trainer::reward::RewardConfig;
use world::metrics::{EpisodeStats, Summary};
use world::scenario::Scenario;

/// Arguments of `trainer experiment`.
#[derive(Args)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    which: Which,
}

#[derive(Subcommand)]
enum Which {
    /// Learning curves of every algorithm over seeds (the paper's Fig. 6).
    Convergence(ConvergenceArgs),
    /// Metrics and trajectories at each radar count (the paper's Figs. 8 and 9).
    Generalization(GeneralizationArgs),
}

/// Arguments of `trainer experiment convergence`.
#[derive(Args)]
pub struct ConvergenceArgs {
    /// Algorithms, comma-separated: ppo, a2c, trpo, td3.
    #[arg(long, default_value = "ppo,a2c,trpo,td3")]
    algos: String,
    /// Number of seeds per algorithm (seeds `--seed`, `--seed` + 1, ...).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Environment-step budget of every run (rounded up to whole updates).
    #[arg(long, default_value_t = 300_000)]
    steps: u64,
    /// Budget of the TD3 runs when it must differ from `--steps` (TD3 costs several times
    /// more compute per environment step than the on-policy learners).
    #[arg(long)]
    td3_steps: Option<u64>,
    /// Training scenarios (a name, a `.toml` file or a mixture).
    #[arg(long, default_value = "mix:random-1..4")]
    scenario: String,
    /// Config of the PPO runs (the one schema: `[run]`, `[ppo]`, `[reward]`, ...); the
    /// defaults when absent.
    #[arg(long)]
    ppo_config: Option<PathBuf>,
    /// Config of the A2C, TRPO and TD3 runs (the same schema; their own `[run]` schedule
    /// when it differs from PPO's); the defaults when absent.
    #[arg(long)]
    baseline_config: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Keep runs that already finished in `OUT/runs` (same steps, scenario, seed and
    /// config) instead of training them again.
    #[arg(long)]
    reuse: bool,
    /// Tiny budgets for CI.
    #[arg(long)]
    quick: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    #[arg(long, value_parser = crate::cmd::airframe::parse_name, help = crate::cmd::airframe::HELP)]
    airframe: Option<String>,
}

/// Arguments of `trainer experiment generalization`.
#[derive(Args)]
pub struct GeneralizationArgs {
    /// Algorithms, comma-separated (their policies are read from `--runs`); the planner is
    /// always added.
    #[arg(long, default_value = "ppo,a2c,trpo,td3")]
    algos: String,
    /// Radar counts: `1..4` or `1,2,3`.
    #[arg(long, default_value = "1..4")]
    radars: String,
    /// Evaluation episodes per policy and scenario (seeds 0..N-1).
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// The output directory of `experiment convergence` (policies in `runs/<algo>/seed*/`).
    #[arg(long)]
    runs: PathBuf,
    /// More policies to evaluate beside the algorithms, as `LABEL=PATH` (a `.ckpt` or a `.bin`
    /// model blob; repeatable),
    /// e.g. `default=models/default/final.ckpt`.
    #[arg(long, value_name = "LABEL=PATH")]
    extra: Vec<String>,
    /// Episode seed of the trajectory figures.
    #[arg(long, default_value_t = 0)]
    figure_seed: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Tiny budgets for CI (5 episodes).
    #[arg(long)]
    quick: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    #[arg(long, value_parser = crate::cmd::airframe::parse_name, help = crate::cmd::airframe::HELP)]
    airframe: Option<String>,
}

/// Runs `trainer experiment`.
pub fn run(a: ExperimentArgs) -> Result<()> {
    match a.which {
        Which::Convergence(c) => convergence(c),
        Which::Generalization(g) => generalization(g),
    }
}

fn parse_algos(s: &str) -> Result<Vec<Algo>> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let l = Algo::parse(part).map_err(|_| {
            anyhow::anyhow!("--algos: unknown algorithm `{part}` (expected ppo, a2c, trpo, td3)")
        })?;
        ensure!(!out.contains(&l), "--algos: `{part}` given twice");
        out.push(l);
    }
    ensure!(
        !out.is_empty(),
        "--algos: give at least one of ppo, a2c, trpo, td3"
    );
    Ok(out)
}

fn parse_radars(s: &str) -> Result<Vec<usize>> {
    let max = runtime::threat::MAX_RADARS;
    let bad = || {
        anyhow::anyhow!(
            "--radars `{s}`: expected a range like 1..4 or a list like 1,2,3 (each 1..={max})"
        )
    };
    let v: Vec<usize> = if let Some((lo, hi)) = s.split_once("..") {
        let lo: usize = lo.trim().parse().map_err(|_| bad())?;
        let hi: usize = hi
            .trim()
            .trim_start_matches('=')
            .parse()
            .map_err(|_| bad())?;
        ensure!(lo <= hi, bad());
        (lo..=hi).collect()
    } else {
        s.split(',')
            .map(|p| p.trim().parse::<usize>().map_err(|_| bad()))
            .collect::<Result<_>>()?
    };
    ensure!(
        !v.is_empty() && v.iter().all(|&n| (1..=max).contains(&n)),
        bad()
    );
    let mut d = v.clone();
    d.dedup();
    ensure!(d.len() == v.len(), bad());
    Ok(v)
}

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template("{prefix:>10} [{bar:25}] {pos}/{len} {per_sec} eta {eta} {msg}")
        .expect("static template")
        .progress_chars("=> ")
}

/// The budgets of `--quick`: every run small enough for CI.
fn quick(mut c: Config) -> Config {
    c.run.curve_every = 256;
    c.run.eval_every = 1024;
    c.run.eval_episodes = 3;
    c.run.checkpoint_every = 1024;
    let p = &mut c.ppo;
    p.num_envs = 2;
    p.rollout_steps = 512;
    p.minibatch = 128;
    p.epochs = 2;
    c.a2c.num_envs = 2;
    c.trpo.num_envs = 2;
    c.trpo.rollout_steps = 512;
    c.trpo.vf_epochs = 2;
    c.td3.num_envs = 2;
    c.td3.learning_starts = 512;
    c.td3.batch = 32;
    c.td3.buffer = 10_000;
    c
}

/// The largest curve.csv read: a billion-step run at the default 2048-step rows writes
/// about 100 MB.
const MAX_CURVE_BYTES: u64 = 1 << 30;

/// The largest done.txt read (the trainer writes about 200 bytes).
const MAX_MARKER_BYTES: u64 = 64 << 10;

/// Reads a curve.csv: the `steps` and `mean_return` columns.
fn read_curve(path: &Path) -> Result<Vec<(u64, f64)>> {
    let bytes = world::files::read_capped(path, MAX_CURVE_BYTES)?;
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("{}: not UTF-8 text", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{}: no `{name}` column", path.display()))
    };
    let (cs, cr) = (col("steps")?, col("mean_return")?);
    let mut pts = Vec::new();
    for (i, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        let get = |c: usize| f.get(c).copied().unwrap_or("");
        let steps: u64 = get(cs)
            .parse()
            .with_context(|| format!("{} line {}: steps", path.display(), i + 2))?;
        let ret: f64 = get(cr)
            .parse()
            .with_context(|| format!("{} line {}: mean_return", path.display(), i + 2))?;
        pts.push((steps, ret));
    }
    Ok(pts)
}

/// One finished training run.
struct RunResult {
    algo: Algo,
    seed: u64,
    steps: u64,
    wall_s: f64,
    best_mcr: Option<f64>,
    best_at: Option<u64>,
    curve: Vec<(u64, f64)>,
    reused: bool,
}

fn done_marker(dir: &Path) -> PathBuf {
    dir.join("done.txt")
}

/// What a finished run's `done.txt` starts with: `--reuse` keeps a run only if this matches
/// (scenario, budget, seed and an FNV-1a hash of the full config).
fn marker_text(scenario: &str, steps: u64, seed: u64, config: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in config.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    format!("scenario={scenario}\nsteps={steps}\nseed={seed}\nconfig={h:016x}\n")
}

fn train_one(
    algo: Algo,
    seed: u64,
    a: &ConvergenceArgs,
    cfg: &Config,
    dir: &Path,
    bar: &ProgressBar,
) -> Result<RunResult> {
    let budget = match algo {
        Algo::Td3 => a.td3_steps.unwrap_or(a.steps),
        _ => a.steps,
    };
    let config_text = cfg.to_toml();
    let marker = marker_text(&a.scenario, budget, seed, &config_text);
    // One process writes a run directory at a time (as `trainer train`).
    let _lock = super::train::lock_run(dir)?;
    if a.reuse {
        let marker_bytes = world::files::read_capped(&done_marker(dir), MAX_MARKER_BYTES);
        if let Ok(text) = marker_bytes.map(|b| String::from_utf8_lossy(&b).into_owned()) {
            if text.starts_with(&marker) {
                let wall_s = text
                    .lines()
                    .find_map(|l| l.strip_prefix("wall_s="))
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0.0);
                let best = |k: &str| {
                    text.lines()
                        .find_map(|l| l.strip_prefix(k))
                        .and_then(|v| v.parse::<f64>().ok())
                };
                let curve = read_curve(&dir.join("curve.csv"))?;
                bar.finish_with_message("reused");
                return Ok(RunResult {
                    algo,
                    seed,
                    steps: curve.last().map_or(0, |p| p.0),
                    wall_s,
                    best_mcr: best("best_mcr="),
                    best_at: best("best_at=").map(|v| v as u64),
                    curve,
                    reused: true,
                });
            }
        }
    }
    let t0 = Instant::now();
    let mut run = Run::new(RunSpec {
        algo,
        scenario: a.scenario.clone(),
        seed,
        steps: budget,
        config: cfg.clone(),
    })?;
    // Trained afresh: nothing of an earlier run here (its done.txt above all) may survive
    // beside this one's files should it be killed.
    super::train::remove_run(dir, "replacing the earlier run")?;
    bar.set_length(budget);
    let clock = move || t0.elapsed().as_secs_f64();
    let mut on_round = |s: Status| {
        bar.set_position(s.steps);
        if let Some(row) = s.row {
            bar.set_message(format!(
                "ret {:.1} train MCR {:.0}%",
                row.mean_return, row.mcr_window
            ));
        }
    };
    run.run(
        dir,
        RunOptions {
            clock: Some(&clock),
            on_round: Some(&mut on_round),
            stop_after: None,
        },
    )?;
    let curve = run
        .curve()
        .iter()
        .map(|r| (r.steps, r.mean_return as f64))
        .collect();
    let (steps, best_mcr, best_at) = (
        run.steps(),
        run.best().map(|b| b.mcr),
        run.best().map(|b| b.steps),
    );
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_with_message(format!("done in {wall_s:.0} s"));
    let mut text = marker;
    text.push_str(&format!("wall_s={wall_s:.1}\n"));
    if let (Some(m), Some(s)) = (best_mcr, best_at) {
        text.push_str(&format!("best_mcr={m}\nbest_at={s}\n"));
    }
    world::files::write_atomic(&done_marker(dir), text.as_bytes())
        .with_context(|| format!("writing {}", done_marker(dir).display()))?;
    Ok(RunResult {
        algo,
        seed,
        steps,
        wall_s,
        best_mcr,
        best_at,
        curve,
        reused: false,
    })
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

fn convergence(mut a: ConvergenceArgs) -> Result<()> {
    let algos = parse_algos(&a.algos)?;
    if a.quick {
        a.seeds = a.seeds.min(2);
        a.steps = a.steps.min(3072);
        a.td3_steps = a.td3_steps.map(|s| s.min(3072));
    }
    ensure!(a.td3_steps != Some(0), "--td3-steps must be at least 1");
    ensure!(a.seeds >= 1 && a.seeds <= 100, "--seeds must be 1..=100");
    ensure!(a.steps >= 1, "--steps must be at least 1");
    let mut scenarios = Scenario::resolve_set(&a.scenario)?;
    ensure!(!scenarios.is_empty(), "--scenario gave no scenarios");
    crate::cmd::airframe::choose(a.airframe.as_deref(), None, &mut scenarios)?;
    let read = |p: &Option<PathBuf>| -> Result<Config> {
        let mut c = match p {
            Some(p) => Config::from_file(p)?,
            None => Config::default(),
        };
        crate::cmd::airframe::override_training(&mut c, a.airframe.as_deref());
        Ok(if a.quick { quick(c) } else { c })
    };
    let (ppo_cfg, base_cfg) = (read(&a.ppo_config)?, read(&a.baseline_config)?);
    // One convergence writes an output directory at a time (its tables and runs/).
    let _lock = super::train::lock_run(&a.out)?;
    let show = !a.quiet && std::io::stderr().is_terminal();
    let multi = MultiProgress::new();
    if !show {
        multi.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    // Longest runs first so that the two cores finish together.
    let mut jobs: Vec<(Algo, u64)> = Vec::new();
    let order = [Algo::Td3, Algo::Ppo, Algo::Trpo, Algo::A2c];
    for l in order.iter().filter(|l| algos.contains(l)) {
        for s in 0..a.seeds {
            jobs.push((*l, a.seed + s));
        }
    }
    let bars: Vec<ProgressBar> = jobs
        .iter()
        .map(|(l, s)| {
            let b = multi.add(ProgressBar::new(
                a.td3_steps.unwrap_or(a.steps).max(a.steps),
            ));
            b.set_style(bar_style());
            b.set_prefix(format!("{} s{}", l.name(), s));
            b
        })
        .collect();
    let t0 = Instant::now();
    let results: Vec<Result<RunResult>> = jobs
        .par_iter()
        .zip(bars.par_iter())
        // One job per task, so that an idle core takes the next run.
        .with_max_len(1)
        .map(|((l, s), bar)| {
            let dir = a.out.join("runs").join(l.name()).join(format!("seed{s}"));
            let cfg = if *l == Algo::Ppo { &ppo_cfg } else { &base_cfg };
            train_one(*l, *s, &a, cfg, &dir, bar).with_context(|| format!("{} seed {s}", l.name()))
        })
        .collect();
    let wall = t0.elapsed().as_secs_f64();
    let mut runs = Vec::new();
    for r in results {
        runs.push(r?);
    }
    // Report in the order the user gave.
    runs.sort_by_key(|r| (algos.iter().position(|l| *l == r.algo), r.seed));
    let curves: Vec<Curve> = runs
        .iter()
        .map(|r| Curve {
            algo: r.algo.name().to_string(),
            seed: r.seed,
            points: r.curve.clone(),
        })
        .collect();
    write(
        &a.out.join("curves.csv"),
        report::curves_csv(&curves).as_bytes(),
    )?;
    report::save_convergence(&a.out.join("convergence.png"), &curves)
        .map_err(anyhow::Error::msg)?;
    let mut csv = String::from(
        "algo,seed,steps,wall_s,final_mean_return,best_val_mcr_pct,best_at_steps,reused\n",
    );
    for r in &runs {
        csv.push_str(&format!(
            "{},{},{},{:.1},{},{},{},{}\n",
            r.algo.name(),
            r.seed,
            r.steps,
            r.wall_s,
            r.curve
                .last()
                .map(|p| format!("{:.3}", p.1))
                .unwrap_or_default(),
            r.best_mcr.map(|m| format!("{m:.2}")).unwrap_or_default(),
            r.best_at.map(|s| s.to_string()).unwrap_or_default(),
            r.reused
        ));
    }
    write(&a.out.join("runs.csv"), csv.as_bytes())?;
    let td3_note = match a.td3_steps {
        Some(t) if t != a.steps && algos.contains(&Algo::Td3) => {
            format!(" (TD3: {t})")
        }
        _ => String::new(),
    };
    let mut md = format!(
        "Training set `{}`, {}{td3_note} steps per run, seeds {}..{}; wall time of the whole command {:.0} s on {} threads (runs reused from an earlier call count their own wall time only).\n\n",
        a.scenario,
        a.steps,
        a.seed,
        a.seed + a.seeds - 1,
        wall,
        rayon::current_num_threads()
    );
    md.push_str("| algorithm | final mean return (mean ± std over seeds) | best validation MCR % (mean ± std) | wall s per run (mean) |\n| --- | --- | --- | --- |\n");
    for l in &algos {
        let rs: Vec<&RunResult> = runs.iter().filter(|r| r.algo == *l).collect();
        let fin: Vec<f64> = rs
            .iter()
            .filter_map(|r| r.curve.last().map(|p| p.1))
            .collect();
        let best: Vec<f64> = rs.iter().filter_map(|r| r.best_mcr).collect();
        let walls: Vec<f64> = rs.iter().map(|r| r.wall_s).collect();
        let (fm, fs) = mean_std(&fin);
        let (bm, bs) = mean_std(&best);
        md.push_str(&format!(
            "| {} | {fm:.1} ± {fs:.1} | {bm:.1} ± {bs:.1} | {:.0} |\n",
            l.name().to_uppercase(),
            mean_std(&walls).0
        ));
    }
    write(&a.out.join("convergence.md"), md.as_bytes())?;
    eprintln!(
        "convergence: {} runs in {wall:.0} s; wrote {}/{{curves.csv,convergence.png,runs.csv,convergence.md}} and runs/",
        runs.len(),
        a.out.display()
    );
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    world::files::write_atomic(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// A policy to evaluate: algorithm label, training seed, factory.
struct Entry {
    algo: String,
    seed: Option<u64>,
    make: Box<PilotFactory>,
}

fn load_entries(runs: &Path, algos: &[Algo], extra: &[String]) -> Result<Vec<Entry>> {
    let mut out = Vec::new();
    for l in algos {
        let dir = runs.join("runs").join(l.name());
        let mut seeds: Vec<u64> = std::fs::read_dir(&dir)
            .with_context(|| format!("{}: no trained {} policies (run `trainer experiment convergence --out {}` first)", dir.display(), l.name(), runs.display()))?
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_prefix("seed")).and_then(|n| n.parse().ok()))
            .collect();
        seeds.sort_unstable();
        ensure!(!seeds.is_empty(), "{}: no seed directories", dir.display());
        for s in seeds {
            let path = dir.join(format!("seed{s}")).join("policy.ckpt");
            out.push(Entry {
                algo: l.name().to_string(),
                seed: Some(s),
                make: resolve(&path.to_string_lossy())?,
            });
        }
    }
    for x in extra {
        let Some((label, path)) = x.split_once('=') else {
            bail!("--extra `{x}`: expected LABEL=PATH (.ckpt or .bin)");
        };
        ensure!(
            !label.is_empty()
                && label != "planner"
                && !out.iter().any(|e| e.algo == label)
                && label
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)),
            "--extra `{x}`: the label must be new, not `planner`, and [A-Za-z0-9-_.] only"
        );
        out.push(Entry {
            algo: label.to_string(),
            seed: None,
            make: resolve(path)?,
        });
    }
    out.push(Entry {
        algo: "planner".into(),
        seed: None,
        make: Box::new(|| Box::new(Planner::default()) as Box<dyn Pilot>),
    });
    Ok(out)
}

fn generalization(mut a: GeneralizationArgs) -> Result<()> {
    let algos = parse_algos(&a.algos)?;
    let radars = parse_radars(&a.radars)?;
    if a.quick {
        a.episodes = a.episodes.min(5);
    }
    ensure!(
        (1..=crate::MAX_EPISODES).contains(&a.episodes),
        "--episodes must be 1..={}",
        crate::MAX_EPISODES
    );
    let entries = load_entries(&a.runs, &algos, &a.extra)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let reward = RewardConfig::default();
    let mut scen: Vec<(usize, Scenario)> = Vec::new();
    for &n in &radars {
        scen.push((n, Scenario::by_name(&format!("random-{n}"))?));
        if n <= 4 {
            scen.push((n, Scenario::by_name(&format!("paper-{n}"))?));
        }
    }
    crate::cmd::airframe::choose(a.airframe.as_deref(), None, scen.iter_mut().map(|(_, s)| s))?;
    let show = !a.quiet && std::io::stderr().is_terminal();
    let total = (entries.len() * scen.len() * a.episodes) as u64;
    let bar = trainer::eval::progress_bar(total, "generalization", show);
    let t0 = Instant::now();
    // Every (policy, scenario, episode) on all cores; results in a fixed order.
    let jobs: Vec<(usize, usize)> = (0..entries.len())
        .flat_map(|e| (0..scen.len()).map(move |s| (e, s)))
        .collect();
    let episodes = a.episodes as u64;
    let results: Vec<Result<Vec<EpisodeStats>>> = jobs
        .par_iter()
        .with_max_len(1)
        .map(|&(e, s)| {
            (0..episodes)
                .into_par_iter()
                .map(|i| {
                    let r = run_episode(&scen[s].1, &reward, &*entries[e].make, i);
                    bar.inc(1);
                    r.map_err(anyhow::Error::from)
                })
                .collect()
        })
        .collect();
    bar.finish_and_clear();
    let mut per: Vec<Vec<EpisodeStats>> = Vec::new();
    for r in results {
        per.push(r?);
    }
    let wall_eval = t0.elapsed().as_secs_f64();
    // Pool the seeds of each algorithm per scenario.
    let labels: Vec<String> = {
        let mut v: Vec<String> = Vec::new();
        for e in &entries {
            if !v.contains(&e.algo) {
                v.push(e.algo.clone());
            }
        }
        v
    };
    let mut rows_random = Vec::new();
    let mut rows_paper = Vec::new();
    let mut per_seed =
        String::from("algo,seed,scenario,radars,episodes,mcr_pct,rt_pct,prc_pct,fl_km,fl_ratio\n");
    for (si, (n, sc)) in scen.iter().enumerate() {
        for lab in &labels {
            let mut pooled = Vec::new();
            for (ei, e) in entries.iter().enumerate() {
                if &e.algo != lab {
                    continue;
                }
                let eps = &per[ei * scen.len() + si];
                let s = Summary::of(&sc.name, eps);
                let o = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_default();
                per_seed.push_str(&format!(
                    "{},{},{},{},{},{:.2},{:.4},{:.4},{},{}\n",
                    lab,
                    e.seed.map(|s| s.to_string()).unwrap_or_default(),
                    sc.name,
                    n,
                    s.episodes,
                    s.mcr_pct,
                    s.rt_pct,
                    s.prc_pct,
                    o(s.fl_km),
                    o(s.fl_ratio)
                ));
                pooled.extend_from_slice(eps);
            }
            let row = Row {
                algo: lab.clone(),
                radars: *n,
                summary: Summary::of(&sc.name, &pooled),
            };
            if sc.name.starts_with("paper-") {
                rows_paper.push(row);
            } else {
                rows_random.push(row);
            }
        }
    }
    let mut all = rows_random.clone();
    all.extend(rows_paper.iter().cloned());
    all.sort_by(|x, y| {
        (x.radars, x.summary.scenario.starts_with("paper"))
            .cmp(&(y.radars, y.summary.scenario.starts_with("paper")))
    });
    write(&a.out.join("table.csv"), report::table_csv(&all).as_bytes())?;
    let mut md = format!(
        "{} episodes (seeds 0..{}) per policy and scenario; learned algorithms pool their {} training seeds' policies; planner: the classical planner.\n\n",
        a.episodes,
        a.episodes - 1,
        entries.iter().filter(|e| e.algo == labels[0]).count()
    );
    md.push_str(&report::table_md(&all));
    write(&a.out.join("table.md"), md.as_bytes())?;
    write(&a.out.join("per_seed.csv"), per_seed.as_bytes())?;
    report::save_metrics(&a.out.join("metrics.png"), &rows_random).map_err(anyhow::Error::msg)?;
    if !rows_paper.is_empty() {
        report::save_metrics(&a.out.join("metrics-paper.png"), &rows_paper)
            .map_err(anyhow::Error::msg)?;
    }
    // Fig. 8: one figure per radar count, a panel per algorithm (its first seed's policy).
    for &n in radars.iter().filter(|&&n| n <= 4) {
        let sc = Scenario::by_name(&format!("paper-{n}"))?;
        let mut panels = Vec::new();
        for lab in &labels {
            let Some(e) = entries.iter().find(|e| &e.algo == lab) else {
                continue;
            };
            let t = trainer::plot::fly(&sc, &reward, &*e.make, a.figure_seed)?;
            let who = match e.seed {
                Some(s) => format!("{} (seed {s})", lab.to_uppercase()),
                None => lab.to_uppercase(),
            };
            let outcome = t.outcome.map(|o| o.name()).unwrap_or("running");
            let title = format!("{who}: {outcome}, {} steps", t.steps);
            panels.push((t, title));
        }
        let path = a.out.join(format!("trajectories-paper-{n}.png"));
        save_grid(&path, &panels)?;
    }
    eprintln!(
        "generalization: {} policies x {} scenarios x {} episodes in {wall_eval:.0} s; wrote {}",
        entries.len(),
        scen.len(),
        a.episodes,
        a.out.display()
    );
    Ok(())
}

/// Trajectory panels in a grid of up to 3 columns, 320 px each (small files for results/).
fn save_grid(out: &Path, panels: &[(trainer::plot::Trajectory, String)]) -> Result<()> {
    use plotters::prelude::*;
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (320 * cols as u32, 320 * rows as u32);
    let draw = |p: &Path| -> std::result::Result<(), DrawError> {
        let root = BitMapBackend::new(p, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| DrawError(e.to_string()))?;
        for (area, (t, title)) in root.split_evenly((rows, cols)).iter().zip(panels) {
            trainer::plot::draw_on(area, t, title)?;
        }
        root.present().map_err(|e| DrawError(e.to_string()))
    };
    ensure!(
        out.extension().and_then(|e| e.to_str()) == Some("png"),
        "{}: trajectory grids are PNG",
        out.display()
    );
    let no_svg = |_: &Path| Err(DrawError("trajectory grids are PNG".into()));
    Ok(report::save_figure(out, draw, no_svg)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algos_and_radars_parse_and_bad_input_is_an_error() {
        assert_eq!(parse_algos("ppo,td3").unwrap(), vec![Algo::Ppo, Algo::Td3]);
        assert!(parse_algos("ppo,ppo").is_err());
        assert!(parse_algos("sac").is_err());
        assert!(parse_algos("").is_err());
        assert_eq!(parse_radars("1..4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_radars("2,3").unwrap(), vec![2, 3]);
        assert!(parse_radars("4..1").is_err());
        assert!(parse_radars("0..2").is_err());
        assert!(parse_radars("1..99").is_err());
        assert!(parse_radars("x").is_err());
        assert!(parse_radars("2,2").is_err());
    }
}
