//! The interface every autopilot profile fills in: [`AutopilotProfile`], a table of what the
//! mission computer says to one kind of autopilot and what it expects back, and the
//! [`Autopilot`] handle's lookups in it; [`Profile`], who flies each of the two vehicles.
//!
//! The computer calls only this table ([`crate::computer`]): it holds no `match` on an
//! autopilot. What it does not do: name any autopilot (the files beside it do, and the
//! registry in `autopilot/mod.rs` lists them), keep command state ([`crate::command`]).

use super::Autopilot;
use crate::command::{Cmd, ModeChange};
use crate::envelope::LimitParams;
use crate::home::Home;
use crate::protocol::SetpointFields;
use runtime::Envelope;

/// What the mission computer says to one kind of autopilot and what it expects back.
///
/// One `const PROFILE` of this type per profile file (`autopilot/px4.rs`, ...). Data where a
/// profile differs only by a number, a function where it differs by what it does.
#[derive(Clone, Copy, Debug)]
pub struct AutopilotProfile {
    /// The name the command lines take (`--autopilot`, `MC_AUTOPILOT`) and reports print.
    pub name: &'static str,
    /// Further names [`Autopilot::from_name`] accepts.
    pub aliases: &'static [&'static str],
    /// Expected back: the `HEARTBEAT.autopilot` (`MAV_AUTOPILOT_*`) of a vehicle it flies.
    /// A vehicle that says another one is counted in `autopilot_mismatches` and told once
    /// in STATUSTEXT; the computer goes on speaking this profile.
    pub mav_autopilot: u8,
    /// The `custom_mode` the computer flies the vehicle in (it asks for it again whenever
    /// the vehicle's HEARTBEAT shows another mode, the autopilot's own failsafe included).
    pub flight_mode: u32,
    /// The autopilot's name for [`AutopilotProfile::flight_mode`], as pymavlink's
    /// `mode_string_v10` prints it (tools/tlog_check.py looks for it in the HEARTBEATs).
    pub flight_mode_name: &'static str,
    /// Mode entry: the setpoints streamed before the computer asks for the flight mode
    /// (0: at once).
    pub setpoints_before_mode: u32,
    /// Mode entry: DO_SET_MODE's param2 and param3 for a `custom_mode`, as the autopilot
    /// reads them.
    pub set_mode_params: fn(u32) -> [f32; 2],
    /// Per tick: whether the vehicle gets the current setpoint as
    /// `SET_POSITION_TARGET_LOCAL_NED` every setpoint period.
    pub streams_setpoints: bool,
    /// Per decision: whether what [`AutopilotProfile::decision_commands`] would command for
    /// a setpoint (already inside the envelope itself) lies inside the envelope too. If not,
    /// the envelope guard refuses the decision as one outside it.
    /// `envelope`: the airframe envelope the vehicle is flown in (`None` under `paper`).
    pub commands_in_envelope: fn(f: &SetpointFields, envelope: Option<&Envelope>) -> bool,
    /// Per decision (and per safe-loiter setpoint): the commands that say a new setpoint
    /// `f`, handed to `queue` (at most one per [`crate::command::Slot`]), with `home` the
    /// map origin's latitude/longitude. Nothing when what they would command lies outside
    /// the envelope (a safe-loiter setpoint is not guarded before).
    pub decision_commands: fn(
        f: &SetpointFields,
        home: &Home,
        envelope: Option<&Envelope>,
        queue: &mut dyn FnMut(Cmd),
    ),
    /// At start-up under an airframe envelope: the names of the autopilot's roll limit and
    /// airspeed limits, read with `PARAM_REQUEST_READ` ([`crate::envelope`]).
    pub limit_params: LimitParams,
}

impl AutopilotProfile {
    /// DO_SET_MODE to `custom_mode`, spelled for this autopilot.
    pub fn set_mode(&self, custom_mode: u32) -> ModeChange {
        ModeChange {
            custom_mode,
            params: (self.set_mode_params)(custom_mode),
        }
    }

    /// The mode the computer asks for after `streamed` setpoints: the flight mode, or
    /// `None` while the mode entry waits for the stream.
    pub fn mode_request(&self, streamed: u32) -> Option<ModeChange> {
        (streamed >= self.setpoints_before_mode).then(|| self.set_mode(self.flight_mode))
    }
}

/// Whether two names are the same, in a `const fn`.
const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

impl Autopilot {
    /// The default: the registry's first autopilot.
    pub const DEFAULT: Autopilot = Autopilot::ALL[0];

    /// The name the command lines take (`px4`, `ardupilot`).
    pub const fn name(self) -> &'static str {
        self.profile().name
    }

    /// Parses [`Autopilot::name`] or one of the profile's aliases. A `const fn`, so that a
    /// build-time name (the MCU image's `MC_AUTOPILOT`) is checked by the compiler.
    pub const fn from_name(s: &str) -> Option<Autopilot> {
        let mut i = 0;
        while i < Autopilot::ALL.len() {
            let a = Autopilot::ALL[i];
            let p = a.profile();
            if same(p.name, s) {
                return Some(a);
            }
            let mut k = 0;
            while k < p.aliases.len() {
                if same(p.aliases[k], s) {
                    return Some(a);
                }
                k += 1;
            }
            i += 1;
        }
        None
    }

    /// `HEARTBEAT.autopilot` of a vehicle it flies (`MAV_AUTOPILOT_PX4` = 12,
    /// `MAV_AUTOPILOT_ARDUPILOTMEGA` = 3).
    pub const fn mav_autopilot(self) -> u8 {
        self.profile().mav_autopilot
    }

    /// The `custom_mode` the mission computer flies the vehicle in.
    pub const fn flight_mode(self) -> u32 {
        self.profile().flight_mode
    }

    /// Whether the profile streams `SET_POSITION_TARGET_LOCAL_NED`.
    pub const fn streams_setpoints(self) -> bool {
        self.profile().streams_setpoints
    }
}

impl Default for Autopilot {
    fn default() -> Self {
        Autopilot::DEFAULT
    }
}

/// Who flies each vehicle, and where the map is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Profile {
    /// Recon (system 1) and jammer (system 2).
    pub autopilots: [Autopilot; 2],
    /// The map origin's geodetic position (used by profiles that send latitude/longitude).
    pub home: Home,
}

impl Profile {
    /// Both vehicles flown by `a`, default home.
    pub const fn both(a: Autopilot) -> Profile {
        Profile {
            autopilots: [a, a],
            home: Home::CMAC,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_stay_unique() {
        for &a in Autopilot::ALL {
            assert_eq!(Autopilot::from_name(a.name()), Some(a));
            for alias in a.profile().aliases {
                assert_eq!(Autopilot::from_name(alias), Some(a));
            }
        }
        let mut names: Vec<&str> = Autopilot::ALL
            .iter()
            .flat_map(|a| core::iter::once(a.name()).chain(a.profile().aliases.iter().copied()))
            .collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "a name names one autopilot");
        assert_eq!(
            Autopilot::from_name("ardupilot"),
            Some(Autopilot::ArduPlane)
        );
        assert_eq!(
            Autopilot::from_name("arduplane"),
            Some(Autopilot::ArduPlane)
        );
        assert_eq!(Autopilot::from_name("px4"), Some(Autopilot::Px4));
        assert_eq!(Autopilot::from_name("PX4"), None);
        assert_eq!(Autopilot::from_name(""), None);
        assert_eq!(Autopilot::default(), Autopilot::Px4);
    }

    #[test]
    fn every_profile_waits_only_as_long_as_it_says() {
        for &a in Autopilot::ALL {
            let p = a.profile();
            let want = p.mode_request(p.setpoints_before_mode);
            assert_eq!(want.map(|m| m.custom_mode), Some(a.flight_mode()));
            if p.setpoints_before_mode > 0 {
                assert_eq!(p.mode_request(p.setpoints_before_mode - 1), None);
            }
        }
    }

    #[test]
    fn both_flies_both_vehicles_from_the_default_home() {
        assert_eq!(Profile::both(Autopilot::Px4).home, Home::default());
        assert_eq!(
            Profile::both(Autopilot::ArduPlane).autopilots,
            [Autopilot::ArduPlane; 2]
        );
    }
}
