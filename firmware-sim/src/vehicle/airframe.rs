//! The airframe: the physical state of one simulated fixed-wing (the truth the judge
//! scores) and its dynamics, integrated every [`PHYSICS_DT_S`]. It flies what its
//! autopilot asks for one step at a time ([`Steer`], the one seam between an autopilot and
//! its airframe): a setpoint tracked with a carrot law ([`Airframe::step`]), a turn rate
//! and an airspeed ([`Airframe::fly`]), or a bank angle and an airspeed
//! ([`Airframe::bank`], the `fixed-wing` vehicles). The L1 guidance law (toward a point and
//! around it, [`Airframe::l1_rate`]; along a track, [`Airframe::l1_track_accel`]) is here
//! too, as a small guidance law with its parameters. It knows no MAVLink, no modes and no
//! autopilot: which of these it flies is the autopilot's decision (`super::px4`,
//! `super::arduplane`).
//!
//! # Two kinds of vehicle
//!
//! [`Airframe::envelope`] says which: `None` is the vehicle every run flew before airframe
//! envelopes existed (`--airframe paper`, kept bit for bit: carrot law, turn-rate limit,
//! lags below); `Some(envelope)` is a fixed-wing that flies coordinated turns only: its
//! autopilot demands a bank ([`Steer::Bank`]) and answers as JSBSim's A-4 does under the
//! same loops (`super::response`: the autopilot's roll loop over the A-4's roll mode, a
//! turn of 0.87 `g tan(bank) / v` behind a lift lag, an airspeed lag of 4 s within the
//! envelope's acceleration and deceleration limits). Its load factor is
//! `sqrt(1 + (v psi_dot / g)^2)`.
//!
//! # Dynamics (differ from the trainer's ideal kinematics on purpose)
//!
//! The trainer turns up to 45 degrees and changes speed instantly once per second. This
//! airframe instead:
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
//! Under `--fdm jsbsim` this state is not integrated here: `super::fdm` writes it from the
//! JSBSim aircraft after each step, [`Airframe::attitude`] included, and flies the same
//! demands ([`Airframe::demand`]).

use super::params::{Params, DEFAULTS};
use super::response::{FixedWing, Motion};
use runtime::airframe::{load_factor, Envelope, G_MPS2};
use runtime::geometry::wrap_angle;
use runtime::{Uav, Vec2};

/// Physics integration step, s.
pub const PHYSICS_DT_S: f32 = 0.01;
/// Largest turn rate, rad/s (default of `FW_Y_RMAX`).
pub const MAX_TURN_RATE: f32 = DEFAULTS.max_turn_rate;
/// Heading error to turn-rate gain, 1/s.
pub const HEADING_GAIN: f32 = 2.0;
/// Roll lag: time constant of the turn rate, s.
pub const TURN_LAG_S: f32 = 0.3;
/// Speed response time constant, s.
pub const SPEED_LAG_S: f32 = 1.5;
/// Slowest airspeed the autopilot flies, m/s (default of `FW_AIRSPD_MIN`).
pub const MIN_AIRSPEED_MPS: f32 = DEFAULTS.min_airspeed_mps;
/// Fastest airspeed, m/s (default of `FW_AIRSPD_MAX`).
pub const MAX_AIRSPEED_MPS: f32 = DEFAULTS.max_airspeed_mps;
/// Lead of the steering carrot beyond the setpoint along its velocity, m.
pub const CARROT_M: f32 = 150.0;
/// Margin on the tightest circle a loiter flies: 5 % above the full-bank (or
/// full-turn-rate) radius, so that holding the circle leaves some bank in reserve.
pub const LOITER_RADIUS_MARGIN: f32 = 1.05;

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
    /// Bank angle, rad (counter-clockwise turn positive); 0 on a paper-era vehicle, which
    /// flies turn rates.
    pub bank_rad: f32,
    /// The envelope a fixed-wing flies [`Steer::Bank`] within (roll lag and rate,
    /// acceleration limits); `None`: the paper-era vehicle (see the module docs).
    pub envelope: Option<Envelope>,
    /// The attitude a flight-dynamics model reports (`--fdm jsbsim`); `None` for the
    /// kinematic airframe, whose attitude follows from its turn ([`Airframe::attitude`]).
    pub attitude: Option<Attitude>,
    /// The kinematic fixed-wing's roll rate and roll loop ([`Airframe::bank`]); at rest on
    /// the paper-era vehicle and under JSBSim.
    pub roll: FixedWing,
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
    /// Wings level at `u` (position, heading, airspeed), not turning, flying `envelope`.
    pub fn level(u: &Uav, envelope: Option<Envelope>) -> Airframe {
        Airframe {
            pos: u.pos,
            psi: u.psi,
            airspeed_mps: u.speed_mps,
            turn_rate: 0.0,
            bank_rad: 0.0,
            envelope,
            attitude: None,
            roll: FixedWing::default(),
        }
    }

    /// The load factor of the turn it is flying: `sqrt(1 + (v psi_dot / g)^2)`, which is
    /// `1 / cos(bank)` in a coordinated turn.
    pub fn load_factor(&self) -> f32 {
        load_factor(self.airspeed_mps * self.turn_rate)
    }

    /// Integrates `dt` seconds of a commanded bank (rad, already within the autopilot's
    /// roll limit) and airspeed (m/s, already within its airspeed limits) as a fixed-wing
    /// of [`Airframe::envelope`] (the `fixed-wing` envelope's dynamics without one): roll,
    /// airspeed and turn as `super::response` says, then the position.
    pub fn bank(&mut self, bank_cmd: f32, speed_cmd: f32, wind: Vec2, dt: f32) {
        let e = self.envelope.unwrap_or(Envelope::FIXED_WING);
        let m = Motion {
            bank_rad: self.bank_rad,
            airspeed_mps: self.airspeed_mps,
            turn_rate: self.turn_rate,
        };
        let m = self.roll.step(&e, bank_cmd, speed_cmd, m, dt);
        (self.bank_rad, self.airspeed_mps, self.turn_rate) =
            (m.bank_rad, m.airspeed_mps, m.turn_rate);
        self.psi = wrap_angle(self.psi + self.turn_rate * dt);
        let v = self.ground_velocity(wind);
        self.pos = self.pos + v * (dt / 1000.0);
    }

    /// Ground velocity (east, north), m/s.
    pub fn ground_velocity(&self, wind: Vec2) -> Vec2 {
        Vec2::from_heading(self.psi) * self.airspeed_mps + wind
    }

    /// The attitude: the flight-dynamics model's when there is one, else level pitch and
    /// the roll of the kinematic fixed-wing's bank, or on the paper-era vehicle (which
    /// has no bank) that of a coordinated turn at its turn rate (`atan(rate v / g)`);
    /// right wing down positive.
    pub fn attitude(&self) -> Attitude {
        let yaw_rate = -self.turn_rate; // counter-clockwise positive -> NED
        self.attitude.unwrap_or_else(|| Attitude {
            roll: match self.envelope {
                Some(_) => -self.bank_rad,
                None => (yaw_rate * self.airspeed_mps / G_MPS2).atan(),
            },
            pitch: 0.0,
            yaw: wrap_angle(std::f32::consts::FRAC_PI_2 - self.psi),
            yaw_rate,
        })
    }

    /// Integrates `dt` seconds toward `target` (or straight and level at the current speed
    /// without one), within the airspeed and turn-rate limits of `p`.
    pub fn step(&mut self, target: Option<Target>, wind: Vec2, dt: f32, p: &Params) {
        let (rate_cmd, speed_cmd) = self.carrot(target, p);
        self.fly(rate_cmd, speed_cmd, wind, dt);
    }

    /// The turn rate (rad/s, within the limit) and airspeed (m/s) the carrot law commands
    /// toward `target` ([`Airframe::step`] flies them).
    fn carrot(&self, target: Option<Target>, p: &Params) -> (f32, f32) {
        match target {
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
        }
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

/// The airframe's attitude as an autopilot reports it (`ATTITUDE`): aircraft body angles in
/// the NED convention (roll right wing down, pitch nose up, yaw clockwise from north), rad,
/// and their rates, rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attitude {
    /// Roll, rad (right wing down positive).
    pub roll: f32,
    /// Pitch, rad (nose up positive).
    pub pitch: f32,
    /// Yaw, rad clockwise from north, in (-pi, pi].
    pub yaw: f32,
    /// Yaw rate, rad/s (clockwise positive).
    pub yaw_rate: f32,
}

/// What an autopilot asks of the airframe for one physics step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Steer {
    /// Track a setpoint with the carrot law ([`Airframe::step`]); `None`: straight and
    /// level at the current airspeed.
    Track(Option<Target>),
    /// A turn rate (rad/s, already within the limit) and an airspeed (m/s), through the
    /// roll and speed lags ([`Airframe::fly`]).
    Fly {
        /// Commanded turn rate, rad/s.
        rate: f32,
        /// Commanded airspeed, m/s.
        speed: f32,
    },
    /// A bank angle and an airspeed, what a fixed-wing autopilot's guidance and TECS hand
    /// their inner loops ([`Airframe::bank`]: roll lag and rate limit, coordinated turn
    /// `g tan(bank) / v`, airspeed within the acceleration limits).
    Bank {
        /// Commanded bank, rad (counter-clockwise turn positive), within the autopilot's
        /// roll limit.
        bank_rad: f32,
        /// Commanded airspeed, m/s, within the autopilot's airspeed limits.
        airspeed_mps: f32,
    },
}

impl Airframe {
    /// Integrates `dt` seconds of what the autopilot asked, `steer`.
    pub fn steer(&mut self, steer: Steer, wind: Vec2, dt: f32, p: &Params) {
        match steer {
            Steer::Track(target) => self.step(target, wind, dt, p),
            Steer::Fly { rate, speed } => self.fly(rate, speed, wind, dt),
            Steer::Bank {
                bank_rad,
                airspeed_mps,
            } => self.bank(bank_rad, airspeed_mps, wind, dt),
        }
    }

    /// What `steer` demands now: a turn rate (rad/s, within the limit; a bank demand's
    /// coordinated turn rate at the demanded airspeed) and an airspeed (m/s), before the
    /// lags (a flight-dynamics model flies the same demands).
    pub fn demand(&self, steer: Steer, p: &Params) -> (f32, f32) {
        match steer {
            Steer::Track(target) => self.carrot(target, p),
            Steer::Fly { rate, speed } => (rate, speed),
            Steer::Bank {
                bank_rad,
                airspeed_mps,
            } => (
                Envelope::turn_rate(bank_rad, airspeed_mps.max(1.0)),
                airspeed_mps,
            ),
        }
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
        let radius = if g.radius_m > 0.0 {
            g.radius_m
        } else {
            p.loiter_radius_m
        };
        let r = radius.max(LOITER_RADIUS_MARGIN * self.airspeed_mps / p.max_turn_rate);
        self.l1_point_rate(g, wind, p.l1_period_s, p.l1_damping, r)
            .clamp(-p.max_turn_rate, p.max_turn_rate)
    }

    /// The L1 law toward guided point `g` and around it at radius `r` (m), with L1
    /// `period_s` and `damping`: the turn rate it asks for, unlimited (see
    /// [`Airframe::l1_rate`]; its lateral acceleration is this rate times the ground speed).
    pub fn l1_point_rate(
        &self,
        g: &Guided,
        wind: Vec2,
        period_s: f32,
        damping: f32,
        r: f32,
    ) -> f32 {
        use std::f32::consts::FRAC_PI_2;
        let v = self.ground_velocity(wind);
        let gs = v.norm().max(1.0);
        let l1 = (damping * period_s * gs / std::f32::consts::PI).max(1.0);
        let k = 4.0 * damping * damping;
        let to = (g.to - self.pos) * 1000.0;
        let dist = to.norm();
        if dist > r + l1 {
            let nu = wrap_angle(to.heading() - v.heading()).clamp(-FRAC_PI_2, FRAC_PI_2);
            k * gs / l1 * nu.sin()
        } else {
            let around = (self.pos - g.to).heading();
            let dir = if g.ccw { 1.0 } else { -1.0 };
            // Tangent, turned toward the circle by the radial error over half L1.
            let course = around + dir * (FRAC_PI_2 + ((dist - r) / (0.5 * l1)).atan());
            dir * gs / r + k * gs / l1 * wrap_angle(course - v.heading())
        }
    }

    /// The bank the L1 law asks for toward guided point `g` and around it, within
    /// `roll_limit_rad`: the circle is `radius_m` but at least the tightest one the roll
    /// limit flies at the current airspeed ([`loiter_floor_m`]); the lateral acceleration is
    /// [`Airframe::l1_point_rate`] times the ground speed.
    pub fn l1_point_bank(
        &self,
        g: &Guided,
        radius_m: f32,
        wind: Vec2,
        period_s: f32,
        damping: f32,
        roll_limit_rad: f32,
    ) -> f32 {
        let r = radius_m.max(loiter_floor_m(self.airspeed_mps, roll_limit_rad));
        let gs = self.ground_velocity(wind).norm().max(1.0);
        let rate = self.l1_point_rate(g, wind, period_s, damping, r);
        bank_for(rate * gs, roll_limit_rad)
    }

    /// The L1 law along a track (`AP_L1_Control::update_waypoint`'s form): the lateral
    /// acceleration, m/s^2 (counter-clockwise positive), that converges onto the line
    /// through `t.pos` along `t.vel`. L1 distance = damping * period * ground speed / pi,
    /// gain `4 * damping^2`; `nu` is the angle from the ground velocity to the track
    /// direction plus `asin` of the cross-track error over L1 (that one clamped to +-45
    /// degrees, the sum to +-90), and the demand is `gain * v^2 / L1 * sin(nu)`. A target
    /// without a velocity has no track: the demand is 0.
    pub fn l1_track_accel(&self, t: &Target, wind: Vec2, period_s: f32, damping: f32) -> f32 {
        use std::f32::consts::{FRAC_1_SQRT_2, FRAC_PI_2};
        let speed = t.vel.norm();
        if speed <= 1e-3 {
            return 0.0;
        }
        let along = t.vel * (1.0 / speed);
        let v = self.ground_velocity(wind);
        let gs = v.norm().max(1.0);
        let l1 = (damping * period_s * gs / std::f32::consts::PI).max(1.0);
        let k = 4.0 * damping * damping;
        let cross = |a: Vec2, b: Vec2| a.x * b.y - a.y * b.x;
        // Positive: the vehicle is left of the track (it must turn right, clockwise).
        let left_m = cross(along, (self.pos - t.pos) * 1000.0);
        let nu1 = (-left_m / l1).clamp(-FRAC_1_SQRT_2, FRAC_1_SQRT_2).asin();
        let nu2 = cross(v, along).atan2(v.x * along.x + v.y * along.y);
        let nu = (nu1 + nu2).clamp(-FRAC_PI_2, FRAC_PI_2);
        k * gs * gs / l1 * nu.sin()
    }
}

/// The bank a coordinated turn needs for lateral acceleration `a_mps2`, `atan(a / g)`,
/// limited to `+-roll_limit_rad` (the autopilot's roll limit, `FW_R_LIM` or
/// `ROLL_LIMIT_DEG`).
pub fn bank_for(a_mps2: f32, roll_limit_rad: f32) -> f32 {
    (a_mps2 / G_MPS2)
        .atan()
        .clamp(-roll_limit_rad, roll_limit_rad)
}

/// The tightest loiter circle at `airspeed_mps` within `roll_limit_rad`, m: the full-bank
/// radius `v^2 / (g tan(limit))` with [`LOITER_RADIUS_MARGIN`].
pub fn loiter_floor_m(airspeed_mps: f32, roll_limit_rad: f32) -> f32 {
    LOITER_RADIUS_MARGIN * airspeed_mps * airspeed_mps / (G_MPS2 * roll_limit_rad.tan())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::fixtures::level;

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
    fn attitude_is_the_coordinated_bank_in_ned_angles() {
        let mut a = level(0.0, 100.0); // east
        let att = a.attitude();
        assert!(
            (att.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6,
            "east is yaw 90 deg"
        );
        assert_eq!((att.roll, att.pitch), (0.0, 0.0));
        a.turn_rate = 0.2; // counter-clockwise: a left turn, left wing down
        let att = a.attitude();
        assert!((att.roll + (0.2f32 * 100.0 / 9.80665).atan()).abs() < 1e-6);
        assert!(att.roll < 0.0 && att.yaw_rate == -0.2);
        a.psi = std::f32::consts::FRAC_PI_2; // north
        assert!(a.attitude().yaw.abs() < 1e-6);
    }

    #[test]
    fn steer_flies_the_law_it_names() {
        let p = Params::default();
        let wind = Vec2::new(3.0, -2.0);
        let t = Target {
            pos: Vec2::new(52.0, 51.0),
            vel: Vec2::new(0.0, 150.0),
        };
        let (mut a, mut b) = (level(0.2, 110.0), level(0.2, 110.0));
        for _ in 0..50 {
            a.steer(Steer::Track(Some(t)), wind, PHYSICS_DT_S, &p);
            b.step(Some(t), wind, PHYSICS_DT_S, &p);
        }
        assert_eq!(a, b, "Track is the carrot law");
        for _ in 0..300 {
            a.steer(
                Steer::Fly {
                    rate: -0.4,
                    speed: 90.0,
                },
                wind,
                PHYSICS_DT_S,
                &p,
            );
            b.fly(-0.4, 90.0, wind, PHYSICS_DT_S);
        }
        assert_eq!(a, b, "Fly is the commanded rate and speed");
        assert!(a.turn_rate < -0.35 && a.airspeed_mps < 100.0, "{a:?}");
    }

    #[test]
    fn a_bank_demand_rolls_like_jsbsims_a4_and_turns_at_its_share_of_coordinated() {
        let e = Envelope::FIXED_WING;
        let mut a = level(0.0, 125.0);
        a.envelope = Some(e);
        let calm = Vec2::new(0.0, 0.0);
        let bank = Steer::Bank {
            bank_rad: e.bank_max_rad,
            airspeed_mps: 125.0,
        };
        let mut last = 0.0f32;
        for _ in 0..100 {
            a.steer(bank, calm, PHYSICS_DT_S, &Params::default());
            // Never faster than the 60 deg/s roll-rate limit.
            assert!(a.bank_rad - last <= e.roll_rate_max_rad_s * PHYSICS_DT_S + 1e-6);
            last = a.bank_rad;
        }
        // One second in: JSBSim's A-4 under the same roll loop is at 28.8 deg (the roll
        // mode's lag; 0.6 s at 60 deg/s would be 36); the identified roll mode 28.0.
        let deg = a.bank_rad.to_degrees();
        assert!((26.0..31.0).contains(&deg), "{deg}");
        for _ in 0..1900 {
            a.steer(bank, calm, PHYSICS_DT_S, &Params::default());
        }
        // Settled after 20 s (the roll loop's integrator; 1e-6 rad off by the model in
        // f64): 0.87 g tan(45) / 125 = 0.06825 rad/s, n = sqrt(1 + 0.87^2) = 1.3254.
        assert!((a.bank_rad - e.bank_max_rad).abs() < 1e-4, "{}", a.bank_rad);
        assert!(
            (a.turn_rate - 0.87 * G_MPS2 / 125.0).abs() < 1e-5,
            "{}",
            a.turn_rate
        );
        assert!(
            (a.load_factor() - 1.3254).abs() < 1e-3,
            "{}",
            a.load_factor()
        );
        let roll = a.attitude().roll;
        assert_eq!(
            roll, -a.bank_rad,
            "a left turn: left wing down, the bank itself"
        );
        // Airspeed: at most +5 m/s^2.
        let fast = Steer::Bank {
            bank_rad: 0.0,
            airspeed_mps: 200.0,
        };
        let v0 = a.airspeed_mps;
        a.steer(fast, calm, 1.0, &Params::default());
        assert!(
            (a.airspeed_mps - v0 - 5.0).abs() < 1e-4,
            "{}",
            a.airspeed_mps
        );
        // The paper-era laws leave the bank alone.
        let mut b = level(0.0, 125.0);
        b.steer(
            Steer::Fly {
                rate: 0.3,
                speed: 125.0,
            },
            calm,
            0.5,
            &Params::default(),
        );
        assert_eq!(b.bank_rad, 0.0);
    }

    #[test]
    fn the_track_law_turns_toward_the_line_and_holds_it() {
        let calm = Vec2::new(0.0, 0.0);
        // Heading east, 1 km south of an eastbound track: turn left (positive).
        let a = level(0.0, 125.0);
        let north = Target {
            pos: Vec2::new(51.0, 51.0),
            vel: Vec2::new(125.0, 0.0),
        };
        assert!(a.l1_track_accel(&north, calm, 10.0, 0.7) > 0.0);
        let south = Target {
            pos: Vec2::new(51.0, 49.0),
            ..north
        };
        assert!(a.l1_track_accel(&south, calm, 10.0, 0.7) < 0.0);
        // On the line and along it: no demand. A target at rest has no track.
        let on = Target {
            pos: Vec2::new(51.0, 50.0),
            ..north
        };
        assert_eq!(a.l1_track_accel(&on, calm, 10.0, 0.7), 0.0);
        let rest = Target { vel: calm, ..north };
        assert_eq!(a.l1_track_accel(&rest, calm, 10.0, 0.7), 0.0);
        // atan(a / g) within the roll limit; the 45-degree loiter floor at 125 m/s.
        assert!((bank_for(1e6, 0.5) - 0.5).abs() < 1e-6);
        assert!((bank_for(G_MPS2, 1.0) - std::f32::consts::FRAC_PI_4).abs() < 1e-6);
        let floor = loiter_floor_m(125.0, std::f32::consts::FRAC_PI_4);
        assert!((floor - 1.05 * 1593.30).abs() < 0.5, "{floor}");
    }
}
