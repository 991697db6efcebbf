//! Cortex-M4F check image: loads the embedded model blob with `runtime::Policy::from_bytes`,
//! runs every recorded observation through it and compares the actions bit for bit with the
//! host's. Measures, and prints on the semihosting console:
//!
//! - SysTick ticks per inference (core clock). Under `qemu-system-arm -icount shift=S` every
//!   instruction advances virtual time by exactly 2^S ns and SysTick counts the 25 MHz core
//!   clock (40 ns), so instructions = ticks * 40 / 2^S; the image also calibrates this with
//!   a straight run of 256 `nop`s and reports the empty-interval overhead, which the host
//!   subtracts (tools/mcu-check);
//! - the stack high-water mark of inference: the stack below the current frame is painted
//!   before the inferences and scanned after them;
//! - the load time of the blob (CRC and validation), the same way.
//!
//! Exits through semihosting: status 0 when every action matched, 1 otherwise.
#![no_std]
#![no_main]
#![deny(unsafe_op_in_unsafe_fn)]

use core::hint::black_box;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use panic_semihosting as _;
use runtime::action::ACTION_DIM;
use runtime::{Observation, Policy, OBS_DIM};

static MODEL: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/model.bin"));
static OBS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/obs.bin"));
static EXPECTED: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/expected.bin"));

const PAINT: u32 = 0x5AA5_C33C;
/// Bytes just below the painting frame left unpainted (room for the painting code itself).
const PAINT_GAP: usize = 128;

extern "C" {
    /// End of .bss/.uninit (start of the unused RAM the stack grows into), from link.x.
    static __sheap: u32;
}

fn stack_floor() -> usize {
    // Only the address of the linker symbol is taken (safe since Rust 1.82); it is never read.
    core::ptr::addr_of!(__sheap) as usize
}

/// Paints the stack from its floor up to `PAINT_GAP` bytes below the current SP and
/// returns `(sp, painted top)`.
#[inline(always)]
fn paint_stack() -> (usize, usize) {
    let sp = cortex_m::register::msp::read() as usize;
    let top = (sp - PAINT_GAP) & !3;
    let mut p = (stack_floor() + 3) & !3;
    while p < top {
        // Safety: [floor, top) is unused RAM below the live stack (top is below the
        // current SP minus a margin that covers this loop, which runs in registers).
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    (sp, top)
}

/// The lowest address below `top` that no longer holds the paint (the deepest stack use).
#[inline(always)]
fn deepest_use(top: usize) -> usize {
    let mut p = (stack_floor() + 3) & !3;
    while p < top {
        // Safety: the same region that paint_stack wrote; reading it is always defined.
        if unsafe { core::ptr::read_volatile(p as *const u32) } != PAINT {
            return p;
        }
        p += 4;
    }
    top
}

/// Loading and inference behind a call boundary, so that their stack frames lie below the
/// SP at which the stack was painted (with LTO they would otherwise be inlined into main's
/// frame and escape the measurement).
#[inline(never)]
fn load(bytes: &'static [u8]) -> Result<Policy<'static>, runtime::LoadError> {
    Policy::from_bytes(bytes)
}

#[inline(never)]
fn infer(policy: &Policy<'_>, obs: &Observation) -> runtime::Action {
    policy.act(obs)
}

fn le_f32(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

fn observation(i: usize) -> Observation {
    let mut o = [0.0f32; OBS_DIM];
    let rec = &OBS[i * 4 * OBS_DIM..(i + 1) * 4 * OBS_DIM];
    for (x, c) in o.iter_mut().zip(rec.chunks_exact(4)) {
        *x = le_f32(c);
    }
    Observation(o)
}

/// Ticks elapsed between two readings of the down-counting 24-bit SysTick.
fn elapsed(t0: u32, t1: u32) -> u32 {
    t0.wrapping_sub(t1) & 0x00FF_FFFF
}

macro_rules! nop16 {
    () => {
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
        cortex_m::asm::nop();
    };
}

#[entry]
fn main() -> ! {
    let cp = cortex_m::Peripherals::take().unwrap();
    let mut syst = cp.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();

    // Calibration: an empty interval, and 256 nops.
    let t0 = SYST::get_current();
    let t1 = SYST::get_current();
    let overhead = elapsed(t0, t1);
    let t0 = SYST::get_current();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    nop16!();
    let t1 = SYST::get_current();
    let nop256 = elapsed(t0, t1);

    let (sp, top) = paint_stack();
    let t0 = SYST::get_current();
    let loaded = load(black_box(MODEL));
    let t1 = SYST::get_current();
    let load_ticks = elapsed(t0, t1);
    let load_stack = sp - deepest_use(top);
    let policy = match loaded {
        Ok(p) => p,
        Err(e) => {
            hprintln!("MCU load_error=\"{}\"", e);
            debug::exit(debug::EXIT_FAILURE);
            #[allow(clippy::empty_loop)]
            loop {}
        }
    };

    let n = OBS.len() / (4 * OBS_DIM);
    let mut mismatches = 0usize;
    let mut first_mismatch = usize::MAX;
    let (mut tmin, mut tmax, mut tsum) = (u32::MAX, 0u32, 0u64);
    let mut out_of_range = 0usize;
    let (sp, top) = paint_stack();
    for i in 0..n {
        let obs = observation(i);
        let t0 = SYST::get_current();
        let a = infer(black_box(&policy), black_box(&obs));
        let t1 = SYST::get_current();
        let t = elapsed(t0, t1);
        tmin = tmin.min(t);
        tmax = tmax.max(t);
        tsum += t as u64;
        let want = &EXPECTED[i * 4 * ACTION_DIM..(i + 1) * 4 * ACTION_DIM];
        for (k, &v) in a.0.iter().enumerate() {
            if !(v.is_finite() && (-1.0..=1.0).contains(&v)) {
                out_of_range += 1;
            }
            if v.to_bits() != le_f32(&want[4 * k..]).to_bits() {
                mismatches += 1;
                first_mismatch = first_mismatch.min(i);
            }
        }
    }
    let act_stack = sp - deepest_use(top);

    hprintln!(
        "MCU observations={} mismatches={} first_mismatch={} out_of_range={}",
        n,
        mismatches,
        if first_mismatch == usize::MAX {
            -1
        } else {
            first_mismatch as isize
        },
        out_of_range
    );
    hprintln!(
        "MCU ticks_min={} ticks_max={} ticks_mean={} overhead_ticks={} nop256_ticks={}",
        tmin,
        tmax,
        tsum / n.max(1) as u64,
        overhead,
        nop256
    );
    hprintln!(
        "MCU load_ticks={} load_stack_bytes={} act_stack_bytes={} macs={} model_bytes={} layers={}",
        load_ticks,
        load_stack,
        act_stack,
        policy.macs(),
        MODEL.len(),
        policy.dims().len() - 1
    );
    hprintln!(
        "MCU test_vector_bytes={} model_addr={:#x}",
        OBS.len() + EXPECTED.len(),
        MODEL.as_ptr() as usize
    );
    debug::exit(if mismatches == 0 && out_of_range == 0 {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    #[allow(clippy::empty_loop)]
    loop {}
}
