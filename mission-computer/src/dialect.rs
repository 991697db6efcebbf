//! The mission's MAVLink dialect, `emitters` (`dialect/emitters.xml`): every message of the
//! common set plus `EMITTER_REPORT` (id 59500), the report of a UAV's radar-warning
//! receiver. The types, (de)serialisers and CRC-extra table are generated at build time by
//! the `mavlink` crate's own generator (`mavlink-bindgen` 0.21, `build.rs`) and build
//! without `std` (the thumbv7em image links them); pymavlink reads the same XML through
//! `mavgen`.
//!
//! What it does not do: decide what a report means ([`crate::emitters`]) or frame it
//! ([`crate::frame`]).

include!(concat!(env!("OUT_DIR"), "/dialect.rs"));

pub use emitters::{EmitterKind, EmitterState, EMITTER_REPORT_DATA};

/// The MAVLink id of EMITTER_REPORT.
pub const EMITTER_REPORT_ID: u32 = <EMITTER_REPORT_DATA as mavlink::MessageData>::ID;

/// The CRC-extra byte of message `id` in the mission's dialect (the common set's byte for
/// every common message; 0 for an id the dialect does not have).
pub fn extra_crc(id: u32) -> u8 {
    <emitters::MavMessage as mavlink::Message>::extra_crc(id)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::MessageData;

    #[test]
    fn the_report_has_its_id_and_the_crc_extra_pymavlink_computes_from_the_same_xml() {
        // tools/emitter_dialect.py (mavgen) gives 130 for EMITTER_REPORT: the two
        // generators agree on the wire format.
        assert_eq!(EMITTER_REPORT_ID, 59_500);
        assert_eq!(EMITTER_REPORT_DATA::EXTRA_CRC, 130);
        assert_eq!(extra_crc(EMITTER_REPORT_ID), 130);
        // Every common message keeps the common set's byte.
        for id in [0, 30, 32, 76, 84, 253] {
            assert_eq!(
                extra_crc(id),
                <mavlink::dialects::common::MavMessage as mavlink::Message>::extra_crc(id)
            );
        }
        // 4 + 4 * 4 + 3 bytes of payload, in MAVLink's size order.
        assert_eq!(EMITTER_REPORT_DATA::ENCODED_LEN, 23);
    }
}
