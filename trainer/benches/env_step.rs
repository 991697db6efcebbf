//! Environment steps per second on one core (`cargo bench -p trainer --bench env_step`):
//! one env (`env_step`), and a batch of 1,024 envs stepped the way the Python vector env
//! steps them (`vec_env`: next-step autoreset, sub-env `i` flying seeds `i`, `i + 1024`,
//! ..., uniform random actions drawn in advance as `tools/bench_python.py` does), on one
//! thread, so that a random-N scenario's layout draw at every reset is in the figure. Each
//! is measured in wall time and in the thread's CPU time (`-cpu` groups: on a shared
//! machine the time other processes held the core left out).
#![allow(missing_docs)] // criterion_group! generates undocumented items
use criterion::measurement::Measurement;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use runtime::Action;
use trainer::env::Env;
use trainer::reward::RewardConfig;
use world::scenario::Scenario;

#[path = "../../runtime/benches/cpu_time.rs"]
mod cpu_time;

fn env_step<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let mut g = c.benchmark_group(group);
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

fn vec_env<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    const ENVS: usize = 1024;
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(ENVS as u64));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let actions: Vec<Action> = (0..64 * ENVS)
        .map(|_| Action([(); 4].map(|_| rng.gen_range(-1.0f32..=1.0))))
        .collect();
    for name in ["paper-3", "random-3"] {
        let scenario = Scenario::by_name(name).unwrap();
        let proto = Env::new(scenario, RewardConfig::default(), 0).unwrap();
        // (env, episodes started, reset pending)
        let mut slots: Vec<(Env, u64, bool)> = (0..ENVS)
            .map(|i| {
                let mut e = proto.clone();
                e.reset(i as u64).unwrap();
                (e, 0, false)
            })
            .collect();
        let mut batch = 0usize;
        g.bench_function(name, |b| {
            b.iter(|| {
                let acts = &actions[(batch % 64) * ENVS..][..ENVS];
                batch += 1;
                for (i, ((env, k, pending), &a)) in slots.iter_mut().zip(acts).enumerate() {
                    if *pending {
                        *pending = false;
                        *k += 1;
                        env.reset(i as u64 + *k * ENVS as u64).unwrap();
                        continue;
                    }
                    let r = env.step(a);
                    *pending = r.terminated || r.truncated;
                }
            })
        });
    }
    g.finish();
}

fn wall(c: &mut Criterion) {
    env_step(c, "env_step");
    vec_env(c, "vec_env");
}

fn cpu(c: &mut Criterion<cpu_time::ThreadCpuTime>) {
    env_step(c, "env_step-cpu");
    vec_env(c, "vec_env-cpu");
}

criterion_group!(benches, wall);
criterion_group! {
    name = benches_cpu;
    config = Criterion::default().with_measurement(cpu_time::ThreadCpuTime);
    targets = cpu
}
criterion_main!(benches, benches_cpu);
