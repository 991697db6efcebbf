//! The real-time loop of both split-mode processes ([`fly_real_time`]): one tick per
//! [`TICK_US`] of simulated time, paced to the wall clock at the session's speed-up
//! ([`Clock`]), until the duration limit or the side's end; each tick the side's frames go
//! out through the link's faults and the peer's come in, both streamed to the tlog. What
//! differs between the vehicles and the companion is a [`Side`] plugged into it. The clock
//! drift a side sees is kept in a [`Drift`].

use crate::split::peer::PeerLink;
use anyhow::Result;
use firmware_sim::sim::TICK_US;
use firmware_sim::wire::Frame;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// A split-mode process's pace: simulated time `now` is due `now / speedup` after `start`,
/// with absolute deadlines (see the module docs).
pub struct Clock {
    start: Instant,
    speedup: f64,
}

impl Clock {
    /// A clock at which `now` is due now.
    pub fn at(now: u64, speedup: f64) -> Clock {
        let mut c = Clock {
            start: Instant::now(),
            speedup,
        };
        c.set(now);
        c
    }

    /// Makes `now` due now.
    pub fn set(&mut self, now: u64) {
        self.start = Instant::now() - Duration::from_secs_f64(now as f64 * 1e-6 / self.speedup);
    }

    /// Sleeps until `now` is due.
    pub fn pace(&self, now: u64) {
        let due = Duration::from_secs_f64(now as f64 * 1e-6 / self.speedup);
        if let Some(wait) = due.checked_sub(self.start.elapsed()) {
            std::thread::sleep(wait);
        }
    }
}

/// The clock drift a side saw between itself and its peer, ms.
#[derive(Default)]
pub struct Drift {
    /// The largest sample, ms.
    pub max_ms: i64,
    samples: Vec<i64>,
}

impl Drift {
    /// Adds a sample, ms.
    pub fn record(&mut self, ms: i64) {
        self.max_ms = self.max_ms.max(ms);
        self.samples.push(ms);
    }

    /// The 99th percentile of the samples, ms.
    pub fn p99(&self) -> i64 {
        let mut v = self.samples.clone();
        v.sort_unstable();
        v.get(v.len().saturating_sub(1) * 99 / 100)
            .copied()
            .unwrap_or(0)
    }
}

/// What one split-mode process does in a tick, plugged into [`fly_real_time`].
pub trait Side {
    /// Whether this side sends its tick's frames before it reads the peer's (the vehicles:
    /// physics first) or after (the companion answers what it read).
    const SENDS_FIRST: bool;
    /// Whether its tlog holds its frames as they went on the wire (the link's faults
    /// applied) rather than as it handed them over.
    const LOGS_WIRE: bool;
    /// The frames this side sends at `now`.
    fn outgoing(&mut self, now: u64) -> Vec<Vec<u8>>;
    /// Sees the tick's frames before they are logged and handled, the peer last heard at
    /// `heard`: may move this side's time (`now`, `clock`); `false` ends the run.
    fn retime(
        &mut self,
        _frames: &[Frame],
        _heard: Instant,
        _now: &mut u64,
        _clock: &mut Clock,
    ) -> bool {
        true
    }
    /// Handles the tick's frames from the peer at `now`.
    fn handle(&mut self, frames: &[Frame], now: u64);
    /// Whether the mission is over for this side.
    fn ended(&self) -> bool;
}

/// The real-time loop of both split-mode processes: from simulated time `now`, one tick per
/// [`TICK_US`] paced to the wall clock at `speedup`, until `limit_us` or the side's end:
/// the side's frames out through the link's faults, the peer's frames in (`first`: those
/// heard before the loop), both streamed to the tlog once per tick. Returns the simulated
/// time reached and the wall time it took, s.
pub fn fly_real_time<S: Side>(
    side: &mut S,
    end: &mut PeerLink,
    peer: SocketAddr,
    (mut now, first): (u64, Vec<Frame>),
    limit_us: u64,
    speedup: f64,
) -> Result<(u64, f64)> {
    let mut clock = Clock::at(now, speedup);
    let wall = Instant::now();
    end.heard = Instant::now();
    let mut pending = first;
    while now <= limit_us && !side.ended() {
        clock.pace(now);
        if S::SENDS_FIRST {
            let out = side.outgoing(now);
            end.transmit(now, peer, out, S::LOGS_WIRE);
        }
        let mut frames = std::mem::take(&mut pending);
        frames.extend(end.receive(peer));
        if !side.retime(&frames, end.heard, &mut now, &mut clock) {
            break;
        }
        end.record(now, frames.iter().map(|f| &f.bytes));
        side.handle(&frames, now);
        if !S::SENDS_FIRST {
            let out = side.outgoing(now);
            end.transmit(now, peer, out, S::LOGS_WIRE);
        }
        end.flush()?;
        now += TICK_US;
    }
    Ok((now, wall.elapsed().as_secs_f64()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware_sim::link::{Direction, Faults};
    use firmware_sim::sim::{Computer, Flight};
    use std::net::UdpSocket;
    use world::scenario::Scenario;

    /// Sends one datagram per tick, `ticks` ticks; counts what it handled.
    struct Beacon<const FIRST: bool, const WIRE: bool> {
        ticks: u64,
        sent: u64,
        handled: usize,
    }

    impl<const FIRST: bool, const WIRE: bool> Side for Beacon<FIRST, WIRE> {
        const SENDS_FIRST: bool = FIRST;
        const LOGS_WIRE: bool = WIRE;
        fn outgoing(&mut self, now: u64) -> Vec<Vec<u8>> {
            self.sent += 1;
            vec![now.to_le_bytes().to_vec()]
        }
        fn handle(&mut self, frames: &[Frame], _now: u64) {
            self.handled += frames.len();
        }
        fn ended(&self) -> bool {
            self.sent == self.ticks
        }
    }

    /// Flies `side` at 1000x with `loss` on its link, logging to a fresh tlog: the
    /// simulated time reached and the tlog's records.
    fn fly<S: Side>(side: &mut S, loss: f64, name: &str) -> (u64, u64) {
        let dir = std::env::temp_dir().join(format!("firmware-sim-split-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let scenario = Scenario::resolve("paper-3").unwrap();
        let flight = Flight {
            faults: Faults::loss(loss),
            tlog: Some(dir.join(name)),
            ..Flight::new(scenario, Computer::Peer)
        };
        let addr = "127.0.0.1:0".parse().unwrap();
        let mut end = PeerLink::open("--bind", addr, Direction::Up, &flight).unwrap();
        let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
        let to = peer.local_addr().unwrap();
        let (now, _) =
            fly_real_time(side, &mut end, to, (0, Vec::new()), 60 * TICK_US, 1000.0).unwrap();
        (now, end.tlog_records().unwrap())
    }

    #[test]
    fn the_loop_stops_at_the_sides_end_and_logs_what_it_sent() {
        let mut side = Beacon::<true, false> {
            ticks: 5,
            sent: 0,
            handled: 0,
        };
        let (now, records) = fly(&mut side, 1.0, "sent.tlog");
        assert_eq!((side.sent, now), (5, 5 * TICK_US));
        assert_eq!(
            records, 5,
            "every frame handed over, though the link lost them all"
        );
        assert_eq!(side.handled, 0);
    }

    #[test]
    fn a_side_that_logs_the_wire_logs_nothing_a_lossy_link_dropped() {
        let mut side = Beacon::<false, true> {
            ticks: 5,
            sent: 0,
            handled: 0,
        };
        let (_, records) = fly(&mut side, 1.0, "wire.tlog");
        assert_eq!((side.sent, records), (5, 0));
        let mut clean = Beacon::<false, true> {
            ticks: 5,
            sent: 0,
            handled: 0,
        };
        assert_eq!(fly(&mut clean, 0.0, "clean.tlog").1, 5);
    }

    #[test]
    fn the_loop_ends_at_the_duration_limit() {
        let mut side = Beacon::<true, true> {
            ticks: u64::MAX,
            sent: 0,
            handled: 0,
        };
        let (now, records) = fly(&mut side, 0.0, "limit.tlog");
        // Ticks 0, 50 ms, .., 3 s inclusive.
        assert_eq!((side.sent, records), (61, 61));
        assert_eq!(now, 61 * TICK_US);
    }

    #[test]
    fn drift_p99_is_the_ninety_ninth_percentile() {
        let mut d = Drift::default();
        assert_eq!((d.max_ms, d.p99()), (0, 0));
        for ms in (1..=200).rev() {
            d.record(ms);
        }
        assert_eq!((d.max_ms, d.p99()), (200, 198));
    }
}
