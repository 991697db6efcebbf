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
//! # MAVLink face
//!
//! Accepts `SET_POSITION_TARGET_LOCAL_NED` only from the mission computer (system 1,
//! component 191), addressed to itself (target component 1 or 0), in MAV_FRAME_LOCAL_NED with
//! type_mask 0x0DC0 and finite, in-envelope values; everything else is counted in
//! [`Vehicle::rejected`] and ignored. Without a valid setpoint for [`FAILSAFE_S`] it holds its
//! heading and speed and says so in STATUSTEXT (once per outage).

use crate::wire::{self, Frame, COMPANION_COMPID, COMPANION_SYSID, SETPOINT_TYPE_MASK};
use mavlink::dialects::common::{MavFrame, MavMessage, MavSeverity};
use mavlink::Message;
use runtime::geometry::wrap_angle;
use runtime::mission::{ALTITUDE_KM, MAP_KM};
use runtime::Vec2;

/// Physics integration step, s.
pub const PHYSICS_DT_S: f32 = 0.01;
/// Largest turn rate, rad/s.
pub const MAX_TURN_RATE: f32 = 0.6;
/// Heading error to turn-rate gain, 1/s.
pub const HEADING_GAIN: f32 = 2.0;
/// Roll lag: time constant of the turn rate, s.
pub const TURN_LAG_S: f32 = 0.3;
/// Speed response time constant, s.
pub const SPEED_LAG_S: f32 = 1.5;
/// Slowest airspeed the autopilot flies, m/s.
pub const MIN_AIRSPEED_MPS: f32 = 50.0;
/// Fastest airspeed, m/s.
pub const MAX_AIRSPEED_MPS: f32 = 200.0;
/// Lead of the steering carrot beyond the setpoint along its velocity, m.
pub const CARROT_M: f32 = 150.0;
/// A vehicle without a valid setpoint for this long holds heading and speed, s.
pub const FAILSAFE_S: f32 = 3.0;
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
    /// without one).
    pub fn step(&mut self, target: Option<Target>, wind: Vec2, dt: f32) {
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
                    (HEADING_GAIN * err).clamp(-MAX_TURN_RATE, MAX_TURN_RATE)
                } else {
                    0.0
                };
                (rate, speed.clamp(MIN_AIRSPEED_MPS, MAX_AIRSPEED_MPS))
            }
            None => (0.0, self.airspeed_mps),
        };
        self.turn_rate += (rate_cmd - self.turn_rate) * (dt / TURN_LAG_S).min(1.0);
        self.psi = wrap_angle(self.psi + self.turn_rate * dt);
        self.airspeed_mps += (speed_cmd - self.airspeed_mps) * (dt / SPEED_LAG_S).min(1.0);
        let v = self.ground_velocity(wind);
        self.pos = self.pos + v * (dt / 1000.0);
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
    /// Setpoints accepted.
    pub accepted: u64,
    /// Frames refused (wrong source, wrong target, wrong frame or mask, bad values).
    pub rejected: u64,
}

/// A frame to send: from this vehicle, with its sequence number.
pub type Outgoing = Vec<u8>;

impl Vehicle {
    /// A vehicle at `air`, not yet commanded (it flies straight until the first setpoint).
    pub fn new(sysid: u8, air: Airframe, now_us: u64) -> Vehicle {
        Vehicle {
            sysid,
            air,
            target: None,
            last_valid_us: now_us,
            failsafe: false,
            seq: 0,
            accepted: 0,
            rejected: 0,
        }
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
    pub fn advance(&mut self, from_us: u64, to_us: u64, wind: Vec2) -> Vec<Outgoing> {
        let mut out = Vec::new();
        let stale = to_us.saturating_sub(self.last_valid_us) as f32 * 1e-6 >= FAILSAFE_S;
        if stale && !self.failsafe {
            self.failsafe = true;
            out.push(self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "FAILSAFE no setpoint 3s: holding heading+speed",
            ));
        } else if !stale && self.failsafe {
            self.failsafe = false;
            out.push(self.text(MavSeverity::MAV_SEVERITY_NOTICE, "setpoints restored"));
        }
        let target = if self.failsafe { None } else { self.target };
        let steps = ((to_us.saturating_sub(from_us)) as f32 * 1e-6 / PHYSICS_DT_S).round() as u32;
        for _ in 0..steps {
            self.air.step(target, wind, PHYSICS_DT_S);
        }
        out
    }

    /// The next frame from this vehicle.
    pub fn frame(&mut self, msg: &MavMessage) -> Outgoing {
        let h = wire::header(self.sysid, wire::AUTOPILOT_COMPID, self.seq);
        self.seq = self.seq.wrapping_add(1);
        wire::encode(h, msg)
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
        let msg = wire::vehicle_heartbeat(self.failsafe);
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
        a.step(Some(t), Vec2::new(0.0, 0.0), 0.01);
        assert!(
            a.turn_rate.abs() < MAX_TURN_RATE * 0.05,
            "lagged: {}",
            a.turn_rate
        );
        for _ in 0..200 {
            a.step(Some(t), Vec2::new(0.0, 0.0), 0.01);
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
            a.step(Some(t), Vec2::new(0.0, 0.0), 0.01);
        }
        // One time constant: 63 % of the way from 100 to 200.
        assert!((a.airspeed_mps - 163.2).abs() < 1.0, "{}", a.airspeed_mps);
    }

    #[test]
    fn wind_drifts_the_ground_track() {
        let mut a = level(0.0, 100.0);
        a.step(None, Vec2::new(0.0, 10.0), 1.0);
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

    #[test]
    fn failsafe_after_three_seconds_holds_heading_and_speed() {
        let mut v = Vehicle::new(1, level(0.3, 125.0), 0);
        assert!(v.handle(&frame_from(1, 191, sp_to(1)), 0));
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
