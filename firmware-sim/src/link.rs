//! Transports between the vehicles and the mission computer, and the faults real links have.
//!
//! A link carries datagrams (byte strings, normally one MAVLink frame each) in lock-step: the
//! sender hands over everything it sends in one control tick and gets back what arrived at the
//! other end. [`Faults`] are applied at the sender from a seeded stream, so a run is
//! reproducible whatever the transport:
//!
//! - loss: a datagram is dropped;
//! - duplication: it is delivered twice;
//! - reordering: it is held back and delivered at the start of the next tick, after the
//!   datagrams sent after it;
//! - corruption: one random bit of it is flipped;
//! - garbage: random bytes are put in front of it (garbage between frames).
//!
//! The faults are the mission link's as the mission sees it: they hit the mission's frames
//! (heartbeats, positions, events, setpoints, commands, answers). The reports a vehicle
//! streams for a ground station ([`crate::wire::is_report`]: SYS_STATUS, ATTITUDE,
//! GLOBAL_POSITION_INT, ...) are carried clean at the end of their tick, outside the fault
//! stream and its counts, so a seed injects the same faults on the same mission frames with
//! or without them.
//!
//! [`MemoryLink`] delivers in memory (fast tests, every fault). [`UdpLink`] sends through two
//! `mavlink` crate UDP connections over 127.0.0.1; since the receiver waits for exactly the
//! number of datagrams sent, it supports loss only (a corrupted frame would never be counted
//! as received) and errors out if the loopback itself loses a datagram. [`Transport`] names
//! the two (`--transport`) and opens one for a run.

use mavlink::dialects::common::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavConnection, UdpConfig, UdpMode};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

/// How long the UDP link waits for datagrams it knows were sent.
pub const UDP_TIMEOUT: Duration = Duration::from_secs(2);

/// Probabilities of each fault per datagram, each in `[0, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// Dropped.
    pub loss: f64,
    /// Delivered twice.
    pub duplicate: f64,
    /// Delivered after the next datagram.
    pub reorder: f64,
    /// One bit flipped.
    pub corrupt: f64,
    /// Random bytes put in front.
    pub garbage: f64,
}

impl Faults {
    /// Only loss.
    pub fn loss(p: f64) -> Faults {
        Faults {
            loss: p,
            ..Faults::default()
        }
    }

    /// Whether any fault other than loss is set (those need the in-memory link).
    pub fn beyond_loss(&self) -> bool {
        self.duplicate > 0.0 || self.reorder > 0.0 || self.corrupt > 0.0 || self.garbage > 0.0
    }

    /// Checks every probability is in `[0, 1]`.
    pub fn validate(&self) -> Result<(), LinkError> {
        for (name, p) in [
            ("loss", self.loss),
            ("duplicate", self.duplicate),
            ("reorder", self.reorder),
            ("corrupt", self.corrupt),
            ("garbage", self.garbage),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(LinkError::BadProbability(name, p));
            }
        }
        Ok(())
    }
}

/// Counts of injected faults, one direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultStats {
    /// Datagrams offered by the sender.
    pub offered: u64,
    /// Dropped.
    pub dropped: u64,
    /// Duplicated.
    pub duplicated: u64,
    /// Reordered.
    pub reordered: u64,
    /// Corrupted.
    pub corrupted: u64,
    /// Prefixed with garbage.
    pub garbaged: u64,
}

/// Link errors.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// A fault probability outside `[0, 1]`.
    #[error("fault probability `{0}` = {1} is outside [0, 1]")]
    BadProbability(&'static str, f64),
    /// A socket error.
    #[error("UDP: {0}")]
    Io(#[from] std::io::Error),
    /// A datagram sent over loopback did not arrive in time.
    #[error("UDP: expected {expected} datagrams, received {received} before the timeout")]
    Missing {
        /// Sent.
        expected: usize,
        /// Received.
        received: usize,
    },
    /// The mavlink crate refused to send.
    #[error("UDP send: {0}")]
    Send(String),
    /// A ground-station address that names no one ground station.
    #[error("--gcs {spec}: {why}")]
    GcsAddress {
        /// What was given (cut to a line).
        spec: String,
        /// What is wrong with it.
        why: &'static str,
    },
}

/// Why `addr` is not the address of one peer to send to, if it is not: port 0 (a datagram
/// to it goes nowhere), a multicast or broadcast address (every host on the segment would
/// get the vehicles' telemetry and could answer), or the unspecified address. A directed
/// broadcast (x.y.z.255 on a /24) cannot be told from a host without the netmask.
pub fn not_one_peer(addr: std::net::SocketAddr) -> Option<&'static str> {
    use std::net::IpAddr;
    let ip = addr.ip();
    if addr.port() == 0 {
        Some("port 0 is no peer's port (datagrams to it go nowhere)")
    } else if ip.is_multicast() {
        Some("a multicast address: give the one peer's unicast address")
    } else if matches!(ip, IpAddr::V4(v4) if v4.is_broadcast()) {
        Some("a broadcast address: give the one peer's unicast address")
    } else if ip.is_unspecified() {
        Some("the unspecified address: give the peer's own address")
    } else {
        None
    }
}

/// Seeded fault injection for one direction.
#[derive(Clone, Debug)]
pub struct FaultyPipe {
    faults: Faults,
    rng: ChaCha8Rng,
    held: Vec<Vec<u8>>,
    /// What was injected so far.
    pub stats: FaultStats,
}

impl FaultyPipe {
    /// A pipe with these faults, seeded.
    pub fn new(faults: Faults, seed: u64) -> FaultyPipe {
        FaultyPipe {
            faults,
            rng: ChaCha8Rng::seed_from_u64(seed),
            held: Vec::new(),
            stats: FaultStats::default(),
        }
    }

    /// The pipe of a run's link in `dir`, seeded from the run's `seed`: each direction has
    /// its own stream, the same whatever carries the datagrams (memory, UDP, split mode), so
    /// a seed injects the same faults on every transport.
    pub fn towards(dir: Direction, faults: Faults, seed: u64) -> FaultyPipe {
        let stream = match dir {
            Direction::Down => 0x11,
            Direction::Up => 0x12,
        };
        FaultyPipe::new(faults, seed.wrapping_mul(2).wrapping_add(stream))
    }

    /// Applies the faults to one tick's datagrams; returns what goes on the wire, in order.
    pub fn pass(&mut self, datagrams: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        // Datagrams held back last tick go first: they were overtaken by the rest of it.
        let mut out = std::mem::take(&mut self.held);
        let (reports, datagrams): (Vec<_>, Vec<_>) = datagrams
            .into_iter()
            .partition(|d| crate::wire::is_report(d));
        for mut d in datagrams {
            self.stats.offered += 1;
            let f = self.faults;
            if f.loss > 0.0 && self.rng.gen_bool(f.loss) {
                self.stats.dropped += 1;
                continue;
            }
            if f.corrupt > 0.0 && self.rng.gen_bool(f.corrupt) && !d.is_empty() {
                let bit = self.rng.gen_range(0..d.len() * 8);
                d[bit / 8] ^= 1 << (bit % 8);
                self.stats.corrupted += 1;
            }
            if f.garbage > 0.0 && self.rng.gen_bool(f.garbage) {
                let n = self.rng.gen_range(1..=24);
                let mut g: Vec<u8> = (0..n).map(|_| self.rng.gen()).collect();
                g.extend_from_slice(&d);
                d = g;
                self.stats.garbaged += 1;
            }
            let dup = f.duplicate > 0.0 && self.rng.gen_bool(f.duplicate);
            if f.reorder > 0.0 && self.rng.gen_bool(f.reorder) {
                self.stats.reordered += 1;
                self.held.push(d);
                continue;
            }
            if dup {
                self.stats.duplicated += 1;
                out.push(d.clone());
            }
            out.push(d);
        }
        out.extend(reports);
        out
    }
}

/// Which way a batch of datagrams travels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Telemetry, vehicles to mission computer.
    Down,
    /// Setpoints, mission computer to vehicles.
    Up,
}

/// A lock-step transport: hand over a tick's datagrams, get what arrived.
pub trait Link {
    /// Sends `datagrams` in `dir` (faults applied) and returns what the other end received.
    fn carry(&mut self, dir: Direction, datagrams: Vec<Vec<u8>>)
        -> Result<Vec<Vec<u8>>, LinkError>;
    /// Injected fault counts, (down, up).
    fn fault_stats(&self) -> (FaultStats, FaultStats);
    /// A name for reports.
    fn name(&self) -> &'static str;
}

/// What carries a run's datagrams (`--transport`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// UDP over 127.0.0.1 through the `mavlink` crate (two sockets in this process).
    Udp,
    /// In memory (fastest; supports every fault).
    Memory,
}

impl Transport {
    /// Opens this transport with `faults`, seeded by the run's `seed`.
    pub fn open(self, faults: Faults, seed: u64) -> Result<Box<dyn Link>, LinkError> {
        Ok(match self {
            Transport::Udp => Box::new(UdpLink::new(faults, seed)?),
            Transport::Memory => Box::new(MemoryLink::new(faults, seed)?),
        })
    }
}

/// In-memory link with every fault.
#[derive(Clone, Debug)]
pub struct MemoryLink {
    down: FaultyPipe,
    up: FaultyPipe,
}

impl MemoryLink {
    /// A link with the same faults both ways, seeded (the two directions get different streams).
    pub fn new(faults: Faults, seed: u64) -> Result<MemoryLink, LinkError> {
        faults.validate()?;
        Ok(MemoryLink {
            down: FaultyPipe::towards(Direction::Down, faults, seed),
            up: FaultyPipe::towards(Direction::Up, faults, seed),
        })
    }
}

impl Link for MemoryLink {
    fn carry(
        &mut self,
        dir: Direction,
        datagrams: Vec<Vec<u8>>,
    ) -> Result<Vec<Vec<u8>>, LinkError> {
        Ok(match dir {
            Direction::Down => self.down.pass(datagrams),
            Direction::Up => self.up.pass(datagrams),
        })
    }

    fn fault_stats(&self) -> (FaultStats, FaultStats) {
        (self.down.stats, self.up.stats)
    }

    fn name(&self) -> &'static str {
        "memory"
    }
}

/// A raw frame for `send_raw` from its bytes (a frame built by [`crate::wire::encode`]).
pub fn raw_frame(bytes: &[u8]) -> Option<MAVLinkMessageRaw> {
    let mut raw = MAVLinkV2MessageRaw::new();
    let buf = raw.as_mut_slice();
    if bytes.len() > buf.len() || bytes.first() != Some(&mavlink::MAV_STX_V2) {
        return None;
    }
    buf[..bytes.len()].copy_from_slice(bytes);
    if raw.raw_bytes().len() != bytes.len() {
        return None;
    }
    Some(MAVLinkMessageRaw::V2(raw))
}

/// A `mavlink` crate UDP connection speaking the common dialect.
pub type UdpConn = mavlink::Connection<MavMessage>;

/// Sends each datagram (one frame) through `conn` with `send_raw`.
pub fn send_frames(conn: &UdpConn, datagrams: &[Vec<u8>]) -> Result<(), LinkError> {
    for d in datagrams {
        let raw = raw_frame(d).ok_or_else(|| LinkError::Send("not one MAVLink 2 frame".into()))?;
        conn.send_raw(&raw)
            .map_err(|e| LinkError::Send(e.to_string()))?;
    }
    Ok(())
}

/// At most this many ground-station datagrams are read per tick; the rest wait.
pub const GCS_MAX_DATAGRAMS_PER_TICK: usize = 256;

/// The ground-station mirror of `run --gcs udpout:HOST:PORT`: a plain non-blocking UDP
/// socket connected to the ground station (so the kernel delivers only its datagrams),
/// bound to loopback when the ground station is on loopback. The shell mirrors every logged
/// frame to it and reads the ground station's requests back from it.
pub struct GcsLink {
    sock: UdpSocket,
    /// The ground station's address.
    pub addr: std::net::SocketAddr,
}

impl GcsLink {
    /// Opens `udpout:HOST:PORT`.
    pub fn open(spec: &str) -> Result<GcsLink, LinkError> {
        use std::net::ToSocketAddrs;
        let bad = |why| LinkError::GcsAddress {
            spec: world::terminal::shorten(spec, 200).into_owned(),
            why,
        };
        let hostport = spec
            .strip_prefix("udpout:")
            .ok_or_else(|| bad("expects udpout:HOST:PORT"))?;
        let addr = hostport
            .to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .ok_or_else(|| bad("expects udpout:HOST:PORT, HOST an address or a resolvable name"))?;
        if let Some(why) = not_one_peer(addr) {
            return Err(bad(why));
        }
        let local = match (addr.is_ipv4(), addr.ip().is_loopback()) {
            (true, true) => "127.0.0.1:0",
            (true, false) => "0.0.0.0:0",
            (false, true) => "[::1]:0",
            (false, false) => "[::]:0",
        };
        let sock = UdpSocket::bind(local)?;
        sock.connect(addr)?;
        sock.set_nonblocking(true)?;
        Ok(GcsLink { sock, addr })
    }

    /// Sends each datagram; a ground station that is not listening loses them (and must not
    /// stop the mission).
    pub fn send(&self, datagrams: &[Vec<u8>]) {
        for d in datagrams {
            let _ = self.sock.send(d);
        }
    }

    /// The ground station's datagrams queued now (non-blocking, at most
    /// [`GCS_MAX_DATAGRAMS_PER_TICK`]).
    pub fn receive(&self) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut buf = [0u8; 2048];
        while out.len() < GCS_MAX_DATAGRAMS_PER_TICK {
            match self.sock.recv(&mut buf) {
                Ok(n) => out.push(buf[..n].to_vec()),
                // "Port unreachable" from an earlier send: consumed, more may be queued.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
                Err(_) => break,
            }
        }
        out
    }
}

/// Two UDP endpoints on 127.0.0.1 (ephemeral ports) joined by `mavlink` crate connections.
pub struct UdpLink {
    vehicles: UdpConn,
    companion: UdpConn,
    down: FaultyPipe,
    up: FaultyPipe,
    /// The vehicles' and the companion's addresses.
    pub addrs: (std::net::SocketAddr, std::net::SocketAddr),
}

impl UdpLink {
    /// Binds both ends on loopback; loss only (see the module docs).
    pub fn new(faults: Faults, seed: u64) -> Result<UdpLink, LinkError> {
        faults.validate()?;
        if faults.beyond_loss() {
            return Err(LinkError::Send(
                "the UDP link injects loss only; use the in-memory link for other faults".into(),
            ));
        }
        let a = UdpSocket::bind("127.0.0.1:0")?;
        let b = UdpSocket::bind("127.0.0.1:0")?;
        let addrs = (a.local_addr()?, b.local_addr()?);
        a.connect(addrs.1)?;
        b.connect(addrs.0)?;
        // Non-blocking: `recv_raw` then returns WouldBlock at once when nothing is queued.
        a.set_nonblocking(true)?;
        b.set_nonblocking(true)?;
        let open = |s: UdpSocket| -> Result<UdpConn, LinkError> {
            let cfg = UdpConfig::from_socket(s, UdpMode::Udpout)?;
            Ok(mavlink::Connectable::connect::<MavMessage>(&cfg)?)
        };
        Ok(UdpLink {
            vehicles: open(a)?,
            companion: open(b)?,
            down: FaultyPipe::towards(Direction::Down, faults, seed),
            up: FaultyPipe::towards(Direction::Up, faults, seed),
            addrs,
        })
    }
}

/// Receives exactly `n` frames from a non-blocking socket, yielding between empty reads
/// (a blocked `recvfrom` pays the scheduler's wake-up latency on a loaded machine), giving up
/// after [`UDP_TIMEOUT`].
fn receive_exactly(conn: &UdpConn, n: usize) -> Result<Vec<Vec<u8>>, LinkError> {
    let mut got = Vec::with_capacity(n);
    let mut seen = 0;
    let deadline = Instant::now() + UDP_TIMEOUT;
    while seen < n {
        match conn.recv_raw() {
            Ok(raw) => {
                got.push(crate::wire::raw_bytes(&raw).to_vec());
                seen += 1;
            }
            // A CRC-valid frame that does not parse still arrived.
            Err(MessageReadError::Parse(_)) => seen += 1,
            Err(MessageReadError::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                if Instant::now() > deadline {
                    return Err(LinkError::Missing {
                        expected: n,
                        received: seen,
                    });
                }
                std::thread::yield_now();
            }
            Err(MessageReadError::Io(e)) => return Err(LinkError::Io(e)),
        }
    }
    Ok(got)
}

impl Link for UdpLink {
    fn carry(
        &mut self,
        dir: Direction,
        datagrams: Vec<Vec<u8>>,
    ) -> Result<Vec<Vec<u8>>, LinkError> {
        let (pipe, tx, rx) = match dir {
            Direction::Down => (&mut self.down, &self.vehicles, &self.companion),
            Direction::Up => (&mut self.up, &self.companion, &self.vehicles),
        };
        let wire = pipe.pass(datagrams);
        send_frames(tx, &wire)?;
        receive_exactly(rx, wire.len())
    }

    fn fault_stats(&self) -> (FaultStats, FaultStats) {
        (self.down.stats, self.up.stats)
    }

    fn name(&self) -> &'static str {
        "udp"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dgrams(n: u8) -> Vec<Vec<u8>> {
        (0..n).map(|i| vec![i; 4]).collect()
    }

    #[test]
    fn no_faults_is_the_identity() {
        let mut p = FaultyPipe::new(Faults::default(), 1);
        assert_eq!(p.pass(dgrams(10)), dgrams(10));
    }

    #[test]
    fn loss_drops_about_its_fraction_and_is_seeded() {
        let mut a = FaultyPipe::new(Faults::loss(0.2), 7);
        let mut b = FaultyPipe::new(Faults::loss(0.2), 7);
        let mut n = 0;
        for _ in 0..100 {
            let x = a.pass(dgrams(100));
            assert_eq!(x, b.pass(dgrams(100)));
            n += x.len();
        }
        assert!((7_600..8_400).contains(&n), "{n}");
        assert_eq!(a.stats.dropped as usize, 10_000 - n);
    }

    #[test]
    fn reordered_datagrams_arrive_later_never_lost() {
        let mut p = FaultyPipe::new(
            Faults {
                reorder: 0.3,
                ..Faults::default()
            },
            3,
        );
        let mut all = Vec::new();
        for _ in 0..20 {
            all.extend(p.pass(dgrams(10)));
        }
        all.extend(p.pass(Vec::new()));
        assert_eq!(all.len(), 200);
        assert!(p.stats.reordered > 0);
    }

    #[test]
    fn each_direction_of_a_seed_has_its_own_fault_stream() {
        let pass = |dir| {
            let mut p = FaultyPipe::towards(dir, Faults::loss(0.5), 9);
            (0..20)
                .map(|_| p.pass(dgrams(10)).len())
                .collect::<Vec<_>>()
        };
        assert_eq!(pass(Direction::Down), pass(Direction::Down));
        assert_ne!(pass(Direction::Down), pass(Direction::Up));
        let mut seeded = FaultyPipe::new(Faults::loss(0.5), 9 * 2 + 0x11);
        let mut down = FaultyPipe::towards(Direction::Down, Faults::loss(0.5), 9);
        assert_eq!(seeded.pass(dgrams(50)), down.pass(dgrams(50)));
    }

    #[test]
    fn bad_probabilities_are_refused() {
        assert!(MemoryLink::new(Faults::loss(1.5), 0).is_err());
        assert!(MemoryLink::new(Faults::loss(f64::NAN), 0).is_err());
    }
}
