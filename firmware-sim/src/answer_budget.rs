//! What the vehicles' answers to a ground station may cost on the wire: an unauthenticated
//! request must not draw many times its size back (a 13-byte `PARAM_REQUEST_LIST` to system
//! 0 used to draw 296 bytes from two PX4 vehicles, 444 from two ArduPlanes: a reflector for
//! anyone who can put a datagram with the ground station's source address on the link).
//!
//! [`AnswerBudget`] queues the answers and lets them out at most [`RATIO`] bytes per byte
//! heard from the ground station over the second before each answer goes out (a sliding
//! window of [`WINDOW_US`]); what does not fit waits, in order, for more bytes in (a ground
//! station's 1 Hz heartbeat lets about two `PARAM_VALUE` a second out: the parameter list
//! streams at a bounded rate, as PX4's and ArduPilot's parameter managers pace it), and what
//! does not fit in the queue ([`MAX_QUEUED`] answers) is dropped and counted: a ground
//! station asks again for what it missed (`PARAM_REQUEST_READ`). Answers to an
//! authenticated sender (a signed link: every request answered was verified) are not
//! limited ([`AnswerBudget::unlimited`]).
//!
//! It does not decide what is answered (`vehicle::ground_station`) or read a clock (the
//! caller passes `now_us`, µs of wall time: bytes on a wire are counted per real second).

use std::collections::VecDeque;

/// Bytes out per byte in, at most, over any second ending at an answer.
pub const RATIO: usize = 4;
/// The window, µs.
pub const WINDOW_US: u64 = 1_000_000;
/// Answers waiting at most; more are dropped.
pub const MAX_QUEUED: usize = 256;

/// Bytes in and out over the last second, and the answers waiting (see the module docs).
#[derive(Debug, Default)]
pub struct AnswerBudget {
    limited: bool,
    /// (µs, bytes) heard, the last second.
    heard: VecDeque<(u64, usize)>,
    /// (µs, bytes) sent, the last second.
    sent: VecDeque<(u64, usize)>,
    queue: VecDeque<Vec<u8>>,
    /// Answers dropped because the queue was full.
    pub dropped: u64,
}

fn in_window(events: &mut VecDeque<(u64, usize)>, now_us: u64) -> usize {
    while events
        .front()
        .is_some_and(|&(t, _)| t + WINDOW_US <= now_us)
    {
        events.pop_front();
    }
    events.iter().map(|&(_, n)| n).sum()
}

impl AnswerBudget {
    /// A budget for an unauthenticated ground station: [`RATIO`] bytes out per byte in.
    pub fn limited() -> AnswerBudget {
        AnswerBudget {
            limited: true,
            ..AnswerBudget::default()
        }
    }

    /// No limit: every request answered came from a sender whose signature was verified.
    pub fn unlimited() -> AnswerBudget {
        AnswerBudget::default()
    }

    /// `bytes` arrived from the ground station at `now_us` (a whole datagram, answered or not).
    pub fn heard(&mut self, now_us: u64, bytes: usize) {
        self.heard.push_back((now_us, bytes));
    }

    /// Queues answers (in order); beyond [`MAX_QUEUED`] they are dropped and counted.
    pub fn offer(&mut self, answers: Vec<Vec<u8>>) {
        for a in answers {
            if self.queue.len() < MAX_QUEUED {
                self.queue.push_back(a);
            } else {
                self.dropped += 1;
            }
        }
    }

    /// Answers waiting.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    /// The answers that may go out at `now_us`, in order: each only if the bytes sent in
    /// the second up to now, itself included, stay within [`RATIO`] times the bytes heard in
    /// that second.
    pub fn due(&mut self, now_us: u64) -> Vec<Vec<u8>> {
        if !self.limited {
            return self.queue.drain(..).collect();
        }
        let allowed = RATIO * in_window(&mut self.heard, now_us);
        let mut spent = in_window(&mut self.sent, now_us);
        let mut out = Vec::new();
        while let Some(a) = self.queue.front() {
            if spent + a.len() > allowed {
                break;
            }
            spent += a.len();
            self.sent.push_back((now_us, a.len()));
            out.extend(self.queue.pop_front());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes of the events in the second up to `t`.
    fn window(events: &[(u64, usize)], t: u64) -> usize {
        events
            .iter()
            .filter(|&&(e, _)| e <= t && e + WINDOW_US > t)
            .map(|&(_, n)| n)
            .sum()
    }

    #[test]
    fn a_flood_of_list_requests_draws_at_most_four_times_its_bytes_each_second() {
        // 13-byte PARAM_REQUEST_LIST, each answered by 8 PARAM_VALUE of 37 bytes (296 B).
        let mut b = AnswerBudget::limited();
        let (mut heard, mut sent) = (Vec::new(), Vec::new());
        for k in 0..5_000u64 {
            let t = k * 1_000; // one request a millisecond for 5 s
            b.heard(t, 13);
            heard.push((t, 13));
            b.offer(vec![vec![0u8; 37]; 8]);
            for a in b.due(t) {
                sent.push((t, a.len()));
            }
        }
        let (total_in, total_out): (usize, usize) = (
            heard.iter().map(|e| e.1).sum(),
            sent.iter().map(|e| e.1).sum(),
        );
        assert!(total_out > 0 && total_out <= RATIO * total_in);
        for &(t, _) in &sent {
            let (i, o) = (window(&heard, t), window(&sent, t));
            assert!(o <= RATIO * i, "at {t} us: {o} B out for {i} B in");
        }
        assert!(b.dropped > 0 && b.queued() > MAX_QUEUED / 2);
        // Without the budget the flood drew 296 / 13 = 22.8 times its bytes.
        assert!(total_out as f64 / (total_in as f64) > 3.5);
    }

    #[test]
    fn a_quiet_ground_station_gets_its_list_paced_by_its_heartbeats() {
        let mut b = AnswerBudget::limited();
        b.heard(0, 13);
        b.offer(vec![vec![0u8; 37]; 4]);
        assert_eq!(b.due(0).len(), 1, "52 bytes of budget: one PARAM_VALUE");
        assert_eq!(b.due(500_000).len(), 0, "nothing more heard");
        b.heard(1_000_000, 21); // a heartbeat, 1 s later (the request left the window)
        assert_eq!(b.due(1_000_000).len(), 2);
        b.heard(2_000_000, 21);
        assert_eq!(b.due(2_000_000).len(), 1);
        assert_eq!(b.queued(), 0);
    }

    #[test]
    fn an_authenticated_ground_station_is_not_limited() {
        let mut b = AnswerBudget::unlimited();
        b.heard(0, 13);
        b.offer(vec![vec![0u8; 37]; 8]);
        assert_eq!(b.due(0).len(), 8);
    }
}
