//! Training checkpoints: a small versioned, checksummed binary format of our own.
//!
//! The part every consumer needs is [`PolicySnapshot`]: what the exported model and
//! evaluation use ([`load_policy`]). The trainer also saves its whole state
//! ([`TrainState`]: networks, Adam moments, every random generator's position, the
//! environments' current episodes, counters, the curve) so that `--resume` continues an
//! interrupted run bit for bit. The baselines (A2C, TRPO, TD3) save theirs in the same frame
//! under their own kind (3, [`KIND_BASELINE_STATE`]; layout in [`crate::baselines::state`]),
//! written and read with the same `Enc` / `Dec` helpers.
//!
//! # Format (all integers little-endian)
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 8 | magic `UAVPPOCK` |
//! | 8 | 4 | format version, `1` |
//! | 12 | 4 | kind: `1` policy only (policy.ckpt), `2` PPO training state (PPO's last.ckpt), `3` baseline training state (an A2C / TRPO / TD3 last.ckpt) |
//! | 16 | 8 | payload length in bytes |
//! | 24 | 4 | CRC-32 (IEEE) of the payload |
//! | 28 | .. | payload |
//!
//! Payload, kind 1 and the start of kinds 2 and 3: encoder version (u16), the actor (an MLP: u32
//! layer count, then per layer u32 inputs, u32 outputs, `inputs * outputs` f32 weights
//! row-major `[out][in]`, `outputs` f32 biases), the log-std (u32 count, f32s). Kind 2 goes on
//! with the run spec (scenario string, seed, step budget, the config as TOML), the critic,
//! the Adam state, the generators, the slots, counters, the window, the best evaluation and
//! the curve rows (see `encode_state`). Strings are u32 length + UTF-8.
//!
//! Reading checks, in order: length of the header, magic, version, kind, payload length
//! against the file length (truncation), CRC, then every count against the bytes left
//! before anything is allocated, then shapes (consecutive layer widths, log-std length, the
//! 50-in/4-out policy) and finiteness. Any failure is a [`CheckpointError`], never a panic.
use crate::nn::{Adam, Dense, Mlp};
use crate::ppo::policy::ActorCritic;
use crate::ppo::rollout::{RngState, SlotState};
use crate::ppo::train::{Best, CurveRow, RunSpec};
use crate::ppo::TrainConfig;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use std::path::Path;

/// The deployable part of a checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicySnapshot {
    /// Observation encoder version the policy was trained against.
    pub encoder_version: u16,
    /// Actor network: observation in, mean action (pre-clip) out.
    pub actor: Mlp,
    /// State-independent log standard deviation per action component.
    pub log_std: Vec<f32>,
}

/// Magic bytes at the start of every checkpoint.
pub const MAGIC: &[u8; 8] = b"UAVPPOCK";
/// Format version written and read.
pub const FORMAT_VERSION: u32 = 1;
/// Kind tag: policy only.
pub const KIND_POLICY: u32 = 1;
/// Kind tag: full training state.
pub const KIND_STATE: u32 = 2;
/// Kind tag: a baseline's (A2C, TRPO, TD3) full training state: the policy, then the
/// algorithm's name, then its state ([`crate::baselines::state`]).
pub const KIND_BASELINE_STATE: u32 = 3;
const HEADER: usize = 28;

/// Why a checkpoint could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read.
    #[error("checkpoint {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Shorter than the header, or than the payload length it declares.
    #[error("checkpoint {path}: truncated ({found} bytes, expected {expected})")]
    Truncated {
        /// The file.
        path: String,
        /// Bytes needed.
        expected: u64,
        /// Bytes present.
        found: u64,
    },
    /// Does not start with the magic bytes.
    #[error("checkpoint {path}: not a checkpoint (bad magic bytes)")]
    BadMagic {
        /// The file.
        path: String,
    },
    /// A format version this build does not read.
    #[error("checkpoint {path}: format version {found}, this build reads {FORMAT_VERSION}")]
    Version {
        /// The file.
        path: String,
        /// The version in the file.
        found: u32,
    },
    /// A kind this reader does not take (e.g. a policy-only file given to `--resume`).
    #[error("checkpoint {path}: {why}")]
    Kind {
        /// The file.
        path: String,
        /// What was expected.
        why: String,
    },
    /// The payload checksum does not match: the file is corrupt.
    #[error("checkpoint {path}: corrupt (CRC {found:08x}, header says {stored:08x})")]
    Crc {
        /// The file.
        path: String,
        /// Stored CRC.
        stored: u32,
        /// Computed CRC.
        found: u32,
    },
    /// The payload does not decode to a valid policy or state.
    #[error("checkpoint {path}: malformed: {what}")]
    Malformed {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
}

/// The whole training state saved in last.ckpt.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainState {
    /// What the run was asked to do.
    pub spec: RunSpec,
    /// Networks.
    pub ac: ActorCritic,
    /// Optimiser state.
    pub adam: Adam,
    /// The learner's generator (stream 0).
    pub rng: RngState,
    /// The environment slots.
    pub slots: Vec<SlotState>,
    /// Updates done.
    pub updates: u64,
    /// Steps done.
    pub steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// The curve's moving window: (return, success).
    pub window: Vec<(f32, bool)>,
    /// Best evaluation so far.
    pub best: Option<Best>,
    /// Curve rows so far.
    pub curve: Vec<CurveRow>,
}

// ---------------------------------------------------------------- writing

/// The payload writer: little-endian scalars, `u32`-counted vectors and strings, MLPs,
/// generators, Adam states and slots, in the layout the readers of [`Dec`] take back.
#[derive(Default)]
pub(crate) struct Enc(pub(crate) Vec<u8>);

impl Enc {
    pub(crate) fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u128(&mut self, v: u128) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn len(&mut self, n: usize) {
        self.u32(n as u32);
    }
    pub(crate) fn f32s(&mut self, v: &[f32]) {
        self.len(v.len());
        v.iter().for_each(|&x| self.f32(x));
    }
    pub(crate) fn str(&mut self, s: &str) {
        self.len(s.len());
        self.0.extend_from_slice(s.as_bytes());
    }
    pub(crate) fn mlp(&mut self, m: &Mlp) {
        self.len(m.layers.len());
        for l in &m.layers {
            self.u32(l.inputs as u32);
            self.u32(l.outputs as u32);
            l.weights.iter().for_each(|&x| self.f32(x));
            l.bias.iter().for_each(|&x| self.f32(x));
        }
    }
    pub(crate) fn rng(&mut self, r: &RngState) {
        self.0.extend_from_slice(&r.seed);
        self.u64(r.stream);
        self.u128(r.word_pos);
    }
    pub(crate) fn adam(&mut self, a: &Adam) {
        self.f32(a.beta1);
        self.f32(a.beta2);
        self.f32(a.eps);
        self.u64(a.t);
        self.len(a.m.len());
        for (m, v) in a.m.iter().zip(&a.v) {
            self.f32s(m);
            self.f32s(v);
        }
    }
    pub(crate) fn slot(&mut self, sl: &SlotState) {
        self.rng(&sl.rng);
        self.u32(sl.scenario);
        self.u64(sl.episode_seed);
        self.len(sl.actions.len());
        for a in &sl.actions {
            a.iter().for_each(|&x| self.f32(x));
        }
    }
    /// A curve window of (return, success).
    pub(crate) fn window(&mut self, w: &[(f32, bool)]) {
        self.len(w.len());
        for &(r, ok) in w {
            self.f32(r);
            self.u8(ok as u8);
        }
    }
}

/// The header (magic, version, kind, length, CRC-32) and `payload`.
pub(crate) fn frame(kind: u32, payload: Vec<u8>) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

pub(crate) fn enc_policy(e: &mut Enc, p: &PolicySnapshot) {
    e.u16(p.encoder_version);
    e.mlp(&p.actor);
    e.f32s(&p.log_std);
}

/// A policy-only checkpoint (policy.ckpt).
pub fn encode_policy(p: &PolicySnapshot) -> Vec<u8> {
    let mut e = Enc::default();
    enc_policy(&mut e, p);
    frame(KIND_POLICY, e.0)
}

/// A full training-state checkpoint (last.ckpt).
pub fn encode_state(s: &TrainState) -> Vec<u8> {
    let mut e = Enc::default();
    enc_policy(
        &mut e,
        &PolicySnapshot {
            encoder_version: runtime::observation::ENCODER_VERSION,
            actor: s.ac.actor.clone(),
            log_std: s.ac.log_std.clone(),
        },
    );
    e.str(&s.spec.scenario);
    e.u64(s.spec.seed);
    e.u64(s.spec.total_steps);
    e.str(&s.spec.config.to_toml());
    e.mlp(&s.ac.critic);
    e.adam(&s.adam);
    e.rng(&s.rng);
    e.len(s.slots.len());
    s.slots.iter().for_each(|sl| e.slot(sl));
    e.u64(s.updates);
    e.u64(s.steps);
    e.u64(s.episodes);
    e.window(&s.window);
    match s.best {
        None => e.u8(0),
        Some(b) => {
            e.u8(1);
            e.f64(b.mcr);
            e.f64(b.mean_return);
            e.u64(b.update);
        }
    }
    e.len(s.curve.len());
    for r in &s.curve {
        e.u64(r.update);
        e.u64(r.steps);
        e.u64(r.episodes);
        for v in [
            r.mean_return,
            r.mcr_window,
            r.policy_loss,
            r.value_loss,
            r.entropy,
            r.approx_kl,
            r.clip_frac,
            r.lr,
            r.clip,
        ] {
            e.f32(v);
        }
        match r.eval_mcr {
            None => e.u8(0),
            Some(m) => {
                e.u8(1);
                e.f32(m);
            }
        }
        e.f32(r.steps_per_s);
    }
    frame(KIND_STATE, e.0)
}

// ---------------------------------------------------------------- reading

/// The payload reader: every read is checked against the bytes left; errors are plain
/// messages, wrapped into [`CheckpointError::Malformed`] by the caller.
pub(crate) struct Dec<'a> {
    b: &'a [u8],
    at: usize,
}

pub(crate) type R<T> = Result<T, String>;

impl<'a> Dec<'a> {
    /// A reader at the start of `payload`.
    pub(crate) fn new(payload: &'a [u8]) -> Dec<'a> {
        Dec { b: payload, at: 0 }
    }
    /// Fails unless every byte has been read.
    pub(crate) fn end(&self) -> R<()> {
        if self.at != self.b.len() {
            return Err(format!("{} bytes left over", self.b.len() - self.at));
        }
        Ok(())
    }
    pub(crate) fn take(&mut self, n: usize, what: &str) -> R<&'a [u8]> {
        if self.b.len() - self.at < n {
            return Err(format!("payload ends inside {what}"));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    pub(crate) fn arr<const N: usize>(&mut self, what: &str) -> R<[u8; N]> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, what)?);
        Ok(a)
    }
    pub(crate) fn u8(&mut self, what: &str) -> R<u8> {
        Ok(self.arr::<1>(what)?[0])
    }
    pub(crate) fn flag(&mut self, what: &str) -> R<bool> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(format!("{what}: flag byte {v}, expected 0 or 1")),
        }
    }
    pub(crate) fn u16(&mut self, what: &str) -> R<u16> {
        Ok(u16::from_le_bytes(self.arr(what)?))
    }
    pub(crate) fn u32(&mut self, what: &str) -> R<u32> {
        Ok(u32::from_le_bytes(self.arr(what)?))
    }
    pub(crate) fn u64(&mut self, what: &str) -> R<u64> {
        Ok(u64::from_le_bytes(self.arr(what)?))
    }
    pub(crate) fn u128(&mut self, what: &str) -> R<u128> {
        Ok(u128::from_le_bytes(self.arr(what)?))
    }
    pub(crate) fn f32(&mut self, what: &str) -> R<f32> {
        Ok(f32::from_le_bytes(self.arr(what)?))
    }
    pub(crate) fn finite(&mut self, what: &str) -> R<f32> {
        let v = self.f32(what)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("{what}: non-finite value"))
        }
    }
    pub(crate) fn f64(&mut self, what: &str) -> R<f64> {
        Ok(f64::from_le_bytes(self.arr(what)?))
    }
    /// A count of items of `item_bytes` each, checked against the bytes left.
    pub(crate) fn count(&mut self, item_bytes: usize, what: &str) -> R<usize> {
        let n = self.u32(what)? as usize;
        if n.saturating_mul(item_bytes.max(1)) > self.b.len() - self.at {
            return Err(format!("{what}: count {n} exceeds the payload"));
        }
        Ok(n)
    }
    pub(crate) fn f32s(&mut self, n: usize, what: &str) -> R<Vec<f32>> {
        if n.saturating_mul(4) > self.b.len() - self.at {
            return Err(format!("{what}: {n} values exceed the payload"));
        }
        (0..n).map(|_| self.finite(what)).collect()
    }
    pub(crate) fn vec_f32(&mut self, what: &str) -> R<Vec<f32>> {
        let n = self.count(4, what)?;
        self.f32s(n, what)
    }
    pub(crate) fn str(&mut self, what: &str) -> R<String> {
        let n = self.count(1, what)?;
        let s = self.take(n, what)?;
        String::from_utf8(s.to_vec()).map_err(|_| format!("{what}: not UTF-8"))
    }
    pub(crate) fn mlp(&mut self, what: &str) -> R<Mlp> {
        let n = self.count(8, what)?;
        if n == 0 || n > 16 {
            return Err(format!("{what}: {n} layers, expected 1..=16"));
        }
        let mut layers: Vec<Dense> = Vec::with_capacity(n);
        for k in 0..n {
            let i = self.u32(what)? as usize;
            let o = self.u32(what)? as usize;
            if i == 0 || o == 0 || i > 65_536 || o > 65_536 {
                return Err(format!("{what}: layer {k} is {i} -> {o}"));
            }
            if let Some(prev) = layers.last() {
                if prev.outputs != i {
                    return Err(format!(
                        "{what}: layer {k} takes {i} inputs, layer {} gives {}",
                        k - 1,
                        prev.outputs
                    ));
                }
            }
            let weights = self.f32s(i * o, what)?;
            let bias = self.f32s(o, what)?;
            layers.push(Dense {
                inputs: i,
                outputs: o,
                weights,
                bias,
            });
        }
        Ok(Mlp { layers })
    }
    pub(crate) fn rng(&mut self, what: &str) -> R<RngState> {
        Ok(RngState {
            seed: self.arr(what)?,
            stream: self.u64(what)?,
            word_pos: self.u128(what)?,
        })
    }
    pub(crate) fn adam(&mut self, what: &str) -> R<Adam> {
        let beta1 = self.finite(what)?;
        let beta2 = self.finite(what)?;
        let eps = self.finite(what)?;
        let t = self.u64(what)?;
        let k = self.count(8, what)?;
        let (mut m, mut v) = (Vec::with_capacity(k), Vec::with_capacity(k));
        for _ in 0..k {
            let a = self.vec_f32(what)?;
            let b = self.vec_f32(what)?;
            if a.len() != b.len() {
                return Err(format!("{what}: moments differ in length"));
            }
            m.push(a);
            v.push(b);
        }
        Ok(Adam {
            beta1,
            beta2,
            eps,
            t,
            m,
            v,
        })
    }
    /// A slot count, checked against the bytes left.
    pub(crate) fn slot_count(&mut self) -> R<usize> {
        self.count(32 + 8 + 16 + 4 + 8 + 4, "slots")
    }
    pub(crate) fn slot(&mut self) -> R<SlotState> {
        let rng = self.rng("slot rng")?;
        let scenario = self.u32("slot")?;
        let episode_seed = self.u64("slot")?;
        let na = self.count(16, "slot actions")?;
        if na > runtime::mission::MAX_STEPS as usize {
            return Err(format!("slot has {na} actions in one episode"));
        }
        let mut actions = Vec::with_capacity(na);
        for _ in 0..na {
            let mut a = [0.0; ACTION_DIM];
            for x in &mut a {
                *x = self.finite("slot action")?;
            }
            actions.push(a);
        }
        Ok(SlotState {
            rng,
            scenario,
            episode_seed,
            actions,
        })
    }
    pub(crate) fn window(&mut self) -> R<Vec<(f32, bool)>> {
        let nw = self.count(5, "window")?;
        let mut window = Vec::with_capacity(nw);
        for _ in 0..nw {
            window.push((self.f32("window")?, self.flag("window")?));
        }
        Ok(window)
    }
}

/// Checks the header and CRC of a checkpoint of any known kind: its kind and payload.
pub(crate) fn unframe<'a>(path: &str, bytes: &'a [u8]) -> Result<(u32, &'a [u8]), CheckpointError> {
    if bytes.len() < HEADER {
        if bytes.len() >= 8 && &bytes[..8] != MAGIC {
            return Err(CheckpointError::BadMagic { path: path.into() });
        }
        return Err(CheckpointError::Truncated {
            path: path.into(),
            expected: HEADER as u64,
            found: bytes.len() as u64,
        });
    }
    if &bytes[..8] != MAGIC {
        return Err(CheckpointError::BadMagic { path: path.into() });
    }
    let u32_at =
        |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let version = u32_at(8);
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path: path.into(),
            found: version,
        });
    }
    let kind = u32_at(12);
    if ![KIND_POLICY, KIND_STATE, KIND_BASELINE_STATE].contains(&kind) {
        return Err(CheckpointError::Kind {
            path: path.into(),
            why: format!("unknown kind {kind}"),
        });
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[16..24]);
    let len = u64::from_le_bytes(len8);
    let have = (bytes.len() - HEADER) as u64;
    if len != have {
        return Err(CheckpointError::Truncated {
            path: path.into(),
            expected: HEADER as u64 + len,
            found: bytes.len() as u64,
        });
    }
    let payload = &bytes[HEADER..];
    let stored = u32_at(24);
    let found = crc32fast::hash(payload);
    if stored != found {
        return Err(CheckpointError::Crc {
            path: path.into(),
            stored,
            found,
        });
    }
    Ok((kind, payload))
}

pub(crate) fn dec_policy(d: &mut Dec) -> R<PolicySnapshot> {
    let encoder_version = d.u16("encoder version")?;
    let actor = d.mlp("actor")?;
    let log_std = d.vec_f32("log_std")?;
    if actor.inputs() != OBS_DIM || actor.outputs() != ACTION_DIM {
        return Err(format!(
            "actor is {} -> {}, expected {OBS_DIM} -> {ACTION_DIM}",
            actor.inputs(),
            actor.outputs()
        ));
    }
    if log_std.len() != ACTION_DIM {
        return Err(format!(
            "{} log-std values, expected {ACTION_DIM}",
            log_std.len()
        ));
    }
    Ok(PolicySnapshot {
        encoder_version,
        actor,
        log_std,
    })
}

pub(crate) fn malformed(path: &str) -> impl Fn(String) -> CheckpointError + '_ {
    move |what| CheckpointError::Malformed {
        path: path.into(),
        what,
    }
}

/// Decodes the policy of a checkpoint of either kind; `path` only names it in errors.
pub fn decode_policy(path: &str, bytes: &[u8]) -> Result<PolicySnapshot, CheckpointError> {
    let (_, payload) = unframe(path, bytes)?;
    dec_policy(&mut Dec::new(payload)).map_err(malformed(path))
}

/// Which learner's training state a checkpoint holds: `ppo` (kind 2), the algorithm a
/// baseline state names (kind 3), or `None` for a policy-only checkpoint.
pub fn state_algo(path: &str, bytes: &[u8]) -> Result<Option<String>, CheckpointError> {
    let (kind, payload) = unframe(path, bytes)?;
    match kind {
        KIND_STATE => Ok(Some("ppo".into())),
        KIND_BASELINE_STATE => {
            let mut d = Dec::new(payload);
            dec_policy(&mut d)
                .and_then(|_| d.str("algorithm"))
                .map(Some)
                .map_err(malformed(path))
        }
        _ => Ok(None),
    }
}

fn dec_state(d: &mut Dec) -> R<TrainState> {
    let p = dec_policy(d)?;
    let scenario = d.str("scenario")?;
    let seed = d.u64("seed")?;
    let total_steps = d.u64("steps")?;
    let toml = d.str("config")?;
    let config = TrainConfig::from_toml_str(&toml).map_err(|e| e.to_string())?;
    let critic = d.mlp("critic")?;
    if critic.inputs() != OBS_DIM || critic.outputs() != 1 {
        return Err(format!(
            "critic is {} -> {}, expected {OBS_DIM} -> 1",
            critic.inputs(),
            critic.outputs()
        ));
    }
    let adam = d.adam("adam")?;
    let rng = d.rng("rng")?;
    let ns = d.slot_count()?;
    let slots = (0..ns).map(|_| d.slot()).collect::<R<Vec<_>>>()?;
    let updates = d.u64("counters")?;
    let steps = d.u64("counters")?;
    let episodes = d.u64("counters")?;
    let window = d.window()?;
    let best = if d.flag("best")? {
        Some(Best {
            mcr: d.f64("best")?,
            mean_return: d.f64("best")?,
            update: d.u64("best")?,
        })
    } else {
        None
    };
    let nc = d.count(24 + 36 + 1 + 4, "curve")?;
    let mut curve = Vec::with_capacity(nc);
    for _ in 0..nc {
        let update = d.u64("curve")?;
        let steps = d.u64("curve")?;
        let episodes = d.u64("curve")?;
        let mut f = [0.0f32; 9];
        for x in &mut f {
            *x = d.f32("curve")?;
        }
        let eval_mcr = if d.flag("curve")? {
            Some(d.f32("curve")?)
        } else {
            None
        };
        let steps_per_s = d.f32("curve")?;
        curve.push(CurveRow {
            update,
            steps,
            episodes,
            mean_return: f[0],
            mcr_window: f[1],
            policy_loss: f[2],
            value_loss: f[3],
            entropy: f[4],
            approx_kl: f[5],
            clip_frac: f[6],
            lr: f[7],
            clip: f[8],
            eval_mcr,
            steps_per_s,
        });
    }
    d.end()?;
    Ok(TrainState {
        spec: RunSpec {
            scenario,
            seed,
            total_steps,
            config,
        },
        ac: ActorCritic {
            actor: p.actor,
            critic,
            log_std: p.log_std,
        },
        adam,
        rng,
        slots,
        updates,
        steps,
        episodes,
        window,
        best,
        curve,
    })
}

/// Decodes a full training state; `path` only names it in errors.
pub fn decode_state(path: &str, bytes: &[u8]) -> Result<TrainState, CheckpointError> {
    let (kind, payload) = unframe(path, bytes)?;
    if kind == KIND_BASELINE_STATE {
        let algo = state_algo(path, bytes)?.unwrap_or_default();
        return Err(CheckpointError::Kind {
            path: path.into(),
            why: format!(
                "holds the training state of an --algo {algo} run, not --algo ppo: resume it with --algo {algo}"
            ),
        });
    }
    if kind != KIND_STATE {
        return Err(CheckpointError::Kind {
            path: path.into(),
            why: "a policy-only checkpoint has no training state to resume (use last.ckpt)".into(),
        });
    }
    dec_state(&mut Dec::new(payload)).map_err(malformed(path))
}

pub(crate) fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    std::fs::read(path).map_err(|source| CheckpointError::Read {
        path: path.display().to_string(),
        source,
    })
}

/// Loads the deployable policy of a checkpoint file (policy.ckpt or last.ckpt).
pub fn load_policy(path: &Path) -> Result<PolicySnapshot, CheckpointError> {
    decode_policy(&path.display().to_string(), &read(path)?)
}

/// Loads the full training state of a last.ckpt.
pub fn load_state(path: &Path) -> Result<TrainState, CheckpointError> {
    decode_state(&path.display().to_string(), &read(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn snapshot() -> PolicySnapshot {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let ac = ActorCritic::new(&[8, 4], &[8], -0.5, &mut rng);
        PolicySnapshot {
            encoder_version: 1,
            actor: ac.actor,
            log_std: ac.log_std,
        }
    }

    #[test]
    fn policy_round_trips_exactly() {
        let p = snapshot();
        let bytes = encode_policy(&p);
        assert_eq!(&bytes[..8], MAGIC);
        assert_eq!(decode_policy("x", &bytes).unwrap(), p);
    }

    #[test]
    fn every_truncation_and_every_single_byte_corruption_is_an_error() {
        let bytes = encode_policy(&snapshot());
        for n in 0..bytes.len() {
            let e = decode_policy("x", &bytes[..n]).unwrap_err();
            assert!(
                matches!(
                    e,
                    CheckpointError::Truncated { .. } | CheckpointError::BadMagic { .. }
                ),
                "{n}: {e}"
            );
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x5a;
            assert!(decode_policy("x", &b).is_err(), "flip at {i} accepted");
        }
        let mut long = bytes.clone();
        long.push(0);
        assert!(matches!(
            decode_policy("x", &long),
            Err(CheckpointError::Truncated { .. })
        ));
    }

    #[test]
    fn valid_crc_over_nonsense_is_malformed_not_a_panic() {
        // Random payloads with a correct header and CRC: the decoder must reject them.
        use rand::Rng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for len in [0usize, 1, 3, 7, 12, 50, 400, 5000] {
            for _ in 0..20 {
                let payload: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
                let b = frame(KIND_STATE, payload);
                assert!(decode_state("x", &b).is_err());
                assert!(decode_policy("x", &b).is_err());
            }
        }
        // Huge declared counts must not allocate: a layer count of u32::MAX.
        let mut e = Enc::default();
        e.u16(1);
        e.u32(u32::MAX);
        let err = decode_policy("x", &frame(KIND_POLICY, e.0)).unwrap_err();
        assert!(err.to_string().contains("exceeds"), "{err}");
    }

    #[test]
    fn wrong_magic_version_and_kind_have_clear_errors() {
        let mut b = encode_policy(&snapshot());
        let msg = decode_state("p.ckpt", &b).unwrap_err().to_string();
        assert!(msg.contains("last.ckpt"), "{msg}");
        b[8] = 9;
        assert!(decode_policy("p", &b)
            .unwrap_err()
            .to_string()
            .contains("version 9"));
        b[0] = b'X';
        assert!(matches!(
            decode_policy("p", &b),
            Err(CheckpointError::BadMagic { .. })
        ));
        let e = load_policy(Path::new("/nonexistent/policy.ckpt")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/policy.ckpt"));
    }
}
