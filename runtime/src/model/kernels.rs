//! The arithmetic of inference: input quantisation, the f32 and int8 matrix-vector
//! kernels, requantisation and the two tanh implementations. (The f32 path's input and
//! every output are sanitised by [`crate::kinematics::clamp_unit`], the one clamp.)
//!
//! Two int8 kernels compute the same integers from the two weight layouts of
//! [`super::format::WeightLayout`]: [`matvec_i8`] (version 1, one byte load and one
//! multiply-accumulate per weight) and [`matvec_i8_paired`] (version 2, activations as
//! packed `i16` pairs). On ARMv7E-M (`thumbv7em-*`, detected by `runtime/build.rs`) the
//! paired kernel's inner loop is an `asm!` block using the DSP extension: one word load per
//! four weights, `sxtb16` to widen two of them to 16 bits and `smlad` for two
//! multiply-accumulates; everywhere else (and in every host test) it is plain Rust.
//! `tools/mcu-check` compares the two bit for bit.
//!
//! Everything here is branch-free over data values: loops run over dimensions only, and
//! selections (clamps, signs) are written so the compiler emits conditional moves or
//! saturating instructions, which `tools/mcu-check` confirms by counting instructions
//! under QEMU `-icount` for many inputs.

use super::format::{ACT_FRAC_BITS, ACT_ONE, INT8_ROW_BLOCK, PAIRED_QUAD_ROWS};

/// int8 path input: the feature in Q4.12, `trunc(x * 4096)` (toward zero, the conversion's
/// native mode) saturated to `[-4096, 4095]`. NaN reads as 0 and infinities saturate (the
/// float-to-int conversion does both); on a Cortex-M4F this is one `vcvt` with 12
/// fraction bits and one `ssat`.
#[inline(always)]
pub fn quantize_input(x: f32) -> i32 {
    ((x * ACT_ONE as f32) as i32).clamp(-ACT_ONE, ACT_ONE - 1)
}

#[inline(always)]
fn le_i32(c: &[u8]) -> i32 {
    i32::from_le_bytes([c[0], c[1], c[2], c[3]])
}

#[inline(always)]
fn le_f32(c: &[u8]) -> f32 {
    f32::from_le_bytes([c[0], c[1], c[2], c[3]])
}

/// `out = W x + b` for int8 `W` in the row-block interleaved layout of
/// [`super::format::int8_weight_index`] (`out.len()` rows of `x.len()` inputs) and int32 `b`,
/// accumulating in `i32` (no overflow: |w| <= 127, |x| <= 4096, at most 64 inputs,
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

/// Two Q4.12 activations in one word, as the paired kernel reads them: `lo` in bits 0..16,
/// `hi` in bits 16..32 (both fit an `i16`).
#[inline(always)]
pub fn pack_pair(lo: i32, hi: i32) -> u32 {
    (lo as u32 & 0xFFFF) | ((hi as u32) << 16)
}

/// The two activations of a packed pair (inverse of [`pack_pair`] on `i16` values).
#[inline(always)]
pub fn unpack_pair(x: u32) -> (i32, i32) {
    (x as i16 as i32, (x >> 16) as i16 as i32)
}

/// [`quantize_input`] for the paired kernel: `out[j]` packs features `2j` and `2j + 1`
/// (an odd last feature pairs with 0). `out.len()` is `features.len().div_ceil(2)`.
pub fn quantize_input_pairs(features: &[f32], out: &mut [u32]) {
    let pairs = features.chunks_exact(2);
    let last = pairs.remainder();
    let (full, tail) = out.split_at_mut(features.len() / 2);
    for (o, c) in full.iter_mut().zip(pairs) {
        *o = pack_pair(quantize_input(c[0]), quantize_input(c[1]));
    }
    for (o, &f) in tail.iter_mut().zip(last) {
        *o = pack_pair(quantize_input(f), 0);
    }
}

/// `out = W x + b` for int8 `W` in [`super::format::WeightLayout::PairedWords`]
/// (`out.len()` rows, `x.len()` packed input pairs, at least one) and int32 `b`: the same
/// integers as [`matvec_i8`] on the same weights (sums of exact products, no overflow; see
/// there). The accumulators start at the bias.
pub fn matvec_i8_paired(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    const Q: usize = PAIRED_QUAD_ROWS;
    let j = x.len();
    // Quads whose four rows are all real; the 1 to 3 rows after them are `tail_rows`.
    let full = out.len() / Q;
    let (wq, wt) = w.split_at(2 * Q * j * full);
    let (oq, ot) = out.split_at_mut(Q * full);
    let (bq, bt) = bias.split_at(4 * Q * full);
    for ((blk, acc), b) in wq
        .chunks_exact(2 * Q * j)
        .zip(oq.chunks_exact_mut(Q))
        .zip(bq.chunks_exact(4 * Q))
    {
        let init = [
            le_i32(&b[0..]),
            le_i32(&b[4..]),
            le_i32(&b[8..]),
            le_i32(&b[12..]),
        ];
        acc.copy_from_slice(&quad(blk, x, init));
    }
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
use dsp::quad;

/// The DSP-extension inner loop (ARMv7E-M only).
#[cfg(uavm_smlad)]
#[allow(unsafe_code)]
mod dsp {
    use core::arch::asm;

    /// One input pair of a quad: load the activation pair and the quad's two weight words
    /// (four weights each), widen each row's two weights to 16 bits with `sxtb16` (bytes 0
    /// and 2 are one row's, bytes 1 and 3 the next row's, `ror #8`) and add the two
    /// products per row with `smlad`: 11 instructions for 8 multiply-accumulates.
    macro_rules! pair_step {
        () => {
            concat!(
                "ldr {x}, [{px}], #4\n",
                "ldr {w0}, [{pw}], #4\n",
                "ldr {w1}, [{pw}], #4\n",
                "sxtb16 {t}, {w0}, ror #8\n",
                "sxtb16 {w0}, {w0}\n",
                "smlad {a0}, {w0}, {x}, {a0}\n",
                "smlad {a1}, {t}, {x}, {a1}\n",
                "sxtb16 {t}, {w1}, ror #8\n",
                "sxtb16 {w1}, {w1}\n",
                "smlad {a2}, {w1}, {x}, {a2}\n",
                "smlad {a3}, {t}, {x}, {a3}\n",
            )
        };
    }

    /// Four rows of the paired layout (as the portable `quad`): an odd first input pair on
    /// its own, then a loop over two input pairs per iteration (24 instructions for 16
    /// multiply-accumulates).
    #[inline(always)]
    pub fn quad(w: &[u8], x: &[u32], s: [i32; 4]) -> [i32; 4] {
        // The asm walks exactly x.len() activation words and 2 * x.len() weight words.
        assert!(w.len() == 8 * x.len());
        let [mut a0, mut a1, mut a2, mut a3] = s;
        let mut px = x.as_ptr();
        let mut pw = w.as_ptr();
        let pend = px.wrapping_add(x.len());
        // Safety (both blocks): they read the words [px, pend) of `x` and, from
        // w.as_ptr(), two words of `w` per word of `x` (in bounds: asserted above; the
        // first block runs for an odd length only, the loop only for a non-zero even rest,
        // so neither reads past the end) and write only registers. `w` may be unaligned:
        // the Cortex-M4 performs unaligned `ldr` from normal memory unless CCR.UNALIGN_TRP
        // is set (clear after reset), which the compiler's own code for the thumbv7em
        // targets assumes too (they do not set strict-align; `le_i32` compiles to such
        // loads). No other instruction touches memory. `smlad` may set the sticky Q flag on
        // signed overflow, which cannot happen: |acc| stays below 2^30 + 64 * 127 * 4096 <
        // 2^31.
        if x.len() % 2 == 1 {
            unsafe {
                asm!(
                    pair_step!(),
                    px = inout(reg) px,
                    pw = inout(reg) pw,
                    x = out(reg) _,
                    w0 = out(reg) _,
                    w1 = out(reg) _,
                    t = out(reg) _,
                    a0 = inout(reg) a0,
                    a1 = inout(reg) a1,
                    a2 = inout(reg) a2,
                    a3 = inout(reg) a3,
                    options(pure, readonly, nostack, preserves_flags),
                );
            }
        }
        if px != pend {
            unsafe {
                asm!(
                    "2:",
                    pair_step!(),
                    pair_step!(),
                    "cmp {px}, {pend}",
                    "bne 2b",
                    px = inout(reg) px => _,
                    pw = inout(reg) pw => _,
                    pend = in(reg) pend,
                    x = out(reg) _,
                    w0 = out(reg) _,
                    w1 = out(reg) _,
                    t = out(reg) _,
                    a0 = inout(reg) a0,
                    a1 = inout(reg) a1,
                    a2 = inout(reg) a2,
                    a3 = inout(reg) a3,
                    options(pure, readonly, nostack),
                );
            }
        }
        [a0, a1, a2, a3]
    }
}

/// `out = W x + b` in f32 for row-major little-endian `W` (`out.len()` rows of `x.len()`
/// inputs) and `b`: each row summed left to right from -0.0, then added to its bias (the
/// order of the trainer's `Mlp::forward_reference`).
pub fn matvec_f32(w: &[u8], bias: &[u8], x: &[f32], out: &mut [f32]) {
    let n = x.len();
    for ((row, o), b) in w
        .chunks_exact(4 * n)
        .zip(out.iter_mut())
        .zip(bias.chunks_exact(4))
    {
        let mut s = -0.0f32;
        for (c, &xv) in row.chunks_exact(4).zip(x) {
            s += le_f32(c) * xv;
        }
        *o = le_f32(b) + s;
    }
}

/// One dense layer of the f32 blob path: `out = W x + b` ([`matvec_f32`]), then
/// [`tanh_f32`] on every output if the layer is hidden (the output layer is linear).
///
/// This is the f32 network kernel, exposed at slice level so that the trainer's
/// deterministic policy (`trainer::nn::deploy`) runs this very function over the same
/// little-endian weight bytes the exporter writes: trainer evaluation and the runtime's f32
/// [`crate::Policy`] compute the same bits by construction, not by a tolerance.
#[inline]
pub fn dense_f32(w: &[u8], bias: &[u8], x: &[f32], out: &mut [f32], hidden: bool) {
    matvec_f32(w, bias, x, out);
    if hidden {
        out.iter_mut().for_each(|v| *v = tanh_f32(*v));
    }
}

/// Largest Q4.12 argument of the tanh table (just under 8.0).
pub const TANH_ARG_MAX: i32 = 8 * ACT_ONE - 1;

/// Requantises int8-path accumulators to Q4.12 and applies tanh, in place:
/// `z = floor(acc * m * 2^-shift)` with `shift = 32 + r`, `r` in `0..=31`, computed as
/// `((acc * m) >> 32) >> r` (one 32x32->64 multiply, one shift). The exporter adds half a
/// Q4.12 step to every hidden-layer bias, so the floor rounds to nearest.
/// [`tanh_q12`] saturates `z` to its table.
pub fn requantize_tanh(multipliers: &[u8], shifts: &[u8], acc: &mut [i32]) {
    for ((a, m), &sh) in acc.iter_mut().zip(multipliers.chunks_exact(4)).zip(shifts) {
        *a = requantize_one(*a, m, sh);
    }
}

/// [`requantize_tanh`] into packed pairs for the paired kernel: `out[j]` packs rows `2j`
/// and `2j + 1` (an odd last row pairs with 0); `out.len()` is `acc.len().div_ceil(2)`.
pub fn requantize_tanh_pairs(multipliers: &[u8], shifts: &[u8], acc: &[i32], out: &mut [u32]) {
    let rows = acc.len() / 2 * 2;
    let (full, tail) = out.split_at_mut(rows / 2);
    let pairs = acc[..rows]
        .chunks_exact(2)
        .zip(multipliers.chunks_exact(8))
        .zip(shifts.chunks_exact(2));
    for (o, ((a, m), sh)) in full.iter_mut().zip(pairs) {
        let lo = requantize_one(a[0], &m[..4], sh[0]);
        let hi = requantize_one(a[1], &m[4..], sh[1]);
        *o = pack_pair(lo, hi);
    }
    let last = acc[rows..]
        .iter()
        .zip(multipliers[4 * rows..].chunks_exact(4))
        .zip(&shifts[rows..]);
    for (o, ((&a, m), &sh)) in tail.iter_mut().zip(last) {
        *o = pack_pair(requantize_one(a, m, sh), 0);
    }
}

#[inline(always)]
fn requantize_one(acc: i32, m: &[u8], sh: u8) -> i32 {
    // shift is validated to 32..=63, so `shift & 31` is `shift - 32`.
    let r = (sh & 31) as u32;
    let z = ((acc as i64 * le_i32(m) as i64) >> 32) as i32 >> r;
    tanh_q12(z)
}

/// `round(tanh(i / 32) * 4096)` for i = 0..=256: knots of [`tanh_q12`].
pub const TANH_TABLE: [i16; 257] = [
    0, 128, 256, 383, 509, 635, 759, 882, 1003, 1123, 1240, 1355, 1468, 1578, 1686, 1791, 1893,
    1992, 2088, 2181, 2272, 2359, 2443, 2524, 2602, 2676, 2748, 2817, 2883, 2946, 3007, 3064, 3119,
    3172, 3222, 3270, 3315, 3358, 3399, 3438, 3475, 3510, 3543, 3574, 3604, 3632, 3659, 3684, 3707,
    3730, 3751, 3771, 3790, 3808, 3825, 3841, 3856, 3870, 3883, 3896, 3908, 3919, 3929, 3939, 3949,
    3957, 3966, 3973, 3981, 3988, 3994, 4000, 4006, 4011, 4016, 4021, 4026, 4030, 4034, 4038, 4041,
    4044, 4048, 4050, 4053, 4056, 4058, 4061, 4063, 4065, 4067, 4068, 4070, 4072, 4073, 4074, 4076,
    4077, 4078, 4079, 4080, 4081, 4082, 4083, 4084, 4084, 4085, 4086, 4086, 4087, 4088, 4088, 4089,
    4089, 4089, 4090, 4090, 4091, 4091, 4091, 4091, 4092, 4092, 4092, 4092, 4093, 4093, 4093, 4093,
    4093, 4094, 4094, 4094, 4094, 4094, 4094, 4094, 4094, 4095, 4095, 4095, 4095, 4095, 4095, 4095,
    4095, 4095, 4095, 4095, 4095, 4095, 4095, 4095, 4095, 4095, 4095, 4096, 4096, 4096, 4096, 4096,
    4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096,
    4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096,
    4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096,
    4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096,
    4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096,
    4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096,
];

/// [`TANH_TABLE`] packed for [`tanh_q12`]: entry `i` holds `128 * T[i] + 64` in bits 0..20
/// and `T[i + 1] - T[i]` (0..=128) from bit 20.
pub const TANH_PACKED: [u32; 256] = {
    let mut p = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let lo = TANH_TABLE[i] as u32;
        let d = (TANH_TABLE[i + 1] - TANH_TABLE[i]) as u32;
        p[i] = (d << 20) | (lo * 128 + 64);
        i += 1;
    }
    p
};

/// tanh in Q4.12: the argument saturates to 16 bits, then linear interpolation between
/// the knots of [`TANH_TABLE`] (step 1/32) on the magnitude, rounded to nearest; error
/// against tanh at most 2 Q4.12 steps (4.9e-4). The magnitude of a negative argument is
/// taken as its ones' complement (`-z - 1`), so `tanh_q12(-z) = -tanh_q12(z - 1)`: odd up
/// to one input step, without a data-dependent branch or an overflow at `i16::MIN`.
#[inline(always)]
pub fn tanh_q12(z: i32) -> i32 {
    let z = z.clamp(-TANH_ARG_MAX - 1, TANH_ARG_MAX); // ssat #16
    let sign = z >> 31; // 0 or -1
    let az = z ^ sign; // |z| for z >= 0, -z - 1 for z < 0; 0..=TANH_ARG_MAX
    let e = TANH_PACKED[((az >> 7) & 255) as usize];
    let t = ((e >> 20) as i32 * (az & 127) + (e & 0xF_FFFF) as i32) >> 7;
    (t ^ sign) - sign
}

/// The int8 path's output: `acc * scale * 2^-ACT_FRAC_BITS` in f32.
#[inline(always)]
pub fn dequantize(acc: i32, scale: f32) -> f32 {
    acc as f32 * (scale * (1.0 / (1u32 << ACT_FRAC_BITS) as f32))
}

/// tanh in f32 without branches: the input is clamped to `[-7.9053, 7.9053]` (where tanh
/// rounds to ±1 in f32) and a [13/6] odd/even rational minimax approximation is evaluated
/// (the coefficients of Eigen's `generic_fast_tanh_float`, each the nearest f32 to Eigen's
/// decimal value); max error against `tanhf` is a few ulp (see the tests).
///
/// The one tanh of the workspace: the runtime's f32 path and every trainer kernel
/// (`trainer::nn::batch::tanh`, its vectorised slice form and the training forward and
/// backward passes) call this function, so a network computes the same activations in
/// training, in evaluation and on the target. `#[inline]` and free of branches and calls so
/// that the trainer's loops over it vectorise. NaN stays NaN (both selections are false).
#[inline]
#[allow(clippy::excessive_precision)] // Eigen's coefficients, verbatim.
pub fn tanh_f32(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    let x = if x > CLAMP { CLAMP } else { x };
    let x = if x < -CLAMP { -CLAMP } else { x };
    let x2 = x * x;
    let mut p = x2 * -2.760_768_5e-16 + 2.000_187_9e-13;
    p = x2 * p + -8.604_671_5e-11;
    p = x2 * p + 5.122_297e-8;
    p = x2 * p + 1.485_722_4e-5;
    p = x2 * p + 6.372_619_3e-4;
    p = x2 * p + 4.893_524_6e-3;
    p *= x;
    // 1.185_347_1e-4 is the f32 nearest Eigen's 1.18534705686654e-4 (one ulp above the
    // 1.185_347e-4 this function used to carry).
    let mut q = x2 * 1.198_258_4e-6 + 1.185_347_1e-4;
    q = x2 * q + 2.268_434_6e-3;
    q = x2 * q + 4.893_525e-3;
    p / q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_table_matches_tanh() {
        for (i, &t) in TANH_TABLE.iter().enumerate() {
            let want = (libm::tanh(i as f64 / 32.0) * 4096.0).round() as i16;
            assert_eq!(t, want, "knot {i}");
        }
    }

    #[test]
    fn tanh_q12_is_within_two_steps_and_nearly_odd() {
        for z in -TANH_ARG_MAX - 1..=TANH_ARG_MAX {
            let got = tanh_q12(z);
            let want = libm::tanh(z as f64 / 4096.0) * 4096.0;
            assert!((got as f64 - want).abs() <= 2.0, "z {z}: {got} vs {want}");
            if z > -TANH_ARG_MAX {
                assert_eq!(tanh_q12(-z), -tanh_q12(z - 1), "z {z}");
            }
        }
        assert_eq!(tanh_q12(0), 0);
        assert_eq!(tanh_q12(TANH_ARG_MAX), 4096);
        assert_eq!(tanh_q12(i32::MAX), 4096);
        assert_eq!(tanh_q12(i32::MIN), -4096);
        // Knots are exact.
        assert_eq!(tanh_q12(32 * 128), TANH_TABLE[32] as i32);
    }

    #[test]
    fn tanh_f32_matches_libm() {
        let mut worst = 0.0f32;
        let mut x = -12.0f32;
        while x < 12.0 {
            let d = (tanh_f32(x) - libm::tanhf(x)).abs();
            worst = worst.max(d);
            x += 0.000_37;
        }
        assert!(worst < 2e-6, "worst {worst}");
        assert_eq!(tanh_f32(0.0), 0.0);
        assert!(tanh_f32(f32::INFINITY) <= 1.0 && tanh_f32(f32::NEG_INFINITY) >= -1.0);
    }

    #[test]
    fn dense_f32_golden() {
        // 2 inputs -> 2 outputs: [1, 2] . [0.5, -1] + 0.25 = -1.25; [-1, 0] . x - 0 = -0.5.
        let w: Vec<u8> = [1.0f32, 2.0, -1.0, 0.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let b: Vec<u8> = [0.25f32, -0.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mut out = [0.0f32; 2];
        dense_f32(&w, &b, &[0.5, -1.0], &mut out, false);
        assert_eq!(out, [-1.25, -0.5]);
        dense_f32(&w, &b, &[0.5, -1.0], &mut out, true);
        assert_eq!(out, [tanh_f32(-1.25), tanh_f32(-0.5)]);
    }

    #[test]
    fn input_quantisation_sanitises() {
        assert_eq!(quantize_input(f32::NAN), 0);
        assert_eq!(quantize_input(f32::INFINITY), 4095);
        assert_eq!(quantize_input(f32::NEG_INFINITY), -4096);
        assert_eq!(quantize_input(1.0), 4095);
        assert_eq!(quantize_input(-1.0), -4096);
        assert_eq!(quantize_input(-0.5), -2048);
        assert_eq!(quantize_input(0.3), 1228); // 1228.8, toward zero
        assert_eq!(quantize_input(-0.3), -1228);
        assert_eq!(quantize_input(7.0), 4095);
    }

    #[test]
    fn requantisation_golden() {
        // m = 2^30, shift 32: z = floor(acc / 4); shift 33: floor(acc / 8).
        let m = (1i32 << 30).to_le_bytes();
        let mut acc = [7, -6, 4 * 4096, 8 * 4096 + 7, -8 * 4096 - 4];
        let mut ms = [0u8; 20];
        for c in ms.chunks_exact_mut(4) {
            c.copy_from_slice(&m);
        }
        requantize_tanh(&ms, &[32, 32, 32, 33, 33], &mut acc);
        // floor(1.75) = 1, floor(-1.5) = -2, tanh(1.0) * 4096 = 3119.3, floor(-4096.5) = -4097
        assert_eq!(acc[0], tanh_q12(1));
        assert_eq!(acc[1], tanh_q12(-2));
        assert_eq!(acc[2], 3119);
        assert_eq!(acc[3], 3119);
        assert_eq!(acc[4], tanh_q12(-4097));
    }

    use crate::model::format::{
        int8_weight_index, int8_weight_row, int8_weights_len, paired_word_is_padding, WeightLayout,
    };

    #[test]
    fn weight_layouts_round_trip() {
        for layout in [WeightLayout::RowBlocks, WeightLayout::PairedWords] {
            for (n, m) in [(50, 64), (64, 7), (3, 2), (5, 9), (1, 1), (63, 33), (2, 6)] {
                let len = int8_weights_len(layout, n, m);
                let mut seen = [false; 66 * 66];
                for r in 0..m {
                    for c in 0..n {
                        let i = int8_weight_index(layout, r, c, n, m);
                        assert!(i < len && !seen[i], "{layout:?} {n}x{m} ({r}, {c})");
                        seen[i] = true;
                        assert_eq!(int8_weight_row(layout, i, n, m), r);
                    }
                }
                // Every byte not holding a weight is padding, and only those.
                for (i, &s) in seen[..len].iter().enumerate() {
                    let pad =
                        layout == WeightLayout::PairedWords && paired_word_is_padding(i, n, m);
                    assert_eq!(pad, !s, "{layout:?} {n}x{m} byte {i}");
                }
            }
        }
        assert_eq!(
            int8_weights_len(WeightLayout::PairedWords, 63, 33),
            4 * 17 * 32
        );
        assert_eq!(int8_weights_len(WeightLayout::RowBlocks, 63, 33), 63 * 33);
    }

    #[test]
    fn paired_layout_golden_offsets() {
        // 6 rows x 3 inputs: one quad (rows 0-3), then the pair of rows 4-5; two input
        // pairs, the second half padding. Quad words alternate row pair 0 / row pair 1.
        let idx = |r, c| int8_weight_index(WeightLayout::PairedWords, r, c, 3, 6);
        assert_eq!([idx(0, 0), idx(1, 0), idx(0, 1), idx(1, 1)], [0, 1, 2, 3]);
        assert_eq!([idx(2, 0), idx(3, 0), idx(2, 1), idx(3, 1)], [4, 5, 6, 7]);
        assert_eq!([idx(0, 2), idx(1, 2), idx(2, 2), idx(3, 2)], [8, 9, 12, 13]);
        assert_eq!(
            [idx(4, 0), idx(5, 1), idx(4, 2), idx(5, 2)],
            [16, 19, 20, 21]
        );
        assert!(paired_word_is_padding(10, 3, 6) && paired_word_is_padding(23, 3, 6));
        assert_eq!(int8_weights_len(WeightLayout::PairedWords, 3, 6), 24);
    }

    /// Weights of an `m x n` layer laid out in `layout` from a row-major matrix.
    fn lay_out(layout: WeightLayout, rows: &[i8], n: usize, m: usize) -> Vec<u8> {
        let mut w = vec![0u8; int8_weights_len(layout, n, m)];
        crate::model::format::lay_out_int8_weights(layout, rows, n, m, &mut w);
        w
    }

    #[test]
    fn paired_kernel_golden() {
        // 3 rows x 3 inputs (odd both ways: one quad with a padding row, a padded input).
        let rows: [i8; 9] = [1, 2, 3, -4, 5, -6, 127, -127, 7];
        let w = lay_out(WeightLayout::PairedWords, &rows, 3, 3);
        assert_eq!(w.len(), 16);
        let bias: Vec<u8> = [10i32, -20, 30]
            .iter()
            .flat_map(|b| b.to_le_bytes())
            .collect();
        let mut x = [0u32; 2];
        quantize_input_pairs(&[0.5, -0.25, 1.0], &mut x);
        assert_eq!(x, [pack_pair(2048, -1024), pack_pair(4095, 0)]);
        let mut out = [0i32; 3];
        matvec_i8_paired(&w, &bias, &x, &mut out);
        // By hand: 10 + 2048 - 2048 + 3 * 4095 = 12295; -20 - 8192 - 5120 - 6 * 4095 = -37902;
        // 30 + 127 * 2048 + 127 * 1024 + 7 * 4095 = 418839.
        assert_eq!(out, [12_295, -37_902, 418_839]);
    }

    #[test]
    fn paired_requantisation_packs_rows_in_pairs() {
        let m = (1i32 << 30).to_le_bytes();
        let ms: Vec<u8> = (0..3).flat_map(|_| m).collect();
        let acc = [7, -6, 4 * 4096];
        let mut out = [u32::MAX; 2];
        requantize_tanh_pairs(&ms, &[32, 32, 32], &acc, &mut out);
        let mut v1 = acc;
        requantize_tanh(&ms, &[32, 32, 32], &mut v1);
        assert_eq!(out, [pack_pair(v1[0], v1[1]), pack_pair(v1[2], 0)]);
        assert_eq!(unpack_pair(out[0]), (tanh_q12(1), tanh_q12(-2)));
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config::with_cases(400))]
        /// Both layouts give the same integers as the plain row-major sum, for any shape
        /// up to 64 x 64 and any weights and activations in range.
        #[test]
        fn both_int8_kernels_equal_the_row_major_sum(
            n in 1usize..=64,
            m in 1usize..=64,
            seed in proptest::prelude::any::<u64>(),
        ) {
            let mut st = seed | 1;
            let mut next = move || {
                st ^= st << 13;
                st ^= st >> 7;
                st ^= st << 17;
                st
            };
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
