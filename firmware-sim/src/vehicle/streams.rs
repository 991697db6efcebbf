//! The telemetry schedule: which messages a vehicle streams unasked and how often, as its
//! autopilot streams them to a ground station ([`StreamDef`] tables in `super::px4` and
//! `super::arduplane`), and the requests that change it: `MAV_CMD_SET_MESSAGE_INTERVAL`
//! (511, PX4 and ArduPilot; also its older message form), `MAV_CMD_GET_MESSAGE_INTERVAL`
//! (510) and ArduPilot's `REQUEST_DATA_STREAM` (a rate per stream group, what its `SRn_`
//! parameters hold). It builds no message (that is `super::telemetry`) and knows no
//! autopilot.
//!
//! The schedule is the vehicle's, one for every channel: what it streams goes out on the
//! mission link and so on the ground-station mirror, which copies it (and in split mode
//! over UDP). A rate is at most the control tick's (20 Hz): a message is sent at most once a
//! tick, and a rate that does not divide the tick keeps its average (15 Hz: three ticks of
//! four). `HEARTBEAT` and `LOCAL_POSITION_NED` are the mission's own streams (1 Hz, 20 Hz:
//! the mission computer's tracks are built from them) and are not in the schedule;
//! requests to change them are `DENIED`.

// ArduPilot's stream groups: superseded in MAVLink by MESSAGE_INTERVAL, still what ArduPilot
// and the ground stations that talk to it use.
#![allow(deprecated)]

use mavlink::dialects::common::MavDataStream;

/// `HEARTBEAT`'s and `LOCAL_POSITION_NED`'s message ids: the mission's own streams.
pub(super) const MISSION_STREAMS: [u32; 2] = [0, 32];

/// One message an autopilot streams by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StreamDef {
    /// Its MAVLink message id.
    pub id: u32,
    /// Its default interval, µs (0: sent only on request).
    pub interval_us: u32,
    /// The `REQUEST_DATA_STREAM` group it belongs to (ArduPilot), if any.
    pub group: Option<MavDataStream>,
}

impl StreamDef {
    /// Message `id` at `hz` (0: on request only), in `group`.
    pub const fn new(id: u32, hz: f32, group: Option<MavDataStream>) -> StreamDef {
        StreamDef {
            id,
            interval_us: if hz > 0.0 { (1e6 / hz) as u32 } else { 0 },
            group,
        }
    }
}

/// Why a change of the schedule was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum StreamError {
    /// A message this vehicle does not send.
    Unknown,
    /// One of the mission's own streams (see the module docs).
    Mission,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Entry {
    def: StreamDef,
    /// Current interval, µs (0: off).
    interval_us: u64,
    /// When it is next due, µs.
    next_us: u64,
}

/// A vehicle's telemetry schedule (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Streams {
    entries: Vec<Entry>,
}

impl Streams {
    /// The default schedule of `defs`, everything due at time 0.
    pub fn new(defs: &[StreamDef]) -> Streams {
        Streams {
            entries: defs
                .iter()
                .map(|&def| Entry {
                    def,
                    interval_us: u64::from(def.interval_us),
                    next_us: 0,
                })
                .collect(),
        }
    }

    /// The ids due at `now_us`, in table order; each one's next time is moved on.
    pub fn due(&mut self, now_us: u64) -> Vec<u32> {
        let mut ids = Vec::new();
        for e in &mut self.entries {
            if e.interval_us == 0 || now_us < e.next_us {
                continue;
            }
            ids.push(e.def.id);
            // The average rate is kept; one that fell behind (faster than the tick) is
            // sent once a tick, never in a burst.
            e.next_us = (e.next_us + e.interval_us).max(now_us + 1);
        }
        ids
    }

    /// `MAV_CMD_SET_MESSAGE_INTERVAL`: `interval_us` -1 stops message `id`, 0 restores its
    /// default, a positive value sets it (from `now_us` on).
    pub fn set_interval(
        &mut self,
        id: u32,
        interval_us: i64,
        now_us: u64,
    ) -> Result<(), StreamError> {
        if MISSION_STREAMS.contains(&id) {
            return Err(StreamError::Mission);
        }
        let e = self
            .entries
            .iter_mut()
            .find(|e| e.def.id == id)
            .ok_or(StreamError::Unknown)?;
        e.interval_us = match interval_us {
            i64::MIN..=-1 => 0,
            0 => u64::from(e.def.interval_us),
            n => n as u64,
        };
        e.next_us = now_us;
        Ok(())
    }

    /// `MAV_CMD_GET_MESSAGE_INTERVAL`'s answer for `id`: its interval, µs (-1: not
    /// streamed), or `None` for a message it does not send.
    pub fn interval(&self, id: u32) -> Option<i32> {
        match MISSION_STREAMS.iter().position(|&m| m == id) {
            Some(0) => return Some(1_000_000),
            Some(_) => return Some(50_000),
            None => {}
        }
        let e = self.entries.iter().find(|e| e.def.id == id)?;
        Some(if e.interval_us == 0 {
            -1
        } else {
            e.interval_us.min(i32::MAX as u64) as i32
        })
    }

    /// ArduPilot's `REQUEST_DATA_STREAM`: every message of `group` (all groups for
    /// `MAV_DATA_STREAM_ALL`) at `rate_hz`, or stopped (`start` false, or rate 0). Returns
    /// how many messages it changed (0: this autopilot has no such groups).
    pub fn request_group(
        &mut self,
        group: MavDataStream,
        rate_hz: u16,
        start: bool,
        now_us: u64,
    ) -> usize {
        let mut n = 0;
        for e in &mut self.entries {
            let Some(g) = e.def.group else { continue };
            if group != MavDataStream::MAV_DATA_STREAM_ALL && g != group {
                continue;
            }
            e.interval_us = if start && rate_hz > 0 {
                1_000_000 / u64::from(rate_hz)
            } else {
                0
            };
            e.next_us = now_us;
            n += 1;
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use MavDataStream as G;

    const DEFS: [StreamDef; 3] = [
        StreamDef::new(30, 15.0, Some(G::MAV_DATA_STREAM_EXTRA1)),
        StreamDef::new(33, 5.0, Some(G::MAV_DATA_STREAM_POSITION)),
        StreamDef::new(242, 0.0, None),
    ];

    fn count(s: &mut Streams, id: u32, seconds: u64) -> usize {
        (0..seconds * 20)
            .map(|k| s.due(k * 50_000).iter().filter(|&&i| i == id).count())
            .sum()
    }

    #[test]
    fn rates_that_do_not_divide_the_tick_keep_their_average() {
        let mut s = Streams::new(&DEFS);
        assert_eq!(count(&mut s, 30, 10), 150, "15 Hz on 20 Hz ticks");
        let mut s = Streams::new(&DEFS);
        assert_eq!(count(&mut s, 33, 10), 50);
        assert_eq!(count(&mut s, 242, 10), 0, "on request only");
    }

    #[test]
    fn set_message_interval_sets_stops_and_restores() {
        let mut s = Streams::new(&DEFS);
        assert_eq!(s.set_interval(33, 500_000, 0), Ok(()));
        assert_eq!(s.interval(33), Some(500_000));
        assert_eq!(count(&mut s, 33, 10), 20);
        assert_eq!(s.set_interval(33, -1, 0), Ok(()));
        assert_eq!((s.interval(33), count(&mut s, 33, 10)), (Some(-1), 0));
        assert_eq!(s.set_interval(33, 0, 0), Ok(()));
        assert_eq!(s.interval(33), Some(200_000));
        // Faster than the tick: once a tick, no burst.
        assert_eq!(s.set_interval(242, 1_000, 0), Ok(()));
        assert_eq!(count(&mut s, 242, 1), 20);
        assert_eq!(s.set_interval(31, 1, 0), Err(StreamError::Unknown));
        assert_eq!(s.set_interval(32, 1, 0), Err(StreamError::Mission));
        assert_eq!(
            (s.interval(0), s.interval(32), s.interval(31)),
            (Some(1_000_000), Some(50_000), None)
        );
    }

    #[test]
    fn request_data_stream_sets_a_group_or_all() {
        let mut s = Streams::new(&DEFS);
        assert_eq!(s.request_group(G::MAV_DATA_STREAM_POSITION, 10, true, 0), 1);
        assert_eq!(s.interval(33), Some(100_000));
        assert_eq!(s.interval(30), Some(66_666), "other groups untouched");
        assert_eq!(s.request_group(G::MAV_DATA_STREAM_ALL, 0, true, 0), 2);
        assert_eq!(
            (s.interval(30), s.interval(33), s.interval(242)),
            (Some(-1), Some(-1), Some(-1))
        );
        assert_eq!(s.request_group(G::MAV_DATA_STREAM_ALL, 2, true, 0), 2);
        assert_eq!(s.interval(242), Some(-1), "not in a group");
        let mut px4 = Streams::new(&[StreamDef::new(30, 15.0, None)]);
        assert_eq!(px4.request_group(G::MAV_DATA_STREAM_ALL, 2, true, 0), 0);
    }
}
