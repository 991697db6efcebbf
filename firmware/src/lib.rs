//! `board`: what both Cortex-M4F images of this crate need from the bare machine and would
//! otherwise each write again: the stack high-water mark by painting ([`stack`]) and the
//! SysTick interval arithmetic ([`systick`]), the end of an emulated run ([`exit`]), and
//! word-aligned embedded bytes for the model blob ([`Aligned`]).
//!
//! It does not own peripherals, set up clocks or talk to a console: the images do.
#![no_std]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod stack;
pub mod systick;

/// Bytes placed on a 4-byte boundary: `static M: &Aligned<[u8]> =
/// &Aligned(*include_bytes!(..));` embeds a model blob where a version-3 blob must lie on
/// this target (its kernel reads the weights with `ldm`; `runtime::Policy::from_bytes`
/// refuses a misaligned one), where `include_bytes!` alone promises no alignment.
#[repr(C, align(4))]
pub struct Aligned<B: ?Sized>(pub B);

/// Ends the run through semihosting (QEMU exits with status 0 or 1); never returns.
pub fn exit(success: bool) -> ! {
    use cortex_m_semihosting::debug;
    debug::exit(if success {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    // Semihosting exit does not return under QEMU; without a debugger, stay here.
    #[allow(clippy::empty_loop)]
    loop {}
}
