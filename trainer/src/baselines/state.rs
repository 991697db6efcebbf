//! A baseline run's training state: what the `last.ckpt` of an A2C, TRPO or TD3 run holds,
//! so that `trainer train --resume` continues it exactly (the PPO state's counterpart).
//!
//! # Layout
//!
//! Checkpoint kind 3 ([`KIND_BASELINE_STATE`]) in the frame of [`crate::checkpoint`] (magic,
//! version, kind, length, CRC-32), written with the same encoder; payload, little-endian:
//!
//! 1. the policy, as every checkpoint starts (encoder version, actor, log-std), so that
//!    `trainer eval --policy last.ckpt` and `trainer export` read it as before;
//! 2. the algorithm's name (`a2c`, `trpo`, `td3`): PPO and the other baselines refuse it;
//! 3. the run's spec: scenarios (string), seed, step budget (u64), the config as TOML;
//! 4. environment steps done, then the recorder: episodes finished, the next curve point,
//!    checkpoint and validation steps (u64 each), a complete flag (u8), the curve window
//!    (u32 count, f32 return + u8 success), the best validation (flag, f64 MCR, f64 return,
//!    u64 steps), the curve (u32 count, u64 steps, u64 episodes, f64 return, f64 success %);
//! 5. the environment slots as PPO saves them: generator, the current episode's scenario
//!    and seed, and the actions flown in it so far (replayed on restore);
//! 6. the algorithm's part:
//!    - A2C: critic, Adam (over actor, critic and log-std);
//!    - TRPO: critic, the critic's Adam, the learner generator;
//!    - TD3: target actor, the two critics, their targets, the actor's and both critics'
//!      Adam, the update counters, the learner generator, the steps since the last training
//!      round, and the replay buffer: only its filled rows, f32 ([`super::replay`]; 424
//!      bytes per transition, about 85 MB for the default 200,000).
//!
//! Reading checks the frame, then the algorithm and the arguments (before the bulk of the
//! state is decoded), then every shape against the saved config.

use super::a2c::A2c;
use super::common::{
    BaselineConfig, BaselineError, Best, CurvePoint, OnPolicyRun, Recorder, RecorderState,
    Resumable, Spec,
};
use super::gaussian::sizes;
use super::replay::Replay;
use super::rollout::Slot;
use super::td3::Td3;
use super::trpo::Trpo;
use super::{td3, Algo};
use crate::checkpoint::{
    dec_policy, enc_policy, frame, malformed, read, unframe, CheckpointError, Dec, Enc,
    PolicySnapshot, KIND_BASELINE_STATE, KIND_POLICY, KIND_STATE, R,
};
use crate::nn::{Adam, Mlp};
use crate::ppo::rollout::SlotState;
use crate::scenario::Scenario;
use std::path::Path;

/// The full state of a baseline run, as `last.ckpt`.
pub(crate) fn encode(rec: &Recorder, steps: u64, run: &dyn Resumable) -> Vec<u8> {
    let mut e = Enc::default();
    enc_policy(&mut e, &run.snapshot());
    let spec = rec.spec;
    e.str(spec.algo.name());
    e.str(&spec.scenarios);
    e.u64(spec.seed);
    e.u64(spec.steps);
    e.str(&spec.config.to_toml());
    e.u64(steps);
    let p = &rec.p;
    e.u64(p.episodes);
    e.u64(p.next_point);
    e.u64(p.next_ckpt);
    e.u64(p.next_eval);
    e.u8(p.complete as u8);
    e.window(&p.window.iter().copied().collect::<Vec<_>>());
    match p.best {
        None => e.u8(0),
        Some(b) => {
            e.u8(1);
            e.f64(b.mcr);
            e.f64(b.mean_return);
            e.u64(b.steps);
        }
    }
    e.len(p.curve.len());
    for c in &p.curve {
        e.u64(c.steps);
        e.u64(c.episodes);
        e.f64(c.mean_return);
        e.f64(c.success_pct);
    }
    e.len(run.slots().len());
    run.slots().iter().for_each(|s| e.slot(&s.state()));
    run.save(&mut e);
    frame(KIND_BASELINE_STATE, e.0)
}

/// A decoded baseline state.
pub(crate) struct Saved {
    /// The saved run's spec (its config included).
    pub(crate) spec: Spec,
    /// Environment steps done.
    pub(crate) steps: u64,
    /// Curve, window, best validation and schedule.
    pub(crate) rec: RecorderState,
    /// The environment slots.
    pub(crate) slots: Vec<SlotState>,
    /// The algorithm's part.
    pub(crate) learner: Learner,
}

/// The algorithm's part of a decoded state.
pub(crate) enum Learner {
    A2c(Box<A2c>),
    Trpo(Box<Trpo>),
    /// The learner, the replay buffer and the steps since the last training round.
    Td3(Box<(Td3, Replay, u64)>),
}

/// Reads `path` (a baseline `last.ckpt`) for a resume of `asked`: the algorithm, scenarios,
/// budget and seed must be the saved run's, and its config too when `check_config`.
pub(crate) fn load(path: &Path, asked: &Spec, check_config: bool) -> Result<Saved, BaselineError> {
    let shown = path.display().to_string();
    let bytes = read(path)?;
    let (kind, payload) = unframe(&shown, &bytes)?;
    let want = asked.algo.name();
    let kind_err = |why: String| CheckpointError::Kind {
        path: shown.clone(),
        why,
    };
    match kind {
        KIND_STATE => {
            return Err(kind_err(format!(
                "holds the training state of an --algo ppo run, not --algo {want}: resume it with --algo ppo"
            ))
            .into())
        }
        KIND_POLICY => {
            return Err(kind_err(
                "a policy-only checkpoint has no training state to resume (baseline runs before resume support wrote only the policy)".into(),
            )
            .into())
        }
        _ => {}
    }
    let mal = malformed(&shown);
    let mut d = Dec::new(payload);
    let policy = dec_policy(&mut d).map_err(&mal)?;
    let algo = d.str("algorithm").map_err(&mal)?;
    if algo != want {
        return Err(kind_err(format!(
            "holds the training state of an --algo {algo} run, not --algo {want}: resume it with --algo {algo}"
        ))
        .into());
    }
    let scenarios = d.str("scenarios").map_err(&mal)?;
    let seed = d.u64("seed").map_err(&mal)?;
    let steps = d.u64("steps").map_err(&mal)?;
    let toml = d.str("config").map_err(&mal)?;
    let config = BaselineConfig::from_toml_str(&toml).map_err(|e| mal(e.to_string()))?;
    if scenarios != asked.scenarios || seed != asked.seed || steps != asked.steps {
        return Err(BaselineError::Resume(format!(
            "{shown} was started with --algo {want} --scenario {scenarios} --steps {steps} --seed {seed}; give the same arguments"
        )));
    }
    if check_config && config != asked.config {
        return Err(BaselineError::Resume(format!(
            "the given config differs from the config saved in {shown}"
        )));
    }
    let spec = Spec {
        algo: asked.algo,
        scenarios,
        steps,
        seed,
        config,
    };
    let (done, rec, slots, learner) = decode_rest(&mut d, &spec, policy).map_err(&mal)?;
    Ok(Saved {
        spec,
        steps: done,
        rec,
        slots,
        learner,
    })
}

type Rest = (u64, RecorderState, Vec<SlotState>, Learner);

fn decode_rest(d: &mut Dec, spec: &Spec, policy: PolicySnapshot) -> R<Rest> {
    let steps = d.u64("steps done")?;
    let episodes = d.u64("recorder")?;
    let next_point = d.u64("recorder")?;
    let next_ckpt = d.u64("recorder")?;
    let next_eval = d.u64("recorder")?;
    let complete = d.flag("recorder")?;
    let window = d.window()?;
    if window.len() > spec.config.common.curve_window {
        return Err(format!(
            "curve window of {} episodes, the config keeps {}",
            window.len(),
            spec.config.common.curve_window
        ));
    }
    let best = if d.flag("best")? {
        Some(Best {
            mcr: d.f64("best")?,
            mean_return: d.f64("best")?,
            steps: d.u64("best")?,
        })
    } else {
        None
    };
    let nc = d.count(32, "curve")?;
    let mut curve = Vec::with_capacity(nc);
    for _ in 0..nc {
        curve.push(CurvePoint {
            steps: d.u64("curve")?,
            episodes: d.u64("curve")?,
            mean_return: d.f64("curve")?,
            success_pct: d.f64("curve")?,
        });
    }
    let ns = d.slot_count()?;
    let want = spec.config.num_envs(spec.algo);
    if ns != want {
        return Err(format!("{ns} environment slots, the config says {want}"));
    }
    let slots = (0..ns).map(|_| d.slot()).collect::<R<Vec<_>>>()?;
    let c = &spec.config;
    let learner = match spec.algo {
        Algo::A2c => Learner::A2c(Box::new(A2c::load(d, policy, &c.a2c)?)),
        Algo::Trpo => Learner::Trpo(Box::new(Trpo::load(d, policy, &c.trpo)?)),
        Algo::Td3 => Learner::Td3(Box::new(Td3::load(d, policy, &c.td3)?)),
    };
    d.end()?;
    let rec = RecorderState {
        window: window.into(),
        curve,
        episodes,
        best,
        next_point,
        next_ckpt,
        next_eval,
        complete,
    };
    Ok((steps, rec, slots, learner))
}

/// Rebuilds the run of a decoded state: the slots replay their current episodes.
pub(crate) fn into_run(
    spec: &Spec,
    scenarios: &[Scenario],
    slots: &[SlotState],
    learner: Learner,
) -> Result<Box<dyn Resumable>, BaselineError> {
    let c = &spec.config;
    let slots = slots
        .iter()
        .enumerate()
        .map(|(i, s)| {
            if s.scenario as usize >= scenarios.len() {
                return Err(BaselineError::Resume(format!(
                    "the saved slot {i} flies scenario {} of a set of {}",
                    s.scenario,
                    scenarios.len()
                )));
            }
            Ok(Slot::restore(
                scenarios,
                &c.common.mix_weights,
                &c.reward,
                s,
            )?)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(match learner {
        Learner::A2c(l) => Box::new(OnPolicyRun::new(&c.a2c, *l, slots)),
        Learner::Trpo(l) => Box::new(OnPolicyRun::new(&c.trpo, *l, slots)),
        Learner::Td3(b) => {
            let (l, replay, since_train) = *b;
            Box::new(td3::Td3Run::new(&c.td3, l, slots, replay, since_train))
        }
    })
}

/// Fails unless `m` has the widths `inputs, hidden.., outputs`.
pub(crate) fn check_net(
    what: &str,
    m: &Mlp,
    inputs: usize,
    hidden: &[usize],
    outputs: usize,
) -> R<()> {
    let mut got = vec![m.inputs()];
    got.extend(m.layers.iter().map(|l| l.outputs));
    let want = sizes(inputs, hidden, outputs);
    if got != want {
        return Err(format!(
            "{what} has widths {got:?}, the config says {want:?}"
        ));
    }
    Ok(())
}

/// Fails unless the optimiser state `a` is for parameter slices of lengths `lens`.
pub(crate) fn check_adam(what: &str, a: &Adam, lens: &[usize]) -> R<()> {
    if a.lens() != lens {
        return Err(format!(
            "{what}: optimiser state does not match its networks"
        ));
    }
    Ok(())
}
