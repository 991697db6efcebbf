//! How a vehicle's true flight followed what its autopilot's guidance demanded, sampled
//! every physics step, the same way for every flight-dynamics model (`--fdm`): the load
//! factor, the altitude off the commanded one, the turn-rate and airspeed tracking errors
//! (against the demand of [`super::Airframe::demand`]), the airspeed range, and the time
//! the autopilot's loops ran at a limit. It changes nothing it measures; the report shows
//! it only when asked (`--flight-stats`, or always under `--fdm jsbsim`).

use serde::Serialize;

/// One physics step of one vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Load factor, g.
    pub load_factor: f32,
    /// Altitude minus the commanded altitude, m.
    pub altitude_error_m: f32,
    /// Demanded turn rate, rad/s (counter-clockwise positive).
    pub rate_demand: f32,
    /// Turn rate flown, rad/s.
    pub rate: f32,
    /// Demanded airspeed, m/s.
    pub speed_demand: f32,
    /// Airspeed flown, m/s.
    pub speed: f32,
    /// Whether a loop (or the turn-rate limit) was at its limit.
    pub saturated: bool,
}

/// The summary of one vehicle's samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Default)]
pub struct Tracking {
    /// Steps sampled.
    pub steps: u64,
    /// Largest load factor, g.
    pub max_load_factor: f32,
    /// Largest altitude error, m (absolute).
    pub max_altitude_error_m: f32,
    /// RMS turn-rate error, deg/s.
    pub rms_turn_rate_error_deg_s: f32,
    /// RMS airspeed error, m/s.
    pub rms_speed_error_mps: f32,
    /// Slowest airspeed flown, m/s.
    pub min_airspeed_mps: f32,
    /// Fastest airspeed flown, m/s.
    pub max_airspeed_mps: f32,
    /// Time a loop was at its limit, s.
    pub saturated_s: f32,
    #[serde(skip)]
    sum_rate_sq: f64,
    #[serde(skip)]
    sum_speed_sq: f64,
}

impl Tracking {
    /// Adds one step of `dt_s` seconds.
    pub fn record(&mut self, s: Sample, dt_s: f32) {
        if self.steps == 0 {
            self.min_airspeed_mps = s.speed;
            self.max_airspeed_mps = s.speed;
        }
        self.steps += 1;
        self.max_load_factor = self.max_load_factor.max(s.load_factor);
        self.max_altitude_error_m = self.max_altitude_error_m.max(s.altitude_error_m.abs());
        self.min_airspeed_mps = self.min_airspeed_mps.min(s.speed);
        self.max_airspeed_mps = self.max_airspeed_mps.max(s.speed);
        self.saturated_s += if s.saturated { dt_s } else { 0.0 };
        self.sum_rate_sq += f64::from(s.rate_demand - s.rate).powi(2);
        self.sum_speed_sq += f64::from(s.speed_demand - s.speed).powi(2);
        let n = self.steps as f64;
        self.rms_turn_rate_error_deg_s = (self.sum_rate_sq / n).sqrt().to_degrees() as f32;
        self.rms_speed_error_mps = (self.sum_speed_sq / n).sqrt() as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_is_the_worst_and_the_rms_of_the_samples() {
        let mut t = Tracking::default();
        let s = Sample {
            load_factor: 1.2,
            altitude_error_m: -30.0,
            rate_demand: 0.1,
            rate: 0.1,
            speed_demand: 150.0,
            speed: 147.0,
            saturated: true,
        };
        t.record(s, 0.01);
        t.record(
            Sample {
                load_factor: 1.0,
                altitude_error_m: 5.0,
                speed: 151.0,
                saturated: false,
                ..s
            },
            0.01,
        );
        assert_eq!(t.steps, 2);
        assert_eq!((t.max_load_factor, t.max_altitude_error_m), (1.2, 30.0));
        assert_eq!((t.min_airspeed_mps, t.max_airspeed_mps), (147.0, 151.0));
        assert!((t.rms_speed_error_mps - 5f32.sqrt()).abs() < 1e-5);
        assert_eq!(t.rms_turn_rate_error_deg_s, 0.0);
        assert!((t.saturated_s - 0.01).abs() < 1e-9);
    }
}
