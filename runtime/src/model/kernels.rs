//! The arithmetic of inference: input sanitising and quantisation, the f32 and int8
//! matrix-vector kernels, requantisation and the two tanh implementations.
//!
//! Everything here is branch-free over data values: loops run over dimensions only, and
//! selections (clamps, signs) are written so the compiler emits conditional moves or
//! saturating instructions, which `tools/mcu-check` confirms by counting instructions
//! under QEMU `-icount` for many inputs.

use super::format::{ACT_FRAC_BITS, ACT_ONE, INT8_ROW_BLOCK};

/// Clamps to `[-1, 1]`; NaN reads as 0.
#[inline(always)]
pub fn clamp_unit(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x };
    let x = if x > 1.0 { 1.0 } else { x };
    if x < -1.0 {
        -1.0
    } else {
        x
    }
}

/// f32 path input: NaN reads as 0, everything else is clamped to `[-1, 1]`.
#[inline(always)]
pub fn sanitize_input(x: f32) -> f32 {
    clamp_unit(x)
}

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

/// `out = W x + b` in f32, summed in the same order as the trainer's
/// `Mlp::forward_reference` (products left to right from -0.0, then added to the bias).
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

/// Largest Q4.12 argument of the tanh table (just under 8.0).
pub const TANH_ARG_MAX: i32 = 8 * ACT_ONE - 1;

/// Requantises int8-path accumulators to Q4.12 and applies tanh, in place:
/// `z = floor(acc * m * 2^-shift)` with `shift = 32 + r`, `r` in `0..=31`, computed as
/// `((acc * m) >> 32) >> r` (one 32x32->64 multiply, one shift). The exporter adds half a
/// Q4.12 step to every hidden-layer bias, so the floor rounds to nearest.
/// [`tanh_q12`] saturates `z` to its table.
pub fn requantize_tanh(multipliers: &[u8], shifts: &[u8], acc: &mut [i32]) {
    for ((a, m), &sh) in acc.iter_mut().zip(multipliers.chunks_exact(4)).zip(shifts) {
        // shift is validated to 32..=63, so `shift & 31` is `shift - 32`.
        let r = (sh & 31) as u32;
        let z = ((*a as i64 * le_i32(m) as i64) >> 32) as i32 >> r;
        *a = tanh_q12(z);
    }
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
/// (the coefficients of Eigen's `generic_fast_tanh_float`); max error against `tanhf` is a
/// few ulp (see the tests).
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    let x = if x > CLAMP { CLAMP } else { x };
    let x = if x < -CLAMP { -CLAMP } else { x };
    let x2 = x * x;
    let mut p = -2.760_768_5e-16f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 + -8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    p *= x;
    let mut q = 1.198_258_4e-6f32;
    q = q * x2 + 1.185_347e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525e-3;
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
        assert_eq!(clamp_unit(f32::NAN), 0.0);
        assert_eq!(clamp_unit(-3.0), -1.0);
        assert_eq!(clamp_unit(0.25), 0.25);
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

    #[test]
    fn weight_layout_round_trips() {
        use crate::model::format::{int8_weight_index, int8_weight_row};
        for (n, m) in [(50, 64), (64, 7), (3, 2), (5, 9)] {
            let mut seen = [false; 64 * 64];
            for r in 0..m {
                for c in 0..n {
                    let i = int8_weight_index(r, c, n, m);
                    assert!(i < n * m && !seen[i]);
                    seen[i] = true;
                    assert_eq!(int8_weight_row(i, n, m), r);
                }
            }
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
        let mut w = [0u8; 18];
        for (r, row) in rows.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                w[crate::model::format::int8_weight_index(r, c, 2, 9)] = v as u8;
            }
        }
        // Column 0 of the block, then column 1, then the tail row.
        assert_eq!(
            w.map(|b| b as i8),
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
