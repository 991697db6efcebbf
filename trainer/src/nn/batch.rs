//! Fast batched forward and backward passes over [`Mlp`], and the single-sample forward used
//! for rollout inference.
//!
//! Data is row-major: a batch of `n` inputs of width `d` is `n * d` contiguous floats. All
//! three products of a layer (forward, weight gradient, input gradient) go through one
//! register-tiled kernel, [`gemm_acc`], plain safe Rust that LLVM vectorises. Summation order
//! differs from [`Mlp::forward_reference`], so results agree to rounding (tested), not bit
//! for bit.
//! Every kernel is deterministic: the same inputs give the same bits on every run and thread.

use super::Mlp;
use multiversion::multiversion;
use multiversion::target::target_cfg_f;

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

/// tanh as a [13/6] rational function on `[-7.9053, 7.9053]` (the approximation Eigen
/// uses), exact to a few ulp and branch-free so that it vectorises; `tanh(x)` is within
/// 1e-6 of `f32::tanh` everywhere (tested). Every kernel here uses it, so the fast paths
/// agree with each other bit for bit and with the reference to rounding.
///
/// It is the runtime's [`runtime::model::kernels::tanh_f32`] (one home for the constants:
/// the f32 blob path on the target computes the same activations as training); inlined,
/// so [`tanh_slice`] still vectorises over it.
#[inline]
pub fn tanh(x: f32) -> f32 {
    runtime::model::kernels::tanh_f32(x)
}

/// [`tanh`] in place over a slice (vectorised with AVX2 where the CPU has it; the same bits
/// either way).
#[multiversion(targets("x86_64+avx2"))]
pub fn tanh_slice(v: &mut [f32]) {
    for x in v {
        *x = tanh(*x);
    }
}

/// Sum of squares in f64 over four lanes (fixed order): one running sum would be a
/// chain of dependent additions as long as the slice.
pub fn sq_sum(v: &[f32]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = v.chunks_exact(4);
    let tail: f64 = chunks
        .remainder()
        .iter()
        .map(|&x| (x as f64) * (x as f64))
        .sum();
    for c in chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a += (x as f64) * (x as f64);
        }
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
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
        self.layers.iter().map(|(w, b)| sq_sum(w) + sq_sum(b)).sum()
    }

    /// Multiplies every entry by `s`.
    pub fn scale(&mut self, s: f32) {
        for (w, b) in &mut self.layers {
            w.iter_mut().chain(b.iter_mut()).for_each(|v| *v *= s);
        }
    }
}

/// Layers narrower than this compute their outputs as dot products over the weights as they
/// are (`[outputs][inputs]`); wider ones transpose them for the tiled product.
const NARROW: usize = 8;

/// The weights of `l` in the layout [`dense_forward`] wants: transposed to
/// `[inputs][outputs]` for wide layers, as they are for narrow ones.
fn forward_layout(l: &crate::nn::Dense, w: &mut Vec<f32>) {
    w.clear();
    if l.outputs < NARROW {
        w.extend_from_slice(&l.weights);
        return;
    }
    w.resize(l.inputs * l.outputs, 0.0);
    for (o, row) in l.weights.chunks_exact(l.inputs).enumerate() {
        for (i, x) in row.iter().enumerate() {
            w[i * l.outputs + o] = *x;
        }
    }
}

/// One dense layer over a batch, weights `w` in [`forward_layout`]:
/// `out[b] = bias + W x[b]` (then tanh if `hidden`). The per-sample arithmetic does not
/// depend on `n`.
fn dense_forward(
    w: &[f32],
    bias: &[f32],
    input: &[f32],
    out: &mut [f32],
    (n, ni, no): (usize, usize, usize),
    hidden: bool,
) {
    if no < NARROW {
        narrow_forward(w, bias, input, out, (n, ni, no));
    } else {
        for y in out[..n * no].chunks_exact_mut(no) {
            y.copy_from_slice(bias);
        }
        gemm_acc(
            out,
            &Product {
                a: input,
                a_rs: ni,
                a_ks: 1,
                b: w,
                ldb: no,
                ldc: no,
                m: n,
                p: no,
                depth: ni,
            },
        );
    }
    if hidden {
        tanh_slice(&mut out[..n * no]);
    }
}

/// `out[b][o] = bias[o] + w[o] . x[b]`, each dot product over eight lanes summed in a fixed
/// order: for the policy and value heads (4 and 1 outputs), where a tile of outputs would
/// be mostly empty. Four dot products run interleaved so that their dependency chains
/// overlap; each one's arithmetic does not depend on which others it runs beside.
#[multiversion(targets("x86_64+avx2+fma"))]
fn narrow_forward(
    w: &[f32],
    bias: &[f32],
    input: &[f32],
    out: &mut [f32],
    (n, ni, no): (usize, usize, usize),
) {
    if target_cfg_f!(target_feature = "fma") {
        narrow::<true>(w, bias, input, out, (n, ni, no));
    } else {
        narrow::<false>(w, bias, input, out, (n, ni, no));
    }
}

#[inline(always)]
fn narrow<const FUSED: bool>(
    w: &[f32],
    bias: &[f32],
    input: &[f32],
    out: &mut [f32],
    (n, ni, no): (usize, usize, usize),
) {
    let total = n * no;
    let operands = |q: usize| (&input[(q / no) * ni..][..ni], &w[(q % no) * ni..][..ni]);
    let mut q = 0;
    while q + 4 <= total {
        let ops = [0, 1, 2, 3].map(|t| operands(q + t));
        let sums = dots::<4, FUSED>(ops, ni);
        for t in 0..4 {
            out[q + t] = bias[(q + t) % no] + sums[t];
        }
        q += 4;
    }
    while q < total {
        out[q] = bias[q % no] + dots::<1, FUSED>([operands(q)], ni)[0];
        q += 1;
    }
}

/// `G` dot products of length `len`, each in eight lanes reduced pairwise.
#[inline(always)]
fn dots<const G: usize, const FUSED: bool>(ops: [(&[f32], &[f32]); G], len: usize) -> [f32; G] {
    let mut acc = [[0.0f32; 8]; G];
    let full = len - len % 8;
    let ops = ops.map(|(x, w)| (&x[..len], &w[..len]));
    for c in (0..full).step_by(8) {
        for (t, (x, w)) in ops.iter().enumerate() {
            let xs: &[f32; 8] = x[c..c + 8].try_into().expect("eight lanes");
            let ws: &[f32; 8] = w[c..c + 8].try_into().expect("eight lanes");
            for ((a, x), w) in acc[t].iter_mut().zip(xs).zip(ws) {
                *a = madd(FUSED, *x, *w, *a);
            }
        }
    }
    for (t, (x, w)) in ops.iter().enumerate() {
        for l in 0..len - full {
            acc[t][l] = madd(FUSED, x[full + l], w[full + l], acc[t][l]);
        }
    }
    acc.map(|a| ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7])))
}

/// `a * b + c`, fused into one rounding where the CPU has FMA (decided per compiled
/// version, so the branch folds away).
#[inline(always)]
fn madd(fused: bool, a: f32, b: f32, c: f32) -> f32 {
    if fused {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Rows of `c` per register tile.
const TILE_ROWS: usize = 6;

/// The operands of one accumulating product `c += a * b` over row-major buffers:
/// `c[r * ldc + j] += sum_k a[r * a_rs + k * a_ks] * b[k * ldb + j]` for `r < m`, `j < p`,
/// `k < depth`. `a` is addressed through two strides so that the same kernel serves
/// `x * W^T` (forward, `delta_prev`) and `delta^T * x` (weight gradients) without copies.
struct Product<'a> {
    a: &'a [f32],
    a_rs: usize,
    a_ks: usize,
    b: &'a [f32],
    ldb: usize,
    ldc: usize,
    m: usize,
    p: usize,
    depth: usize,
}

/// `c += a * b` (see [`Product`]). Every element of `c` is summed in the same order,
/// `((c + a0 b0) + a1 b1) + ...` over `k`, whatever the tiling or the batch size, so the
/// batched and single-sample passes agree bit for bit.
///
/// The work is cut into register tiles of `TILE_ROWS` (then 4, then 1) rows by `WIDE`, 8, 4
/// or 1 columns: each row of `b` loaded serves six rows of `c`, which keeps the loop bound by
/// arithmetic rather than by loads. `multiversion` compiles it twice and picks at run time:
/// with AVX2 and FMA a 6 x 16 tile (12 accumulators) fits the sixteen 256-bit registers and
/// each multiply-add is one fused instruction (measured 1.3x over separate multiply and add
/// on this Zen 1 machine, `cargo bench -p trainer --bench nn_kernels`); on the baseline
/// x86-64 (SSE2) the tile stops at 8 columns and rounds twice. A run is therefore
/// reproducible bit for bit on one machine, and across machines of the same kind (with or
/// without FMA), not between the two kinds.
#[multiversion(targets("x86_64+avx2+fma"))]
fn gemm_acc(c: &mut [f32], pr: &Product) {
    if target_cfg_f!(target_feature = "fma") {
        rows::<16, true>(c, pr);
    } else {
        rows::<8, false>(c, pr);
    }
}

#[inline(always)]
fn rows<const WIDE: usize, const FUSED: bool>(c: &mut [f32], pr: &Product) {
    // The rows of `a` for one block, gathered as `[k][r]` so that the inner loop reads one
    // contiguous group of `TILE_ROWS` values per `k` whatever the strides of `a`.
    let mut panel = vec![0.0f32; TILE_ROWS * pr.depth];
    let mut r0 = 0;
    while r0 + TILE_ROWS <= pr.m {
        gather::<TILE_ROWS>(&mut panel, pr, r0);
        columns::<TILE_ROWS, WIDE, FUSED>(c, pr, &panel, r0);
        r0 += TILE_ROWS;
    }
    while r0 + 4 <= pr.m {
        gather::<4>(&mut panel, pr, r0);
        columns::<4, WIDE, FUSED>(c, pr, &panel, r0);
        r0 += 4;
    }
    for r in r0..pr.m {
        gather::<1>(&mut panel, pr, r);
        columns::<1, WIDE, FUSED>(c, pr, &panel, r);
    }
}

#[inline(always)]
fn gather<const R: usize>(panel: &mut [f32], pr: &Product, r0: usize) {
    for (k, group) in panel[..R * pr.depth].chunks_exact_mut(R).enumerate() {
        for (r, v) in group.iter_mut().enumerate() {
            *v = pr.a[(r0 + r) * pr.a_rs + k * pr.a_ks];
        }
    }
}

#[inline(always)]
fn columns<const R: usize, const WIDE: usize, const FUSED: bool>(
    c: &mut [f32],
    pr: &Product,
    panel: &[f32],
    r0: usize,
) {
    let mut j0 = 0;
    while j0 + WIDE <= pr.p {
        tile::<R, WIDE, FUSED>(c, pr, panel, r0, j0);
        j0 += WIDE;
    }
    if WIDE > 8 && j0 + 8 <= pr.p {
        tile::<R, 8, FUSED>(c, pr, panel, r0, j0);
        j0 += 8;
    }
    if j0 + 4 <= pr.p {
        tile::<R, 4, FUSED>(c, pr, panel, r0, j0);
        j0 += 4;
    }
    while j0 < pr.p {
        tile::<R, 1, FUSED>(c, pr, panel, r0, j0);
        j0 += 1;
    }
}

/// One `R x W` tile of `c`, accumulated in registers over the whole depth.
#[inline(always)]
fn tile<const R: usize, const W: usize, const FUSED: bool>(
    c: &mut [f32],
    pr: &Product,
    panel: &[f32],
    r0: usize,
    j0: usize,
) {
    let mut acc = [[0.0f32; W]; R];
    for (r, row) in acc.iter_mut().enumerate() {
        row.copy_from_slice(&c[(r0 + r) * pr.ldc + j0..][..W]);
    }
    let brows = pr.b[j0..].chunks(pr.ldb);
    for (group, brow) in panel[..R * pr.depth].chunks_exact(R).zip(brows) {
        let brow: &[f32; W] = brow[..W].try_into().expect("tile width");
        for r in 0..R {
            let av = group[r];
            for j in 0..W {
                acc[r][j] = madd(FUSED, av, brow[j], acc[r][j]);
            }
        }
    }
    for (r, row) in acc.iter().enumerate() {
        c[(r0 + r) * pr.ldc + j0..][..W].copy_from_slice(row);
    }
}

/// An [`Mlp`] prepared for fast inference (weights laid out once). Build it when the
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
            forward_layout(l, &mut dst.0);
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
            dense_forward(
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
        forward_layout(l, &mut wt);
        let (prev, rest) = tape.acts.split_at_mut(k + 1);
        let out = &mut rest[0];
        out.resize(n * l.outputs, 0.0);
        dense_forward(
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
        // dW[o][i] += sum_b delta[b][o] * x[b][i]; db[o] += sum_b delta[b][o].
        let (ni, no) = (l.inputs, l.outputs);
        gemm_acc(
            gw,
            &Product {
                a: &delta,
                a_rs: 1,
                a_ks: no,
                b: input,
                ldb: ni,
                ldc: ni,
                m: no,
                p: ni,
                depth: n,
            },
        );
        for d in delta[..n * no].chunks_exact(no) {
            axpy(gb, 1.0, d);
        }
        if k == 0 {
            break;
        }
        // delta_prev[b][i] = (sum_o delta[b][o] * W[o][i]) * (1 - h^2), h = tanh output of
        // layer k-1.
        delta_prev.clear();
        delta_prev.resize(n * ni, 0.0);
        gemm_acc(
            &mut delta_prev,
            &Product {
                a: &delta,
                a_rs: no,
                a_ks: 1,
                b: &l.weights,
                ldb: ni,
                ldc: ni,
                m: n,
                p: ni,
                depth: no,
            },
        );
        for (v, h) in delta_prev.iter_mut().zip(&input[..n * ni]) {
            *v *= 1.0 - h * h;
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

    /// Whether `multiversion` picks the fused version on this CPU.
    fn dispatches_fused() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// The sequential sum the tiled kernel promises, element by element.
    fn naive_product(c: &mut [f32], pr: &Product, fused: bool) {
        for r in 0..pr.m {
            for j in 0..pr.p {
                let mut acc = c[r * pr.ldc + j];
                for k in 0..pr.depth {
                    acc = madd(
                        fused,
                        pr.a[r * pr.a_rs + k * pr.a_ks],
                        pr.b[k * pr.ldb + j],
                        acc,
                    );
                }
                c[r * pr.ldc + j] = acc;
            }
        }
    }

    #[test]
    fn tiled_product_equals_the_sequential_sum_bit_for_bit() {
        // Every tile shape (6, 4 and 1 rows; 16, 8, 4 and 1 columns), both strides of `a`,
        // and both compiled variants (fused 16 wide, unfused 8 wide) against the plain loop.
        for &(m, p, depth) in &[
            (1, 1, 1),
            (6, 16, 3),
            (13, 29, 7),
            (64, 50, 64),
            (5, 4, 64),
            (64, 1, 9),
        ] {
            for transposed_a in [false, true] {
                let a = inputs(m, depth, 21);
                let b = inputs(depth, p, 22);
                let c0 = inputs(m, p, 23);
                let (a_rs, a_ks) = if transposed_a { (1, m) } else { (depth, 1) };
                let pr = Product {
                    a: &a,
                    a_rs,
                    a_ks,
                    b: &b,
                    ldb: p,
                    ldc: p,
                    m,
                    p,
                    depth,
                };
                for fused in [true, false] {
                    let mut want = c0.clone();
                    naive_product(&mut want, &pr, fused);
                    let mut got = c0.clone();
                    if fused {
                        rows::<16, true>(&mut got, &pr);
                    } else {
                        rows::<8, false>(&mut got, &pr);
                    }
                    assert_eq!(
                        got, want,
                        "{m}x{p}x{depth} transposed {transposed_a} fused {fused}"
                    );
                    if fused == dispatches_fused() {
                        let mut dispatched = c0.clone();
                        gemm_acc(&mut dispatched, &pr);
                        assert_eq!(dispatched, want, "dispatched version");
                    }
                }
            }
        }
    }

    #[test]
    fn narrow_layers_equal_their_dot_products() {
        // Interleaved groups of four and the single tail give each output the same bits.
        for &(n, ni, no) in &[(1, 64, 4), (3, 50, 1), (7, 13, 3), (64, 64, 4)] {
            let w = inputs(no, ni, 31);
            let bias = inputs(1, no, 32);
            let x = inputs(n, ni, 33);
            for fused in [true, false] {
                let mut out = vec![0.0; n * no];
                if fused {
                    narrow::<true>(&w, &bias, &x, &mut out, (n, ni, no));
                } else {
                    narrow::<false>(&w, &bias, &x, &mut out, (n, ni, no));
                }
                for b in 0..n {
                    for o in 0..no {
                        let xs = &x[b * ni..(b + 1) * ni];
                        let ws = &w[o * ni..(o + 1) * ni];
                        let want = bias[o]
                            + if fused {
                                dots::<1, true>([(xs, ws)], ni)[0]
                            } else {
                                dots::<1, false>([(xs, ws)], ni)[0]
                            };
                        assert_eq!(out[b * no + o], want);
                        let exact: f64 = xs
                            .iter()
                            .zip(ws)
                            .map(|(u, v)| (*u as f64) * (*v as f64))
                            .sum();
                        assert!((want as f64 - bias[o] as f64 - exact).abs() < 1e-4);
                    }
                }
            }
        }
    }

    #[test]
    fn sq_sum_matches_f64_on_odd_lengths() {
        for len in [0, 1, 3, 4, 5, 64, 67] {
            let v = inputs(1, len, 41);
            let want: f64 = v.iter().map(|&x| (x as f64) * (x as f64)).sum();
            assert!((sq_sum(&v) - want).abs() < 1e-12, "len {len}");
        }
    }
}
