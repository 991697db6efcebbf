//! The simulated PX4 (fixed-wing, OFFBOARD): how a PX4 vehicle takes setpoints, answers
//! mode and reposition commands, falls back when the stream stops, reports its modes, and
//! names its parameters. Only PX4's behaviour at the MAVLink boundary; the airframe it
//! steers is `super::airframe`, the ground-station protocol `super::ground_station`.
//!
//! It accepts `SET_POSITION_TARGET_LOCAL_NED` only from the mission computer (system 1,
//! component 191), addressed to itself (target component 1 or 0), in `MAV_FRAME_LOCAL_NED`
//! with type_mask 0x0DC0 and finite, in-envelope values; everything else is counted as
//! rejected and ignored. It flies them only in OFFBOARD, which `MAV_CMD_DO_SET_MODE`
//! enters only while they stream; without a valid setpoint for `COM_OF_LOSS_T`
//! ([`FAILSAFE_S`] by default) in OFFBOARD it falls back to Position mode (`COM_OBL_RC_ACT`
//! 0: heading and speed held), says so in STATUSTEXT (once per outage) and keeps Position
//! mode until it is asked for OFFBOARD again. `MAV_CMD_DO_REPOSITION` puts it in Hold,
//! orbiting the point. Modes are PX4's `custom_mode` encodings
//! (`mission_computer::autopilot::px4`).

use super::airframe::{bank_for, Airframe, Guided, Steer, Target};
use super::autopilot::{valid_latlon, Command, Craft, FlightStack, Verdict};
use super::params::{Field, ParamDef, Params, DEFAULTS};
use crate::wire::{self, SETPOINT_TYPE_MASK};
use mavlink::dialects::common::{
    MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult, MavSeverity,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mission_computer::autopilot::px4;
use runtime::mission::{ALTITUDE_KM, MAP_KM};
use runtime::Vec2;

/// A vehicle without a valid setpoint for this long holds heading and speed, s (default of
/// `COM_OF_LOSS_T`).
pub const FAILSAFE_S: f32 = DEFAULTS.failsafe_s;
/// Setpoints farther than this outside the map are refused, m.
pub const SETPOINT_MARGIN_M: f32 = 20_000.0;
/// Setpoint speeds above this are refused, m/s.
pub const SETPOINT_MAX_SPEED_MPS: f32 = 250.0;

/// The PX4 vehicle's table, in `param_index` order (PX4 names and units; ranges and
/// defaults of PX4's parameter reference for the last three, appended so that the first
/// four keep their indices). `FW_Y_RMAX` limits the turns of the paper-era vehicle only;
/// the fixed-wing vehicle banks within `FW_R_LIM` and steers with NPFG's period and
/// damping instead.
pub const PARAMS: [ParamDef; 7] = [
    ParamDef::new(
        "COM_OF_LOSS_T",
        "s",
        0.1,
        60.0,
        Field::FailsafeS,
        "setpoint-stream loss time before the failsafe (OFFBOARD -> Position mode)",
    ),
    ParamDef::new(
        "FW_AIRSPD_MIN",
        "m/s",
        20.0,
        200.0,
        Field::MinAirspeed,
        "slowest airspeed flown (commanded speeds are clamped to it)",
    ),
    ParamDef::new(
        "FW_AIRSPD_MAX",
        "m/s",
        50.0,
        250.0,
        Field::MaxAirspeed,
        "fastest airspeed flown (commanded speeds are clamped to it)",
    ),
    ParamDef::new(
        "FW_Y_RMAX",
        "deg/s",
        5.0,
        90.0,
        Field::MaxTurnRate,
        "turn (yaw) rate limit (the paper-era vehicle only)",
    ),
    ParamDef::new(
        "FW_R_LIM",
        "deg",
        35.0,
        65.0,
        Field::RollLimit,
        "maximum roll angle the guidance may demand (fixed-wing vehicle)",
    )
    .defaulting(50.0),
    ParamDef::new(
        "NPFG_PERIOD",
        "s",
        1.0,
        100.0,
        Field::NpfgPeriod,
        "lateral guidance period (fixed-wing vehicle)",
    ),
    ParamDef::new(
        "NPFG_DAMPING",
        "",
        0.1,
        1.0,
        Field::NpfgDamping,
        "lateral guidance damping ratio (fixed-wing vehicle)",
    ),
];

/// A PX4's state: the setpoint it tracks, its Hold point, its failsafe.
#[derive(Clone, Debug, Default)]
pub(crate) struct Px4 {
    /// The last accepted setpoint.
    target: Option<Target>,
    /// Where Hold orbits, km (set on entering Hold).
    hold: Vec2,
    /// In the offboard-loss failsafe.
    failsafe: bool,
}

impl Px4 {
    /// Whether PX4 would enter OFFBOARD now: a valid setpoint within `COM_OF_LOSS_T`.
    fn offboard_signal(craft: &Craft<'_>) -> bool {
        *craft.accepted > 0 && craft.setpoint_age_s < craft.params.failsafe_s
    }

    /// PX4 Commander: main mode in param2, sub mode in param3; a mode whose checks fail
    /// (OFFBOARD without a live setpoint stream) is TEMPORARILY_REJECTED.
    fn set_mode(&mut self, c: &Command, craft: Craft<'_>) -> MavResult {
        use MavResult as R;
        let mode = px4::custom_mode(c.params[1] as u8, c.params[2] as u8);
        match mode {
            _ if !c.custom_mode_enabled() => R::MAV_RESULT_TEMPORARILY_REJECTED,
            px4::OFFBOARD if Px4::offboard_signal(&craft) => {
                *craft.mode = mode;
                R::MAV_RESULT_ACCEPTED
            }
            px4::POSCTL => {
                *craft.mode = mode;
                R::MAV_RESULT_ACCEPTED
            }
            px4::HOLD => {
                *craft.mode = mode;
                self.hold = craft.pos;
                R::MAV_RESULT_ACCEPTED
            }
            _ => R::MAV_RESULT_TEMPORARILY_REJECTED,
        }
    }

    /// PX4 reposition: Hold at the point (COMMAND_INT or COMMAND_LONG, degrees in
    /// param5/6 for the latter).
    fn reposition(&mut self, c: &Command, craft: Craft<'_>) -> MavResult {
        let (lat, lon) = match c.int {
            Some((_, x, y, _)) => (x, y),
            None => (
                (f64::from(c.params[4]) * 1e7) as i32,
                (f64::from(c.params[5]) * 1e7) as i32,
            ),
        };
        if !valid_latlon(lat, lon) {
            return MavResult::MAV_RESULT_DENIED;
        }
        self.hold = craft.local_km(lat, lon);
        *craft.mode = px4::HOLD;
        MavResult::MAV_RESULT_ACCEPTED
    }
}

impl Px4 {
    /// The fixed-wing PX4's guidance: OFFBOARD tracks the line through the setpoint along
    /// its velocity with the L1 law at `NPFG_PERIOD` and `NPFG_DAMPING` (NPFG's period and
    /// damping mean what L1's do; NPFG's wind-feasibility and track-error-bound logic is
    /// not modelled) at the setpoint's speed within `FW_AIRSPD_MIN..FW_AIRSPD_MAX`; a
    /// setpoint at rest (the safe loiter) and Hold orbit their point on the tightest circle
    /// the roll limit allows, at `FW_AIRSPD_MIN`; Position mode holds wings level and the
    /// airspeed. The lateral acceleration becomes a bank `atan(a / g)` within `FW_R_LIM`.
    fn steer_bank(&self, mode: u32, air: &Airframe, wind: Vec2, p: &Params) -> Steer {
        let (lim, slow) = (p.roll_limit_rad, p.min_airspeed_mps);
        let orbit = |to: Vec2| {
            let g = Guided {
                to,
                radius_m: 0.0,
                ccw: false,
            };
            let bank = air.l1_point_bank(&g, 0.0, wind, p.npfg_period_s, p.npfg_damping, lim);
            Steer::Bank {
                bank_rad: bank,
                airspeed_mps: slow,
            }
        };
        match (mode, self.target) {
            (px4::OFFBOARD, Some(t)) if t.vel.norm() > 1e-3 => {
                let a = air.l1_track_accel(&t, wind, p.npfg_period_s, p.npfg_damping);
                Steer::Bank {
                    bank_rad: bank_for(a, lim),
                    airspeed_mps: t.vel.norm().clamp(slow, p.max_airspeed_mps),
                }
            }
            (px4::OFFBOARD, Some(t)) => orbit(t.pos),
            (px4::HOLD, _) => orbit(self.hold),
            _ => Steer::Bank {
                bank_rad: 0.0,
                airspeed_mps: air.airspeed_mps,
            },
        }
    }
}

impl FlightStack for Px4 {
    /// Position mode: it flies straight until OFFBOARD.
    fn start_mode(&self) -> u32 {
        px4::POSCTL
    }

    fn params(&self) -> &'static [ParamDef] {
        &PARAMS
    }

    /// PX4 commander's `get_mavlink_mode_state`: OFFBOARD and the AUTO modes are guided
    /// and auto, the manual modes (Position) take manual input.
    fn mode_flags(&self, custom_mode: u32) -> MavModeFlag {
        let guided = MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        match custom_mode {
            px4::OFFBOARD | px4::HOLD => guided | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED,
            _ => guided | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
        }
    }

    fn setpoint(
        &mut self,
        d: &SET_POSITION_TARGET_LOCAL_NED_DATA,
        from_companion: bool,
    ) -> Verdict {
        let vals = [d.x, d.y, d.z, d.vx, d.vy, d.vz];
        let finite = vals.iter().all(|v| v.is_finite());
        let in_envelope = finite
            && d.x > -SETPOINT_MARGIN_M
            && d.x < MAP_KM * 1000.0 + SETPOINT_MARGIN_M
            && d.y > -SETPOINT_MARGIN_M
            && d.y < MAP_KM * 1000.0 + SETPOINT_MARGIN_M
            && (d.z + ALTITUDE_KM * 1000.0).abs() < 1000.0
            && (d.vx * d.vx + d.vy * d.vy).sqrt() <= SETPOINT_MAX_SPEED_MPS
            && d.vz.abs() < 50.0;
        let ok = from_companion
            && (d.target_component == wire::AUTOPILOT_COMPID || d.target_component == 0)
            && d.coordinate_frame == MavFrame::MAV_FRAME_LOCAL_NED
            && d.type_mask.bits() == SETPOINT_TYPE_MASK
            && in_envelope;
        if !ok {
            return Verdict::Rejected;
        }
        self.target = Some(Target {
            pos: Vec2::new(d.y / 1000.0, d.x / 1000.0),
            vel: Vec2::new(d.vy, d.vx),
        });
        Verdict::Accepted
    }

    fn command(&mut self, c: &Command, craft: Craft<'_>) -> MavResult {
        match c.id {
            // In flight, not forced: PX4 refuses to disarm.
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => MavResult::MAV_RESULT_DENIED,
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode(c, craft),
            MavCmd::MAV_CMD_DO_REPOSITION => self.reposition(c, craft),
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// A stream silent for `COM_OF_LOSS_T` in OFFBOARD: Position mode, said once; a valid
    /// setpoint again ends the failsafe (the mode stays Position).
    fn watch(&mut self, craft: Craft<'_>) -> Option<MavMessage> {
        let limit = craft.params.failsafe_s;
        let stale = craft.setpoint_age_s >= limit;
        if stale && !self.failsafe && *craft.mode == px4::OFFBOARD {
            self.failsafe = true;
            *craft.mode = px4::POSCTL;
            Some(wire::statustext(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("FAILSAFE no setpoint {limit}s: holding heading+speed"),
            ))
        } else if !stale && self.failsafe {
            self.failsafe = false;
            Some(wire::statustext(
                MavSeverity::MAV_SEVERITY_NOTICE,
                "setpoints restored",
            ))
        } else {
            None
        }
    }

    /// OFFBOARD flies the setpoint, Hold orbits the hold point, Position mode (and any
    /// other) holds course and speed; a fixed-wing vehicle through its lateral guidance
    /// ([`Px4::steer_bank`]).
    fn steer(&self, mode: u32, air: &Airframe, wind: Vec2, p: &Params) -> Steer {
        if air.envelope.is_some() {
            return self.steer_bank(mode, air, wind, p);
        }
        match mode {
            px4::OFFBOARD => Steer::Track(self.target),
            px4::HOLD => Steer::Track(Some(Target {
                pos: self.hold,
                vel: Vec2::new(0.0, 0.0),
            })),
            _ => Steer::Track(None),
        }
    }

    fn target(&self) -> Option<Target> {
        self.target
    }

    fn in_failsafe(&self) -> bool {
        self.failsafe
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::fixtures::{
        ack_of, ask, command_long, frame_from, level, offboard, param_set, px4_vehicle, sp_to,
    };
    use crate::vehicle::{Channel, Vehicle};
    use crate::wire::decode_datagram;

    #[test]
    fn only_the_mission_computer_is_obeyed() {
        let mut v = px4_vehicle(2);
        assert!(
            !v.handle(&frame_from(255, 190, sp_to(2)), 0),
            "a GCS is not obeyed"
        );
        assert!(
            !v.handle(&frame_from(1, 1, sp_to(2)), 0),
            "the other autopilot neither"
        );
        assert_eq!(v.rejected, 2);
        assert!(
            !v.handle(&frame_from(1, 191, sp_to(1)), 0),
            "addressed to the recon"
        );
        assert_eq!(v.rejected, 2, "the partner's setpoints are not counted");
        assert!(v.handle(&frame_from(1, 191, sp_to(2)), 0));
        assert_eq!(v.target().unwrap().pos, Vec2::new(50.2, 50.0));
    }

    #[test]
    fn wrong_frame_mask_or_values_are_refused() {
        let mut v = px4_vehicle(1);
        let mut bad = Vec::new();
        for k in 0..4 {
            let MavMessage::SET_POSITION_TARGET_LOCAL_NED(mut d) = sp_to(1) else {
                unreachable!()
            };
            match k {
                0 => d.coordinate_frame = MavFrame::MAV_FRAME_GLOBAL,
                1 => d.type_mask = Default::default(),
                2 => d.x = f32::NAN,
                _ => d.vx = 1e6,
            }
            bad.push(MavMessage::SET_POSITION_TARGET_LOCAL_NED(d));
        }
        for m in bad {
            assert!(!v.handle(&frame_from(1, 191, m), 0));
        }
        assert_eq!((v.rejected, v.accepted), (4, 0));
    }

    #[test]
    fn com_of_loss_t_moves_the_failsafe_and_fw_y_rmax_the_turn_rate() {
        let mut v = Vehicle::new(1, level(0.3, 125.0), 0);
        ask(&mut v, param_set(1, "COM_OF_LOSS_T", 1.5)).unwrap();
        offboard(&mut v, 0);
        assert!(v.advance(0, 1_000_000, Vec2::new(0.0, 0.0)).is_empty());
        let said = v.advance(1_000_000, 1_500_000, Vec2::new(0.0, 0.0));
        assert!(v.in_failsafe(), "failsafe after 1.5 s");
        let text = decode_datagram(&said[0]).frames.remove(0);
        let MavMessage::STATUSTEXT(t) = &text.msg else {
            panic!()
        };
        assert!(wire::statustext_str(t).contains("1.5s"));
        // The turn-rate limit.
        let mut p = Params::named(&PARAMS);
        p.set("FW_Y_RMAX", 10.0).unwrap();
        let mut a = level(0.0, 100.0);
        let behind = Target {
            pos: Vec2::new(40.0, 50.0),
            vel: Vec2::new(-100.0, 0.0),
        };
        for _ in 0..300 {
            a.step(Some(behind), Vec2::new(0.0, 0.0), 0.01, &p);
        }
        assert!((a.turn_rate.abs() - 10f32.to_radians()).abs() < 1e-3);
    }

    #[test]
    fn failsafe_after_three_seconds_holds_heading_and_speed() {
        let mut v = Vehicle::new(1, level(0.3, 125.0), 0);
        offboard(&mut v, 0);
        assert!(v.advance(0, 2_000_000, Vec2::new(0.0, 0.0)).is_empty());
        let said = v.advance(2_000_000, 3_000_000, Vec2::new(0.0, 0.0));
        assert_eq!(said.len(), 1);
        assert!(v.in_failsafe());
        let (psi, speed) = (v.air.psi, v.air.airspeed_mps);
        v.air.turn_rate = 0.0;
        assert!(v
            .advance(3_000_000, 5_000_000, Vec2::new(0.0, 0.0))
            .is_empty());
        assert!((v.air.psi - psi).abs() < 1e-6 && (v.air.airspeed_mps - speed).abs() < 1e-4);
        // A valid setpoint ends the failsafe, and it says so.
        assert!(v.handle(&frame_from(1, 191, sp_to(1)), 5_000_000));
        assert_eq!(
            v.advance(5_000_000, 5_050_000, Vec2::new(0.0, 0.0)).len(),
            1
        );
        assert!(!v.in_failsafe());
    }

    #[test]
    fn reposition_holds_at_the_point_and_orbits_it() {
        let mut v = px4_vehicle(1);
        let (lat, lon) = v.home.to_global(52_000.0, 50_000.0); // 2 km north
        let mut m = command_long(MavCmd::MAV_CMD_DO_REPOSITION, -1.0);
        if let MavMessage::COMMAND_LONG(d) = &mut m {
            d.param5 = (f64::from(lat) * 1e-7) as f32;
            d.param6 = (f64::from(lon) * 1e-7) as f32;
        }
        let out = v
            .request_at(&frame_from(1, 191, m), Channel::Link, 0)
            .unwrap();
        let ack = decode_datagram(&out[0]).frames.remove(0);
        assert_eq!(ack_of(&ack).1, 0, "ACCEPTED");
        assert_eq!(v.mode, px4::HOLD);
        for k in 0..1200u64 {
            v.advance(k * 50_000, (k + 1) * 50_000, Vec2::new(0.0, 0.0));
        }
        let d = (v.air.pos - Vec2::new(50.0, 52.0)).norm();
        assert!(d < 0.6, "orbits the hold point: {d} km from it");
        // Off the earth: denied, nothing changes.
        let mut bad = command_long(MavCmd::MAV_CMD_DO_REPOSITION, -1.0);
        if let MavMessage::COMMAND_LONG(d) = &mut bad {
            d.param5 = 95.0;
        }
        let out = v
            .request_at(&frame_from(1, 191, bad), Channel::Link, 0)
            .unwrap();
        let ack = decode_datagram(&out[0]).frames.remove(0);
        assert_eq!(ack_of(&ack).1, MavResult::MAV_RESULT_DENIED as u8);
    }

    #[test]
    fn mode_flags_follow_commander() {
        let s = Px4::default();
        let auto = MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
        let manual = MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
        assert!(s.mode_flags(px4::OFFBOARD).contains(auto));
        assert!(s.mode_flags(px4::HOLD).contains(auto));
        assert!(s.mode_flags(px4::POSCTL).contains(manual));
        assert!(!s.mode_flags(px4::POSCTL).contains(auto));
    }
}
