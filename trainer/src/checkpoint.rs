//! Checkpoints: a versioned, checksummed frame around a postcard payload. The frame knows
//! only bytes; what a payload holds is its writer's serde type.
//!
//! Every consumer needs [`PolicySnapshot`], what evaluation and export use
//! ([`load_policy`]). A training state ([`encode_state`]) is any serde type whose *first
//! field* is the policy snapshot, so that [`decode_policy`] reads the policy of a
//! `last.ckpt` as well as of a `policy.ckpt` (postcard decodes in field order).
//!
//! # Frame (format version 2; integers little-endian)
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 8 | magic `UAVPPOCK` |
//! | 8 | 4 | format version, `2` |
//! | 12 | 4 | kind: `1` policy only (policy.ckpt), `2` training state (last.ckpt) |
//! | 16 | 8 | payload length in bytes |
//! | 24 | 4 | CRC-32 (IEEE) of the payload |
//! | 28 | .. | payload: [postcard](https://postcard.jamesmunns.com/) |
//!
//! A policy payload is `encoder_version` (varint u16), the actor (varint layer count, per
//! layer varint inputs, outputs, then a varint count and that many f32 weights row-major
//! `[out][in]`, and the biases likewise), the log-std (varint count, f32s).
//!
//! Reading checks, in order: the file's size against [`MAX_BYTES`], the header length,
//! magic, version, kind, payload length against the file length (truncation), CRC, the
//! payload's decoding (serde's bounded pre-allocation means a huge declared count cannot
//! allocate before the bytes run out) and that it is consumed exactly, then the policy's
//! shapes (consecutive widths, the input width of the snapshot's encoder version and 4
//! outputs, log-std length) and finiteness. Any
//! failure is a [`CheckpointError`] naming the file, never a panic.
//!
//! # Format version 1
//!
//! Written by the trainer before the one training framework: the same header, kinds 1
//! (policy), 2 (PPO state) and 3 (baseline state), and a hand-made little-endian payload
//! that starts with the policy (u16 encoder version, u32 layer count, per layer u32 inputs,
//! u32 outputs, f32 weights and biases; u32 count and f32 log-stds). Its policy still loads
//! (`models/ppo-mixture/policy.ckpt`, the shipped PPO default before the distilled one in
//! `models/default/`, was written so); its training states do not resume, with an error
//! that says so.
use crate::nn::{Dense, Mlp};
use runtime::action::ACTION_DIM;
use runtime::observation::input_dim;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The deployable part of a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicySnapshot {
    /// Observation encoder version the policy was trained against.
    pub encoder_version: u16,
    /// Actor network: observation in, mean action (pre-clip) out.
    pub actor: Mlp,
    /// State-independent log standard deviation per action component.
    pub log_std: Vec<f32>,
}

impl PolicySnapshot {
    /// The snapshot of `actor` and `log_std` against this build's encoder.
    pub fn new(actor: &Mlp, log_std: &[f32]) -> PolicySnapshot {
        PolicySnapshot {
            encoder_version: runtime::observation::ENCODER_VERSION,
            actor: actor.clone(),
            log_std: log_std.to_vec(),
        }
    }

    /// Shapes and finiteness, as a reader must check them.
    fn check(&self) -> Result<(), String> {
        let a = &self.actor;
        if a.layers.is_empty() || a.layers.len() > 16 {
            return Err(format!(
                "actor has {} layers, expected 1..=16",
                a.layers.len()
            ));
        }
        let mut inputs = a.inputs();
        for (k, l) in a.layers.iter().enumerate() {
            if l.inputs != inputs || l.inputs == 0 || l.outputs == 0 || l.outputs > 65_536 {
                return Err(format!(
                    "actor layer {k} is {} -> {} after a layer of {inputs} outputs",
                    l.inputs, l.outputs
                ));
            }
            if l.weights.len() != l.inputs * l.outputs || l.bias.len() != l.outputs {
                return Err(format!(
                    "actor layer {k}: {} weights and {} biases for {} -> {}",
                    l.weights.len(),
                    l.bias.len(),
                    l.inputs,
                    l.outputs
                ));
            }
            if !l.weights.iter().chain(&l.bias).all(|v| v.is_finite()) {
                return Err(format!("actor layer {k}: non-finite value"));
            }
            inputs = l.outputs;
        }
        let Some(obs) = input_dim(self.encoder_version) else {
            return Err(format!(
                "observation encoder version {} is not one this build reads (1 to {})",
                self.encoder_version,
                runtime::observation::ENCODER_VERSION
            ));
        };
        if a.inputs() != obs || a.outputs() != ACTION_DIM {
            return Err(format!(
                "actor is {} -> {}, expected {obs} -> {ACTION_DIM} (encoder version {})",
                a.inputs(),
                a.outputs(),
                self.encoder_version
            ));
        }
        if self.log_std.len() != ACTION_DIM || !self.log_std.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "{} log-std values (finite), expected {ACTION_DIM}",
                self.log_std.len()
            ));
        }
        Ok(())
    }
}

/// Magic bytes at the start of every checkpoint.
pub const MAGIC: &[u8; 8] = b"UAVPPOCK";
/// Format version written.
pub const FORMAT_VERSION: u32 = 2;
/// The format version of the trainer before this one, whose policies still load.
pub const LEGACY_VERSION: u32 = 1;
/// Kind tag: policy only.
pub const KIND_POLICY: u32 = 1;
/// Kind tag: full training state.
pub const KIND_STATE: u32 = 2;
/// The largest checkpoint read. A training state is dominated by its replay data: at
/// the 158-feature observations a TD3 transition is 322 f32 (1,288 bytes), so the
/// default 200k-transition buffer is 0.26 GB and the largest a config may ask for (10M)
/// 12.9 GB, plus up to about 6 GB of networks and optimiser moments at the widest
/// allowed layers; DAgger's largest ring (2^24 labelled observations) is 10.9 GB. 32 GiB
/// leaves headroom above every state a valid config can write; policy-only checkpoints
/// are at most a few hundred MB.
pub const MAX_BYTES: u64 = 32 << 30;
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
    /// Larger than [`MAX_BYTES`] (refused from its size, before reading).
    #[error("checkpoint {path}: larger than {MAX_BYTES} bytes, not a checkpoint")]
    TooLarge {
        /// The file.
        path: String,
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
    #[error("checkpoint {path}: not a checkpoint (bad magic bytes; a model blob is read with `trainer inspect`, a checkpoint starts with UAVPPOCK)")]
    BadMagic {
        /// The file.
        path: String,
    },
    /// A format version this build does not read.
    #[error("checkpoint {path}: format version {found}, this build reads {LEGACY_VERSION} and {FORMAT_VERSION}")]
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

fn frame(kind: u32, payload: Vec<u8>) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

fn postcard_bytes<T: Serialize>(value: &T) -> Vec<u8> {
    // Serialising plain data into a growable buffer cannot fail.
    postcard::to_allocvec(value).expect("postcard serialises plain data")
}

/// A policy-only checkpoint (policy.ckpt).
pub fn encode_policy(p: &PolicySnapshot) -> Vec<u8> {
    frame(KIND_POLICY, postcard_bytes(p))
}

/// A training-state checkpoint (last.ckpt) of `state`, whose first field must be its
/// [`PolicySnapshot`] (module docs).
pub fn encode_state<T: Serialize>(state: &T) -> Vec<u8> {
    frame(KIND_STATE, postcard_bytes(state))
}

/// A checked frame: version, kind and payload.
struct Framed<'a> {
    version: u32,
    kind: u32,
    payload: &'a [u8],
}

fn unframe<'a>(path: &str, bytes: &'a [u8]) -> Result<Framed<'a>, CheckpointError> {
    if bytes.len() >= 8 && &bytes[..8] != MAGIC {
        return Err(CheckpointError::BadMagic { path: path.into() });
    }
    if bytes.len() < HEADER {
        return Err(CheckpointError::Truncated {
            path: path.into(),
            expected: HEADER as u64,
            found: bytes.len() as u64,
        });
    }
    let u32_at =
        |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let version = u32_at(8);
    if version != FORMAT_VERSION && version != LEGACY_VERSION {
        return Err(CheckpointError::Version {
            path: path.into(),
            found: version,
        });
    }
    let kind = u32_at(12);
    let kinds: &[u32] = if version == LEGACY_VERSION {
        &[1, 2, 3]
    } else {
        &[KIND_POLICY, KIND_STATE]
    };
    if !kinds.contains(&kind) {
        return Err(CheckpointError::Kind {
            path: path.into(),
            why: format!("unknown kind {kind} for format version {version}"),
        });
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[16..24]);
    let len = u64::from_le_bytes(len8);
    let have = (bytes.len() - HEADER) as u64;
    if len != have {
        return Err(CheckpointError::Truncated {
            path: path.into(),
            expected: (HEADER as u64).saturating_add(len),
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
    Ok(Framed {
        version,
        kind,
        payload,
    })
}

fn malformed(path: &str, what: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::Malformed {
        path: path.into(),
        what: what.to_string(),
    }
}

/// Decodes the policy of a checkpoint of either kind and either format version; `path`
/// only names it in errors.
pub fn decode_policy(path: &str, bytes: &[u8]) -> Result<PolicySnapshot, CheckpointError> {
    let f = unframe(path, bytes)?;
    let p = if f.version == LEGACY_VERSION {
        legacy::policy(f.payload).map_err(|e| malformed(path, e))?
    } else {
        let (p, rest): (PolicySnapshot, _) =
            postcard::take_from_bytes(f.payload).map_err(|e| malformed(path, e))?;
        if f.kind == KIND_POLICY && !rest.is_empty() {
            return Err(malformed(path, format!("{} bytes left over", rest.len())));
        }
        p
    };
    p.check().map_err(|e| malformed(path, e))?;
    Ok(p)
}

/// Decodes a training state written by [`encode_state`]; `path` only names it in errors.
/// Its policy is checked as [`decode_policy`] checks it; everything else is the caller's to
/// check against its config.
pub fn decode_state<T: DeserializeOwned>(path: &str, bytes: &[u8]) -> Result<T, CheckpointError> {
    let f = unframe(path, bytes)?;
    if f.kind == KIND_POLICY {
        return Err(CheckpointError::Kind {
            path: path.into(),
            why: "a policy-only checkpoint has no training state to resume (use last.ckpt)".into(),
        });
    }
    if f.version == LEGACY_VERSION {
        return Err(CheckpointError::Kind {
            path: path.into(),
            why: "a training state of checkpoint format 1 (the trainer before the one training framework) does not resume in this build; its policy still loads for eval and export".into(),
        });
    }
    // The frame is checked once (its CRC covers the whole state, up to 0.85 GB for TD3);
    // the policy prefix is decoded from the same payload and checked as decode_policy does.
    let (policy, _): (PolicySnapshot, _) =
        postcard::take_from_bytes(f.payload).map_err(|e| malformed(path, e))?;
    policy.check().map_err(|e| malformed(path, e))?;
    // The policy decoded, so a failure here is the rest of the state: most likely a
    // last.ckpt of another trainer build, whose state had other fields.
    let (state, rest): (T, _) = postcard::take_from_bytes(f.payload).map_err(|e| {
        malformed(
            path,
            format!("its training state does not decode in this trainer build's layout (written by another build? its policy still loads for eval, export and run.init): {e}"),
        )
    })?;
    if !rest.is_empty() {
        return Err(malformed(path, format!("{} bytes left over", rest.len())));
    }
    Ok(state)
}

/// Reads a checkpoint file, refusing anything larger than [`MAX_BYTES`].
pub fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    read_at_most(path, MAX_BYTES)
}

fn read_at_most(path: &Path, cap: u64) -> Result<Vec<u8>, CheckpointError> {
    use world::files::{read_capped, FileError};
    read_capped(path, cap).map_err(|e| match e {
        FileError::TooLarge { .. } => CheckpointError::TooLarge {
            path: path.display().to_string(),
        },
        FileError::Read { source, .. } => CheckpointError::Read {
            path: path.display().to_string(),
            source,
        },
    })
}

/// Loads the deployable policy of a checkpoint file (policy.ckpt or last.ckpt).
pub fn load_policy(path: &Path) -> Result<PolicySnapshot, CheckpointError> {
    decode_policy(&path.display().to_string(), &read(path)?)
}

/// The policy prefix of a format-1 payload.
mod legacy {
    use super::{Dense, Mlp, PolicySnapshot};

    struct Reader<'a>(&'a [u8]);

    impl Reader<'_> {
        fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
            if self.0.len() < N {
                return Err(format!("payload ends inside {what}"));
            }
            let mut a = [0u8; N];
            a.copy_from_slice(&self.0[..N]);
            self.0 = &self.0[N..];
            Ok(a)
        }
        fn u32(&mut self, what: &str) -> Result<usize, String> {
            Ok(u32::from_le_bytes(self.take(what)?) as usize)
        }
        fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f32>, String> {
            if n.saturating_mul(4) > self.0.len() {
                return Err(format!("{what}: {n} values exceed the payload"));
            }
            (0..n)
                .map(|_| self.take::<4>(what).map(f32::from_le_bytes))
                .collect()
        }
    }

    pub(super) fn policy(payload: &[u8]) -> Result<PolicySnapshot, String> {
        let mut r = Reader(payload);
        let encoder_version = u16::from_le_bytes(r.take("encoder version")?);
        let n = r.u32("actor")?;
        if n == 0 || n > 16 {
            return Err(format!("actor: {n} layers, expected 1..=16"));
        }
        let mut layers = Vec::with_capacity(n);
        for k in 0..n {
            let (inputs, outputs) = (r.u32("actor")?, r.u32("actor")?);
            if inputs == 0 || outputs == 0 || inputs > 65_536 || outputs > 65_536 {
                return Err(format!("actor: layer {k} is {inputs} -> {outputs}"));
            }
            let weights = r.f32s(inputs * outputs, "actor")?;
            let bias = r.f32s(outputs, "actor")?;
            layers.push(Dense {
                inputs,
                outputs,
                weights,
                bias,
            });
        }
        let n = r.u32("log_std")?;
        let log_std = r.f32s(n, "log_std")?;
        Ok(PolicySnapshot {
            encoder_version,
            actor: Mlp { layers },
            log_std,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::gaussian::ActorCritic;
    use rand::{Rng, SeedableRng};

    fn snapshot() -> PolicySnapshot {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let ac = ActorCritic::new(&[8, 4], &[8], -0.5, &mut rng);
        PolicySnapshot::new(&ac.actor, &ac.log_std)
    }

    #[test]
    fn policy_round_trips_exactly() {
        let p = snapshot();
        let bytes = encode_policy(&p);
        assert_eq!(&bytes[..8], MAGIC);
        assert_eq!(&bytes[8..12], &2u32.to_le_bytes());
        assert_eq!(decode_policy("x", &bytes).unwrap(), p);
    }

    #[test]
    fn a_state_starts_with_its_policy() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct State {
            policy: PolicySnapshot,
            steps: u64,
            note: String,
        }
        let s = State {
            policy: snapshot(),
            steps: 77,
            note: "x".into(),
        };
        let b = encode_state(&s);
        assert_eq!(decode_policy("last.ckpt", &b).unwrap(), s.policy);
        assert_eq!(decode_state::<State>("last.ckpt", &b).unwrap(), s);
        let e = decode_state::<State>("p.ckpt", &encode_policy(&s.policy))
            .unwrap_err()
            .to_string();
        assert!(e.contains("use last.ckpt"), "{e}");
        // A state of another layout (a build whose state had other fields): the policy
        // still loads, the state is refused saying why.
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct Older {
            policy: PolicySnapshot,
            steps: u64,
        }
        let b = encode_state(&Older {
            policy: snapshot(),
            steps: 77,
        });
        assert_eq!(decode_policy("last.ckpt", &b).unwrap(), s.policy);
        let e = decode_state::<State>("last.ckpt", &b)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("checkpoint last.ckpt: malformed: its training state does not decode in this trainer build's layout"),
            "{e}"
        );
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
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for len in [0usize, 1, 3, 7, 12, 50, 400, 5000] {
            for _ in 0..20 {
                let payload: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
                let b = frame(KIND_STATE, payload.clone());
                assert!(decode_state::<(PolicySnapshot, u64)>("x", &b).is_err());
                assert!(decode_policy("x", &b).is_err());
            }
        }
        // A declared layer count of 2^32 - 1 must neither allocate nor panic.
        let mut p = vec![1u8];
        p.extend_from_slice(&[0xff, 0xff, 0xff, 0xff, 0x0f]);
        let err = decode_policy("x", &frame(KIND_POLICY, p)).unwrap_err();
        assert!(matches!(err, CheckpointError::Malformed { .. }), "{err}");
        // A well-formed but wrongly shaped or non-finite policy is refused by its checks.
        let mut bad = snapshot();
        bad.actor.layers[0].weights[3] = f32::NAN;
        let e = decode_policy("x", &encode_policy(&bad))
            .unwrap_err()
            .to_string();
        assert!(e.contains("non-finite"), "{e}");
        let mut bad = snapshot();
        bad.log_std.pop();
        assert!(decode_policy("x", &encode_policy(&bad)).is_err());
    }

    #[test]
    fn wrong_magic_version_and_kind_have_clear_errors() {
        let mut b = encode_policy(&snapshot());
        b[8] = 9;
        let e = decode_policy("p", &b).unwrap_err().to_string();
        assert!(e.contains("version 9, this build reads 1 and 2"), "{e}");
        b[0] = b'X';
        assert!(matches!(
            decode_policy("p", &b),
            Err(CheckpointError::BadMagic { .. })
        ));
        let e = load_policy(Path::new("/nonexistent/policy.ckpt")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/policy.ckpt"));
    }

    #[test]
    fn the_shipped_format_1_policy_still_loads_and_its_states_are_refused_clearly() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let path = root.join("models/ppo-mixture/policy.ckpt");
        let bytes = read(&path).unwrap();
        let p = decode_policy("policy.ckpt", &bytes).unwrap();
        // Trained against observation encoder 1: 50 inputs, the prefix of version 2's.
        assert_eq!((p.encoder_version, p.actor.inputs()), (1, 50));
        let widths: Vec<usize> = p.actor.layers.iter().map(|l| l.outputs).collect();
        assert_eq!(widths, [64, 32, 4]);
        // The same network, written in format 2, decodes to the same bits.
        assert_eq!(decode_policy("v2", &encode_policy(&p)).unwrap(), p);
        // A format-1 training state header: its policy loads, it does not resume.
        let mut state = bytes.clone();
        state[12..16].copy_from_slice(&2u32.to_le_bytes());
        assert_eq!(decode_policy("last.ckpt", &state).unwrap(), p);
        let e = decode_state::<(PolicySnapshot, u64)>("last.ckpt", &state)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("checkpoint format 1") && e.contains("still loads"),
            "{e}"
        );
    }

    #[test]
    fn endless_files_are_refused_without_reading_them_whole() {
        if Path::new("/dev/zero").exists() {
            // A device is refused before any read (world::files): not a checkpoint.
            let e = read_at_most(Path::new("/dev/zero"), 1 << 20).unwrap_err();
            assert!(matches!(e, CheckpointError::Read { .. }), "{e}");
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        // A regular file over the cap: refused from its size.
        let p = std::env::temp_dir().join(format!("ckpt-huge-{}", std::process::id()));
        std::fs::File::create(&p).unwrap().set_len(2 << 20).unwrap();
        let e = read_at_most(&p, 1 << 20).unwrap_err();
        assert!(matches!(e, CheckpointError::TooLarge { .. }), "{e}");
        std::fs::remove_file(&p).unwrap();
    }
}
