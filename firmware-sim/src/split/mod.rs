//! Split mode: `firmware-sim vehicles --listen ADDR` and `firmware-sim companion --connect
//! ADDR` in two processes, MAVLink 2 over UDP (framing and decoding by the `mavlink` crate,
//! plain non-blocking `std` sockets so that the source address of every datagram is known),
//! like a companion computer next to a SITL autopilot. Both processes take their flight
//! (`firmware_sim::sim::Flight`) from the same flags as `run` and their own from one group
//! ([`session`]), talk to their peer through one kind of socket end ([`peer`]), and fly one
//! real-time loop ([`realtime`]: pacing, draining, sending, tlog streaming, speed-up,
//! duration limit) with their own side plugged in: the vehicles ([`vehicles`]: physics, the
//! judge) or the mission computer ([`companion`]: decisions, its clock slaved to the
//! vehicles').
//!
//! # Pairing (docs/spec.md section 9)
//!
//! Both processes bind loopback addresses by default; any other address needs
//! `--allow-remote`. The vehicles pair with one mission computer: the address given by
//! `--companion ADDR`, or else the first address that sends a CRC-valid frame with the
//! mission computer's ids (1/191). They answer only that address; datagrams from any other
//! address are counted (`foreign_datagrams`) and ignored. The companion accepts datagrams
//! only from the address it connects to (the vehicles), counts the rest, and ends the
//! mission only on the recon's (1/1) `MISSION END` STATUSTEXT as the mission computer queued
//! it (the computer keeps STATUSTEXT from the vehicles' ids only).
//!
//! # Clocks
//!
//! The vehicles are the master clock: it starts when they pair, and each process paces the
//! same 50 ms tick to the wall clock, sped up by `--speedup`, with absolute deadlines and
//! non-blocking sockets (a socket read timeout has the kernel's jiffy granularity, 4-10 ms
//! per empty read, which capped `--speedup 10` at about 3x). The companion sets its clock
//! from the vehicles' `time_boot_ms` and keeps it slaved to them: when it runs more than two
//! ticks ahead of their newest telemetry it waits, when it falls a tick behind it skips
//! ahead, so the drift stays within about two ticks while telemetry flows. Both report the
//! drift they saw in their JSON (`drift_max_ms`, `drift_p99_ms`). Real time, so not byte-reproducible.
//!
//! # Logs
//!
//! `--tlog` on either side is streamed: every frame received from the peer and every frame
//! sent (the vehicles' as they went on the wire, their link's faults applied; the
//! companion's as it handed them to its link), appended once per tick, so a killed process
//! leaves a readable log up to its last tick. The judge (vehicle side) prints the mission
//! report.
//!
//! # Signing
//!
//! `--signing-key FILE` on both sides signs both directions (the vehicles with the
//! `mavlink` crate's signing, the companion with the mission computer's); the companion's
//! hello heartbeats are signed too, and with a key the vehicles pair only with an address
//! that answers a fresh challenge ([`pairing`]: a signed `TIMESYNC` nonce echoed, signed):
//! a valid signature alone, which a recording of an earlier run also has, pairs with nobody.

mod companion;
mod pairing;
mod peer;
mod realtime;
mod session;
mod vehicles;

pub use companion::{companion, CompanionArgs};
pub use vehicles::{vehicles, VehiclesArgs};
