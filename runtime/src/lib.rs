//! The mission core that flies: `no_std`, no allocation, fixed buffers.
//!
//! This crate is linked twice: by the host trainer (which builds its environment on it) and
//! by the mission computer in firmware. Everything both must agree on lives here and only
//! here, so training and flight cannot drift apart:
//!
//! - [`geometry`]: 2-D vectors, angle wrapping, rays against circles and the map edge.
//! - [`threat`]: radars and the SAM site, their nominal and effective radii, and
//!   [`threat::Suppression`] by the jammer.
//! - [`kinematics`]: paper eq. 1: the command envelope, the step length, [`Uav::advance`],
//!   and [`kinematics::clamp_unit`], the one sanitiser of the unit box.
//! - [`airframe`]: how an action flies one decision: [`airframe::Airframe::Paper`] (eq. 1
//!   bit for bit) or a fixed-wing [`airframe::Envelope`] (bank-limited coordinated turns,
//!   roll lag, airspeed and acceleration limits), on a per-UAV [`airframe::FlightState`].
//! - [`mission`]: the mission rules of `docs/spec.md` sections 1, 3 and 4 as pure functions over a
//!   [`mission::MissionState`]: exposure, track, dwell and the episode-end order.
//! - [`sensor`]: the onboard emitter sensor and [`sensor::Knowledge`], the briefed plus
//!   sensed threats the observation is built from (the rules judge the truth).
//! - [`observation`]: the one observation encoder ([`observation::encode`]), its layout,
//!   bounds and [`observation::ENCODER_VERSION`].
//! - [`action`]: decoding the policy's four numbers into heading/speed commands and
//!   MAVLink-ready position + velocity setpoints.
//! - [`model`]: the model blob format, its validating loader [`Policy::from_bytes`] and
//!   f32 / int8 inference ([`Policy::act`]).
//!
//! The modules point one way (`tools/import-cycles` checks it): `geometry` at the bottom,
//! then `threat` and `kinematics`, then `airframe`, then `mission` and `action`, then
//! `sensor`, then `observation`, then `model`.
//!
//! It does not own files, sockets, clocks, randomness or training: time, seeds and bytes
//! are passed in by the caller.
#![cfg_attr(not(test), no_std)]

pub mod action;
pub mod airframe;
pub mod geometry;
pub mod kinematics;
pub mod mission;
pub mod model;
pub mod observation;
pub mod sensor;
pub mod threat;

pub use action::{Action, Setpoint};
pub use airframe::{Airframe, Envelope, FlightState};
pub use geometry::Vec2;
pub use kinematics::{Command, Uav};
pub use mission::{MissionState, Outcome, StepEvents};
pub use model::{LoadError, Policy};
pub use observation::{encode, Observation, ENCODER_VERSION, OBS_DIM};
pub use sensor::Knowledge;
pub use threat::{Suppression, Threat, ThreatKind, ThreatMap, ThreatRules, ThreatScene};
