//! The host's fast forms, x86-64 with SSE2 (part of the x86-64 baseline, so no runtime
//! detection): the folded int8 kernel's quads (`pmaddwd` multiplies eight `i16` weights by
//! eight activations and adds them in pairs, exactly a row's two products per input pair)
//! and the f32 kernel's blocks of 8 rows (each row in its own lane, summed in the scalar
//! order). The intrinsics come through `safe_arch` (its functions are safe where the target
//! feature is enabled at compile time): there is no `unsafe` here. Each computes what its
//! scalar form computes ([`super::int8::folded_quads_scalar`],
//! [`super::float::matvec_f32_scalar`]), which property tests check bit for bit.

use super::bytes::{le_f32, le_i32};
use crate::model::format::{ACT_ONE, PAIRED_QUAD_ROWS};
use safe_arch::{
    add_i32_m128i, add_m128, bitand_m128i, cast_to_m128i_from_m128, cmp_ordered_mask_m128, m128,
    m128i, max_m128, min_m128, move_high_low_m128, move_low_high_m128,
    mul_i16_horizontal_add_m128i, mul_m128, pack_i32_to_i16_m128i, set_splat_m128,
    shl_imm_u16_m128i, shr_imm_i16_m128i, shr_imm_i32_m128i, sub_i16_m128i, sub_i32_m128i,
    truncate_m128_to_m128i, unpack_high_m128, unpack_low_m128,
};

/// Input pairs the folded quads take at most (the widest layer input, the observation).
const MAX_PAIRS: usize = if crate::OBS_DIM > crate::model::MAX_WIDTH {
    crate::OBS_DIM
} else {
    crate::model::MAX_WIDTH
}
.div_ceil(2);

/// The full quads of a folded layer (as [`super::int8::folded_quads_scalar`]). Per two
/// input pairs, the quad's 16 weight bytes are the half-words `[row pair 0, input pair j],
/// [row pair 1, j], [0, j + 1], [1, j + 1]` (two each); `pmaddwd` against the activation
/// pairs `[j, j, j + 1, j + 1]` gives each row pair's two products per input pair: of the
/// even rows' weights (their sign-extended low bytes) in one, of the raw half-words
/// (`even + 256 odd`) in the other, as the Cortex-M4 kernel does with `smlald`.
pub(super) fn folded_quads(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    // The activation operand of every two input pairs, built once for all the quads.
    let mut xs = [m128i::default(); MAX_PAIRS / 2];
    let xs = &mut xs[..x.len() / 2];
    for (v, xx) in xs.iter_mut().zip(x.chunks_exact(2)) {
        let (x0, x1) = (xx[0] as i32, xx[1] as i32);
        *v = m128i::from([x0, x0, x1, x1]);
    }
    let stride = 8 * x.len();
    for ((blk, acc), b) in w
        .chunks_exact(stride)
        .zip(out.chunks_exact_mut(PAIRED_QUAD_ROWS))
        .zip(bias.chunks_exact(4 * PAIRED_QUAD_ROWS))
    {
        let (body, tail) = blk.split_at(16 * xs.len());
        // The odd rows need no sign extension: `pmaddwd` of the raw half-words gives
        // `E + 256 O` per lane, wrapping in `i32`, and `(T - E) >> 8` is `O` exactly while
        // `|256 O| < 2^31`, i.e. over at most FLUSH iterations (|O| <= FLUSH * 2 * 127 *
        // 4096 < 2^23): the sums are carried into `odd` every FLUSH iterations.
        const FLUSH: usize = 8;
        let (mut even, mut odd) = (m128i::default(), m128i::default());
        for (wc, xc) in body.chunks(16 * FLUSH).zip(xs.chunks(FLUSH)) {
            let (mut t, mut e_sum) = (m128i::default(), m128i::default());
            for (ww, &xv) in wc.chunks_exact(16).zip(xc) {
                let h = m128i::from([
                    le_i32(ww),
                    le_i32(&ww[4..]),
                    le_i32(&ww[8..]),
                    le_i32(&ww[12..]),
                ]);
                let e = shr_imm_i16_m128i::<8>(shl_imm_u16_m128i::<8>(h));
                t = add_i32_m128i(t, mul_i16_horizontal_add_m128i(h, xv));
                e_sum = add_i32_m128i(e_sum, mul_i16_horizontal_add_m128i(e, xv));
            }
            odd = add_i32_m128i(odd, shr_imm_i32_m128i::<8>(sub_i32_m128i(t, e_sum)));
            even = add_i32_m128i(even, e_sum);
        }
        // An odd last input pair: its two words in the low half, the high half zero.
        if let [w0, w1, w2, w3, w4, w5, w6, w7] = *tail {
            let h = m128i::from([
                i32::from_le_bytes([w0, w1, w2, w3]),
                i32::from_le_bytes([w4, w5, w6, w7]),
                0,
                0,
            ]);
            let xl = x[x.len() - 1] as i32;
            let xv = m128i::from([xl, xl, 0, 0]);
            let e = shr_imm_i16_m128i::<8>(shl_imm_u16_m128i::<8>(h));
            let o = shr_imm_i16_m128i::<8>(sub_i16_m128i(h, e));
            even = add_i32_m128i(even, mul_i16_horizontal_add_m128i(e, xv));
            odd = add_i32_m128i(odd, mul_i16_horizontal_add_m128i(o, xv));
        }
        let e: [i32; 4] = even.into();
        let o: [i32; 4] = odd.into();
        let s = [
            le_i32(b) + e[0] + e[2],
            le_i32(&b[4..]) + o[0] + o[2],
            le_i32(&b[8..]) + e[1] + e[3],
            le_i32(&b[12..]) + o[1] + o[3],
        ];
        acc.copy_from_slice(&s);
    }
}

/// Four rows' next four weights (16 bytes each) as four column vectors: lane `r` of
/// vector `k` is row `r`'s weight `k` (a 4 x 4 transpose).
#[inline(always)]
fn columns(a: &[u8], b: &[u8], c: &[u8], d: &[u8]) -> [m128; 4] {
    let row = |r: &[u8]| {
        m128::from([
            le_f32(r),
            le_f32(&r[4..]),
            le_f32(&r[8..]),
            le_f32(&r[12..]),
        ])
    };
    let (a, b, c, d) = (row(a), row(b), row(c), row(d));
    let (ab_lo, cd_lo) = (unpack_low_m128(a, b), unpack_low_m128(c, d));
    let (ab_hi, cd_hi) = (unpack_high_m128(a, b), unpack_high_m128(c, d));
    [
        move_low_high_m128(ab_lo, cd_lo),
        move_high_low_m128(cd_lo, ab_lo),
        move_low_high_m128(ab_hi, cd_hi),
        move_high_low_m128(cd_hi, ab_hi),
    ]
}

/// The row-major f32 matrix-vector product for the first `8 * (out.len() / 8)` rows (the
/// returned count), 8 rows at a time in two vectors of four lanes: per input, lane `r`
/// adds `w(r, j) * x[j]` to its row's sum, from -0.0, inputs in order, then the bias, as
/// [`super::float::matvec_f32_scalar`] does for each row (`mulps`/`addps` round every
/// lane as `mulss`/`addss` do, and nothing is fused).
pub(super) fn matvec_f32_rows8(w: &[u8], bias: &[u8], x: &[f32], out: &mut [f32]) -> usize {
    fn q(r: &[u8]) -> core::slice::ChunksExact<'_, u8> {
        r.chunks_exact(16)
    }
    let n = x.len();
    let rows = out.len() / 8 * 8;
    let quads = n / 4 * 4;
    let blocks = w[..4 * n * rows]
        .chunks_exact(32 * n)
        .zip(out[..rows].chunks_exact_mut(8))
        .zip(bias.chunks_exact(32));
    for ((blk, o), b) in blocks {
        let r: [&[u8]; 8] = core::array::from_fn(|k| &blk[4 * n * k..4 * n * (k + 1)]);
        let mut lo = m128::from([-0.0f32; 4]);
        let mut hi = lo;
        let cols = q(r[0]).zip(q(r[1])).zip(q(r[2])).zip(q(r[3]));
        let cols = cols.zip(q(r[4])).zip(q(r[5])).zip(q(r[6])).zip(q(r[7]));
        for ((((((((a0, a1), a2), a3), a4), a5), a6), a7), xs) in cols.zip(x.chunks_exact(4)) {
            let v = columns(a0, a1, a2, a3);
            let u = columns(a4, a5, a6, a7);
            for k in 0..4 {
                let xv = set_splat_m128(xs[k]);
                lo = add_m128(lo, mul_m128(v[k], xv));
                hi = add_m128(hi, mul_m128(u[k], xv));
            }
        }
        for (j, &xj) in x.iter().enumerate().skip(quads) {
            let at = |k: usize| le_f32(&r[k][4 * j..]);
            let xv = set_splat_m128(xj);
            lo = add_m128(lo, mul_m128(m128::from([at(0), at(1), at(2), at(3)]), xv));
            hi = add_m128(hi, mul_m128(m128::from([at(4), at(5), at(6), at(7)]), xv));
        }
        let bv = |k: usize| {
            m128::from([
                le_f32(&b[k..]),
                le_f32(&b[k + 4..]),
                le_f32(&b[k + 8..]),
                le_f32(&b[k + 12..]),
            ])
        };
        let (s0, s1): ([f32; 4], [f32; 4]) =
            (add_m128(bv(0), lo).into(), add_m128(bv(16), hi).into());
        o[..4].copy_from_slice(&s0);
        o[4..].copy_from_slice(&s1);
    }
    rows
}

/// `super::fixed::quantize_input_pairs` for whole blocks of 8 features (`features.len()` a
/// multiple of 8, `out.len()` half of it): `x * 4096` clamped to `[-4096, 4095]` in f32,
/// truncated (`cvttps2dq`), NaN lanes zeroed, packed to `i16` pairs (`packssdw`, exact on
/// these values). Clamping before the truncation gives what truncating then clamping does,
/// the bounds being integers: the scalar form's bits.
pub(super) fn quantize_blocks(features: &[f32], out: &mut [u32]) {
    let one = set_splat_m128(ACT_ONE as f32);
    let (lo, hi) = (
        set_splat_m128(-ACT_ONE as f32),
        set_splat_m128((ACT_ONE - 1) as f32),
    );
    let q = |f: &[f32]| {
        let v = m128::from([f[0], f[1], f[2], f[3]]);
        let t = truncate_m128_to_m128i(min_m128(max_m128(mul_m128(v, one), lo), hi));
        bitand_m128i(t, cast_to_m128i_from_m128(cmp_ordered_mask_m128(v, v)))
    };
    for (f, o) in features.chunks_exact(8).zip(out.chunks_exact_mut(4)) {
        let pairs: [u32; 4] = pack_i32_to_i16_m128i(q(f), q(&f[4..])).into();
        o.copy_from_slice(&pairs);
    }
}
