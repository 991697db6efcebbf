//! The int8 path's fixed-point arithmetic around the kernels: observation features to
//! Q4.12 ([`quantize_input`], or packed in pairs for the paired kernels), accumulators back
//! to Q4.12 through the table tanh ([`requantize_tanh`]), and the last layer's
//! accumulators to f32 ([`dequantize`]). It holds no matrix kernel (see [`super::int8`]).

use super::bytes::le_i32;
use crate::model::format::{ACT_FRAC_BITS, ACT_ONE};

/// int8 path input: the feature in Q4.12, `trunc(x * 4096)` (toward zero, the conversion's
/// native mode) saturated to `[-4096, 4095]`. NaN reads as 0 and infinities saturate (the
/// float-to-int conversion does both); on a Cortex-M4F this is one `vcvt` with 12
/// fraction bits and one `ssat`.
#[inline(always)]
pub fn quantize_input(x: f32) -> i32 {
    ((x * ACT_ONE as f32) as i32).clamp(-ACT_ONE, ACT_ONE - 1)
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
    // Whole blocks of 8 features go through the target's form where there is one: `dsp`
    // on an ARMv7E-M FPU (`vcvt` with 12 fraction bits is exactly `trunc(x * 4096)` with
    // NaN as 0 and saturation, then `ssat`), `sse2` on x86-64.
    #[cfg(any(uavm_vfp, target_arch = "x86_64"))]
    let (features, out) = {
        #[cfg(uavm_vfp)]
        use super::dsp::quantize_blocks;
        #[cfg(all(not(uavm_vfp), target_arch = "x86_64"))]
        use super::sse2::quantize_blocks;
        let n = features.len() / 8;
        quantize_blocks(&features[..8 * n], &mut out[..4 * n]);
        (&features[8 * n..], &mut out[4 * n..])
    };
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
    // On ARMv7E-M the row pairs go through `dsp` (the same arithmetic in 33 instructions).
    #[cfg(uavm_smlad)]
    super::dsp::requantize_pairs(
        &multipliers[..4 * rows],
        &shifts[..rows],
        &acc[..rows],
        full,
        &TANH_PACKED,
    );
    #[cfg(not(uavm_smlad))]
    let pairs = acc[..rows]
        .chunks_exact(2)
        .zip(multipliers.chunks_exact(8))
        .zip(shifts.chunks_exact(2));
    #[cfg(not(uavm_smlad))]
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
    // The knot plus slope times fraction, `128 T + 64 + d f < 2^20`, is added to the whole
    // entry (one `mla`): the slope field above bit 20 lands above bit 13 after the shift and
    // the 13-bit field extraction (`ubfx`) drops it.
    let t = ((e.wrapping_add((e >> 20) * (az as u32 & 127)) >> 7) & 0x1FFF) as i32;
    (t ^ sign) - sign
}

/// The int8 path's output: `acc * scale * 2^-ACT_FRAC_BITS` in f32.
#[inline(always)]
pub fn dequantize(acc: i32, scale: f32) -> f32 {
    acc as f32 * (scale * (1.0 / (1u32 << ACT_FRAC_BITS) as f32))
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
    fn tanh_q12_is_the_interpolation_of_the_table() {
        // The interpolation written out field by field, for every saturated argument.
        for z in -TANH_ARG_MAX - 1..=TANH_ARG_MAX {
            let sign = z >> 31;
            let az = z ^ sign;
            let e = TANH_PACKED[(az >> 7) as usize];
            let t = ((e >> 20) as i32 * (az & 127) + (e & 0xF_FFFF) as i32) >> 7;
            assert_eq!(tanh_q12(z), (t ^ sign) - sign, "z {z}");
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
    fn paired_quantisation_is_the_scalar_one_for_any_float() {
        // Every length up to 40 (whole blocks and remainders), special values and any bit
        // pattern: the target's blocks give quantize_input's bits.
        let special = [
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            1.0,
            -1.0,
            0.999_9,
            -1.000_1,
            4095.5 / 4096.0,
            -4096.5 / 4096.0,
            1e30,
            -1e30,
            f32::MIN_POSITIVE,
            f32::from_bits(1),
        ];
        let mut next = crate::model::kernels::rng::xorshift(0x1234_5678_9abc_def1);
        for n in 0..=40usize {
            let feats: Vec<f32> = (0..n)
                .map(|i| {
                    let st = next();
                    if i % 3 == 0 {
                        special[(st % special.len() as u64) as usize]
                    } else {
                        f32::from_bits(st as u32)
                    }
                })
                .collect();
            let mut got = vec![u32::MAX; n.div_ceil(2)];
            quantize_input_pairs(&feats, &mut got);
            let want: Vec<u32> = feats
                .chunks(2)
                .map(|c| {
                    let hi = c.get(1).map_or(0, |&f| quantize_input(f));
                    pack_pair(quantize_input(c[0]), hi)
                })
                .collect();
            assert_eq!(got, want, "{feats:?}");
        }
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
}
