//! Step responses of the vehicles' flight-dynamics models (`tools/fdm-compare` prints them
//! as a table): from straight and level at 50, 125 and 200 m/s, a 45 degree bank demand
//! (`Steer::Bank`, what the fixed-wing guidance hands its roll loop) and a 25 m/s airspeed
//! step, flown by the kinematic airframe and by JSBSim through its co-simulation child.
//! Prints one JSON object per line: model, speed, and the measured steady turn rate, the
//! turn rate's 10-90 % rise time, the speed's 10-90 % rise time, and the largest load
//! factor. Needs `pip install jsbsim` for the JSBSim rows (they are skipped, with a line
//! on stderr, without it).

use firmware_sim::vehicle::fdm::{Jsbsim, MIN_AIRSPEED_MPS};
use firmware_sim::vehicle::params::Params;
use firmware_sim::vehicle::{Airframe, Steer, PHYSICS_DT_S};
use runtime::airframe::Envelope;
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

/// Turn rates, airspeeds and load factors of a turn (aircraft 0) and a speed step
/// (aircraft 1), flown by `fly`.
type Trace = (Vec<f32>, Vec<f32>, f32);

fn print(model: &str, v: f32, flown_v: f32, (rates, speeds, n_max): Trace) {
    let rate = steady(&rates);
    let target = speed_target(flown_v);
    println!(
        "{}",
        serde_json::json!({
            "model": model,
            "speed_mps": v,
            "flown_speed_mps": flown_v,
            "steady_turn_rate_deg_s": rate.to_degrees().abs(),
            "turn_rise_s": rise_time(&rates, rate),
            "speed_step_mps": target - flown_v,
            "speed_rise_s": rise_time(&speeds, target),
            "max_load_factor": n_max,
        })
    );
}

fn kinematic(v: f32) -> Trace {
    let p = Params::default();
    let (mut turn, mut step) = (start(v), start(v));
    let (mut rates, mut speeds, mut n_max) = (vec![0.0], vec![v], 1.0f32);
    let steps = (SECONDS / PHYSICS_DT_S) as usize;
    for _ in 0..steps {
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
        rates.push(turn.turn_rate);
        speeds.push(step.airspeed_mps);
        n_max = n_max.max(turn.load_factor());
    }
    (rates, speeds, n_max)
}

fn jsbsim(v: f32) -> Result<Trace, String> {
    let p = Params::default();
    let (mut turn, mut step) = (start(v), start(v));
    let calm = Vec2::new(0.0, 0.0);
    let mut sim = Jsbsim::open([&turn, &step], calm).map_err(|e| e.to_string())?;
    sim.write([&mut turn, &mut step], calm);
    let flown = turn.airspeed_mps;
    let (mut rates, mut speeds, mut n_max) = (vec![turn.turn_rate], vec![flown], 1.0f32);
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
        let [a, _] = sim
            .step([&mut turn, &mut step], demands, calm, PHYSICS_DT_S)
            .map_err(|e| e.to_string())?;
        rates.push(turn.turn_rate);
        speeds.push(step.airspeed_mps);
        n_max = n_max.max(a.load_factor);
    }
    Ok((rates, speeds, n_max))
}

fn main() {
    for v in [50.0, 125.0, 200.0] {
        print("kinematic", v, v, kinematic(v));
        match jsbsim(v) {
            Ok(t) => print("jsbsim", v, v.max(MIN_AIRSPEED_MPS), t),
            Err(e) => eprintln!("jsbsim at {v} m/s: {e}"),
        }
    }
}
