//! The int8 matrix-vector kernels, one per weight layout of
//! [`crate::model::format::WeightLayout`], each computing `W x + b` exactly in `i32` (the
//! same integers from every layout): [`matvec_i8`] (version 1), [`matvec_i8_paired`]
//! (version 2) and [`matvec_i8_folded`] (version 3). The plain-Rust forms here are the
//! scalar reference; on ARMv7E-M the paired and folded quads run in `super::dsp`, on
//! x86-64 the folded quads in `super::sse2`. Requantisation lives in [`super::fixed`].

use super::bytes::le_i32;
use super::fixed::unpack_pair;
use crate::model::format::{unfold_halfword, INT8_ROW_BLOCK, PAIRED_QUAD_ROWS};

/// The signature of the paired-layout kernels ([`matvec_i8_paired`], [`matvec_i8_folded`]):
/// weights, biases, packed activation pairs in, accumulators out.
pub type PairedMatvec = fn(&[u8], &[u8], &[u32], &mut [i32]);

/// `out = W x + b` for int8 `W` in the row-block interleaved layout of
/// [`crate::model::format::int8_weight_index`] (`out.len()` rows of `x.len()` inputs) and int32 `b`,
/// accumulating in `i32` (no overflow: |w| <= 127, |x| <= 4096, at most 158 inputs,
/// |b| <= 2^30). A block of [`INT8_ROW_BLOCK`] rows walks one pointer through its weights
/// and shares each activation load; its accumulators stay in registers on a Cortex-M4
/// (one `ldrsb` and one `mla` per multiply-accumulate).
pub fn matvec_i8(w: &[u8], bias: &[u8], x: &[i32], out: &mut [i32]) {
    const B: usize = INT8_ROW_BLOCK;
    let n = x.len();
    let blocks = out.len() / B;
    let (wb, w1) = w.split_at(B * n * blocks);
    let (ob, o1) = out.split_at_mut(B * blocks);
    let (bb, b1) = bias.split_at(4 * B * blocks);
    for ((blk, acc), b) in wb
        .chunks_exact(B * n)
        .zip(ob.chunks_exact_mut(B))
        .zip(bb.chunks_exact(4 * B))
    {
        let mut s = [0i32; B];
        for (q, &xv) in blk.chunks_exact(B).zip(x) {
            for k in 0..B {
                s[k] += q[k] as i8 as i32 * xv;
            }
        }
        for ((a, s), b) in acc.iter_mut().zip(s).zip(b.chunks_exact(4)) {
            *a = s + le_i32(b);
        }
    }
    for ((row, acc), b) in w1.chunks_exact(n).zip(o1).zip(b1.chunks_exact(4)) {
        let s: i32 = x.iter().zip(row).map(|(&xv, &a)| a as i8 as i32 * xv).sum();
        *acc = s + le_i32(b);
    }
}

/// `out = W x + b` for int8 `W` in [`crate::model::format::WeightLayout::PairedWords`]
/// (`out.len()` rows, `x.len()` packed input pairs, at least one) and int32 `b`: the same
/// integers as [`matvec_i8`] on the same weights (sums of exact products, no overflow; see
/// there). The accumulators start at the bias.
pub fn matvec_i8_paired(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    // Quads whose four rows are all real; the 1 to 3 rows after them are `tail_rows`.
    let ((wq, bq, oq), (wt, bt, ot)) = split_quads(w, bias, x.len(), out);
    each_quad(wq, bq, x, oq, quad);
    if !ot.is_empty() {
        tail_rows(wt, bt, x, ot);
    }
}

/// The last `out.len()` (1 to 3) rows of a paired layer: with 3, a quad whose fourth row
/// is padding; with 1 or 2, a lone row pair (one row padding with 1), whose words follow
/// in input order.
fn tail_rows(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    let mut s = [0i32; PAIRED_QUAD_ROWS];
    for (i, c) in s.iter_mut().zip(bias.chunks_exact(4)) {
        *i = le_i32(c);
    }
    if out.len() == 3 {
        s = quad(w, x, s);
    } else {
        for (ww, &xv) in w.chunks_exact(4).zip(x) {
            let (xl, xh) = unpack_pair(xv);
            s[0] += ww[0] as i8 as i32 * xl + ww[2] as i8 as i32 * xh;
            s[1] += ww[1] as i8 as i32 * xl + ww[3] as i8 as i32 * xh;
        }
    }
    for (a, s) in out.iter_mut().zip(s) {
        *a = s;
    }
}

/// Four rows of the paired layout: `s[r] += w(r, 2j) x[2j] + w(r, 2j+1) x[2j+1]` over the
/// input pairs, `w` holding the quad's `2 * x.len()` words.
#[cfg(not(uavm_smlad))]
#[inline(always)]
fn quad(w: &[u8], x: &[u32], mut s: [i32; 4]) -> [i32; 4] {
    for (ww, &xv) in w.chunks_exact(8).zip(x) {
        let (xl, xh) = unpack_pair(xv);
        s[0] += ww[0] as i8 as i32 * xl + ww[2] as i8 as i32 * xh;
        s[1] += ww[1] as i8 as i32 * xl + ww[3] as i8 as i32 * xh;
        s[2] += ww[4] as i8 as i32 * xl + ww[6] as i8 as i32 * xh;
        s[3] += ww[5] as i8 as i32 * xl + ww[7] as i8 as i32 * xh;
    }
    s
}

#[cfg(uavm_smlad)]
use super::dsp::quad;

/// `out = W x + b` for int8 `W` in [`crate::model::format::WeightLayout::FoldedPairs`] (`out.len()`
/// rows, `x.len()` packed input pairs, at least one) and int32 `b`: the same integers as
/// [`matvec_i8`] and [`matvec_i8_paired`] on the same weights (sums of exact products, no
/// overflow). The full quads run in `super::dsp` on ARMv7E-M (which needs `w` 4-byte
/// aligned: the format aligns it within the blob, and the loader checks the blob's address
/// on that target) and in `super::sse2` on x86-64.
pub fn matvec_i8_folded(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    const Q: usize = PAIRED_QUAD_ROWS;
    let ((wq, bq, oq), (wt, bt, ot)) = split_quads(w, bias, x.len(), out);
    folded_quads(wq, bq, x, oq);
    match ot.len() {
        // A quad whose fourth row is padding (weights 0): through the same quad code, with a
        // bias of 0 for the padding row and its output dropped.
        3 => {
            let mut b = [0u8; 4 * Q];
            b[..12].copy_from_slice(bt);
            let mut s = [0i32; Q];
            folded_quads(wt, &b, x, &mut s);
            ot.copy_from_slice(&s[..3]);
        }
        // A lone row pair (the second row padding when 1), its words in input order.
        1 | 2 => {
            let mut s = [le_i32(bt), bt.get(4..8).map_or(0, le_i32)];
            for (h, &xv) in wt.chunks_exact(4).zip(x) {
                let (xl, xh) = unpack_pair(xv);
                let (e0, o0) = unfold_halfword([h[0], h[1]]);
                let (e1, o1) = unfold_halfword([h[2], h[3]]);
                s[0] += e0 as i32 * xl + e1 as i32 * xh;
                s[1] += o0 as i32 * xl + o1 as i32 * xh;
            }
            ot.copy_from_slice(&s[..ot.len()]);
        }
        _ => {}
    }
}

/// The full quads of a folded layer in this target's form.
#[inline(always)]
fn folded_quads(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    #[cfg(uavm_smlad)]
    super::dsp::folded_quads(w, bias, x, out);
    #[cfg(all(not(uavm_smlad), target_arch = "x86_64"))]
    super::sse2::folded_quads(w, bias, x, out);
    #[cfg(all(not(uavm_smlad), not(target_arch = "x86_64")))]
    folded_quads_scalar(w, bias, x, out);
}

/// The full quads of a folded layer (the scalar form): rows `4q..4q+4` from the quad's
/// `8 * x.len()` weight bytes, accumulators starting at the bias.
#[cfg_attr(any(uavm_smlad, target_arch = "x86_64"), allow(dead_code))]
pub(super) fn folded_quads_scalar(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    each_quad(w, bias, x, out, folded_quad);
}

/// The weights, biases and outputs of a paired layer with `pairs` input pairs, split into
/// the quads whose four rows are all real and the 1 to 3 rows after them.
#[allow(clippy::type_complexity)] // two (weights, biases, outputs) triples
#[inline(always)]
fn split_quads<'a, 'o>(
    w: &'a [u8],
    bias: &'a [u8],
    pairs: usize,
    out: &'o mut [i32],
) -> (
    (&'a [u8], &'a [u8], &'o mut [i32]),
    (&'a [u8], &'a [u8], &'o mut [i32]),
) {
    const Q: usize = PAIRED_QUAD_ROWS;
    let full = out.len() / Q;
    let (wq, wt) = w.split_at(2 * Q * pairs * full);
    let (oq, ot) = out.split_at_mut(Q * full);
    let (bq, bt) = bias.split_at(4 * Q * full);
    ((wq, bq, oq), (wt, bt, ot))
}

/// Runs `quad` over the full quads of a paired layer: quad `q` takes its `8 * x.len()`
/// weight bytes and starts from its four biases; its four sums are rows `4q..4q+4` of `out`.
#[inline(always)]
fn each_quad(
    w: &[u8],
    bias: &[u8],
    x: &[u32],
    out: &mut [i32],
    quad: impl Fn(&[u8], &[u32], [i32; 4]) -> [i32; 4],
) {
    const Q: usize = PAIRED_QUAD_ROWS;
    let blocks = w.chunks_exact(2 * Q * x.len());
    for ((blk, acc), b) in blocks
        .zip(out.chunks_exact_mut(Q))
        .zip(bias.chunks_exact(4 * Q))
    {
        let init = [
            le_i32(&b[0..]),
            le_i32(&b[4..]),
            le_i32(&b[8..]),
            le_i32(&b[12..]),
        ];
        acc.copy_from_slice(&quad(blk, x, init));
    }
}

/// Four rows of the folded layout: `s[r] += w(r, 2j) x[2j] + w(r, 2j+1) x[2j+1]`, each
/// half-word decoded into its even and odd row's weights.
#[cfg_attr(any(uavm_smlad, target_arch = "x86_64"), allow(dead_code))]
#[inline(always)]
pub(super) fn folded_quad(w: &[u8], x: &[u32], mut s: [i32; 4]) -> [i32; 4] {
    for (ww, &xv) in w.chunks_exact(8).zip(x) {
        let (xl, xh) = unpack_pair(xv);
        let (e0l, o0l) = unfold_halfword([ww[0], ww[1]]);
        let (e0h, o0h) = unfold_halfword([ww[2], ww[3]]);
        let (e1l, o1l) = unfold_halfword([ww[4], ww[5]]);
        let (e1h, o1h) = unfold_halfword([ww[6], ww[7]]);
        s[0] += e0l as i32 * xl + e0h as i32 * xh;
        s[1] += o0l as i32 * xl + o0h as i32 * xh;
        s[2] += e1l as i32 * xl + e1h as i32 * xh;
        s[3] += o1l as i32 * xl + o1h as i32 * xh;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::format::{int8_weights_len, WeightLayout};
    use crate::model::kernels::{pack_pair, quantize_input_pairs};

    /// Weights of an `m x n` layer laid out in `layout` from a row-major matrix.
    fn lay_out(layout: WeightLayout, rows: &[i8], n: usize, m: usize) -> Vec<u8> {
        let mut w = vec![0u8; int8_weights_len(layout, n, m)];
        crate::model::format::lay_out_int8_weights(layout, rows, n, m, &mut w);
        w
    }

    #[test]
    fn paired_kernel_golden() {
        paired_golden(WeightLayout::PairedWords, matvec_i8_paired);
    }

    #[test]
    fn folded_kernel_golden() {
        paired_golden(WeightLayout::FoldedPairs, matvec_i8_folded);
        // Eight rows of 4 inputs (two full quads, the target's form), all weights -1 but
        // row 5's +127: the even rows' signs borrow from every odd row's byte.
        let mut rows = [-1i8; 32];
        rows[20..24].fill(127);
        let w = lay_out(WeightLayout::FoldedPairs, &rows, 4, 8);
        let mut x = [0u32; 2];
        quantize_input_pairs(&[0.5, -0.25, 1.0, 0.125], &mut x);
        let mut out = [0i32; 8];
        matvec_i8_folded(&w, &[0u8; 32], &x, &mut out);
        // -(2048 - 1024 + 4095 + 512) = -5631; 127 * 5631 = 715137.
        assert_eq!(
            out,
            [-5631, -5631, -5631, -5631, -5631, 715_137, -5631, -5631]
        );
    }

    #[test]
    fn folded_kernel_at_the_extremes() {
        // The largest sums the format allows (|w| = 127, |x| = 4096, 158 inputs, |bias| =
        // 2^30), in every sign pattern of rows and inputs: where a wrapping or a chunked
        // form would first go wrong.
        let (n, m) = (158usize, 64usize);
        for pattern in 0..4u32 {
            let rows: Vec<i8> = (0..n * m)
                .map(|i| {
                    let (r, c) = (i / n, i % n);
                    let neg = match pattern {
                        0 => false,
                        1 => r % 2 == 1,
                        2 => (r + c) % 2 == 1,
                        _ => c % 3 == 0,
                    };
                    if neg {
                        -127
                    } else {
                        127
                    }
                })
                .collect();
            let xs: Vec<i32> = (0..n)
                .map(|c| {
                    if pattern == 3 && c % 3 == 0 {
                        -4096
                    } else {
                        4096
                    }
                })
                .collect();
            let bias: Vec<i32> = (0..m)
                .map(|r| if r % 2 == 0 { 1 << 30 } else { -(1 << 30) })
                .collect();
            let bias_b: Vec<u8> = bias.iter().flat_map(|b| b.to_le_bytes()).collect();
            let want: Vec<i32> = (0..m)
                .map(|r| bias[r] + (0..n).map(|c| rows[r * n + c] as i32 * xs[c]).sum::<i32>())
                .collect();
            let xp: Vec<u32> = xs.chunks(2).map(|c| pack_pair(c[0], c[1])).collect();
            let mut got = vec![0i32; m];
            matvec_i8_folded(
                &lay_out(WeightLayout::FoldedPairs, &rows, n, m),
                &bias_b,
                &xp,
                &mut got,
            );
            assert_eq!(got, want, "pattern {pattern}");
        }
    }

    /// 3 rows x 3 inputs (odd both ways: one quad with a padding row, a padded input)
    /// through a paired layout's kernel.
    fn paired_golden(layout: WeightLayout, matvec: PairedMatvec) {
        let rows: [i8; 9] = [1, 2, 3, -4, 5, -6, 127, -127, 7];
        let w = lay_out(layout, &rows, 3, 3);
        assert_eq!(w.len(), 16);
        let bias: Vec<u8> = [10i32, -20, 30]
            .iter()
            .flat_map(|b| b.to_le_bytes())
            .collect();
        let mut x = [0u32; 2];
        quantize_input_pairs(&[0.5, -0.25, 1.0], &mut x);
        assert_eq!(x, [pack_pair(2048, -1024), pack_pair(4095, 0)]);
        let mut out = [0i32; 3];
        matvec(&w, &bias, &x, &mut out);
        // By hand: 10 + 2048 - 2048 + 3 * 4095 = 12295; -20 - 8192 - 5120 - 6 * 4095 = -37902;
        // 30 + 127 * 2048 + 127 * 1024 + 7 * 4095 = 418839.
        assert_eq!(out, [12_295, -37_902, 418_839]);
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config::with_cases(400))]
        /// Every layout gives the same integers as the plain row-major sum, for any shape
        /// up to 64 rows of 158 inputs and any weights and activations in range.
        #[test]
        fn every_int8_kernel_equals_the_row_major_sum(
            n in 1usize..=158,
            m in 1usize..=64,
            seed in proptest::prelude::any::<u64>(),
        ) {
            let mut next = crate::model::kernels::rng::xorshift(seed);
            let rows: Vec<i8> = (0..n * m).map(|_| (next() % 255) as i8 as i16 as i8).map(|v| v.max(-127)).collect();
            let xs: Vec<i32> = (0..n).map(|_| (next() % 8193) as i32 - 4096).collect();
            let bias: Vec<i32> = (0..m).map(|_| (next() % (1 << 31)) as i32 - (1 << 30)).collect();
            let bias_b: Vec<u8> = bias.iter().flat_map(|b| b.to_le_bytes()).collect();
            let want: Vec<i32> = (0..m)
                .map(|r| bias[r] + (0..n).map(|c| rows[r * n + c] as i32 * xs[c]).sum::<i32>())
                .collect();
            let mut got1 = vec![0i32; m];
            matvec_i8(&lay_out(WeightLayout::RowBlocks, &rows, n, m), &bias_b, &xs, &mut got1);
            proptest::prop_assert_eq!(&got1, &want);
            let mut xp = vec![0u32; n.div_ceil(2)];
            for (j, p) in xp.iter_mut().enumerate() {
                *p = pack_pair(xs[2 * j], xs.get(2 * j + 1).copied().unwrap_or(0));
            }
            let mut got2 = vec![0i32; m];
            matvec_i8_paired(&lay_out(WeightLayout::PairedWords, &rows, n, m), &bias_b, &xp, &mut got2);
            proptest::prop_assert_eq!(&got2, &want);
            let folded = lay_out(WeightLayout::FoldedPairs, &rows, n, m);
            let mut got3 = vec![0i32; m];
            matvec_i8_folded(&folded, &bias_b, &xp, &mut got3);
            proptest::prop_assert_eq!(&got3, &want);
            // The scalar form of the full quads, which the target's form replaces.
            let quads = m / 4;
            let mut got4 = vec![0i32; 4 * quads];
            folded_quads_scalar(&folded[..8 * xp.len() * quads], &bias_b[..16 * quads], &xp, &mut got4);
            proptest::prop_assert_eq!(&got4[..], &want[..4 * quads]);
        }
    }

    #[test]
    fn matvec_i8_golden_and_remainder_rows() {
        // 9 rows x 2 inputs: the first eight take the blocked path, the ninth the tail.
        let rows: [[i8; 2]; 9] = [
            [1, 2],
            [-1, 0],
            [127, -127],
            [0, 0],
            [3, -4],
            [5, 5],
            [-2, -3],
            [9, 1],
            [-6, 7],
        ];
        let w = lay_out(WeightLayout::RowBlocks, rows.as_flattened(), 2, 9);
        // Column 0 of the block, then column 1, then the tail row.
        assert_eq!(
            w.iter().map(|&b| b as i8).collect::<Vec<_>>(),
            [1, -1, 127, 0, 3, 5, -2, 9, 2, 0, -127, 0, -4, 5, -3, 1, -6, 7]
        );
        let mut bias = [0u8; 36];
        for (i, c) in bias.chunks_exact_mut(4).enumerate() {
            c.copy_from_slice(&(i as i32 * 10).to_le_bytes());
        }
        let mut out = [0i32; 9];
        matvec_i8(&w, &bias, &[100, -7], &mut out);
        let want: Vec<i32> = rows
            .iter()
            .enumerate()
            .map(|(i, r)| r[0] as i32 * 100 - 7 * r[1] as i32 + 10 * i as i32)
            .collect();
        assert_eq!(&out[..], &want[..]);
        assert_eq!(out[..3], [86, -90, 13609]);
    }
}
