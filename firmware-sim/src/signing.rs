//! MAVLink 2 signing on firmware-sim's links: the key file, and the vehicles' end of the
//! link on the `mavlink` crate's own signing (`SigningData`, feature
//! `mav2-message-signing`), so a signed run is an interop test of two independent
//! implementations: the mission computer signs and verifies with the `no_std` module of the
//! `mission-computer` crate ([`mission_computer::signing`]), the vehicles with the crate's.
//!
//! The crate signs (`SigningData::sign_message`, its clock the system's, `SystemTime`: real
//! time, the same on every run) and computes signatures; the acceptance rules are this
//! module's, the same as the mission computer's ([`mission_computer::signing`], the
//! constants shared): the crate's `verify_signature` raises its clock to any newer valid
//! timestamp and bounds the past only, so one replayed frame from a run that stamped ahead
//! pushed the vehicles' own stamps minutes ahead and locked out every keyed ground station
//! that spoke later. Here a frame is refused as stale when a new stream is more than a minute
//! behind the wall clock or any frame more than [`FUTURE_WINDOW`] ahead of it, and nothing
//! received moves the vehicles' clock. [`CrateSigning::acceptable`] asks the same questions
//! without recording anything, for a sender not yet paired (split mode).
//!
//! The streams are kept in an unbounded `HashMap`: the vehicles never refuse a stream as
//! [`Refusal::TableFull`] (only correctly signed, fresh frames open one, so nobody without
//! the key can grow it). Timestamps differ between two runs (the tlog of a signed run is
//! not byte-for-byte reproducible; its outcome is).

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, Message, SigningConfig, SigningData};
pub use mission_computer::signing::{
    KeyError, Refusal, SecretKey, SigningStats, FUTURE_WINDOW, IFLAG_SIGNED, NEW_STREAM_WINDOW,
};
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Largest key file read (64 hex digits and whitespace).
const MAX_KEY_FILE: u64 = 4096;

/// Why a key file was refused: names the file and what is wrong, never its content.
#[derive(Debug, thiserror::Error)]
pub enum KeyFileError {
    /// The file could not be read.
    #[error("signing key {}: {1}", .0.display())]
    Io(PathBuf, std::io::Error),
    /// Larger than any key file.
    #[error("signing key {}: larger than {MAX_KEY_FILE} bytes, not a key file", .0.display())]
    TooLarge(PathBuf),
    /// Not 64 hex digits.
    #[error("signing key {}: {1}", .0.display())]
    Format(PathBuf, KeyError),
}

/// Reads a key file: 64 hex characters (32 bytes), whitespace and newlines ignored.
pub fn load_key(path: &Path) -> Result<SecretKey, KeyFileError> {
    let mut text = ::world::files::read_capped(path, MAX_KEY_FILE).map_err(|e| match e {
        ::world::files::FileError::Read { source, .. } => {
            KeyFileError::Io(path.to_path_buf(), source)
        }
        ::world::files::FileError::TooLarge { .. } => KeyFileError::TooLarge(path.to_path_buf()),
    })?;
    let key = SecretKey::from_hex(&text).map_err(|e| KeyFileError::Format(path.to_path_buf(), e));
    // Do not leave the key's text lying around longer than needed.
    text.iter_mut().for_each(|b| *b = 0);
    key
}

/// Refused frames by kind, for the JSON reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Refusals {
    /// Unsigned frames.
    pub unsigned: u64,
    /// Signature did not match.
    pub bad_signature: u64,
    /// Timestamp not increasing on a known stream.
    pub replay: u64,
    /// New stream more than a minute behind the receiver's clock.
    pub stale: u64,
    /// New stream refused because the stream table was full.
    pub table_full: u64,
}

impl From<SigningStats> for Refusals {
    fn from(s: SigningStats) -> Refusals {
        Refusals {
            unsigned: s.unsigned,
            bad_signature: s.bad_signature,
            replay: s.replay,
            stale: s.stale,
            table_full: s.table_full,
        }
    }
}

impl Refusals {
    /// Every refused frame.
    pub fn total(&self) -> u64 {
        self.unsigned + self.bad_signature + self.replay + self.stale + self.table_full
    }
}

/// The vehicles' end of a signed link: the `mavlink` crate's `SigningData` signs, this
/// module's rules verify (see the module docs).
pub struct CrateSigning {
    data: SigningData,
    key: SecretKey,
    /// The newest timestamp of each (link id, system, component) stream accepted.
    streams: HashMap<(u8, u32, u8), u64>,
    stats: SigningStats,
}

impl std::fmt::Debug for CrateSigning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CrateSigning")
            .field("key", &self.key)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

fn raw(bytes: &[u8]) -> Option<MAVLinkV2MessageRaw> {
    match crate::link::raw_frame(bytes)? {
        mavlink::MAVLinkMessageRaw::V2(r) => Some(r),
        mavlink::MAVLinkMessageRaw::V1(_) => None,
    }
}

/// The Unix time now, µs (0 if the system clock is before 1970).
pub fn unix_now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// The wall clock in signing units (10 µs since 2015-01-01), as the crate stamps.
pub fn wall_timestamp() -> u64 {
    let epoch_us = mission_computer::signing::EPOCH_2015_UNIX_S * 1_000_000;
    unix_now_us().saturating_sub(epoch_us) / 10
}

impl CrateSigning {
    /// Signs with `key` as link `link_id`; refuses unsigned frames.
    pub fn new(key: SecretKey, link_id: u8) -> CrateSigning {
        let cfg = SigningConfig::new(*key.bytes(), link_id, true, false);
        CrateSigning {
            data: SigningData::from_config(cfg),
            key,
            streams: HashMap::new(),
            stats: SigningStats::default(),
        }
    }

    /// Refusals and acceptances so far.
    pub fn stats(&self) -> SigningStats {
        self.stats
    }

    /// The signed version of an unsigned frame (the flag set, the CRC recomputed, then the
    /// crate's `sign_message`); anything else is returned unchanged.
    pub fn sign(&self, frame: &[u8]) -> Vec<u8> {
        let Some(mut r) = raw(frame) else {
            return frame.to_vec();
        };
        if r.incompatibility_flags() & IFLAG_SIGNED != 0 {
            return frame.to_vec();
        }
        *r.incompatibility_flags_mut() |= IFLAG_SIGNED;
        let n = 10 + usize::from(r.payload_length());
        let crc = mission_computer::signing::crc16(
            &r.as_slice()[1..n],
            MavMessage::extra_crc(r.message_id()),
        );
        r.as_mut_slice()[n..n + 2].copy_from_slice(&crc.to_le_bytes());
        self.data.sign_message(&mut r);
        r.raw_bytes().to_vec()
    }

    /// Verifies a received frame at the wall clock, counting the result by kind, and on
    /// success records its stream's timestamp (the replay floor).
    pub fn verify(&mut self, frame: &[u8]) -> Result<(), Refusal> {
        let r = self.check(frame, wall_timestamp());
        if let Ok((stream, ts)) = r {
            self.streams.insert(stream, ts);
        }
        let r = r.map(|_| ());
        self.stats.count(r);
        r
    }

    /// Whether [`CrateSigning::verify`] would accept `frame` now, without recording or
    /// counting anything: for a sender that is not paired yet, whose stream must not set a
    /// replay floor (a replayer's frames before the real peer's would lock it out).
    pub fn acceptable(&self, frame: &[u8]) -> bool {
        self.check(frame, wall_timestamp()).is_ok()
    }

    /// The verdict on `frame` at local time `local` (signing units): its stream and
    /// timestamp if accepted.
    fn check(&self, frame: &[u8], local: u64) -> Result<((u8, u32, u8), u64), Refusal> {
        let r = raw(frame).ok_or(Refusal::Unsigned)?;
        if r.incompatibility_flags() & IFLAG_SIGNED == 0 {
            return Err(Refusal::Unsigned);
        }
        // The crate's own signature computation, compared without an early exit.
        let mut sig = [0u8; 6];
        r.calculate_signature(self.key.bytes(), &mut sig);
        let diff = sig
            .iter()
            .zip(r.signature_value())
            .fold(0u8, |d, (a, b)| d | (a ^ b));
        if diff != 0 {
            return Err(Refusal::BadSignature);
        }
        let stream = (r.signature_link_id(), r.system_id(), r.component_id());
        let ts = r.signature_timestamp();
        if let Some(&last) = self.streams.get(&stream) {
            if ts <= last {
                return Err(Refusal::Replay);
            }
        } else if ts.saturating_add(NEW_STREAM_WINDOW) < local {
            return Err(Refusal::Stale);
        }
        if ts > local.saturating_add(FUTURE_WINDOW) {
            return Err(Refusal::Stale);
        }
        Ok((stream, ts))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{encode, header, local_position};
    use mission_computer::signing::{Signing, SigningConfig as McSigning};

    const KEY: SecretKey = SecretKey::new([0x11; 32]);

    fn frame() -> Vec<u8> {
        encode(
            header(1, 1, 3),
            &local_position(7, [1.0, 2.0, -5000.0], [3.0, 4.0, 0.0]),
        )
    }

    fn now_unix_us() -> u64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_micros() as u64
    }

    #[test]
    fn the_crate_and_the_no_std_module_verify_each_other() {
        // Crate signs, mission computer verifies.
        let veh = CrateSigning::new(KEY, 2);
        let mut mc = Signing::new(McSigning {
            key: KEY,
            link_id: 1,
            unix_start_us: Some(now_unix_us()),
        });
        let a = veh.sign(&frame());
        let b = veh.sign(&frame());
        assert_eq!(a[2] & 1, 1);
        assert_eq!(mc.verify(&a, 0), Ok(()));
        assert_eq!(mc.verify(&b, 0), Ok(()));
        assert_eq!(mc.verify(&a, 0), Err(Refusal::Replay));
        // Mission computer signs, crate verifies (and decodes: the CRC is right).
        let mut veh = CrateSigning::new(KEY, 2);
        let mut buf = [0u8; 280];
        let f = frame();
        buf[..f.len()].copy_from_slice(&f);
        let n = mc.sign(&mut buf, 185, 10_000).unwrap();
        assert_eq!(veh.verify(&buf[..n]), Ok(()));
        assert_eq!(veh.verify(&buf[..n]), Err(Refusal::Replay));
        let d = crate::wire::decode_datagram(&buf[..n]);
        assert_eq!(d.frames.len(), 1);
        assert_eq!(veh.verify(&f), Err(Refusal::Unsigned));
        let forged = CrateSigning::new(SecretKey::new([0x12; 32]), 2).sign(&f);
        assert_eq!(veh.verify(&forged), Err(Refusal::BadSignature));
        let s = veh.stats();
        assert_eq!(
            (s.accepted, s.replay, s.unsigned, s.bad_signature),
            (1, 1, 1, 1)
        );
    }

    #[test]
    fn an_old_new_stream_is_stale_for_the_crate() {
        let mut old = Signing::new(McSigning {
            key: KEY,
            link_id: 1,
            unix_start_us: Some(now_unix_us() - 120_000_000),
        });
        let mut buf = [0u8; 280];
        let f = frame();
        buf[..f.len()].copy_from_slice(&f);
        let n = old.sign(&mut buf, 185, 0).unwrap();
        let mut veh = CrateSigning::new(KEY, 2);
        assert_eq!(veh.verify(&buf[..n]), Err(Refusal::Stale));
    }

    #[test]
    fn key_files_are_read_and_bad_ones_named_without_their_content() {
        let dir = std::env::temp_dir().join(format!("fs-signing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.key");
        std::fs::write(&good, format!("{}\n", "ab".repeat(32))).unwrap();
        assert_eq!(load_key(&good).unwrap(), SecretKey::new([0xAB; 32]));
        let short = dir.join("short.key");
        std::fs::write(&short, "abcdef0123").unwrap();
        let e = load_key(&short).unwrap_err().to_string();
        assert!(e.contains("short.key") && e.contains("64 hex"), "{e}");
        assert!(!e.contains("abcdef"), "{e}");
        let bad = dir.join("bad.key");
        std::fs::write(&bad, "zz".repeat(32)).unwrap();
        let e = load_key(&bad).unwrap_err().to_string();
        assert!(
            e.contains("bad.key") && e.contains("not a hex digit") && !e.contains("zz"),
            "{e}"
        );
        let e = load_key(&dir.join("missing.key")).unwrap_err().to_string();
        assert!(e.contains("missing.key") && !e.contains('\n'), "{e}");
        assert!(format!("{:?}", CrateSigning::new(KEY, 1)).contains("<redacted>"));
    }
}
