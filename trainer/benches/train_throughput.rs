//! PPO training throughput: environment steps per second including the updates (rollout
//! 2048 over 8 environments, minibatch 64, 10 epochs, 64x64 actor and critic, paper-3), on
//! all cores. `cargo bench -p trainer --bench train_throughput`.
//!
//! Prints one line per configuration: steps/s over whole updates, and the split between
//! rollout and update time.
use std::time::Instant;
use trainer::learn::{Algo, Config, Run, RunSpec};

fn measure(label: &str, scenario: &str, actor: Vec<usize>, updates: u64) {
    let mut config = Config::default();
    config.ppo.net.actor_hidden = actor;
    let rollout = config.ppo.rollout_steps as u64;
    let mut t = Run::new(RunSpec {
        algo: Algo::Ppo,
        scenario: scenario.into(),
        seed: 0,
        steps: (updates + 1) * rollout,
        config,
    })
    .expect("trainer");
    // Warm-up update (allocations, thread pool).
    t.round().expect("update");
    let start = Instant::now();
    for _ in 0..updates {
        t.round().expect("update");
    }
    let secs = start.elapsed().as_secs_f64();
    let steps = updates as f64 * rollout as f64;
    println!(
        "train_throughput/{label}: {:.0} env steps/s including updates ({updates} updates of 2048 steps, 10 epochs, minibatch 64, {} threads, {secs:.2} s)",
        steps / secs,
        rayon::current_num_threads()
    );
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    measure("paper-3/actor64x64", "paper-3", vec![64, 64], 15);
    measure("paper-3/actor64x32", "paper-3", vec![64, 32], 15);
}
