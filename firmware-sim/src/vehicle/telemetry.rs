//! What the vehicle sends: its frames on each channel, numbered with that channel's own
//! sequence ([`Channel`]), and the telemetry it streams unasked: `HEARTBEAT` (its
//! autopilot's identity and mode encoding), `LOCAL_POSITION_NED`, `STATUSTEXT`. It decides
//! nothing: what the autopilot says about its modes comes from the vehicle's autopilot
//! (`super::autopilot::FlightStack::mode_flags`), its identity from mission-computer's
//! profile table (`mission_computer::Autopilot::profile`, `mav_autopilot`).

use super::{stack_of, Vehicle};
use crate::wire;
use mavlink::dialects::common::{MavAutopilot, MavMessage, MavSeverity};
use mission_computer::Autopilot;
use num_traits::FromPrimitive;
use runtime::mission::ALTITUDE_KM;
use runtime::Vec2;

/// A frame to send: from this vehicle, with its sequence number.
pub type Outgoing = Vec<u8>;

/// Where a frame came from and its answer goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// The link to the mission computer (in split mode: the paired address).
    Link,
    /// The ground-station mirror (`--gcs`): requests answered, nothing obeyed.
    Gcs,
}

/// The next sequence number of each channel (a real autopilot numbers each link apart).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Sequences {
    /// The mission link's.
    pub link: u8,
    /// The ground-station mirror's.
    pub gcs: u8,
}

impl Sequences {
    /// The number of the next frame on `ch` (counting it).
    fn next(&mut self, ch: Channel) -> u8 {
        let seq = match ch {
            Channel::Link => &mut self.link,
            Channel::Gcs => &mut self.gcs,
        };
        let n = *seq;
        *seq = seq.wrapping_add(1);
        n
    }
}

/// `HEARTBEAT.autopilot` of `autopilot`, its profile's MAVLink id.
fn mav_autopilot(autopilot: Autopilot) -> MavAutopilot {
    // Every id mission-computer's profiles name is in the common dialect (a unit test checks
    // each).
    MavAutopilot::from_u8(autopilot.profile().mav_autopilot)
        .unwrap_or(MavAutopilot::MAV_AUTOPILOT_INVALID)
}

/// A HEARTBEAT of a vehicle flown by `autopilot` in `custom_mode` (`MAV_STATE_CRITICAL` in
/// failsafe), its mode flags as that autopilot sets them.
pub fn heartbeat(autopilot: Autopilot, custom_mode: u32, failsafe: bool) -> MavMessage {
    let flags = stack_of(autopilot).mode_flags(custom_mode);
    wire::vehicle_heartbeat(mav_autopilot(autopilot), flags, custom_mode, failsafe)
}

impl Vehicle {
    /// The next frame from this vehicle on the mission link.
    pub fn frame(&mut self, msg: &MavMessage) -> Outgoing {
        self.frame_on(msg, Channel::Link)
    }

    fn next_header(&mut self, ch: Channel) -> mavlink::MavHeader {
        wire::header(self.sysid, wire::AUTOPILOT_COMPID, self.seq.next(ch))
    }

    /// The next frame from this vehicle on `ch`.
    pub(super) fn frame_on(&mut self, msg: &MavMessage, ch: Channel) -> Outgoing {
        let h = self.next_header(ch);
        wire::encode(h, msg)
    }

    /// The next frame on `ch` of message `msg_id` from a raw payload (for extension fields).
    pub(super) fn raw_on(&mut self, msg_id: u32, payload: &[u8], ch: Channel) -> Outgoing {
        let h = self.next_header(ch);
        // Both ids are in the common dialect and the payloads are short: always encodes.
        wire::encode_payload(h, msg_id, payload).unwrap_or_default()
    }

    /// A STATUSTEXT frame from this vehicle.
    pub fn text(&mut self, severity: MavSeverity, text: &str) -> Outgoing {
        self.frame(&wire::statustext(severity, text))
    }

    /// LOCAL_POSITION_NED with `noise` (east, north metres) added to the position.
    pub fn telemetry(&mut self, now_us: u64, wind: Vec2, noise_m: Vec2) -> Outgoing {
        let v = self.air.ground_velocity(wind);
        let p = self.air.pos;
        let msg = wire::local_position(
            (now_us / 1000) as u32,
            [
                p.y * 1000.0 + noise_m.y,
                p.x * 1000.0 + noise_m.x,
                -ALTITUDE_KM * 1000.0,
            ],
            [v.y, v.x, 0.0],
        );
        self.frame(&msg)
    }

    /// HEARTBEAT from this vehicle.
    pub fn heartbeat(&mut self) -> Outgoing {
        let flags = self.stack.mode_flags(self.mode);
        let msg = wire::vehicle_heartbeat(
            mav_autopilot(self.autopilot),
            flags,
            self.mode,
            self.in_failsafe(),
        );
        self.frame(&msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_autopilot_has_its_mavlink_id_in_the_heartbeat() {
        for &a in Autopilot::ALL {
            let p = a.profile();
            let MavMessage::HEARTBEAT(h) = heartbeat(a, p.flight_mode, false) else {
                unreachable!()
            };
            assert_ne!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID, "{a:?}");
            assert_eq!(h.autopilot as u8, p.mav_autopilot, "{a:?}");
            assert_eq!(h.custom_mode, p.flight_mode);
        }
    }

    #[test]
    fn each_channel_counts_its_own_sequence() {
        let mut s = Sequences::default();
        assert_eq!(
            [
                s.next(Channel::Link),
                s.next(Channel::Gcs),
                s.next(Channel::Link)
            ],
            [0, 0, 1]
        );
        s.gcs = 255;
        assert_eq!((s.next(Channel::Gcs), s.gcs), (255, 0), "wraps");
    }
}
