//! `cargo bench -p firmware-sim`: wall time of a full 500 s two-vehicle mission in lock-step,
//! over UDP loopback (the `mavlink` crate) and in memory, and the worst control tick.
//!
//! The brain circles both vehicles near their starts, so the judge runs the whole 500
//! decisions (a timeout): the longest mission there is. Target: <= 0.5 s wall over UDP.

use firmware_sim::link::{Faults, Link, MemoryLink, UdpLink};
use firmware_sim::sim::{run, RunConfig};
use firmware_sim::world::Environment;
use runtime::Action;
use std::time::Instant;
use world::scenario::Scenario;

fn main() {
    let scenario = Scenario::resolve(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/open-sky.toml"
    ))
    .expect("scenario");
    let cfg = RunConfig {
        scenario,
        seed: 0,
        env: Environment::default(),
        realtime: false,
    };
    let runs = 7;
    println!("firmware-sim bench: full 500 s mission, lock-step, {runs} runs each");
    println!(
        "  {:<8} {:>10} {:>10} {:>10} {:>12} {:>8}",
        "link", "min ms", "median ms", "max ms", "max tick us", "steps"
    );
    for name in ["udp", "memory"] {
        let mut walls = Vec::new();
        let mut tick = 0;
        let mut steps = 0;
        for _ in 0..runs {
            let mut link: Box<dyn Link> = match name {
                "udp" => Box::new(UdpLink::new(Faults::default(), 0).expect("udp link")),
                _ => Box::new(MemoryLink::new(Faults::default(), 0).expect("memory link")),
            };
            let circle = |_: &runtime::Observation| Action([1.0, -1.0, -1.0, -1.0]);
            let t = Instant::now();
            let r = run(&cfg, circle, link.as_mut(), None).expect("run");
            walls.push(t.elapsed().as_secs_f64() * 1e3);
            tick = tick.max(r.report.max_tick_us);
            steps = r.report.steps;
            assert_eq!(r.report.outcome, "timeout");
        }
        walls.sort_by(f64::total_cmp);
        println!(
            "  {:<8} {:>10.1} {:>10.1} {:>10.1} {:>12} {:>8}",
            name,
            walls[0],
            walls[walls.len() / 2],
            walls[walls.len() - 1],
            tick,
            steps
        );
    }
}
