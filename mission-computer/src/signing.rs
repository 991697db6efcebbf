//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>), `no_std`,
//! no alloc, on the `sha2` crate.
//!
//! A signed frame has incompatibility flag 0x01 and 13 more bytes after its CRC: the link
//! id (1 byte), a 48-bit timestamp (6 bytes, little-endian, 10 µs units since
//! 2015-01-01 00:00 UTC) and the signature: the first 6 bytes of
//! SHA-256(secret key (32) ‖ header (10, from the marker) ‖ payload ‖ CRC (2) ‖ link id ‖
//! timestamp). The CRC covers the header, so the flag is set before it is computed.
//!
//! [`Signing`] is one end of a link: it signs what it sends and verifies what it receives.
//!
//! - **Sending** ([`Signing::sign`]): the timestamp is the local clock's, and strictly
//!   greater than the last one sent (two frames in the same 10 µs get last + 1).
//! - **Receiving** ([`Signing::verify`]), in this order: an unsigned frame is refused
//!   ([`Refusal::Unsigned`]); a signature that does not match is refused
//!   ([`Refusal::BadSignature`]); a frame of a known stream — the (link id, system,
//!   component) tuple — whose timestamp is not greater than that stream's last is a replay
//!   ([`Refusal::Replay`]); a frame whose timestamp is outside the window of the local
//!   clock is [`Refusal::Stale`]: a new stream more than one minute (6,000,000 units) behind
//!   it, as the spec says, or any frame more than [`FUTURE_WINDOW`] (10 s) ahead of it once
//!   this end has a clock (the spec bounds the past only; a timestamp from the future is a
//!   recording of a clock that ran ahead, and accepting it would raise the stream's replay
//!   floor past every genuine frame: a lockout by one replayed frame). A new stream is
//!   accepted only while the stream table ([`MAX_STREAMS`] entries, fixed) has room: a full
//!   table refuses new streams ([`Refusal::TableFull`]) and never evicts one, so a stream
//!   once accepted keeps its replay floor for the whole flight. Only frames with a valid
//!   signature can create a stream, so without the key nobody can fill the table.
//! - **Clock**: the caller passes `now_us` (µs since its own start, real time: a shell that
//!   flies faster than real time passes its wall clock here, not simulated time); the local
//!   timestamp is `base + now_us / 10`. On a host the base is the Unix time at start
//!   ([`SigningConfig::unix_start_us`]) and the clock is never moved by what is received:
//!   the spec's rule of raising the local clock to a newer received timestamp is the remedy
//!   for systems without a clock, and on one with a clock it let a single replayed frame
//!   from a run that stamped ahead push this end's stamps ahead too, so that every keyed
//!   peer which opened its stream later, at the true time, was refused as stale. On an MCU
//!   without a real-time clock the base is `None`: the clock starts at 2015-01-01 and adopts
//!   the newest valid timestamp of an autopilot's stream (component id
//!   [`CLOCK_COMPONENT`]: the vehicles it flies with; a ground station or any other sender
//!   never moves it), and it stamps what it sends with that newest timestamp (+1 per frame),
//!   not with its own elapsed time, so that a lock-step run, whose `now_us` is simulated,
//!   never stamps ahead of the peers' wall clock. Until the first adoption any new stream is
//!   within the window (nothing is behind 2015) and the future bound does not apply, so the
//!   first frames are accepted on their signature alone; a replay of frames recorded before
//!   a reboot is then not detected unless the image keeps its newest timestamp across the
//!   reset (the spec's remedy; see docs/spec.md section 9).
//!
//! The key never leaves [`SecretKey`]: its `Debug` prints `<redacted>`, and no error or
//! counter carries it.

use core::fmt;
use sha2::{Digest, Sha256};

/// Bytes of a secret key.
pub const KEY_LEN: usize = 32;
/// 2015-01-01 00:00:00 UTC in Unix seconds.
pub const EPOCH_2015_UNIX_S: u64 = 1_420_070_400;
/// The new-stream window: one minute in 10 µs units.
pub const NEW_STREAM_WINDOW: u64 = 6_000_000;
/// How far ahead of the local clock a timestamp may be, 10 µs units (10 s): two ends that
/// both stamp from a real clock agree within their clocks' skew, and a stamp further ahead
/// is a recording of a clock that ran ahead.
pub const FUTURE_WINDOW: u64 = 1_000_000;
/// The component id whose streams set a clockless end's clock: an autopilot's
/// (`MAV_COMP_ID_AUTOPILOT1`), the vehicles the mission computer flies with.
pub const CLOCK_COMPONENT: u8 = 1;
/// Streams a verifier keeps (link id, system, component): two vehicles and room for a
/// ground station and a few more components.
pub const MAX_STREAMS: usize = 8;
/// Incompatibility flag: signed.
pub const IFLAG_SIGNED: u8 = 0x01;
/// Bytes of the signature block (link id, timestamp, signature).
pub const SIGNATURE_LEN: usize = 13;
const HEADER_LEN: usize = 10;
/// MAVLink 2 start marker (as in `frame`, which signs through this module).
const STX: u8 = 0xFD;
const TS_MASK: u64 = (1 << 48) - 1;

/// A 32-byte MAVLink 2 signing key. `Debug` never shows it.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SecretKey([u8; KEY_LEN]);

impl fmt::Debug for SecretKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("SecretKey(<redacted>)")
    }
}

/// Why a key text was refused (never says what the text held).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyError {
    /// Not 64 hex digits (whitespace ignored): how many there were.
    Length(usize),
    /// A character that is neither a hex digit nor whitespace, at this byte offset.
    NotHex(usize),
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KeyError::Length(n) => write!(
                f,
                "expected 64 hex characters (32 bytes), found {n} non-whitespace characters"
            ),
            KeyError::NotHex(at) => write!(f, "character at byte {at} is not a hex digit"),
        }
    }
}

impl SecretKey {
    /// A key from its bytes.
    pub const fn new(bytes: [u8; KEY_LEN]) -> SecretKey {
        SecretKey(bytes)
    }

    /// A key from 64 hex digits (either case); whitespace anywhere (a trailing newline) is
    /// ignored.
    pub fn from_hex(text: &[u8]) -> Result<SecretKey, KeyError> {
        let mut key = [0u8; KEY_LEN];
        let mut n = 0usize;
        for (at, &c) in text.iter().enumerate() {
            if c.is_ascii_whitespace() {
                continue;
            }
            let v = match c {
                b'0'..=b'9' => c - b'0',
                b'a'..=b'f' => c - b'a' + 10,
                b'A'..=b'F' => c - b'A' + 10,
                _ => return Err(KeyError::NotHex(at)),
            };
            if let Some(b) = key.get_mut(n / 2) {
                *b = (*b << 4) | v;
            }
            n += 1;
        }
        if n != 2 * KEY_LEN {
            return Err(KeyError::Length(n));
        }
        Ok(SecretKey(key))
    }

    /// The key's bytes (for another signing implementation; never print them).
    pub fn bytes(&self) -> &[u8; KEY_LEN] {
        &self.0
    }
}

/// How one end of a link signs and verifies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SigningConfig {
    /// The shared secret.
    pub key: SecretKey,
    /// The link id this end puts in what it sends.
    pub link_id: u8,
    /// Unix time of `now_us == 0`, µs; `None` on a system without a real-time clock (the
    /// clock starts at 2015-01-01 and adopts the newest valid timestamp seen).
    pub unix_start_us: Option<u64>,
}

/// Why a received frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// Not signed (or too short to hold a signature).
    Unsigned,
    /// The signature does not match the frame and the key.
    BadSignature,
    /// A known stream's timestamp did not increase.
    Replay,
    /// A new stream more than one minute behind the local clock, or any frame more than
    /// [`FUTURE_WINDOW`] ahead of it (once this end has a clock).
    Stale,
    /// A new stream while the stream table is full.
    TableFull,
}

/// Frames refused, by kind, and frames accepted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SigningStats {
    /// Frames with a valid signature and timestamp.
    pub accepted: u64,
    /// Unsigned frames refused.
    pub unsigned: u64,
    /// Frames whose signature did not match.
    pub bad_signature: u64,
    /// Replayed frames (timestamp not increasing on a known stream).
    pub replay: u64,
    /// New streams more than one minute behind the local clock.
    pub stale: u64,
    /// New streams refused because the stream table was full.
    pub table_full: u64,
}

impl core::ops::AddAssign for SigningStats {
    /// Adds another end's (or another run's) counters, kind by kind.
    fn add_assign(&mut self, o: SigningStats) {
        self.accepted += o.accepted;
        self.unsigned += o.unsigned;
        self.bad_signature += o.bad_signature;
        self.replay += o.replay;
        self.stale += o.stale;
        self.table_full += o.table_full;
    }
}

impl SigningStats {
    /// Every refused frame.
    pub fn refused(&self) -> u64 {
        self.unsigned + self.bad_signature + self.replay + self.stale + self.table_full
    }

    /// Counts one verification's result under its kind.
    pub fn count(&mut self, r: Result<(), Refusal>) {
        let c = match r {
            Ok(()) => &mut self.accepted,
            Err(Refusal::Unsigned) => &mut self.unsigned,
            Err(Refusal::BadSignature) => &mut self.bad_signature,
            Err(Refusal::Replay) => &mut self.replay,
            Err(Refusal::Stale) => &mut self.stale,
            Err(Refusal::TableFull) => &mut self.table_full,
        };
        *c += 1;
    }
}

/// Why a frame could not be signed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignError {
    /// Not a complete unsigned MAVLink 2 frame, or no room for the signature.
    NotAnUnsignedFrame,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Stream {
    link_id: u8,
    system_id: u8,
    component_id: u8,
    last: u64,
}

/// One end of a signed link (see the module docs).
#[derive(Clone, Debug)]
pub struct Signing {
    cfg: SigningConfig,
    /// Local timestamp at `now_us == 0`.
    base: u64,
    last_sent: Option<u64>,
    /// Without a real-time clock: the newest timestamp adopted from an autopilot's stream,
    /// which stamps what is sent.
    heard: Option<u64>,
    streams: heapless::Vec<Stream, MAX_STREAMS>,
    stats: SigningStats,
}

/// The MAVLink checksum (CRC-16/MCRF4XX, reflected polynomial 0x8408) of `data` then
/// `extra`: the `mavlink` crate's `calculate_crc` without its per-call table setup (signing
/// changes a flag the CRC covers, so it computes one more per frame). The table is built at
/// compile time (512 bytes of flash).
pub fn crc16(data: &[u8], extra: u8) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in data.iter().chain(core::iter::once(&extra)) {
        crc = (crc >> 8) ^ CRC_TABLE[usize::from((crc as u8) ^ b)];
    }
    crc
}

const CRC_TABLE: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u16;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0x8408
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// The signature of a signed frame's bytes (everything before the 6 signature bytes).
fn signature(key: &SecretKey, signed_part: &[u8]) -> [u8; 6] {
    let mut h = Sha256::new();
    h.update(key.0);
    h.update(signed_part);
    let d = h.finalize();
    let mut s = [0u8; 6];
    s.copy_from_slice(&d[..6]);
    s
}

/// The frame's length from its header, if `b` starts with a MAVLink 2 marker and header.
fn frame_len(b: &[u8]) -> Option<usize> {
    if b.len() < HEADER_LEN || b[0] != STX {
        return None;
    }
    let sig = if b[2] & IFLAG_SIGNED != 0 {
        SIGNATURE_LEN
    } else {
        0
    };
    Some(HEADER_LEN + usize::from(b[1]) + 2 + sig)
}

/// Whether `frame` is a signed MAVLink 2 frame whose signature matches `key` (its CRC not
/// checked, no timestamp or stream rule applied, nothing recorded): the first question a
/// verifier asks, for a caller that must know before it lets the frame touch any state (a
/// stream not yet paired, an image whose key is unknown).
pub fn signature_matches(key: &SecretKey, frame: &[u8]) -> bool {
    let n = match frame_len(frame) {
        Some(n) if frame[2] & IFLAG_SIGNED != 0 && frame.len() >= n => n,
        _ => return false,
    };
    let sig_at = n - 6;
    let want = signature(key, &frame[..sig_at]);
    // Compare without an early exit.
    let diff = want
        .iter()
        .zip(&frame[sig_at..n])
        .fold(0u8, |d, (a, b)| d | (a ^ b));
    diff == 0
}

impl Signing {
    /// A link end with this configuration and an empty stream table.
    pub fn new(cfg: SigningConfig) -> Signing {
        let base = cfg
            .unix_start_us
            .map_or(0, |u| u.saturating_sub(EPOCH_2015_UNIX_S * 1_000_000) / 10);
        Signing {
            cfg,
            base,
            last_sent: None,
            heard: None,
            streams: heapless::Vec::new(),
            stats: SigningStats::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SigningConfig {
        &self.cfg
    }

    /// Counters so far.
    pub fn stats(&self) -> SigningStats {
        self.stats
    }

    /// The local clock at `now_us`, in 10 µs units since 2015-01-01 (48 bits).
    pub fn timestamp(&self, now_us: u64) -> u64 {
        self.base.saturating_add(now_us / 10) & TS_MASK
    }

    /// Signs the unsigned MAVLink 2 frame at the start of `buf` in place: sets the flag,
    /// recomputes the CRC with `crc_extra`, appends link id, timestamp and signature.
    /// `buf` must have room for 13 more bytes. Returns the signed frame's length.
    pub fn sign(&mut self, buf: &mut [u8], crc_extra: u8, now_us: u64) -> Result<usize, SignError> {
        let n = frame_len(buf).ok_or(SignError::NotAnUnsignedFrame)?;
        if buf[2] & IFLAG_SIGNED != 0 || buf.len() < n + SIGNATURE_LEN {
            return Err(SignError::NotAnUnsignedFrame);
        }
        // Without a clock, once one was adopted: the newest heard, never elapsed time.
        let clock = match (self.cfg.unix_start_us, self.heard) {
            (None, Some(h)) => h,
            _ => self.timestamp(now_us),
        };
        let ts = match self.last_sent {
            Some(l) => clock.max(l + 1),
            None => clock,
        } & TS_MASK;
        self.last_sent = Some(ts);
        buf[2] |= IFLAG_SIGNED;
        let crc_at = n - 2;
        let crc = crc16(&buf[1..crc_at], crc_extra);
        buf[crc_at..n].copy_from_slice(&crc.to_le_bytes());
        buf[n] = self.cfg.link_id;
        buf[n + 1..n + 7].copy_from_slice(&ts.to_le_bytes()[..6]);
        let s = signature(&self.cfg.key, &buf[..n + 7]);
        buf[n + 7..n + SIGNATURE_LEN].copy_from_slice(&s);
        Ok(n + SIGNATURE_LEN)
    }

    /// Verifies a received frame (its CRC already checked) at `now_us`, counts the result,
    /// and on success records its stream's timestamp and raises the clock to it.
    pub fn verify(&mut self, frame: &[u8], now_us: u64) -> Result<(), Refusal> {
        let r = self.check(frame, now_us);
        self.stats.count(r);
        r
    }

    fn check(&mut self, frame: &[u8], now_us: u64) -> Result<(), Refusal> {
        let n = match frame_len(frame) {
            Some(n) if frame[2] & IFLAG_SIGNED != 0 && frame.len() >= n => n,
            _ => return Err(Refusal::Unsigned),
        };
        if !signature_matches(&self.cfg.key, frame) {
            return Err(Refusal::BadSignature);
        }
        let link_id = frame[n - SIGNATURE_LEN];
        let mut t = [0u8; 8];
        t[..6].copy_from_slice(&frame[n - 12..n - 6]);
        let ts = u64::from_le_bytes(t);
        let (system_id, component_id) = (frame[5], frame[6]);
        let local = self.timestamp(now_us);
        let has_clock = self.cfg.unix_start_us.is_some() || self.heard.is_some();
        let ahead = has_clock && ts > local.saturating_add(FUTURE_WINDOW);
        match self.streams.iter_mut().find(|s| {
            (s.link_id, s.system_id, s.component_id) == (link_id, system_id, component_id)
        }) {
            Some(s) => {
                if ts <= s.last {
                    return Err(Refusal::Replay);
                }
                if ahead {
                    return Err(Refusal::Stale);
                }
                s.last = ts;
            }
            None => {
                if ts.saturating_add(NEW_STREAM_WINDOW) < local || ahead {
                    return Err(Refusal::Stale);
                }
                self.streams
                    .push(Stream {
                        link_id,
                        system_id,
                        component_id,
                        last: ts,
                    })
                    .map_err(|_| Refusal::TableFull)?;
            }
        }
        if self.cfg.unix_start_us.is_none() && component_id == CLOCK_COMPONENT {
            if ts > local {
                // Adopt the newer clock: base + now_us / 10 == ts from here on.
                self.base = ts - (now_us / 10).min(ts);
            }
            self.heard = Some(self.heard.map_or(ts, |h| h.max(ts)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{encode, Msg, Parser, MAX_FRAME_LEN};
    use mavlink::dialects::common::LOCAL_POSITION_NED_DATA;
    use mavlink::MessageData;
    use proptest::prelude::*;

    const KEY: SecretKey = SecretKey([7; 32]);
    /// 2026-01-01 in Unix µs.
    const START: u64 = 1_767_225_600_000_000;

    fn cfg(link_id: u8) -> SigningConfig {
        SigningConfig {
            key: KEY,
            link_id,
            unix_start_us: Some(START),
        }
    }

    fn signed(s: &mut Signing, sys: u8, t: u32, now_us: u64) -> Vec<u8> {
        let d = LOCAL_POSITION_NED_DATA {
            time_boot_ms: t,
            x: 1.0,
            ..Default::default()
        };
        let raw = encode(sys, 1, 0, &d);
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = raw.raw_bytes().len();
        buf[..n].copy_from_slice(raw.raw_bytes());
        let m = s
            .sign(&mut buf, LOCAL_POSITION_NED_DATA::EXTRA_CRC, now_us)
            .unwrap();
        buf[..m].to_vec()
    }

    #[test]
    fn the_key_is_never_in_debug_output() {
        let s = Signing::new(cfg(1));
        let text = format!("{s:?} {:?}", cfg(1));
        assert!(text.contains("<redacted>"));
        assert!(!text.contains("[7, 7"), "{text}");
    }

    #[test]
    fn hex_keys_parse_and_bad_ones_say_why() {
        let hex = "0123456789abcdefABCDEF0123456789 0123456789abcdef0123456789abcdef\n";
        let k = SecretKey::from_hex(hex.as_bytes()).unwrap();
        assert_eq!(k.bytes()[..3], [0x01, 0x23, 0x45]);
        assert_eq!(k.bytes()[8], 0xAB);
        assert_eq!(SecretKey::from_hex(b"abcd"), Err(KeyError::Length(4)));
        assert_eq!(SecretKey::from_hex(&[b'a'; 66]), Err(KeyError::Length(66)));
        assert_eq!(SecretKey::from_hex(b" xz"), Err(KeyError::NotHex(1)));
    }

    #[test]
    fn timestamps_are_ten_microsecond_units_since_2015() {
        let s = Signing::new(cfg(1));
        // 2015-01-01 .. 2026-01-01: 11 years with 3 leap days.
        assert_eq!(s.timestamp(0), (11 * 365 + 3) * 86_400 * 100_000);
        assert_eq!(s.timestamp(25), s.timestamp(0) + 2);
    }

    #[test]
    fn sign_then_verify_round_trips_and_the_parser_takes_the_frame() {
        let mut tx = Signing::new(cfg(1));
        let mut rx = Signing::new(cfg(2));
        let f = signed(&mut tx, 1, 5, 0);
        assert_eq!(f[2], IFLAG_SIGNED);
        assert_eq!(f[f.len() - 13], 1, "link id");
        assert_eq!(rx.verify(&f, 0), Ok(()));
        let mut p = Parser::new();
        let mut got = Vec::new();
        p.feed(&f, |r| got.push(r));
        assert!(matches!(&got[0].msg, Msg::LocalPosition(d) if d.time_boot_ms == 5));
    }

    #[test]
    fn the_same_instant_gives_strictly_increasing_timestamps() {
        let mut tx = Signing::new(cfg(1));
        let ts = |f: &[u8]| {
            let n = f.len();
            let mut t = [0u8; 8];
            t[..6].copy_from_slice(&f[n - 12..n - 6]);
            u64::from_le_bytes(t)
        };
        let a = signed(&mut tx, 1, 1, 0);
        let b = signed(&mut tx, 1, 2, 0);
        let c = signed(&mut tx, 1, 3, 5);
        assert_eq!(ts(&b), ts(&a) + 1);
        assert_eq!(ts(&c), ts(&a) + 2);
    }

    #[test]
    fn replays_wrong_keys_and_unsigned_frames_are_refused_and_counted() {
        let mut tx = Signing::new(cfg(1));
        let mut rx = Signing::new(cfg(2));
        let a = signed(&mut tx, 1, 1, 0);
        let b = signed(&mut tx, 1, 2, 0);
        assert_eq!(rx.verify(&b, 0), Ok(()));
        assert_eq!(rx.verify(&b, 0), Err(Refusal::Replay));
        assert_eq!(
            rx.verify(&a, 0),
            Err(Refusal::Replay),
            "older than the last"
        );
        let mut forger = Signing::new(SigningConfig {
            key: SecretKey([8; 32]),
            ..cfg(1)
        });
        assert_eq!(
            rx.verify(&signed(&mut forger, 1, 3, 0), 0),
            Err(Refusal::BadSignature)
        );
        let plain = encode(1, 1, 0, &LOCAL_POSITION_NED_DATA::default());
        assert_eq!(rx.verify(plain.raw_bytes(), 0), Err(Refusal::Unsigned));
        let s = rx.stats();
        assert_eq!(
            (
                s.accepted,
                s.replay,
                s.bad_signature,
                s.unsigned,
                s.refused()
            ),
            (1, 2, 1, 1, 4)
        );
    }

    #[test]
    fn a_new_stream_more_than_a_minute_behind_is_stale() {
        let mut old = Signing::new(cfg(1));
        let mut rx = Signing::new(cfg(2));
        let f = signed(&mut old, 1, 1, 0);
        // The receiver's clock is 61 s ahead: f opens a new stream a minute too late.
        assert_eq!(rx.verify(&f, 61_000_000), Err(Refusal::Stale));
        // 59 s is inside the window.
        let mut rx = Signing::new(cfg(2));
        assert_eq!(rx.verify(&f, 59_000_000), Ok(()));
        assert_eq!(rx.stats().stale, 0);
    }

    #[test]
    fn a_full_table_refuses_new_streams_and_keeps_the_old_ones() {
        let mut tx = Signing::new(cfg(1));
        let mut rx = Signing::new(cfg(2));
        for sys in 0..MAX_STREAMS as u8 {
            assert_eq!(rx.verify(&signed(&mut tx, sys + 10, 1, 0), 0), Ok(()));
        }
        let extra = signed(&mut tx, 99, 1, 0);
        assert_eq!(rx.verify(&extra, 0), Err(Refusal::TableFull));
        assert_eq!(rx.stats().table_full, 1);
        // Old streams keep working (nothing was evicted) and keep their replay floor.
        let next = signed(&mut tx, 10, 2, 0);
        assert_eq!(rx.verify(&next, 0), Ok(()));
        assert_eq!(rx.verify(&next, 0), Err(Refusal::Replay));
    }

    #[test]
    fn without_a_clock_the_newest_valid_timestamp_is_adopted() {
        let mut host = Signing::new(cfg(1));
        let mut mcu = Signing::new(SigningConfig {
            unix_start_us: None,
            ..cfg(2)
        });
        assert_eq!(mcu.timestamp(0), 0);
        assert_eq!(mcu.verify(&signed(&mut host, 1, 1, 0), 1_000), Ok(()));
        // Its clock now runs from the host's timestamp.
        assert_eq!(mcu.timestamp(1_000), host.timestamp(0));
        // Frames it signs from now on are not behind the host's clock.
        let mut mcu_tx = Signing::new(SigningConfig {
            unix_start_us: None,
            ..cfg(2)
        });
        mcu_tx.base = mcu.base;
        let f = signed(&mut mcu_tx, 1, 1, 2_000);
        let mut host_rx = Signing::new(cfg(3));
        assert_eq!(host_rx.verify(&f, 2_000), Ok(()));
    }

    proptest! {
        #[test]
        fn any_flipped_bit_is_refused(bit in 0usize..(10 + 28 + 2 + 13) * 8) {
            let mut tx = Signing::new(cfg(1));
            let mut f = signed(&mut tx, 1, 0x0102_0304, 0);
            prop_assume!(bit < f.len() * 8);
            f[bit / 8] ^= 1 << (bit % 8);
            // Through the parser (CRC) and the verifier: nothing accepted.
            let mut rx = Signing::new(cfg(2));
            let mut p = Parser::new();
            let mut accepted = 0;
            for &b in &f {
                p.push(b);
                while let Some(r) = p.next_frame_checked(|raw| rx.verify(raw, 0).is_ok()) {
                    let _ = r;
                    accepted += 1;
                }
            }
            prop_assert_eq!(accepted, 0);
        }

        #[test]
        fn arbitrary_bytes_through_parser_and_verifier_never_panic(
            bytes in proptest::collection::vec(any::<u8>(), 0..1500),
            now in any::<u64>(),
            base in proptest::option::of(any::<u64>()),
        ) {
            let mut rx = Signing::new(SigningConfig { unix_start_us: base, ..cfg(2) });
            let _ = rx.verify(&bytes, now);
            let mut p = Parser::new();
            for &b in &bytes {
                p.push(b);
                while p.next_frame_checked(|raw| rx.verify(raw, now).is_ok()).is_some() {}
            }
            let mut buf = bytes.clone();
            buf.resize(bytes.len() + 13, 0);
            let _ = rx.sign(&mut buf, 0, now);
        }

        #[test]
        fn crc16_is_the_mavlink_crate_checksum(data in proptest::collection::vec(any::<u8>(), 0..300), extra in any::<u8>()) {
            prop_assert_eq!(crc16(&data, extra), mavlink::calculate_crc(&data, extra));
        }

        #[test]
        fn round_trip_for_any_clock(now in 0u64..(1u64 << 50), sys in any::<u8>(), t in any::<u32>()) {
            let mut tx = Signing::new(cfg(1));
            let mut rx = Signing::new(cfg(2));
            let f = signed(&mut tx, sys, t, now);
            prop_assert_eq!(rx.verify(&f, now), Ok(()));
        }
    }
}
