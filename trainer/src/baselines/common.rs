//! The baselines' entry point ([`train`]), their configs, and what every run writes.
//!
//! A run writes into its output directory the same files as a PPO run: `config.toml` (every
//! value used, the run's algorithm, training set, budget and seed included), `curve.csv`
//! (the learning curve), `last.ckpt` (the run's full training state, rewritten every
//! `checkpoint_every` steps and at the end) and `policy.ckpt` (the best policy), both
//! loadable with [`crate::checkpoint::load_policy`] (a `last.ckpt` starts with its policy).
//!
//! The learning curve is the paper's Fig. 6 quantity: the mean return (unscaled) of the last
//! `curve_window` *training* episodes, recorded every `curve_every` environment steps.
//!
//! `policy.ckpt` is chosen as PPO chooses it: every `eval_every` environment steps (and at
//! the end) the deterministic policy flies `eval_episodes` episodes of every training
//! scenario on the validation seeds [`crate::ppo::EVAL_SEED_BASE`]`..` (disjoint from the
//! training seeds and from the reported evaluation's `0..999`); the best mean MCR (ties: best
//! mean return) is kept.
//!
//! `last.ckpt` is a baseline training state (checkpoint kind 3, layout in [`super::state`]):
//! the current policy, then everything a run needs to continue exactly as if it had never
//! stopped, which [`train_with`] with [`TrainOptions::resume`] does (`trainer train --resume`).
//! For TD3 that includes the filled part of the replay buffer (424 bytes per transition).

use super::rollout::{collect, make_slots, Batch, Buffers, Finished, RolloutCfg, Slot};
use super::{a2c, state, td3, trpo};
use crate::checkpoint::{CheckpointError, Enc, PolicySnapshot};
use crate::nn::Mlp;
use crate::ppo::rollout::check_mix_weights;
use crate::ppo::train::{improves_on, validation_score};
use crate::reward::RewardConfig;
use crate::scenario::{Scenario, ScenarioError};
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A baseline algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// Advantage actor-critic (synchronous, n-step).
    A2c,
    /// Trust-region policy optimisation.
    Trpo,
    /// Twin delayed deep deterministic policy gradient.
    Td3,
}

impl Algo {
    /// Every baseline.
    pub const ALL: [Algo; 3] = [Algo::A2c, Algo::Trpo, Algo::Td3];

    /// The lower-case name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Algo::A2c => "a2c",
            Algo::Trpo => "trpo",
            Algo::Td3 => "td3",
        }
    }

    /// Parses `a2c`, `trpo` or `td3`.
    pub fn parse(s: &str) -> Result<Algo, BaselineError> {
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| BaselineError::UnknownAlgo(s.to_string()))
    }
}

/// Settings every baseline shares (the `[common]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommonConfig {
    /// Record a learning-curve point every this many environment steps.
    pub curve_every: u64,
    /// Training episodes in the curve's moving window.
    pub curve_window: usize,
    /// Rewrite `last.ckpt` and `curve.csv` every this many environment steps.
    pub checkpoint_every: u64,
    /// Validate the deterministic policy every this many environment steps (PPO: every 10
    /// updates of 2048 steps).
    pub eval_every: u64,
    /// Validation episodes per training scenario (PPO's 50).
    pub eval_episodes: usize,
    /// Relative weight of each training scenario (empty = equal), as PPO's `mix_weights`.
    pub mix_weights: Vec<f32>,
}

impl Default for CommonConfig {
    fn default() -> Self {
        CommonConfig {
            curve_every: 2048,
            curve_window: 100,
            checkpoint_every: 100_000,
            eval_every: 20_480,
            eval_episodes: 50,
            mix_weights: Vec::new(),
        }
    }
}

/// A whole baseline config file: `[common]`, `[a2c]`, `[trpo]`, `[td3]` and `[reward]`.
/// Unknown keys are errors; missing keys take the documented defaults.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineConfig {
    /// Shared settings.
    pub common: CommonConfig,
    /// A2C hyperparameters.
    pub a2c: a2c::A2cConfig,
    /// TRPO hyperparameters.
    pub trpo: trpo::TrpoConfig,
    /// TD3 hyperparameters.
    pub td3: td3::Td3Config,
    /// Reward constants (the same table as PPO's).
    pub reward: RewardConfig,
}

impl BaselineConfig {
    /// The config as TOML (every table).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# unserialisable config: {e}\n"))
    }

    /// The number of environment slots `algo` runs.
    pub fn num_envs(&self, algo: Algo) -> usize {
        match algo {
            Algo::A2c => self.a2c.num_envs,
            Algo::Trpo => self.trpo.num_envs,
            Algo::Td3 => self.td3.num_envs,
        }
    }

    /// Parses and validates a TOML config.
    pub fn from_toml_str(text: &str) -> Result<BaselineConfig, BaselineError> {
        let c: BaselineConfig =
            toml::from_str(text).map_err(|e| BaselineError::Config(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Reads and validates a TOML config file.
    pub fn from_file(path: &Path) -> Result<BaselineConfig, BaselineError> {
        let text = std::fs::read_to_string(path).map_err(|source| BaselineError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text)
            .map_err(|e| BaselineError::Config(format!("{}: {e}", path.display())))
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), BaselineError> {
        let c = &self.common;
        if c.curve_every == 0 {
            return Err(invalid("common.curve_every", c.curve_every, "must be >= 1"));
        }
        if c.curve_window == 0 {
            return Err(invalid(
                "common.curve_window",
                c.curve_window,
                "must be >= 1",
            ));
        }
        if c.checkpoint_every == 0 {
            return Err(invalid(
                "common.checkpoint_every",
                c.checkpoint_every,
                "must be >= 1",
            ));
        }
        if c.eval_every == 0 {
            return Err(invalid("common.eval_every", c.eval_every, "must be >= 1"));
        }
        if c.eval_episodes == 0 || c.eval_episodes > 100_000 {
            return Err(invalid(
                "common.eval_episodes",
                c.eval_episodes,
                "must be 1..=100000",
            ));
        }
        if c.mix_weights.iter().any(|w| !w.is_finite() || *w < 0.0)
            || (!c.mix_weights.is_empty() && c.mix_weights.iter().all(|w| *w == 0.0))
        {
            return Err(invalid(
                "common.mix_weights",
                format!("{:?}", c.mix_weights),
                "finite, >= 0, not all zero",
            ));
        }
        self.a2c.validate()?;
        self.trpo.validate()?;
        self.td3.validate()
    }
}

/// What to train.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// The algorithm.
    pub algo: Algo,
    /// Training scenarios as `--scenario` takes them (e.g. `mix:random-1..4`).
    pub scenarios: String,
    /// Environment-step budget (rounded up to whole updates).
    pub steps: u64,
    /// The one seed of every random source of the run.
    pub seed: u64,
    /// Hyperparameters and reward.
    pub config: BaselineConfig,
}

#[derive(Serialize)]
struct SavedConfig<'a> {
    algo: &'static str,
    scenarios: &'a str,
    steps: u64,
    seed: u64,
    #[serde(flatten)]
    config: &'a BaselineConfig,
}

impl Spec {
    /// The spec as TOML: the run's algorithm, set, budget and seed, then every table.
    pub fn to_toml(&self) -> String {
        toml::to_string(&SavedConfig {
            algo: self.algo.name(),
            scenarios: &self.scenarios,
            steps: self.steps,
            seed: self.seed,
            config: &self.config,
        })
        .unwrap_or_else(|e| format!("# unserialisable config: {e}\n"))
    }
}

/// Why a baseline run failed.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    /// Not `a2c`, `trpo` or `td3`.
    #[error("unknown algorithm `{0}`: expected a2c, trpo or td3")]
    UnknownAlgo(String),
    /// TOML syntax, unknown key or wrong type.
    #[error("baseline config: {0}")]
    Config(String),
    /// A value outside its allowed range.
    #[error("baseline config: `{field}` = {value}: {why}")]
    Invalid {
        /// The key.
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        why: &'static str,
    },
    /// A scenario could not be had.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Writing an output failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A `last.ckpt` could not be read, or holds another algorithm's state.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// `--resume` was asked for something other than the saved run.
    #[error("--resume: {0}")]
    Resume(String),
    /// The parameters became non-finite.
    #[error("{algo}: training diverged (non-finite parameters) after {steps} steps")]
    Diverged {
        /// Algorithm name.
        algo: &'static str,
        /// Steps done.
        steps: u64,
    },
}

pub(crate) fn invalid(
    field: &'static str,
    value: impl std::fmt::Display,
    why: &'static str,
) -> BaselineError {
    BaselineError::Invalid {
        field,
        value: value.to_string(),
        why,
    }
}

/// One learning-curve point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Environment steps so far.
    pub steps: u64,
    /// Training episodes finished so far.
    pub episodes: u64,
    /// Mean unscaled return of the last `curve_window` training episodes.
    pub mean_return: f64,
    /// % of those episodes that succeeded.
    pub success_pct: f64,
}

/// The curve as CSV: `steps,episodes,mean_return,success_pct`.
pub fn curve_csv(points: &[CurvePoint]) -> String {
    let mut s = String::from("steps,episodes,mean_return,success_pct\n");
    for p in points {
        let _ = writeln!(
            s,
            "{},{},{:.6},{:.2}",
            p.steps, p.episodes, p.mean_return, p.success_pct
        );
    }
    s
}

/// What a finished run returns (its files are in the output directory).
#[derive(Clone, Debug)]
pub struct TrainReport {
    /// The algorithm.
    pub algo: Algo,
    /// The seed.
    pub seed: u64,
    /// Environment steps done.
    pub steps: u64,
    /// Training episodes finished.
    pub episodes: u64,
    /// The learning curve.
    pub curve: Vec<CurvePoint>,
    /// The best validation (the policy saved as `policy.ckpt`).
    pub best: Option<Best>,
    /// The final policy (also in `last.ckpt`).
    pub last: PolicySnapshot,
    /// Whether the run is complete (false after [`TrainOptions::stop_after`]).
    pub complete: bool,
    /// The environment steps the run was resumed at, if it was.
    pub resumed_at: Option<u64>,
}

/// Options of [`train_with`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TrainOptions {
    /// Continue the interrupted run in the output directory from its `last.ckpt`, exactly.
    /// Its algorithm, scenarios, budget and seed must be the spec's.
    pub resume: bool,
    /// With `resume`: also require the spec's config to equal the saved one (the CLI sets
    /// this when `--config` is given). Either way the run goes on with the saved config.
    pub check_config: bool,
    /// Stop, as if interrupted (after writing `last.ckpt` and `curve.csv`), after the first
    /// update that reaches this many environment steps.
    pub stop_after: Option<u64>,
}

/// A learner's run as the driver sees it: what it saves and how it advances.
pub(crate) trait Resumable {
    /// The current policy.
    fn snapshot(&self) -> PolicySnapshot;
    /// The environment slots.
    fn slots(&self) -> &[Slot];
    /// Appends the algorithm's own part of the training state ([`super::state`]).
    fn save(&self, e: &mut Enc);
    /// One round (rollout or environment steps, then learning) after `steps` steps; returns
    /// the environment steps it took. Finished episodes go to `rec`.
    fn round(&mut self, steps: u64, rec: &mut Recorder) -> Result<u64, BaselineError>;
}

/// What an on-policy learner (A2C, TRPO) adds to [`OnPolicyRun`]: its networks, how it
/// learns from one batch of rollouts, and its part of the training state.
pub(crate) trait OnPolicyLearner {
    /// The algorithm's name in errors.
    const ALGO: &'static str;
    /// Its hyperparameters.
    type Config: Clone;
    /// Steps per slot per round and the return's constants.
    fn rollout_cfg(cfg: &Self::Config) -> RolloutCfg;
    /// `(actor, log_std, critic)`: what the rollout samples and values with.
    fn nets(&self) -> (&Mlp, &[f32], &Mlp);
    /// One update from the collected batch.
    fn learn(&mut self, cfg: &Self::Config, b: &mut Batch);
    /// The current policy.
    fn snapshot(&self) -> PolicySnapshot;
    /// The learner's part of the training state ([`super::state`]).
    fn save(&self, e: &mut Enc);
}

/// An on-policy run: the learner, its environment slots and their rollout buffers. Each
/// round collects one rollout from every slot, learns from it and checks for divergence.
pub(crate) struct OnPolicyRun<L: OnPolicyLearner> {
    learner: L,
    slots: Vec<Slot>,
    bufs: Vec<Buffers>,
    cfg: L::Config,
}

impl<L: OnPolicyLearner> OnPolicyRun<L> {
    pub(crate) fn new(cfg: &L::Config, learner: L, slots: Vec<Slot>) -> OnPolicyRun<L> {
        OnPolicyRun {
            bufs: vec![Buffers::default(); slots.len()],
            learner,
            slots,
            cfg: cfg.clone(),
        }
    }
}

impl<L: OnPolicyLearner> Resumable for OnPolicyRun<L> {
    fn snapshot(&self) -> PolicySnapshot {
        self.learner.snapshot()
    }

    fn slots(&self) -> &[Slot] {
        &self.slots
    }

    fn save(&self, e: &mut Enc) {
        self.learner.save(e);
    }

    fn round(&mut self, steps: u64, rec: &mut Recorder) -> Result<u64, BaselineError> {
        let (actor, log_std, critic) = self.learner.nets();
        let rc = L::rollout_cfg(&self.cfg);
        let mut b = collect(&mut self.slots, &mut self.bufs, actor, log_std, critic, &rc)?;
        rec.finished(&b.finished);
        self.learner.learn(&self.cfg, &mut b);
        let (actor, log_std, critic) = self.learner.nets();
        if !finite(actor, log_std) || !finite(critic, &[]) {
            return Err(BaselineError::Diverged {
                algo: L::ALGO,
                steps: steps + b.n as u64,
            });
        }
        Ok(b.n as u64)
    }
}

/// The best validation so far.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Best {
    /// Mean MCR % over the training scenarios.
    pub mcr: f64,
    /// Mean return (tie-break).
    pub mean_return: f64,
    /// At how many environment steps.
    pub steps: u64,
}

/// Bookkeeping shared by the three trainers: progress, curve, validation, checkpoints.
pub(crate) struct Recorder<'a> {
    out: &'a Path,
    bar: &'a ProgressBar,
    pub(crate) spec: &'a Spec,
    cfg: &'a CommonConfig,
    scenarios: &'a [Scenario],
    reward: &'a RewardConfig,
    pub(crate) p: RecorderState,
}

/// The recorder's part of a training state.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct RecorderState {
    /// The curve's moving window: (return, success).
    pub(crate) window: VecDeque<(f32, bool)>,
    pub(crate) curve: Vec<CurvePoint>,
    pub(crate) episodes: u64,
    pub(crate) best: Option<Best>,
    pub(crate) next_point: u64,
    pub(crate) next_ckpt: u64,
    pub(crate) next_eval: u64,
    /// The final point, validation and files are done.
    pub(crate) complete: bool,
}

impl RecorderState {
    pub(crate) fn fresh(cfg: &CommonConfig) -> RecorderState {
        RecorderState {
            window: VecDeque::new(),
            curve: Vec::new(),
            episodes: 0,
            best: None,
            next_point: cfg.curve_every,
            next_ckpt: cfg.checkpoint_every,
            next_eval: cfg.eval_every,
            complete: false,
        }
    }
}

impl<'a> Recorder<'a> {
    pub(crate) fn new(
        out: &'a Path,
        bar: &'a ProgressBar,
        spec: &'a Spec,
        scenarios: &'a [Scenario],
        p: RecorderState,
    ) -> Recorder<'a> {
        Recorder {
            out,
            bar,
            spec,
            cfg: &spec.config.common,
            scenarios,
            reward: &spec.config.reward,
            p,
        }
    }

    /// Notes finished training episodes.
    pub(crate) fn finished(&mut self, eps: &[Finished]) {
        let p = &mut self.p;
        for e in eps {
            p.episodes += 1;
            p.window.push_back((e.ret, e.success));
            if p.window.len() > self.cfg.curve_window {
                p.window.pop_front();
            }
        }
    }

    fn point(&self, steps: u64) -> Option<CurvePoint> {
        let w = &self.p.window;
        if w.is_empty() {
            return None;
        }
        let n = w.len() as f64;
        Some(CurvePoint {
            steps,
            episodes: self.p.episodes,
            mean_return: w.iter().map(|e| e.0 as f64).sum::<f64>() / n,
            success_pct: 100.0 * w.iter().filter(|e| e.1).count() as f64 / n,
        })
    }

    /// Validates `snap` and keeps it as policy.ckpt when it is the best so far.
    fn validate(&mut self, snap: &PolicySnapshot, steps: u64) -> Result<(), BaselineError> {
        let score = validation_score(
            &snap.actor,
            self.scenarios,
            self.reward,
            self.cfg.eval_episodes,
        )?;
        let (mcr, ret) = score;
        let better = improves_on(score, self.p.best.map(|b| (b.mcr, b.mean_return)));
        if better {
            self.p.best = Some(Best {
                mcr,
                mean_return: ret,
                steps,
            });
            save_snapshot(&self.out.join("policy.ckpt"), snap)?;
        }
        Ok(())
    }

    /// Called after each update with the steps done so far.
    pub(crate) fn tick(&mut self, steps: u64, run: &dyn Resumable) -> Result<(), BaselineError> {
        self.bar.set_position(steps);
        if steps >= self.p.next_point {
            while self.p.next_point <= steps {
                self.p.next_point += self.cfg.curve_every;
            }
            if let Some(p) = self.point(steps) {
                self.p.curve.push(p);
                self.bar.set_message(format!(
                    "ret {:.1} train MCR {:.0}%",
                    p.mean_return, p.success_pct
                ));
            }
        }
        let ckpt = steps >= self.p.next_ckpt;
        if steps >= self.p.next_eval {
            while self.p.next_eval <= steps {
                self.p.next_eval += self.cfg.eval_every;
            }
            self.validate(&run.snapshot(), steps)?;
        }
        if ckpt {
            while self.p.next_ckpt <= steps {
                self.p.next_ckpt += self.cfg.checkpoint_every;
            }
            self.write(steps, run)?;
        }
        Ok(())
    }

    /// Writes `curve.csv` and `last.ckpt` (the full training state).
    pub(crate) fn write(&self, steps: u64, run: &dyn Resumable) -> Result<(), BaselineError> {
        write_file(
            &self.out.join("curve.csv"),
            curve_csv(&self.p.curve).as_bytes(),
        )?;
        write_file(
            &self.out.join("last.ckpt"),
            &state::encode(self, steps, run),
        )
    }

    /// Ends the run: a final curve point and a final validation at `steps`, then the files.
    pub(crate) fn finish(&mut self, steps: u64, run: &dyn Resumable) -> Result<(), BaselineError> {
        if self.p.curve.last().map(|p| p.steps) != Some(steps) {
            if let Some(p) = self.point(steps) {
                self.p.curve.push(p);
            }
        }
        if self.p.best.map(|b| b.steps) != Some(steps) {
            self.validate(&run.snapshot(), steps)?;
        }
        self.p.complete = true;
        self.write(steps, run)
    }
}

pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), BaselineError> {
    crate::write_atomic(path, bytes).map_err(|source| BaselineError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a policy-only checkpoint (the format of [`crate::checkpoint`], kind 1).
pub fn save_snapshot(path: &Path, snap: &PolicySnapshot) -> Result<(), BaselineError> {
    write_file(path, &crate::checkpoint::encode_policy(snap))
}

pub(crate) fn snapshot(actor: &crate::nn::Mlp, log_std: &[f32]) -> PolicySnapshot {
    PolicySnapshot {
        encoder_version: runtime::observation::ENCODER_VERSION,
        actor: actor.clone(),
        log_std: log_std.to_vec(),
    }
}

/// Trains `spec.algo` on `spec.scenarios` for `spec.steps` environment steps and writes
/// `config.toml`, `curve.csv`, `last.ckpt` and `policy.ckpt` into `out_dir` (created if
/// needed). `progress` counts environment steps (pass [`ProgressBar::hidden`] for none).
/// The same spec gives the same files, whatever the number of threads.
pub fn train(
    spec: &Spec,
    out_dir: &Path,
    progress: &ProgressBar,
) -> Result<TrainReport, BaselineError> {
    train_with(spec, out_dir, progress, &TrainOptions::default())
}

/// [`train`], or with [`TrainOptions::resume`] its continuation from `out_dir/last.ckpt`:
/// an interrupted run, resumed, writes the same files as a run that never stopped.
pub fn train_with(
    spec: &Spec,
    out_dir: &Path,
    progress: &ProgressBar,
    opts: &TrainOptions,
) -> Result<TrainReport, BaselineError> {
    spec.config.validate()?;
    if spec.steps == 0 {
        return Err(invalid("steps", spec.steps, "must be >= 1"));
    }
    if opts.resume {
        let state::Saved {
            spec: saved,
            steps,
            rec,
            slots,
            learner,
        } = state::load(&out_dir.join("last.ckpt"), spec, opts.check_config)?;
        return drive(&saved, out_dir, progress, opts, |spec, scenarios| {
            Ok((
                state::into_run(spec, scenarios, &slots, learner)?,
                steps,
                rec,
            ))
        });
    }
    drive(spec, out_dir, progress, opts, |spec, scenarios| {
        let slots = make_slots(
            scenarios,
            &spec.config.common.mix_weights,
            &spec.config.reward,
            spec.seed,
            spec.config.num_envs(spec.algo),
        )?;
        let c = &spec.config;
        let run: Box<dyn Resumable> = match spec.algo {
            Algo::A2c => Box::new(OnPolicyRun::new(
                &c.a2c,
                a2c::A2c::new(&c.a2c, spec.seed),
                slots,
            )),
            Algo::Trpo => Box::new(OnPolicyRun::new(
                &c.trpo,
                trpo::Trpo::new(&c.trpo, spec.seed),
                slots,
            )),
            Algo::Td3 => Box::new(td3::Td3Run::new(
                &c.td3,
                td3::Td3::new(&c.td3, spec.seed),
                slots,
                super::replay::Replay::new(c.td3.buffer),
                0,
            )),
        };
        Ok((run, 0, RecorderState::fresh(&c.common)))
    })
}

type Start = (Box<dyn Resumable>, u64, RecorderState);

/// Builds the run with `start` (fresh or restored) and runs it to the end of the budget, or
/// to `opts.stop_after`.
fn drive(
    spec: &Spec,
    out_dir: &Path,
    progress: &ProgressBar,
    opts: &TrainOptions,
    start: impl FnOnce(&Spec, &[Scenario]) -> Result<Start, BaselineError>,
) -> Result<TrainReport, BaselineError> {
    let scenarios = Scenario::resolve_set(&spec.scenarios)?;
    check_mix_weights(&spec.config.common.mix_weights, &scenarios)
        .map_err(BaselineError::Config)?;
    let (mut run, mut steps, p) = start(spec, &scenarios)?;
    let resumed_at = opts.resume.then_some(steps);
    std::fs::create_dir_all(out_dir).map_err(|source| BaselineError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    write_file(&out_dir.join("config.toml"), spec.to_toml().as_bytes())?;
    progress.set_length(spec.steps);
    progress.set_position(steps);
    let mut rec = Recorder::new(out_dir, progress, spec, &scenarios, p);
    let mut complete = rec.p.complete;
    if !complete {
        let mut stopped = false;
        while steps < spec.steps {
            steps += run.round(steps, &mut rec)?;
            rec.tick(steps, &*run)?;
            if opts.stop_after.is_some_and(|k| steps >= k) {
                rec.write(steps, &*run)?;
                stopped = true;
                break;
            }
        }
        if !stopped {
            rec.finish(steps, &*run)?;
            complete = true;
        }
    }
    Ok(TrainReport {
        algo: spec.algo,
        seed: spec.seed,
        steps,
        episodes: rec.p.episodes,
        curve: rec.p.curve.clone(),
        best: rec.p.best,
        last: run.snapshot(),
        complete,
        resumed_at,
    })
}

/// Whether every parameter of `m` (and `extra`) is finite.
pub(crate) fn finite(m: &crate::nn::Mlp, extra: &[f32]) -> bool {
    m.layers
        .iter()
        .all(|l| l.weights.iter().chain(&l.bias).all(|v| v.is_finite()))
        && extra.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_defaults_round_trip_and_bad_values_are_errors() {
        let c = BaselineConfig::default();
        let text = toml::to_string(&c).unwrap();
        assert_eq!(BaselineConfig::from_toml_str(&text).unwrap(), c);
        let p = BaselineConfig::from_toml_str("[trpo]\nmax_kl = 0.02\n").unwrap();
        assert_eq!(p.trpo.max_kl, 0.02);
        for bad in [
            "[trpo]\nmax_kl = -1.0\n",
            "[td3]\npolicy_delay = 0\n",
            "[a2c]\nnum_envs = 0\n",
            "[a2c]\nlearning_rate = 1.0\n",
            "[common]\ncurve_every = 0\n",
            "[td3]\nbatch = 0\n",
        ] {
            assert!(BaselineConfig::from_toml_str(bad).is_err(), "{bad}");
        }
        assert!(matches!(
            Algo::parse("ddpg"),
            Err(BaselineError::UnknownAlgo(_))
        ));
        assert_eq!(Algo::parse("td3").unwrap(), Algo::Td3);
    }

    #[test]
    fn spec_toml_records_the_run() {
        let s = Spec {
            algo: Algo::Trpo,
            scenarios: "mix:random-1..4".into(),
            steps: 1000,
            seed: 7,
            config: BaselineConfig::default(),
        };
        let t = s.to_toml();
        assert!(t.contains("algo = \"trpo\""), "{t}");
        assert!(t.contains("seed = 7"));
        assert!(t.contains("[trpo]"));
    }

    fn tiny(algo: Algo) -> Spec {
        let mut c = BaselineConfig::default();
        c.common.curve_every = 256;
        c.common.eval_every = 1024;
        c.common.eval_episodes = 2;
        c.common.checkpoint_every = 512;
        c.a2c.num_envs = 2;
        c.trpo.num_envs = 2;
        c.trpo.rollout_steps = 512;
        c.trpo.vf_epochs = 2;
        c.td3.num_envs = 2;
        c.td3.learning_starts = 512;
        c.td3.batch = 32;
        c.td3.buffer = 4096;
        Spec {
            algo,
            scenarios: "mix:paper-1,random-2".into(),
            steps: 1536,
            seed: 3,
            config: c,
        }
    }

    #[test]
    fn mix_weights_for_another_set_are_refused() {
        let mut spec = tiny(Algo::A2c);
        spec.config.common.mix_weights = vec![1.0, 1.0, 1.5, 2.0];
        let dir = std::env::temp_dir().join(format!("baselines-mix-{}", std::process::id()));
        let e = train(&spec, &dir, &ProgressBar::hidden()).unwrap_err();
        assert!(!dir.exists(), "refused before writing anything");
        assert!(
            e.to_string().contains("mix_weights has 4 entries but the training set has 2 scenarios (paper-1, random-2)"),
            "{e}"
        );
    }

    fn run_in_pool(threads: usize, spec: &Spec, dir: &Path) -> TrainReport {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| train(spec, dir, &ProgressBar::hidden()).unwrap())
    }

    #[test]
    fn tiny_runs_write_loadable_files_and_repeat_bit_for_bit_on_any_thread_count() {
        let root = std::env::temp_dir().join(format!("baselines-smoke-{}", std::process::id()));
        for algo in Algo::ALL {
            let spec = tiny(algo);
            let (a, b) = (
                root.join(format!("{}-1", algo.name())),
                root.join(format!("{}-2", algo.name())),
            );
            let ra = run_in_pool(1, &spec, &a);
            let rb = run_in_pool(2, &spec, &b);
            assert!(
                ra.steps >= spec.steps,
                "{}: {} steps",
                algo.name(),
                ra.steps
            );
            assert!(!ra.curve.is_empty(), "{}: no curve", algo.name());
            for f in ["policy.ckpt", "last.ckpt", "curve.csv", "config.toml"] {
                let (x, y) = (
                    std::fs::read(a.join(f)).unwrap(),
                    std::fs::read(b.join(f)).unwrap(),
                );
                assert_eq!(x, y, "{}: {f} differs between 1 and 2 threads", algo.name());
            }
            let p = crate::checkpoint::load_policy(&a.join("policy.ckpt")).unwrap();
            assert_eq!(p.actor.inputs(), runtime::observation::OBS_DIM);
            assert_eq!(p.actor.outputs(), runtime::action::ACTION_DIM);
            let last = crate::checkpoint::load_policy(&a.join("last.ckpt")).unwrap();
            assert_eq!(last, ra.last);
            assert_eq!(ra.curve, rb.curve);
            let cfg = std::fs::read_to_string(a.join("config.toml")).unwrap();
            assert!(
                cfg.contains(&format!("algo = \"{}\"", algo.name())),
                "{cfg}"
            );
            let csv = std::fs::read_to_string(a.join("curve.csv")).unwrap();
            assert!(csv.starts_with("steps,episodes,mean_return,success_pct\n"));
        }
        // A different seed gives a different run.
        let mut other = tiny(Algo::A2c);
        other.seed = 4;
        let r = run_in_pool(2, &other, &root.join("a2c-seed4"));
        let r3 = run_in_pool(2, &tiny(Algo::A2c), &root.join("a2c-again"));
        assert_ne!(r.last, r3.last);
        let _ = std::fs::remove_dir_all(&root);
    }

    fn read_outputs(dir: &Path) -> Vec<Vec<u8>> {
        ["curve.csv", "policy.ckpt", "last.ckpt", "config.toml"]
            .iter()
            .map(|f| std::fs::read(dir.join(f)).unwrap())
            .collect()
    }

    /// Interrupts a tiny run after `stop` steps (as PPO's test does, with the stop hook that
    /// writes last.ckpt as a kill would find it), resumes it from its last.ckpt, and compares
    /// every output with a run that never stopped.
    fn resume_equals_an_uninterrupted_run(algo: Algo, stop: u64) {
        let root = std::env::temp_dir().join(format!(
            "baselines-resume-{}-{}",
            algo.name(),
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&root);
        let (a, b) = (root.join("whole"), root.join("split"));
        let spec = tiny(algo);
        let hidden = ProgressBar::hidden();
        let whole = train(&spec, &a, &hidden).unwrap();
        assert!(whole.complete && whole.resumed_at.is_none());
        let stop_opts = TrainOptions {
            stop_after: Some(stop),
            ..TrainOptions::default()
        };
        let first = train_with(&spec, &b, &hidden, &stop_opts).unwrap();
        assert!(!first.complete, "{}", algo.name());
        assert!(
            first.steps >= stop && first.steps < spec.steps,
            "{}",
            first.steps
        );
        assert_ne!(
            std::fs::read(a.join("curve.csv")).unwrap(),
            std::fs::read(b.join("curve.csv")).unwrap(),
            "{}: the interrupted run already wrote the whole curve",
            algo.name()
        );
        let resume = TrainOptions {
            resume: true,
            check_config: true,
            stop_after: None,
        };
        let resumed = train_with(&spec, &b, &hidden, &resume).unwrap();
        assert_eq!(resumed.resumed_at, Some(first.steps));
        assert!(resumed.complete);
        assert_eq!(resumed.steps, whole.steps);
        assert_eq!(resumed.episodes, whole.episodes);
        assert_eq!(resumed.curve, whole.curve);
        assert_eq!(resumed.best, whole.best);
        assert_eq!(resumed.last, whole.last);
        let (wa, wb) = (read_outputs(&a), read_outputs(&b));
        for (f, (x, y)) in ["curve.csv", "policy.ckpt", "last.ckpt", "config.toml"]
            .iter()
            .zip(wa.iter().zip(&wb))
        {
            assert!(x == y, "{}: {f} differs after resume", algo.name());
        }
        // `trainer eval --policy last.ckpt` reads the state's policy.
        let p = crate::checkpoint::load_policy(&b.join("last.ckpt")).unwrap();
        assert_eq!(p, whole.last);
        // Resuming a complete run trains nothing and changes nothing.
        let again = train_with(&spec, &b, &hidden, &resume).unwrap();
        assert_eq!(again.resumed_at, Some(whole.steps));
        assert_eq!(read_outputs(&b), wb);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a2c_resume_after_an_interruption_equals_an_uninterrupted_run() {
        resume_equals_an_uninterrupted_run(Algo::A2c, 700);
    }

    #[test]
    fn trpo_resume_after_an_interruption_equals_an_uninterrupted_run() {
        resume_equals_an_uninterrupted_run(Algo::Trpo, 600);
    }

    #[test]
    fn td3_resume_after_an_interruption_equals_an_uninterrupted_run() {
        resume_equals_an_uninterrupted_run(Algo::Td3, 777);
    }

    #[test]
    fn resume_with_other_arguments_or_another_algorithm_is_an_error() {
        let root =
            std::env::temp_dir().join(format!("baselines-resume-bad-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dir = root.join("a2c");
        let spec = tiny(Algo::A2c);
        let hidden = ProgressBar::hidden();
        let stop = TrainOptions {
            stop_after: Some(300),
            ..TrainOptions::default()
        };
        train_with(&spec, &dir, &hidden, &stop).unwrap();
        let before = std::fs::read(dir.join("last.ckpt")).unwrap();
        let resume = TrainOptions {
            resume: true,
            check_config: true,
            stop_after: Some(400),
        };
        let err = |s: &Spec, d: &Path| train_with(s, d, &hidden, &resume).unwrap_err();
        for (what, s) in [
            (
                "seed",
                Spec {
                    seed: 4,
                    ..spec.clone()
                },
            ),
            (
                "steps",
                Spec {
                    steps: 2048,
                    ..spec.clone()
                },
            ),
            (
                "scenario",
                Spec {
                    scenarios: "paper-1".into(),
                    ..spec.clone()
                },
            ),
        ] {
            let e = err(&s, &dir);
            assert!(matches!(e, BaselineError::Resume(_)), "{what}: {e}");
            let msg = e.to_string();
            assert!(
                msg.contains("--seed 3") && msg.contains("--steps 1536"),
                "{msg}"
            );
        }
        let mut other = spec.clone();
        other.config.a2c.lr = 1e-3;
        let e = err(&other, &dir);
        assert!(e.to_string().contains("config differs"), "{e}");
        // Another algorithm: a one-line error naming both.
        for algo in [Algo::Td3, Algo::Trpo] {
            let e = err(
                &Spec {
                    algo,
                    ..spec.clone()
                },
                &dir,
            );
            let msg = e.to_string();
            assert!(
                matches!(e, BaselineError::Checkpoint(CheckpointError::Kind { .. })),
                "{msg}"
            );
            assert!(
                msg.contains("--algo a2c") && msg.contains(&format!("--algo {}", algo.name())),
                "{msg}"
            );
            assert!(!msg.contains('\n'), "{msg}");
        }
        // PPO refuses the baseline state, naming both; a baseline refuses a PPO state.
        let msg = crate::checkpoint::load_state(&dir.join("last.ckpt"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("--algo a2c") && msg.contains("--algo ppo"),
            "{msg}"
        );
        let ppo_dir = root.join("ppo");
        let mut ppo = crate::ppo::RunSpec {
            scenario: "paper-1".into(),
            seed: 3,
            total_steps: 1536,
            config: crate::ppo::TrainConfig::default(),
        };
        ppo.config.ppo.num_envs = 2;
        let t = crate::ppo::Trainer::new(ppo).unwrap();
        std::fs::create_dir_all(&ppo_dir).unwrap();
        std::fs::write(
            ppo_dir.join("last.ckpt"),
            crate::checkpoint::encode_state(&t.state()),
        )
        .unwrap();
        let msg = err(&spec, &ppo_dir).to_string();
        assert!(
            msg.contains("--algo ppo") && msg.contains("--algo a2c"),
            "{msg}"
        );
        // A policy-only file, a missing file and a truncated file are errors too.
        let bad = root.join("bad");
        std::fs::create_dir_all(&bad).unwrap();
        let policy = crate::checkpoint::load_policy(&dir.join("last.ckpt")).unwrap();
        save_snapshot(&bad.join("last.ckpt"), &policy).unwrap();
        assert!(err(&spec, &bad).to_string().contains("policy-only"));
        std::fs::write(bad.join("last.ckpt"), &before[..before.len() / 2]).unwrap();
        assert!(err(&spec, &bad).to_string().contains("truncated"));
        assert!(matches!(
            err(&spec, &root.join("none")),
            BaselineError::Checkpoint(CheckpointError::Read { .. })
        ));
        // None of the refused attempts touched the run; it still resumes.
        assert_eq!(std::fs::read(dir.join("last.ckpt")).unwrap(), before);
        let r = train_with(&spec, &dir, &hidden, &resume).unwrap();
        assert_eq!(r.resumed_at, Some(320));
        assert!(r.steps >= 400 && !r.complete);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn bad_specs_are_errors_not_panics() {
        let dir = std::env::temp_dir().join(format!("baselines-bad-{}", std::process::id()));
        let mut s = tiny(Algo::Trpo);
        s.steps = 0;
        assert!(train(&s, &dir, &ProgressBar::hidden()).is_err());
        let mut s = tiny(Algo::Td3);
        s.scenarios = "paper-9".into();
        assert!(matches!(
            train(&s, &dir, &ProgressBar::hidden()),
            Err(BaselineError::Scenario(_))
        ));
        let mut s = tiny(Algo::A2c);
        s.config.trpo.rollout_steps = 7;
        assert!(matches!(
            train(&s, &dir, &ProgressBar::hidden()),
            Err(BaselineError::Invalid { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
