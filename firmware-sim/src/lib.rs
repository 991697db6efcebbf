//! `firmware-sim`: a SITL-style MAVLink mission loop that any MAVLink tool can follow.
//!
//! Telemetry in, MAVLink 2 setpoints out, over a real transport, with the faults real links
//! have. Layers, top-down:
//!
//! - [`wire`]: docs/spec.md section 9 as code: ids, message builders that set every field, framing
//!   and a datagram decoder that never panics.
//! - [`computer`]: what a shell needs from a mission computer ([`computer::Companion`]) and
//!   [`computer::HostComputer`], a thin std adapter (`handle(frame, now)`, `poll(now) ->
//!   frames`) around the one mission computer, the `no_std` `mission-computer` crate (the
//!   same code the MCU image runs): tracks, decisions through the runtime's encoder and a
//!   [`brain::Brain`], setpoints.
//! - [`brain`]: the policy (a runtime model blob, the embedded default) and a test brain.
//! - [`vehicle`], [`fleet`]: simulated fixed-wing vehicles (airframe, one simulated autopilot
//!   per file, parameters, ground-station answers, telemetry) in their environment;
//!   [`judge`]: the judge that scores the mission on their true positions.
//! - [`link`]: in-memory and UDP (`mavlink` crate) transports, seeded fault injection.
//! - [`tlog`]: the `.tlog` format.
//! - [`signing`]: MAVLink 2 signing: the key file, and the vehicles' end of a signed link on
//!   the `mavlink` crate's own implementation (the mission computer uses its `no_std` one).
//! - [`answer_budget`]: answers to a ground station paced by the bytes it sends (at most 4
//!   bytes out per byte in over a second), so that the vehicles are no reflector.
//! - [`pil`]: processor in the loop: the mission computer on QEMU `mps2-an386` over its UARTs.
//! - [`view`]: the mission in a browser (live or from a `.tlog`) and as GeoJSON.
//! - [`sim`]: a run's configuration ([`sim::Flight`]) and the lock-step (or real-time) shell
//!   that flies it in one process ([`sim::fly`]). The binary adds the two-process split mode
//!   (vehicles and companion over UDP, real time), configured by the same [`sim::Flight`].
//!
//! Nothing below [`sim`] reads a clock or an OS random source: time and seeds
//! are passed in. The one exception is signing, whose timestamps are a time by definition
//! (docs/spec.md section 9): [`computer::HostComputer`] reads the wall clock for its signing
//! clock, and the vehicles' signing stamps from the system clock.
//!
//! Scenarios, the judge's metrics and atomic writes come from the `world` crate, not from
//! `trainer`: firmware-sim builds without the learning stack.

pub mod answer_budget;
pub mod brain;
pub mod computer;
pub mod fleet;
pub mod judge;
pub mod link;
pub mod pil;
pub mod signing;
pub mod sim;
pub mod tlog;
pub mod vehicle;
pub mod view;
pub mod wire;

/// The `mavlink` crate as this crate uses it (common dialect), for tests and tools.
pub use mavlink;
