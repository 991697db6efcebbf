//! The folded int8 kernel's quads on x86-64 with SSE2 (part of the x86-64 baseline, so no
//! runtime detection): `pmaddwd` multiplies eight `i16` weights by eight activations and
//! adds them in pairs, which is exactly a row's two products per input pair. The intrinsics
//! come through `safe_arch` (its functions are safe where the target feature is enabled at
//! compile time): there is no `unsafe` here. It computes what
//! [`super::int8::folded_quads_scalar`] computes, which a property test checks.

use super::bytes::le_i32;
use super::int8::folded_quad;
use crate::model::format::PAIRED_QUAD_ROWS;
use safe_arch::{
    add_i32_m128i, m128i, mul_i16_horizontal_add_m128i, shl_imm_u16_m128i, shr_imm_i16_m128i,
    sub_i16_m128i,
};

/// The full quads of a folded layer (as [`super::int8::folded_quads_scalar`]). Per two
/// input pairs, the quad's 16 weight bytes are the half-words `[row pair 0, input pair j],
/// [row pair 1, j], [0, j + 1], [1, j + 1]` (two each): the even rows' weights are their
/// sign-extended low bytes, the odd rows' `(h - even) >> 8`, and `pmaddwd` against the
/// activation pairs `[j, j, j + 1, j + 1]` gives each row's two products per input pair.
pub(super) fn folded_quads(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    let stride = 8 * x.len();
    for ((blk, acc), b) in w
        .chunks_exact(stride)
        .zip(out.chunks_exact_mut(PAIRED_QUAD_ROWS))
        .zip(bias.chunks_exact(4 * PAIRED_QUAD_ROWS))
    {
        let mut even = m128i::default();
        let mut odd = m128i::default();
        let mut words = blk.chunks_exact(16);
        let mut pairs = x.chunks_exact(2);
        for (ww, xx) in (&mut words).zip(&mut pairs) {
            let h = m128i::from([
                le_i32(ww),
                le_i32(&ww[4..]),
                le_i32(&ww[8..]),
                le_i32(&ww[12..]),
            ]);
            let e = shr_imm_i16_m128i::<8>(shl_imm_u16_m128i::<8>(h));
            let o = shr_imm_i16_m128i::<8>(sub_i16_m128i(h, e));
            let (x0, x1) = (xx[0] as i32, xx[1] as i32);
            let xv = m128i::from([x0, x0, x1, x1]);
            even = add_i32_m128i(even, mul_i16_horizontal_add_m128i(e, xv));
            odd = add_i32_m128i(odd, mul_i16_horizontal_add_m128i(o, xv));
        }
        let e: [i32; 4] = even.into();
        let o: [i32; 4] = odd.into();
        let mut s = [
            le_i32(b) + e[0] + e[2],
            le_i32(&b[4..]) + o[0] + o[2],
            le_i32(&b[8..]) + e[1] + e[3],
            le_i32(&b[12..]) + o[1] + o[3],
        ];
        // An odd last input pair.
        if let Some(xv) = pairs.remainder().first() {
            s = folded_quad(words.remainder(), core::slice::from_ref(xv), s);
        }
        acc.copy_from_slice(&s);
    }
}
