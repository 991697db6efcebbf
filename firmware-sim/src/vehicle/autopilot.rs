//! The interface each simulated autopilot implements ([`FlightStack`]): how that
//! autopilot's vehicle starts, names its parameters, reports its modes, takes or drops
//! setpoints, answers flight commands, watches for a lost stream and steers its airframe
//! each physics step. Also what those answers act on ([`Craft`], the vehicle state shared
//! by every autopilot) and the shape a flight command arrives in ([`Command`]).
//!
//! It holds no autopilot's logic (that is `super::px4`, `super::arduplane`), no MAVLink
//! framing and no ground-station protocol (`super::ground_station`); which autopilot a
//! vehicle has is chosen in one place, `super::stack_of`.

use super::airframe::{Airframe, Guided, Steer, Target};
use super::params::{ParamDef, Params};
use super::streams::StreamDef;
use mavlink::dialects::common::{
    MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mission_computer::Home;
use runtime::Vec2;

/// What an autopilot does with a `SET_POSITION_TARGET_LOCAL_NED` addressed to its vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// Taken: the vehicle counts it and restarts its stream clock.
    Accepted,
    /// Refused: wrong sender, frame, mask or values (counted as rejected).
    Rejected,
    /// From the mission computer, but this autopilot does not act on it (counted as ignored).
    Ignored,
}

/// A flight command from the mission computer, as `COMMAND_LONG` or `COMMAND_INT` carried it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Command {
    /// The command.
    pub id: MavCmd,
    /// `COMMAND_LONG` params 1..7; `COMMAND_INT` params 1..4, then zeros.
    pub params: [f32; 7],
    /// `COMMAND_INT`'s frame and x, y, z (`None` for `COMMAND_LONG`).
    pub int: Option<(MavFrame, i32, i32, f32)>,
}

impl Command {
    /// `DO_SET_MODE`'s param1 has `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`: the mode is in the
    /// autopilot's own numbers (both autopilots refuse a mode change without it).
    pub fn custom_mode_enabled(&self) -> bool {
        (self.params[0] as u32) & 1 == 1
    }
}

/// Whether a latitude and longitude (1e-7 degree) are on the earth.
pub(crate) fn valid_latlon(lat_e7: i32, lon_e7: i32) -> bool {
    lat_e7.abs() <= 900_000_000 && lon_e7.abs() <= 1_800_000_000
}

/// The vehicle state an autopilot's answers read and change (the rest of the vehicle is
/// its airframe's and its links').
#[derive(Debug)]
pub(crate) struct Craft<'a> {
    /// `HEARTBEAT.custom_mode` of the mode it flies in.
    pub mode: &'a mut u32,
    /// The parameters it flies with.
    pub params: &'a mut Params,
    /// Setpoints or repositions accepted.
    pub accepted: &'a mut u64,
    /// Where it is, km.
    pub pos: Vec2,
    /// The map origin's latitude/longitude.
    pub home: Home,
    /// Time since the last accepted setpoint (or since the vehicle was made), s.
    pub setpoint_age_s: f32,
}

impl Craft<'_> {
    /// The local point, km (x east, y north), of a latitude and longitude (1e-7 degree).
    pub fn local_km(&self, lat_e7: i32, lon_e7: i32) -> Vec2 {
        let (n, e) = self.home.to_local(lat_e7, lon_e7);
        Vec2::new(e / 1000.0, n / 1000.0)
    }
}

/// How one autopilot's vehicle answers and flies: one implementation per autopilot, its
/// state (setpoint, hold or guided point, failsafe) inside it.
pub(crate) trait FlightStack: std::fmt::Debug + Send + Sync + CloneStack {
    /// `HEARTBEAT.custom_mode` it starts in, the mode that holds course until the mission
    /// computer takes the vehicle over.
    fn start_mode(&self) -> u32;

    /// Its parameter table, in `param_index` order.
    fn params(&self) -> &'static [ParamDef];

    /// What it streams to a ground station unasked, and at which default rates.
    fn streams(&self) -> &'static [StreamDef];

    /// `HEARTBEAT.base_mode` flags of `custom_mode` as this autopilot sets them, beyond
    /// `CUSTOM_MODE_ENABLED` and `SAFETY_ARMED` (which every autopilot sets in flight).
    fn mode_flags(&self, custom_mode: u32) -> MavModeFlag;

    /// A setpoint addressed to this vehicle, from the mission computer or not.
    fn setpoint(&mut self, d: &SET_POSITION_TARGET_LOCAL_NED_DATA, from_companion: bool)
        -> Verdict;

    /// A flight command from the mission computer on the mission link (never from a
    /// ground station), answered as this autopilot answers it. Arming in flight is
    /// accepted before it gets here.
    fn command(&mut self, c: &Command, craft: Craft<'_>) -> MavResult;

    /// Checks the setpoint stream before a physics interval and says what changes
    /// (a failsafe entered or left); nothing by default (no stream failsafe).
    fn watch(&mut self, craft: Craft<'_>) -> Option<MavMessage> {
        let _ = craft;
        None
    }

    /// What it asks of the airframe for the next physics step in `mode`.
    fn steer(&self, mode: u32, air: &Airframe, wind: Vec2, p: &Params) -> Steer;

    /// The setpoint it tracks, if it tracks setpoints.
    fn target(&self) -> Option<Target> {
        None
    }

    /// The guided (or loiter) point it flies to, if it flies to one.
    fn guided(&self) -> Option<Guided> {
        None
    }

    /// Whether it is in its stream-loss failsafe.
    fn in_failsafe(&self) -> bool {
        false
    }
}

/// Cloning a boxed [`FlightStack`] (each vehicle owns its autopilot's state).
pub(crate) trait CloneStack {
    /// A boxed copy.
    fn clone_stack(&self) -> Box<dyn FlightStack>;
}

impl<T: FlightStack + Clone + 'static> CloneStack for T {
    fn clone_stack(&self) -> Box<dyn FlightStack> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn FlightStack> {
    fn clone(&self) -> Self {
        self.clone_stack()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn long(param1: f32) -> Command {
        Command {
            id: MavCmd::MAV_CMD_DO_SET_MODE,
            params: [param1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            int: None,
        }
    }

    #[test]
    fn custom_mode_flag_is_bit_zero_of_param1() {
        assert!(long(1.0).custom_mode_enabled());
        assert!(long(129.0).custom_mode_enabled());
        assert!(!long(0.0).custom_mode_enabled());
        assert!(!long(128.0).custom_mode_enabled());
    }

    #[test]
    fn latitude_and_longitude_are_bounded_by_the_earth() {
        assert!(valid_latlon(900_000_000, -1_800_000_000));
        assert!(!valid_latlon(900_000_001, 0));
        assert!(!valid_latlon(0, 1_800_000_001));
    }

    #[test]
    fn local_km_is_east_north_of_home() {
        let (mut mode, mut params, mut accepted) = (0, Params::default(), 0);
        let home = Home::default();
        let craft = Craft {
            mode: &mut mode,
            params: &mut params,
            accepted: &mut accepted,
            pos: Vec2::new(0.0, 0.0),
            home,
            setpoint_age_s: 0.0,
        };
        let (lat, lon) = home.to_global(3_000.0, 50_000.0);
        let p = craft.local_km(lat, lon);
        assert!((p - Vec2::new(50.0, 3.0)).norm() < 1e-4, "{p:?}");
    }
}
