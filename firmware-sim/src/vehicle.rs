//! Simulated fixed-wing vehicles: a deliberately imperfect autopilot that tracks position +
//! velocity setpoints, and its MAVLink face (heartbeat, telemetry, setpoint acceptance,
//! failsafe). Sans-IO like the mission computer: frames and time in, frames out.
//!
//! # Dynamics (differ from the trainer's ideal kinematics on purpose)
//!
//! The trainer turns up to 45 degrees and changes speed instantly once per second. This
//! autopilot instead, integrated every [`PHYSICS_DT_S`]:
//! - steers toward a carrot [`CARROT_M`] beyond the setpoint position along the setpoint
//!   velocity (so it converges onto the commanded track), with a heading gain of
//!   [`HEADING_GAIN`] per second, turn rate limited to [`MAX_TURN_RATE`] rad/s (about 34 deg/s,
//!   below the trainer's 45 deg per decision), and a roll lag: the turn rate follows its
//!   command with time constant [`TURN_LAG_S`];
//! - flies at the setpoint speed (norm of the velocity), clamped to
//!   [`MIN_AIRSPEED_MPS`]..[`MAX_AIRSPEED_MPS`], reached with a first-order lag of
//!   [`SPEED_LAG_S`];
//! - is pushed by a constant wind (ground velocity = air velocity + wind) if one is set;
//! - holds altitude (down = -5000 m).
//!
//! # MAVLink face: a PX4 or an ArduPlane (docs/autopilots.md)
//!
//! A PX4 vehicle accepts `SET_POSITION_TARGET_LOCAL_NED` only from the mission computer
//! (system 1, component 191), addressed to itself (target component 1 or 0), in
//! MAV_FRAME_LOCAL_NED with type_mask 0x0DC0 and finite, in-envelope values; everything else
//! is counted in [`Vehicle::rejected`] and ignored. It flies them only in OFFBOARD, which
//! `MAV_CMD_DO_SET_MODE` enters only while they stream; without a valid setpoint for
//! [`FAILSAFE_S`] in OFFBOARD it falls back to Position mode (heading and speed held) and
//! says so in STATUSTEXT (once per outage). An ArduPlane vehicle drops horizontal setpoints
//! ([`Vehicle::ignored`]) and flies GUIDED: `MAV_CMD_DO_REPOSITION` (COMMAND_INT) sets the
//! point its L1-style controller ([`Airframe::l1_rate`]) flies to and circles,
//! `MAV_CMD_DO_CHANGE_SPEED` its airspeed. Both report their mode in `HEARTBEAT.custom_mode`
//! as the real autopilot encodes it, and answer flight commands only from the mission
//! computer on the mission link.
//!
//! # Ground-station face
//!
//! [`Vehicle::request`] answers what a ground station asks on connecting, as ArduPlane and
//! PX4 do: the parameter protocol over [`crate::params`] (whose values the dynamics and the
//! failsafe use), `AUTOPILOT_VERSION` on `MAV_CMD_REQUEST_MESSAGE` (148) and
//! `MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`, a `COMMAND_ACK` for every `COMMAND_LONG` /
//! `COMMAND_INT` (`UNSUPPORTED` for the commands it does not act on), and `MISSION_COUNT` 0
//! for `MISSION_REQUEST_LIST` (no mission stored). Requests never steer: nothing in them
//! reaches the setpoint path. Each answer goes out on the channel the request came in on,
//! with that channel's own sequence numbers (a real autopilot numbers each link apart), so
//! a ground station on the `--gcs` mirror does not change one byte of the mission link.

use crate::params::{ParamError, Params};
use crate::wire::{self, Frame, COMPANION_COMPID, COMPANION_SYSID, SETPOINT_TYPE_MASK};
use mavlink::dialects::common::{
    MavCmd, MavFrame, MavMessage, MavParamType, MavProtocolCapability, MavResult, MavSeverity,
    AUTOPILOT_VERSION_DATA, FILE_TRANSFER_PROTOCOL_DATA, PARAM_VALUE_DATA,
};
use mavlink::Message;
use mission_computer::autopilot::{arduplane, px4};
use mission_computer::{Autopilot, Home};
use runtime::geometry::wrap_angle;
use runtime::mission::{ALTITUDE_KM, MAP_KM};
use runtime::Vec2;

/// Physics integration step, s.
pub const PHYSICS_DT_S: f32 = 0.01;
/// Largest turn rate, rad/s (default of `FW_Y_RMAX`).
pub const MAX_TURN_RATE: f32 = crate::params::DEFAULTS.max_turn_rate;
/// Heading error to turn-rate gain, 1/s.
pub const HEADING_GAIN: f32 = 2.0;
/// Roll lag: time constant of the turn rate, s.
pub const TURN_LAG_S: f32 = 0.3;
/// Speed response time constant, s.
pub const SPEED_LAG_S: f32 = 1.5;
/// Slowest airspeed the autopilot flies, m/s (default of `FW_AIRSPD_MIN`).
pub const MIN_AIRSPEED_MPS: f32 = crate::params::DEFAULTS.min_airspeed_mps;
/// Fastest airspeed, m/s (default of `FW_AIRSPD_MAX`).
pub const MAX_AIRSPEED_MPS: f32 = crate::params::DEFAULTS.max_airspeed_mps;
/// Lead of the steering carrot beyond the setpoint along its velocity, m.
pub const CARROT_M: f32 = 150.0;
/// A vehicle without a valid setpoint for this long holds heading and speed, s (default of
/// `COM_OF_LOSS_T`).
pub const FAILSAFE_S: f32 = crate::params::DEFAULTS.failsafe_s;
/// Setpoints farther than this outside the map are refused, m.
pub const SETPOINT_MARGIN_M: f32 = 20_000.0;
/// Setpoint speeds above this are refused, m/s.
pub const SETPOINT_MAX_SPEED_MPS: f32 = 250.0;

/// The physical state of one aircraft (truth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Airframe {
    /// Position, km (x east, y north).
    pub pos: Vec2,
    /// Heading of the air velocity, rad from +x counter-clockwise.
    pub psi: f32,
    /// Airspeed, m/s.
    pub airspeed_mps: f32,
    /// Current turn rate, rad/s (counter-clockwise positive).
    pub turn_rate: f32,
}

/// Where the autopilot is steering.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    /// Setpoint position, km.
    pub pos: Vec2,
    /// Setpoint velocity (east, north), m/s.
    pub vel: Vec2,
}

impl Airframe {
    /// Ground velocity (east, north), m/s.
    pub fn ground_velocity(&self, wind: Vec2) -> Vec2 {
        Vec2::from_heading(self.psi) * self.airspeed_mps + wind
    }

    /// Integrates `dt` seconds toward `target` (or straight and level at the current speed
    /// without one), within the airspeed and turn-rate limits of `p`.
    pub fn step(&mut self, target: Option<Target>, wind: Vec2, dt: f32, p: &Params) {
        let (rate_cmd, speed_cmd) = match target {
            Some(t) => {
                let speed = t.vel.norm();
                let lead = if speed > 1e-3 {
                    t.vel * (CARROT_M / 1000.0 / speed)
                } else {
                    Vec2::new(0.0, 0.0)
                };
                let to = t.pos + lead - self.pos;
                let rate = if to.norm() > 1e-6 {
                    let err = wrap_angle(to.heading() - self.psi);
                    (HEADING_GAIN * err).clamp(-p.max_turn_rate, p.max_turn_rate)
                } else {
                    0.0
                };
                (rate, speed.clamp(p.min_airspeed_mps, p.max_airspeed_mps))
            }
            None => (0.0, self.airspeed_mps),
        };
        self.fly(rate_cmd, speed_cmd, wind, dt);
    }

    /// Integrates `dt` seconds of a commanded turn rate (rad/s, already within the limit)
    /// and airspeed, through the roll and speed lags.
    pub fn fly(&mut self, rate_cmd: f32, speed_cmd: f32, wind: Vec2, dt: f32) {
        self.turn_rate += (rate_cmd - self.turn_rate) * (dt / TURN_LAG_S).min(1.0);
        self.psi = wrap_angle(self.psi + self.turn_rate * dt);
        self.airspeed_mps += (speed_cmd - self.airspeed_mps) * (dt / SPEED_LAG_S).min(1.0);
        let v = self.ground_velocity(wind);
        self.pos = self.pos + v * (dt / 1000.0);
    }
}

/// ArduPlane's guided point (GUIDED, LOITER): fly to it, then circle it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guided {
    /// The point, km.
    pub to: Vec2,
    /// Loiter radius, m (0: `WP_LOITER_RAD`).
    pub radius_m: f32,
    /// Circle counter-clockwise (DO_REPOSITION param4 non-zero), else clockwise.
    pub ccw: bool,
}

impl Airframe {
    /// The turn rate ArduPlane's L1 controller (`libraries/AP_L1_Control`, `update_loiter`)
    /// commands toward guided point `g`, within the airframe's turn-rate limit.
    ///
    /// L1 distance = damping * period * ground speed / pi, gain `4 * damping^2`. Farther
    /// than the loiter radius plus L1 from the point it captures: lateral acceleration
    /// `gain * v^2 / L1 * sin(nu)`, `nu` the angle from the ground track to the point
    /// (clamped to +-90 degrees), i.e. it turns onto the bearing to the point. Closer it
    /// circles: the centripetal rate of the circle plus the same gain on the error to a
    /// course that converges on the circle (a simpler form of L1's circle tracking). The
    /// radius is at least the tightest circle the airframe can fly (airspeed over the
    /// turn-rate limit).
    pub fn l1_rate(&self, g: &Guided, wind: Vec2, p: &Params) -> f32 {
        use std::f32::consts::FRAC_PI_2;
        let v = self.ground_velocity(wind);
        let gs = v.norm().max(1.0);
        let l1 = (p.l1_damping * p.l1_period_s * gs / std::f32::consts::PI).max(1.0);
        let k = 4.0 * p.l1_damping * p.l1_damping;
        let to = (g.to - self.pos) * 1000.0;
        let dist = to.norm();
        let radius = if g.radius_m > 0.0 {
            g.radius_m
        } else {
            p.loiter_radius_m
        };
        let r = radius.max(1.05 * self.airspeed_mps / p.max_turn_rate);
        let rate = if dist > r + l1 {
            let nu = wrap_angle(to.heading() - v.heading()).clamp(-FRAC_PI_2, FRAC_PI_2);
            k * gs / l1 * nu.sin()
        } else {
            let around = (self.pos - g.to).heading();
            let dir = if g.ccw { 1.0 } else { -1.0 };
            // Tangent, turned toward the circle by the radial error over half L1.
            let course = around + dir * (FRAC_PI_2 + ((dist - r) / (0.5 * l1)).atan());
            dir * gs / r + k * gs / l1 * wrap_angle(course - v.heading())
        };
        rate.clamp(-p.max_turn_rate, p.max_turn_rate)
    }
}

/// One simulated vehicle: airframe, autopilot state and MAVLink endpoint.
#[derive(Clone, Debug)]
pub struct Vehicle {
    /// System id (1 recon, 2 jammer).
    pub sysid: u8,
    /// The true state.
    pub air: Airframe,
    target: Option<Target>,
    last_valid_us: u64,
    failsafe: bool,
    seq: u8,
    gcs_seq: u8,
    /// The parameters it flies with (settable with PARAM_SET).
    pub params: Params,
    /// Ground-station requests answered.
    pub answered: u64,
    /// Setpoints (PX4) or repositions (ArduPlane) accepted.
    pub accepted: u64,
    /// Frames refused (wrong source, wrong target, wrong frame or mask, bad values).
    pub rejected: u64,
    /// Setpoints from the mission computer its autopilot does not act on (ArduPlane:
    /// horizontal SET_POSITION_TARGET_*), dropped as the real one drops them.
    pub ignored: u64,
    /// Who flies it.
    pub autopilot: Autopilot,
    /// The map origin's latitude/longitude (for commands that carry them).
    pub home: Home,
    /// `HEARTBEAT.custom_mode` of the mode it flies in.
    pub mode: u32,
    /// PX4 Hold point, km.
    hold: Vec2,
    /// ArduPlane guided (or loiter) point.
    guided: Option<Guided>,
}

/// A frame to send: from this vehicle, with its sequence number.
pub type Outgoing = Vec<u8>;

/// Where a frame came from and its answer goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// The link to the mission computer (in split mode: the paired address).
    Link,
    /// The ground-station mirror (`--gcs`): requests answered, nothing obeyed.
    Gcs,
}

/// The commands that steer: acted on only from the mission computer on the mission link.
const FLIGHT_COMMANDS: [MavCmd; 5] = [
    MavCmd::MAV_CMD_DO_SET_MODE,
    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
    MavCmd::MAV_CMD_DO_REPOSITION,
    MavCmd::MAV_CMD_DO_CHANGE_SPEED,
    MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
];

fn valid_latlon(lat_e7: i32, lon_e7: i32) -> bool {
    lat_e7.abs() <= 900_000_000 && lon_e7.abs() <= 1_800_000_000
}

/// `AUTOPILOT_VERSION`'s message id, as `MAV_CMD_REQUEST_MESSAGE` names it in param1.
pub const AUTOPILOT_VERSION_ID: u32 = 148;
/// `COMMAND_ACK`'s and `MISSION_COUNT`'s message ids (sent from raw payloads: their
/// extension fields).
const COMMAND_ACK_ID: u32 = 77;
const MISSION_COUNT_ID: u32 = 44;

impl Vehicle {
    /// A PX4 vehicle at `air` in Position mode (it flies straight until OFFBOARD).
    pub fn new(sysid: u8, air: Airframe, now_us: u64) -> Vehicle {
        Vehicle::flown_by(sysid, air, now_us, Autopilot::Px4, Home::default())
    }

    /// A vehicle at `air` flown by `autopilot`, in the mode that autopilot holds course
    /// in (PX4 Position, ArduPlane CRUISE) until the mission computer takes it over.
    pub fn flown_by(
        sysid: u8,
        air: Airframe,
        now_us: u64,
        autopilot: Autopilot,
        home: Home,
    ) -> Vehicle {
        Vehicle {
            sysid,
            air,
            target: None,
            last_valid_us: now_us,
            failsafe: false,
            seq: 0,
            gcs_seq: 0,
            params: Params::for_autopilot(autopilot),
            answered: 0,
            accepted: 0,
            rejected: 0,
            ignored: 0,
            autopilot,
            home,
            mode: match autopilot {
                Autopilot::Px4 => px4::POSCTL,
                Autopilot::ArduPlane => arduplane::CRUISE,
            },
            hold: air.pos,
            guided: None,
        }
    }

    /// The ArduPlane guided (or loiter) point, if any.
    pub fn guided(&self) -> Option<Guided> {
        self.guided
    }

    /// Whether the vehicle is holding heading and speed for lack of setpoints.
    pub fn in_failsafe(&self) -> bool {
        self.failsafe
    }

    /// The setpoint being tracked, if any.
    pub fn target(&self) -> Option<Target> {
        self.target
    }

    /// Handles one received frame. Returns whether it was an accepted setpoint.
    pub fn handle(&mut self, f: &Frame, now_us: u64) -> bool {
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = &f.msg else {
            // Heartbeats and anything else addressed to nobody in particular: no effect.
            if wire::source(&f.header) != Some((COMPANION_SYSID, COMPANION_COMPID)) {
                self.rejected += u64::from(f.msg.target_system_id() == Some(self.sysid));
            }
            return false;
        };
        if d.target_system != self.sysid {
            return false; // for the other vehicle: not ours to count
        }
        let from_companion = wire::source(&f.header) == Some((COMPANION_SYSID, COMPANION_COMPID));
        if self.autopilot == Autopilot::ArduPlane {
            // ArduPlane acts on SET_POSITION_TARGET_LOCAL_NED only in GUIDED, only in
            // MAV_FRAME_LOCAL_OFFSET_NED, and then only on the altitude
            // (ArduPlane/GCS_Mavlink.cpp): the horizontal setpoint is dropped.
            if from_companion {
                self.ignored += 1;
            } else {
                self.rejected += 1;
            }
            return false;
        }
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
            self.rejected += 1;
            return false;
        }
        self.target = Some(Target {
            pos: Vec2::new(d.y / 1000.0, d.x / 1000.0),
            vel: Vec2::new(d.vy, d.vx),
        });
        self.last_valid_us = now_us;
        self.accepted += 1;
        true
    }

    /// Integrates physics from `from_us` to `to_us` and returns failsafe announcements.
    ///
    /// PX4: OFFBOARD flies the setpoint; a stream silent for `COM_OF_LOSS_T` in OFFBOARD
    /// switches to Position mode (`COM_OBL_RC_ACT` 0: hold course and speed), which it
    /// keeps until it is asked for OFFBOARD again; Hold orbits its hold point. ArduPlane:
    /// CRUISE holds course at `AIRSPEED_CRUISE`, GUIDED and LOITER fly the L1 controller to
    /// their point and circle it; it has no offboard-loss failsafe (GUIDED just carries on).
    pub fn advance(&mut self, from_us: u64, to_us: u64, wind: Vec2) -> Vec<Outgoing> {
        let mut out = Vec::new();
        if self.autopilot == Autopilot::Px4 {
            let limit = self.params.failsafe_s;
            let stale = to_us.saturating_sub(self.last_valid_us) as f32 * 1e-6 >= limit;
            if stale && !self.failsafe && self.mode == px4::OFFBOARD {
                self.failsafe = true;
                self.mode = px4::POSCTL;
                out.push(self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("FAILSAFE no setpoint {limit}s: holding heading+speed"),
                ));
            } else if !stale && self.failsafe {
                self.failsafe = false;
                out.push(self.text(MavSeverity::MAV_SEVERITY_NOTICE, "setpoints restored"));
            }
        }
        let steps = ((to_us.saturating_sub(from_us)) as f32 * 1e-6 / PHYSICS_DT_S).round() as u32;
        let p = self.params;
        match (self.autopilot, self.mode, self.guided) {
            (Autopilot::Px4, px4::OFFBOARD, _) => {
                for _ in 0..steps {
                    self.air.step(self.target, wind, PHYSICS_DT_S, &p);
                }
            }
            (Autopilot::Px4, px4::HOLD, _) => {
                let hold = Target {
                    pos: self.hold,
                    vel: Vec2::new(0.0, 0.0),
                };
                for _ in 0..steps {
                    self.air.step(Some(hold), wind, PHYSICS_DT_S, &p);
                }
            }
            (Autopilot::ArduPlane, arduplane::GUIDED | arduplane::LOITER, Some(g)) => {
                let speed = p
                    .cruise_airspeed_mps
                    .clamp(p.min_airspeed_mps, p.max_airspeed_mps);
                for _ in 0..steps {
                    let rate = self.air.l1_rate(&g, wind, &p);
                    self.air.fly(rate, speed, wind, PHYSICS_DT_S);
                }
            }
            (Autopilot::ArduPlane, _, _) => {
                let speed = p
                    .cruise_airspeed_mps
                    .clamp(p.min_airspeed_mps, p.max_airspeed_mps);
                for _ in 0..steps {
                    self.air.fly(0.0, speed, wind, PHYSICS_DT_S);
                }
            }
            // Position mode (and anything else): course and speed held.
            _ => {
                for _ in 0..steps {
                    self.air.step(None, wind, PHYSICS_DT_S, &p);
                }
            }
        }
        out
    }

    /// Whether PX4 would enter OFFBOARD now: a valid setpoint within `COM_OF_LOSS_T`.
    fn offboard_signal(&self, now_us: u64) -> bool {
        self.accepted > 0
            && now_us.saturating_sub(self.last_valid_us) as f32 * 1e-6 < self.params.failsafe_s
    }

    fn guided_here(&self) -> Guided {
        Guided {
            to: self.air.pos,
            radius_m: 0.0,
            ccw: false,
        }
    }

    /// A flight command from the mission computer (`long`: COMMAND_LONG params 1..7;
    /// `int`: COMMAND_INT's frame and x, y, z), as the vehicle's autopilot answers it.
    fn fly_command(
        &mut self,
        cmd: MavCmd,
        p: [f32; 7],
        int: Option<(MavFrame, i32, i32, f32)>,
        now_us: u64,
    ) -> MavResult {
        use MavCmd as C;
        use MavResult as R;
        let custom = (p[0] as u32) & 1 == 1;
        match (self.autopilot, cmd) {
            (_, C::MAV_CMD_COMPONENT_ARM_DISARM) if p[0] == 1.0 => R::MAV_RESULT_ACCEPTED,
            // In flight, not forced: PX4 and ArduPlane both refuse to disarm.
            (Autopilot::Px4, C::MAV_CMD_COMPONENT_ARM_DISARM) => R::MAV_RESULT_DENIED,
            (Autopilot::ArduPlane, C::MAV_CMD_COMPONENT_ARM_DISARM) => R::MAV_RESULT_FAILED,
            // PX4 Commander: main mode in param2, sub mode in param3; a mode whose checks
            // fail (OFFBOARD without a live setpoint stream) is TEMPORARILY_REJECTED.
            (Autopilot::Px4, C::MAV_CMD_DO_SET_MODE) => {
                let mode = px4::custom_mode(p[1] as u8, p[2] as u8);
                match mode {
                    _ if !custom => R::MAV_RESULT_TEMPORARILY_REJECTED,
                    px4::OFFBOARD if self.offboard_signal(now_us) => {
                        self.mode = mode;
                        R::MAV_RESULT_ACCEPTED
                    }
                    px4::POSCTL => {
                        self.mode = mode;
                        R::MAV_RESULT_ACCEPTED
                    }
                    px4::HOLD => {
                        self.mode = mode;
                        self.hold = self.air.pos;
                        R::MAV_RESULT_ACCEPTED
                    }
                    _ => R::MAV_RESULT_TEMPORARILY_REJECTED,
                }
            }
            // PX4 reposition: Hold at the point (COMMAND_INT or COMMAND_LONG, degrees in
            // param5/6 for the latter).
            (Autopilot::Px4, C::MAV_CMD_DO_REPOSITION) => {
                let (lat, lon) = match int {
                    Some((_, x, y, _)) => (x, y),
                    None => (
                        (f64::from(p[4]) * 1e7) as i32,
                        (f64::from(p[5]) * 1e7) as i32,
                    ),
                };
                if !valid_latlon(lat, lon) {
                    return R::MAV_RESULT_DENIED;
                }
                let (n, e) = self.home.to_local(lat, lon);
                self.hold = Vec2::new(e / 1000.0, n / 1000.0);
                self.mode = px4::HOLD;
                R::MAV_RESULT_ACCEPTED
            }
            // ArduPlane: the mode number in param2; set_mode fails for a number it does
            // not have (and here for the modes not simulated).
            (Autopilot::ArduPlane, C::MAV_CMD_DO_SET_MODE) => {
                let mode = p[1] as u32;
                match mode {
                    _ if !custom => R::MAV_RESULT_FAILED,
                    arduplane::CRUISE => {
                        self.mode = mode;
                        self.guided = None;
                        R::MAV_RESULT_ACCEPTED
                    }
                    // Entering GUIDED (or LOITER) sets the point to where it is.
                    arduplane::GUIDED | arduplane::LOITER => {
                        if self.mode != mode {
                            self.guided = Some(self.guided_here());
                        }
                        self.mode = mode;
                        R::MAV_RESULT_ACCEPTED
                    }
                    _ => R::MAV_RESULT_FAILED,
                }
            }
            // handle_command_int_do_reposition: only as COMMAND_INT (COMMAND_LONG falls
            // through to the common handler: UNSUPPORTED).
            (Autopilot::ArduPlane, C::MAV_CMD_DO_REPOSITION) => {
                let Some((frame, x, y, z)) = int else {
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
                let change_mode = (p[1] as i32) & 1 == 1;
                if !(change_mode || self.mode == arduplane::GUIDED) {
                    return R::MAV_RESULT_FAILED;
                }
                let (n, e) = self.home.to_local(x, y);
                self.mode = arduplane::GUIDED;
                self.guided = Some(Guided {
                    to: Vec2::new(e / 1000.0, n / 1000.0),
                    radius_m: if p[2].is_finite() { p[2].abs() } else { 0.0 },
                    ccw: p[3] != 0.0,
                });
                self.accepted += 1;
                R::MAV_RESULT_ACCEPTED
            }
            // Only in GUIDED or AUTO (or AVOID_ADSB); the speed is taken when within
            // AIRSPEED_MIN..AIRSPEED_MAX, and ACCEPTED is the answer either way
            // (do_change_speed ignores an out-of-range speed without failing).
            (Autopilot::ArduPlane, C::MAV_CMD_DO_CHANGE_SPEED) => {
                if !matches!(self.mode, arduplane::GUIDED | arduplane::AUTO) {
                    return R::MAV_RESULT_FAILED;
                }
                let (kind, v) = (p[0], p[1]);
                let pr = self.params;
                if (kind == 0.0 || kind == 1.0)
                    && v.is_finite()
                    && (pr.min_airspeed_mps..=pr.max_airspeed_mps).contains(&v)
                {
                    self.params.cruise_airspeed_mps = v;
                }
                R::MAV_RESULT_ACCEPTED
            }
            _ => R::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// The next frame from this vehicle on the mission link.
    pub fn frame(&mut self, msg: &MavMessage) -> Outgoing {
        self.frame_on(msg, Channel::Link)
    }

    fn next_header(&mut self, ch: Channel) -> mavlink::MavHeader {
        let seq = match ch {
            Channel::Link => &mut self.seq,
            Channel::Gcs => &mut self.gcs_seq,
        };
        let h = wire::header(self.sysid, wire::AUTOPILOT_COMPID, *seq);
        *seq = seq.wrapping_add(1);
        h
    }

    fn frame_on(&mut self, msg: &MavMessage, ch: Channel) -> Outgoing {
        let h = self.next_header(ch);
        wire::encode(h, msg)
    }

    fn raw_on(&mut self, msg_id: u32, payload: &[u8], ch: Channel) -> Outgoing {
        let h = self.next_header(ch);
        // Both ids are in the common dialect and the payloads are short: always encodes.
        wire::encode_payload(h, msg_id, payload).unwrap_or_default()
    }

    fn param_value(&mut self, index: u16, ch: Channel) -> Outgoing {
        let def = self.params.table()[usize::from(index)];
        let msg = MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: self.params.get(index).unwrap_or(f32::NAN),
            param_count: self.params.count(),
            param_index: index,
            param_id: def.name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        self.frame_on(&msg, ch)
    }

    fn autopilot_version(&mut self, ch: Channel) -> Outgoing {
        let v = |s: &str| s.parse::<u32>().unwrap_or(0).min(255);
        let sw = v(env!("CARGO_PKG_VERSION_MAJOR")) << 24
            | v(env!("CARGO_PKG_VERSION_MINOR")) << 16
            | v(env!("CARGO_PKG_VERSION_PATCH")) << 8
            | 255; // FIRMWARE_VERSION_TYPE_OFFICIAL
        let msg = MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
            uid: 0x4657_5349_4d00_0000 | u64::from(self.sysid), // "FWSIM", system id
            flight_sw_version: sw,
            middleware_sw_version: 0,
            os_sw_version: 0,
            board_version: 0,
            vendor_id: 0,
            product_id: 0,
            flight_custom_version: *b"fwsim\0\0\0",
            middleware_custom_version: [0; 8],
            os_custom_version: [0; 8],
        });
        self.frame_on(&msg, ch)
    }

    /// The answer of a vehicle without a file system to a MAVLink FTP request: NAK, with
    /// `FileNotFound` for `OpenFileRO` (so MAVProxy's `@PARAM/param.pck` download fails at
    /// once and it falls back to PARAM_REQUEST_LIST instead of timing out) and
    /// `UnknownCommand` for every other opcode.
    fn ftp_nak(&mut self, req: &[u8; 251], to: (u8, u8), ch: Channel) -> Outgoing {
        const OPEN_FILE_RO: u8 = 4;
        const NAK: u8 = 129;
        const FILE_NOT_FOUND: u8 = 10;
        const UNKNOWN_COMMAND: u8 = 7;
        let seq = u16::from_le_bytes([req[0], req[1]]).wrapping_add(1);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[2] = req[2]; // session
        payload[3] = NAK;
        payload[4] = 1; // size: one error byte
        payload[5] = req[3]; // req_opcode
        payload[12] = if req[3] == OPEN_FILE_RO {
            FILE_NOT_FOUND
        } else {
            UNKNOWN_COMMAND
        };
        let msg = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: to.0,
            target_component: to.1,
            payload,
        });
        self.frame_on(&msg, ch)
    }

    /// COMMAND_ACK with its target (an extension field) set to the sender.
    fn ack(&mut self, cmd: MavCmd, result: MavResult, to: (u8, u8), ch: Channel) -> Outgoing {
        let c = (cmd as u32 as u16).to_le_bytes();
        // command, result, progress, result_param2 (i32), target_system, target_component
        let payload = [c[0], c[1], result as u8, 0, 0, 0, 0, 0, to.0, to.1];
        self.raw_on(COMMAND_ACK_ID, &payload, ch)
    }

    #[allow(clippy::too_many_arguments)]
    fn command(
        &mut self,
        cmd: MavCmd,
        p: [f32; 7],
        int: Option<(MavFrame, i32, i32, f32)>,
        to: (u8, u8),
        ch: Channel,
        now_us: u64,
    ) -> Vec<Outgoing> {
        let param1 = p[0];
        if FLIGHT_COMMANDS.contains(&cmd) {
            // Obeyed only from the mission computer on the mission link; nothing from the
            // ground-station mirror or another sender steers (docs/spec.md section 9.1).
            let result = if ch == Channel::Link && to == (COMPANION_SYSID, COMPANION_COMPID) {
                self.fly_command(cmd, p, int, now_us)
            } else {
                MavResult::MAV_RESULT_DENIED
            };
            return vec![self.ack(cmd, result, to, ch)];
        }
        match cmd {
            MavCmd::MAV_CMD_REQUEST_MESSAGE if param1 == AUTOPILOT_VERSION_ID as f32 => vec![
                self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED, to, ch),
                self.autopilot_version(ch),
            ],
            // A message it cannot send: ArduPilot's answer (handle_command_request_message).
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                vec![self.ack(cmd, MavResult::MAV_RESULT_FAILED, to, ch)]
            }
            // Superseded by REQUEST_MESSAGE, still sent by MAVProxy and older ground
            // stations, still answered by ArduPlane and PX4.
            #[allow(deprecated)]
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => vec![
                self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED, to, ch),
                self.autopilot_version(ch),
            ],
            _ => vec![self.ack(cmd, MavResult::MAV_RESULT_UNSUPPORTED, to, ch)],
        }
    }

    /// Answers a ground-station request addressed to this vehicle (target system its own or
    /// 0, target component 1 or 0), on `ch`: `None` if `f` is not one (then it is for
    /// [`Vehicle::handle`], or nobody). The answers, possibly none (a parameter it does not
    /// have: no PARAM_VALUE, as ArduPlane and PX4 do), otherwise.
    pub fn request(&mut self, f: &Frame, ch: Channel) -> Option<Vec<Outgoing>> {
        self.request_at(f, ch, self.last_valid_us)
    }

    /// [`Vehicle::request`] at `now_us` (mode changes depend on how fresh the setpoint
    /// stream is).
    pub fn request_at(&mut self, f: &Frame, ch: Channel, now_us: u64) -> Option<Vec<Outgoing>> {
        use MavMessage as M;
        let is_request = matches!(
            f.msg,
            M::PARAM_REQUEST_LIST(_)
                | M::PARAM_REQUEST_READ(_)
                | M::PARAM_SET(_)
                | M::COMMAND_LONG(_)
                | M::COMMAND_INT(_)
                | M::MISSION_REQUEST_LIST(_)
                | M::FILE_TRANSFER_PROTOCOL(_)
        );
        let ts = f.msg.target_system_id()?;
        let tc = f.msg.target_component_id()?;
        if !is_request
            || !(ts == self.sysid || ts == 0)
            || !(tc == wire::AUTOPILOT_COMPID || tc == 0)
        {
            return None;
        }
        let from = wire::source(&f.header)?;
        let out = match &f.msg {
            M::PARAM_REQUEST_LIST(_) => (0..self.params.count())
                .map(|i| self.param_value(i, ch))
                .collect(),
            M::PARAM_REQUEST_READ(d) => {
                let index = match u16::try_from(d.param_index) {
                    Ok(i) => Some(i).filter(|&i| i < self.params.count()),
                    Err(_) => self.params.index_of(&wire::param_name(&d.param_id[..])),
                };
                index.map(|i| self.param_value(i, ch)).into_iter().collect()
            }
            M::PARAM_SET(d) => {
                let name = wire::param_name(&d.param_id[..]);
                match self.params.set(&name, d.param_value) {
                    Ok(i) => vec![self.param_value(i, ch)],
                    Err(ParamError::Unknown) => {
                        let t = wire::statustext(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("unknown param: {name}"),
                        );
                        vec![self.frame_on(&t, ch)]
                    }
                    Err(e) => {
                        let t = wire::statustext(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("{name}: {e}"),
                        );
                        let i = self.params.index_of(&name).unwrap_or(0);
                        vec![self.frame_on(&t, ch), self.param_value(i, ch)]
                    }
                }
            }
            M::COMMAND_LONG(d) => {
                let p = [
                    d.param1, d.param2, d.param3, d.param4, d.param5, d.param6, d.param7,
                ];
                self.command(d.command, p, None, from, ch, now_us)
            }
            M::COMMAND_INT(d) => {
                let p = [d.param1, d.param2, d.param3, d.param4, 0.0, 0.0, 0.0];
                let int = Some((d.frame, d.x, d.y, d.z));
                self.command(d.command, p, int, from, ch, now_us)
            }
            M::MISSION_REQUEST_LIST(_) => {
                // count 0, target = the sender, mission_type (an extension) echoed.
                let mission_type = wire::payload(&f.bytes).get(2).copied().unwrap_or(0);
                let payload = [0, 0, from.0, from.1, mission_type];
                vec![self.raw_on(MISSION_COUNT_ID, &payload, ch)]
            }
            M::FILE_TRANSFER_PROTOCOL(d) => vec![self.ftp_nak(&d.payload, from, ch)],
            _ => return None,
        };
        // The mission computer's own flight commands are the mission, not a ground
        // station's request.
        let cmd = match &f.msg {
            M::COMMAND_LONG(d) => Some(d.command),
            M::COMMAND_INT(d) => Some(d.command),
            _ => None,
        };
        let mission = ch == Channel::Link
            && from == (COMPANION_SYSID, COMPANION_COMPID)
            && cmd.is_some_and(|c| FLIGHT_COMMANDS.contains(&c));
        self.answered += u64::from(!mission);
        Some(out)
    }

    /// A STATUSTEXT frame from this vehicle.
    pub fn text(&mut self, severity: MavSeverity, text: &str) -> Outgoing {
        self.frame(&wire::statustext(severity, text))
    }

    /// LOCAL_POSITION_NED with `noise` (east, north metres) added to the position.
    pub fn telemetry(&mut self, now_us: u64, wind: Vec2, noise_m: Vec2) -> Outgoing {
        let v = self.air.ground_velocity(wind);
        let p = self.air.pos;
        let msg = wire::local_position(
            (now_us / 1000) as u32,
            [
                p.y * 1000.0 + noise_m.y,
                p.x * 1000.0 + noise_m.x,
                -ALTITUDE_KM * 1000.0,
            ],
            [v.y, v.x, 0.0],
        );
        self.frame(&msg)
    }

    /// HEARTBEAT from this vehicle.
    pub fn heartbeat(&mut self) -> Outgoing {
        let msg = wire::vehicle_heartbeat(self.autopilot, self.mode, self.failsafe);
        self.frame(&msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{decode_datagram, encode, header, setpoint, SetpointFields};

    fn level(psi: f32, v: f32) -> Airframe {
        Airframe {
            pos: Vec2::new(50.0, 50.0),
            psi,
            airspeed_mps: v,
            turn_rate: 0.0,
        }
    }

    fn frame_from(sys: u8, comp: u8, msg: MavMessage) -> Frame {
        decode_datagram(&encode(header(sys, comp, 0), &msg))
            .frames
            .remove(0)
    }

    /// `v` in OFFBOARD the way the mission computer gets it there: a setpoint, then
    /// DO_SET_MODE on the mission link.
    fn offboard(v: &mut Vehicle, now_us: u64) {
        assert!(v.handle(&frame_from(1, 191, sp_to(v.sysid)), now_us));
        let mut m = command_long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0);
        if let MavMessage::COMMAND_LONG(d) = &mut m {
            d.param2 = 6.0;
            d.target_system = v.sysid;
        }
        let out = v
            .request_at(&frame_from(1, 191, m), Channel::Link, now_us)
            .unwrap();
        let ack = decode_datagram(&out[0]).frames.remove(0);
        assert_eq!(ack_of(&ack).1, 0, "OFFBOARD accepted");
        assert_eq!(v.mode, px4::OFFBOARD);
    }

    fn sp_to(target_system: u8) -> MavMessage {
        setpoint(SetpointFields {
            time_boot_ms: 0,
            target_system,
            pos_ned_m: [50_000.0, 50_200.0, -5000.0],
            vel_ned_mps: [0.0, 200.0, 0.0],
        })
    }

    #[test]
    fn turn_rate_is_limited_and_lagged() {
        // Target straight behind: the aircraft turns at most MAX_TURN_RATE.
        let mut a = level(0.0, 100.0);
        let t = Target {
            pos: Vec2::new(40.0, 50.0),
            vel: Vec2::new(-100.0, 0.0),
        };
        a.step(Some(t), Vec2::new(0.0, 0.0), 0.01, &Params::default());
        assert!(
            a.turn_rate.abs() < MAX_TURN_RATE * 0.05,
            "lagged: {}",
            a.turn_rate
        );
        for _ in 0..200 {
            a.step(Some(t), Vec2::new(0.0, 0.0), 0.01, &Params::default());
            assert!(a.turn_rate.abs() <= MAX_TURN_RATE + 1e-6);
        }
        // After 2 s at <= 0.6 rad/s it has turned at most 1.2 rad.
        assert!(a.psi.abs() <= 1.2 + 1e-3);
    }

    #[test]
    fn speed_follows_with_a_first_order_lag() {
        let mut a = level(0.0, 100.0);
        let t = Target {
            pos: Vec2::new(60.0, 50.0),
            vel: Vec2::new(200.0, 0.0),
        };
        for _ in 0..150 {
            a.step(Some(t), Vec2::new(0.0, 0.0), 0.01, &Params::default());
        }
        // One time constant: 63 % of the way from 100 to 200.
        assert!((a.airspeed_mps - 163.2).abs() < 1.0, "{}", a.airspeed_mps);
    }

    #[test]
    fn wind_drifts_the_ground_track() {
        let mut a = level(0.0, 100.0);
        a.step(None, Vec2::new(0.0, 10.0), 1.0, &Params::default());
        assert!((a.pos.y - 50.01).abs() < 1e-4 && (a.pos.x - 50.1).abs() < 1e-4);
    }

    #[test]
    fn only_the_mission_computer_is_obeyed() {
        let mut v = Vehicle::new(2, level(0.0, 125.0), 0);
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
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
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

    use mavlink::dialects::common::{
        COMMAND_INT_DATA, COMMAND_LONG_DATA, MISSION_REQUEST_LIST_DATA, PARAM_REQUEST_LIST_DATA,
        PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
    };

    /// What `v` answers to `msg` from a ground station (255/190) on the mirror, decoded.
    fn ask(v: &mut Vehicle, msg: MavMessage) -> Option<Vec<Frame>> {
        v.request(&frame_from(255, 190, msg), Channel::Gcs)
            .map(|out| out.iter().flat_map(|o| decode_datagram(o).frames).collect())
    }

    fn param_set(target_system: u8, name: &str, value: f32) -> MavMessage {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system,
            target_component: 1,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }

    fn read(index: i16, name: &str) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        })
    }

    fn value_of(f: &Frame) -> (String, f32, u16, u16) {
        let MavMessage::PARAM_VALUE(p) = &f.msg else {
            panic!("not a PARAM_VALUE: {:?}", f.msg)
        };
        (
            wire::param_name(&p.param_id[..]),
            p.param_value,
            p.param_index,
            p.param_count,
        )
    }

    fn command_long(cmd: MavCmd, param1: f32) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: cmd,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    }

    /// (command, result, target system, target component) of a COMMAND_ACK, from its bytes.
    fn ack_of(f: &Frame) -> (u16, u8, u8, u8) {
        assert!(matches!(f.msg, MavMessage::COMMAND_ACK(_)), "{:?}", f.msg);
        let p = wire::payload(&f.bytes);
        let b = |i: usize| p.get(i).copied().unwrap_or(0);
        (u16::from_le_bytes([b(0), b(1)]), b(2), b(8), b(9))
    }

    #[test]
    fn param_request_list_sends_every_parameter_with_count_and_index() {
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
        let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        });
        let got = ask(&mut v, list).unwrap();
        assert_eq!(got.len(), crate::params::TABLE.len());
        for (i, f) in got.iter().enumerate() {
            let (name, value, index, count) = value_of(f);
            assert_eq!(name, crate::params::TABLE[i].name);
            assert_eq!((index, count), (i as u16, Params::COUNT));
            assert_eq!(Some(value), v.params.get(i as u16));
            assert_eq!(wire::source(&f.header), Some((1, 1)));
            assert_eq!(f.header.sequence, i as u8, "the mirror's own sequence");
        }
        assert_eq!(v.seq, 0, "the mission link's sequence is untouched");
        // For the jammer: not the recon's to answer.
        let mut j = Vehicle::new(2, level(0.0, 125.0), 0);
        let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        });
        assert!(ask(&mut j, list).is_none());
    }

    #[test]
    fn param_request_read_by_name_and_by_index() {
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
        let by_name = ask(&mut v, read(-1, "FW_AIRSPD_MAX")).unwrap();
        assert_eq!(value_of(&by_name[0]), ("FW_AIRSPD_MAX".into(), 200.0, 2, 4));
        // By index the name is ignored.
        let by_index = ask(&mut v, read(0, "ignored")).unwrap();
        assert_eq!(value_of(&by_index[0]), ("COM_OF_LOSS_T".into(), 3.0, 0, 4));
        let (_, deg, _, _) = value_of(&ask(&mut v, read(3, "")).unwrap()[0]);
        assert!((deg - 34.377).abs() < 1e-3, "FW_Y_RMAX in deg/s: {deg}");
        // Unknown name or index: no answer, as the real autopilots do.
        assert!(ask(&mut v, read(-1, "NOPE")).unwrap().is_empty());
        assert!(ask(&mut v, read(4, "")).unwrap().is_empty());
    }

    #[test]
    fn param_set_takes_effect_and_is_range_checked() {
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
        // In range: set, echoed, flown.
        let got = ask(&mut v, param_set(1, "FW_AIRSPD_MAX", 150.0)).unwrap();
        assert_eq!(value_of(&got[0]), ("FW_AIRSPD_MAX".into(), 150.0, 2, 4));
        offboard(&mut v, 0);
        for k in 0..10u64 {
            assert!(v.handle(&frame_from(1, 191, sp_to(1)), k * 1_000_000));
            v.advance(k * 1_000_000, (k + 1) * 1_000_000, Vec2::new(0.0, 0.0));
        }
        assert!(
            (v.air.airspeed_mps - 150.0).abs() < 0.5,
            "a 200 m/s setpoint flown at FW_AIRSPD_MAX: {}",
            v.air.airspeed_mps
        );
        // Out of range: the current value echoed, a STATUSTEXT says why, nothing changes.
        let got = ask(&mut v, param_set(1, "FW_AIRSPD_MAX", 900.0)).unwrap();
        assert!(matches!(got[0].msg, MavMessage::STATUSTEXT(_)));
        assert_eq!(value_of(&got[1]), ("FW_AIRSPD_MAX".into(), 150.0, 2, 4));
        for bad in [f32::NAN, f32::INFINITY] {
            let got = ask(&mut v, param_set(1, "COM_OF_LOSS_T", bad)).unwrap();
            assert_eq!(value_of(&got[1]).1, 3.0);
        }
        // FW_AIRSPD_MIN not below FW_AIRSPD_MAX: refused the same way.
        let got = ask(&mut v, param_set(1, "FW_AIRSPD_MIN", 160.0)).unwrap();
        assert_eq!(value_of(&got[1]), ("FW_AIRSPD_MIN".into(), 50.0, 1, 4));
        // Unknown: a STATUSTEXT only.
        let got = ask(&mut v, param_set(1, "NOPE", 1.0)).unwrap();
        assert_eq!(got.len(), 1);
        assert!(matches!(got[0].msg, MavMessage::STATUSTEXT(_)));
        assert_eq!(v.params.max_airspeed_mps, 150.0);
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
        let mut p = Params::default();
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
    fn autopilot_version_on_request_message_and_on_the_old_command() {
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
        #[allow(deprecated)]
        let old = MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES;
        for (cmd, p1) in [(MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0), (old, 1.0)] {
            let got = ask(&mut v, command_long(cmd, p1)).unwrap();
            assert_eq!(got.len(), 2);
            assert_eq!(
                ack_of(&got[0]),
                (cmd as u16, 0, 255, 190),
                "ACCEPTED to the sender"
            );
            let MavMessage::AUTOPILOT_VERSION(a) = &got[1].msg else {
                panic!("{:?}", got[1].msg)
            };
            assert!(a
                .capabilities
                .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2));
            assert_eq!(a.uid & 0xff, 1);
        }
        // A message it does not send on request: FAILED.
        let got = ask(&mut v, command_long(MavCmd::MAV_CMD_REQUEST_MESSAGE, 33.0)).unwrap();
        assert_eq!(ack_of(&got[0]).1, MavResult::MAV_RESULT_FAILED as u8);
    }

    #[test]
    fn flight_commands_from_the_mirror_are_denied_and_the_rest_unsupported() {
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
        assert!(v.handle(&frame_from(1, 191, sp_to(1)), 0));
        let before = (v.target(), v.params, v.mode);
        for cmd in [
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
        ] {
            let got = ask(&mut v, command_long(cmd, 1.0)).unwrap();
            assert_eq!(got.len(), 1);
            assert_eq!(ack_of(&got[0]), (cmd as u16, 2, 255, 190), "DENIED");
        }
        let got = ask(&mut v, command_long(MavCmd::MAV_CMD_DO_SET_SERVO, 1.0)).unwrap();
        assert_eq!(ack_of(&got[0]).1, MavResult::MAV_RESULT_UNSUPPORTED as u8);
        let int = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: 0.0,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            x: 0,
            y: 0,
            z: 0.0,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            current: 0,
            autocontinue: 0,
        });
        let got = ask(&mut v, int).unwrap();
        assert_eq!(ack_of(&got[0]).1, MavResult::MAV_RESULT_DENIED as u8);
        assert_eq!((v.target(), v.params, v.mode), before);
        // A setpoint is no request: request() leaves it alone (the world counts it).
        assert!(ask(&mut v, sp_to(1)).is_none());
    }

    #[test]
    fn ftp_is_refused_at_once() {
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&7u16.to_le_bytes());
        payload[2] = 3; // session
        payload[3] = 4; // OpenFileRO
        let req = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload,
        });
        let got = ask(&mut v, req).unwrap();
        let MavMessage::FILE_TRANSFER_PROTOCOL(d) = &got[0].msg else {
            panic!("{:?}", got[0].msg)
        };
        assert_eq!((d.target_system, d.target_component), (255, 190));
        let p = &d.payload;
        assert_eq!(
            (u16::from_le_bytes([p[0], p[1]]), p[2], p[3], p[5], p[12]),
            (8, 3, 129, 4, 10)
        );
    }

    #[test]
    fn mission_request_list_answers_count_zero_echoing_the_type() {
        let mut v = Vehicle::new(2, level(0.0, 125.0), 0);
        let req = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 2,
            target_component: 1,
        });
        let got = ask(&mut v, req.clone()).unwrap();
        let MavMessage::MISSION_COUNT(c) = &got[0].msg else {
            panic!("{:?}", got[0].msg)
        };
        assert_eq!(
            (c.count, c.target_system, c.target_component),
            (0, 255, 190)
        );
        assert_eq!(wire::payload(&got[0].bytes).get(4).copied().unwrap_or(0), 0);
        // mission_type (an extension byte) = 1, fence: echoed.
        let mut bytes = encode(header(255, 190, 0), &req);
        let mut raw = wire::payload(&bytes).to_vec();
        raw.resize(3, 0);
        raw[2] = 1;
        bytes = wire::encode_payload(header(255, 190, 0), 43, &raw).unwrap();
        let f = decode_datagram(&bytes).frames.remove(0);
        let out = v.request(&f, Channel::Gcs).unwrap();
        let c = decode_datagram(&out[0]).frames.remove(0);
        assert_eq!(wire::payload(&c.bytes), &[0, 0, 255, 190, 1]);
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
}
