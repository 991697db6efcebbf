//! Processor in the loop: the mission computer runs on an emulated Cortex-M4F (QEMU
//! `mps2-an386`, the `mission` image of `firmware/`), the vehicles and the judge here.
//!
//! [`Pil`] is a [`Companion`] that [`crate::sim::fly`] starts for a
//! [`crate::sim::Computer::Pil`] flight: it starts QEMU with the board's
//! UART0 and UART1 connected to two local TCP sockets (`-serial tcp:127.0.0.1:PORT`, QEMU
//! the client), sends the briefing, then per control tick writes the tick's datagrams as raw
//! bytes to UART0 (MAVLink 2, nothing else) and the tick header (`now_ms`, byte count) to
//! UART1, and reads back the image's answer (bytes written, poll ticks) and its MAVLink
//! frames. **Lock-step**: the emulator runs each tick to completion before the vehicles move
//! on, so a PIL run flies exactly the ticks of a host run, as fast as QEMU allows.
//!
//! The image's counters (frames rejected) arrive at the end on QEMU's semihosting console;
//! setpoints and loiter entries are counted here from the frames it sent.

use crate::computer::{Briefing, Companion, CompanionError, ComputerStats};
use crate::signing::{SecretKey, IFLAG_SIGNED};
use crate::wire::{decode_datagram, statustext_str, Frame};
use mavlink::dialects::common::MavMessage;
use mission_computer::signing::signature_matches;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How the emulator is started.
#[derive(Clone, Debug)]
pub struct PilConfig {
    /// `qemu-system-arm`.
    pub qemu: String,
    /// The `mission` image (ELF).
    pub elf: std::path::PathBuf,
    /// `-icount shift=S` (instruction counting: S = 8 makes SysTick ticks exact instruction
    /// counts times 6.4); `None` runs without it.
    pub icount_shift: Option<u32>,
}

/// The image's end-of-run report (`MC key=value` lines), and what the bridge measured.
#[derive(Clone, Debug, Default)]
pub struct PilReport {
    /// Key/value pairs printed by the image.
    pub mcu: BTreeMap<String, String>,
    /// Most SysTick ticks of one poll (any), as answered per tick.
    pub max_poll_ticks: u32,
    /// MAVLink bytes sent to / received from UART0.
    pub bytes_to_mcu: u64,
    /// MAVLink bytes received from UART0.
    pub bytes_from_mcu: u64,
}

/// The emulated mission computer (see the module docs).
pub struct Pil {
    child: Child,
    mav: TcpStream,
    clock: TcpStream,
    tick: Vec<u8>,
    stats: ComputerStats,
    events: Vec<String>,
    report: PilReport,
    /// The run's signing key; `None`: unsigned.
    key: Option<SecretKey>,
    /// Whether the image's first frames showed it signs as the run does.
    key_checked: bool,
}

/// Why the image's first frames show it does not sign as the run does, if they do: an image
/// built without `MC_SIGNING_KEY` with `--signing-key` (every frame of the mission would be
/// refused as unsigned, and the vehicles fly their failsafe), one built with another key,
/// or a signing image on an unsigned run.
fn key_mismatch(key: Option<&SecretKey>, frames: &[Frame]) -> Option<String> {
    let signed = |f: &Frame| f.bytes.get(2).is_some_and(|b| b & IFLAG_SIGNED != 0);
    let rebuild = "rebuild it with MC_SIGNING_KEY=FILE, FILE the key of --signing-key";
    match key {
        Some(_) if !frames.iter().any(signed) => Some(format!(
            "--signing-key: the image sends unsigned frames (built without MC_SIGNING_KEY): {rebuild}"
        )),
        Some(k) if !frames.iter().all(|f| signature_matches(k, &f.bytes)) => Some(format!(
            "--signing-key: the image signs with another key: {rebuild}"
        )),
        None if frames.iter().any(signed) => Some(
            "the image signs its frames (built with MC_SIGNING_KEY): pass that key as --signing-key"
                .into(),
        ),
        _ => None,
    }
}

fn err(e: impl std::fmt::Display) -> CompanionError {
    CompanionError(e.to_string())
}

fn accept(
    l: &TcpListener,
    child: &mut Child,
    deadline: Instant,
) -> Result<TcpStream, CompanionError> {
    l.set_nonblocking(true).map_err(err)?;
    loop {
        match l.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false).map_err(err)?;
                s.set_nodelay(true).map_err(err)?;
                // A stuck image must not hang the run.
                s.set_read_timeout(Some(Duration::from_secs(20)))
                    .map_err(err)?;
                return Ok(s);
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if let Some(st) = child.try_wait().map_err(err)? {
                    return Err(err(format!("qemu exited before connecting ({st})")));
                }
                if Instant::now() > deadline {
                    return Err(err("qemu did not connect its UARTs within 20 s"));
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => return Err(err(e)),
        }
    }
}

impl Pil {
    /// Starts QEMU with the image and briefs it; `key` is the run's signing key, which the
    /// image must embed (checked on its first frames: a mismatch ends the run before the
    /// mission is flown).
    pub fn start(
        cfg: &PilConfig,
        brief: &Briefing,
        key: Option<SecretKey>,
    ) -> Result<Pil, CompanionError> {
        if !Path::new(&cfg.elf).is_file() {
            return Err(err(format!(
                "{}: no such image; build it: (cd firmware && cargo build --release --bin mission)",
                cfg.elf.display()
            )));
        }
        let l0 = TcpListener::bind("127.0.0.1:0").map_err(err)?;
        let l1 = TcpListener::bind("127.0.0.1:0").map_err(err)?;
        let p0 = l0.local_addr().map_err(err)?.port();
        let p1 = l1.local_addr().map_err(err)?.port();
        let mut cmd = Command::new(&cfg.qemu);
        cmd.args([
            "-M",
            "mps2-an386",
            "-cpu",
            "cortex-m4",
            "-nographic",
            "-monitor",
            "none",
        ])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-serial", &format!("tcp:127.0.0.1:{p0},nodelay=on")])
        .args(["-serial", &format!("tcp:127.0.0.1:{p1},nodelay=on")]);
        if let Some(s) = cfg.icount_shift {
            cmd.args(["-icount", &format!("shift={s}")]);
        }
        cmd.arg("-kernel").arg(&cfg.elf);
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
        let mut child = cmd
            .spawn()
            .map_err(|e| err(format!("starting {}: {e}", cfg.qemu)))?;
        let deadline = Instant::now() + Duration::from_secs(20);
        let mav = accept(&l0, &mut child, deadline)?;
        let mut clock = accept(&l1, &mut child, deadline)?;
        let mut rec = [0u8; Briefing::MAX_LEN];
        let n = brief.to_bytes(&mut rec);
        clock.write_all(&(n as u16).to_le_bytes()).map_err(err)?;
        clock.write_all(&rec[..n]).map_err(err)?;
        Ok(Pil {
            child,
            mav,
            clock,
            tick: Vec::new(),
            stats: ComputerStats::default(),
            events: Vec::new(),
            report: PilReport::default(),
            key,
            key_checked: false,
        })
    }

    /// What the image and the bridge measured (complete after the run).
    pub fn report(&self) -> &PilReport {
        &self.report
    }
}

impl Drop for Pil {
    fn drop(&mut self) {
        // Only the QEMU this bridge started; a clean run has already let it exit.
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

impl Companion for Pil {
    fn receive(&mut self, datagram: &[u8], frames: &[Frame], _now_us: u64) {
        self.tick.extend_from_slice(datagram);
        for f in frames {
            if let MavMessage::STATUSTEXT(t) = &f.msg {
                if let Some((s, 1)) = crate::wire::source(&f.header) {
                    if s == 1 || s == 2 {
                        self.events.push(format!("{s}: {}", statustext_str(t)));
                    }
                }
            }
        }
    }

    fn poll(&mut self, now_us: u64) -> Result<Vec<Vec<u8>>, CompanionError> {
        let now_ms = (now_us / 1000) as u32;
        let mut hdr = [0u8; 8];
        hdr[..4].copy_from_slice(&now_ms.to_le_bytes());
        hdr[4..].copy_from_slice(&(self.tick.len() as u32).to_le_bytes());
        self.mav.write_all(&self.tick).map_err(err)?;
        self.clock.write_all(&hdr).map_err(err)?;
        self.report.bytes_to_mcu += self.tick.len() as u64;
        self.tick.clear();
        let mut ack = [0u8; 8];
        self.clock.read_exact(&mut ack).map_err(err)?;
        let n_out = u32::from_le_bytes([ack[0], ack[1], ack[2], ack[3]]);
        let ticks = u32::from_le_bytes([ack[4], ack[5], ack[6], ack[7]]);
        if n_out & (1 << 31) != 0 {
            return Err(err("the image's output buffer overflowed"));
        }
        self.report.max_poll_ticks = self.report.max_poll_ticks.max(ticks);
        let mut bytes = vec![0u8; n_out as usize];
        self.mav.read_exact(&mut bytes).map_err(err)?;
        self.report.bytes_from_mcu += bytes.len() as u64;
        let dec = decode_datagram(&bytes);
        if dec.skipped_bytes != 0 || dec.rejected_frames != 0 {
            return Err(err("the image sent bytes that are not whole valid frames"));
        }
        if !self.key_checked && !dec.frames.is_empty() {
            if let Some(why) = key_mismatch(self.key.as_ref(), &dec.frames) {
                return Err(err(why));
            }
            self.key_checked = true;
        }
        let mut out = Vec::with_capacity(dec.frames.len());
        for f in dec.frames {
            match &f.msg {
                MavMessage::SET_POSITION_TARGET_LOCAL_NED(_) => self.stats.setpoints_sent += 1,
                MavMessage::STATUSTEXT(t) if statustext_str(t).ends_with("safe loiter") => {
                    self.stats.loiter_entries += 1
                }
                _ => {}
            }
            out.push(f.bytes);
        }
        Ok(out)
    }

    fn stats(&self) -> ComputerStats {
        self.stats
    }

    fn events(&self) -> Vec<String> {
        self.events.clone()
    }

    fn finish(&mut self) -> Result<(), CompanionError> {
        let mut hdr = [0xFFu8; 8];
        hdr[4..].copy_from_slice(&0u32.to_le_bytes());
        self.clock.write_all(&hdr).map_err(err)?;
        let deadline = Instant::now() + Duration::from_secs(20);
        let status = loop {
            if let Some(st) = self.child.try_wait().map_err(err)? {
                break st;
            }
            if Instant::now() > deadline {
                return Err(err("the image did not exit after the run"));
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let mut text = String::new();
        if let Some(mut o) = self.child.stdout.take() {
            o.read_to_string(&mut text).map_err(err)?;
        }
        for line in text.lines().filter_map(|l| l.strip_prefix("MC ")) {
            for kv in line.split_whitespace() {
                if let Some((k, v)) = kv.split_once('=') {
                    self.report.mcu.insert(k.to_string(), v.to_string());
                }
            }
        }
        if !status.success() {
            return Err(err(format!("the image failed ({status}): {text}")));
        }
        if let Some(r) = self.report.mcu.get("rejected").and_then(|v| v.parse().ok()) {
            self.stats.rejected = r;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signing::CrateSigning;
    use crate::wire::{decode_datagram, encode, header};

    const KEY: SecretKey = SecretKey::new([0x21; 32]);

    fn heartbeat(key: Option<SecretKey>) -> Vec<Frame> {
        let f = encode(header(1, 191, 0), &crate::wire::companion_heartbeat());
        let f = match key {
            Some(k) => CrateSigning::new(k, 1).sign(&f),
            None => f,
        };
        decode_datagram(&f).frames
    }

    #[test]
    fn an_image_that_does_not_sign_as_the_run_does_is_named() {
        let unsigned = heartbeat(None);
        let signed = heartbeat(Some(KEY));
        let other = heartbeat(Some(SecretKey::new([0x22; 32])));
        assert_eq!(key_mismatch(None, &unsigned), None);
        assert_eq!(key_mismatch(Some(&KEY), &signed), None);
        let e = key_mismatch(Some(&KEY), &unsigned).unwrap();
        assert!(
            e.contains("unsigned") && e.contains("MC_SIGNING_KEY"),
            "{e}"
        );
        let e = key_mismatch(Some(&KEY), &other).unwrap();
        assert!(e.contains("another key"), "{e}");
        let e = key_mismatch(None, &signed).unwrap();
        assert!(e.contains("--signing-key"), "{e}");
        for e in [&unsigned, &other] {
            assert!(!key_mismatch(Some(&KEY), e).unwrap().contains('\n'));
        }
    }
}
