//! The envelope guard's flight side: what the mission computer knows of how its vehicles
//! fly (the mission's [`Airframe`] and each vehicle's own roll and airspeed limits), the
//! setpoints it makes under an envelope, and the shaping of a setpoint whose implied turn
//! the envelope cannot fly.
//!
//! Under `paper` the guard here does nothing (no parameter reads, no shaping): the
//! setpoint stream is the paper-era one bit for bit. Under an envelope:
//!
//! - **Setpoints**: one decision of the action is flown through the runtime's
//!   [`Airframe::advance`] from the vehicle's track, with the bank the computer's own model
//!   reached at the previous decision: the setpoint is where that flight ends, so its turn
//!   is one the envelope flies (docs/spec.md section 2a).
//! - **Shaping** ([`EnvelopeGuard::shape`]): any setpoint whose heading change from the
//!   track exceeds what full bank turns in one decision at the slower of the two speeds is
//!   turned back to that limit (counted in `envelope_shaped`). The setpoints above never
//!   need it; it is the guard against anything else.
//! - **Start-up reads**: each vehicle is asked, by name with `PARAM_REQUEST_READ`, for its
//!   roll limit and airspeed limits (its profile's [`LimitParams`]), again every
//!   [`READ_RETRY_US`] until answered, at most [`READ_TRIES`] times. A vehicle whose roll
//!   limit is below the envelope's bank or whose airspeed range does not cover the
//!   envelope's cannot fly the policy's envelope: the computer says so once in STATUSTEXT,
//!   marks it in `envelope_unfit`, and **adapts**: it flies that vehicle in the
//!   intersection of the two (bank limit the smaller, airspeed range the overlap), so the
//!   policy's bank fraction and airspeed map onto what that vehicle can fly. If the
//!   intersection is empty it **refuses** the mission: the safe loiter for the rest of
//!   the flight (docs/autopilots.md, "Vehicle limits").
//!
//! What it does not do: send or parse frames (the computer does), decide anything.

use crate::protocol::SetpointFields;
use runtime::airframe::{Airframe, Envelope, FlightState, G_MPS2};
use runtime::geometry::wrap_angle;
use runtime::kinematics::DECISION_PERIOD_S;
use runtime::{Setpoint, Uav, Vec2};

/// Resend period of an unanswered parameter read, µs.
pub const READ_RETRY_US: u64 = 1_000_000;
/// Sends of one parameter read before it is given up.
pub const READ_TRIES: u8 = 3;

/// The names of an autopilot's limits, read at start-up (one [`LimitParams`] per profile).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LimitParams {
    /// The roll (bank) limit, in degrees (`FW_R_LIM`, `ROLL_LIMIT_DEG`).
    pub roll_limit_deg: &'static str,
    /// The slowest airspeed flown, m/s.
    pub airspeed_min: &'static str,
    /// The fastest airspeed flown, m/s.
    pub airspeed_max: &'static str,
}

impl LimitParams {
    /// The three names in read order.
    pub const fn names(&self) -> [&'static str; 3] {
        [self.roll_limit_deg, self.airspeed_min, self.airspeed_max]
    }
}

/// What a vehicle's limits mean for the envelope.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fit {
    /// It flies the envelope as it is.
    Fits,
    /// It flies only this narrower envelope, which the computer flies it in.
    Adapted(Envelope),
    /// Its limits and the envelope do not overlap.
    Refused,
}

/// Whether a vehicle with roll limit `roll_limit_deg` and airspeeds
/// `airspeed_min..=airspeed_max` (m/s) flies envelope `e`, and in what if not.
pub fn fit(e: &Envelope, roll_limit_deg: f32, airspeed_min: f32, airspeed_max: f32) -> Fit {
    let roll = roll_limit_deg.to_radians();
    // A tenth of a degree or of a m/s is rounding in the autopilot's REAL32, not a limit.
    let slack = 1e-3;
    if roll >= e.bank_max_rad - slack
        && airspeed_min <= e.speed_min_mps + 0.1
        && airspeed_max >= e.speed_max_mps - 0.1
    {
        return Fit::Fits;
    }
    let narrower = Envelope {
        bank_max_rad: e.bank_max_rad.min(roll),
        speed_min_mps: e.speed_min_mps.max(airspeed_min),
        speed_max_mps: e.speed_max_mps.min(airspeed_max),
        ..*e
    };
    match narrower.validate() {
        Ok(()) => Fit::Adapted(narrower),
        Err(_) => Fit::Refused,
    }
}

/// One vehicle's limit reads and what they showed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Reads {
    /// The values read, in [`LimitParams::names`] order.
    values: [Option<f32>; 3],
    /// Sends so far of each read.
    sent: [u8; 3],
    /// When each read is due again, µs.
    due_us: [u64; 3],
    /// The verdict, once every value is in.
    fit: Option<Fit>,
}

/// The guard's state (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvelopeGuard {
    airframe: Airframe,
    /// The envelope each vehicle is flown in (the mission's, or an adapted one).
    flown: [Option<Envelope>; 2],
    /// The bank of the computer's model of each vehicle at the last decision, rad.
    bank_rad: [f32; 2],
    reads: [Reads; 2],
    shaped: u64,
}

impl EnvelopeGuard {
    /// The guard of a mission flown with `airframe`.
    pub fn new(airframe: Airframe) -> EnvelopeGuard {
        let e = airframe.envelope().copied();
        EnvelopeGuard {
            airframe,
            flown: [e, e],
            bank_rad: [0.0; 2],
            reads: [Reads::default(); 2],
            shaped: 0,
        }
    }

    /// The envelope vehicle `slot` is flown in (`None` under `paper`).
    pub fn envelope(&self, slot: usize) -> Option<Envelope> {
        self.flown[slot]
    }

    /// Setpoints shaped so far.
    pub fn shaped(&self) -> u64 {
        self.shaped
    }

    /// Whether each vehicle's limits were found unable to fly the mission's envelope.
    pub fn unfit(&self) -> [bool; 2] {
        self.reads
            .map(|r| matches!(r.fit, Some(Fit::Adapted(_) | Fit::Refused)))
    }

    /// Whether a vehicle's limits exclude the envelope altogether.
    pub fn refused(&self) -> bool {
        self.reads.iter().any(|r| r.fit == Some(Fit::Refused))
    }

    /// The setpoint for vehicle `slot` at `uav` flying the action's unit turn and speed
    /// components for one decision in its envelope; `None` under `paper`.
    pub fn setpoint(&mut self, slot: usize, uav: &Uav, turn: f32, speed: f32) -> Option<Setpoint> {
        let e = self.flown[slot]?;
        let mut f = FlightState {
            uav: *uav,
            bank_rad: self.bank_rad[slot],
        };
        // The prediction, not the training world's ten steps: a decision's budget on the MCU.
        Airframe::Envelope(e).predict(&mut f, turn, speed);
        self.bank_rad[slot] = f.bank_rad;
        Some(Setpoint::reaching(&f.uav, f.uav.speed_mps))
    }

    /// Turns setpoint `f` for vehicle `slot` (from its track `from`) back inside its
    /// envelope if its heading change is more than full bank turns in one decision at
    /// the slower of the two speeds (within the envelope's speed range); returns whether
    /// it did. A setpoint at rest (the loiter) and every setpoint under `paper` pass.
    pub fn shape(&mut self, slot: usize, from: &Uav, f: &mut SetpointFields) -> bool {
        let Some(e) = self.flown[slot] else {
            return false;
        };
        let [vn, ve, _] = f.vel_ned_mps;
        let speed = libm::sqrtf(vn * vn + ve * ve);
        if speed == 0.0 {
            return false;
        }
        let dpsi = wrap_angle(libm::atan2f(vn, ve) - from.psi);
        let v = from
            .speed_mps
            .min(speed)
            .max(e.speed_min_mps)
            .min(e.speed_max_mps); // not `clamp`: see runtime::airframe's `within`
        let max = G_MPS2 * libm::tanf(e.bank_max_rad) / v * DECISION_PERIOD_S;
        if dpsi.abs() <= max * (1.0 + 1e-3) {
            return false;
        }
        let dir = Vec2::from_heading(from.psi + if dpsi > 0.0 { max } else { -max });
        let to = from.pos + dir * (speed * DECISION_PERIOD_S / 1000.0);
        f.pos_ned_m[0] = to.y * 1000.0;
        f.pos_ned_m[1] = to.x * 1000.0;
        f.vel_ned_mps[0] = speed * dir.y;
        f.vel_ned_mps[1] = speed * dir.x;
        self.shaped += 1;
        true
    }

    /// The limit reads due at `now_us` (under an envelope only), as (vehicle slot, index
    /// into [`LimitParams::names`]); each is counted as sent.
    pub fn reads_due(&mut self, now_us: u64, mut send: impl FnMut(usize, usize)) {
        if self.airframe.envelope().is_none() {
            return;
        }
        for (slot, r) in self.reads.iter_mut().enumerate() {
            for k in 0..3 {
                if r.values[k].is_none() && r.sent[k] < READ_TRIES && now_us >= r.due_us[k] {
                    r.sent[k] += 1;
                    r.due_us[k] = now_us + READ_RETRY_US;
                    send(slot, k);
                }
            }
        }
    }

    /// A `PARAM_VALUE` from vehicle `slot`: parameter `index` of `names` is `value`. Once
    /// all three are in, the verdict (returned once, the first time it is known).
    pub fn answered(&mut self, slot: usize, index: usize, value: f32) -> Option<Fit> {
        let e = *self.airframe.envelope()?;
        let r = &mut self.reads[slot];
        if r.fit.is_some() || !value.is_finite() {
            return None;
        }
        r.values[index] = Some(value);
        let [Some(roll), Some(lo), Some(hi)] = r.values else {
            return None;
        };
        let verdict = fit(&e, roll, lo, hi);
        r.fit = Some(verdict);
        if let Fit::Adapted(narrower) = verdict {
            self.flown[slot] = Some(narrower);
        }
        Some(verdict)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FW: Envelope = Envelope::FIXED_WING;

    #[test]
    fn limits_fit_adapt_or_refuse() {
        assert_eq!(fit(&FW, 50.0, 50.0, 200.0), Fit::Fits);
        assert_eq!(fit(&FW, 45.0, 20.0, 250.0), Fit::Fits);
        let Fit::Adapted(e) = fit(&FW, 20.0, 60.0, 200.0) else {
            panic!()
        };
        assert!((e.bank_max_rad - 20f32.to_radians()).abs() < 1e-6);
        assert_eq!((e.speed_min_mps, e.speed_max_mps), (60.0, 200.0));
        assert_eq!(fit(&FW, 45.0, 210.0, 250.0), Fit::Refused);
    }

    #[test]
    fn reads_are_resent_until_answered_and_judged_once() {
        let mut g = EnvelopeGuard::new(Airframe::FIXED_WING);
        let mut sent = Vec::new();
        g.reads_due(0, |s, k| sent.push((s, k)));
        assert_eq!(sent.len(), 6);
        sent.clear();
        g.reads_due(500_000, |s, k| sent.push((s, k)));
        assert!(sent.is_empty(), "not due yet");
        assert_eq!(g.answered(1, 0, 20.0), None);
        assert_eq!(g.answered(1, 1, 50.0), None);
        let v = g.answered(1, 2, 200.0);
        assert!(matches!(v, Some(Fit::Adapted(_))), "{v:?}");
        assert_eq!(g.answered(1, 2, 200.0), None, "said once");
        assert_eq!(g.unfit(), [false, true]);
        g.reads_due(1_000_000, |s, k| sent.push((s, k)));
        assert_eq!(sent, [(0, 0), (0, 1), (0, 2)]);
        for t in [2_000_000, 3_000_000, 4_000_000] {
            g.reads_due(t, |s, k| sent.push((s, k)));
        }
        assert_eq!(sent.len(), 6, "three tries in all");
        // Paper reads nothing and shapes nothing.
        let mut p = EnvelopeGuard::new(Airframe::Paper);
        p.reads_due(0, |_, _| panic!("paper reads nothing"));
        assert_eq!(p.answered(0, 0, 20.0), None);
    }

    #[test]
    fn a_turn_the_envelope_cannot_fly_is_shaped_and_its_own_setpoints_are_not() {
        let mut g = EnvelopeGuard::new(Airframe::FIXED_WING);
        let from = Uav {
            pos: Vec2::new(50.0, 50.0),
            psi: 0.0,
            speed_mps: 200.0,
        };
        // Due north at 200 m/s one second after flying east: 90 degrees, where full bank
        // turns g / 200 = 0.049 rad.
        let mut f = SetpointFields {
            time_boot_ms: 0,
            target_system: 1,
            pos_ned_m: [50_200.0, 50_000.0, -5_000.0],
            vel_ned_mps: [200.0, 0.0, 0.0],
        };
        assert!(g.shape(0, &from, &mut f));
        let heading = libm::atan2f(f.vel_ned_mps[0], f.vel_ned_mps[1]);
        assert!((heading - G_MPS2 / 200.0).abs() < 1e-4, "{heading}");
        assert_eq!(g.shaped(), 1);
        // The envelope's own setpoints, for any action, pass untouched.
        for (t, v) in [(1.0, -1.0), (-1.0, 1.0), (0.3, 0.0)] {
            let sp = g.setpoint(0, &from, t, v).unwrap();
            let mut f = SetpointFields {
                time_boot_ms: 0,
                target_system: 1,
                pos_ned_m: [sp.north_m, sp.east_m, sp.down_m],
                vel_ned_mps: [sp.vn_mps, sp.ve_mps, sp.vd_mps],
            };
            assert!(!g.shape(0, &from, &mut f), "{t} {v}");
        }
        assert_eq!(g.shaped(), 1);
    }
}
