//! Evaluation: fly N episodes (seeds `S .. S + N`) with a pilot, in parallel, and compute
//! the metrics of docs/spec.md section 7, and the load factor the UAVs pulled
//! ([`LoadFactors`], from the true states under the episode's airframe).

use crate::env::Env;
use crate::pilot::PilotFactory;
use crate::reward::RewardConfig;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use runtime::mission::RING_KM;
use serde::Serialize;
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
    fly_episode(scenario, reward, make, seed, |_| {})
}

/// [`run_episode`], handing `each_step` the env after every decision.
fn fly_episode(
    scenario: &Scenario,
    reward: &RewardConfig,
    make: &PilotFactory,
    seed: u64,
    mut each_step: impl FnMut(&Env),
) -> Result<EpisodeStats, ScenarioError> {
    let mut env = Env::new(scenario.clone(), reward.clone(), seed)?;
    let start = env.state().recon.pos;
    let mut pilot = make();
    pilot.reset(&env);
    while !env.done() {
        let a = pilot.act(&env);
        env.step(a);
        each_step(&env);
    }
    Ok(final_stats(&env, start))
}

/// The load factor of an evaluation's decisions, per UAV: the largest of each decision
/// ([`Env::load_factor`]; under `paper` the one eq. 1 implies, `sqrt(1 + (v dpsi / tau /
/// g)^2)`), its 95th percentile (nearest rank) and maximum over every decision of every
/// episode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoadFactors {
    /// The airframe flown (`paper`, `fixed-wing` or `custom`).
    pub airframe: String,
    /// Recon: 95th percentile, g.
    pub recon_p95: f64,
    /// Recon: maximum, g.
    pub recon_max: f64,
    /// Jammer: 95th percentile, g.
    pub jammer_p95: f64,
    /// Jammer: maximum, g.
    pub jammer_max: f64,
}

impl LoadFactors {
    /// The figure of per-decision load factors `recon` and `jammer` (1 g when empty).
    pub fn of(airframe: &str, mut recon: Vec<f32>, mut jammer: Vec<f32>) -> LoadFactors {
        let p95_max = |v: &mut Vec<f32>| {
            if v.is_empty() {
                return (1.0, 1.0);
            }
            v.sort_by(f32::total_cmp);
            let rank = (0.95 * v.len() as f64).ceil() as usize;
            (v[rank.clamp(1, v.len()) - 1] as f64, v[v.len() - 1] as f64)
        };
        let (recon_p95, recon_max) = p95_max(&mut recon);
        let (jammer_p95, jammer_max) = p95_max(&mut jammer);
        LoadFactors {
            airframe: airframe.to_string(),
            recon_p95,
            recon_max,
            jammer_p95,
            jammer_max,
        }
    }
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

/// The progress bar of one scenario's evaluation, one tick per episode.
fn eval_bar(scenario: &Scenario, episodes: usize, progress: bool) -> ProgressBar {
    progress_bar(
        episodes as u64,
        &format!("eval {}", scenario.name),
        progress,
    )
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
    let bar = eval_bar(scenario, episodes, progress);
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

/// [`summarize`] with the [`LoadFactors`] of the same episodes (the episodes and so the
/// summary are the same as without).
pub fn summarize_with_load(
    scenario: &Scenario,
    reward: &RewardConfig,
    make: &PilotFactory,
    episodes: usize,
    seed: u64,
    progress: bool,
) -> Result<(Summary, LoadFactors), ScenarioError> {
    let bar = eval_bar(scenario, episodes, progress);
    let flown: Vec<(EpisodeStats, Vec<[f32; 2]>)> = (0..episodes as u64)
        .into_par_iter()
        .map(|i| {
            let mut loads = Vec::new();
            let r = fly_episode(scenario, reward, make, seed + i, |e| {
                loads.push(e.load_factor())
            });
            bar.inc(1);
            r.map(|s| (s, loads))
        })
        .collect::<Result<_, _>>()?;
    bar.finish_and_clear();
    let per_uav = |k: usize| {
        flown
            .iter()
            .flat_map(|(_, l)| l.iter().map(move |n| n[k]))
            .collect()
    };
    let loads = LoadFactors::of(scenario.airframe.name(), per_uav(0), per_uav(1));
    let eps: Vec<EpisodeStats> = flown.into_iter().map(|(s, _)| s).collect();
    Ok((Summary::of(&scenario.name, &eps), loads))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pilot::{Pilot, Straight};

    #[test]
    fn load_factor_percentiles_by_nearest_rank() {
        let l = LoadFactors::of("paper", (1..=100).map(|k| k as f32).collect(), vec![]);
        assert_eq!((l.recon_p95, l.recon_max), (95.0, 100.0));
        assert_eq!((l.jammer_p95, l.jammer_max), (1.0, 1.0));
    }

    #[test]
    fn straight_flight_pulls_1_g_and_the_summary_is_unchanged() {
        let sc = Scenario {
            airframe: runtime::Airframe::Paper,
            ..Scenario::by_name("paper-3").unwrap()
        };
        let make: Box<PilotFactory> = Box::new(|| Box::new(Straight) as Box<dyn Pilot>);
        let (s, l) =
            summarize_with_load(&sc, &RewardConfig::default(), &*make, 4, 0, false).unwrap();
        assert_eq!(
            s,
            summarize(&sc, &RewardConfig::default(), &*make, 4, 0, false).unwrap()
        );
        assert_eq!((l.recon_max, l.jammer_max), (1.0, 1.0));
        assert_eq!(l.airframe, "paper");
    }
}
