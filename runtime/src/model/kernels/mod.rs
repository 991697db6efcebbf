//! The arithmetic of inference: input quantisation, the f32 and int8 matrix-vector
//! kernels, requantisation and the two tanh implementations. (The f32 path's input and
//! every output are sanitised by [`crate::kinematics::clamp_unit`], the one clamp.)
//!
//! - [`float`]: the f32 path ([`matvec_f32`], [`dense_f32`], [`tanh_f32`], the one tanh
//!   of the workspace).
//! - [`fixed`]: the int8 path's Q4.12 arithmetic around the kernels: input quantisation,
//!   packed activation pairs, requantisation with the table tanh, dequantisation.
//! - [`int8`]: three kernels computing the same integers from the three weight layouts of
//!   [`crate::model::format::WeightLayout`]: [`matvec_i8`] (version 1, one byte load and one
//!   multiply-accumulate per weight), [`matvec_i8_paired`] (version 2, activations as
//!   packed `i16` pairs) and [`matvec_i8_folded`] (version 3, the paired words with the
//!   even row's sign folded in), each with a plain-Rust scalar form.
//! - `dsp` (ARMv7E-M only: `thumbv7em-*`, detected by `runtime/build.rs`): the paired and
//!   folded kernels' inner loops in assembly using the DSP extension (`sxtb16`, `smlad`,
//!   `smlald`); `tools/mcu-check` compares them with the host bit for bit.
//! - `sse2` (x86-64 only): the folded kernel's quads with SSE2's `pmaddwd` (through
//!   `safe_arch`, no `unsafe` here), compared with the scalar form by a property test.
//!
//! Everything here is branch-free over data values: loops run over dimensions only, and
//! selections (clamps, signs) are written so the compiler emits conditional moves or
//! saturating instructions, which `tools/mcu-check` confirms by counting instructions
//! under QEMU `-icount` for many inputs. It does not parse or validate blobs: the
//! kernels trust the shapes that [`super::Policy::from_bytes`] checked.

mod bytes;
#[cfg(uavm_smlad)]
mod dsp;
pub mod fixed;
pub mod float;
pub mod int8;
#[cfg(test)]
mod rng;
#[cfg(target_arch = "x86_64")]
mod sse2;

pub use fixed::{
    dequantize, pack_pair, quantize_input, quantize_input_pairs, requantize_tanh,
    requantize_tanh_pairs, tanh_q12, unpack_pair, TANH_ARG_MAX, TANH_PACKED, TANH_TABLE,
};
pub use float::{dense_f32, matvec_f32, tanh_f32};
pub use int8::{matvec_i8, matvec_i8_folded, matvec_i8_paired, PairedMatvec};
