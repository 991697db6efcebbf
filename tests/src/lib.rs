//! End-to-end tests across crates live in `tests/tests/`; this library holds their shared
//! steps so each test reads as the chain it checks.

use runtime::model::Quantization;
use trainer::learn::{Algo, Config, Run, RunSpec};

/// Trains a tiny PPO policy (`updates` updates of a few hundred steps on `scenario`), saves
/// and reloads it through the checkpoint format, and exports it as an int8 model blob, as
/// `trainer train` and `trainer export --quantize int8` do.
pub fn tiny_int8_blob(scenario: &str, seed: u64, updates: usize) -> Vec<u8> {
    let mut config = Config::default();
    config.ppo.num_envs = 2;
    config.ppo.rollout_steps = 256;
    config.ppo.epochs = 2;
    config.ppo.minibatch = 64;
    config.ppo.net.actor_hidden = vec![16, 16];
    config.ppo.net.critic_hidden = vec![16];
    let mut t = Run::new(RunSpec {
        algo: Algo::Ppo,
        scenario: scenario.to_string(),
        seed,
        steps: (updates * 256) as u64,
        config,
    })
    .expect("tiny training run");
    for _ in 0..updates {
        t.round().expect("PPO update");
    }
    let ckpt = trainer::checkpoint::encode_policy(&t.policy());
    let snap = trainer::checkpoint::decode_policy("tiny.ckpt", &ckpt).expect("checkpoint");
    trainer::export::export_blob(&snap, Quantization::Int8).expect("int8 export")
}
