//! The training loop: rollouts on all cores, PPO updates, periodic evaluation of the
//! deterministic policy, checkpoints and the learning curve.
//!
//! # Random sources
//!
//! One seed feeds everything: stream 0 of `ChaCha8(seed)` initialises the networks and then
//! shuffles minibatches; stream `1 + i` belongs to environment slot `i` (action noise,
//! scenario picks, episode seeds). Slots run in parallel but each only touches its own
//! stream, so the run does not depend on the thread count.
//!
//! # Seeds
//!
//! Training episodes use seeds `>= TRAIN_SEED_BASE` (2^32); the periodic evaluation that
//! picks the best checkpoint uses seeds `EVAL_SEED_BASE ..` (500,000); the reported
//! evaluation (`trainer eval`) uses 0..999. The three sets are disjoint.

use super::config::{Schedule, TrainConfig};
use super::policy::ActorCritic;
use super::rollout::{check_mix_weights, stream_rng, Finished, RngState, Slot};
use super::update::{adam_lens, Batch, Learner, UpdateStats};
use super::MeanPilot;
use crate::checkpoint::{self, CheckpointError, PolicySnapshot, TrainState};
use crate::eval::evaluate;
use crate::metrics::Summary;
use crate::nn::{Adam, Mlp};
use crate::pilot::Pilot;
use crate::reward::RewardConfig;
use crate::scenario::{Scenario, ScenarioError};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::path::Path;

/// First seed of the periodic (checkpoint-selection) evaluation.
pub const EVAL_SEED_BASE: u64 = 500_000;

/// The checkpoint-selection score of a deterministic actor, shared by PPO and the
/// baselines so that every algorithm's policy.ckpt is picked by the same rule: the mean
/// over `scenarios` of MCR % and of the return, `episodes` episodes each on the validation
/// seeds `EVAL_SEED_BASE ..`.
pub fn validation_score(
    actor: &Mlp,
    scenarios: &[Scenario],
    reward: &RewardConfig,
    episodes: usize,
) -> Result<(f64, f64), ScenarioError> {
    let actor = actor.clone();
    let make = move || Box::new(MeanPilot::new(actor.clone())) as Box<dyn Pilot>;
    let (mut mcr, mut ret) = (0.0, 0.0);
    for s in scenarios {
        let eps = evaluate(s, reward, &make, episodes, EVAL_SEED_BASE, false)?;
        let sum = Summary::of(&s.name, &eps);
        mcr += sum.mcr_pct;
        ret += sum.mean_return;
    }
    let k = scenarios.len().max(1) as f64;
    Ok((mcr / k, ret / k))
}

/// Whether a validation score `(mcr, mean return)` replaces the best so far: higher MCR,
/// or equal MCR and a higher return (the first score always does).
pub fn improves_on(score: (f64, f64), best: Option<(f64, f64)>) -> bool {
    match best {
        None => true,
        Some((mcr, ret)) => score.0 > mcr || (score.0 == mcr && score.1 > ret),
    }
}

/// Why training stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A scenario could not be built or drawn.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] super::config::ConfigError),
    /// A checkpoint could not be read or does not fit.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Writing outputs failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// Anything else that makes the run impossible.
    #[error("{0}")]
    Invalid(String),
}

/// One row of curve.csv.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    /// Updates done.
    pub update: u64,
    /// Environment steps done.
    pub steps: u64,
    /// Training episodes finished.
    pub episodes: u64,
    /// Mean unscaled return over the last `curve_window` training episodes.
    pub mean_return: f32,
    /// Success % over the same window.
    pub mcr_window: f32,
    /// Clipped-surrogate loss.
    pub policy_loss: f32,
    /// Value loss.
    pub value_loss: f32,
    /// Policy entropy.
    pub entropy: f32,
    /// Approximate KL.
    pub approx_kl: f32,
    /// Clip fraction.
    pub clip_frac: f32,
    /// Learning rate used.
    pub lr: f32,
    /// Clip value used.
    pub clip: f32,
    /// Mean MCR % of the periodic evaluation, when one ran at this update.
    pub eval_mcr: Option<f32>,
    /// Wall-clock throughput of this update (env steps / s including the update); the only
    /// column that is not reproducible.
    pub steps_per_s: f32,
}

/// curve.csv's header. Every column but the last (`steps_per_s`, wall clock) is
/// reproducible from seed and config.
pub const CURVE_HEADER: &str = "update,steps,episodes,mean_return,mcr_window,policy_loss,value_loss,entropy,approx_kl,clip_frac,lr,clip,eval_mcr,steps_per_s";

impl CurveRow {
    /// The CSV line (no newline).
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{:.6},{:.2},{:.6},{:.6},{:.5},{:.6},{:.4},{:.3e},{:.4},{},{:.0}",
            self.update,
            self.steps,
            self.episodes,
            self.mean_return,
            self.mcr_window,
            self.policy_loss,
            self.value_loss,
            self.entropy,
            self.approx_kl,
            self.clip_frac,
            self.lr,
            self.clip,
            self.eval_mcr.map(|m| format!("{m:.2}")).unwrap_or_default(),
            self.steps_per_s
        )
    }
}

/// The whole curve as CSV text.
pub fn curve_csv(rows: &[CurveRow]) -> String {
    let mut s = String::with_capacity(64 + rows.len() * 120);
    s.push_str(CURVE_HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv());
        s.push('\n');
    }
    s
}

/// The best periodic evaluation so far.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Best {
    /// Mean MCR % over the evaluation scenarios.
    pub mcr: f64,
    /// Mean return (tie-break).
    pub mean_return: f64,
    /// At which update.
    pub update: u64,
}

/// What a run was asked to do (recorded in the checkpoint; a resume must not change it).
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// The `--scenario` argument.
    pub scenario: String,
    /// The `--seed`.
    pub seed: u64,
    /// The `--steps` budget.
    pub total_steps: u64,
    /// Hyperparameters.
    pub config: TrainConfig,
}

/// A PPO training run in memory.
pub struct Trainer {
    /// What was asked.
    pub spec: RunSpec,
    scenarios: Vec<Scenario>,
    /// Networks.
    pub ac: ActorCritic,
    /// Optimiser state.
    pub adam: Adam,
    rng: ChaCha8Rng,
    slots: Vec<Slot>,
    learner: Learner,
    batch: Batch,
    /// Updates done.
    pub updates: u64,
    /// Environment steps done.
    pub steps: u64,
    /// Training episodes finished.
    pub episodes: u64,
    window: VecDeque<Finished>,
    /// Best periodic evaluation.
    pub best: Option<Best>,
    /// The learning curve so far.
    pub curve: Vec<CurveRow>,
}

fn scheduled(initial: f32, s: Schedule, final_frac: f32, progress: f32) -> f32 {
    match s {
        Schedule::Constant => initial,
        Schedule::Linear => initial * (1.0 - (1.0 - final_frac) * progress.clamp(0.0, 1.0)),
    }
}

/// What the driver reports after each update (for a progress bar).
pub struct Progress<'a> {
    /// The row just added to the curve.
    pub row: &'a CurveRow,
    /// Total steps of the run.
    pub total_steps: u64,
}

/// Options of [`Trainer::run`].
pub struct RunOptions<'a> {
    /// Wall clock in seconds (the library reads no clock itself); `None` gives 0 steps/s.
    pub clock: Option<&'a dyn Fn() -> f64>,
    /// Called after every update.
    pub on_update: Option<&'a mut dyn FnMut(Progress)>,
    /// Stop (after writing last.ckpt) once this many updates are done, as if interrupted.
    pub stop_after: Option<u64>,
}

impl Trainer {
    /// A fresh run.
    pub fn new(spec: RunSpec) -> Result<Trainer, TrainError> {
        spec.config.validate()?;
        if spec.total_steps == 0 {
            return Err(TrainError::Invalid("--steps must be at least 1".into()));
        }
        let scenarios = Scenario::resolve_set(&spec.scenario)?;
        let p = &spec.config.ppo;
        check_mix_weights(&p.mix_weights, &scenarios).map_err(TrainError::Invalid)?;
        let mut rng = stream_rng(spec.seed, 0);
        let ac = ActorCritic::new(&p.actor_hidden, &p.critic_hidden, p.log_std_init, &mut rng);
        let adam = Adam::new(&adam_lens(&ac), p.adam_beta1, p.adam_beta2, p.adam_eps);
        let slots = (0..p.num_envs)
            .map(|i| {
                Slot::new(
                    &scenarios,
                    &spec.config.reward,
                    p,
                    stream_rng(spec.seed, 1 + i as u64),
                    0.0,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Trainer {
            spec,
            scenarios,
            ac,
            adam,
            rng,
            slots,
            learner: Learner::default(),
            batch: Batch::default(),
            updates: 0,
            steps: 0,
            episodes: 0,
            window: VecDeque::new(),
            best: None,
            curve: Vec::new(),
        })
    }

    /// Number of updates the run makes in all.
    pub fn total_updates(&self) -> u64 {
        let r = self.spec.config.ppo.rollout_steps as u64;
        self.spec.total_steps.div_ceil(r)
    }

    /// Whether the run is complete.
    pub fn finished(&self) -> bool {
        self.updates >= self.total_updates()
    }

    /// The deployable policy.
    pub fn snapshot(&self) -> PolicySnapshot {
        PolicySnapshot {
            encoder_version: runtime::observation::ENCODER_VERSION,
            actor: self.ac.actor.clone(),
            log_std: self.ac.log_std.clone(),
        }
    }

    /// The full state, for last.ckpt.
    pub fn state(&self) -> TrainState {
        TrainState {
            spec: self.spec.clone(),
            ac: self.ac.clone(),
            adam: self.adam.clone(),
            rng: RngState::of(&self.rng),
            slots: self.slots.iter().map(Slot::state).collect(),
            updates: self.updates,
            steps: self.steps,
            episodes: self.episodes,
            window: self.window.iter().map(|f| (f.ret, f.success)).collect(),
            best: self.best,
            curve: self.curve.clone(),
        }
    }

    /// Rebuilds a run from a saved state (replaying each slot's current episode).
    pub fn from_state(st: TrainState) -> Result<Trainer, TrainError> {
        st.spec.config.validate()?;
        let scenarios = Scenario::resolve_set(&st.spec.scenario)?;
        let p = &st.spec.config.ppo;
        check_mix_weights(&p.mix_weights, &scenarios).map_err(TrainError::Invalid)?;
        if st.slots.len() != p.num_envs {
            return Err(TrainError::Invalid(format!(
                "checkpoint has {} environment slots, its config says {}",
                st.slots.len(),
                p.num_envs
            )));
        }
        if st.adam.lens() != adam_lens(&st.ac) {
            return Err(TrainError::Invalid(
                "checkpoint optimiser state does not match its networks".into(),
            ));
        }
        if st
            .slots
            .iter()
            .any(|s| s.scenario as usize >= scenarios.len())
        {
            return Err(TrainError::Invalid(
                "checkpoint refers to a scenario outside its set".into(),
            ));
        }
        let slots = st
            .slots
            .iter()
            .map(|s| Slot::restore(&scenarios, &st.spec.config.reward, s))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Trainer {
            scenarios,
            ac: st.ac,
            adam: st.adam,
            rng: st.rng.restore(),
            slots,
            learner: Learner::default(),
            batch: Batch::default(),
            updates: st.updates,
            steps: st.steps,
            episodes: st.episodes,
            window: st
                .window
                .iter()
                .map(|&(ret, success)| Finished { ret, success })
                .collect(),
            best: st.best,
            curve: st.curve,
            spec: st.spec,
        })
    }

    /// One rollout and one update. Returns the update's statistics, lr and clip.
    pub fn update_once(&mut self) -> Result<(UpdateStats, f32, f32), TrainError> {
        let p = &self.spec.config.ppo;
        let progress = self.updates as f32 / self.total_updates() as f32;
        let lr = scheduled(p.lr, p.lr_schedule, p.lr_final_frac, progress);
        let clip = scheduled(p.clip, p.clip_schedule, p.clip_final_frac, progress);
        let t = p.rollout_steps / p.num_envs;
        let ac = &super::policy::Inference::new(&self.ac);
        self.slots
            .par_iter_mut()
            .try_for_each(|s| s.rollout(ac, p, t, progress))?;
        let b = &mut self.batch;
        b.obs.clear();
        b.act.clear();
        b.logp.clear();
        b.adv.clear();
        b.ret.clear();
        b.val.clear();
        for s in &self.slots {
            b.obs.extend_from_slice(&s.buf.obs);
            b.act.extend_from_slice(&s.buf.act);
            b.logp.extend_from_slice(&s.buf.logp);
            b.adv.extend_from_slice(&s.buf.adv);
            b.ret.extend_from_slice(&s.buf.ret);
            b.val.extend_from_slice(&s.buf.val);
            for f in &s.buf.finished {
                self.window.push_back(*f);
                if self.window.len() > p.curve_window {
                    self.window.pop_front();
                }
                self.episodes += 1;
            }
        }
        let st = self.learner.update(
            &mut self.ac,
            &mut self.adam,
            &self.batch,
            p,
            lr,
            clip,
            &mut self.rng,
        );
        self.steps += p.rollout_steps as u64;
        self.updates += 1;
        Ok((st, lr, clip))
    }

    /// Evaluates the deterministic policy on every training scenario
    /// ([`validation_score`]): mean MCR % and mean return.
    pub fn validate(&self) -> Result<(f64, f64), TrainError> {
        let p = &self.spec.config.ppo;
        let r = &self.spec.config.reward;
        Ok(validation_score(
            &self.ac.actor,
            &self.scenarios,
            r,
            p.eval_episodes,
        )?)
    }

    /// Runs (or continues) to the end of the budget, writing into `out`: policy.ckpt (best
    /// evaluation), last.ckpt and curve.csv (every `checkpoint_every` updates and at the
    /// end), config.toml (at the start).
    pub fn run(&mut self, out: &Path, mut opts: RunOptions) -> Result<(), TrainError> {
        let io = |path: &Path, e| TrainError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let cfg_path = out.join("config.toml");
        let header = format!(
            "# trainer train --algo ppo --scenario {} --steps {} --seed {}\n# every hyperparameter this run used\n",
            self.spec.scenario, self.spec.total_steps, self.spec.seed
        );
        crate::write_atomic(
            &cfg_path,
            format!("{header}{}", self.spec.config.to_toml()).as_bytes(),
        )
        .map_err(|e| io(&cfg_path, e))?;
        let p = self.spec.config.ppo.clone();
        let total = self.total_updates();
        while !self.finished() {
            let t0 = opts.clock.map(|c| c());
            let (st, lr, clip) = self.update_once()?;
            let last = self.finished();
            let eval_now = (p.eval_every > 0 && self.updates % p.eval_every as u64 == 0) || last;
            let mut eval_mcr = None;
            if eval_now {
                let (mcr, ret) = self.validate()?;
                eval_mcr = Some(mcr as f32);
                if improves_on((mcr, ret), self.best.map(|b| (b.mcr, b.mean_return))) {
                    self.best = Some(Best {
                        mcr,
                        mean_return: ret,
                        update: self.updates,
                    });
                    let path = out.join("policy.ckpt");
                    crate::write_atomic(&path, &checkpoint::encode_policy(&self.snapshot()))
                        .map_err(|e| io(&path, e))?;
                }
            }
            let dt = match (opts.clock, t0) {
                (Some(c), Some(t0)) => c() - t0,
                _ => 0.0,
            };
            let n = self.window.len().max(1) as f32;
            let row = CurveRow {
                update: self.updates,
                steps: self.steps,
                episodes: self.episodes,
                mean_return: self.window.iter().map(|f| f.ret).sum::<f32>() / n,
                mcr_window: 100.0 * self.window.iter().filter(|f| f.success).count() as f32 / n,
                policy_loss: st.policy_loss,
                value_loss: st.value_loss,
                entropy: st.entropy,
                approx_kl: st.approx_kl,
                clip_frac: st.clip_frac,
                lr,
                clip,
                eval_mcr,
                steps_per_s: if dt > 0.0 {
                    (p.rollout_steps as f64 / dt) as f32
                } else {
                    0.0
                },
            };
            self.curve.push(row);
            let stop = opts.stop_after.is_some_and(|k| self.updates >= k);
            if self.updates % p.checkpoint_every as u64 == 0 || last || stop {
                self.save(out)?;
            }
            if let Some(cb) = opts.on_update.as_mut() {
                cb(Progress {
                    row: self.curve.last().expect("just pushed"),
                    total_steps: total * p.rollout_steps as u64,
                });
            }
            if stop {
                break;
            }
        }
        Ok(())
    }

    /// Writes last.ckpt and curve.csv (atomically, each).
    pub fn save(&self, out: &Path) -> Result<(), TrainError> {
        let io = |path: &Path, e| TrainError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let path = out.join("last.ckpt");
        crate::write_atomic(&path, &checkpoint::encode_state(&self.state()))
            .map_err(|e| io(&path, e))?;
        let path = out.join("curve.csv");
        crate::write_atomic(&path, curve_csv(&self.curve).as_bytes()).map_err(|e| io(&path, e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::config::{Curriculum, PpoConfig};

    fn tiny(scenario: &str, seed: u64, updates: u64) -> RunSpec {
        let ppo = PpoConfig {
            num_envs: 4,
            rollout_steps: 256,
            minibatch: 64,
            epochs: 2,
            actor_hidden: vec![16],
            critic_hidden: vec![16],
            eval_every: 2,
            eval_episodes: 2,
            checkpoint_every: 1,
            curve_window: 10,
            curriculum: Curriculum::Progressive,
            ..PpoConfig::default()
        };
        RunSpec {
            scenario: scenario.into(),
            seed,
            total_steps: updates * 256,
            config: TrainConfig {
                ppo,
                ..TrainConfig::default()
            },
        }
    }

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("trainer-ppo-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn run(spec: RunSpec, out: &Path, stop_after: Option<u64>) -> Trainer {
        let mut t = Trainer::new(spec).unwrap();
        t.run(
            out,
            RunOptions {
                clock: None,
                on_update: None,
                stop_after,
            },
        )
        .unwrap();
        t
    }

    #[test]
    fn checkpoint_selection_prefers_mcr_then_return() {
        assert!(improves_on((50.0, -10.0), None));
        assert!(improves_on((60.0, -50.0), Some((50.0, 300.0))));
        assert!(!improves_on((40.0, 900.0), Some((50.0, 300.0))));
        assert!(improves_on((50.0, 301.0), Some((50.0, 300.0))));
        // A tie in both keeps the earlier checkpoint.
        assert!(!improves_on((50.0, 300.0), Some((50.0, 300.0))));
    }

    #[test]
    fn mix_weights_for_another_set_are_refused() {
        let mut spec = tiny("mix:random-1..2", 1, 1);
        spec.config.ppo.mix_weights = vec![1.0, 1.0, 1.5, 2.0, 0.5, 0.5, 1.0, 1.0];
        let e = Trainer::new(spec.clone()).err().expect("refused");
        assert_eq!(
            e.to_string(),
            "mix_weights has 8 entries but the training set has 2 scenarios (random-1, random-2): give one weight per scenario in that order, or none for equal weights"
        );
        spec.config.ppo.mix_weights = vec![1.0, 3.0];
        assert!(Trainer::new(spec.clone()).is_ok());
        spec.config.ppo.mix_weights.clear();
        assert!(Trainer::new(spec).is_ok());
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let go = |threads: usize, name: &str| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let out = dir(name);
            let t = pool.install(|| run(tiny("mix:random-1..2", 3, 3), &out, None));
            let curve = std::fs::read_to_string(out.join("curve.csv")).unwrap();
            let _ = std::fs::remove_dir_all(&out);
            (t.ac.clone(), t.adam.clone(), curve)
        };
        let one = go(1, "t1");
        let three = go(3, "t3");
        assert_eq!(one.0, three.0, "networks differ");
        assert_eq!(one.1, three.1, "optimiser state differs");
        assert_eq!(one.2, three.2, "curves differ");
    }

    #[test]
    fn resume_after_k_updates_equals_an_uninterrupted_run() {
        let a = dir("whole");
        let whole = run(tiny("mix:random-1..2", 5, 4), &a, None);
        let b = dir("split");
        let first = run(tiny("mix:random-1..2", 5, 4), &b, Some(2));
        assert_eq!(first.updates, 2);
        drop(first);
        let st = checkpoint::load_state(&b.join("last.ckpt")).unwrap();
        let mut resumed = Trainer::from_state(st).unwrap();
        resumed
            .run(
                &b,
                RunOptions {
                    clock: None,
                    on_update: None,
                    stop_after: None,
                },
            )
            .unwrap();
        assert_eq!(resumed.updates, 4);
        assert_eq!(resumed.state(), whole.state());
        for f in ["curve.csv", "last.ckpt", "policy.ckpt", "config.toml"] {
            assert_eq!(
                std::fs::read(a.join(f)).unwrap(),
                std::fs::read(b.join(f)).unwrap(),
                "{f} differs"
            );
        }
        let _ = std::fs::remove_dir_all(&a);
        let _ = std::fs::remove_dir_all(&b);
    }

    #[test]
    fn same_seed_same_curve_other_seed_other_curve() {
        let csv = |seed: u64, name: &str| {
            let out = dir(name);
            run(tiny("paper-3", seed, 2), &out, None);
            let s = std::fs::read_to_string(out.join("curve.csv")).unwrap();
            let _ = std::fs::remove_dir_all(&out);
            s
        };
        let a = csv(1, "c1a");
        assert_eq!(a, csv(1, "c1b"));
        assert_ne!(a, csv(2, "c2"));
        assert!(a.starts_with(CURVE_HEADER));
        assert_eq!(a.lines().count(), 3);
        // The evaluation column is filled at update 2 (eval_every = 2 and the last update).
        let last = a.lines().last().unwrap();
        assert!(!last.split(',').nth(12).unwrap().is_empty(), "{last}");
    }

    #[test]
    fn schedules_anneal_linearly() {
        assert_eq!(scheduled(1.0, Schedule::Constant, 0.1, 0.7), 1.0);
        assert!((scheduled(1.0, Schedule::Linear, 0.1, 0.0) - 1.0).abs() < 1e-7);
        assert!((scheduled(1.0, Schedule::Linear, 0.1, 0.5) - 0.55).abs() < 1e-6);
        assert!((scheduled(1.0, Schedule::Linear, 0.1, 1.0) - 0.1).abs() < 1e-6);
    }

    #[test]
    fn trained_checkpoint_is_evaluable_through_policies_resolve() {
        let out = dir("eval");
        run(tiny("paper-1", 0, 1), &out, None);
        let p = out.join("policy.ckpt");
        let make = crate::policies::resolve(p.to_str().unwrap()).unwrap();
        let s = crate::eval::summarize(
            &Scenario::by_name("paper-1").unwrap(),
            &crate::reward::RewardConfig::default(),
            &*make,
            2,
            0,
            false,
        )
        .unwrap();
        assert_eq!(s.episodes, 2);
        // A corrupt file is a clear error, not a panic.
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
