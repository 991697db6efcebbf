//! Mission-computer image for QEMU `mps2-an386` (Cortex-M4F): the `mission-computer` crate
//! flying the embedded model blob, MAVLink 2 over the board's UART0.
//!
//! Wiring (CMSDK APB UARTs, polled, no interrupts):
//!
//! - **UART0 (0x4000_4000): MAVLink 2**, both ways, exactly the bytes a companion computer
//!   exchanges with its autopilots: telemetry, heartbeats, STATUSTEXT and COMMAND_ACK in;
//!   heartbeats, STATUSTEXT, setpoints (PX4 profile) and commands out. The profile is
//!   chosen at build time by name: `MC_AUTOPILOT=px4` (default) or `ardupilot`.
//! - **UART1 (0x4000_5000): the lock-step clock line** of the PIL bridge (`firmware-sim pil`),
//!   not MAVLink. First the briefing record (`u16` length + `Briefing::to_bytes`), then per
//!   control tick an 8-byte header `now_ms: u32, n: u32` (little-endian): the simulated time
//!   (the vehicles' `time_boot_ms`) and the number of MAVLink bytes of this tick on UART0.
//!   The image reads exactly `n` bytes from UART0 into the computer at `now_ms`, polls it,
//!   writes the frames to UART0 and answers on UART1 with `n_out: u32, poll_ticks: u32`
//!   (bytes it wrote, SysTick ticks of the poll). `now_ms = u32::MAX` ends the run: the image
//!   prints its measurements on the semihosting console and exits.
//!
//! The clock is the bridge's: the image never reads a clock to decide anything; SysTick only
//! measures (under `-icount shift=S`, instructions = ticks * 40 / 2^S, as in the check image).
#![no_std]
#![no_main]
#![deny(unsafe_op_in_unsafe_fn)]

use board::stack::{self, Painted};
use board::systick::{self, elapsed, now};
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use mission_computer::{Autopilot, Briefing, Config, MissionComputer, PolicyBrain};
use panic_semihosting as _;

/// The model blob, word-aligned (see `board::Aligned`).
static MODEL: &board::Aligned<[u8]> =
    &board::Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/mission_model.bin")));
/// The MAVLink 2 signing key embedded at build time (`MC_SIGNING_KEY=FILE`, see build.rs):
/// 32 bytes, or empty for an unsigned image. No real-time clock: the signing clock adopts
/// the newest valid timestamp heard (mission_computer::signing).
static SIGNING_KEY: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/signing_key.bin"));

/// One CMSDK APB UART.
struct Uart(usize);

impl Uart {
    const DATA: usize = 0x00;
    const STATE: usize = 0x04;
    const CTRL: usize = 0x08;
    const BAUDDIV: usize = 0x10;
    const TX_FULL: u32 = 1 << 0;
    const RX_FULL: u32 = 1 << 1;

    fn reg(&self, off: usize) -> *mut u32 {
        (self.0 + off) as *mut u32
    }

    fn read_reg(&self, off: usize) -> u32 {
        // Safety: `self.0` is the base of a CMSDK APB UART of mps2-an386 (0x4000_4000 or
        // 0x4000_5000) and `off` one of its word registers; MMIO reads have no other effect.
        unsafe { core::ptr::read_volatile(self.reg(off)) }
    }

    fn write_reg(&self, off: usize, v: u32) {
        // Safety: as in read_reg; writes to DATA, CTRL and BAUDDIV are the UART's interface.
        unsafe { core::ptr::write_volatile(self.reg(off), v) }
    }

    /// TX and RX enabled; 25 MHz / 217 = 115200 baud (QEMU needs a divider >= 16).
    fn enable(&self) {
        self.write_reg(Self::BAUDDIV, 217);
        self.write_reg(Self::CTRL, 0b11);
    }

    fn read(&self) -> u8 {
        while self.read_reg(Self::STATE) & Self::RX_FULL == 0 {}
        self.read_reg(Self::DATA) as u8
    }

    fn write(&self, b: u8) {
        while self.read_reg(Self::STATE) & Self::TX_FULL != 0 {}
        self.write_reg(Self::DATA, u32::from(b));
    }

    fn read_u32(&self) -> u32 {
        u32::from_le_bytes([self.read(), self.read(), self.read(), self.read()])
    }

    fn write_u32(&self, v: u32) {
        for b in v.to_le_bytes() {
            self.write(b);
        }
    }
}

/// Measurements for the final report.
#[derive(Default)]
struct Meter {
    ticks: u32,
    decisions: u64,
    max_decision_ticks: u32,
    max_idle_poll_ticks: u32,
    max_receive_ticks: u32,
    bytes_in: u64,
    bytes_out: u64,
}

#[inline(never)]
fn fly(mavlink: &Uart, clock: &Uart, painted: Painted) -> ! {
    let mut len = [0u8; 2];
    len[0] = clock.read();
    len[1] = clock.read();
    let n = usize::from(u16::from_le_bytes(len)).min(Briefing::MAX_LEN);
    let mut rec = [0u8; Briefing::MAX_LEN];
    for b in rec.iter_mut().take(n) {
        *b = clock.read();
    }
    let brief = match Briefing::from_bytes(&rec[..n]) {
        Ok(b) => b,
        Err(e) => {
            hprintln!("MC briefing_error=\"{}\"", e);
            board::exit(false)
        }
    };
    let brain = match PolicyBrain::from_bytes(&MODEL.0) {
        Ok(b) => b,
        Err(e) => {
            hprintln!("MC load_error=\"{}\"", e);
            board::exit(false)
        }
    };
    // In static RAM, not on the stack: the computer is the image's one long-lived object
    // (the briefing, the mission state, the parser's 280-byte buffer).
    let mc = cortex_m::singleton!(: MissionComputer<PolicyBrain<'static>> =
        MissionComputer::new(config(), brief, brain))
    .unwrap();
    let mut m = Meter::default();
    let mut out = heapless::Vec::<u8, 512>::new();
    loop {
        let now_ms = clock.read_u32();
        let n = clock.read_u32();
        if now_ms == u32::MAX {
            break;
        }
        let now_us = u64::from(now_ms) * 1000;
        let mut rx_ticks = 0u32;
        for _ in 0..n {
            let b = mavlink.read();
            let t0 = now();
            mc.receive(&[b], now_us);
            rx_ticks += elapsed(t0, now());
        }
        m.bytes_in += u64::from(n);
        m.max_receive_ticks = m.max_receive_ticks.max(rx_ticks);
        let before = mc.stats().decisions;
        out.clear();
        let mut overflow = false;
        let t0 = now();
        mc.poll(now_us, |f| overflow |= out.extend_from_slice(f).is_err());
        let t = elapsed(t0, now());
        if mc.stats().decisions > before {
            m.decisions += 1;
            m.max_decision_ticks = m.max_decision_ticks.max(t);
        } else {
            m.max_idle_poll_ticks = m.max_idle_poll_ticks.max(t);
        }
        for &b in out.iter() {
            mavlink.write(b);
        }
        m.bytes_out += out.len() as u64;
        m.ticks += 1;
        clock.write_u32(out.len() as u32 | if overflow { 1 << 31 } else { 0 });
        clock.write_u32(t);
    }
    let s = mc.stats();
    hprintln!(
        "MC ticks={} decisions={} max_decision_ticks={} max_idle_poll_ticks={} max_receive_ticks={}",
        m.ticks,
        m.decisions,
        m.max_decision_ticks,
        m.max_idle_poll_ticks,
        m.max_receive_ticks
    );
    hprintln!(
        "MC bytes_in={} bytes_out={} setpoints_sent={} rejected={} frames={} skipped_bytes={} stack_bytes={} model_bytes={}",
        m.bytes_in,
        m.bytes_out,
        s.setpoints_sent,
        s.rejected,
        s.parser.frames,
        s.parser.skipped_bytes,
        painted.used(),
        MODEL.0.len()
    );
    board::exit(true)
}

#[entry]
fn main() -> ! {
    let cp = cortex_m::Peripherals::take().unwrap();
    systick::start(cp.SYST);
    let mavlink = Uart(0x4000_4000);
    let clock = Uart(0x4000_5000);
    mavlink.enable();
    clock.enable();
    let painted = stack::paint();
    fly(&mavlink, &clock, painted)
}

/// The computer's configuration: signed if a key was embedded.
fn config() -> Config {
    let signing = <[u8; 32]>::try_from(SIGNING_KEY)
        .ok()
        .map(|k| mission_computer::SigningConfig {
            key: mission_computer::SecretKey::new(k),
            link_id: mission_computer::protocol::COMPANION_LINK_ID,
            unix_start_us: None,
        });
    Config {
        signing,
        profile: mission_computer::Profile::both(AUTOPILOT),
        // `MC_AIRFRAME` at build time (build.rs); a name no airframe has is the default.
        airframe: runtime::Airframe::from_name(env!("MC_AIRFRAME")).unwrap_or_default(),
        ..Config::default()
    }
}

/// The autopilot of both vehicles, chosen at build time by name (`MC_AUTOPILOT`, see
/// build.rs; empty for the default) and looked up in mission-computer's registry by the
/// compiler: a name no profile has fails the build.
const AUTOPILOT: Autopilot = {
    let name = env!("MC_AUTOPILOT");
    if name.is_empty() {
        Autopilot::DEFAULT
    } else {
        match Autopilot::from_name(name) {
            Some(a) => a,
            None => panic!("MC_AUTOPILOT is not the name of a mission_computer::Autopilot"),
        }
    }
};
