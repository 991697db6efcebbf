//! How the kinematic fixed-wing (`--fdm kinematic` under `--airframe fixed-wing` or a custom
//! envelope) answers its autopilot's bank and airspeed demand ([`FixedWing::step`]): the
//! response JSBSim's A-4 shows under the same autopilot loops, reduced to four physical
//! effects, each identified once on JSBSim 1.3.3 from 100 to 200 m/s at 5000 m (45 degree
//! bank and 25 m/s airspeed steps, `tools/fdm-compare --steps-only`; docs/firmware-sim.md,
//! "A trusted flight model"):
//!
//! - **Roll**: the autopilot's roll loop (`super::control::RollLoop`, the law JSBSim's
//!   aircraft fly, with the envelope's roll time constant and roll-rate limit) moves an
//!   aileron, and the roll rate follows it through the one-degree-of-freedom roll mode
//!   `dp/dt = (ROLL_AUTHORITY_RAD_S * aileron - p) / ROLL_MODE_TAU_S`, the authority
//!   growing with the airspeed (as `v^1.5`) and the time constant falling with it (`1 / v`:
//!   the roll damping grows with the dynamic pressure over `v`).
//! - **Turn**: the lateral acceleration is [`TURN_EFFICIENCY`] times `g tan(bank)`.
//! - **Lift lag**: the turn rate follows that value with [`LIFT_LAG_S`], scaling with the
//!   inverse of the dynamic pressure (the time the pitch loop takes to pull the turn's lift).
//! - **Airspeed**: a first-order lag of [`AIRSPEED_LAG_S`] within the envelope's
//!   acceleration and deceleration limits.
//!
//! It does not model the sideslip (JSBSim's nose yaws ahead of its path in a roll-in: its
//! body yaw rate rises in 0.6 s and peaks at up to 2.2 times its steady value), the
//! altitude, or the engine; the paper-era vehicle never comes here (`super::airframe`).

use super::control::RollLoop;
use runtime::airframe::Envelope;

/// The airspeed at which the roll mode's and the lift lag's constants are given, m/s.
pub const REFERENCE_AIRSPEED_MPS: f32 = 125.0;
/// The airspeeds the constants were identified over, m/s: what JSBSim's A-4 flies
/// (`super::fdm::MIN_AIRSPEED_MPS` to the envelope's 200). Outside them the values at the
/// nearer end hold: the A-4 does not fly slower, and its laws extrapolated to 50 m/s (a
/// roll authority of a quarter, a lift lag of 1.4 s) would be a guess, not a measurement.
pub const IDENTIFIED_MPS: (f32, f32) = (100.0, 200.0);
/// Steady roll rate per unit of aileron at [`REFERENCE_AIRSPEED_MPS`], rad/s (scales with
/// `v^1.5`). With [`ROLL_MODE_TAU_S`] and the exponent, the least-squares fit of the roll
/// loop over this roll mode to JSBSim's bank in 45 degree roll-ins at 100, 125 and 200 m/s
/// at once: 1.45, 0.84 and 0.82 degrees RMS over 8 s (fits at each speed alone: 1.43, 0.83,
/// 0.79). The exponent is 1 for constant aerodynamic coefficients (aileron moment over roll
/// damping, `q / (q / v)`); the A-4's 1.5 fits its three speeds better (1.72, 0.84, 1.01
/// with 1).
pub const ROLL_AUTHORITY_RAD_S: f32 = 1.55;
/// The roll mode's time constant at [`REFERENCE_AIRSPEED_MPS`], s (scales with `1 / v`).
pub const ROLL_MODE_TAU_S: f32 = 0.22;
/// The share of `g tan(bank)` the A-4 turns with, its rudder at trim (the loops do not
/// coordinate): JSBSim's steady course rate at a held bank is 0.912, 0.875, 0.865 and 0.835
/// of `g tan(bank) / v` at 100, 125, 150 and 200 m/s, the same at 25, 35 and 45 degrees
/// (0.880, 0.878, 0.882 at 125 m/s), and its load factor at 45 degrees 1.28-1.30, not 1.41.
/// This is their mean; it is within 5 % of each.
pub const TURN_EFFICIENCY: f32 = 0.87;
/// The lift lag at [`REFERENCE_AIRSPEED_MPS`], s (scales with `1 / v^2`): the first-order
/// lag from `g tan(bank) / v` (at JSBSim's own bank, times its steady share) to JSBSim's
/// course rate that fits best is 0.38, 0.19, 0.16 and 0.08 s at 100, 125, 150 and 200 m/s;
/// `LIFT_LAG_S (125 / v)^2` with this value is their least-squares fit in logarithms.
pub const LIFT_LAG_S: f32 = 0.22;
/// The airspeed's time constant, s: JSBSim's 25 m/s steps take 8.7 s (10-90 %, up from
/// 125 m/s: full throttle, about 3.3 m/s^2 falling with the speed) and 9.3 s (down from
/// 200 m/s: idle, no speed brake, about 2.5 m/s^2), which a first-order lag of 4 s (10-90 %
/// in 2.2 lags) matches within 6 % on both; the envelope's +5 / -8 m/s^2 bound it too.
pub const AIRSPEED_LAG_S: f32 = 4.0;
/// The steepest bank any airframe reaches, rad (80 degrees): a structural bound that keeps
/// `tan(bank)` finite whatever an autopilot's roll limit is set to.
pub const BANK_STRUCTURAL_RAD: f32 = 80.0 * std::f32::consts::PI / 180.0;

/// What [`FixedWing::step`] integrates: bank, airspeed and turn rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Bank, rad (counter-clockwise turn positive).
    pub bank_rad: f32,
    /// Airspeed, m/s.
    pub airspeed_mps: f32,
    /// Turn rate of the air velocity, rad/s (counter-clockwise positive).
    pub turn_rate: f32,
}

/// The kinematic fixed-wing's roll state: its roll rate and its autopilot's roll loop.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FixedWing {
    /// Roll rate, rad/s (counter-clockwise turn positive).
    pub roll_rate: f32,
    /// The autopilot's roll loop (its integrator).
    roll_loop: RollLoop,
}

impl FixedWing {
    /// Integrates `dt` seconds of `m` toward a commanded bank (rad, already within the
    /// autopilot's roll limit) and airspeed (m/s, within its airspeed limits) within
    /// envelope `e`: roll first, then airspeed, then the turn.
    pub fn step(
        &mut self,
        e: &Envelope,
        bank_cmd: f32,
        speed_cmd: f32,
        m: Motion,
        dt: f32,
    ) -> Motion {
        let identified = |v: f32| v.clamp(IDENTIFIED_MPS.0, IDENTIFIED_MPS.1);
        let scale = identified(m.airspeed_mps) / REFERENCE_AIRSPEED_MPS;
        let (aileron, _, _) = self.roll_loop.step(
            e,
            0.0,
            f64::from(bank_cmd - m.bank_rad),
            f64::from(self.roll_rate),
            f64::from(dt),
        );
        let lag = (dt * scale / ROLL_MODE_TAU_S).min(1.0);
        let authority = ROLL_AUTHORITY_RAD_S * scale * scale.sqrt();
        self.roll_rate += (authority * aileron as f32 - self.roll_rate) * lag;
        let bank_rad =
            (m.bank_rad + self.roll_rate * dt).clamp(-BANK_STRUCTURAL_RAD, BANK_STRUCTURAL_RAD);
        let dv = ((speed_cmd - m.airspeed_mps) * (dt / AIRSPEED_LAG_S).min(1.0))
            .clamp(-e.decel_max_mps2 * dt, e.accel_max_mps2 * dt);
        // A positive airspeed keeps g tan(bank) / v finite.
        let airspeed_mps = (m.airspeed_mps + dv).max(1.0);
        let scale = identified(airspeed_mps) / REFERENCE_AIRSPEED_MPS;
        let turn = TURN_EFFICIENCY * Envelope::turn_rate(bank_rad, airspeed_mps);
        let lag = (dt * scale * scale / LIFT_LAG_S).min(1.0);
        Motion {
            bank_rad,
            airspeed_mps,
            turn_rate: m.turn_rate + (turn - m.turn_rate) * lag,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::airframe::G_MPS2;

    const E: Envelope = Envelope::FIXED_WING;
    const DT: f32 = 0.01;

    /// `seconds` of a bank and airspeed demand from wings level at `v`, one sample per step.
    fn fly(v: f32, bank_cmd: f32, speed_cmd: f32, seconds: f32) -> Vec<Motion> {
        let mut fw = FixedWing::default();
        let mut m = Motion {
            bank_rad: 0.0,
            airspeed_mps: v,
            turn_rate: 0.0,
        };
        let mut out = vec![m];
        for _ in 0..(seconds / DT) as usize {
            m = fw.step(&E, bank_cmd, speed_cmd, m, DT);
            out.push(m);
        }
        out
    }

    /// 10-90 % rise time of `xs` (one sample per step) from its first value to `to`, s.
    fn rise(xs: &[f32], to: f32) -> f32 {
        let from = xs[0];
        let at = |f: f32| {
            xs.iter()
                .position(|x| (x - from) / (to - from) >= f)
                .expect("reached") as f32
                * DT
        };
        at(0.9) - at(0.1)
    }

    #[test]
    fn a_held_bank_turns_at_the_a4s_share_of_a_coordinated_turn() {
        // 0.87 g tan(45) / 125 = 0.06826 rad/s (3.911 deg/s); JSBSim's A-4: 3.97 deg/s.
        let m = *fly(125.0, E.bank_max_rad, 125.0, 30.0).last().unwrap();
        let ideal = G_MPS2 / 125.0;
        assert!(
            (m.turn_rate / ideal - TURN_EFFICIENCY).abs() < 0.01,
            "{m:?}"
        );
        let jsbsim = 3.97f32.to_radians();
        assert!((m.turn_rate / jsbsim - 1.0).abs() < 0.05, "{m:?}");
        assert!((m.bank_rad - E.bank_max_rad).abs() < 1e-3 && m.airspeed_mps == 125.0);
    }

    #[test]
    fn a_25_mps_step_takes_the_a4s_time() {
        // Up from 125: +5 m/s^2 (the envelope) while the lag asks more, for the first 5 m/s
        // (10 % at 0.5 s), then the 4 s lag from 20 m/s off to 2.5: 4 ln 8 = 8.32 s more,
        // 90 % at 9.32 s: 8.82 s. JSBSim (full throttle): 8.75 s.
        // Down from 200: 25 / 4 = 6.25 m/s^2 is inside -8, a plain lag: 4 ln 9 = 8.79 s.
        // JSBSim (idle, no speed brake): 9.32 s.
        for (from, to, expected, jsbsim) in [(125.0, 150.0, 8.82, 8.75), (200.0, 175.0, 8.79, 9.32)]
        {
            let speeds: Vec<f32> = fly(from, 0.0, to, 40.0)
                .iter()
                .map(|m| m.airspeed_mps)
                .collect();
            let r = rise(&speeds, to);
            assert!(
                (r - expected).abs() < 0.05 && (r / jsbsim - 1.0).abs() < 0.1,
                "{from} -> {to}: {r}"
            );
        }
    }

    #[test]
    fn a_roll_in_takes_the_a4s_time_and_overshoots_like_it() {
        // JSBSim's A-4, 45 degrees at 125 m/s: bank 10-90 % in 1.29 s, peak 49.7 degrees;
        // at 200 m/s 1.18 s, peak 46.0.
        for (v, jsbsim_rise, jsbsim_peak) in [(125.0, 1.29, 49.7), (200.0, 1.18, 46.0)] {
            let banks: Vec<f32> = fly(v, E.bank_max_rad, v, 20.0)
                .iter()
                .map(|m| m.bank_rad)
                .collect();
            let r = rise(&banks, E.bank_max_rad);
            assert!((r / jsbsim_rise - 1.0).abs() < 0.1, "{v}: {r}");
            let peak = banks.iter().fold(0.0f32, |a, &b| a.max(b)).to_degrees();
            assert!((peak - jsbsim_peak).abs() < 2.0, "{v}: {peak}");
        }
    }

    #[test]
    fn the_turn_follows_the_bank_behind_the_lift_lag() {
        // Bank held at 45 degrees from a zero turn rate at 125 m/s: after one lift lag the
        // turn rate is 1 - 1/e = 63 % of its steady value.
        let mut fw = FixedWing::default();
        let mut m = Motion {
            bank_rad: E.bank_max_rad,
            airspeed_mps: 125.0,
            turn_rate: 0.0,
        };
        // Hold the bank: the roll loop sees no error, the roll rate stays 0.
        for _ in 0..(LIFT_LAG_S / DT).round() as usize {
            m = fw.step(&E, E.bank_max_rad, 125.0, m, DT);
        }
        let steady = TURN_EFFICIENCY * G_MPS2 / 125.0;
        assert!((m.turn_rate / steady - 0.634).abs() < 0.01, "{m:?}");
        assert_eq!(m.bank_rad, E.bank_max_rad);
    }

    #[test]
    fn below_the_a4s_floor_the_floors_constants_hold() {
        // The same roll-in at 50 and at 100 m/s: the same banks (the roll mode is the one
        // identified at 100 m/s); the 50 m/s turn is twice as fast.
        let slow = fly(50.0, E.bank_max_rad, 50.0, 10.0);
        let floor = fly(100.0, E.bank_max_rad, 100.0, 10.0);
        for (a, b) in slow.iter().zip(&floor) {
            assert_eq!(a.bank_rad, b.bank_rad);
        }
        let (a, b) = (slow.last().unwrap(), floor.last().unwrap());
        assert!(
            (a.turn_rate / b.turn_rate - 2.0).abs() < 1e-3,
            "{a:?} {b:?}"
        );
    }
}
