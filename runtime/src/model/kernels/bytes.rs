//! Little-endian reads of a blob's byte fields: the kernels read weights, biases and
//! scales where they lie (borrowed, in flash on the MCU), never copying them out first.

/// The `i32` in the first four bytes of `c`.
#[inline(always)]
pub(super) fn le_i32(c: &[u8]) -> i32 {
    i32::from_le_bytes([c[0], c[1], c[2], c[3]])
}

/// The `f32` in the first four bytes of `c`.
#[inline(always)]
pub(super) fn le_f32(c: &[u8]) -> f32 {
    f32::from_le_bytes([c[0], c[1], c[2], c[3]])
}
