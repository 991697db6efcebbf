//! Autopilot profiles: how one policy decision is said to each kind of autopilot, and what
//! the computer expects back.
//!
//! The policy decides a turn and a speed per vehicle once per decision period; what goes on
//! the wire depends on the autopilot flying that vehicle (docs/autopilots.md has the
//! sources each profile follows). [`AutopilotProfile`] is the interface: mode entry, what
//! is sent per decision and per tick, what is expected back. Each autopilot fills it in,
//! with its ids and `custom_mode` numbers, in its own file:
//!
//! - [`px4`]: PX4 fixed-wing in OFFBOARD, local position + velocity setpoints at 20 Hz.
//! - [`arduplane`]: ArduPlane in GUIDED, a reposition point and a speed per decision.
//!
//! The registry below is the one list of autopilots; [`write_json`] exports it for
//! `tools/tlog_check.py`. A new autopilot is a new file here and one line in the registry
//! (docs/architecture.md, "A new autopilot profile").
//!
//! What it does not do: keep command state or resend ([`crate::command`]), stream, time or
//! guard anything ([`crate::computer`]), simulate vehicles (firmware-sim).

mod export;
mod profile;

pub use export::write_json;
pub use profile::{AutopilotProfile, Profile};

/// Declares each listed profile file as a module and [`Autopilot`] with one variant per
/// entry, in order (the first is the default).
macro_rules! registry {
    ($($(#[$doc:meta])* $variant:ident => $file:ident,)+) => {
        $(pub mod $file;)+

        /// Which autopilot flies a vehicle: one variant per registered profile.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Autopilot {
            $($(#[$doc])* $variant,)+
        }

        impl Autopilot {
            /// Every autopilot, in the registry's order.
            pub const ALL: &'static [Autopilot] = &[$(Autopilot::$variant),+];

            /// Its profile: everything the computer says to it and expects back.
            pub const fn profile(self) -> &'static AutopilotProfile {
                match self {
                    $(Autopilot::$variant => &$file::PROFILE,)+
                }
            }
        }
    };
}

registry! {
    /// PX4 fixed-wing in OFFBOARD: local position + velocity setpoints (the default).
    Px4 => px4,
    /// ArduPlane in GUIDED: a reposition point per decision plus speed changes.
    ArduPlane => arduplane,
}
