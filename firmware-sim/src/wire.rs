//! MAVLink on the wire: the ids and field values of docs/spec.md section 9, message builders that
//! set every field explicitly, MAVLink 2 framing, and a datagram decoder that never panics.
//!
//! A datagram is any byte string: one frame, several frames, garbage between frames, a cut
//! frame. [`decode_datagram`] returns the CRC-valid MAVLink 2 frames it finds (with their exact
//! bytes, for the tlog) and counts what it had to skip. Frames whose payload does not parse
//! (an unknown message id, an invalid enum value) and frames with a 32-bit system id (SPEC:
//! every system id is at most 255) are counted as rejected, never trusted.

use mavlink::dialects::common::{
    MavAutopilot, MavMessage, MavModeFlag, MavSeverity, MavState, MavType, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA, STATUSTEXT_DATA,
};
use mavlink::{
    MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkReader, MavlinkVersion, Message,
};

pub use mission_computer::protocol::{
    SetpointFields, AUTOPILOT_COMPID, COMPANION_COMPID, COMPANION_SYSID, JAMMER_SYSID,
    MAVLINK_VERSION_FIELD, RECON_SYSID, SETPOINT_TYPE_MASK,
};

/// One decoded frame: who sent it, what it says, and its exact bytes.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Sender system/component and sequence.
    pub header: MavHeader,
    /// The message.
    pub msg: MavMessage,
    /// The frame as it was on the wire (MAVLink 2, CRC-valid).
    pub bytes: Vec<u8>,
}

/// What [`decode_datagram`] found in one datagram.
#[derive(Clone, Debug, Default)]
pub struct Decoded {
    /// CRC-valid, parsed frames in order.
    pub frames: Vec<Frame>,
    /// Bytes that belonged to no valid frame (garbage, corrupted or cut frames).
    pub skipped_bytes: usize,
    /// CRC-valid frames that were refused: unknown id, bad payload, 32-bit system id.
    pub rejected_frames: usize,
}

/// The message ids of the reports a vehicle streams to a ground station beside the mission's
/// own frames (`crate::vehicle`'s per-autopilot stream tables): SYS_STATUS, GPS_RAW_INT,
/// ATTITUDE, GLOBAL_POSITION_INT, VFR_HUD, ALTITUDE, BATTERY_STATUS, HOME_POSITION,
/// EXTENDED_SYS_STATE.
pub const REPORT_IDS: [u32; 9] = [1, 24, 30, 33, 74, 141, 147, 242, 245];

/// Whether `datagram` is one MAVLink 2 frame of a report ([`REPORT_IDS`]).
pub fn is_report(datagram: &[u8]) -> bool {
    datagram.len() >= 10
        && datagram[0] == 0xFD
        && REPORT_IDS.contains(&u32::from_le_bytes([
            datagram[7],
            datagram[8],
            datagram[9],
            0,
        ]))
}

/// Encodes one MAVLink 2 frame (unsigned, no flags).
pub fn encode(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(header, msg);
    raw.raw_bytes().to_vec()
}

/// Encodes one MAVLink 2 frame of message `msg_id` from a payload given as bytes (trailing
/// zeros trimmed, as MAVLink 2 requires): for the extension fields the `mavlink` crate's
/// types leave out without its `mav2-message-extensions` feature (`MISSION_COUNT.mission_type`,
/// the target of a `COMMAND_ACK`). `None` for an id without a CRC-extra in the common dialect.
pub fn encode_payload(header: MavHeader, msg_id: u32, payload: &[u8]) -> Option<Vec<u8>> {
    if MavMessage::default_message_from_id(msg_id).is_none() || payload.len() > 255 {
        return None;
    }
    let extra = MavMessage::extra_crc(msg_id);
    let len = payload.iter().rposition(|&b| b != 0).map_or(1, |i| i + 1);
    let sys = u8::try_from(header.system_id).ok()?;
    let mut out = vec![
        mavlink::MAV_STX_V2,
        len as u8,
        0,
        0,
        header.sequence,
        sys,
        header.component_id,
    ];
    out.extend_from_slice(&msg_id.to_le_bytes()[..3]);
    out.extend_from_slice(&payload[..len.min(payload.len())]);
    out.resize(10 + len, 0);
    let crc = mavlink::calculate_crc(&out[1..], extra);
    out.extend_from_slice(&crc.to_le_bytes());
    Some(out)
}

/// The payload bytes of a MAVLink 2 frame as it was on the wire (extension bytes included,
/// trailing zeros trimmed by the sender); empty for anything else.
pub fn payload(frame_bytes: &[u8]) -> &[u8] {
    match frame_bytes {
        [mavlink::MAV_STX_V2, len, ..] if frame_bytes.len() >= 10 + usize::from(*len) => {
            &frame_bytes[10..10 + usize::from(*len)]
        }
        _ => &[],
    }
}

/// A `param_id` (16 bytes, NUL-padded) as text, up to its first NUL.
pub fn param_name(id: &[u8]) -> String {
    let end = id.iter().position(|&b| b == 0).unwrap_or(id.len());
    String::from_utf8_lossy(&id[..end]).into_owned()
}

/// A header from this sender with this sequence number.
pub fn header(system_id: u8, component_id: u8, sequence: u8) -> MavHeader {
    MavHeader {
        system_id: u32::from(system_id),
        component_id,
        sequence,
    }
}

/// Zeros read after a datagram's end (one maximal frame): a frame candidate cut by the end
/// of the datagram is then completed with zeros, fails its CRC and is skipped, instead of
/// making the stream reader wait for bytes that will never come and lose the frames after
/// its marker. Zeros contain no frame marker, so nothing is found in the padding itself.
const PAD: [u8; 280] = [0; 280];

/// Decodes every CRC-valid MAVLink 2 frame in `bytes`. Never panics, whatever the input.
pub fn decode_datagram(bytes: &[u8]) -> Decoded {
    use std::io::Read;
    let mut out = Decoded::default();
    // A small read-ahead buffer: the default (16 KiB, zeroed) costs more than the decoding.
    let mut reader = MavlinkReader::with_capacity(2 * PAD.len(), bytes.chain(&PAD[..]));
    let mut used = 0usize;
    // A read error on a byte slice can only be its end: stop there.
    while let Ok(raw) = reader.read_raw_message::<MavMessage>(MavlinkVersion::V2) {
        let frame_bytes = raw_bytes(&raw);
        used += frame_bytes.len();
        if raw.system_id() > 255 {
            out.rejected_frames += 1;
            continue;
        }
        match MavMessage::parse(MavlinkVersion::V2, raw.message_id(), raw.payload()) {
            Ok(msg) => out.frames.push(Frame {
                header: MavHeader {
                    system_id: raw.system_id(),
                    component_id: raw.component_id(),
                    sequence: raw.sequence(),
                },
                msg,
                bytes: frame_bytes.to_vec(),
            }),
            Err(_) => out.rejected_frames += 1,
        }
    }
    out.skipped_bytes = bytes.len().saturating_sub(used);
    out
}

/// The exact bytes of a raw frame of either version.
pub fn raw_bytes(raw: &MAVLinkMessageRaw) -> &[u8] {
    match raw {
        MAVLinkMessageRaw::V1(m) => m.raw_bytes(),
        MAVLinkMessageRaw::V2(m) => m.raw_bytes(),
    }
}

/// The sender of a frame as `(system, component)`, or `None` for an id above 255.
pub fn source(h: &MavHeader) -> Option<(u8, u8)> {
    u8::try_from(h.system_id).ok().map(|s| (s, h.component_id))
}

/// The mission computer's HEARTBEAT (the `mission-computer` crate's, as a [`MavMessage`]).
pub fn companion_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(mission_computer::computer::heartbeat())
}

/// A vehicle's HEARTBEAT: a fixed-wing flown by `autopilot`, armed, its mode in
/// `custom_mode` as that autopilot encodes it, `MAV_STATE_CRITICAL` in failsafe. `mode_flags`
/// are the autopilot's own `base_mode` flags for that mode; `CUSTOM_MODE_ENABLED` (the mode
/// is in `custom_mode`) and `SAFETY_ARMED` (armed: always, in flight) are added, as every
/// autopilot sets them.
pub fn vehicle_heartbeat(
    autopilot: MavAutopilot,
    mode_flags: MavModeFlag,
    custom_mode: u32,
    failsafe: bool,
) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot,
        base_mode: mode_flags
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: if failsafe {
            MavState::MAV_STATE_CRITICAL
        } else {
            MavState::MAV_STATE_ACTIVE
        },
        mavlink_version: MAVLINK_VERSION_FIELD,
    })
}

/// SET_POSITION_TARGET_LOCAL_NED with frame MAV_FRAME_LOCAL_NED and type_mask 0x0DC0 (the
/// `mission-computer` crate's, as a [`MavMessage`]).
pub fn setpoint(f: SetpointFields) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(mission_computer::computer::setpoint(&f))
}

/// LOCAL_POSITION_NED, every field set.
pub fn local_position(time_boot_ms: u32, pos_ned_m: [f32; 3], vel_ned_mps: [f32; 3]) -> MavMessage {
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms,
        x: pos_ned_m[0],
        y: pos_ned_m[1],
        z: pos_ned_m[2],
        vx: vel_ned_mps[0],
        vy: vel_ned_mps[1],
        vz: vel_ned_mps[2],
    })
}

/// STATUSTEXT, truncated to the field's 50 bytes (at a character boundary).
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut end = text.len().min(50);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: text[..end].into(),
    })
}

/// The text of a STATUSTEXT (up to its first NUL), lossy.
pub fn statustext_str(d: &STATUSTEXT_DATA) -> String {
    let bytes: &[u8] = &d.text[..];
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sp() -> MavMessage {
        setpoint(SetpointFields {
            time_boot_ms: 1234,
            target_system: 2,
            pos_ned_m: [20_200.0, 10_000.0, -5000.0],
            vel_ned_mps: [200.0, 0.0, 0.0],
        })
    }

    #[test]
    fn setpoint_sets_frame_and_mask_explicitly() {
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = sp() else {
            unreachable!()
        };
        assert_eq!(d.type_mask.bits(), 3520);
        assert_eq!(d.coordinate_frame as u32, 1);
        assert_eq!((d.target_system, d.target_component), (2, 1));
    }

    #[test]
    fn a_frame_round_trips_with_its_header() {
        let bytes = encode(header(1, 191, 7), &sp());
        assert_eq!(bytes[0], 0xFD, "MAVLink 2 marker");
        let d = decode_datagram(&bytes);
        assert_eq!(
            (d.frames.len(), d.skipped_bytes, d.rejected_frames),
            (1, 0, 0)
        );
        let f = &d.frames[0];
        assert_eq!(source(&f.header), Some((1, 191)));
        assert_eq!(f.header.sequence, 7);
        assert_eq!(f.bytes, bytes);
        assert_eq!(f.msg, sp());
    }

    #[test]
    fn garbage_between_frames_is_skipped_and_counted() {
        let a = encode(
            header(1, 1, 0),
            &local_position(5, [1.0, 2.0, -5000.0], [3.0, 4.0, 0.0]),
        );
        let b = encode(
            header(2, 1, 0),
            &crate::vehicle::heartbeat(mission_computer::Autopilot::Px4, 0, false),
        );
        let mut bytes = vec![0xFD, 0x00, 0x13, 0x37];
        bytes.extend_from_slice(&a);
        bytes.extend_from_slice(b"\xfe\xfdnoise");
        bytes.extend_from_slice(&b);
        let d = decode_datagram(&bytes);
        assert_eq!(d.frames.len(), 2);
        assert_eq!(d.skipped_bytes, 4 + 7);
    }

    #[test]
    fn a_cut_candidate_before_a_frame_does_not_swallow_it() {
        // A marker announcing a long signed frame that the datagram ends before (found by
        // proptest): the real frame after it must still be decoded.
        let frame = encode(header(1, 191, 9), &sp());
        let mut bytes = vec![0xFD, 96, 3];
        bytes.extend_from_slice(&frame);
        let d = decode_datagram(&bytes);
        assert_eq!(d.frames.len(), 1);
        assert_eq!(d.skipped_bytes, 3);
    }

    #[test]
    fn every_single_bit_flip_is_caught_or_harmless() {
        let good = encode(header(1, 191, 3), &sp());
        for i in 0..good.len() * 8 {
            let mut bad = good.clone();
            bad[i / 8] ^= 1 << (i % 8);
            let d = decode_datagram(&bad);
            // A flip may only survive by landing in a field the CRC does not cover: none.
            assert!(d.frames.is_empty(), "bit {i} flipped and still decoded");
        }
    }

    #[test]
    fn encode_payload_matches_the_crates_serialiser_and_keeps_extensions() {
        // A message without extensions: byte-identical to the crate's frame.
        let msg = local_position(5, [1.0, 2.0, -5000.0], [3.0, 0.0, 0.0]);
        let want = encode(header(1, 1, 4), &msg);
        let got = encode_payload(header(1, 1, 4), 32, payload(&want)).unwrap();
        assert_eq!(got, want);
        // MISSION_COUNT with its mission_type extension (2 = rally): decodes, and the byte
        // is there for pymavlink.
        let f = encode_payload(header(2, 1, 0), 44, &[0, 0, 255, 190, 2]).unwrap();
        let d = decode_datagram(&f);
        assert_eq!(d.frames.len(), 1);
        assert!(matches!(d.frames[0].msg, MavMessage::MISSION_COUNT(_)));
        assert_eq!(payload(&f), &[0, 0, 255, 190, 2]);
        assert!(encode_payload(header(1, 1, 0), 0xFF_FFFF, &[1]).is_none());
    }

    #[test]
    fn statustext_truncates_at_fifty_bytes() {
        let MavMessage::STATUSTEXT(d) = statustext(MavSeverity::MAV_SEVERITY_INFO, &"é".repeat(40))
        else {
            unreachable!()
        };
        assert_eq!(statustext_str(&d).len(), 50);
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let d = decode_datagram(&bytes);
            prop_assert!(d.skipped_bytes <= bytes.len());
        }

        #[test]
        fn frames_survive_arbitrary_surrounding_garbage(
            pre in proptest::collection::vec(any::<u8>(), 0..64),
            post in proptest::collection::vec(any::<u8>(), 0..64),
        ) {
            let frame = encode(header(1, 191, 9), &sp());
            let mut bytes = pre.clone();
            bytes.extend_from_slice(&frame);
            bytes.extend_from_slice(&post);
            let d = decode_datagram(&bytes);
            prop_assert!(d.frames.iter().any(|f| f.bytes == frame));
        }
    }
}
