//! A split-mode process's end of the UDP link to its peer ([`PeerLink`]): its socket, the
//! faults of the direction it sends in, its streamed tlog, and the counters of what arrived
//! ([`Inbound`]); and waiting for the peer to show up ([`wait_for_peer`]). Datagrams from
//! anyone but the paired peer are counted and dropped here, before either side sees them.

use anyhow::{bail, Context, Result};
use firmware_sim::link::{Direction, FaultyPipe};
use firmware_sim::sim::Flight;
use firmware_sim::tlog::TlogFile;
use firmware_sim::wire::{decode_datagram, Decoded, Frame};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// At most this many datagrams are read per tick; the rest wait in the socket for the next.
const MAX_DATAGRAMS_PER_TICK: usize = 4096;

/// Counters of what arrived on a split-mode socket.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Inbound {
    /// Datagrams from an address other than the paired peer (ignored).
    pub foreign_datagrams: u64,
    /// Datagrams (from anyone) without a single valid frame.
    pub garbage_datagrams: u64,
    /// Bytes of the peer's datagrams that belonged to no valid frame.
    pub garbage_bytes: u64,
    /// CRC-valid frames from the peer that did not parse.
    pub rejected_frames: u64,
}

impl Inbound {
    /// Decodes `d` from `from`; `None` (counted) unless it comes from `peer`.
    pub fn take(
        &mut self,
        from: SocketAddr,
        peer: Option<SocketAddr>,
        d: &[u8],
    ) -> Option<Decoded> {
        let dec = decode_datagram(d);
        self.garbage_datagrams += u64::from(dec.frames.is_empty());
        if peer.is_some_and(|p| p != from) {
            self.foreign_datagrams += 1;
            return None;
        }
        self.garbage_bytes += dec.skipped_bytes as u64;
        self.rejected_frames += dec.rejected_frames as u64;
        Some(dec)
    }
}

/// This process's end of the split link: its socket, the faults of the direction it sends
/// in, its streamed tlog, what arrived, and when the peer was last heard.
pub struct PeerLink {
    sock: UdpSocket,
    /// The faults of the direction this process sends in, and what they did.
    pub pipe: FaultyPipe,
    tlog: Option<TlogFile>,
    tlog_path: Option<PathBuf>,
    /// What arrived.
    pub inbound: Inbound,
    /// When the peer was last heard.
    pub heard: Instant,
}

impl PeerLink {
    /// Binds `addr` (non-blocking) for `flag`; the link's faults in `dir` and the tlog come
    /// from `flight`.
    pub fn open(flag: &str, addr: SocketAddr, dir: Direction, flight: &Flight) -> Result<PeerLink> {
        let sock = UdpSocket::bind(addr).with_context(|| format!("{flag} {addr}: cannot bind"))?;
        sock.set_nonblocking(true)
            .with_context(|| format!("{flag} {addr}"))?;
        let tlog = flight
            .tlog
            .as_ref()
            .map(|p| TlogFile::create(p).with_context(|| format!("--tlog {}", p.display())))
            .transpose()?;
        Ok(PeerLink {
            sock,
            pipe: FaultyPipe::towards(dir, flight.faults, flight.seed),
            tlog,
            tlog_path: flight.tlog.clone(),
            inbound: Inbound::default(),
            heard: Instant::now(),
        })
    }

    /// Everything queued on the socket now, with its sender (non-blocking).
    pub fn drain(&self) -> Vec<(SocketAddr, Vec<u8>)> {
        let mut out = Vec::new();
        let mut buf = [0u8; 2048];
        while out.len() < MAX_DATAGRAMS_PER_TICK {
            match self.sock.recv_from(&mut buf) {
                Ok((n, from)) => out.push((from, buf[..n].to_vec())),
                // An ICMP "port unreachable" from an earlier send (the peer not up yet): the
                // error is consumed, more datagrams may be queued behind it.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
                Err(_) => break, // WouldBlock: nothing more queued
            }
        }
        out
    }

    /// The frames `peer` sent since the last call, in order (the rest counted and dropped).
    pub fn receive(&mut self, peer: SocketAddr) -> Vec<Frame> {
        let mut frames = Vec::new();
        for (from, d) in self.drain() {
            if let Some(dec) = self.inbound.take(from, Some(peer), &d) {
                self.heard = Instant::now();
                frames.extend(dec.frames);
            }
        }
        frames
    }

    /// Sends `frames` to `to`: a full socket buffer or an absent peer loses a datagram, as a
    /// radio link would.
    pub fn send(&self, to: SocketAddr, frames: &[Vec<u8>]) {
        for f in frames {
            let _ = self.sock.send_to(f, to);
        }
    }

    /// Sends one tick's `frames` to `peer` through the link's faults, logging them at `now`
    /// as they went on the wire (`log_wire`) or as they were handed over.
    pub fn transmit(&mut self, now: u64, peer: SocketAddr, frames: Vec<Vec<u8>>, log_wire: bool) {
        let wire = if log_wire {
            let wire = self.pipe.pass(frames);
            self.record(now, &wire);
            wire
        } else {
            self.record(now, &frames);
            self.pipe.pass(frames)
        };
        self.send(peer, &wire);
    }

    /// Logs `packets` at `now`.
    pub fn record<'a>(&mut self, now: u64, packets: impl IntoIterator<Item = &'a Vec<u8>>) {
        if let Some(t) = self.tlog.as_mut() {
            for p in packets {
                t.record(now, p);
            }
        }
    }

    /// Appends the tick's tlog records to the file.
    pub fn flush(&mut self) -> Result<()> {
        if let (Some(t), Some(p)) = (self.tlog.as_mut(), &self.tlog_path) {
            t.flush()
                .with_context(|| format!("writing {}", p.display()))?;
        }
        Ok(())
    }

    /// Records in the tlog so far (`None` without `--tlog`).
    pub fn tlog_records(&self) -> Option<u64> {
        self.tlog.as_ref().map(TlogFile::records)
    }
}

/// Calls `attempt` (with the number of earlier calls) every millisecond until it returns a
/// value, or gives up with `timeout` after `wait`.
pub fn wait_for_peer<T>(
    wait: Duration,
    mut attempt: impl FnMut(u64) -> Option<T>,
    timeout: impl FnOnce() -> String,
) -> Result<T> {
    let waited = Instant::now();
    for k in 0u64.. {
        if let Some(t) = attempt(k) {
            return Ok(t);
        }
        if waited.elapsed() > wait {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    bail!("{}", timeout())
}
