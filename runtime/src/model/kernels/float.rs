//! The f32 path: the row-major matrix-vector product in the trainer's summation order,
//! the dense layer the trainer's deterministic policy runs too, and the one tanh. It does
//! not quantise anything (see [`super::fixed`]).

use super::bytes::le_f32;

/// `out = W x + b` in f32 for row-major little-endian `W` (`out.len()` rows of `x.len()`
/// inputs) and `b`: each row summed left to right from -0.0, then added to its bias (the
/// order of the trainer's `Mlp::forward_reference`). On x86-64 blocks of 8 rows run in
/// `super::sse2` (each row in its own SIMD lane, in the same order: the same bits), the
/// rest in [`matvec_f32_scalar`].
pub fn matvec_f32(w: &[u8], bias: &[u8], x: &[f32], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    let (w, bias, out) = {
        let rows = super::sse2::matvec_f32_rows8(w, bias, x, out);
        let n = x.len();
        (&w[4 * n * rows..], &bias[4 * rows..], &mut out[rows..])
    };
    matvec_f32_scalar(w, bias, x, out);
}

/// [`matvec_f32`] one row at a time (the reference the SIMD form is tested against).
pub fn matvec_f32_scalar(w: &[u8], bias: &[u8], x: &[f32], out: &mut [f32]) {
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

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config::with_cases(300))]
        /// The target's form (8-row SIMD blocks on x86-64) gives the scalar form's bits,
        /// infinities and signed zeros included, for any shape; a NaN is a NaN (Rust leaves
        /// a NaN's sign and payload unspecified, and the compiler may order a NaN-producing
        /// operation's operands either way).
        #[test]
        fn matvec_f32_is_the_scalar_sum_bit_for_bit(
            n in 1usize..=158,
            m in 1usize..=64,
            seed in proptest::prelude::any::<u64>(),
        ) {
            let mut next = crate::model::kernels::rng::xorshift(seed);
            let special = [f32::NAN, f32::INFINITY, -0.0, 0.0, f32::MIN_POSITIVE / 3.0, 1e30];
            let mut val = move || {
                let r = next();
                if r % 97 == 0 { special[(r >> 8) as usize % special.len()] }
                else { ((r >> 11) % 20_001) as f32 / 10_000.0 - 1.0 }
            };
            let w: Vec<u8> = (0..n * m).flat_map(|_| val().to_le_bytes()).collect();
            let b: Vec<u8> = (0..m).flat_map(|_| val().to_le_bytes()).collect();
            let x: Vec<f32> = (0..n).map(|_| val()).collect();
            let (mut got, mut want) = (vec![0.0f32; m], vec![0.0f32; m]);
            matvec_f32(&w, &b, &x, &mut got);
            matvec_f32_scalar(&w, &b, &x, &mut want);
            let bits = |v: &[f32]| {
                v.iter()
                    .map(|f| if f.is_nan() { u32::MAX } else { f.to_bits() })
                    .collect::<Vec<_>>()
            };
            proptest::prop_assert_eq!(bits(&got), bits(&want));
        }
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
}
