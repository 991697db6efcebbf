//! The airframe a mission is flown with: how one decision's action becomes one decision
//! period of flight (docs/spec.md section 2a).
//!
//! - [`Airframe::Paper`] is paper eq. 1 bit for bit ([`Uav::advance`]): the heading jumps
//!   by up to 45 degrees and the speed to the commanded one at once, whatever the speed.
//! - [`Airframe::Envelope`] flies an [`Envelope`]: coordinated turns only, with the bank
//!   limited to `bank_max_rad` (turn rate `g tan(bank) / v`, so slower is tighter), a roll
//!   that lags the demand (first order, `roll_tau_s`, rate limited), airspeed kept inside
//!   `[speed_min_mps, speed_max_mps]` and changed within the acceleration and deceleration
//!   limits. One decision is [`SUBSTEPS`] explicit steps of [`SUBSTEP_S`]: constant work,
//!   `libm` only, so a Cortex-M4F computes the same bits as the host.
//!
//! Under an envelope the action keeps its four numbers but the turn component is a bank
//! demand as a fraction of `bank_max_rad` and the speed component the commanded airspeed,
//! mapped linearly onto the envelope's speed range.
//!
//! It does not decide what to fly (the policy or the planner do), judge the mission
//! ([`crate::mission`]) or model an autopilot's guidance: the envelope is what any
//! autopilot on its default limits can follow.

use crate::geometry::{wrap_angle, Vec2};
use crate::kinematics::{clamp_unit, Command, Uav, DECISION_PERIOD_S};
use core::fmt;

/// Standard gravity, m/s^2.
pub const G_MPS2: f32 = 9.806_65;
/// Integration steps per decision under an [`Envelope`].
pub const SUBSTEPS: u32 = 10;
/// Integration steps per decision of [`Airframe::predict`], the mission computer's
/// prediction of where a vehicle flying the envelope will be: each step costs the MCU about
/// 3,000 instructions (libm's `f32` trigonometry runs in soft `f64` on a Cortex-M4F), and
/// two steps of 0.5 s land within a few metres of the ten of training (tested).
pub const PREDICT_SUBSTEPS: u32 = 2;
/// Length of one integration step, s.
pub const SUBSTEP_S: f32 = DECISION_PERIOD_S / SUBSTEPS as f32;

/// Degrees to radians.
const DEG: f32 = core::f32::consts::PI / 180.0;

/// The limits of a fixed-wing airframe flying coordinated turns at constant altitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Envelope {
    /// Largest bank angle, rad (load factor `1 / cos(bank_max_rad)`).
    pub bank_max_rad: f32,
    /// Time constant of the roll toward the demanded bank, s.
    pub roll_tau_s: f32,
    /// Largest roll rate, rad/s.
    pub roll_rate_max_rad_s: f32,
    /// Slowest airspeed, m/s (above the stall with margin).
    pub speed_min_mps: f32,
    /// Fastest airspeed, m/s.
    pub speed_max_mps: f32,
    /// Largest longitudinal acceleration, m/s^2.
    pub accel_max_mps2: f32,
    /// Largest longitudinal deceleration (a positive number), m/s^2.
    pub decel_max_mps2: f32,
}

/// Why a custom [`Envelope`] is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EnvelopeError {
    /// `bank_max_rad` is not in `(0, 80 deg]`.
    BankMax,
    /// `roll_tau_s` is not finite or shorter than one [`SUBSTEP_S`] (the explicit step
    /// would overshoot).
    RollTau,
    /// `roll_rate_max_rad_s` is not a positive finite number.
    RollRate,
    /// The speed range is not `0 < speed_min_mps <= speed_max_mps`, finite.
    SpeedRange,
    /// An acceleration or deceleration limit is not a positive finite number.
    Acceleration,
}

impl fmt::Display for EnvelopeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            EnvelopeError::BankMax => "bank_max_deg must be in (0, 80]",
            EnvelopeError::RollTau => "roll_tau_s must be at least 0.1 s (one substep)",
            EnvelopeError::RollRate => "roll_rate_max_deg_s must be a positive number",
            EnvelopeError::SpeedRange => "speeds must satisfy 0 < speed_min_mps <= speed_max_mps",
            EnvelopeError::Acceleration => {
                "accel_max_mps2 and decel_max_mps2 must be positive numbers"
            }
        })
    }
}

impl Envelope {
    /// The `fixed-wing` envelope (values and sources in docs/spec.md section 2a): bank at
    /// most 45 degrees (n <= 1.41, inside PX4's default `FW_R_LIM` of 50 degrees and
    /// ArduPlane's `ROLL_LIMIT_DEG` of 45), roll time constant 0.5 s, roll rate at most
    /// 60 deg/s, the paper's 50-200 m/s, +5 / -8 m/s^2.
    pub const FIXED_WING: Envelope = Envelope {
        bank_max_rad: 45.0 * DEG,
        roll_tau_s: 0.5,
        roll_rate_max_rad_s: 60.0 * DEG,
        speed_min_mps: 50.0,
        speed_max_mps: 200.0,
        accel_max_mps2: 5.0,
        decel_max_mps2: 8.0,
    };

    /// Checks a custom envelope (the boundary; afterwards [`Airframe::advance`] trusts it).
    pub fn validate(&self) -> Result<(), EnvelopeError> {
        let pos = |x: f32| x.is_finite() && x > 0.0;
        if !(pos(self.bank_max_rad) && self.bank_max_rad <= 80.0 * DEG) {
            return Err(EnvelopeError::BankMax);
        }
        if !(self.roll_tau_s.is_finite() && self.roll_tau_s >= SUBSTEP_S) {
            return Err(EnvelopeError::RollTau);
        }
        if !pos(self.roll_rate_max_rad_s) {
            return Err(EnvelopeError::RollRate);
        }
        if !(pos(self.speed_min_mps)
            && self.speed_max_mps.is_finite()
            && self.speed_min_mps <= self.speed_max_mps)
        {
            return Err(EnvelopeError::SpeedRange);
        }
        if !(pos(self.accel_max_mps2) && pos(self.decel_max_mps2)) {
            return Err(EnvelopeError::Acceleration);
        }
        Ok(())
    }

    /// The commanded airspeed for a unit speed component: linear onto the speed range.
    pub fn airspeed_for(&self, speed_unit: f32) -> f32 {
        let mid = 0.5 * (self.speed_min_mps + self.speed_max_mps);
        let half = 0.5 * (self.speed_max_mps - self.speed_min_mps);
        mid + half * clamp_unit(speed_unit)
    }

    /// The unit speed component that commands `speed_mps` (inverse of
    /// [`Envelope::airspeed_for`], clamped).
    pub fn speed_unit(&self, speed_mps: f32) -> f32 {
        let mid = 0.5 * (self.speed_min_mps + self.speed_max_mps);
        let half = 0.5 * (self.speed_max_mps - self.speed_min_mps);
        if half > 0.0 {
            clamp_unit((speed_mps - mid) / half)
        } else {
            0.0
        }
    }

    /// The steady turn rate at `bank_rad` and `speed_mps`, rad/s: `g tan(bank) / v`.
    pub fn turn_rate(bank_rad: f32, speed_mps: f32) -> f32 {
        G_MPS2 * libm::tanf(bank_rad) / speed_mps
    }

    /// The steady turn radius at full bank and `speed_mps`, m: `v^2 / (g tan(bank_max))`.
    pub fn min_turn_radius_m(&self, speed_mps: f32) -> f32 {
        speed_mps * speed_mps / (G_MPS2 * libm::tanf(self.bank_max_rad))
    }

    /// Flies one decision period in `substeps` explicit steps (see the module docs);
    /// returns the largest load factor of its substeps.
    fn advance(&self, s: &mut FlightState, turn_unit: f32, speed_unit: f32, substeps: u32) -> f32 {
        // For SUBSTEPS this is SUBSTEP_S to the bit (the same division).
        let dt = DECISION_PERIOD_S / substeps as f32;
        let bank_cmd = clamp_unit(turn_unit) * self.bank_max_rad;
        let speed_cmd = self.airspeed_for(speed_unit);
        let roll_step = self.roll_rate_max_rad_s * dt;
        let (dv_up, dv_down) = (self.accel_max_mps2 * dt, self.decel_max_mps2 * dt);
        let mut bank = s.bank_rad;
        let mut v = s.uav.speed_mps;
        let mut psi = s.uav.psi;
        let mut pos = s.uav.pos;
        let mut peak: f32 = 1.0;
        // `within`, not `f32::clamp`: the bounds are not constants, and `clamp`'s check of
        // them would link float formatting (20 KB) into the MCU image; the values are the
        // same for every number (the bounds are ordered, the state is never NaN).
        let within = |x: f32, lo: f32, hi: f32| x.max(lo).min(hi);
        // A step longer than the roll time constant would overshoot the demand: the lag's
        // gain is capped at 1 (the prediction's 0.5 s steps against a custom 0.2 s roll).
        let gain = (dt / self.roll_tau_s).min(1.0);
        for _ in 0..substeps {
            // Roll: first-order lag toward the demand, rate limited, never past bank_max.
            let d = within((bank_cmd - bank) * gain, -roll_step, roll_step);
            bank = within(bank + d, -self.bank_max_rad, self.bank_max_rad);
            // Airspeed: toward the command within the limits, never outside the range.
            let dv = within(speed_cmd - v, -dv_down, dv_up);
            v = within(v + dv, self.speed_min_mps, self.speed_max_mps);
            // Coordinated turn at constant altitude: psi' = g tan(bank) / v, n = 1/cos(bank).
            let tan = libm::tanf(bank);
            psi = wrap_angle(psi + G_MPS2 * tan / v * dt);
            pos = pos + Vec2::from_heading(psi) * (v * dt / 1000.0);
            peak = peak.max(libm::sqrtf(1.0 + tan * tan));
        }
        s.bank_rad = bank;
        s.uav = Uav {
            pos,
            psi,
            speed_mps: v,
        };
        peak
    }
}

/// How a mission's UAVs fly (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Airframe {
    /// Paper eq. 1: any heading change up to 45 degrees per decision at any speed.
    Paper,
    /// A fixed-wing envelope.
    Envelope(Envelope),
}

impl Default for Airframe {
    /// `fixed-wing`, the airframe the shipped policy was trained on and what both
    /// autopilot profiles fly on their default roll limits; `paper` is chosen by name.
    fn default() -> Self {
        Airframe::FIXED_WING
    }
}

impl Airframe {
    /// The `fixed-wing` airframe: [`Envelope::FIXED_WING`].
    pub const FIXED_WING: Airframe = Airframe::Envelope(Envelope::FIXED_WING);
    /// The names [`Airframe::from_name`] accepts.
    pub const NAMES: [&'static str; 2] = ["paper", "fixed-wing"];

    /// The airframe's name: `paper`, `fixed-wing`, or `custom` for any other envelope.
    pub fn name(&self) -> &'static str {
        match self {
            Airframe::Paper => "paper",
            Airframe::Envelope(e) if *e == Envelope::FIXED_WING => "fixed-wing",
            Airframe::Envelope(_) => "custom",
        }
    }

    /// The named airframe (`paper` or `fixed-wing`).
    pub fn from_name(name: &str) -> Option<Airframe> {
        match name {
            "paper" => Some(Airframe::Paper),
            "fixed-wing" => Some(Airframe::FIXED_WING),
            _ => None,
        }
    }

    /// The envelope, if the airframe has one.
    pub fn envelope(&self) -> Option<&Envelope> {
        match self {
            Airframe::Paper => None,
            Airframe::Envelope(e) => Some(e),
        }
    }

    /// Flies one decision period from `state` with the action's unit turn and speed
    /// components (sanitised here). Returns the largest load factor during the period:
    /// under `paper` the one implied by turning `dpsi` in one period at the commanded
    /// speed, `sqrt(1 + (v dpsi / tau / g)^2)`.
    pub fn advance(&self, state: &mut FlightState, turn_unit: f32, speed_unit: f32) -> f32 {
        match self {
            Airframe::Paper => {
                let cmd = Command::from_unit(turn_unit, speed_unit);
                state.uav.advance(cmd);
                let a_n = cmd.speed_mps * cmd.dpsi / DECISION_PERIOD_S;
                state.bank_rad = libm::atanf(a_n / G_MPS2);
                load_factor(a_n)
            }
            Airframe::Envelope(e) => e.advance(state, turn_unit, speed_unit, SUBSTEPS),
        }
    }

    /// [`Airframe::advance`] in [`PREDICT_SUBSTEPS`] steps under an envelope (the same
    /// under `paper`): the mission computer's prediction, cheap enough for one decision on
    /// the MCU.
    pub fn predict(&self, state: &mut FlightState, turn_unit: f32, speed_unit: f32) -> f32 {
        match self {
            Airframe::Paper => self.advance(state, turn_unit, speed_unit),
            Airframe::Envelope(e) => e.advance(state, turn_unit, speed_unit, PREDICT_SUBSTEPS),
        }
    }
}

/// The load factor of a level flight with horizontal acceleration `a_n_mps2` normal to the
/// velocity: `sqrt(1 + (a_n / g)^2)`.
pub fn load_factor(a_n_mps2: f32) -> f32 {
    let r = a_n_mps2 / G_MPS2;
    libm::sqrtf(1.0 + r * r)
}

/// One UAV in flight: its kinematic state and its bank angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightState {
    /// Position, heading and airspeed.
    pub uav: Uav,
    /// Bank angle, rad, positive turning left (counter-clockwise).
    pub bank_rad: f32,
}

impl FlightState {
    /// Wings level at `uav`.
    pub fn level(uav: Uav) -> FlightState {
        FlightState { uav, bank_rad: 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_two_step_prediction_lands_within_metres_of_the_ten_step_flight() {
        // Over the envelope's corners (slowest and fastest, wings level and full bank, every
        // turn and speed demand), one decision of PREDICT_SUBSTEPS against SUBSTEPS. The
        // worst is the full-bank reversal at the slowest speed, where the roll (30 degrees
        // per 0.5 s step, 6 per 0.1 s) and hence the turn differ most.
        let a = Airframe::FIXED_WING;
        let (mut worst, mut worst_bank): (f32, f32) = (0.0, 0.0);
        for v in [50.0, 125.0, 200.0] {
            for bank in [-FW.bank_max_rad, 0.0, FW.bank_max_rad] {
                for turn in [-1.0, -0.5, 0.0, 0.5, 1.0] {
                    for speed in [-1.0, 0.0, 1.0] {
                        let (mut fine, mut coarse) = (at(v, bank), at(v, bank));
                        a.advance(&mut fine, turn, speed);
                        a.predict(&mut coarse, turn, speed);
                        let d_m = fine.uav.pos.dist(coarse.uav.pos) * 1000.0;
                        worst = worst.max(d_m);
                        assert!((fine.uav.speed_mps - coarse.uav.speed_mps).abs() < 1e-3);
                        // The roll lag of 0.5 s steps reaches a small demand in one step,
                        // ten 0.1 s steps 89 % of the way: a few degrees apart at most.
                        worst_bank = worst_bank.max((fine.bank_rad - coarse.bank_rad).abs());
                    }
                }
            }
        }
        assert!(
            worst < 12.0 && worst_bank < 0.1,
            "{worst} m, {worst_bank} rad"
        );
        assert!(
            worst > 1.0,
            "{worst} m: the prediction is coarser, not the same flight"
        );
        // Under `paper` the prediction is the flight.
        let (mut p, mut q) = (at(125.0, 0.0), at(125.0, 0.0));
        Airframe::Paper.advance(&mut p, 0.7, -0.2);
        Airframe::Paper.predict(&mut q, 0.7, -0.2);
        assert_eq!(p, q);
    }

    const FW: Envelope = Envelope::FIXED_WING;

    fn at(speed_mps: f32, bank_rad: f32) -> FlightState {
        FlightState {
            uav: Uav {
                pos: Vec2::new(50.0, 50.0),
                psi: 0.0,
                speed_mps,
            },
            bank_rad,
        }
    }

    #[test]
    fn names_round_trip_and_fixed_wing_is_valid() {
        for n in Airframe::NAMES {
            assert_eq!(Airframe::from_name(n).unwrap().name(), n);
        }
        assert_eq!(Airframe::from_name("jet"), None);
        assert_eq!(FW.validate(), Ok(()));
        let custom = Airframe::Envelope(Envelope {
            bank_max_rad: 0.5,
            ..FW
        });
        assert_eq!(custom.name(), "custom");
        assert_eq!(Airframe::default(), Airframe::FIXED_WING);
    }

    #[test]
    fn validation_names_the_bad_field() {
        let bad = |e: Envelope| e.validate().unwrap_err();
        assert_eq!(
            bad(Envelope {
                bank_max_rad: 0.0,
                ..FW
            }),
            EnvelopeError::BankMax
        );
        assert_eq!(
            bad(Envelope {
                bank_max_rad: 1.5,
                ..FW
            }),
            EnvelopeError::BankMax
        );
        assert_eq!(
            bad(Envelope {
                roll_tau_s: 0.05,
                ..FW
            }),
            EnvelopeError::RollTau
        );
        assert_eq!(
            bad(Envelope {
                roll_rate_max_rad_s: f32::NAN,
                ..FW
            }),
            EnvelopeError::RollRate
        );
        assert_eq!(
            bad(Envelope {
                speed_min_mps: 250.0,
                ..FW
            }),
            EnvelopeError::SpeedRange
        );
        assert_eq!(
            bad(Envelope {
                decel_max_mps2: -1.0,
                ..FW
            }),
            EnvelopeError::Acceleration
        );
    }

    #[test]
    fn paper_is_eq_1_bit_for_bit() {
        for (t, v) in [(1.0, -1.0), (-0.3, 0.7), (0.0, 1.0), (f32::NAN, 2.0)] {
            let mut s = at(125.0, 0.0);
            let mut u = s.uav;
            let n = Airframe::Paper.advance(&mut s, t, v);
            u.advance(Command::from_unit(t, v));
            assert_eq!(s.uav, u);
            assert!(n >= 1.0);
        }
        // A full 45-degree turn in one second at 200 m/s: a_n = 200 * pi/4 = 157 m/s^2,
        // n = sqrt(1 + (157.08 / 9.80665)^2) = 16.05.
        let n = Airframe::Paper.advance(&mut at(125.0, 0.0), 1.0, 1.0);
        assert!((n - 16.05).abs() < 0.01, "{n}");
    }

    #[test]
    fn the_45_degree_bank_load_factor_is_1_414() {
        let mut s = at(125.0, FW.bank_max_rad);
        let n = Airframe::FIXED_WING.advance(&mut s, 1.0, 0.0);
        assert!((n - core::f32::consts::SQRT_2).abs() < 1e-4, "{n}");
        assert!((s.bank_rad - FW.bank_max_rad).abs() < 1e-6);
    }

    #[test]
    fn steady_turn_radius_is_v2_over_g_tan_bank() {
        // tan 45 = 1: r = v^2 / 9.80665 = 254.9 m at 50, 1593.3 m at 125, 4078.9 m at 200.
        for (v, r_m) in [(50.0f32, 254.93f32), (125.0, 1593.30), (200.0, 4078.86)] {
            assert!((FW.min_turn_radius_m(v) - r_m).abs() < 0.05 * r_m / 100.0 + 0.02);
            let unit = FW.speed_unit(v);
            let mut s = at(v, FW.bank_max_rad);
            // Heading +x, turning left: the centre is r to the north.
            let centre = s.uav.pos + Vec2::new(0.0, r_m / 1000.0);
            let period = 2.0 * core::f32::consts::PI * r_m / v;
            for _ in 0..(period as usize + 1) {
                Airframe::FIXED_WING.advance(&mut s, 1.0, unit);
                let d_m = s.uav.pos.dist(centre) * 1000.0;
                // The explicit substeps fly a polygon close to the circle: within 1 %.
                assert!((d_m - r_m).abs() < 0.01 * r_m, "v {v}: {d_m} m vs {r_m} m");
                assert_eq!(s.uav.speed_mps, v);
            }
        }
    }

    #[test]
    fn speed_ramps_at_the_limits() {
        // From 50 to 200 m/s at +5 m/s^2: 55 after one second, 60 after two.
        let mut s = at(50.0, 0.0);
        Airframe::FIXED_WING.advance(&mut s, 0.0, 1.0);
        assert!((s.uav.speed_mps - 55.0).abs() < 1e-3, "{}", s.uav.speed_mps);
        Airframe::FIXED_WING.advance(&mut s, 0.0, 1.0);
        assert!((s.uav.speed_mps - 60.0).abs() < 1e-3);
        // From 200 down at -8 m/s^2: 192 after one second.
        let mut s = at(200.0, 0.0);
        Airframe::FIXED_WING.advance(&mut s, 0.0, -1.0);
        assert!((s.uav.speed_mps - 192.0).abs() < 1e-3);
        // Straight and level: 0.2 km minus half the deceleration's loss, 0.1 s steps:
        // sum over k = 1..10 of (200 - 0.8 k) * 0.1 m = 195.6 m.
        let mut s = at(200.0, 0.0);
        let x0 = s.uav.pos.x;
        Airframe::FIXED_WING.advance(&mut s, 0.0, -1.0);
        assert!(((s.uav.pos.x - x0) * 1000.0 - 195.6).abs() < 0.01);
    }

    #[test]
    fn roll_lags_and_is_rate_limited() {
        // From wings level to a 45-degree demand: the first substep asks for
        // 45 * 0.1 / 0.5 = 9 degrees, more than the 6 degrees a 60 deg/s rate allows.
        let mut s = at(125.0, 0.0);
        let mut one = s;
        Airframe::FIXED_WING.advance(&mut one, 1.0, 0.0);
        // 6, 12, 18, then the lag: 23.4, 27.7, 31.2, 33.9, 36.2, 37.9, 39.3 degrees.
        assert!(
            one.bank_rad > 30.0 * DEG && one.bank_rad < 45.0 * DEG,
            "{}",
            one.bank_rad / DEG
        );
        // After a few seconds the bank has settled at the demand.
        for _ in 0..5 {
            Airframe::FIXED_WING.advance(&mut s, 1.0, 0.0);
        }
        assert!((s.bank_rad - 45.0 * DEG).abs() < 0.01 * DEG);
        // A half demand settles at half the bank.
        for _ in 0..8 {
            Airframe::FIXED_WING.advance(&mut s, 0.5, 0.0);
        }
        assert!((s.bank_rad - 22.5 * DEG).abs() < 0.01 * DEG);
    }

    proptest! {
        /// For any action sequence the load factor stays within 1 / cos(bank_max) and the
        /// airspeed inside its range.
        #[test]
        fn the_envelope_holds_for_any_actions(
            actions in proptest::collection::vec((proptest::num::f32::ANY, proptest::num::f32::ANY), 1..40),
            v0 in 50.0f32..200.0,
        ) {
            let mut s = at(v0, 0.0);
            let n_max = 1.0 / libm::cosf(FW.bank_max_rad);
            for (t, v) in actions {
                let n = Airframe::FIXED_WING.advance(&mut s, t, v);
                prop_assert!((1.0..=n_max * (1.0 + 1e-6)).contains(&n), "{}", n);
                prop_assert!(s.bank_rad.abs() <= FW.bank_max_rad);
                prop_assert!((FW.speed_min_mps..=FW.speed_max_mps).contains(&s.uav.speed_mps));
                prop_assert!(s.uav.pos.x.is_finite() && s.uav.pos.y.is_finite());
            }
        }
    }
}
