//! The trainer's deterministic policy and the runtime's f32 blob are one function.
//!
//! `pilot::MeanPilot` (evaluation, checkpoint selection) runs `nn::DeployedActor`, which calls
//! the runtime's own f32 layer kernel; `runtime::Policy` runs the f32 blob `trainer::export`
//! writes from the same network. These tests compare the two **bit for bit** (`to_bits`,
//! so -0.0 against +0.0 or one ulp anywhere fails) on the shipped checkpoint and on random
//! networks of several shapes, over random observations inside the encoder's documented
//! bounds, observations recorded from real episodes and adversarial ones (NaN, infinities,
//! out of range).
//!
//! The batched training forward pass (`nn::forward_batch`) is a different function: FMA
//! tiles and another summation order. It is held to a stated tolerance against the scalar
//! reference instead.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::model::{peek_header, Policy, Quantization};
use runtime::observation::bounds;
use runtime::{Action, Observation, OBS_DIM};
use trainer::checkpoint::{load_policy, PolicySnapshot};
use trainer::env::Env;
use trainer::export::{adversarial_observations, export_blob, synthetic_snapshot};
use trainer::nn::deploy::{ACTION_OFFSET, ACTION_SCALE};
use trainer::nn::{forward_batch, Tape};
use trainer::pilot::MeanPilot;
use trainer::pilot::Pilot;
use trainer::reward::RewardConfig;
use world::scenario::Scenario;

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/default/final.ckpt");

/// Uniform observations inside `runtime::observation::bounds()`, plus a share of exact
/// bound values (0, 1, -1 and the {0, 1} flag), where clamps and signs are decided.
fn random_observations(n: usize, seed: u64) -> Vec<Observation> {
    let b = bounds();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let mut o = [0.0f32; OBS_DIM];
            for (x, &(lo, hi)) in o.iter_mut().zip(&b) {
                *x = match rng.gen_range(0..10) {
                    0 => lo,
                    1 => hi,
                    _ => rng.gen_range(lo..=hi),
                };
            }
            Observation(o)
        })
        .collect()
}

/// Observations met while `pilot` flies evaluation episodes (seeds `seed..`), round-robin
/// over the named scenarios, until `n` are recorded.
fn recorded_observations(pilot: &mut MeanPilot, n: usize, seed: u64) -> Vec<Observation> {
    let scenarios: Vec<Scenario> = ["paper-1", "paper-3", "paper-4", "random-2", "random-4"]
        .iter()
        .map(|s| Scenario::resolve(s).unwrap())
        .collect();
    let mut out = Vec::with_capacity(n);
    let mut ep = 0u64;
    while out.len() < n {
        let sc = scenarios[ep as usize % scenarios.len()].clone();
        let mut env = Env::new(sc, RewardConfig::default(), seed + ep).unwrap();
        while !env.done() && out.len() < n {
            out.push(env.observation());
            let a = pilot.act(&env);
            env.step(a);
        }
        ep += 1;
    }
    out
}

fn bits(a: Action) -> [u32; 4] {
    a.0.map(f32::to_bits)
}

/// Every observation: the pilot's action equals the f32 blob's, bit for bit.
fn assert_bit_identical(snap: &PolicySnapshot, obs: &[Observation], what: &str) {
    let blob = export_blob(snap, Quantization::F32).unwrap();
    // What the deployed actor assumes about the header around the network.
    let (h, _) = peek_header(&blob).unwrap();
    assert_eq!(h.action_scale, ACTION_SCALE, "{what}");
    assert_eq!(h.action_offset, ACTION_OFFSET, "{what}");
    let policy = Policy::from_bytes(&blob).unwrap();
    assert_eq!(policy.quantization(), Quantization::F32);
    let mut pilot = MeanPilot::new(snap.actor.clone());
    for (i, o) in obs.iter().enumerate() {
        let (p, r) = (pilot.act_on(&o.0), policy.act(o));
        assert_eq!(bits(p), bits(r), "{what}, observation {i}: {p:?} vs {r:?}");
    }
}

fn observation_set(snap: &PolicySnapshot, seed: u64) -> Vec<Observation> {
    let mut obs = random_observations(10_000, seed);
    let mut pilot = MeanPilot::new(snap.actor.clone());
    obs.extend(recorded_observations(&mut pilot, 4_000, seed));
    obs.extend(adversarial_observations());
    obs
}

#[test]
fn shipped_checkpoint_flies_the_f32_blob_bit_for_bit() {
    let snap = load_policy(std::path::Path::new(SHIPPED)).unwrap();
    let obs = observation_set(&snap, 0);
    assert!(obs.len() >= 14_000);
    assert_bit_identical(&snap, &obs, "models/default/final.ckpt");
}

#[test]
fn random_networks_of_several_shapes_fly_their_f32_blobs_bit_for_bit() {
    // Odd and tiny widths, one to three hidden layers (the loader allows at most four layers).
    let shapes: [&[usize]; 7] = [
        &[64, 64],
        &[63, 33],
        &[1],
        &[7, 5, 3],
        &[64, 64, 64],
        &[13],
        &[50, 2],
    ];
    for (k, hidden) in shapes.iter().enumerate() {
        let snap = synthetic_snapshot(hidden, 100 + k as u64);
        let mut obs = random_observations(10_000, k as u64);
        let mut pilot = MeanPilot::new(snap.actor.clone());
        obs.extend(recorded_observations(&mut pilot, 1_000, 7 * k as u64));
        obs.extend(adversarial_observations());
        assert_bit_identical(&snap, &obs, &format!("hidden {hidden:?}"));
    }
}

#[test]
fn batched_training_forward_is_within_tolerance_of_the_scalar_reference() {
    // forward_batch uses register-tiled FMA kernels (on AVX2 + FMA CPUs) and its own
    // summation order, so bit equality with Mlp::forward_reference (plain products, libm
    // tanh) is not expected; the agreement is rounding-sized. Stated tolerance: 1e-4
    // absolute on outputs of order 1.
    const TOL: f32 = 1e-4;
    let mut tape = Tape::default();
    let shipped = load_policy(std::path::Path::new(SHIPPED)).unwrap();
    let nets = [
        shipped.actor,
        synthetic_snapshot(&[63, 33], 1).actor,
        synthetic_snapshot(&[7, 5, 3], 2).actor,
    ];
    let obs = random_observations(2_000, 9);
    for (k, m) in nets.iter().enumerate() {
        // The shipped actor reads observation encoder 1's prefix: rows of its own width.
        let n = m.inputs();
        let x: Vec<f32> = obs.iter().flat_map(|o| o.0[..n].to_vec()).collect();
        forward_batch(m, &x, obs.len(), &mut tape);
        let out = tape.output();
        let mut worst = 0.0f32;
        for (i, o) in obs.iter().enumerate() {
            let want = m.forward_reference(&o.0[..n]);
            for (g, w) in out[i * 4..(i + 1) * 4].iter().zip(&want) {
                worst = worst.max((g - w).abs());
            }
        }
        assert!(worst <= TOL, "network {k}: worst {worst}");
    }
}
