//! Step responses of the vehicles' flight-dynamics models (`tools/fdm-compare` prints them
//! as a table): from straight and level at 50, 125 and 200 m/s, a 45 degree bank demand
//! (`Steer::Bank`, what the fixed-wing guidance hands its roll loop) and a 25 m/s airspeed
//! step, flown by the kinematic airframe and by JSBSim through its co-simulation child.
//! Prints one JSON object per line: model, speed, and the measured steady turn rate, the
//! turn rate's 10-90 % rise time, the bank's and the body yaw rate's, the speed's 10-90 %
//! rise time, and the largest load factor. The turn rate is the course rate (of the air
//! velocity's heading), what moves the aircraft across the map: JSBSim's body yaw rate
//! (`Airframe::turn_rate` under `--fdm jsbsim`) runs ahead of it in a roll-in, its nose
//! yawing into the turn before the path follows, which the kinematic model (no sideslip:
//! its yaw rate is its course rate) does not have; that rise is printed beside it. Where
//! JSBSim flies a step at its floor (the 50 m/s row at 100 m/s), the kinematic model flies
//! it at that speed too, for the comparison. Needs `pip install jsbsim` for the JSBSim rows
//! (they are skipped, with a line on stderr, without it).

use firmware_sim::vehicle::fdm::{Jsbsim, MIN_AIRSPEED_MPS};
use firmware_sim::vehicle::params::Params;
use firmware_sim::vehicle::{Airframe, Steer, PHYSICS_DT_S};
use runtime::airframe::Envelope;
use runtime::geometry::wrap_angle;
use runtime::{Uav, Vec2};

/// Seconds flown per response.
const SECONDS: f32 = 40.0;
/// The bank demanded, rad (counter-clockwise turn positive).
const BANK: f32 = 45.0 * std::f32::consts::PI / 180.0;
/// The airspeed step, m/s (down from 200).
const SPEED_STEP: f32 = 25.0;

/// 10-90 % rise time of `xs` (one sample per physics step) from its first value to `to`.
fn rise_time(xs: &[f32], to: f32) -> f32 {
    let from = xs[0];
    let at = |f: f32| {
        xs.iter()
            .position(|x| (x - from) / (to - from) >= f)
            .map_or(f32::NAN, |k| k as f32 * PHYSICS_DT_S)
    };
    at(0.9) - at(0.1)
}

/// The steady value: the mean over the last quarter.
fn steady(xs: &[f32]) -> f32 {
    let tail = &xs[xs.len() * 3 / 4..];
    tail.iter().sum::<f32>() / tail.len() as f32
}

fn start(v: f32) -> Airframe {
    let u = Uav {
        pos: Vec2::new(50.0, 50.0),
        psi: 0.0,
        speed_mps: v,
    };
    Airframe::level(&u, Some(Envelope::FIXED_WING))
}

fn speed_target(v: f32) -> f32 {
    if v + SPEED_STEP > 200.0 {
        v - SPEED_STEP
    } else {
        v + SPEED_STEP
    }
}

/// What a turn (aircraft 0) and a speed step (aircraft 1) flew, one sample per physics
/// step: the turn's course rates, body yaw rates and banks (rad/s, rad), the step's
/// airspeeds (m/s), and the turn's largest load factor.
struct Trace {
    course_rates: Vec<f32>,
    yaw_rates: Vec<f32>,
    banks: Vec<f32>,
    speeds: Vec<f32>,
    n_max: f32,
}

impl Trace {
    fn new(turn: &Airframe, bank_rad: f32, speed_mps: f32) -> Trace {
        Trace {
            course_rates: vec![turn.turn_rate],
            yaw_rates: vec![turn.turn_rate],
            banks: vec![bank_rad],
            speeds: vec![speed_mps],
            n_max: 1.0,
        }
    }

    /// One physics step: the turn went from course `psi0` to `turn`, banked `bank_rad`, at
    /// load factor `n`; the step flies at `speed_mps`.
    fn push(&mut self, psi0: f32, turn: &Airframe, bank_rad: f32, speed_mps: f32, n: f32) {
        self.course_rates
            .push(wrap_angle(turn.psi - psi0) / PHYSICS_DT_S);
        self.yaw_rates.push(turn.turn_rate);
        self.banks.push(bank_rad);
        self.speeds.push(speed_mps);
        self.n_max = self.n_max.max(n);
    }
}

fn print(model: &str, v: f32, flown_v: f32, t: Trace) {
    let rate = steady(&t.course_rates);
    let target = speed_target(flown_v);
    println!(
        "{}",
        serde_json::json!({
            "model": model,
            "speed_mps": v,
            "flown_speed_mps": flown_v,
            "steady_turn_rate_deg_s": rate.to_degrees().abs(),
            "turn_rise_s": rise_time(&t.course_rates, rate),
            "bank_rise_s": rise_time(&t.banks, steady(&t.banks)),
            "yaw_rate_rise_s": rise_time(&t.yaw_rates, steady(&t.yaw_rates)),
            "speed_step_mps": target - flown_v,
            "speed_rise_s": rise_time(&t.speeds, target),
            "max_load_factor": t.n_max,
        })
    );
}

fn kinematic(v: f32) -> Trace {
    let p = Params::default();
    let (mut turn, mut step) = (start(v), start(v));
    let mut trace = Trace::new(&turn, 0.0, v);
    let steps = (SECONDS / PHYSICS_DT_S) as usize;
    for _ in 0..steps {
        let psi0 = turn.psi;
        turn.steer(
            Steer::Bank {
                bank_rad: BANK,
                airspeed_mps: v,
            },
            Vec2::new(0.0, 0.0),
            PHYSICS_DT_S,
            &p,
        );
        step.steer(
            Steer::Bank {
                bank_rad: 0.0,
                airspeed_mps: speed_target(v),
            },
            Vec2::new(0.0, 0.0),
            PHYSICS_DT_S,
            &p,
        );
        let n = turn.load_factor();
        trace.push(psi0, &turn, turn.bank_rad, step.airspeed_mps, n);
    }
    trace
}

fn jsbsim(v: f32) -> Result<Trace, String> {
    let p = Params::default();
    let (mut turn, mut step) = (start(v), start(v));
    let calm = Vec2::new(0.0, 0.0);
    let mut sim = Jsbsim::open([&turn, &step], calm).map_err(|e| e.to_string())?;
    sim.write([&mut turn, &mut step], calm);
    let flown = turn.airspeed_mps;
    // JSBSim's roll is right wing down positive; the bank demand counter-clockwise.
    let bank = |sim: &Jsbsim| -sim.states()[0].euler[0] as f32;
    let mut trace = Trace::new(&turn, bank(&sim), flown);
    let steps = (SECONDS / PHYSICS_DT_S) as usize;
    for _ in 0..steps {
        let demands = [
            (
                Steer::Bank {
                    bank_rad: BANK,
                    airspeed_mps: flown,
                },
                &p,
            ),
            (
                Steer::Bank {
                    bank_rad: 0.0,
                    airspeed_mps: speed_target(flown),
                },
                &p,
            ),
        ];
        let psi0 = turn.psi;
        let [a, _] = sim
            .step([&mut turn, &mut step], demands, calm, PHYSICS_DT_S)
            .map_err(|e| e.to_string())?;
        trace.push(psi0, &turn, bank(&sim), step.airspeed_mps, a.load_factor);
    }
    Ok(trace)
}

fn main() {
    for v in [50.0, 125.0, 200.0] {
        print("kinematic", v, v, kinematic(v));
        let floor = v.max(MIN_AIRSPEED_MPS);
        if floor != v {
            print("kinematic", v, floor, kinematic(floor));
        }
        match jsbsim(v) {
            Ok(t) => print("jsbsim", v, floor, t),
            Err(e) => eprintln!("jsbsim at {v} m/s: {e}"),
        }
    }
}
