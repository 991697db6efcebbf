//! The flight-dynamics model under the vehicles (`--fdm`): the kinematic airframe of
//! [`super::airframe`] (the default), or JSBSim's A-4 flown through a co-simulation child
//! ([`Jsbsim`]). The seam is the autopilot's [`Steer`]: both models fly the same demand
//! ([`Airframe::demand`]), so the MAVLink boundary, the judge, the tlog, signing, faults
//! and the profiles do not know which one flies.
//!
//! # The JSBSim co-simulation
//!
//! A Python child (`firmware-sim/fdm/jsbsim_child.py`, embedded in the binary and run as
//! `python3 -c`; the interpreter is `$FIRMWARE_SIM_PYTHON` if set) holds both aircraft and
//! is driven in lock-step over its stdin and stdout: one round trip per physics step
//! ([`super::PHYSICS_DT_S`]) for both aircraft, binary little-endian `f64` (the layout is in
//! the script's docstring). The child runs [`SUBSTEPS`] JSBSim steps of [`JSBSIM_DT_S`] per
//! round trip and no control law: the autopilot's inner loops are [`super::control`], here.
//! It exits on EOF of its stdin and, on Linux, when this process dies (`PR_SET_PDEATHSIG`);
//! [`Jsbsim`]'s `Drop` kills and reaps it. JSBSim is deterministic, so the same seed gives
//! the same tlog.
//!
//! # The aircraft
//!
//! No aircraft bundled with JSBSim 1.3.3 trims over the whole `fixed-wing` envelope
//! (50-200 m/s) at the mission altitude (5000 m): there the `A4` and the `f16` trim from
//! 90 m/s up, the `T38` from 125 m/s, and the propeller aircraft (`t6texan2`, `T37`, `pc7`,
//! `OV10`, `c310`) not at 125 m/s or faster. [`AIRCRAFT`] is the `A4` (Douglas A-4
//! Skyhawk): it covers the upper three quarters of the range with throttle to spare at
//! 200 m/s, and its controls are plain surfaces, so the roll and pitch loops are the
//! autopilot's (ours), not a fly-by-wire law's. The `f16` was tried first: its flight
//! control system answers a lateral stick with normal-load swings of -0.2 to +2.2 g at
//! 200 m/s even in gentle rolls, which no fixed-wing autopilot of this size sees. The
//! difference from the envelope: airspeed demands below [`MIN_AIRSPEED_MPS`] (100 m/s, the
//! 1 g trim floor with the margin a 45 degree bank needs) are flown at that floor.

use super::airframe::{Airframe, Attitude, Steer};
use super::control::{Demand, InnerLoops, Saturated, Sensed, Surfaces};
use super::params::Params;
use super::tracking::Sample;
use runtime::airframe::{Envelope, G_MPS2};
use runtime::mission::ALTITUDE_KM;
use runtime::Vec2;
use std::io::{Read, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// Which flight-dynamics model flies the vehicles (`--fdm`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Fdm {
    /// The kinematic airframe (turn-rate and speed lags): fast, and what training sees.
    #[default]
    Kinematic,
    /// JSBSim's A-4 in a co-simulation child (`pip install jsbsim`).
    Jsbsim,
}

impl Fdm {
    /// Its `--fdm` name.
    pub fn name(self) -> &'static str {
        match self {
            Fdm::Kinematic => "kinematic",
            Fdm::Jsbsim => "jsbsim",
        }
    }
}

/// The JSBSim aircraft flown.
pub const AIRCRAFT: &str = "A4";
/// Slowest airspeed flown under JSBSim, m/s (the A-4's floor at 5000 m, see the module docs).
pub const MIN_AIRSPEED_MPS: f32 = 100.0;
/// Fastest airspeed flown under JSBSim, m/s (the envelope's).
pub const MAX_AIRSPEED_MPS: f32 = Envelope::FIXED_WING.speed_max_mps;
/// Largest bank flown for a turn-rate demand, rad (the `fixed-wing` envelope's 45 degrees;
/// a bank demand comes within its autopilot's own limit: PX4's `FW_R_LIM` defaults to 50,
/// ArduPlane's `ROLL_LIMIT_DEG` to 45).
pub const BANK_LIMIT_RAD: f32 = Envelope::FIXED_WING.bank_max_rad;
/// JSBSim's integration step, s.
pub const JSBSIM_DT_S: f64 = 0.005;
/// JSBSim steps per physics step (round trip).
pub const SUBSTEPS: u32 = 2;
/// The environment variable naming the Python interpreter (default `python3`).
pub const PYTHON_ENV: &str = "FIRMWARE_SIM_PYTHON";
/// The child's source, run as `python3 -c`.
const CHILD: &str = include_str!("../../fdm/jsbsim_child.py");
/// Numbers in one aircraft's state record.
const STATE_LEN: usize = 15;

/// Why the JSBSim model cannot fly.
#[derive(Debug, thiserror::Error)]
pub enum FdmError {
    /// The interpreter has no `jsbsim` module.
    #[error(
        "--fdm jsbsim needs the Python module `jsbsim` for {python}: pip install jsbsim==1.3.3"
    )]
    NoModule {
        /// The interpreter tried.
        python: String,
    },
    /// The interpreter could not be started.
    #[error("--fdm jsbsim: cannot start {python} (set {PYTHON_ENV} to a Python 3 with jsbsim): {source}")]
    Spawn {
        /// The interpreter tried.
        python: String,
        /// Why.
        source: std::io::Error,
    },
    /// The child stopped or said something else than the protocol.
    #[error("--fdm jsbsim: the JSBSim child {0}")]
    Child(String),
}

/// One aircraft's state as the child reports it (SI units, NED, radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// North, east of the map origin, m; altitude above sea level, m.
    pub north_m: f64,
    /// East, m.
    pub east_m: f64,
    /// Altitude, m.
    pub altitude_m: f64,
    /// Ground velocity north, east, down, m/s.
    pub v_ned: [f64; 3],
    /// True airspeed, m/s.
    pub tas_mps: f64,
    /// Roll, pitch, yaw (from north clockwise), rad.
    pub euler: [f64; 3],
    /// Body rates p, q, r, rad/s.
    pub pqr: [f64; 3],
    /// Load factor, g.
    pub load_factor: f64,
}

impl State {
    fn from_slice(s: &[f64]) -> State {
        State {
            north_m: s[0],
            east_m: s[1],
            altitude_m: s[2],
            v_ned: [s[3], s[4], s[5]],
            tas_mps: s[6],
            euler: [s[7], s[8], s[9]],
            pqr: [s[10], s[11], s[12]],
            load_factor: s[13],
        }
    }

    /// Writes this state into the airframe the rest of the simulator reads (position in
    /// km east/north, the air velocity's heading from east counter-clockwise, airspeed,
    /// turn rate counter-clockwise, attitude).
    fn write(&self, air: &mut Airframe, wind: Vec2) {
        let (ve, vn) = (
            self.v_ned[1] - f64::from(wind.x),
            self.v_ned[0] - f64::from(wind.y),
        );
        let [roll, pitch, yaw] = self.euler;
        let [_, q, r] = self.pqr;
        // Euler yaw rate (clockwise from north) from the body rates.
        let yaw_rate = (q * roll.sin() + r * roll.cos()) / pitch.cos().max(0.1);
        air.pos = Vec2::new(
            (self.east_m / 1000.0) as f32,
            (self.north_m / 1000.0) as f32,
        );
        air.psi = vn.atan2(ve) as f32;
        air.airspeed_mps = self.tas_mps as f32;
        air.turn_rate = -yaw_rate as f32;
        air.attitude = Some(Attitude {
            roll: roll as f32,
            pitch: pitch as f32,
            yaw: yaw as f32,
            yaw_rate: yaw_rate as f32,
        });
    }

    fn sensed(&self) -> Sensed {
        Sensed {
            roll_rad: self.euler[0],
            roll_rate: self.pqr[0],
            airspeed_mps: self.tas_mps,
            altitude_m: self.altitude_m,
            climb_mps: -self.v_ned[2],
        }
    }
}

/// The bank (right wing down positive) the autopilot's roll loop flies for `steer`, whose
/// turn-rate demand is `rate`, at airspeed `speed`; and whether it is at (or beyond) the
/// envelope's [`BANK_LIMIT_RAD`]. A bank demand is flown as it is (its autopilot limited
/// it already, to `FW_R_LIM` or `ROLL_LIMIT_DEG`); a turn-rate demand (the paper-era
/// guidance, which knows no bank) as the bank of its coordinated turn within the limit.
pub fn bank_demand(steer: Steer, rate: f32, speed: f32) -> (f32, bool) {
    let bank = match steer {
        Steer::Bank { bank_rad, .. } => -bank_rad,
        Steer::Track(_) | Steer::Fly { .. } => (-rate * speed.max(1.0) / G_MPS2)
            .atan()
            .clamp(-BANK_LIMIT_RAD, BANK_LIMIT_RAD),
    };
    (bank, bank.abs() >= BANK_LIMIT_RAD - 1e-4)
}

/// The two aircraft in their JSBSim child, and the autopilots' inner loops over them.
pub struct Jsbsim {
    child: Child,
    to: ChildStdin,
    from: ChildStdout,
    loops: [InnerLoops; 2],
    states: [State; 2],
    python: String,
}

/// The altitude the vehicles hold, m.
fn altitude_m() -> f64 {
    f64::from(ALTITUDE_KM) * 1000.0
}

impl Jsbsim {
    /// Starts the child with the two aircraft at `airs` (trimmed there, straight and level,
    /// at their airspeed within the A-4's range) in `wind` (m/s, east and north).
    pub fn open(airs: [&Airframe; 2], wind: Vec2) -> Result<Jsbsim, FdmError> {
        let python = std::env::var(PYTHON_ENV).unwrap_or_else(|_| "python3".into());
        let mut child = Command::new(&python)
            .arg("-c")
            .arg(CHILD)
            .arg(AIRCRAFT)
            .arg(JSBSIM_DT_S.to_string())
            .arg(SUBSTEPS.to_string())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|source| FdmError::Spawn {
                python: python.clone(),
                source,
            })?;
        let (Some(to), Some(from)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(FdmError::Child("has no pipes".into()));
        };
        let mut init = Vec::with_capacity(14);
        for a in airs {
            let speed = a.airspeed_mps.clamp(MIN_AIRSPEED_MPS, MAX_AIRSPEED_MPS);
            init.extend([
                f64::from(a.pos.y) * 1000.0,
                f64::from(a.pos.x) * 1000.0,
                altitude_m(),
                90.0 - f64::from(a.psi.to_degrees()),
                f64::from(speed),
                f64::from(wind.y),
                f64::from(wind.x),
            ]);
        }
        let mut j = Jsbsim {
            child,
            to,
            from,
            loops: [InnerLoops::new(Surfaces::default()); 2],
            states: [State::from_slice(&[0.0; STATE_LEN]); 2],
            python,
        };
        j.send(&init)?;
        let states = j.receive(2 * STATE_LEN)?;
        let trim = j.receive(8)?;
        for k in 0..2 {
            j.states[k] = State::from_slice(&states[k * STATE_LEN..]);
            j.loops[k] = InnerLoops::new(Surfaces {
                aileron: trim[4 * k],
                elevator: trim[4 * k + 1],
                throttle: trim[4 * k + 2],
                rudder: trim[4 * k + 3],
            });
        }
        Ok(j)
    }

    /// The aircraft's states (recon, jammer).
    pub fn states(&self) -> &[State; 2] {
        &self.states
    }

    /// Writes the trimmed start states into `airs` (the truth the judge reads).
    pub fn write(&self, airs: [&mut Airframe; 2], wind: Vec2) {
        for (s, a) in self.states.iter().zip(airs) {
            s.write(a, wind);
        }
    }

    /// Flies one physics step of `dt` s: each aircraft toward what its autopilot's `steer`
    /// demands under `params`, and writes the new states into `airs`. Returns what was
    /// flown against the demand, per aircraft.
    pub fn step(
        &mut self,
        airs: [&mut Airframe; 2],
        demands: [(Steer, &Params); 2],
        wind: Vec2,
        dt: f32,
    ) -> Result<[Sample; 2], FdmError> {
        let mut controls = [0.0; 8];
        let mut asked = [(0.0f32, 0.0f32, Saturated::default()); 2];
        for k in 0..2 {
            let (steer, p) = demands[k];
            let (rate, speed) = airs[k].demand(steer, p);
            let speed = speed.clamp(MIN_AIRSPEED_MPS, MAX_AIRSPEED_MPS);
            let (bank, bank_limited) = bank_demand(steer, rate, airs[k].airspeed_mps);
            let d = Demand {
                bank_rad: f64::from(bank),
                airspeed_mps: f64::from(speed),
                altitude_m: altitude_m(),
            };
            let (u, sat) = self.loops[k].step(d, &self.states[k].sensed(), f64::from(dt));
            controls[4 * k..4 * k + 4]
                .copy_from_slice(&[u.aileron, u.elevator, u.throttle, u.rudder]);
            asked[k] = (
                rate,
                speed,
                Saturated {
                    roll: sat.roll || bank_limited,
                    ..sat
                },
            );
        }
        self.send(&controls)?;
        let s = self.receive(2 * STATE_LEN)?;
        let mut samples = [None; 2];
        for (k, air) in airs.into_iter().enumerate() {
            let st = State::from_slice(&s[k * STATE_LEN..]);
            self.states[k] = st;
            st.write(air, wind);
            let (rate_demand, speed_demand, sat) = asked[k];
            samples[k] = Some(Sample {
                load_factor: st.load_factor as f32,
                altitude_error_m: (st.altitude_m - altitude_m()) as f32,
                rate_demand,
                rate: air.turn_rate,
                speed_demand,
                speed: air.airspeed_mps,
                saturated: sat.any(),
            });
        }
        Ok(samples.map(|s| s.expect("both aircraft sampled")))
    }

    fn send(&mut self, xs: &[f64]) -> Result<(), FdmError> {
        let bytes: Vec<u8> = xs.iter().flat_map(|x| x.to_le_bytes()).collect();
        let sent = self.to.write_all(&bytes).and_then(|()| self.to.flush());
        sent.map_err(|_| self.died())
    }

    fn receive(&mut self, n: usize) -> Result<Vec<f64>, FdmError> {
        let mut buf = vec![0u8; 8 * n];
        self.from.read_exact(&mut buf).map_err(|_| self.died())?;
        let xs: Vec<f64> = buf
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        if xs.iter().all(|x| x.is_finite()) {
            Ok(xs)
        } else {
            Err(FdmError::Child("reported a non-finite state".into()))
        }
    }

    /// The error for a child that stopped: what its stderr says.
    fn died(&mut self) -> FdmError {
        let _ = self.child.kill();
        let mut said = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut said);
        }
        let status = self.child.wait().ok();
        let last = said
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        if last.starts_with("no-jsbsim") {
            return FdmError::NoModule {
                python: self.python.clone(),
            };
        }
        let why = if let Some(rest) = last.strip_prefix("no-trim ") {
            format!("cannot trim {rest}")
        } else if last.is_empty() {
            format!(
                "exited ({})",
                status.map_or("unknown status".into(), |s| s.to_string())
            )
        } else {
            format!("failed: {last}")
        };
        FdmError::Child(why)
    }
}

impl Drop for Jsbsim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_coordinated_turn_banks_toward_it_within_the_limit() {
        let fly = |rate| Steer::Fly { rate, speed: 150.0 };
        assert_eq!(bank_demand(fly(0.0), 0.0, 150.0), (0.0, false));
        // Right (clockwise) turn at 0.05 rad/s, 150 m/s: atan(0.765) = 37.4 deg.
        let (b, limited) = bank_demand(fly(-0.05), -0.05, 150.0);
        assert!(
            (b.to_degrees() - 37.4).abs() < 0.1 && !limited,
            "{}",
            b.to_degrees()
        );
        assert_eq!(bank_demand(fly(0.6), 0.6, 200.0), (-BANK_LIMIT_RAD, true));
        // A bank demand (counter-clockwise positive) is flown as it is, its autopilot's
        // limit (FW_R_LIM 50 degrees) beyond the envelope's.
        let bank = |bank_rad| Steer::Bank {
            bank_rad,
            airspeed_mps: 150.0,
        };
        assert_eq!(bank_demand(bank(0.3), 9.0, 150.0), (-0.3, false));
        let fifty = 50f32.to_radians();
        assert_eq!(bank_demand(bank(-fifty), 0.0, 150.0), (fifty, true));
    }

    #[test]
    fn a_state_becomes_the_airframe_the_judge_reads() {
        let mut s = State::from_slice(&[0.0; STATE_LEN]);
        s.north_m = 2000.0;
        s.east_m = 1000.0;
        s.v_ned = [100.0, 0.0, 0.0];
        s.tas_mps = 98.0;
        s.euler = [0.3, 0.0, 0.0];
        s.pqr = [0.0, 0.0, 0.1];
        let mut a = super::super::fixtures::level(0.0, 50.0);
        s.write(&mut a, Vec2::new(0.0, 2.0));
        assert_eq!(a.pos, Vec2::new(1.0, 2.0));
        assert!((a.psi - std::f32::consts::FRAC_PI_2).abs() < 1e-6, "north");
        assert_eq!(a.airspeed_mps, 98.0);
        // Yawing right (clockwise) at 0.1 * cos(0.3): the turn rate is negative.
        assert!((a.turn_rate + 0.1 * 0.3f32.cos()).abs() < 1e-6);
        assert_eq!(a.attitude.map(|t| t.roll), Some(0.3));
    }
}
