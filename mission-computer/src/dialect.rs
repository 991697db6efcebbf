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
