//! The one training driver: everything a run does the same way for every algorithm.
//!
//! A [`Run`] owns the learner, the environment slots and the bookkeeping: the step budget,
//! the learning-curve window, periodic validation of the deterministic policy and the
//! choice of `policy.ckpt`, the curve rows, `last.ckpt` (the whole training state, so that
//! [`Run::resume`] continues an interrupted run bit for bit), progress reports and the
//! divergence check. What differs between algorithms is behind [`Learner`].
//!
//! # Files a run writes into its output directory
//!
//! `config.toml` (every value used, with the command line that started the run and the
//! FNV-1a 64 hash of every `.toml` scenario file it trains on, [`ScenarioFileHash`]),
//! `curve.csv` ([`super::curve`]), `policy.ckpt` (the best validation: highest mean MCR over
//! the training scenarios, weighted by `run.eval_weights`, ties broken by mean return,
//! [`Best::improved_by`]) and
//! `last.ckpt` (the training state, rewritten every `run.checkpoint_every` steps and at the
//! end) and `final.ckpt` (the policy at the end of the budget, policy-only). All writes are
//! atomic.

use super::algo::{Algo, AnyLearner, Config};
use super::curve::{curve_csv, Best, CurveRow};
use super::learner::{Progress, Round};
use super::rollout::{Finished, Slot, SlotState};
use super::schema::ConfigError;
use crate::checkpoint::{self, CheckpointError, PolicySnapshot};
use crate::eval::summarize;
use crate::nn::Mlp;
use crate::pilot::{MeanPilot, Pilot};
use crate::reward::RewardConfig;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;
use world::scenario::{Scenario, ScenarioError};

/// First seed of the periodic (checkpoint-selection) validation.
pub const EVAL_SEED_BASE: u64 = 500_000;

/// The checkpoint-selection score of a deterministic actor, the same rule for every
/// algorithm: the mean over `scenarios` of MCR % and of the return, weighted by `weights`
/// (one per scenario; empty = equal; a scenario of weight 0 is not flown), `episodes`
/// episodes each on the validation seeds `EVAL_SEED_BASE ..`.
pub fn validation_score(
    actor: &Mlp,
    scenarios: &[Scenario],
    weights: &[f32],
    reward: &RewardConfig,
    episodes: usize,
) -> Result<(f64, f64), ScenarioError> {
    let actor = actor.clone();
    let make = move || Box::new(MeanPilot::new(actor.clone())) as Box<dyn Pilot>;
    let (mut mcr, mut ret, mut total) = (0.0, 0.0, 0.0);
    for (i, s) in scenarios.iter().enumerate() {
        let w = weights.get(i).map_or(1.0, |w| *w as f64);
        if w == 0.0 {
            continue;
        }
        let sum = summarize(s, reward, &make, episodes, EVAL_SEED_BASE, false)?;
        mcr += w * sum.mcr_pct;
        ret += w * sum.mean_return;
        total += w;
    }
    let k = if total > 0.0 { total } else { 1.0 };
    Ok((mcr / k, ret / k))
}

/// Why a run could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A config value that cannot be used.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A scenario could not be built or drawn.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A checkpoint could not be read or does not fit.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// `run.init` names a policy this run's actor cannot start from.
    #[error("run.init = {path}: {why}")]
    Init {
        /// The file.
        path: String,
        /// Why not.
        why: String,
    },
    /// A step budget of 0.
    #[error("--steps must be at least 1")]
    NoBudget,
    /// Writing an output failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// `--resume` asked for something other than the saved run.
    #[error("--resume: {0}")]
    Resume(String),
    /// A scenario file could not be read for its hash.
    #[error("scenario file {0}")]
    ScenarioFile(#[from] world::files::FileError),
    /// The learned parameters became non-finite.
    #[error("{algo}: training diverged (non-finite parameters) after {steps} steps")]
    Diverged {
        /// The algorithm.
        algo: Algo,
        /// Steps done.
        steps: u64,
    },
}

/// What to train.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// The algorithm.
    pub algo: Algo,
    /// Training scenarios as `--scenario` takes them (`paper-3`, a `.toml` file,
    /// `mix:random-1..4`).
    pub scenario: String,
    /// The one seed of every random source.
    pub seed: u64,
    /// Environment-step budget (the last round may pass it).
    pub steps: u64,
    /// Every table of the config.
    pub config: Config,
}

/// The run's counters and schedule.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Counters {
    steps: u64,
    updates: u64,
    episodes: u64,
    next_eval: u64,
    next_ckpt: u64,
    next_curve: u64,
}

/// The content hash of one `.toml` scenario file a run trains on, taken when the run
/// starts and checked by [`Run::resume`]: a resumed run must fly the layout it started on.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ScenarioFileHash {
    /// The file as `--scenario` names it.
    pub path: String,
    /// FNV-1a 64 of the file's bytes ([`fnv1a64`]).
    pub fnv1a64: u64,
}

/// FNV-1a, 64 bits (offset basis `0xcbf29ce484222325`, prime `0x100000001b3`).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The `.toml` files a `--scenario` argument names (itself, or the file parts of a `mix:`).
fn scenario_file_paths(arg: &str) -> Vec<&str> {
    match arg.strip_prefix("mix:") {
        Some(rest) => rest.split(',').filter(|p| p.ends_with(".toml")).collect(),
        None if arg.ends_with(".toml") => vec![arg],
        None => Vec::new(),
    }
}

/// The hash of every `.toml` scenario file `arg` names, read now.
pub fn scenario_file_hashes(arg: &str) -> Result<Vec<ScenarioFileHash>, TrainError> {
    scenario_file_paths(arg)
        .into_iter()
        .map(|p| {
            let bytes =
                world::files::read_capped(Path::new(p), world::scenario::MAX_SCENARIO_FILE_BYTES)?;
            Ok(ScenarioFileHash {
                path: p.to_string(),
                fnv1a64: fnv1a64(&bytes),
            })
        })
        .collect()
}

/// Everything `last.ckpt` holds. The policy comes first ([`crate::checkpoint`]).
#[derive(Serialize, Deserialize)]
struct State {
    policy: PolicySnapshot,
    algo: Algo,
    scenario: String,
    /// The scenario files' hashes when the run started.
    scenario_files: Vec<ScenarioFileHash>,
    seed: u64,
    budget: u64,
    /// The config as TOML, so that it is validated again on load.
    config: String,
    counters: Counters,
    window: VecDeque<Finished>,
    best: Option<Best>,
    curve: Vec<CurveRow>,
    slots: Vec<SlotState>,
    learner: AnyLearner,
}

/// What [`Run::run`] reports after each round (for a progress bar).
pub struct Status<'a> {
    /// Environment steps done.
    pub steps: u64,
    /// The budget.
    pub budget: u64,
    /// The curve row this round added, if it added one.
    pub row: Option<&'a CurveRow>,
    /// The best validation so far.
    pub best: Option<Best>,
}

/// Options of [`Run::run`].
#[derive(Default)]
pub struct RunOptions<'a> {
    /// Wall clock in seconds (the library reads no clock itself); `None` gives 0 steps/s.
    pub clock: Option<&'a dyn Fn() -> f64>,
    /// Called after every round.
    pub on_round: Option<&'a mut dyn FnMut(Status)>,
    /// Stop (after writing last.ckpt and curve.csv), as if interrupted, after the first
    /// round that reaches this many environment steps.
    pub stop_after: Option<u64>,
}

/// A training run in memory.
pub struct Run {
    state: State,
    config: Config,
    scenarios: Vec<Scenario>,
    slots: Vec<Slot>,
    /// Wall-clock `steps_per_s` of each curve row. Kept out of the state, whose curve rows
    /// carry 0, so that two identical runs write byte-identical `last.ckpt` files; only
    /// `curve.csv` shows them.
    timings: Vec<f32>,
}

/// The `steps_per_s` column of an existing `curve.csv` (the timings of a resumed run's
/// earlier rows); empty if it cannot be read.
fn read_timings(csv: &Path) -> Vec<f32> {
    let Ok(text) = std::fs::read_to_string(csv) else {
        return Vec::new();
    };
    text.lines()
        .skip(1)
        .map(|l| {
            l.rsplit(',')
                .next()
                .and_then(|v| v.parse().ok())
                .unwrap_or(0.0)
        })
        .collect()
}

/// Whether the schedule point `next` (every `every` steps, 0 = never) is reached at
/// `steps`; if it is, moves it past `steps`.
fn due(next: &mut u64, every: u64, steps: u64) -> bool {
    if every == 0 || steps < *next {
        return false;
    }
    while *next <= steps {
        *next += every;
    }
    true
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl Run {
    /// A fresh run.
    pub fn new(spec: RunSpec) -> Result<Run, TrainError> {
        let cfg = &spec.config;
        cfg.validate()?;
        if spec.steps == 0 {
            return Err(TrainError::NoBudget);
        }
        let mut scenarios = Scenario::resolve_set(&spec.scenario)?;
        cfg.apply_airframe(&mut scenarios)?;
        let scenario_files = scenario_file_hashes(&spec.scenario)?;
        cfg.run.check_weight_counts(&scenarios)?;
        let mut learner = spec.algo.learner(cfg, spec.seed);
        if !cfg.run.init.is_empty() {
            let init = checkpoint::load_policy(Path::new(&cfg.run.init))?;
            learner
                .start_from(&init, cfg)
                .map_err(|why| TrainError::Init {
                    path: cfg.run.init.clone(),
                    why,
                })?;
        }
        let slots = (0..spec.algo.num_envs(cfg))
            .map(|i| Slot::new(&scenarios, &cfg.reward, &cfg.run, spec.seed, i))
            .collect::<Result<Vec<_>, _>>()?;
        let r = &cfg.run;
        let counters = Counters {
            next_eval: r.eval_every,
            next_ckpt: r.checkpoint_every,
            next_curve: r.curve_every,
            ..Counters::default()
        };
        Ok(Run {
            state: State {
                policy: learner.policy(cfg),
                algo: spec.algo,
                scenario: spec.scenario,
                scenario_files,
                seed: spec.seed,
                budget: spec.steps,
                config: cfg.to_toml(),
                counters,
                window: VecDeque::new(),
                best: None,
                curve: Vec::new(),
                slots: Vec::new(),
                learner,
            },
            config: spec.config,
            scenarios,
            slots,
            timings: Vec::new(),
        })
    }

    /// The interrupted run saved in `path` (a `last.ckpt`), exactly where it stopped. Its
    /// algorithm, scenarios, budget and seed must be `asked`'s, and with `check_config` its
    /// config too; it goes on with the saved config either way.
    pub fn resume(path: &Path, asked: &RunSpec, check_config: bool) -> Result<Run, TrainError> {
        let shown = path.display().to_string();
        let st: State = checkpoint::decode_state(&shown, &checkpoint::read(path)?)?;
        if st.algo != asked.algo || st.learner.algo() != st.algo {
            return Err(CheckpointError::Kind {
                path: shown,
                why: format!(
                    "holds the training state of an --algo {} run, not --algo {}: resume it with --algo {}",
                    st.learner.algo(),
                    asked.algo,
                    st.learner.algo()
                ),
            }
            .into());
        }
        if st.scenario != asked.scenario || st.seed != asked.seed || st.budget != asked.steps {
            return Err(TrainError::Resume(format!(
                "{shown} was started with --algo {} --scenario {} --steps {} --seed {}; give the same arguments",
                st.algo, st.scenario, st.budget, st.seed
            )));
        }
        for (was, now) in st
            .scenario_files
            .iter()
            .zip(scenario_file_hashes(&st.scenario)?)
        {
            if was != &now {
                return Err(TrainError::Resume(format!(
                    "scenario file {} changed since the run in {shown} started (FNV-1a 64 {:#018x}, now {:#018x}): restore it, or start a new run with --force",
                    was.path, was.fnv1a64, now.fnv1a64
                )));
            }
        }
        let config = Config::parse(&st.config, Some(path))?;
        if check_config && config != asked.config {
            return Err(TrainError::Resume(format!(
                "the config given differs from the one saved in {shown}"
            )));
        }
        let bad = |what: String| CheckpointError::Malformed {
            path: shown.clone(),
            what,
        };
        st.learner.check(&config).map_err(|e| bad(e.to_string()))?;
        let mut scenarios = Scenario::resolve_set(&st.scenario)?;
        config.apply_airframe(&mut scenarios)?;
        config.run.check_weight_counts(&scenarios)?;
        let want = st.algo.num_envs(&config);
        if st.slots.len() != want {
            return Err(bad(format!(
                "{} environment slots, the config says {want}",
                st.slots.len()
            ))
            .into());
        }
        if st.window.len() > config.run.curve_window {
            return Err(bad(format!(
                "a curve window of {} episodes, the config keeps {}",
                st.window.len(),
                config.run.curve_window
            ))
            .into());
        }
        let slots = st
            .slots
            .iter()
            .enumerate()
            .map(|(i, s)| {
                if s.scenario as usize >= scenarios.len() {
                    return Err(TrainError::from(bad(format!(
                        "slot {i} flies scenario {} of a set of {}",
                        s.scenario,
                        scenarios.len()
                    ))));
                }
                Ok(Slot::restore(&scenarios, &config.reward, s)?)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut timings = path
            .parent()
            .map(|d| read_timings(&d.join("curve.csv")))
            .unwrap_or_default();
        timings.resize(st.curve.len(), 0.0);
        Ok(Run {
            state: st,
            config,
            scenarios,
            slots,
            timings,
        })
    }

    /// The content hashes of the run's `.toml` scenario files, taken when it started.
    pub fn scenario_files(&self) -> &[ScenarioFileHash] {
        &self.state.scenario_files
    }

    /// Environment steps done.
    pub fn steps(&self) -> u64 {
        self.state.counters.steps
    }

    /// Rounds done.
    pub fn updates(&self) -> u64 {
        self.state.counters.updates
    }

    /// Training episodes finished.
    pub fn episodes(&self) -> u64 {
        self.state.counters.episodes
    }

    /// The step budget.
    pub fn budget(&self) -> u64 {
        self.state.budget
    }

    /// The best validation so far.
    pub fn best(&self) -> Option<Best> {
        self.state.best
    }

    /// The learning curve so far, as the state saves it: `steps_per_s` is 0 in every row
    /// (the wall-clock column is written to `curve.csv` only).
    pub fn curve(&self) -> &[CurveRow] {
        &self.state.curve
    }

    /// Whether the budget is spent.
    pub fn finished(&self) -> bool {
        self.steps() >= self.state.budget
    }

    /// The current policy.
    pub fn policy(&self) -> PolicySnapshot {
        self.state.learner.policy(&self.config)
    }

    /// The training state as `last.ckpt` holds it.
    pub fn state_bytes(&mut self) -> Vec<u8> {
        let st = &mut self.state;
        st.policy = st.learner.policy(&self.config);
        st.slots = self.slots.iter().map(Slot::state).collect();
        checkpoint::encode_state(st)
    }

    /// One round of the learner, the counters and the curve window; stops a diverged run.
    pub fn round(&mut self) -> Result<Round, TrainError> {
        let st = &mut self.state;
        let at = Progress {
            steps: st.counters.steps,
            updates: st.counters.updates,
            budget: st.budget,
        };
        let learner = &mut st.learner;
        let r = learner.round(&mut self.slots, &self.config, at)?;
        let c = &mut st.counters;
        c.steps += r.steps;
        c.updates += 1;
        for f in &r.finished {
            c.episodes += 1;
            st.window.push_back(*f);
            if st.window.len() > self.config.run.curve_window {
                st.window.pop_front();
            }
        }
        if !learner.finite() {
            return Err(TrainError::Diverged {
                algo: st.algo,
                steps: c.steps,
            });
        }
        Ok(r)
    }

    /// Validates the current policy; keeps it as `out/policy.ckpt` when it is the best so far.
    fn validate(&mut self, out: &Path) -> Result<f64, TrainError> {
        let policy = self.policy();
        let score = validation_score(
            &policy.actor,
            &self.scenarios,
            &self.config.run.eval_weights,
            &self.config.reward,
            self.config.run.eval_episodes,
        )?;
        let st = &mut self.state;
        if Best::improved_by(st.best, score) {
            st.best = Some(Best {
                mcr: score.0,
                mean_return: score.1,
                steps: st.counters.steps,
            });
            let path = out.join("policy.ckpt");
            world::files::write_atomic(&path, &checkpoint::encode_policy(&policy))
                .map_err(io_error(&path))?;
        }
        Ok(score.0)
    }

    /// Writes `last.ckpt` and `curve.csv` (atomically, each).
    pub fn save(&mut self, out: &Path) -> Result<(), TrainError> {
        let path = out.join("last.ckpt");
        let bytes = self.state_bytes();
        world::files::write_atomic(&path, &bytes).map_err(io_error(&path))?;
        let path = out.join("curve.csv");
        world::files::write_atomic(&path, curve_csv(&self.timed_curve()).as_bytes())
            .map_err(io_error(&path))
    }

    /// The curve with each row's wall-clock `steps_per_s` (as `curve.csv` shows it).
    fn timed_curve(&self) -> Vec<CurveRow> {
        let mut rows = self.state.curve.clone();
        for (r, t) in rows.iter_mut().zip(&self.timings) {
            r.steps_per_s = *t;
        }
        rows
    }

    /// Runs (or continues) to the end of the budget, writing into `out` (created if needed):
    /// `config.toml` at the start, `policy.ckpt` at each better validation, `last.ckpt` and
    /// `curve.csv` on the checkpoint schedule and at the end, `final.ckpt` (the last
    /// policy, policy-only) at the end.
    pub fn run(&mut self, out: &Path, mut opts: RunOptions) -> Result<(), TrainError> {
        std::fs::create_dir_all(out).map_err(io_error(out))?;
        let cfg_path = out.join("config.toml");
        let st = &self.state;
        let files: String = st
            .scenario_files
            .iter()
            .map(|f| format!("# scenario file {} FNV-1a 64 {:#018x}\n", f.path, f.fnv1a64))
            .collect();
        let text = format!(
            "# trainer train --algo {} --scenario {} --steps {} --seed {}\n{files}# every value this run used\n{}",
            st.algo, st.scenario, st.budget, st.seed, st.config
        );
        world::files::write_atomic(&cfg_path, text.as_bytes()).map_err(io_error(&cfg_path))?;
        let run_cfg = self.config.run.clone();
        while !self.finished() {
            let t0 = opts.clock.map(|c| c());
            let round = self.round()?;
            let steps = self.steps();
            let last = self.finished();
            let c = &mut self.state.counters;
            let mut eval_mcr = None;
            if due(&mut c.next_eval, run_cfg.eval_every, steps) || last {
                eval_mcr = Some(self.validate(out)? as f32);
            }
            let dt = match (opts.clock, t0) {
                (Some(c), Some(t0)) => c() - t0,
                _ => 0.0,
            };
            let st = &mut self.state;
            let c = &mut st.counters;
            let added_row = due(&mut c.next_curve, run_cfg.curve_every, steps) || last;
            if added_row {
                let n = st.window.len().max(1) as f32;
                st.curve.push(CurveRow {
                    update: c.updates,
                    steps,
                    episodes: c.episodes,
                    mean_return: st.window.iter().map(|f| f.ret).sum::<f32>() / n,
                    mcr_window: 100.0 * st.window.iter().filter(|f| f.success).count() as f32 / n,
                    stats: round.stats,
                    eval_mcr,
                    steps_per_s: 0.0, // wall clock: in `timings`, not in the state
                });
                self.timings.resize(st.curve.len() - 1, 0.0);
                self.timings.push(if dt > 0.0 {
                    (round.steps as f64 / dt) as f32
                } else {
                    0.0
                });
            }
            let stop = opts.stop_after.is_some_and(|k| steps >= k);
            if due(&mut c.next_ckpt, run_cfg.checkpoint_every, steps) || last || stop {
                self.save(out)?;
            }
            if let Some(cb) = opts.on_round.as_mut() {
                let row = added_row
                    .then(|| self.state.curve.last().cloned())
                    .flatten()
                    .map(|mut r| {
                        r.steps_per_s = self.timings.last().copied().unwrap_or(0.0);
                        r
                    });
                cb(Status {
                    steps,
                    budget: self.state.budget,
                    row: row.as_ref(),
                    best: self.state.best,
                });
            }
            if stop {
                break;
            }
        }
        if self.finished() {
            // The policy at the end of the budget, policy-only (last.ckpt holds it too, in
            // a training state that can be hundreds of MB: DAgger's replay ring).
            let path = out.join("final.ckpt");
            world::files::write_atomic(&path, &checkpoint::encode_policy(&self.policy()))
                .map_err(io_error(&path))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::schema::Curriculum;

    /// A tiny run of `algo`: every schedule point falls inside 1,536 steps.
    fn tiny(algo: Algo, scenario: &str, seed: u64) -> RunSpec {
        let mut c = Config::default();
        c.run.curve_every = 256;
        c.run.eval_every = 1024;
        c.run.eval_episodes = 2;
        c.run.checkpoint_every = 512;
        c.run.curve_window = 10;
        c.run.curriculum = Curriculum::Progressive;
        c.ppo.num_envs = 4;
        c.ppo.rollout_steps = 256;
        c.ppo.minibatch = 64;
        c.ppo.epochs = 2;
        c.ppo.net.actor_hidden = vec![16];
        c.ppo.net.critic_hidden = vec![16];
        c.a2c.num_envs = 2;
        c.trpo.num_envs = 2;
        c.trpo.rollout_steps = 256;
        c.trpo.vf_epochs = 2;
        c.td3.num_envs = 2;
        c.td3.learning_starts = 512;
        c.td3.batch = 32;
        c.td3.buffer = 4096;
        c.dagger.num_envs = 2;
        c.dagger.rollout_steps = 64;
        c.dagger.buffer = 4096;
        c.dagger.updates = 4;
        c.dagger.minibatch = 32;
        c.dagger.actor_hidden = vec![16];
        RunSpec {
            algo,
            scenario: scenario.into(),
            seed,
            steps: 1536,
            config: c,
        }
    }

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("trainer-driver-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    const FILES: [&str; 5] = [
        "curve.csv",
        "policy.ckpt",
        "last.ckpt",
        "config.toml",
        "final.ckpt",
    ];

    fn outputs(d: &Path) -> Vec<Vec<u8>> {
        FILES
            .iter()
            .map(|f| std::fs::read(d.join(f)).unwrap())
            .collect()
    }

    fn train(spec: &RunSpec, out: &Path, stop_after: Option<u64>) -> Run {
        let mut r = Run::new(spec.clone()).unwrap();
        r.run(
            out,
            RunOptions {
                stop_after,
                ..RunOptions::default()
            },
        )
        .unwrap();
        r
    }

    #[test]
    fn every_algorithm_gives_the_same_files_on_any_thread_count_and_another_seed_others() {
        for algo in Algo::ALL {
            let spec = tiny(algo, "mix:paper-1,random-2", 3);
            let go = |threads: usize, name: &str| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let out = dir(&format!("{algo}-{name}"));
                let r = pool.install(|| train(&spec, &out, None));
                (r, outputs(&out), out)
            };
            let (r1, a, d1) = go(1, "t1");
            let (_, b, d2) = go(3, "t3");
            for (f, (x, y)) in FILES.iter().zip(a.iter().zip(&b)) {
                assert!(x == y, "{algo}: {f} differs between 1 and 3 threads");
            }
            assert!(r1.steps() >= spec.steps && r1.finished());
            assert!(!r1.curve().is_empty(), "{algo}: no curve");
            assert_eq!(r1.curve().last().unwrap().steps, r1.steps());
            let p = checkpoint::load_policy(&d1.join("policy.ckpt")).unwrap();
            assert_eq!(p.actor.inputs(), runtime::observation::OBS_DIM);
            assert_eq!(
                checkpoint::load_policy(&d1.join("last.ckpt")).unwrap(),
                r1.policy()
            );
            let cfg = std::fs::read_to_string(d1.join("config.toml")).unwrap();
            assert!(
                cfg.starts_with(&format!("# trainer train --algo {algo} ")),
                "{cfg}"
            );
            assert_eq!(Config::parse(&cfg, None).unwrap(), spec.config);
            let csv = std::fs::read_to_string(d1.join("curve.csv")).unwrap();
            assert!(csv.starts_with(crate::learn::CURVE_HEADER));
            let other = RunSpec {
                seed: 4,
                ..spec.clone()
            };
            let r4 = train(&other, &dir(&format!("{algo}-s4")), None);
            assert_ne!(
                r4.policy(),
                r1.policy(),
                "{algo}: seed 4 gave seed 3's policy"
            );
            for d in [d1, d2] {
                let _ = std::fs::remove_dir_all(d);
            }
        }
    }

    #[test]
    fn two_identical_runs_timed_by_the_wall_clock_write_byte_identical_last_ckpt() {
        // The CLI passes a wall clock; its steps_per_s used to be saved in the state, so
        // two identical runs differed by a few hundred bytes of last.ckpt.
        let spec = tiny(Algo::Ppo, "paper-1", 3);
        let start = std::time::Instant::now();
        let clock = move || start.elapsed().as_secs_f64();
        let go = |name: &str| {
            let out = dir(name);
            let mut r = Run::new(spec.clone()).unwrap();
            r.run(
                &out,
                RunOptions {
                    clock: Some(&clock),
                    ..RunOptions::default()
                },
            )
            .unwrap();
            out
        };
        let (a, b) = (go("timed-a"), go("timed-b"));
        for f in ["last.ckpt", "policy.ckpt"] {
            let (x, y) = (
                std::fs::read(a.join(f)).unwrap(),
                std::fs::read(b.join(f)).unwrap(),
            );
            assert!(x == y, "{f} differs between two identical runs");
        }
        let csv = std::fs::read_to_string(a.join("curve.csv")).unwrap();
        let timed = csv.lines().skip(1).any(|l| !l.ends_with(",0"));
        assert!(
            timed,
            "curve.csv still shows the wall-clock steps_per_s: {csv}"
        );
        let _ = std::fs::remove_dir_all(&a);
        let _ = std::fs::remove_dir_all(&b);
    }

    #[test]
    fn every_algorithm_resumed_after_an_interruption_equals_an_uninterrupted_run() {
        for (algo, stop) in [
            (Algo::Ppo, 600),
            (Algo::A2c, 700),
            (Algo::Trpo, 600),
            (Algo::Td3, 777),
            (Algo::Dagger, 650),
        ] {
            let spec = tiny(algo, "mix:paper-1,random-2", 5);
            let (a, b) = (dir(&format!("{algo}-whole")), dir(&format!("{algo}-split")));
            let whole = train(&spec, &a, None);
            let first = train(&spec, &b, Some(stop));
            assert!(first.steps() >= stop && !first.finished(), "{algo}");
            assert!(
                !b.join("final.ckpt").exists(),
                "{algo}: final.ckpt before the end"
            );
            assert_ne!(
                std::fs::read(a.join("curve.csv")).unwrap(),
                std::fs::read(b.join("curve.csv")).unwrap(),
                "{algo}: the interrupted run already wrote the whole curve"
            );
            let mut resumed = Run::resume(&b.join("last.ckpt"), &spec, true).unwrap();
            assert_eq!(resumed.steps(), first.steps());
            resumed.run(&b, RunOptions::default()).unwrap();
            assert_eq!(resumed.steps(), whole.steps());
            assert_eq!(resumed.episodes(), whole.episodes());
            assert_eq!(resumed.curve(), whole.curve());
            assert_eq!(resumed.best(), whole.best());
            let (wa, wb) = (outputs(&a), outputs(&b));
            for (f, (x, y)) in FILES.iter().zip(wa.iter().zip(&wb)) {
                assert!(x == y, "{algo}: {f} differs after resume");
            }
            // The final policy is the state's.
            let fin = checkpoint::load_policy(&b.join("final.ckpt")).unwrap();
            assert_eq!(fin, resumed.policy(), "{algo}");
            // Resuming a complete run trains nothing and changes nothing.
            let mut again = Run::resume(&b.join("last.ckpt"), &spec, true).unwrap();
            assert!(again.finished());
            again.run(&b, RunOptions::default()).unwrap();
            assert_eq!(outputs(&b), wb);
            let _ = std::fs::remove_dir_all(&a);
            let _ = std::fs::remove_dir_all(&b);
        }
    }

    #[test]
    fn a_run_started_from_another_runs_policy_flies_its_actor_and_bad_inits_are_refused() {
        use crate::learn::RunConfig;
        // A tiny distillation, then PPO from its policy.ckpt.
        let first = tiny(Algo::Dagger, "paper-1", 3);
        let d = dir("init-from");
        train(&first, &d, None);
        let ckpt = d.join("policy.ckpt");
        let distilled = checkpoint::load_policy(&ckpt).unwrap();
        let mut spec = tiny(Algo::Ppo, "paper-1", 3);
        spec.config.ppo.net.actor_hidden = vec![16];
        spec.config.run.init = ckpt.display().to_string();
        let r = Run::new(spec.clone()).unwrap();
        assert_eq!(
            r.policy().actor,
            distilled.actor,
            "the run starts from the init actor"
        );
        let fresh = Run::new(RunSpec {
            config: Config {
                run: RunConfig {
                    init: String::new(),
                    ..spec.config.run.clone()
                },
                ..spec.config.clone()
            },
            ..spec.clone()
        })
        .unwrap();
        assert_ne!(fresh.policy().actor, distilled.actor);
        // Another actor shape, an algorithm that cannot start from a policy, a missing file:
        // one line each, naming the file.
        let err = |s: &RunSpec| Run::new(s.clone()).err().expect("refused").to_string();
        let mut wide = spec.clone();
        wide.config.ppo.net.actor_hidden = vec![32];
        let e = err(&wide);
        assert!(e.starts_with("run.init = ") && e.contains("widths"), "{e}");
        let mut td3 = spec.clone();
        td3.algo = Algo::Td3;
        assert!(err(&td3).contains("td3 starts from fresh networks only"));
        let mut missing = spec.clone();
        missing.config.run.init = d.join("none.ckpt").display().to_string();
        assert!(err(&missing).contains("none.ckpt"));
        for e in [err(&wide), err(&td3), err(&missing)] {
            assert!(!e.contains('\n'), "{e}");
        }
        // Anchored to the distilled actor: the anchor changes what is learned, and it is in
        // last.ckpt, so an interrupted run resumes to the same files as a whole one.
        let mut anchored = spec.clone();
        anchored.config.ppo.anchor_coef = 5.0;
        let (wa, wb, wf) = (dir("anchor-whole"), dir("anchor-split"), dir("anchor-free"));
        let whole = train(&anchored, &wa, None);
        train(&anchored, &wb, Some(600));
        let mut resumed = Run::resume(&wb.join("last.ckpt"), &anchored, true).unwrap();
        resumed.run(&wb, RunOptions::default()).unwrap();
        assert_eq!(outputs(&wa), outputs(&wb), "anchored run after resume");
        let free = train(&spec, &wf, None);
        assert_ne!(free.policy().actor, whole.policy().actor);
        for p in [&d, &wa, &wb, &wf] {
            let _ = std::fs::remove_dir_all(p);
        }
    }

    #[test]
    fn a_quantisation_aware_run_saves_the_policy_its_int8_blob_flies() {
        use crate::export::{export_blob, export_blob_calibrated, record_observations};
        use crate::nn::quant::on_weight_grid;
        use runtime::model::Quantization;
        for algo in [Algo::Ppo, Algo::Dagger] {
            let spec = |quant_aware: bool| {
                let mut s = tiny(algo, "paper-1", 4);
                s.config.ppo.quant_aware = quant_aware;
                s.config.dagger.quant_aware = quant_aware;
                s
            };
            let (dq, df) = (dir(&format!("{algo}-qat")), dir(&format!("{algo}-float")));
            train(&spec(true), &dq, None);
            train(&spec(false), &df, None);
            let load = |d: &Path, f: &str| checkpoint::load_policy(&d.join(f)).unwrap();
            for f in ["policy.ckpt", "final.ckpt"] {
                let snap = load(&dq, f);
                assert_eq!(
                    on_weight_grid(&snap.actor),
                    snap.actor,
                    "{algo} {f} on the grid"
                );
                // On the grid, GPTQ has no rounding error to spread: both roundings agree.
                let sc = Scenario::resolve_set("paper-1").unwrap();
                let calib = record_observations(&snap.actor, &sc, 200, 1000).unwrap();
                assert_eq!(
                    export_blob(&snap, Quantization::Int8).unwrap(),
                    export_blob_calibrated(&snap, Quantization::Int8, &calib).unwrap(),
                    "{algo} {f}"
                );
            }
            let free = load(&df, "final.ckpt");
            assert_ne!(
                on_weight_grid(&free.actor),
                free.actor,
                "{algo}: a float run is not"
            );
            assert_ne!(free.actor, load(&dq, "final.ckpt").actor, "{algo}");
            for p in [&dq, &df] {
                let _ = std::fs::remove_dir_all(p);
            }
        }
    }

    #[test]
    fn resume_with_other_arguments_another_algorithm_or_a_bad_file_is_a_one_line_error() {
        let spec = tiny(Algo::A2c, "mix:paper-1,random-2", 3);
        let d = dir("resume-bad");
        train(&spec, &d, Some(300));
        let last = d.join("last.ckpt");
        let before = std::fs::read(&last).unwrap();
        let err =
            |s: &RunSpec, p: &Path| Run::resume(p, s, true).err().expect("refused").to_string();
        for (what, s) in [
            (
                "seed",
                RunSpec {
                    seed: 4,
                    ..spec.clone()
                },
            ),
            (
                "steps",
                RunSpec {
                    steps: 2048,
                    ..spec.clone()
                },
            ),
            (
                "scenario",
                RunSpec {
                    scenario: "paper-1".into(),
                    ..spec.clone()
                },
            ),
        ] {
            let e = err(&s, &last);
            assert!(
                e.contains("--algo a2c --scenario mix:paper-1,random-2 --steps 1536 --seed 3"),
                "{what}: {e}"
            );
        }
        let mut other = spec.clone();
        other.config.a2c.lr = 1e-3;
        assert!(err(&other, &last).contains("config given differs"));
        assert!(
            Run::resume(&last, &other, false).is_ok(),
            "without --config the saved one is used"
        );
        for algo in [Algo::Td3, Algo::Ppo] {
            let e = err(
                &RunSpec {
                    algo,
                    ..spec.clone()
                },
                &last,
            );
            assert!(
                e.contains("an --algo a2c run, not --algo")
                    && e.contains(&format!("--algo {algo}")),
                "{e}"
            );
            assert!(!e.contains('\n'), "{e}");
        }
        // A policy-only file, a truncated file and a missing file.
        let bad = dir("resume-bad-files");
        std::fs::create_dir_all(&bad).unwrap();
        let policy = checkpoint::load_policy(&last).unwrap();
        std::fs::write(bad.join("last.ckpt"), checkpoint::encode_policy(&policy)).unwrap();
        assert!(err(&spec, &bad.join("last.ckpt")).contains("policy-only"));
        std::fs::write(bad.join("last.ckpt"), &before[..before.len() / 2]).unwrap();
        assert!(err(&spec, &bad.join("last.ckpt")).contains("truncated"));
        assert!(err(&spec, &bad.join("none.ckpt")).contains("none.ckpt"));
        // None of the refused attempts touched the run; it still resumes and finishes.
        assert_eq!(std::fs::read(&last).unwrap(), before);
        let mut r = Run::resume(&last, &spec, true).unwrap();
        r.run(&d, RunOptions::default()).unwrap();
        assert!(r.finished());
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_dir_all(&bad);
    }

    #[test]
    fn fnv1a64_golden() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn resume_refuses_a_scenario_file_that_changed_and_names_it() {
        let d = dir("resume-scenario-file");
        std::fs::create_dir_all(&d).unwrap();
        let file = d.join("layout.toml");
        std::fs::write(&file, "name = \"layout\"\n").unwrap();
        let arg = file.to_str().unwrap().to_string();
        for scenario in [arg.clone(), format!("mix:paper-1,{arg}")] {
            std::fs::write(&file, "name = \"layout\"\n").unwrap();
            let spec = tiny(Algo::A2c, &scenario, 3);
            let out = d.join("run");
            let _ = std::fs::remove_dir_all(&out);
            train(&spec, &out, Some(300));
            let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
            let line = format!(
                "# scenario file {arg} FNV-1a 64 {:#018x}\n",
                fnv1a64(b"name = \"layout\"\n")
            );
            assert!(cfg.contains(&line), "{cfg}");
            let last = out.join("last.ckpt");
            assert!(Run::resume(&last, &spec, true).is_ok());
            // The same layout with one value changed: refused, naming the file.
            std::fs::write(&file, "name = \"layout\"\ntarget = { x_km = 70.0 }\n").unwrap();
            let e = Run::resume(&last, &spec, true)
                .err()
                .expect("refused")
                .to_string();
            assert!(
                e.contains(&format!("scenario file {arg} changed")) && !e.contains('\n'),
                "{e}"
            );
            std::fs::remove_file(&file).unwrap();
            let e = Run::resume(&last, &spec, true)
                .err()
                .expect("refused")
                .to_string();
            assert!(e.contains(&arg), "{e}");
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn bad_specs_are_refused_before_anything_is_written() {
        let mut s = tiny(Algo::Ppo, "mix:random-1..2", 1);
        s.config.run.mix_weights = vec![1.0, 1.0, 1.5, 2.0, 0.5, 0.5, 1.0, 1.0];
        let e = Run::new(s.clone()).err().unwrap().to_string();
        assert_eq!(
            e,
            "run.mix_weights has 8 entries but the training set has 2 scenarios (random-1, random-2): give one weight per scenario in that order, or none for equal weights"
        );
        s.config.run.mix_weights = vec![1.0, 3.0];
        assert!(Run::new(s.clone()).is_ok());
        s.config.run.eval_weights = vec![1.0];
        let e = Run::new(s.clone()).err().unwrap().to_string();
        assert!(e.starts_with("run.eval_weights has 1 entries"), "{e}");
        s.config.run.eval_weights = vec![0.0, 2.0];
        assert!(Run::new(s.clone()).is_ok());
        s.steps = 0;
        assert!(matches!(Run::new(s.clone()), Err(TrainError::NoBudget)));
        let s = tiny(Algo::Td3, "paper-9", 1);
        assert!(matches!(Run::new(s), Err(TrainError::Scenario(_))));
        let mut s = tiny(Algo::A2c, "paper-1", 1);
        s.config.trpo.rollout_steps = 7;
        let e = Run::new(s).err().unwrap().to_string();
        assert!(e.contains("trpo.rollout_steps"), "{e}");
    }

    #[test]
    fn a_trained_checkpoint_is_evaluable_and_a_corrupt_one_is_a_clear_error() {
        let out = dir("eval");
        train(&tiny(Algo::Ppo, "paper-1", 0), &out, None);
        let p = out.join("policy.ckpt");
        let make = crate::policies::resolve(p.to_str().unwrap()).unwrap();
        let s = crate::eval::summarize(
            &Scenario::by_name("paper-1").unwrap(),
            &RewardConfig::default(),
            &*make,
            2,
            0,
            false,
        )
        .unwrap();
        assert_eq!(s.episodes, 2);
        let bytes = std::fs::read(&p).unwrap();
        let bad = out.join("bad.ckpt");
        std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
        let e = crate::policies::resolve(bad.to_str().unwrap())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
        let _ = std::fs::remove_dir_all(&out);
    }
}
