//! Evaluation: fly N episodes (seeds `S .. S + N`) with a pilot, in parallel, and compute
//! the metrics of docs/spec.md section 7.

use crate::env::Env;
use crate::pilot::PilotFactory;
use crate::reward::RewardConfig;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use runtime::mission::RING_KM;
use world::metrics::{EpisodeStats, Summary};
use world::path::{shortest_path_to_ring, Disc};
use world::scenario::{Scenario, ScenarioError};

/// Flies one episode to its end and returns its statistics (with the shortest safe path
/// filled in).
pub fn run_episode(
    scenario: &Scenario,
    reward: &RewardConfig,
    make: &PilotFactory,
    seed: u64,
) -> Result<EpisodeStats, ScenarioError> {
    let mut env = Env::new(scenario.clone(), reward.clone(), seed)?;
    let start = env.state().recon.pos;
    let mut pilot = make();
    pilot.reset(&env);
    while !env.done() {
        let a = pilot.act(&env);
        env.step(a);
    }
    Ok(final_stats(&env, start))
}

/// An episode's statistics with the shortest safe path from the recon's `start` to the
/// ring filled in (the FL-ratio denominator), as every evaluation reports them.
pub fn final_stats(env: &Env, start: runtime::Vec2) -> EpisodeStats {
    let mut stats = env.stats().clone();
    let discs: Vec<Disc> = env
        .radars()
        .iter()
        .map(|r| Disc {
            centre: r.centre,
            radius_km: r.radius_km,
        })
        .collect();
    stats.shortest_safe_km =
        shortest_path_to_ring(start, &discs, env.scenario().target, RING_KM).map(|p| p.length_km);
    stats
}

/// A progress bar on stderr (hidden when `show` is false or stderr is not a terminal).
pub fn progress_bar(len: u64, what: &str, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// Flies `episodes` episodes with seeds `seed .. seed + episodes` on all cores (with a
/// progress bar of its own when `progress`) and summarises them. The result does not depend
/// on the number of threads.
pub fn summarize(
    scenario: &Scenario,
    reward: &RewardConfig,
    make: &PilotFactory,
    episodes: usize,
    seed: u64,
    progress: bool,
) -> Result<Summary, ScenarioError> {
    let bar = progress_bar(
        episodes as u64,
        &format!("eval {}", scenario.name),
        progress,
    );
    let eps = evaluate_with(scenario, reward, make, episodes, seed, &bar);
    bar.finish_and_clear();
    Ok(Summary::of(&scenario.name, &eps?))
}

/// The episodes of [`summarize`], in seed order, advancing a progress bar the caller owns
/// (one bar over many evaluations, as `trainer bench` draws it), one tick per episode.
pub fn evaluate_with(
    scenario: &Scenario,
    reward: &RewardConfig,
    make: &PilotFactory,
    episodes: usize,
    seed: u64,
    bar: &ProgressBar,
) -> Result<Vec<EpisodeStats>, ScenarioError> {
    (0..episodes as u64)
        .into_par_iter()
        .map(|i| {
            let r = run_episode(scenario, reward, make, seed + i);
            bar.inc(1);
            r
        })
        .collect()
}
