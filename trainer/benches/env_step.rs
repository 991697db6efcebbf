//! Environment steps per second on one core (`cargo bench -p trainer --bench env_step`).
#![allow(missing_docs)] // criterion_group! generates undocumented items
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use runtime::Action;
use trainer::env::Env;
use trainer::reward::RewardConfig;
use world::scenario::Scenario;

fn env_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_step");
    const N: u64 = 10_000;
    g.throughput(Throughput::Elements(N));
    for name in ["paper-4", "paper-1"] {
        let scenario = Scenario::by_name(name).unwrap();
        let mut env = Env::new(scenario, RewardConfig::default(), 0).unwrap();
        let mut seed = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                for k in 0..N {
                    // A gently weaving action so episodes last and the rays see the radars.
                    let t = ((k % 64) as f32 / 32.0 - 1.0) * 0.3;
                    let r = env.step(Action([t, 0.8, -t, 0.8]));
                    if r.terminated || r.truncated {
                        seed += 1;
                        env.reset(seed).unwrap();
                    }
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, env_step);
criterion_main!(benches);
