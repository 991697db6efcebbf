//! The learner's kernels on one PPO minibatch (64 samples, 50-64-64-4 actor): forward,
//! backward and Adam, in ns per call and multiply-accumulates per ns.
//! `cargo bench -p trainer --bench nn_kernels`.
//!
//! Wall-clock timings on whatever else the machine is doing: run it on an idle machine and
//! read the ratios between lines of one run, not the absolute values across runs.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Instant;
use trainer::nn::batch::tanh_slice;
use trainer::nn::init::{orthogonal_mlp, InitGains};
use trainer::nn::{backward_batch, forward_batch, Adam, Grads, Tape};

fn time(label: &str, macs: f64, reps: u32, mut f: impl FnMut()) {
    for _ in 0..reps / 10 {
        f();
    }
    let start = Instant::now();
    for _ in 0..reps {
        f();
    }
    let ns = start.elapsed().as_nanos() as f64 / reps as f64;
    if macs > 0.0 {
        println!("nn_kernels/{label}: {ns:.0} ns ({:.2} MAC/ns)", macs / ns);
    } else {
        println!("nn_kernels/{label}: {ns:.0} ns");
    }
}

fn main() {
    let sizes = [50, 64, 64, 4];
    let n = 64;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let m = orthogonal_mlp(
        &sizes,
        InitGains {
            hidden: 2f32.sqrt(),
            output: 0.01,
        },
        &mut rng,
    );
    let x: Vec<f32> = (0..n * sizes[0])
        .map(|_| rng.gen_range(-1.0..1.0))
        .collect();
    let dout: Vec<f32> = (0..n * 4).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let layer_macs: f64 = sizes.windows(2).map(|w| (w[0] * w[1]) as f64).sum();
    let fwd = layer_macs * n as f64;
    // Weight gradients for every layer, input gradients for all but the first.
    let bwd = fwd + (layer_macs - (sizes[0] * sizes[1]) as f64) * n as f64;
    for (ni, no) in [(64usize, 64usize), (50, 64), (64, 4), (64, 1), (256, 256)] {
        let one = orthogonal_mlp(
            &[ni, no],
            InitGains {
                hidden: 1.0,
                output: 1.0,
            },
            &mut rng,
        );
        let xx: Vec<f32> = (0..n * ni).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut t = Tape::default();
        time(
            &format!("forward linear 64x[{ni}-{no}]"),
            (n * ni * no) as f64,
            20_000,
            || {
                forward_batch(black_box(&one), black_box(&xx), n, &mut t);
            },
        );
    }
    // The hidden activation on one minibatch's hidden layer (64 x 64 values), reset from
    // the same inputs each call so that every call sees the same arguments.
    let z: Vec<f32> = (0..n * 64).map(|_| rng.gen_range(-4.0..4.0)).collect();
    let mut v = z.clone();
    time("tanh_slice 64x64", 0.0, 200_000, || {
        v.copy_from_slice(black_box(&z));
        tanh_slice(black_box(&mut v));
    });
    let mut tape = Tape::default();
    let mut g = Grads::zeros_like(&m);
    time("forward 64x[50-64-64-4]", fwd, 20_000, || {
        forward_batch(black_box(&m), black_box(&x), n, &mut tape);
    });
    time("backward 64x[50-64-64-4]", bwd, 20_000, || {
        backward_batch(black_box(&m), &mut tape, black_box(&dout), &mut g);
    });
    let mut params = m.clone();
    let lens: Vec<usize> = m
        .layers
        .iter()
        .flat_map(|l| [l.weights.len(), l.bias.len()])
        .collect();
    let mut adam = Adam::new(&lens, 0.9, 0.999, 1e-5);
    let grads: Vec<&[f32]> = g
        .layers
        .iter()
        .flat_map(|(w, b)| [w.as_slice(), b.as_slice()])
        .collect();
    time("adam step (actor parameters)", 0.0, 20_000, || {
        let mut p: Vec<&mut [f32]> = params
            .layers
            .iter_mut()
            .flat_map(|l| [l.weights.as_mut_slice(), l.bias.as_mut_slice()])
            .collect();
        adam.step(&mut p, &grads, 1e-9);
    });
}
