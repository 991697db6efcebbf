//! `trainer bench` (every layout of the fixed suite, per radar count, against the planner)
//! and `trainer bench-generate` (writes the suite once from its documented seed).
use anyhow::{ensure, Context, Result};
use clap::Args;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;
use trainer::bench::{self, Entry};
use trainer::pilot::Pilot;
use trainer::planner::Planner;
use trainer::report::terminal_safe;
use world::bench::{LAYOUTS_PER_COUNT, SUITE_DIR};
use world::out;

/// Arguments of `trainer bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// A policy to bench: a checkpoint (`.ckpt`), a model blob (`.bin`), `straight` or
    /// `planner`, `planner-clairvoyant`, optionally labelled as `LABEL=PATH`; repeatable.
    /// The planner is always added as the reference, and on a suite of threats that change
    /// in flight (scenarios/bench-popup, scenarios/bench-mobile) `planner-clairvoyant` too.
    #[arg(long, required = true, value_name = "[LABEL=]POLICY")]
    policy: Vec<String>,
    /// The suite: a directory of scenario files (`trainer bench-generate` writes it):
    /// scenarios/bench (dense belts), scenarios/bench-popup or scenarios/bench-mobile.
    #[arg(long, default_value = SUITE_DIR)]
    suite: PathBuf,
    /// Episodes per layout; episode i of every layout uses seed `seed + i`.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// First episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// For CI: the first 5 layouts of each radar count, at most 2 episodes each.
    #[arg(long)]
    quick: bool,
    /// Write the results as JSON here.
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
    /// Draw MCR against radar count here (`.png` or `.svg`).
    #[arg(long, value_name = "OUT")]
    plot: Option<PathBuf>,
    /// Reward constants (TOML), as `trainer eval --config` (they change only the returns).
    #[arg(long)]
    config: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// How the UAVs fly.
    #[arg(long, value_parser = crate::cmd::airframe::parse_name, help = crate::cmd::airframe::HELP)]
    airframe: Option<String>,
}

/// Arguments of `trainer bench-generate`.
#[derive(Args)]
pub struct BenchGenerateArgs {
    /// Which suite: `dense` (scenarios/bench), `popup` (scenarios/bench-popup) or `mobile`
    /// (scenarios/bench-mobile).
    #[arg(long, default_value = "dense")]
    family: String,
    /// Output directory (default: the suite's own).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Compare with the files in `--out` instead of writing (fails on any difference).
    #[arg(long)]
    check: bool,
}

/// Splits `LABEL=POLICY` (a label is not a path: it holds no `/`).
fn label_and_policy(arg: &str) -> (String, String) {
    match arg.split_once('=') {
        Some((l, p)) if !l.is_empty() && !l.contains('/') && !p.is_empty() => {
            (l.to_string(), p.to_string())
        }
        _ => (arg.to_string(), arg.to_string()),
    }
}

/// Runs `trainer bench`.
pub fn run(a: BenchArgs) -> Result<()> {
    let (per_count, episodes) = if a.quick {
        (Some(5), a.episodes.min(2))
    } else {
        (None, a.episodes)
    };
    ensure!(
        (1..=crate::MAX_EPISODES).contains(&episodes),
        "--episodes must be 1..={}",
        crate::MAX_EPISODES
    );
    if let Some(p) = &a.plot {
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        ensure!(
            ext.eq_ignore_ascii_case("png") || ext.eq_ignore_ascii_case("svg"),
            "--plot {}: figures must end in .png or .svg",
            p.display()
        );
    }
    let reward = crate::load_reward(a.config.as_ref())?;
    let mut entries = Vec::new();
    for arg in &a.policy {
        let (label, policy) = label_and_policy(arg);
        ensure!(
            !entries.iter().any(|e: &Entry| e.label == label),
            "--policy {}: given twice (label them LABEL=PATH)",
            terminal_safe(&label)
        );
        let make = trainer::policies::resolve(&policy)?;
        entries.push(Entry {
            label,
            policy,
            make,
        });
    }
    if !entries.iter().any(|e| e.policy == "planner") {
        entries.push(Entry {
            label: "planner".into(),
            policy: "planner".into(),
            make: Box::new(|| Box::new(Planner::default()) as Box<dyn Pilot>),
        });
    }
    let mut suite = world::bench::load(&a.suite, per_count)?;
    // On threats that change in flight the planner knows only what its sensor reports; the
    // planner that knows every threat from the start is its upper reference.
    let changing = suite
        .iter()
        .any(|(_, g)| g.iter().any(|l| l.scenario.changes.any()));
    if changing && !entries.iter().any(|e| e.policy == "planner-clairvoyant") {
        entries.push(Entry {
            label: "planner-clairvoyant".into(),
            policy: "planner-clairvoyant".into(),
            make: trainer::policies::resolve("planner-clairvoyant")?,
        });
    }
    crate::cmd::airframe::choose(
        a.airframe.as_deref(),
        a.config.as_deref(),
        suite
            .iter_mut()
            .flat_map(|(_, g)| g.iter_mut().map(|l| &mut l.scenario)),
    )?;
    let layouts: usize = suite.iter().map(|(_, g)| g.len()).sum();
    let show = !a.quiet && std::io::stderr().is_terminal();
    let total = (entries.len() * layouts * episodes) as u64;
    let bar = trainer::eval::progress_bar(total, "bench", show);
    let t0 = Instant::now();
    let results = bench::run(&suite, &entries, &reward, episodes, a.seed, &bar)?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let per: Vec<String> = suite
        .iter()
        .map(|(n, g)| format!("{n}:{}", g.len()))
        .collect();
    out!(
        "bench {}: {layouts} layouts (radars:layouts {}), {episodes} episodes each (seeds {}..{}), {} policies, {wall:.1} s",
        terminal_safe(&a.suite.display().to_string()),
        per.join(" "),
        a.seed,
        a.seed + episodes as u64 - 1,
        entries.len()
    );
    out!();
    print!("{}", bench::mcr_table_md(&results));
    out!();
    print!("{}", bench::detail_table_md(&results));
    if let Some(out) = &a.json {
        let doc = serde_json::json!({
            "suite": a.suite.display().to_string(),
            "layouts": layouts,
            "episodes_per_layout": episodes,
            "seed": a.seed,
            "quick": a.quick,
            "wall_s": wall,
            "policies": results,
        });
        let text = serde_json::to_string_pretty(&doc)? + "\n";
        world::files::write_atomic(out, text.as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
        eprintln!("wrote {}", out.display());
    }
    if let Some(out) = &a.plot {
        let title = format!(
            "Benchmark: MCR by radar count ({} layouts per count, {episodes} episodes each)",
            suite.first().map(|(_, g)| g.len()).unwrap_or(0)
        );
        trainer::report::save_mcr_by_radars(out, &bench::mcr_series(&results), &title)
            .map_err(anyhow::Error::msg)?;
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// Runs `trainer bench-generate`.
pub fn generate(a: BenchGenerateArgs) -> Result<()> {
    let Some(suite) = world::bench::SUITES
        .into_iter()
        .find(|s| s.family == a.family)
    else {
        anyhow::bail!(
            "--family {}: expected dense, popup or mobile",
            terminal_safe(&a.family)
        );
    };
    let out_dir = a.out.clone().unwrap_or_else(|| PathBuf::from(suite.dir));
    let files = suite.generate(LAYOUTS_PER_COUNT)?;
    let seed = suite.seed;
    if a.check {
        let mut differ = Vec::new();
        for (name, text) in &files {
            let p = out_dir.join(name);
            let got = world::files::read_capped(&p, world::scenario::MAX_SCENARIO_FILE_BYTES);
            if got.ok().as_deref() != Some(text.as_bytes()) {
                differ.push(name.clone());
            }
        }
        ensure!(
            differ.is_empty(),
            "{}: {} of {} files missing or different from the generator's (first: {})",
            out_dir.display(),
            differ.len(),
            files.len(),
            differ[0]
        );
        out!(
            "{}: all {} files as generated from seed {seed}",
            out_dir.display(),
            files.len()
        );
        return Ok(());
    }
    for (name, text) in &files {
        let p = out_dir.join(name);
        world::files::write_atomic(&p, text.as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
    }
    out!(
        "wrote {} layouts ({LAYOUTS_PER_COUNT} per radar count 1..={}) from seed {seed} into {}",
        files.len(),
        suite.max_count,
        out_dir.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_split_only_when_they_are_not_paths() {
        assert_eq!(
            label_and_policy("new=runs/x/policy.ckpt"),
            ("new".into(), "runs/x/policy.ckpt".into())
        );
        assert_eq!(
            label_and_policy("models/default.bin"),
            ("models/default.bin".into(), "models/default.bin".into())
        );
        assert_eq!(
            label_and_policy("runs/a=b/p.ckpt"),
            ("runs/a=b/p.ckpt".into(), "runs/a=b/p.ckpt".into())
        );
    }
}
