//! The autopilot's inner loops over a flight-dynamics model (`--fdm jsbsim`): a bank, an
//! airspeed and an altitude demand become JSBSim's normalised surface and throttle commands
//! (`fcs/*-cmd-norm`), as a fixed-wing autopilot's attitude and TECS loops do.
//!
//! - Roll: the bank error over the envelope's roll time constant is a roll-rate demand,
//!   limited to the envelope's roll rate; a PI loop on the roll-rate error moves the
//!   ailerons (PX4's `FW_R_TC` and `FW_RR_P`/`FW_RR_I`, ArduPlane's `RLL2SRV_TCONST` and
//!   `RLL_RATE_P`/`_I`, in shape; the gains are ours, tuned on JSBSim's A-4).
//! - Altitude: the altitude error is a climb-rate demand (limited); a PI loop on the
//!   climb-rate error plus the extra load factor of the bank (`1/cos(bank) - 1`, scaled
//!   by the inverse of the dynamic pressure) moves the elevator.
//! - Speed (TECS-like, on the total energy rate): the airspeed error is an acceleration
//!   demand within the envelope's acceleration and deceleration limits; the throttle moves
//!   on the error of the specific total energy rate (`dv/dt / g + dh/dt / v`) from its trim
//!   value, PI. No speed brake, as TECS has none: the deceleration is the airframe's drag.
//!
//! Every integrator stops while its output is saturated in the error's direction (no
//! wind-up). The loops do not decide what to fly (the simulated autopilot's guidance
//! does, `super::px4`, `super::arduplane`), and know no process or pipe (`super::fdm`).

use runtime::airframe::{Envelope, G_MPS2};

/// The envelope the loops respect: roll time constant, roll rate, accelerations.
const ENVELOPE: Envelope = Envelope::FIXED_WING;
/// Roll-rate error to aileron, proportional, per rad/s.
const ROLL_RATE_P: f64 = 0.5;
/// Roll-rate error to aileron, integral, per rad.
const ROLL_RATE_I: f64 = 0.5;
/// Altitude error to climb-rate demand, 1/s.
const CLIMB_GAIN: f64 = 0.25;
/// Largest climb or sink rate demanded, m/s.
const CLIMB_MAX_MPS: f64 = 10.0;
/// Climb-rate error to elevator, proportional, per m/s (negative elevator pulls).
const CLIMB_P: f64 = 0.02;
/// Climb-rate error to elevator, integral, per m.
const CLIMB_I: f64 = 0.004;
/// Elevator per unit of extra load factor in a turn (feed-forward) at
/// [`TURN_REFERENCE_MPS`]; it scales with the inverse of the dynamic pressure.
const TURN_ELEVATOR: f64 = 0.3;
/// Airspeed at which [`TURN_ELEVATOR`] holds, m/s.
const TURN_REFERENCE_MPS: f64 = 130.0;
/// Airspeed error to acceleration demand, 1/s.
const SPEED_GAIN: f64 = 0.4;
/// Total energy rate error to throttle, proportional (per g of specific energy rate).
const ENERGY_P: f64 = 3.0;
/// Total energy rate error to throttle, integral.
const ENERGY_I: f64 = 1.0;
/// Time constant of the measured acceleration's filter, s.
const ACCEL_FILTER_S: f64 = 0.2;

/// What the autopilot's guidance wants of the airframe now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Demand {
    /// Bank angle, rad (right wing down positive), already within the roll limit.
    pub bank_rad: f64,
    /// True airspeed, m/s, already within the airframe's limits.
    pub airspeed_mps: f64,
    /// Altitude above sea level, m.
    pub altitude_m: f64,
}

/// What the loops measure of the airframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensed {
    /// Roll, rad.
    pub roll_rad: f64,
    /// Body roll rate, rad/s.
    pub roll_rate: f64,
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Altitude above sea level, m.
    pub altitude_m: f64,
    /// Climb rate, m/s.
    pub climb_mps: f64,
}

/// JSBSim's normalised commands: aileron, elevator, rudder in [-1, 1], throttle in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Surfaces {
    /// `fcs/aileron-cmd-norm`.
    pub aileron: f64,
    /// `fcs/elevator-cmd-norm` (negative pulls).
    pub elevator: f64,
    /// `fcs/throttle-cmd-norm`.
    pub throttle: f64,
    /// `fcs/rudder-cmd-norm` (the model's own yaw damper coordinates: held at trim).
    pub rudder: f64,
}

/// Which loops ran at a limit in one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Saturated {
    /// The aileron at full deflection or the roll-rate demand at the envelope's limit.
    pub roll: bool,
    /// The elevator at full deflection.
    pub pitch: bool,
    /// The throttle at idle or full while the speed is off its demand.
    pub throttle: bool,
}

impl Saturated {
    /// Whether any loop was at its limit.
    pub fn any(&self) -> bool {
        self.roll || self.pitch || self.throttle
    }
}

/// The roll loop: the bank error over the envelope's roll time constant is a roll-rate
/// demand within the envelope's roll rate, and a PI loop on the roll-rate error moves the
/// aileron. The one roll law: JSBSim's aircraft fly it here, and the kinematic fixed-wing
/// flies it over its identified roll mode (`super::response`). Sign-symmetric: it works in
/// whichever roll convention its caller measures bank and rate in.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RollLoop {
    /// The roll-rate error's integral, rad.
    integral: f64,
}

impl RollLoop {
    /// The aileron (normalised, within [-1, 1], from `trim`) for a bank error of `error_rad`
    /// at roll rate `rate` (rad/s) for the next `dt` s within envelope `e`; whether the
    /// roll-rate demand was at the envelope's limit, and whether the aileron was.
    pub fn step(
        &mut self,
        e: &Envelope,
        trim: f64,
        error_rad: f64,
        rate: f64,
        dt: f64,
    ) -> (f64, bool, bool) {
        let p_max = f64::from(e.roll_rate_max_rad_s);
        let (p_cmd, p_sat) = limit(error_rad / f64::from(e.roll_tau_s), -p_max, p_max);
        let p_err = p_cmd - rate;
        let raw = trim + ROLL_RATE_P * p_err + ROLL_RATE_I * self.integral;
        let (aileron, a_sat) = limit(raw, -1.0, 1.0);
        integrate(&mut self.integral, p_err, dt, a_sat, 1.0, raw, 0.0);
        (aileron, p_sat, a_sat)
    }
}

/// The loops' state: integrators from the trim, the filtered acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InnerLoops {
    trim: Surfaces,
    roll: RollLoop,
    climb_i: f64,
    energy_i: f64,
    accel: f64,
    last_airspeed: Option<f64>,
}

/// `x` clamped to `[lo, hi]`, and whether it was outside.
fn limit(x: f64, lo: f64, hi: f64) -> (f64, bool) {
    let y = x.clamp(lo, hi);
    (y, y != x)
}

/// Adds `err * dt` to `acc` unless the output it feeds (`sat`) is at its limit and the
/// error would push it further (`push`: the sign of the output's response to the error).
fn integrate(acc: &mut f64, err: f64, dt: f64, sat: bool, push: f64, out: f64, mid: f64) {
    let further = (out - mid) * push * err > 0.0;
    if !(sat && further) {
        *acc += err * dt;
    }
}

impl InnerLoops {
    /// Loops starting from `trim` (JSBSim's trimmed commands), integrators empty.
    pub fn new(trim: Surfaces) -> InnerLoops {
        InnerLoops {
            trim,
            roll: RollLoop::default(),
            climb_i: 0.0,
            energy_i: 0.0,
            accel: 0.0,
            last_airspeed: None,
        }
    }

    /// The commands for the next `dt` seconds toward `d` from `s`, and which loops were at
    /// a limit.
    pub fn step(&mut self, d: Demand, s: &Sensed, dt: f64) -> (Surfaces, Saturated) {
        // Roll: bank error -> roll-rate demand -> PI -> aileron.
        let (aileron, p_sat, a_sat) = self.roll.step(
            &ENVELOPE,
            self.trim.aileron,
            d.bank_rad - s.roll_rad,
            s.roll_rate,
            dt,
        );

        // Altitude: error -> climb demand -> PI (+ the turn's load factor) -> elevator.
        let climb_cmd =
            (CLIMB_GAIN * (d.altitude_m - s.altitude_m)).clamp(-CLIMB_MAX_MPS, CLIMB_MAX_MPS);
        let c_err = climb_cmd - s.climb_mps;
        let extra_g = 1.0 / s.roll_rad.cos().max(0.5) - 1.0;
        let per_g = TURN_ELEVATOR * (TURN_REFERENCE_MPS / s.airspeed_mps.max(1.0)).powi(2);
        let raw = self.trim.elevator - CLIMB_P * c_err - CLIMB_I * self.climb_i - per_g * extra_g;
        let (elevator, e_sat) = limit(raw, -1.0, 1.0);
        integrate(&mut self.climb_i, c_err, dt, e_sat, -1.0, raw, 0.0);

        // Speed: TECS-like, on the specific total energy rate.
        if let Some(last) = self.last_airspeed {
            let measured = (s.airspeed_mps - last) / dt;
            self.accel += (measured - self.accel) * (dt / ACCEL_FILTER_S).min(1.0);
        }
        self.last_airspeed = Some(s.airspeed_mps);
        let accel_cmd = (SPEED_GAIN * (d.airspeed_mps - s.airspeed_mps)).clamp(
            -f64::from(ENVELOPE.decel_max_mps2),
            f64::from(ENVELOPE.accel_max_mps2),
        );
        let v = s.airspeed_mps.max(1.0);
        let e_err = (accel_cmd / G_MPS2 as f64 + climb_cmd / v)
            - (self.accel / G_MPS2 as f64 + s.climb_mps / v);
        let raw = self.trim.throttle + ENERGY_P * e_err + ENERGY_I * self.energy_i;
        let (throttle, t_sat) = limit(raw, 0.0, 1.0);
        integrate(&mut self.energy_i, e_err, dt, t_sat, 1.0, raw, 0.5);

        let surfaces = Surfaces {
            aileron,
            elevator,
            throttle,
            rudder: self.trim.rudder,
        };
        let saturated = Saturated {
            roll: a_sat || p_sat,
            pitch: e_sat,
            throttle: t_sat && (d.airspeed_mps - s.airspeed_mps).abs() > 1.0,
        };
        (surfaces, saturated)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(v: f64) -> Sensed {
        Sensed {
            roll_rad: 0.0,
            roll_rate: 0.0,
            airspeed_mps: v,
            altitude_m: 5000.0,
            climb_mps: 0.0,
        }
    }

    fn demand(bank_deg: f64, v: f64, h: f64) -> Demand {
        Demand {
            bank_rad: bank_deg.to_radians(),
            airspeed_mps: v,
            altitude_m: h,
        }
    }

    const TRIM: Surfaces = Surfaces {
        aileron: 0.0,
        elevator: -0.05,
        throttle: 0.4,
        rudder: 0.0,
    };

    #[test]
    fn on_its_demands_it_holds_the_trim() {
        let mut l = InnerLoops::new(TRIM);
        for _ in 0..100 {
            let (u, sat) = l.step(demand(0.0, 150.0, 5000.0), &level(150.0), 0.01);
            assert_eq!(u, TRIM);
            assert!(!sat.any());
        }
    }

    #[test]
    fn each_loop_moves_its_control_the_right_way() {
        let mut l = InnerLoops::new(TRIM);
        let (u, sat) = l.step(demand(40.0, 150.0, 5000.0), &level(150.0), 0.01);
        assert!(
            u.aileron > 0.0 && sat.roll,
            "right bank: right aileron, rate at its limit"
        );
        let mut l = InnerLoops::new(TRIM);
        let (u, _) = l.step(demand(0.0, 150.0, 5100.0), &level(150.0), 0.01);
        assert!(u.elevator < TRIM.elevator, "climb: pull");
        let mut l = InnerLoops::new(TRIM);
        let (u, _) = l.step(demand(0.0, 190.0, 5000.0), &level(150.0), 0.01);
        assert!(u.throttle > TRIM.throttle, "faster: more throttle");
        let (u, _) = InnerLoops::new(TRIM).step(demand(0.0, 100.0, 5000.0), &level(150.0), 0.01);
        assert!(u.throttle < TRIM.throttle, "slower: less throttle");
        // A bank held: the turn's extra load factor pulls before any climb error.
        let banked = Sensed {
            roll_rad: 45f64.to_radians(),
            ..level(130.0)
        };
        let (u, _) = InnerLoops::new(TRIM).step(demand(45.0, 130.0, 5000.0), &banked, 0.01);
        assert!((u.elevator - (TRIM.elevator - TURN_ELEVATOR * (2f64.sqrt() - 1.0))).abs() < 1e-9);
    }

    #[test]
    fn a_saturated_throttle_does_not_wind_up() {
        let mut l = InnerLoops::new(TRIM);
        // Far too slow for a long time: full throttle, the integrator stops.
        for _ in 0..10_000 {
            let (u, sat) = l.step(demand(0.0, 200.0, 5000.0), &level(100.0), 0.01);
            assert_eq!(u.throttle, 1.0);
            assert!(sat.throttle);
        }
        let frozen = l.energy_i;
        // On speed at once: the throttle leaves full within a second, not after minutes.
        let mut left = None;
        for k in 0..100 {
            let (u, _) = l.step(demand(0.0, 200.0, 5000.0), &level(200.0), 0.01);
            if u.throttle < 1.0 {
                left = Some(k);
                break;
            }
        }
        assert!(left.is_some(), "wound up: integrator {frozen}");
    }
}
