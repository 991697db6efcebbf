//! A seeded xorshift64 generator for the kernels' tests (weights, activations and floats
//! drawn reproducibly without a dependency). Test builds only; nothing here is random at
//! run time.

/// The xorshift64 sequence from `seed` (an even seed is made odd: 0 would stay 0).
pub(super) fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut st = seed | 1;
    move || {
        st ^= st << 13;
        st ^= st >> 7;
        st ^= st << 17;
        st
    }
}
