//! `cargo bench -p firmware-sim`: wall time of a full 500 s two-vehicle mission in lock-step,
//! over UDP loopback (the `mavlink` crate) and in memory, and the worst control tick.
//!
//! The brain circles both vehicles near their starts, so the judge runs the whole 500
//! decisions (a timeout): the longest mission there is. Target: <= 0.5 s wall over UDP.
//!
//! Each link is flown unsigned and MAVLink 2 signed (`--signing-key`: the computer's no_std
//! SHA-256 signing, the vehicles' `mavlink` crate signing), interleaved run by run so both
//! see the same machine load; the last column is the signed median over the unsigned one
//! (target: signing costs <= 5 %).

use firmware_sim::link::Transport;
use firmware_sim::signing::SecretKey;
use firmware_sim::sim::{self, Attached, Computer, Flight, Model};
use runtime::Action;
use std::time::Instant;
use world::scenario::Scenario;

fn main() {
    let scenario = Scenario::resolve(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/open-sky.toml"
    ))
    .expect("scenario");
    // The computer is the bench's own (a circling brain); the model is not flown.
    let base = Flight::new(scenario, Computer::Host(Model::Homing));
    let runs = 9;
    let key = SecretKey::new([0xA5; 32]);
    println!("firmware-sim bench: full 500 s mission, lock-step, {runs} runs each");
    println!(
        "  {:<8} {:<8} {:>10} {:>10} {:>10} {:>12} {:>8} {:>14}",
        "link", "signing", "min ms", "median ms", "max ms", "max tick us", "steps", "signed/plain"
    );
    for (name, transport) in [("udp", Transport::Udp), ("memory", Transport::Memory)] {
        // [unsigned, signed]
        let mut walls = [Vec::new(), Vec::new()];
        let mut tick = [0, 0];
        let mut steps = [0, 0];
        for _ in 0..runs {
            for (i, signing) in [None, Some(key)].into_iter().enumerate() {
                let flight = Flight {
                    signing,
                    ..base.clone()
                };
                // Opened before the clock starts: the bench times the mission, not the sockets.
                let mut link = transport.open(flight.faults, flight.seed).expect(name);
                let circle = |_: &runtime::Observation| Action([1.0, -1.0, -1.0, -1.0]);
                let t = Instant::now();
                let mut mc = flight.host_computer(circle).expect("briefing");
                let attached = Attached {
                    companion: Some(&mut mc),
                    link: Some(link.as_mut()),
                    gcs: None,
                    view: None,
                };
                let r = sim::fly(&flight, attached).expect("run");
                walls[i].push(t.elapsed().as_secs_f64() * 1e3);
                tick[i] = tick[i].max(r.report.max_tick_us);
                steps[i] = r.report.steps;
                assert_eq!(r.report.outcome, "timeout");
                assert_eq!(r.report.refused_by_computer.total(), 0);
            }
        }
        let median = |w: &mut Vec<f64>| {
            w.sort_by(f64::total_cmp);
            w[w.len() / 2]
        };
        let plain = median(&mut walls[0]);
        for (i, label) in ["off", "on"].into_iter().enumerate() {
            let w = &mut walls[i];
            let m = median(w);
            let ratio = if i == 1 {
                format!("{:+.1} %", 100.0 * (m / plain - 1.0))
            } else {
                String::new()
            };
            println!(
                "  {:<8} {:<8} {:>10.1} {:>10.1} {:>10.1} {:>12} {:>8} {:>14}",
                name,
                label,
                w[0],
                m,
                w[w.len() - 1],
                tick[i],
                steps[i],
                ratio
            );
        }
    }
}
