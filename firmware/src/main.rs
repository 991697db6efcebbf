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

use board::systick::{elapsed, now};
use board::{stack, systick};
use core::hint::black_box;
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use panic_semihosting as _;
use runtime::action::ACTION_DIM;
use runtime::{Observation, Policy, OBS_DIM};

/// The model blob, word-aligned (see `board::Aligned`).
static MODEL: &board::Aligned<[u8]> =
    &board::Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/model.bin")));
static OBS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/obs.bin"));
static EXPECTED: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/expected.bin"));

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
    systick::start(cp.SYST);

    // Calibration: an empty interval, and 256 nops.
    let t0 = now();
    let t1 = now();
    let overhead = elapsed(t0, t1);
    let t0 = now();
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
    let t1 = now();
    let nop256 = elapsed(t0, t1);

    let painted = stack::paint();
    let t0 = now();
    let loaded = load(black_box(&MODEL.0));
    let t1 = now();
    let load_ticks = elapsed(t0, t1);
    let load_stack = painted.used();
    let policy = match loaded {
        Ok(p) => p,
        Err(e) => {
            hprintln!("MCU load_error=\"{}\"", e);
            board::exit(false)
        }
    };

    let n = OBS.len() / (4 * OBS_DIM);
    let mut mismatches = 0usize;
    let mut first_mismatch = usize::MAX;
    let (mut tmin, mut tmax, mut tsum) = (u32::MAX, 0u32, 0u64);
    let mut out_of_range = 0usize;
    let painted = stack::paint();
    for i in 0..n {
        let obs = observation(i);
        let t0 = now();
        let a = infer(black_box(&policy), black_box(&obs));
        let t1 = now();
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
    let act_stack = painted.used();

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
        MODEL.0.len(),
        policy.dims().len() - 1
    );
    hprintln!(
        "MCU test_vector_bytes={} model_addr={:#x}",
        OBS.len() + EXPECTED.len(),
        MODEL.0.as_ptr() as usize
    );
    board::exit(mismatches == 0 && out_of_range == 0)
}
