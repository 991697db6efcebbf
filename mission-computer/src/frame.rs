//! MAVLink 2 framing in fixed buffers.
//!
//! [`Parser`] takes a byte stream (a UART, or datagrams back to back) one byte at a time and
//! yields the CRC-valid frames in it. It keeps at most one frame candidate (280 bytes, the
//! largest signed MAVLink 2 frame) and never panics, whatever the input:
//!
//! - bytes before a start marker (0xFD) are skipped and counted;
//! - a candidate whose header is impossible (an incompatibility flag other than *signed*)
//!   or whose CRC fails is dropped from its marker up to the next marker *inside it*, and
//!   the rest is scanned again, so a real frame that began inside a cut or corrupted
//!   candidate is still found (once the bytes the bogus candidate announced have arrived:
//!   at most 280 bytes of delay);
//! - the CRC-extra byte comes from the `common` dialect table (`mavlink` crate), so every
//!   common message is verified, not only the ones the computer reads; an id outside the
//!   dialect fails its CRC like garbage (as in the `mavlink` crate's own reader);
//! - frames the computer reads (HEARTBEAT, LOCAL_POSITION_NED, STATUSTEXT, COMMAND_ACK,
//!   PARAM_VALUE, ATTITUDE) are decoded with
//!   the dialect's deserialisers; a payload that does not decode (an invalid enum value) is
//!   counted as malformed; other verified frames are passed on as [`Msg::Other`].
//!
//! [`encode`] serialises a message the way the `mavlink` crate does (MAVLink 2, unsigned,
//! trailing zero bytes of the payload truncated), byte for byte; [`encode_signed`] then
//! signs it ([`crate::signing`]). Signatures are checked by the caller of
//! [`Parser::next_frame_checked`]; [`Parser::next_frame`] takes a signed frame unchecked.

use mavlink::dialects::common::{
    MavMessage, ATTITUDE_DATA, COMMAND_ACK_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    PARAM_VALUE_DATA, STATUSTEXT_DATA,
};
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, MessageData};

/// MAVLink 2 start marker.
pub const STX: u8 = 0xFD;
/// Bytes before the payload: marker, length, flags, sequence, system, component, 3-byte id.
pub const HEADER_LEN: usize = 10;
/// Bytes of a MAVLink 2 signature.
pub const SIGNATURE_LEN: usize = 13;
/// The largest MAVLink 2 frame: header, 255-byte payload, CRC, signature.
pub const MAX_FRAME_LEN: usize = HEADER_LEN + 255 + 2 + SIGNATURE_LEN;
/// Incompatibility flag: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;

/// A verified frame's sender, sequence and message.
#[derive(Clone, Debug, PartialEq)]
pub struct Received {
    /// Sender system id.
    pub system_id: u8,
    /// Sender component id.
    pub component_id: u8,
    /// Sender's sequence number.
    pub sequence: u8,
    /// Message id.
    pub message_id: u32,
    /// The decoded message (for the ids the computer reads).
    pub msg: Msg,
}

/// The messages the mission computer reads; everything else is [`Msg::Other`].
#[derive(Clone, Debug, PartialEq)]
pub enum Msg {
    /// HEARTBEAT.
    Heartbeat(HEARTBEAT_DATA),
    /// LOCAL_POSITION_NED.
    LocalPosition(LOCAL_POSITION_NED_DATA),
    /// STATUSTEXT.
    Statustext(STATUSTEXT_DATA),
    /// COMMAND_ACK: the command id and `MAV_RESULT`, read from the payload's first three
    /// bytes (the rest are extensions the computer does not need).
    CommandAck {
        /// `MAV_CMD` id.
        command: u16,
        /// `MAV_RESULT`.
        result: u8,
    },
    /// PARAM_VALUE: the value and the `param_id` (NUL-padded), read from the payload's bytes
    /// 0..4 and 8..24 (what a start-up limit read needs).
    ParamValue {
        /// `param_id`.
        id: [u8; 16],
        /// `param_value` (REAL32).
        value: f32,
    },
    /// ATTITUDE: the roll angle (rad, positive right wing down), read from the payload's
    /// bytes 4..8 (the bank is all the observation needs of it).
    Attitude {
        /// `roll`.
        roll: f32,
    },
    /// Any other CRC-valid message of the common dialect.
    Other,
}

/// What the parser has seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ParserStats {
    /// CRC-valid frames.
    pub frames: u64,
    /// Bytes that belonged to no valid frame (garbage, corrupted or cut frames).
    pub skipped_bytes: u64,
    /// Candidates dropped: CRC failed or impossible header.
    pub bad_frames: u64,
    /// CRC-valid frames of a message the computer reads whose payload did not decode.
    pub malformed: u64,
}

/// A streaming MAVLink 2 frame parser with a fixed buffer (see the module docs).
#[derive(Clone, Debug)]
pub struct Parser {
    buf: [u8; MAX_FRAME_LEN],
    len: usize,
    stats: ParserStats,
}

impl Default for Parser {
    fn default() -> Self {
        Self::new()
    }
}

enum Check {
    More,
    Frame(usize),
    Bad,
}

impl Parser {
    /// An empty parser.
    pub const fn new() -> Self {
        Parser {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            stats: ParserStats {
                frames: 0,
                skipped_bytes: 0,
                bad_frames: 0,
                malformed: 0,
            },
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Bytes held as the start of a frame candidate.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Feeds `bytes` and calls `on_frame` for every valid frame completed by them, in order.
    pub fn feed(&mut self, bytes: &[u8], mut on_frame: impl FnMut(Received)) {
        for &b in bytes {
            self.push(b);
            while let Some(r) = self.next_frame() {
                on_frame(r);
            }
        }
    }

    /// Appends one byte. Call [`Parser::next_frame`] until `None` after each push.
    pub fn push(&mut self, byte: u8) {
        if self.len == self.buf.len() {
            // Only reachable if next_frame was not called: a full buffer always settles.
            self.resync();
        }
        if self.len == 0 && byte != STX {
            self.stats.skipped_bytes += 1;
            return;
        }
        self.buf[self.len] = byte;
        self.len += 1;
    }

    /// The next valid frame at the front of the buffer, if one is complete.
    pub fn next_frame(&mut self) -> Option<Received> {
        self.next_frame_checked(|_| true)
    }

    /// [`Parser::next_frame`], but each CRC-valid frame's bytes (signature included) go to
    /// `accept` first; a frame it refuses is dropped undecoded (counted in `frames` only:
    /// the caller counts why it refused it).
    pub fn next_frame_checked(
        &mut self,
        mut accept: impl FnMut(&[u8]) -> bool,
    ) -> Option<Received> {
        loop {
            match self.check() {
                Check::More => return None,
                Check::Bad => self.resync(),
                Check::Frame(n) => {
                    if !accept(&self.buf[..n]) {
                        self.consume(n);
                        self.stats.frames += 1;
                        continue;
                    }
                    let r = self.decode(n);
                    self.consume(n);
                    self.stats.frames += 1;
                    match r {
                        Some(r) => return Some(r),
                        None => self.stats.malformed += 1,
                    }
                }
            }
        }
    }

    fn check(&self) -> Check {
        if self.len < HEADER_LEN {
            return Check::More;
        }
        let plen = usize::from(self.buf[1]);
        let iflags = self.buf[2];
        if iflags & !IFLAG_SIGNED != 0 {
            return Check::Bad;
        }
        let sig = if iflags & IFLAG_SIGNED != 0 {
            SIGNATURE_LEN
        } else {
            0
        };
        let total = HEADER_LEN + plen + 2 + sig;
        if self.len < total {
            return Check::More;
        }
        let id = message_id(&self.buf);
        let end = HEADER_LEN + plen;
        let crc = mavlink::calculate_crc(&self.buf[1..end], MavMessage::extra_crc(id));
        if crc.to_le_bytes() == [self.buf[end], self.buf[end + 1]] {
            Check::Frame(total)
        } else {
            Check::Bad
        }
    }

    /// Drops the marker at the front and everything up to the next marker.
    fn resync(&mut self) {
        let next = self.buf[1..self.len]
            .iter()
            .position(|&b| b == STX)
            .map_or(self.len, |p| p + 1);
        self.stats.skipped_bytes += next as u64;
        self.stats.bad_frames += 1;
        self.consume(next);
    }

    fn consume(&mut self, n: usize) {
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    fn decode(&self, n: usize) -> Option<Received> {
        let b = &self.buf[..n];
        let id = message_id(b);
        let payload = &b[HEADER_LEN..HEADER_LEN + usize::from(b[1])];
        let v2 = MavlinkVersion::V2;
        let msg = match id {
            HEARTBEAT_DATA::ID => Msg::Heartbeat(HEARTBEAT_DATA::deser(v2, payload).ok()?),
            LOCAL_POSITION_NED_DATA::ID => {
                Msg::LocalPosition(LOCAL_POSITION_NED_DATA::deser(v2, payload).ok()?)
            }
            STATUSTEXT_DATA::ID => Msg::Statustext(STATUSTEXT_DATA::deser(v2, payload).ok()?),
            // Raw, not through the dialect's enums: an ACK for a command id or result this
            // build does not know is still an answer to match against what was sent.
            COMMAND_ACK_DATA::ID => {
                let b = |i: usize| payload.get(i).copied().unwrap_or(0);
                Msg::CommandAck {
                    command: u16::from_le_bytes([b(0), b(1)]),
                    result: b(2),
                }
            }
            // Raw too: the trailing zeros MAVLink 2 cuts are zeros again here.
            PARAM_VALUE_DATA::ID => {
                let b = |i: usize| payload.get(i).copied().unwrap_or(0);
                let mut id = [0u8; 16];
                for (k, c) in id.iter_mut().enumerate() {
                    *c = b(8 + k);
                }
                Msg::ParamValue {
                    id,
                    value: f32::from_le_bytes([b(0), b(1), b(2), b(3)]),
                }
            }
            ATTITUDE_DATA::ID => {
                let b = |i: usize| payload.get(i).copied().unwrap_or(0);
                Msg::Attitude {
                    roll: f32::from_le_bytes([b(4), b(5), b(6), b(7)]),
                }
            }
            _ => Msg::Other,
        };
        Some(Received {
            system_id: b[5],
            component_id: b[6],
            sequence: b[4],
            message_id: id,
            msg,
        })
    }
}

fn message_id(b: &[u8]) -> u32 {
    u32::from_le_bytes([b[7], b[8], b[9], 0])
}

/// One MAVLink 2 frame (unsigned) from this sender, as the `mavlink` crate serialises it.
pub fn encode<D: MessageData>(
    system_id: u8,
    component_id: u8,
    sequence: u8,
    data: &D,
) -> MAVLinkV2MessageRaw {
    let mut raw = MAVLinkV2MessageRaw::new();
    let header = MavHeader {
        system_id: u32::from(system_id),
        component_id,
        sequence,
    };
    raw.serialize_message_data(header, data);
    raw
}

/// One MAVLink 2 frame from this sender, signed by `signing` at `now_us`.
pub fn encode_signed<D: MessageData>(
    system_id: u8,
    component_id: u8,
    sequence: u8,
    data: &D,
    signing: &mut crate::signing::Signing,
    now_us: u64,
) -> MAVLinkV2MessageRaw {
    let mut raw = encode(system_id, component_id, sequence, data);
    // The crate's buffer holds the largest signed frame, so signing an unsigned frame it
    // serialised always has room: the error is unreachable and leaves the frame unsigned
    // (the receiver then refuses it as unsigned).
    let _ = signing.sign(raw.as_mut_slice(), D::EXTRA_CRC, now_us);
    raw
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::MavSeverity;
    use proptest::prelude::*;

    fn position(t: u32) -> Vec<u8> {
        let d = LOCAL_POSITION_NED_DATA {
            time_boot_ms: t,
            x: 1.0,
            y: 2.0,
            z: -5000.0,
            vx: 3.0,
            vy: 4.0,
            vz: 0.0,
        };
        encode(1, 1, 7, &d).raw_bytes().to_vec()
    }

    fn parse(bytes: &[u8]) -> (Vec<Received>, ParserStats) {
        let mut p = Parser::new();
        let mut out = Vec::new();
        p.feed(bytes, |r| out.push(r));
        (out, p.stats())
    }

    #[test]
    fn encode_matches_the_mavlink_crate_byte_for_byte() {
        let d = LOCAL_POSITION_NED_DATA {
            time_boot_ms: 9,
            x: 0.0,
            ..Default::default()
        };
        let ours = encode(2, 1, 200, &d);
        let mut theirs = MAVLinkV2MessageRaw::new();
        let h = MavHeader {
            system_id: 2,
            component_id: 1,
            sequence: 200,
        };
        theirs.serialize_message(h, &MavMessage::LOCAL_POSITION_NED(d));
        assert_eq!(ours.raw_bytes(), theirs.raw_bytes());
        // Trailing zero payload bytes are truncated (MAVLink 2): 4 bytes of time, not 28.
        assert_eq!(ours.raw_bytes()[1], 1);
    }

    #[test]
    fn a_frame_round_trips_with_its_header() {
        let (got, s) = parse(&position(5));
        assert_eq!(got.len(), 1);
        let r = &got[0];
        assert_eq!((r.system_id, r.component_id, r.sequence), (1, 1, 7));
        let Msg::LocalPosition(d) = &r.msg else {
            panic!("{r:?}")
        };
        assert_eq!((d.time_boot_ms, d.x, d.vy), (5, 1.0, 4.0));
        assert_eq!((s.frames, s.skipped_bytes, s.bad_frames), (1, 0, 0));
    }

    #[test]
    fn garbage_between_frames_is_skipped_and_counted() {
        let mut bytes = vec![0x13, 0x37];
        bytes.extend(position(1));
        bytes.extend(b"noise");
        bytes.extend(position(2));
        let (got, s) = parse(&bytes);
        assert_eq!(got.len(), 2);
        assert_eq!(s.skipped_bytes, 7);
    }

    #[test]
    fn a_cut_frame_does_not_swallow_the_next_one() {
        // A marker announcing a long frame, cut after 3 bytes, then a real frame: the
        // candidate fails its CRC once enough bytes arrived and the rescan finds the frame.
        let mut bytes = vec![STX, 200, 0];
        bytes.extend(position(1));
        bytes.extend(std::iter::repeat_n(0u8, 250));
        bytes.extend(position(2));
        let (got, s) = parse(&bytes);
        let times: Vec<u32> = got
            .iter()
            .map(|r| match &r.msg {
                Msg::LocalPosition(d) => d.time_boot_ms,
                _ => 0,
            })
            .collect();
        assert_eq!(times, [1, 2]);
        assert_eq!(s.skipped_bytes, 3 + 250);
    }

    #[test]
    fn every_single_bit_flip_is_caught() {
        let good = position(3);
        for i in 0..good.len() * 8 {
            let mut bad = good.clone();
            bad[i / 8] ^= 1 << (i % 8);
            let (got, s) = parse(&bad);
            assert!(got.is_empty(), "bit {i} flipped and still decoded");
            assert_eq!(s.frames, 0);
        }
    }

    #[test]
    fn an_invalid_enum_value_is_counted_as_malformed() {
        let t = STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_INFO,
            text: "hello".into(),
        };
        let mut raw = encode(1, 1, 0, &t).raw_bytes().to_vec();
        raw[HEADER_LEN] = 99; // severity 99 does not exist
        let plen = usize::from(raw[1]);
        let crc = mavlink::calculate_crc(&raw[1..HEADER_LEN + plen], STATUSTEXT_DATA::EXTRA_CRC);
        raw[HEADER_LEN + plen..HEADER_LEN + plen + 2].copy_from_slice(&crc.to_le_bytes());
        let (got, s) = parse(&raw);
        assert!(got.is_empty());
        assert_eq!((s.frames, s.malformed), (1, 1));
    }

    #[test]
    fn other_common_messages_are_verified_and_passed_on() {
        let raw = encode(
            1,
            191,
            0,
            &mavlink::dialects::common::SET_POSITION_TARGET_LOCAL_NED_DATA::default(),
        );
        let (got, _) = parse(raw.raw_bytes());
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].msg, Msg::Other);
        assert_eq!(got[0].message_id, 84);
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
            let mut p = Parser::new();
            let mut n = 0u64;
            p.feed(&bytes, |_| n += 1);
            let s = p.stats();
            prop_assert!(s.skipped_bytes + p.pending() as u64 <= bytes.len() as u64);
            prop_assert!(n <= s.frames);
        }

        #[test]
        fn frames_survive_arbitrary_garbage_and_chunking(
            pre in proptest::collection::vec(any::<u8>(), 0..300),
            chunk in 1usize..64,
        ) {
            // Garbage before a frame may hold a marker announcing up to 280 bytes: the frame
            // is found at the latest when that candidate is complete and fails.
            let mut bytes = pre.clone();
            bytes.extend(position(42));
            bytes.extend(std::iter::repeat_n(0u8, MAX_FRAME_LEN));
            let mut p = Parser::new();
            let (mut found, mut others) = (false, 0);
            for c in bytes.chunks(chunk) {
                p.feed(c, |r| match r.msg {
                    Msg::LocalPosition(d) if d.time_boot_ms == 42 => found = true,
                    _ => others += 1,
                });
            }
            // Unless the garbage itself held a CRC-valid candidate (1 in 65536) that took
            // the frame's bytes with it.
            prop_assert!(found || others > 0);
        }
    }
}
