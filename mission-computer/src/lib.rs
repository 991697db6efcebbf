//! `mission-computer`: the companion computer of the two UAVs as a `no_std`, no-alloc, sans-IO
//! state machine. MAVLink 2 bytes and the current time go in; MAVLink 2 frames come out.
//! The same code is linked by `firmware-sim` (host: lock-step, real time, UDP, two
//! processes) and by the Cortex-M4F image in `firmware/` (bytes from a UART).
//!
//! Layers, top-down:
//!
//! - [`computer`]: [`MissionComputer`]: tracks from `LOCAL_POSITION_NED`, one decision per
//!   period through `runtime::encode` and a [`Brain`], said as each vehicle's autopilot
//!   profile needs it, HEARTBEAT, STATUSTEXT, the telemetry-loss safe loiter and the
//!   envelope guard.
//! - [`autopilot`]: the autopilot profiles behind one interface, [`AutopilotProfile`], one
//!   file each ([`autopilot::px4`]: local setpoints at 20 Hz and OFFBOARD;
//!   [`autopilot::arduplane`]: GUIDED, a reposition point and a speed per decision), with
//!   their ids and `custom_mode` numbers; the one registry of them ([`Autopilot`]).
//! - [`envelope`]: the envelope guard's flight side: setpoints flown through the mission's
//!   airframe envelope, shaping of turns it cannot fly, each vehicle's roll and airspeed
//!   limits read at start-up and the verdict on them.
//! - [`command`]: the command protocol per vehicle (mode entry, arming, resends, ACKs),
//!   autopilot-agnostic.
//! - [`home`]: the map origin's latitude/longitude ([`Home`]) and ArduPilot's conversion.
//! - [`briefing`]: what the computer is told before take-off, and its byte record.
//! - [`brain`]: what decides ([`Brain`]; [`PolicyBrain`] runs a runtime model blob).
//! - [`frame`]: MAVLink 2 framing: a streaming [`frame::Parser`] in a fixed 280-byte buffer
//!   that resynchronises on garbage and never panics, and the encoder of the frames the
//!   computer sends. Message layouts, CRC-extra bytes and (de)serialisers are the `mavlink`
//!   crate's generated `common` dialect, built without `std`.
//! - [`signing`]: MAVLink 2 message signing (SHA-256 from the `sha2` crate, no_std): with a
//!   key in [`Config::signing`] everything the computer sends is signed and every frame it
//!   receives is verified (signature, per-stream replay floor, one-minute window for a new
//!   stream) before it is acted on; refusals are counted by kind in
//!   [`ComputerStats::signing`]. Without a key frames are unsigned and a signed frame's
//!   signature is not checked (docs/spec.md section 9 says what that exposes).
//! - [`protocol`]: the ids and field values of docs/spec.md section 9 and the setpoint
//!   envelope.
//!
//! What it does not do: read a clock (the caller passes `now_us`, and for signing the Unix
//! time at start, or nothing on an MCU without a real-time clock), own a socket or UART,
//! allocate, simulate vehicles or judge the mission (firmware-sim does).
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]

pub mod autopilot;
pub mod brain;
pub mod briefing;
pub mod command;
pub mod computer;
pub mod envelope;
pub mod frame;
pub mod home;
pub mod protocol;
pub mod signing;

pub use autopilot::{Autopilot, AutopilotProfile, Profile};
pub use brain::{Brain, PolicyBrain};
pub use computer::{Briefing, BriefingError, ComputerStats, Config, MissionComputer, VehicleEvent};
pub use home::{Home, HomeError};
pub use protocol::{setpoint_in_envelope, SetpointFields, ENVELOPE_MARGIN_M};
pub use signing::{Refusal, SecretKey, SigningConfig, SigningStats};

/// The `mavlink` crate as this crate uses it (no std, `common` dialect).
pub use mavlink;
