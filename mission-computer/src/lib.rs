//! `mission-computer`: the companion computer of the two UAVs as a `no_std`, no-alloc, sans-IO
//! state machine. MAVLink 2 bytes and the current time go in; MAVLink 2 frames come out.
//! The same code is linked by `firmware-sim` (host: lock-step, real time, UDP, two
//! processes) and by the Cortex-M4F image in `firmware/` (bytes from a UART).
//!
//! Layers, top-down:
//!
//! - [`computer`]: [`MissionComputer`]: tracks from `LOCAL_POSITION_NED`, one decision per
//!   period through `runtime::encode` and a [`Brain`], `SET_POSITION_TARGET_LOCAL_NED` at
//!   20 Hz, HEARTBEAT, STATUSTEXT, the telemetry-loss safe loiter and the envelope guard.
//! - [`brain`]: what decides ([`Brain`]; [`PolicyBrain`] runs a runtime model blob).
//! - [`frame`]: MAVLink 2 framing: a streaming [`frame::Parser`] in a fixed 280-byte buffer
//!   that resynchronises on garbage and never panics, and the encoder of the frames the
//!   computer sends. Message layouts, CRC-extra bytes and (de)serialisers are the `mavlink`
//!   crate's generated `common` dialect, built without `std`.
//! - [`protocol`]: the ids and field values of docs/spec.md section 9 and the setpoint
//!   envelope.
//!
//! What it does not do: read a clock, own a socket or UART, allocate, verify MAVLink 2
//! signatures (frames are unsigned by convention; a signed frame's signature is skipped),
//! simulate vehicles or judge the mission (firmware-sim does).
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]

pub mod brain;
pub mod computer;
pub mod frame;
pub mod protocol;

pub use brain::{Brain, PolicyBrain};
pub use computer::{Briefing, BriefingError, ComputerStats, Config, MissionComputer, VehicleEvent};
pub use protocol::{setpoint_in_envelope, SetpointFields, ENVELOPE_MARGIN_M};

/// The `mavlink` crate as this crate uses it (no std, `common` dialect).
pub use mavlink;
