//! The DSP-extension inner loops of the paired and folded int8 kernels (ARMv7E-M only:
//! `cfg(uavm_smlad)`, set by `runtime/build.rs` for `thumbv7em-*`). They compute exactly
//! what the scalar forms in [`super::int8`] compute; `tools/mcu-check` compares them with
//! the host bit for bit under QEMU. Nothing else in the crate is `unsafe`.
#![allow(unsafe_code)]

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

/// What `uavm_folded_quads` reads from its one argument (`r0`), in this order.
#[repr(C)]
struct FoldedQuads {
    /// The quads' weights, 4-byte aligned.
    w: *const u8,
    /// The activation pairs (a `u32` array: aligned).
    x: *const u32,
    /// The quads' biases (any alignment).
    bias: *const u8,
    /// The quads' outputs, 4 per quad.
    out: *mut i32,
    /// Quads, at least 1.
    quads: usize,
    /// Input pairs, at least 1.
    pairs: usize,
}

/// Steps (of two input pairs) unrolled in one pass of the quad loop.
const BLOCK_STEPS: usize = 16;
/// Bytes of one step (14 instructions of 4 bytes): the entry arithmetic multiplies by
/// `(1 << 6) - (1 << 3)`.
const STEP_BYTES: usize = 56;
const _: () = assert!(STEP_BYTES == (1 << 6) - (1 << 3) && BLOCK_STEPS == 16);

// The full quads of a folded layer, as an AAPCS function (it needs 14 registers, more
// than inline `asm!` may name on this target). Registers in the steps: r0-r3 the four
// weight words of two input pairs (`ldm`), r4 r5 the two activation pairs (`ldrd`), r6
// and r9 the even rows' sums (`sxtb16` then `smlad`), r7:r8 and r10:r11 the 64-bit
// `S(even) + 256 S(odd)` of each row pair (`smlald` on the raw word), r12 the activation
// pointer, lr the weight pointer. Per quad: the accumulators start at the even rows'
// biases; an odd first input pair is one half step; then the steps (one per two input
// pairs) in passes of 16 unrolled ones, the first pass entered part-way so that exactly
// the layer's steps run (the entry address depends on the shape only, computed once per
// call), each pass ending with a compare of the activation pointer against its end; after
// them each odd row is `(T - S(even)) >> 8` plus its bias. 14 instructions per 16
// multiply-accumulates, 3 more per pass.
core::arch::global_asm!(
    ".section .text.uavm_folded_quads,\"ax\",%progbits",
    ".p2align 2",
    ".global uavm_folded_quads",
    ".hidden uavm_folded_quads",
    ".type uavm_folded_quads,%function",
    ".thumb_func",
    "uavm_folded_quads:",
    "push {{r4-r11, lr}}",
    "sub sp, sp, #28",
    // r0 = w, r1 = x, r2 = bias, r3 = out, r4 = quads, r5 = pairs
    "ldm r0, {{r0-r5}}",
    "str r1, [sp, #0]",
    "str r2, [sp, #4]",
    "str r3, [sp, #8]",
    "str r4, [sp, #12]",
    "add r6, r1, r5, lsl #2",
    "str r6, [sp, #24]",
    "and r6, r5, #1",
    "str r6, [sp, #16]",
    // Full steps; none: straight past the passes.
    "lsrs r5, r5, #1",
    "adr.w r7, 9f",
    "beq 5f",
    // Else into the first pass, (16 - steps % 16) % 16 steps from its start.
    "adr.w r7, 3f",
    "and r8, r5, #15",
    "rsb r8, r8, #16",
    "and r8, r8, #15",
    "lsl r9, r8, #6",
    "sub r9, r9, r8, lsl #3",
    "add r7, r7, r9",
    "5:",
    "orr r7, r7, #1",
    "str r7, [sp, #20]",
    "mov lr, r0",
    // One quad.
    "1:",
    "ldr r12, [sp, #0]",
    "ldr r0, [sp, #4]",
    "ldr r6, [r0]",
    "ldr r9, [r0, #8]",
    "mov r7, r6",
    "asr r8, r6, #31",
    "mov r10, r9",
    "asr r11, r9, #31",
    "ldr r0, [sp, #16]",
    "cbz r0, 2f",
    "ldr r4, [r12], #4",
    "ldrd r0, r1, [lr], #8",
    "smlald r7, r8, r0, r4",
    "sxtb16 r0, r0",
    "smlad r6, r0, r4, r6",
    "smlald r10, r11, r1, r4",
    "sxtb16 r1, r1",
    "smlad r9, r1, r4, r9",
    "2:",
    "ldr pc, [sp, #20]",
    // Every instruction of a step has a 32-bit encoding only (`ldrd`, `ldmia.w`, `smlald`,
    // `sxtb16`, `smlad`), so a step is exactly STEP_BYTES long and the entry arithmetic
    // above lands on a step's first instruction; a wrong size would show as wrong actions
    // in tools/mcu-check (even and odd pair counts, several pass lengths).
    "3:",
    ".rept {steps}",
    "ldrd r4, r5, [r12], #8",
    "ldmia.w lr!, {{r0-r3}}",
    "smlald r7, r8, r0, r4",
    "sxtb16 r0, r0",
    "smlad r6, r0, r4, r6",
    "smlald r10, r11, r1, r4",
    "sxtb16 r1, r1",
    "smlad r9, r1, r4, r9",
    "smlald r7, r8, r2, r5",
    "sxtb16 r2, r2",
    "smlad r6, r2, r5, r6",
    "smlald r10, r11, r3, r5",
    "sxtb16 r3, r3",
    "smlad r9, r3, r5, r9",
    ".endr",
    // r0 is free after a step: the end of this quad's activations.
    "ldr r0, [sp, #24]",
    "cmp r12, r0",
    "bne 3b",
    "9:",
    // Odd rows: (T - S(even)) >> 8, the low word of the 64-bit shift, plus the bias.
    "subs r1, r7, r6",
    "sbc r4, r8, r6, asr #31",
    "lsr r1, r1, #8",
    "orr r1, r1, r4, lsl #24",
    "subs r3, r10, r9",
    "sbc r4, r11, r9, asr #31",
    "lsr r3, r3, #8",
    "orr r3, r3, r4, lsl #24",
    "ldr r4, [sp, #4]",
    "ldr r5, [r4, #4]",
    "add r1, r1, r5",
    "ldr r5, [r4, #12]",
    "add r3, r3, r5",
    "add r4, r4, #16",
    "str r4, [sp, #4]",
    "mov r0, r6",
    "mov r2, r9",
    "ldr r4, [sp, #8]",
    "stmia r4!, {{r0-r3}}",
    "str r4, [sp, #8]",
    "ldr r4, [sp, #12]",
    "subs r4, r4, #1",
    "str r4, [sp, #12]",
    "bne 1b",
    "add sp, sp, #28",
    "pop {{r4-r11, pc}}",
    ".size uavm_folded_quads, . - uavm_folded_quads",
    steps = const BLOCK_STEPS,
);

extern "C" {
    fn uavm_folded_quads(args: *const FoldedQuads);
}

/// The full quads of a folded layer (see `uavm_folded_quads` above).
pub fn folded_quads(w: &[u8], bias: &[u8], x: &[u32], out: &mut [i32]) {
    let quads = out.len() / 4;
    if quads == 0 {
        return;
    }
    // What the assembly relies on; the loader guarantees all of it for a loaded
    // policy (dimensions, field sizes, 4-byte aligned weights), so these never fire.
    assert!(!x.is_empty());
    assert!(w.len() == 8 * x.len() * quads && bias.len() == 16 * quads);
    assert!(w.as_ptr() as usize % 4 == 0);
    let args = FoldedQuads {
        w: w.as_ptr(),
        x: x.as_ptr(),
        bias: bias.as_ptr(),
        out: out.as_mut_ptr(),
        quads,
        pairs: x.len(),
    };
    // Safety: the function reads `8 * pairs * quads` bytes from `w` (asserted length,
    // 4-byte aligned as `ldm` and `ldrd` need), `pairs` words from `x` per quad
    // (aligned `u32`s), 16 bytes of `bias` per quad (plain `ldr`, which the Cortex-M4
    // performs unaligned: CCR.UNALIGN_TRP is clear after reset and the compiler's own
    // code for this target relies on it too), writes `4 * quads` words of `out` (its
    // length), uses 64 bytes of stack, and restores r4-r11 and sp per the AAPCS. Its
    // sums cannot overflow (|acc| < 2^30 + 79 * 2 * 127 * 4096 < 2^31), so `smlad`
    // never sets the sticky Q flag.
    unsafe { uavm_folded_quads(&args) }
}

// Observation features to packed Q4.12 pairs, 8 per iteration (r0 features, r1 pairs out,
// r2 blocks of 8, at least 1): `vldmia` 8 floats, `vcvt.s32.f32 #12` each (fixed-point
// conversion: truncation toward zero, NaN to 0, saturation, exactly the scalar
// `quantize_input` before its clamp), `vmov` two at a time to core registers, `ssat #13`
// (the clamp to [-4096, 4095]), `pkhbt` into pairs, `stmia` 4 words: 28 instructions.
// Hard-float targets only (`cfg(uavm_vfp)`: the FPU).
#[cfg(uavm_vfp)]
core::arch::global_asm!(
    ".section .text.uavm_quantize_blocks,\"ax\",%progbits",
    ".fpu fpv4-sp-d16",
    ".p2align 2",
    ".global uavm_quantize_blocks",
    ".hidden uavm_quantize_blocks",
    ".type uavm_quantize_blocks,%function",
    ".thumb_func",
    "uavm_quantize_blocks:",
    "push {{r4-r10}}",
    "1:",
    "vldmia r0!, {{s0-s7}}",
    "vcvt.s32.f32 s0, s0, #12",
    "vcvt.s32.f32 s1, s1, #12",
    "vcvt.s32.f32 s2, s2, #12",
    "vcvt.s32.f32 s3, s3, #12",
    "vcvt.s32.f32 s4, s4, #12",
    "vcvt.s32.f32 s5, s5, #12",
    "vcvt.s32.f32 s6, s6, #12",
    "vcvt.s32.f32 s7, s7, #12",
    "vmov r3, r4, s0, s1",
    "vmov r5, r6, s2, s3",
    "vmov r7, r8, s4, s5",
    "vmov r9, r10, s6, s7",
    "ssat r3, #13, r3",
    "ssat r4, #13, r4",
    "ssat r5, #13, r5",
    "ssat r6, #13, r6",
    "ssat r7, #13, r7",
    "ssat r8, #13, r8",
    "ssat r9, #13, r9",
    "ssat r10, #13, r10",
    "pkhbt r3, r3, r4, lsl #16",
    "pkhbt r4, r5, r6, lsl #16",
    "pkhbt r5, r7, r8, lsl #16",
    "pkhbt r6, r9, r10, lsl #16",
    "stmia r1!, {{r3-r6}}",
    "subs r2, r2, #1",
    "bne 1b",
    "pop {{r4-r10}}",
    "bx lr",
    ".size uavm_quantize_blocks, . - uavm_quantize_blocks",
);

// Requantisation and the table tanh of whole row pairs into packed pairs (the argument
// block: accumulators, multipliers, shifts, pairs out, row pairs (at least 1), the
// `TANH_PACKED` table). Per row: `smmul` (`(acc * m) >> 32`), `asr` by `shift & 31`, then
// `tanh_q12` as the scalar form writes it (`ssat #16`, the ones'-complement magnitude, the
// table entry, `mla` and `ubfx #7, #13`, the sign back); per pair one `ldrd` of the
// accumulators, one `ldrh` of both shifts, `pkhbt`, `str`: 33 instructions per pair.
core::arch::global_asm!(
    ".section .text.uavm_requantize_pairs,\"ax\",%progbits",
    ".p2align 2",
    ".global uavm_requantize_pairs",
    ".hidden uavm_requantize_pairs",
    ".type uavm_requantize_pairs,%function",
    ".thumb_func",
    "uavm_requantize_pairs:",
    "push {{r4-r11, lr}}",
    // r0 acc, r1 multipliers, r2 shifts, r3 out, r4 pairs, r5 table
    "ldm r0, {{r0-r5}}",
    "1:",
    "ldrd r6, r7, [r0], #8",
    "ldr r8, [r1], #4",
    "smmul r6, r6, r8",
    "ldr r8, [r1], #4",
    "smmul r7, r7, r8",
    "ldrh r8, [r2], #2",
    "and r9, r8, #31",
    "asr r6, r6, r9",
    "ubfx r9, r8, #8, #5",
    "asr r7, r7, r9",
    "ssat r6, #16, r6",
    "eor r9, r6, r6, asr #31",
    "ubfx r10, r9, #7, #8",
    "and r9, r9, #127",
    "ldr r10, [r5, r10, lsl #2]",
    "lsr r11, r10, #20",
    "mla r10, r11, r9, r10",
    "ubfx r10, r10, #7, #13",
    "eor r10, r10, r6, asr #31",
    "sub r6, r10, r6, asr #31",
    "ssat r7, #16, r7",
    "eor r9, r7, r7, asr #31",
    "ubfx r10, r9, #7, #8",
    "and r9, r9, #127",
    "ldr r10, [r5, r10, lsl #2]",
    "lsr r11, r10, #20",
    "mla r10, r11, r9, r10",
    "ubfx r10, r10, #7, #13",
    "eor r10, r10, r7, asr #31",
    "sub r7, r10, r7, asr #31",
    "pkhbt r6, r6, r7, lsl #16",
    "str r6, [r3], #4",
    "subs r4, r4, #1",
    "bne 1b",
    "pop {{r4-r11, pc}}",
    ".size uavm_requantize_pairs, . - uavm_requantize_pairs",
);

/// What `uavm_requantize_pairs` reads from its one argument, in this order.
#[repr(C)]
struct RequantizePairs {
    acc: *const i32,
    multipliers: *const u8,
    shifts: *const u8,
    out: *mut u32,
    pairs: usize,
    table: *const u32,
}

extern "C" {
    #[cfg(uavm_vfp)]
    fn uavm_quantize_blocks(features: *const f32, out: *mut u32, blocks: usize);
    fn uavm_requantize_pairs(args: *const RequantizePairs);
}

/// `super::fixed::quantize_input_pairs` for whole blocks of 8 features (`features.len()` a
/// multiple of 8, `out.len()` half of it).
#[cfg(uavm_vfp)]
pub fn quantize_blocks(features: &[f32], out: &mut [u32]) {
    let blocks = features.len() / 8;
    assert!(features.len() == 8 * blocks && out.len() == 4 * blocks);
    if blocks > 0 {
        // Safety: reads `8 * blocks` floats of `features` (`vldmia`, word-aligned as `f32`
        // is), writes `4 * blocks` words of `out` (`stmia`, aligned `u32`s), both lengths
        // asserted; touches only s0-s7 and r0-r10 (r4-r10 saved and restored) and no stack
        // beyond its own push, per the AAPCS (s0-s15 are caller-saved).
        unsafe { uavm_quantize_blocks(features.as_ptr(), out.as_mut_ptr(), blocks) }
    }
}

/// The row pairs of `super::fixed::requantize_tanh_pairs` (`acc.len()` even, 2 per word
/// of `out`, 4 multiplier bytes and 1 shift byte per row), through `table` (its
/// `TANH_PACKED`).
pub fn requantize_pairs(
    multipliers: &[u8],
    shifts: &[u8],
    acc: &[i32],
    out: &mut [u32],
    table: &[u32; 256],
) {
    let pairs = acc.len() / 2;
    assert!(acc.len() == 2 * pairs && out.len() == pairs);
    assert!(multipliers.len() == 8 * pairs && shifts.len() == 2 * pairs);
    if pairs > 0 {
        let args = RequantizePairs {
            acc: acc.as_ptr(),
            multipliers: multipliers.as_ptr(),
            shifts: shifts.as_ptr(),
            out: out.as_mut_ptr(),
            pairs,
            table: table.as_ptr(),
        };
        // Safety: reads `2 * pairs` accumulators (`ldrd`, aligned `i32`s), `8 * pairs`
        // multiplier bytes (`ldr`) and `2 * pairs` shift bytes (`ldrh`), both any alignment
        // (the Cortex-M4 performs unaligned `ldr`/`ldrh`, see `folded_quads`), and table
        // entries at `(|z| >> 7) & 255` (256 of them), writes `pairs` words of `out`; all
        // lengths asserted. Saves and restores r4-r11 per the AAPCS.
        unsafe { uavm_requantize_pairs(&args) }
    }
}
