//! `trainer bench`: every layout of the fixed suite (`world::bench`, `scenarios/bench/`)
//! flown by each policy, pooled per radar count (the paper's Fig. 8 in our terms).
//!
//! Each layout is evaluated exactly as `trainer eval --scenario FILE --episodes E --seed S`
//! evaluates it ([`crate::eval::evaluate_with`], seeds `S .. S + E`), so a number of the
//! bench can be reproduced for one layout by hand. Layouts (and their episodes) run in
//! parallel over the cores; results are gathered in a fixed order, so they do not depend on
//! the thread count. Metrics per radar count are [`Summary::of`] over the pooled episodes of
//! every layout with that count.

use crate::eval::evaluate_with;
use crate::pilot::PilotFactory;
use crate::report::terminal_safe;
use crate::reward::RewardConfig;
use indicatif::ProgressBar;
use rayon::prelude::*;
use runtime::Outcome;
use serde::Serialize;
use std::fmt::Write as _;
use world::bench::SuiteLayout;
use world::metrics::{EpisodeStats, Summary};
use world::scenario::ScenarioError;

/// One policy's metrics at one radar count.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CountResult {
    /// Number of radars.
    pub radars: usize,
    /// Layouts of that count flown.
    pub layouts: usize,
    /// Metrics over all their episodes.
    pub summary: Summary,
}

/// One policy's metrics on one layout.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LayoutResult {
    /// The scenario file.
    pub file: String,
    /// Number of radars.
    pub radars: usize,
    /// Metrics over its episodes.
    pub summary: Summary,
}

/// One policy's bench.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PolicyResult {
    /// Label in tables and the figure.
    pub label: String,
    /// The `--policy` argument (`planner` for the reference).
    pub policy: String,
    /// Per radar count, ascending.
    pub by_radars: Vec<CountResult>,
    /// Over the whole suite.
    pub all: Summary,
    /// Per layout, in suite order.
    pub layouts: Vec<LayoutResult>,
}

/// A policy to bench: its label, its `--policy` argument and its pilots.
pub struct Entry {
    /// Label in tables and the figure.
    pub label: String,
    /// The `--policy` argument.
    pub policy: String,
    /// Makes one pilot per episode.
    pub make: Box<PilotFactory>,
}

/// Flies every layout of `suite` with every entry, `episodes` episodes each (seeds
/// `seed ..`), one tick of `bar` per episode.
pub fn run(
    suite: &[(usize, Vec<SuiteLayout>)],
    entries: &[Entry],
    reward: &RewardConfig,
    episodes: usize,
    seed: u64,
    bar: &ProgressBar,
) -> Result<Vec<PolicyResult>, ScenarioError> {
    let layouts: Vec<(usize, &SuiteLayout)> = suite
        .iter()
        .flat_map(|(n, g)| g.iter().map(move |l| (*n, l)))
        .collect();
    let jobs: Vec<(usize, usize)> = (0..entries.len())
        .flat_map(|e| (0..layouts.len()).map(move |l| (e, l)))
        .collect();
    let flown: Vec<Vec<EpisodeStats>> = jobs
        .par_iter()
        .with_max_len(1)
        .map(|&(e, l)| {
            evaluate_with(
                &layouts[l].1.scenario,
                reward,
                &*entries[e].make,
                episodes,
                seed,
                bar,
            )
        })
        .collect::<Result<_, _>>()?;
    let mut out = Vec::with_capacity(entries.len());
    for (e, entry) in entries.iter().enumerate() {
        let per = &flown[e * layouts.len()..(e + 1) * layouts.len()];
        let mut by_radars = Vec::new();
        for (n, group) in suite {
            let pooled: Vec<EpisodeStats> = layouts
                .iter()
                .zip(per)
                .filter(|((c, _), _)| c == n)
                .flat_map(|(_, eps)| eps.iter().cloned())
                .collect();
            by_radars.push(CountResult {
                radars: *n,
                layouts: group.len(),
                summary: Summary::of(&format!("bench {}-{n}", family_of(group)), &pooled),
            });
        }
        let everything: Vec<EpisodeStats> = per.iter().flatten().cloned().collect();
        out.push(PolicyResult {
            label: entry.label.clone(),
            policy: entry.policy.clone(),
            by_radars,
            all: Summary::of("bench", &everything),
            layouts: layouts
                .iter()
                .zip(per)
                .map(|((n, l), eps)| LayoutResult {
                    file: l.path.display().to_string(),
                    radars: *n,
                    summary: Summary::of(&l.scenario.name, eps),
                })
                .collect(),
        });
    }
    Ok(out)
}

/// The family of a suite's layouts, from their names (`bench-popup-3-07`: `popup`;
/// `dense` for names of another form).
fn family_of(group: &[SuiteLayout]) -> &str {
    group
        .first()
        .and_then(|l| l.scenario.name.strip_prefix("bench-"))
        .and_then(|n| n.split('-').next())
        .filter(|f| ["popup", "mobile"].contains(f))
        .unwrap_or("dense")
}

/// The failure outcomes, in `Outcome::ALL` order.
fn failures() -> impl Iterator<Item = Outcome> {
    Outcome::ALL.into_iter().filter(|o| *o != Outcome::Success)
}

/// MCR % per radar count, one row per policy (Markdown; labels made terminal-safe).
pub fn mcr_table_md(results: &[PolicyResult]) -> String {
    let counts: Vec<usize> = results
        .first()
        .map(|r| r.by_radars.iter().map(|c| c.radars).collect())
        .unwrap_or_default();
    let mut s = String::from("| MCR % by radars |");
    for n in &counts {
        let _ = write!(s, " {n} |");
    }
    s.push_str(" all |\n| --- |");
    s.push_str(&" --- |".repeat(counts.len() + 1));
    s.push('\n');
    for r in results {
        let _ = write!(s, "| {} |", terminal_safe(&r.label));
        for c in &r.by_radars {
            let _ = write!(s, " {:.1} |", c.summary.mcr_pct);
        }
        let _ = writeln!(s, " {:.1} |", r.all.mcr_pct);
    }
    s
}

/// Per radar count and policy: MCR, RT, FL ratio and every failure outcome (Markdown).
pub fn detail_table_md(results: &[PolicyResult]) -> String {
    let mut s = String::from("| radars | policy | episodes | MCR % | RT % | FL ratio |");
    for o in failures() {
        let _ = write!(s, " {} |", o.name());
    }
    s.push_str("\n| --- | --- | --- | --- | --- | --- |");
    s.push_str(&" --- |".repeat(failures().count()));
    s.push('\n');
    let counts: Vec<usize> = results
        .first()
        .map(|r| r.by_radars.iter().map(|c| c.radars).collect())
        .unwrap_or_default();
    for (i, n) in counts.iter().enumerate() {
        for r in results {
            let m = &r.by_radars[i].summary;
            let ratio = m
                .fl_ratio
                .map(|x| format!("{x:.3}"))
                .unwrap_or_else(|| "-".into());
            let _ = write!(
                s,
                "| {n} | {} | {} | {:.1} | {:.2} | {ratio} |",
                terminal_safe(&r.label),
                m.episodes,
                m.mcr_pct,
                m.rt_pct
            );
            for o in failures() {
                let _ = write!(s, " {} |", m.outcomes.get(o.name()).copied().unwrap_or(0));
            }
            s.push('\n');
        }
    }
    s
}

/// `(label, [(radars, MCR %)])` per policy, for [`crate::report::save_mcr_by_radars`].
pub fn mcr_series(results: &[PolicyResult]) -> Vec<(String, Vec<(usize, f64)>)> {
    results
        .iter()
        .map(|r| {
            (
                r.label.clone(),
                r.by_radars
                    .iter()
                    .map(|c| (c.radars, c.summary.mcr_pct))
                    .collect(),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pilot::{Pilot, Straight};
    use crate::planner::Planner;
    use world::scenario::Layout;

    fn tiny_suite() -> Vec<(usize, Vec<SuiteLayout>)> {
        (1..=3)
            .map(|n| {
                let g = (0..2)
                    .map(|k| SuiteLayout {
                        path: format!("dense-{n}-{k:02}.toml").into(),
                        scenario: world::bench::layout(n, k).unwrap(),
                    })
                    .collect();
                (n, g)
            })
            .collect()
    }

    fn entries() -> Vec<Entry> {
        vec![
            Entry {
                label: "straight".into(),
                policy: "straight".into(),
                make: Box::new(|| Box::new(Straight) as Box<dyn Pilot>),
            },
            Entry {
                label: "planner".into(),
                policy: "planner".into(),
                make: Box::new(|| Box::new(Planner::default()) as Box<dyn Pilot>),
            },
        ]
    }

    #[test]
    fn bench_pools_layouts_per_count_and_does_not_depend_on_the_thread_count() {
        let suite = tiny_suite();
        let reward = RewardConfig::default();
        let bar = ProgressBar::hidden();
        let go = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run(&suite, &entries(), &reward, 3, 7, &bar).unwrap())
        };
        let one = go(1);
        assert_eq!(one, go(2));
        assert_eq!(bar.position(), 2 * 2 * 3 * 6);
        assert_eq!(one.len(), 2);
        for r in &one {
            assert_eq!(r.by_radars.len(), 3);
            assert_eq!(r.layouts.len(), 6);
            assert_eq!(r.all.episodes, 18);
            for c in &r.by_radars {
                assert_eq!((c.layouts, c.summary.episodes), (2, 6));
            }
        }
        // A layout's numbers are exactly `trainer eval` of that layout with the same seeds.
        let sc = &suite[1].1[0].scenario;
        let alone = crate::eval::summarize(sc, &reward, &*entries()[1].make, 3, 7, false).unwrap();
        assert_eq!(one[1].layouts[2].summary, alone);
        // The planner flies the belts; the straight line mostly does not.
        assert!(one[1].all.mcr_pct >= 90.0, "{:?}", one[1].all);
        assert!(one[0].all.mcr_pct < one[1].all.mcr_pct);
        let md = mcr_table_md(&one);
        assert!(
            md.starts_with("| MCR % by radars | 1 | 2 | 3 | all |\n"),
            "{md}"
        );
        let detail = detail_table_md(&one);
        assert!(detail.contains("recon_detected") && detail.contains("timeout"));
        assert_eq!(detail.lines().count(), 2 + 3 * 2);
        assert!(matches!(suite[0].1[0].scenario.layout, Layout::Fixed(_)));
    }
}
