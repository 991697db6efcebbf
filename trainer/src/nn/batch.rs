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
    finish(&acc, ra, rb)
}

#[inline]
fn finish(acc: &[f32; 8], ra: &[f32], rb: &[f32]) -> f32 {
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

/// `y += a0 x0 + a1 x1 + a2 x2 + a3 x3` (one pass over `y`).
#[inline]
fn axpy4(y: &mut [f32], a: [f32; 4], x: [&[f32]; 4]) {
    let n = y.len();
    let (x0, x1, x2, x3) = (&x[0][..n], &x[1][..n], &x[2][..n], &x[3][..n]);
    for i in 0..n {
        y[i] += ((a[0] * x0[i] + a[1] * x1[i]) + a[2] * x2[i]) + a[3] * x3[i];
    }
}

/// tanh as a [13/6] rational function on `[-7.9053, 7.9053]` (the approximation Eigen
/// uses), exact to a few ulp and branch-free so that it vectorises; `tanh(x)` is within
/// 1e-6 of `f32::tanh` everywhere (tested). Every kernel here uses it, so the fast paths
/// agree with each other bit for bit and with the reference to rounding.
#[inline]
#[allow(clippy::excessive_precision)] // Eigen's coefficients, verbatim.
pub fn tanh(x: f32) -> f32 {
    const C: f32 = 7.905_311;
    let x = x.clamp(-C, C);
    let x2 = x * x;
    let mut p = x2 * -2.760_768_5e-16 + 2.000_187_9e-13;
    p = x2 * p + -8.604_671_5e-11;
    p = x2 * p + 5.122_297e-8;
    p = x2 * p + 1.485_722_4e-5;
    p = x2 * p + 6.372_619_3e-4;
    p = x2 * p + 4.893_524_6e-3;
    p *= x;
    let mut q = x2 * 1.198_258_4e-6 + 1.185_347_1e-4;
    q = x2 * q + 2.268_434_6e-3;
    q = x2 * q + 4.893_525e-3;
    p / q
}

/// [`tanh`] in place over a slice.
#[inline]
pub fn tanh_slice(v: &mut [f32]) {
    for x in v {
        *x = tanh(*x);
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
    wt: Vec<f32>,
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

/// One dense layer over a batch from transposed weights `wt` (`[inputs][outputs]`):
/// `out[b] = bias + sum_i x[b][i] * wt[i]`, four inputs per pass over `out[b]` (then tanh
/// if `hidden`). The per-sample arithmetic does not depend on `n`.
fn dense_forward_t(
    wt: &[f32],
    bias: &[f32],
    input: &[f32],
    out: &mut [f32],
    (n, ni, no): (usize, usize, usize),
    hidden: bool,
) {
    for (x, y) in input[..n * ni]
        .chunks_exact(ni)
        .zip(out[..n * no].chunks_exact_mut(no))
    {
        y.copy_from_slice(bias);
        let mut i = 0;
        while i + 4 <= ni {
            let w = [0, 1, 2, 3].map(|s| &wt[(i + s) * no..(i + s + 1) * no]);
            axpy4(y, [x[i], x[i + 1], x[i + 2], x[i + 3]], w);
            i += 4;
        }
        for i in i..ni {
            axpy(y, x[i], &wt[i * no..(i + 1) * no]);
        }
    }
    if hidden {
        tanh_slice(&mut out[..n * no]);
    }
}

/// Writes the transpose of `l`'s weights (`[inputs][outputs]`) into `wt`.
fn transpose_into(l: &crate::nn::Dense, wt: &mut Vec<f32>) {
    wt.clear();
    wt.resize(l.inputs * l.outputs, 0.0);
    for (o, row) in l.weights.chunks_exact(l.inputs).enumerate() {
        for (i, w) in row.iter().enumerate() {
            wt[i * l.outputs + o] = *w;
        }
    }
}

/// An [`Mlp`] prepared for fast inference (weights transposed once). Build it when the
/// weights change (once per rollout), then call [`Prepared::run`] per sample.
#[derive(Clone, Debug, Default)]
pub struct Prepared {
    layers: Vec<(Vec<f32>, Vec<f32>, usize, usize)>,
}

impl Prepared {
    /// Prepares `m`.
    pub fn new(m: &Mlp) -> Prepared {
        let mut p = Prepared::default();
        p.update(m);
        p
    }

    /// Re-prepares for new weights of `m`, reusing the buffers.
    pub fn update(&mut self, m: &Mlp) {
        self.layers.resize_with(m.layers.len(), Default::default);
        for (dst, l) in self.layers.iter_mut().zip(&m.layers) {
            transpose_into(l, &mut dst.0);
            dst.1.clear();
            dst.1.extend_from_slice(&l.bias);
            dst.2 = l.inputs;
            dst.3 = l.outputs;
        }
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, |l| l.3)
    }

    /// The output for one input `x`, using `scratch` (same bits as [`forward_batch`]).
    pub fn run<'s>(&self, x: &[f32], scratch: &'s mut Forward) -> &'s [f32] {
        let depth = self.layers.len();
        scratch.a.clear();
        scratch.a.extend_from_slice(x);
        for (k, (wt, bias, ni, no)) in self.layers.iter().enumerate() {
            scratch.b.clear();
            scratch.b.resize(*no, 0.0);
            dense_forward_t(
                wt,
                bias,
                &scratch.a,
                &mut scratch.b,
                (1, *ni, *no),
                k + 1 < depth,
            );
            std::mem::swap(&mut scratch.a, &mut scratch.b);
        }
        &scratch.a
    }
}

/// Batched forward pass: `x` holds `n` inputs; activations go to `tape`.
pub fn forward_batch(m: &Mlp, x: &[f32], n: usize, tape: &mut Tape) {
    let depth = m.layers.len();
    tape.n = n;
    tape.acts.resize_with(depth + 1, Vec::new);
    tape.acts[0].clear();
    tape.acts[0].extend_from_slice(&x[..n * m.inputs()]);
    let mut wt = std::mem::take(&mut tape.wt);
    for (k, l) in m.layers.iter().enumerate() {
        transpose_into(l, &mut wt);
        let (prev, rest) = tape.acts.split_at_mut(k + 1);
        let out = &mut rest[0];
        out.resize(n * l.outputs, 0.0);
        dense_forward_t(
            &wt,
            &l.bias,
            &prev[k],
            out,
            (n, l.inputs, l.outputs),
            k + 1 < depth,
        );
    }
    tape.wt = wt;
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
        // dW[o] += sum_b delta[b][o] * x[b]; db[o] += sum_b delta[b][o]. Samples in
        // blocks of four: one pass over dW[o] per block.
        let (ni, no) = (l.inputs, l.outputs);
        for (o, (grow, g)) in gw.chunks_exact_mut(ni).zip(gb.iter_mut()).enumerate() {
            let mut b = 0;
            while b + 4 <= n {
                let d = [0, 1, 2, 3].map(|s| delta[(b + s) * no + o]);
                *g += ((d[0] + d[1]) + d[2]) + d[3];
                let x = [0, 1, 2, 3].map(|s| &input[(b + s) * ni..(b + s + 1) * ni]);
                axpy4(grow, d, x);
                b += 4;
            }
            for b in b..n {
                let d = delta[b * no + o];
                *g += d;
                axpy(grow, d, &input[b * ni..(b + 1) * ni]);
            }
        }
        if k == 0 {
            break;
        }
        // delta_prev[b] = (sum_o delta[b][o] * W[o]) * (1 - h^2), h = tanh output of layer k-1.
        delta_prev.clear();
        delta_prev.resize(n * ni, 0.0);
        for ((dp, di), hi) in delta_prev
            .chunks_exact_mut(ni)
            .zip(delta.chunks_exact(no))
            .zip(input.chunks_exact(ni))
        {
            let mut o = 0;
            while o + 4 <= no {
                let w = [0, 1, 2, 3].map(|s| &l.weights[(o + s) * ni..(o + s + 1) * ni]);
                axpy4(dp, [di[o], di[o + 1], di[o + 2], di[o + 3]], w);
                o += 4;
            }
            for (d, w) in di[o..].iter().zip(l.weights[o * ni..].chunks_exact(ni)) {
                axpy(dp, *d, w);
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
    /// The output of `m` for input `x` (same kernels as [`forward_batch`], so the same bits;
    /// transposes the weights on every call: for repeated inference use [`Prepared`]).
    pub fn run<'s>(&'s mut self, m: &Mlp, x: &[f32]) -> &'s [f32] {
        let p = Prepared::new(m);
        let out = p.run(x, self).to_vec();
        self.a = out;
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
    fn fast_tanh_is_within_1e6_of_libm() {
        let mut worst = 0.0f32;
        let mut x = -12.0f32;
        while x <= 12.0 {
            worst = worst.max((tanh(x) - x.tanh()).abs());
            x += 1.0 / 1024.0;
        }
        assert!(worst < 1e-6, "{worst}");
        assert_eq!(tanh(0.0), 0.0);
        assert!(tanh(f32::MAX) <= 1.0 && tanh(f32::MIN) >= -1.0);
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
                let prepared = Prepared::new(&m);
                assert_eq!(prepared.run(xi, &mut f), one.as_slice());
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
