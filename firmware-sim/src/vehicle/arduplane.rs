//! The simulated ArduPlane (GUIDED): how an ArduPlane vehicle drops horizontal setpoints,
//! answers mode, reposition and change-speed commands, flies its guided point, reports
//! its modes, and names its parameters. Only ArduPlane's behaviour at the MAVLink
//! boundary; the airframe and its L1 guidance law are `super::airframe`, the
//! ground-station protocol `super::ground_station`.
//!
//! It drops horizontal `SET_POSITION_TARGET_LOCAL_NED` (counted as ignored when they come
//! from the mission computer) and flies GUIDED: `MAV_CMD_DO_REPOSITION` (COMMAND_INT only)
//! sets the point its L1 controller ([`super::Airframe::l1_rate`]) flies to and circles,
//! `MAV_CMD_DO_CHANGE_SPEED` its airspeed (`AIRSPEED_CRUISE`). CRUISE holds course at
//! `AIRSPEED_CRUISE`; LOITER circles where it was entered. It has no offboard-loss
//! failsafe: GUIDED just carries on to its point. Modes are ArduPlane's mode numbers
//! (`mission_computer::autopilot::arduplane`).

use super::airframe::{Airframe, Guided, Steer};
use super::autopilot::{valid_latlon, Command, Craft, FlightStack, Verdict};
use super::params::{Field, ParamDef, Params};
use mavlink::dialects::common::{
    MavCmd, MavFrame, MavModeFlag, MavResult, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mission_computer::autopilot::arduplane;
use runtime::Vec2;

/// The ArduPlane vehicle's table, in `param_index` order (ArduPlane 4.5 names and units:
/// `AIRSPEED_MIN` / `AIRSPEED_MAX` were `ARSPD_FBW_MIN` / `ARSPD_FBW_MAX` and
/// `ROLL_LIMIT_DEG` was `LIM_ROLL_CD`, in centidegrees, before 4.5). The paper-era
/// vehicle's turn-rate limit is the airframe's (0.6 rad/s), not a parameter: ArduPlane
/// limits bank angle, which the fixed-wing vehicle flies within `ROLL_LIMIT_DEG`
/// (appended last so the others keep their indices; ArduPilot documents 0..90, the
/// simulation starts at 1 degree because 0 forbids any turn).
pub const PARAMS: [ParamDef; 7] = [
    ParamDef::new(
        "AIRSPEED_MIN",
        "m/s",
        20.0,
        200.0,
        Field::MinAirspeed,
        "slowest airspeed flown",
    ),
    ParamDef::new(
        "AIRSPEED_MAX",
        "m/s",
        50.0,
        250.0,
        Field::MaxAirspeed,
        "fastest airspeed flown",
    ),
    ParamDef::new(
        "AIRSPEED_CRUISE",
        "m/s",
        20.0,
        250.0,
        Field::CruiseAirspeed,
        "airspeed of CRUISE and GUIDED (DO_CHANGE_SPEED sets it)",
    ),
    ParamDef::new(
        "NAVL1_PERIOD",
        "s",
        1.0,
        60.0,
        Field::L1Period,
        "L1 navigation period",
    ),
    ParamDef::new(
        "NAVL1_DAMPING",
        "",
        0.6,
        1.0,
        Field::L1Damping,
        "L1 navigation damping",
    ),
    ParamDef::new(
        "WP_LOITER_RAD",
        "m",
        1.0,
        32767.0,
        Field::LoiterRadius,
        "loiter radius when a command gives none",
    ),
    ParamDef::new(
        "ROLL_LIMIT_DEG",
        "deg",
        1.0,
        90.0,
        Field::RollLimit,
        "maximum bank angle the navigation may demand (fixed-wing vehicle)",
    ),
];

/// An ArduPlane's state: its guided (or loiter) point.
#[derive(Clone, Debug, Default)]
pub(crate) struct ArduPlane {
    /// Where GUIDED or LOITER flies to and circles.
    guided: Option<Guided>,
}

impl ArduPlane {
    /// The mode number in param2; set_mode fails for a number it does not have (and here
    /// for the modes not simulated).
    fn set_mode(&mut self, c: &Command, craft: Craft<'_>) -> MavResult {
        use MavResult as R;
        let mode = c.params[1] as u32;
        match mode {
            _ if !c.custom_mode_enabled() => R::MAV_RESULT_FAILED,
            arduplane::CRUISE => {
                *craft.mode = mode;
                self.guided = None;
                R::MAV_RESULT_ACCEPTED
            }
            // Entering GUIDED (or LOITER) sets the point to where it is.
            arduplane::GUIDED | arduplane::LOITER => {
                if *craft.mode != mode {
                    self.guided = Some(Guided {
                        to: craft.pos,
                        radius_m: 0.0,
                        ccw: false,
                    });
                }
                *craft.mode = mode;
                R::MAV_RESULT_ACCEPTED
            }
            _ => R::MAV_RESULT_FAILED,
        }
    }

    /// handle_command_int_do_reposition: only as COMMAND_INT (COMMAND_LONG falls through
    /// to the common handler: UNSUPPORTED).
    fn reposition(&mut self, c: &Command, craft: Craft<'_>) -> MavResult {
        use MavResult as R;
        let Some((frame, x, y, z)) = c.int else {
            return R::MAV_RESULT_UNSUPPORTED;
        };
        use MavFrame as F;
        #[allow(deprecated)]
        let global = matches!(
            frame,
            F::MAV_FRAME_GLOBAL
                | F::MAV_FRAME_GLOBAL_RELATIVE_ALT
                | F::MAV_FRAME_GLOBAL_INT
                | F::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                | F::MAV_FRAME_GLOBAL_TERRAIN_ALT
                | F::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
        );
        if !valid_latlon(x, y) || !z.is_finite() || z.abs() > 83_000.0 || !global {
            return R::MAV_RESULT_DENIED;
        }
        let p = c.params;
        let change_mode = (p[1] as i32) & 1 == 1;
        if !(change_mode || *craft.mode == arduplane::GUIDED) {
            return R::MAV_RESULT_FAILED;
        }
        *craft.mode = arduplane::GUIDED;
        self.guided = Some(Guided {
            to: craft.local_km(x, y),
            radius_m: if p[2].is_finite() { p[2].abs() } else { 0.0 },
            ccw: p[3] != 0.0,
        });
        *craft.accepted += 1;
        R::MAV_RESULT_ACCEPTED
    }

    /// Only in GUIDED or AUTO (or AVOID_ADSB); the speed is taken when within
    /// AIRSPEED_MIN..AIRSPEED_MAX, and ACCEPTED is the answer either way
    /// (do_change_speed ignores an out-of-range speed without failing).
    fn change_speed(c: &Command, craft: Craft<'_>) -> MavResult {
        if !matches!(*craft.mode, arduplane::GUIDED | arduplane::AUTO) {
            return MavResult::MAV_RESULT_FAILED;
        }
        let (kind, v) = (c.params[0], c.params[1]);
        let pr = *craft.params;
        if (kind == 0.0 || kind == 1.0)
            && v.is_finite()
            && (pr.min_airspeed_mps..=pr.max_airspeed_mps).contains(&v)
        {
            craft.params.cruise_airspeed_mps = v;
        }
        MavResult::MAV_RESULT_ACCEPTED
    }
}

impl FlightStack for ArduPlane {
    /// CRUISE: it holds course until the mission computer takes it over.
    fn start_mode(&self) -> u32 {
        arduplane::CRUISE
    }

    fn params(&self) -> &'static [ParamDef] {
        &PARAMS
    }

    /// ArduPlane's `base_mode()`: CRUISE is stabilised, the modes it navigates are guided.
    fn mode_flags(&self, custom_mode: u32) -> MavModeFlag {
        let stabilize = MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        match custom_mode {
            arduplane::CRUISE => stabilize,
            _ => MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED | stabilize,
        }
    }

    /// ArduPlane acts on SET_POSITION_TARGET_LOCAL_NED only in GUIDED, only in
    /// MAV_FRAME_LOCAL_OFFSET_NED, and then only on the altitude
    /// (ArduPlane/GCS_Mavlink.cpp): the horizontal setpoint is dropped.
    fn setpoint(
        &mut self,
        _d: &SET_POSITION_TARGET_LOCAL_NED_DATA,
        from_companion: bool,
    ) -> Verdict {
        if from_companion {
            Verdict::Ignored
        } else {
            Verdict::Rejected
        }
    }

    fn command(&mut self, c: &Command, craft: Craft<'_>) -> MavResult {
        match c.id {
            // In flight, not forced: ArduPlane refuses to disarm.
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => MavResult::MAV_RESULT_FAILED,
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode(c, craft),
            MavCmd::MAV_CMD_DO_REPOSITION => self.reposition(c, craft),
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => ArduPlane::change_speed(c, craft),
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// CRUISE holds course at `AIRSPEED_CRUISE`; GUIDED and LOITER fly the L1 controller
    /// to their point and circle it, at the same speed. The paper-era vehicle turns at the
    /// L1 rate within the airframe's turn-rate limit; the fixed-wing one banks
    /// `atan(a / g)` for L1's lateral acceleration within `ROLL_LIMIT_DEG`, on a circle no
    /// tighter than that limit flies.
    fn steer(&self, mode: u32, air: &Airframe, wind: Vec2, p: &Params) -> Steer {
        let speed = p
            .cruise_airspeed_mps
            .clamp(p.min_airspeed_mps, p.max_airspeed_mps);
        if air.envelope.is_some() {
            let bank = match (mode, self.guided) {
                (arduplane::GUIDED | arduplane::LOITER, Some(g)) => {
                    let radius = if g.radius_m > 0.0 {
                        g.radius_m
                    } else {
                        p.loiter_radius_m
                    };
                    let (period, damping) = (p.l1_period_s, p.l1_damping);
                    air.l1_point_bank(&g, radius, wind, period, damping, p.roll_limit_rad)
                }
                _ => 0.0,
            };
            return Steer::Bank {
                bank_rad: bank,
                airspeed_mps: speed,
            };
        }
        let rate = match (mode, self.guided) {
            (arduplane::GUIDED | arduplane::LOITER, Some(g)) => air.l1_rate(&g, wind, p),
            _ => 0.0,
        };
        Steer::Fly { rate, speed }
    }

    fn guided(&self) -> Option<Guided> {
        self.guided
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::fixtures::level;
    use mission_computer::Home;

    /// `c` answered by `s` in `mode` at (50, 50) km; the mode after it.
    fn answer(s: &mut ArduPlane, mode: u32, p: &mut Params, c: &Command) -> (MavResult, u32) {
        let (mut mode, mut accepted) = (mode, 0);
        let craft = Craft {
            mode: &mut mode,
            params: p,
            accepted: &mut accepted,
            pos: Vec2::new(50.0, 50.0),
            home: Home::default(),
            setpoint_age_s: 0.0,
        };
        (s.command(c, craft), mode)
    }

    fn long(id: MavCmd, p1: f32, p2: f32) -> Command {
        Command {
            id,
            params: [p1, p2, 0.0, 0.0, 0.0, 0.0, 0.0],
            int: None,
        }
    }

    #[test]
    fn guided_is_entered_where_it_is_and_cruise_forgets_the_point() {
        let (mut s, mut p) = (ArduPlane::default(), Params::named(&PARAMS));
        let guided = long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, arduplane::GUIDED as f32);
        let r = answer(&mut s, arduplane::CRUISE, &mut p, &guided);
        assert_eq!(r, (MavResult::MAV_RESULT_ACCEPTED, arduplane::GUIDED));
        assert_eq!(s.guided().unwrap().to, Vec2::new(50.0, 50.0));
        // Already in GUIDED: the point stays where a reposition put it.
        s.guided = Some(Guided {
            to: Vec2::new(60.0, 60.0),
            radius_m: 0.0,
            ccw: false,
        });
        answer(&mut s, arduplane::GUIDED, &mut p, &guided);
        assert_eq!(s.guided().unwrap().to, Vec2::new(60.0, 60.0));
        let cruise = long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, arduplane::CRUISE as f32);
        let r = answer(&mut s, arduplane::GUIDED, &mut p, &cruise);
        assert_eq!(r, (MavResult::MAV_RESULT_ACCEPTED, arduplane::CRUISE));
        assert_eq!(s.guided(), None);
        // Without the custom-mode flag: FAILED, nothing changes.
        let plain = long(MavCmd::MAV_CMD_DO_SET_MODE, 0.0, arduplane::GUIDED as f32);
        let r = answer(&mut s, arduplane::CRUISE, &mut p, &plain);
        assert_eq!(r, (MavResult::MAV_RESULT_FAILED, arduplane::CRUISE));
    }

    #[test]
    fn an_out_of_range_speed_is_accepted_and_not_taken() {
        let (mut s, mut p) = (ArduPlane::default(), Params::named(&PARAMS));
        let fast = long(MavCmd::MAV_CMD_DO_CHANGE_SPEED, 0.0, 300.0);
        let r = answer(&mut s, arduplane::GUIDED, &mut p, &fast);
        assert_eq!(r.0, MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(p.cruise_airspeed_mps, 125.0);
        let throttle = long(MavCmd::MAV_CMD_DO_CHANGE_SPEED, 2.0, 80.0);
        answer(&mut s, arduplane::GUIDED, &mut p, &throttle);
        assert_eq!(p.cruise_airspeed_mps, 125.0, "speed type 2 is throttle");
        let disarm = long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0);
        let r = answer(&mut s, arduplane::GUIDED, &mut p, &disarm);
        assert_eq!(r.0, MavResult::MAV_RESULT_FAILED);
    }

    #[test]
    fn cruise_flies_straight_at_the_cruise_speed_within_the_limits() {
        let s = ArduPlane::default();
        let mut p = Params::named(&PARAMS);
        p.cruise_airspeed_mps = 240.0;
        let air = level(0.0, 125.0);
        let wind = Vec2::new(0.0, 0.0);
        let steer = s.steer(arduplane::CRUISE, &air, wind, &p);
        assert_eq!(
            steer,
            Steer::Fly {
                rate: 0.0,
                speed: 200.0
            }
        );
        // GUIDED without a point (none yet) also flies straight.
        assert_eq!(s.steer(arduplane::GUIDED, &air, wind, &p), steer);
    }

    #[test]
    fn setpoints_are_dropped_and_only_the_mission_computers_counted_as_ignored() {
        let mut s = ArduPlane::default();
        let d = SET_POSITION_TARGET_LOCAL_NED_DATA::default();
        assert_eq!(s.setpoint(&d, true), Verdict::Ignored);
        assert_eq!(s.setpoint(&d, false), Verdict::Rejected);
        let flags = |m| s.mode_flags(m);
        assert_eq!(
            flags(arduplane::CRUISE),
            MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        );
        assert!(flags(arduplane::GUIDED).contains(MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED));
    }
}
