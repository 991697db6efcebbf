//! Keyed pairing in split mode: the vehicles pair with a mission computer only when it
//! answers a fresh challenge, so a recording of an earlier signed run, replayed from another
//! socket before the real companion starts, pairs with nobody (a valid signature alone
//! proves only that the key once signed the frame, not that its sender holds the key now).
//!
//! The handshake is MAVLink's own `TIMESYNC`: to every address whose 1/191 frame passes the
//! signature and timestamp checks ([`firmware_sim::signing::CrateSigning::acceptable`],
//! nothing recorded), the vehicles send a signed request, `tc1 = 0` and `ts1` a nonce drawn
//! for that address; the companion answers every signed request from the vehicles with a
//! signed `TIMESYNC` whose `tc1` is non-zero and `ts1` the request's; the vehicles pair with
//! the first address that answers its own nonce. Until then nothing a candidate sent reaches
//! the vehicles or sets a replay floor. Without a key the vehicles pair as before (the first
//! CRC-valid 1/191 frame, or `--companion`): there is nothing to prove without one.
//!
//! It does not decide which addresses are allowed (`--companion`, loopback: `session`) and
//! does not verify signatures (the callers' signing ends do).

use firmware_sim::wire::Frame;
use mavlink::dialects::common::{MavMessage, TIMESYNC_DATA};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// Candidates challenged at once: more are challenged in place of the oldest.
const MAX_CANDIDATES: usize = 16;
/// A candidate is challenged again after this long without an answer (a lost datagram).
const RECHALLENGE: Duration = Duration::from_millis(200);

/// The vehicles' request to a candidate: `TIMESYNC` with `tc1 = 0` and the nonce in `ts1`.
pub fn challenge(nonce: i64) -> MavMessage {
    MavMessage::TIMESYNC(TIMESYNC_DATA { tc1: 0, ts1: nonce })
}

/// The companion's answer to a frame from the vehicles, if it is a request: `TIMESYNC`
/// with `ts1` echoed and `tc1` its clock, never zero (a request has zero there).
pub fn answer(f: &Frame, clock_ns: i64) -> Option<MavMessage> {
    match &f.msg {
        MavMessage::TIMESYNC(t) if t.tc1 == 0 => Some(MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: clock_ns.max(1),
            ts1: t.ts1,
        })),
        _ => None,
    }
}

/// The vehicles' outstanding challenges, one per candidate address.
pub struct Challenges {
    sent: HashMap<SocketAddr, (i64, Instant)>,
    /// Nonces: seeded from the wall clock (ns) and the process id, so that no two runs draw
    /// the same ones (a nonce need not be secret, only never answered before).
    rng: ChaCha8Rng,
}

impl Default for Challenges {
    fn default() -> Self {
        let seed = firmware_sim::sim::unix_now_us()
            .wrapping_mul(1000)
            .wrapping_add(u64::from(std::process::id()) << 40);
        Challenges {
            sent: HashMap::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Challenges {
    /// The challenge to send `from` now, if one is due (none outstanding, or the last one
    /// older than [`RECHALLENGE`]): a fresh nonce each time.
    pub fn due(&mut self, from: SocketAddr) -> Option<MavMessage> {
        if self
            .sent
            .get(&from)
            .is_some_and(|(_, at)| at.elapsed() < RECHALLENGE)
        {
            return None;
        }
        if self.sent.len() >= MAX_CANDIDATES && !self.sent.contains_key(&from) {
            let oldest = self
                .sent
                .iter()
                .min_by_key(|(_, (_, at))| *at)
                .map(|(a, _)| *a);
            if let Some(a) = oldest {
                self.sent.remove(&a);
            }
        }
        let nonce = self.rng.gen::<i64>() | 1;
        self.sent.insert(from, (nonce, Instant::now()));
        Some(challenge(nonce))
    }

    /// Whether `f`, from `from`, answers the challenge outstanding for `from`.
    pub fn answered(&self, from: SocketAddr, f: &Frame) -> bool {
        match (&f.msg, self.sent.get(&from)) {
            (MavMessage::TIMESYNC(t), Some((nonce, _))) => t.tc1 != 0 && t.ts1 == *nonce,
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware_sim::wire::{decode_datagram, encode, header};

    fn frame(msg: &MavMessage) -> Frame {
        decode_datagram(&encode(header(1, 191, 0), msg))
            .frames
            .remove(0)
    }

    #[test]
    fn only_the_answer_to_this_addresses_own_nonce_pairs() {
        let (a, b): (SocketAddr, SocketAddr) = (
            "127.0.0.1:1".parse().unwrap(),
            "127.0.0.1:2".parse().unwrap(),
        );
        let mut c = Challenges::default();
        let to_a = frame(&c.due(a).unwrap());
        assert!(c.due(a).is_none(), "not again at once");
        let to_b = frame(&c.due(b).unwrap());
        let from_a = frame(&answer(&to_a, 5).unwrap());
        assert!(c.answered(a, &from_a));
        assert!(!c.answered(b, &from_a), "a's answer does not pair b");
        // A request is no answer, an answer is not answered again, a stale nonce is nothing.
        assert!(!c.answered(b, &to_b));
        assert!(answer(&from_a, 5).is_none());
        let old = frame(&answer(&frame(&challenge(42)), 5).unwrap());
        assert!(!c.answered(a, &old));
        // tc1 is never 0 in an answer, even from a clock at 0.
        assert!(c.answered(a, &frame(&answer(&to_a, 0).unwrap())));
    }

    #[test]
    fn the_table_of_candidates_is_bounded() {
        let mut c = Challenges::default();
        for port in 1..100u16 {
            let addr = SocketAddr::from(([127, 0, 0, 1], port));
            assert!(c.due(addr).is_some());
        }
        assert_eq!(c.sent.len(), MAX_CANDIDATES);
    }
}
