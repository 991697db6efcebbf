//! Fast batched forward and backward passes over [`Mlp`], and the single-sample forward used
//! for rollout inference.
//!
//! Data is row-major: a batch of `n` inputs of width `d` is `n * d` contiguous floats. The
//! kernels are plain safe Rust written so that LLVM vectorises them: the forward pass is a dot
//! product per output (eight independent accumulators), the backward passes are `axpy`
//! updates over contiguous rows. Summation order differs from
//! [`Mlp::forward_reference`], so results agree to rounding (tested), not bit for bit.
//! Every kernel is deterministic: the same inputs give the same bits on every run and thread.

use super::Mlp;

/// Dot product with eight independent accumulators (vectorises; fixed summation order).
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// `y += a * x` over equal-length slices.
#[inline]
pub fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Activations of one batched forward pass, kept for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    /// Batch size of the last forward pass.
    pub n: usize,
    /// `acts[0]` is the input; `acts[k + 1]` the output of layer `k` (after tanh for hidden
    /// layers, linear for the last).
    pub acts: Vec<Vec<f32>>,
    /// Scratch for the gradient flowing backwards.
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
}

impl Tape {
    /// The network output of the last forward pass, `n * outputs`.
    pub fn output(&self) -> &[f32] {
        self.acts.last().map_or(&[], |v| v.as_slice())
    }
}

/// Gradients with the shape of an [`Mlp`]: per layer, weights then biases.
#[derive(Clone, Debug, PartialEq)]
pub struct Grads {
    /// Per layer `(d weights, d bias)`.
    pub layers: Vec<(Vec<f32>, Vec<f32>)>,
}

impl Grads {
    /// Zero gradients shaped like `m`.
    pub fn zeros_like(m: &Mlp) -> Grads {
        Grads {
            layers: m
                .layers
                .iter()
                .map(|l| (vec![0.0; l.weights.len()], vec![0.0; l.bias.len()]))
                .collect(),
        }
    }

    /// Sets every entry to zero.
    pub fn clear(&mut self) {
        for (w, b) in &mut self.layers {
            w.iter_mut().for_each(|v| *v = 0.0);
            b.iter_mut().for_each(|v| *v = 0.0);
        }
    }

    /// Sum of squares of every entry (f64 accumulator, fixed order).
    pub fn sq_norm(&self) -> f64 {
        self.layers
            .iter()
            .flat_map(|(w, b)| w.iter().chain(b.iter()))
            .map(|&v| (v as f64) * (v as f64))
            .sum()
    }

    /// Multiplies every entry by `s`.
    pub fn scale(&mut self, s: f32) {
        for (w, b) in &mut self.layers {
            w.iter_mut().chain(b.iter_mut()).for_each(|v| *v *= s);
        }
    }
}

/// Batched forward pass: `x` holds `n` inputs; activations go to `tape`.
pub fn forward_batch(m: &Mlp, x: &[f32], n: usize, tape: &mut Tape) {
    let depth = m.layers.len();
    tape.n = n;
    tape.acts.resize_with(depth + 1, Vec::new);
    tape.acts[0].clear();
    tape.acts[0].extend_from_slice(&x[..n * m.inputs()]);
    for (k, l) in m.layers.iter().enumerate() {
        let (prev, rest) = tape.acts.split_at_mut(k + 1);
        let input = &prev[k];
        let out = &mut rest[0];
        out.resize(n * l.outputs, 0.0);
        let hidden = k + 1 < depth;
        for (xi, yi) in input
            .chunks_exact(l.inputs)
            .zip(out.chunks_exact_mut(l.outputs))
        {
            for ((y, row), b) in yi
                .iter_mut()
                .zip(l.weights.chunks_exact(l.inputs))
                .zip(&l.bias)
            {
                let z = b + dot(row, xi);
                *y = if hidden { z.tanh() } else { z };
            }
        }
    }
}

/// Batched backward pass for the last [`forward_batch`] on `tape`: `dout` is the loss
/// gradient with respect to the network output (`n * outputs`); weight and bias gradients are
/// *added* to `grads`.
pub fn backward_batch(m: &Mlp, tape: &mut Tape, dout: &[f32], grads: &mut Grads) {
    let n = tape.n;
    let depth = m.layers.len();
    let mut delta = std::mem::take(&mut tape.delta);
    let mut delta_prev = std::mem::take(&mut tape.delta_prev);
    delta.clear();
    delta.extend_from_slice(&dout[..n * m.outputs()]);
    for k in (0..depth).rev() {
        let l = &m.layers[k];
        let input = &tape.acts[k];
        let (gw, gb) = &mut grads.layers[k];
        // dW[o] += delta[b][o] * x[b]; db[o] += delta[b][o].
        for (xi, di) in input
            .chunks_exact(l.inputs)
            .zip(delta.chunks_exact(l.outputs))
        {
            for ((grow, d), g) in gw.chunks_exact_mut(l.inputs).zip(di).zip(gb.iter_mut()) {
                *g += d;
                axpy(grow, *d, xi);
            }
        }
        if k == 0 {
            break;
        }
        // delta_prev[b] = (sum_o delta[b][o] * W[o]) * (1 - h^2), h = tanh output of layer k-1.
        delta_prev.clear();
        delta_prev.resize(n * l.inputs, 0.0);
        for ((dp, di), hi) in delta_prev
            .chunks_exact_mut(l.inputs)
            .zip(delta.chunks_exact(l.outputs))
            .zip(input.chunks_exact(l.inputs))
        {
            for (row, d) in l.weights.chunks_exact(l.inputs).zip(di) {
                axpy(dp, *d, row);
            }
            for (v, h) in dp.iter_mut().zip(hi) {
                *v *= 1.0 - h * h;
            }
        }
        std::mem::swap(&mut delta, &mut delta_prev);
    }
    tape.delta = delta;
    tape.delta_prev = delta_prev;
}

/// Single-sample forward pass with reusable scratch (rollout and evaluation inference).
#[derive(Clone, Debug, Default)]
pub struct Forward {
    a: Vec<f32>,
    b: Vec<f32>,
}

impl Forward {
    /// The output of `m` for input `x` (same kernels as [`forward_batch`], so the same bits).
    pub fn run<'s>(&'s mut self, m: &Mlp, x: &[f32]) -> &'s [f32] {
        let depth = m.layers.len();
        self.a.clear();
        self.a.extend_from_slice(x);
        for (k, l) in m.layers.iter().enumerate() {
            self.b.clear();
            let hidden = k + 1 < depth;
            let cur = &self.a;
            self.b.extend(
                l.weights
                    .chunks_exact(l.inputs)
                    .zip(&l.bias)
                    .map(|(row, b)| {
                        let z = b + dot(row, cur);
                        if hidden {
                            z.tanh()
                        } else {
                            z
                        }
                    }),
            );
            std::mem::swap(&mut self.a, &mut self.b);
        }
        &self.a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::init::{orthogonal_mlp, InitGains};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn net(sizes: &[usize], seed: u64) -> Mlp {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut m = orthogonal_mlp(
            sizes,
            InitGains {
                hidden: 2f32.sqrt(),
                output: 1.0,
            },
            &mut rng,
        );
        // Non-zero biases so that the bias paths are exercised too.
        for l in &mut m.layers {
            l.bias
                .iter_mut()
                .for_each(|b| *b = rng.gen_range(-0.5..0.5));
        }
        m
    }

    fn inputs(n: usize, d: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n * d).map(|_| rng.gen_range(-1.0..1.0)).collect()
    }

    #[test]
    fn dot_matches_naive_on_odd_lengths() {
        for len in [0, 1, 7, 8, 9, 50, 64, 67] {
            let a = inputs(1, len, 1);
            let b = inputs(1, len, 2);
            let naive: f64 = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (*x as f64) * (*y as f64))
                .sum();
            assert!((dot(&a, &b) as f64 - naive).abs() < 1e-5, "len {len}");
        }
    }

    #[test]
    fn fast_forward_equals_reference() {
        // Parity: batched and single-sample fast forward against the scalar reference.
        for sizes in [
            vec![50, 64, 64, 4],
            vec![50, 64, 32, 4],
            vec![50, 48, 48, 1],
        ] {
            let m = net(&sizes, 3);
            let n = 33;
            let x = inputs(n, sizes[0], 4);
            let mut tape = Tape::default();
            forward_batch(&m, &x, n, &mut tape);
            let mut f = Forward::default();
            for (b, xi) in x.chunks_exact(sizes[0]).enumerate() {
                let r = m.forward_reference(xi);
                let one = f.run(&m, xi).to_vec();
                let batch = &tape.output()[b * m.outputs()..(b + 1) * m.outputs()];
                assert_eq!(one.as_slice(), batch, "single and batch differ");
                for (u, v) in one.iter().zip(&r) {
                    assert!((u - v).abs() <= 1e-5 * (1.0 + v.abs()), "{u} vs {v}");
                }
            }
        }
    }

    /// Loss = sum_b sum_o c[b][o] * y[b][o]: its output gradient is c.
    fn loss(m: &Mlp, x: &[f32], c: &[f32]) -> f64 {
        x.chunks_exact(m.inputs())
            .zip(c.chunks_exact(m.outputs()))
            .map(|(xi, ci)| {
                m.forward_reference(xi)
                    .iter()
                    .zip(ci)
                    .map(|(y, c)| (*y as f64) * (*c as f64))
                    .sum::<f64>()
            })
            .sum()
    }

    #[test]
    fn backward_matches_finite_differences() {
        let sizes = [6, 5, 4, 3];
        let m = net(&sizes, 7);
        let n = 4;
        let x = inputs(n, 6, 8);
        let c = inputs(n, 3, 9);
        let mut tape = Tape::default();
        forward_batch(&m, &x, n, &mut tape);
        let mut g = Grads::zeros_like(&m);
        backward_batch(&m, &mut tape, &c, &mut g);
        let h = 1e-2f32;
        let mut checked = 0;
        for k in 0..m.layers.len() {
            for which in 0..2 {
                let len = if which == 0 {
                    m.layers[k].weights.len()
                } else {
                    m.layers[k].bias.len()
                };
                for i in 0..len {
                    let mut p = m.clone();
                    let mut q = m.clone();
                    let (pp, qq) = if which == 0 {
                        (&mut p.layers[k].weights[i], &mut q.layers[k].weights[i])
                    } else {
                        (&mut p.layers[k].bias[i], &mut q.layers[k].bias[i])
                    };
                    *pp += h;
                    *qq -= h;
                    let fd = (loss(&p, &x, &c) - loss(&q, &x, &c)) / (2.0 * h as f64);
                    let an = if which == 0 {
                        g.layers[k].0[i]
                    } else {
                        g.layers[k].1[i]
                    } as f64;
                    assert!(
                        (fd - an).abs() < 2e-3 * (1.0 + fd.abs()),
                        "layer {k} {} {i}: fd {fd} analytic {an}",
                        if which == 0 { "w" } else { "b" }
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 6 * 5 + 5 + 5 * 4 + 4 + 4 * 3 + 3);
    }

    #[test]
    fn backward_accumulates_and_is_linear_in_batch() {
        // Gradient of a batch of two equals the sum of the two single-sample gradients.
        let m = net(&[5, 4, 2], 11);
        let x = inputs(2, 5, 12);
        let c = inputs(2, 2, 13);
        let mut tape = Tape::default();
        let mut both = Grads::zeros_like(&m);
        forward_batch(&m, &x, 2, &mut tape);
        backward_batch(&m, &mut tape, &c, &mut both);
        let mut sep = Grads::zeros_like(&m);
        for b in 0..2 {
            forward_batch(&m, &x[b * 5..], 1, &mut tape);
            backward_batch(&m, &mut tape, &c[b * 2..b * 2 + 2], &mut sep);
        }
        for ((w1, b1), (w2, b2)) in both.layers.iter().zip(&sep.layers) {
            for (u, v) in w1.iter().chain(b1).zip(w2.iter().chain(b2)) {
                assert!((u - v).abs() < 1e-6);
            }
        }
    }
}
