//! What the vehicle sends: its frames on each channel, numbered with that channel's own
//! sequence ([`Channel`]), and the telemetry it streams unasked: the mission's `HEARTBEAT`
//! (its autopilot's identity and mode encoding), `LOCAL_POSITION_NED` and `STATUSTEXT`, and
//! what its autopilot streams to a ground station on the schedule of `super::streams`
//! ([`Vehicle::report`]: SYS_STATUS, GPS_RAW_INT, GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD,
//! ALTITUDE, BATTERY_STATUS, HOME_POSITION, EXTENDED_SYS_STATE). It decides nothing: what
//! the autopilot says about its modes comes from the vehicle's autopilot
//! (`super::autopilot::FlightStack::mode_flags`), its identity from mission-computer's
//! profile table (`mission_computer::Autopilot::profile`, `mav_autopilot`), which messages
//! and how often from its stream table (`FlightStack::streams`).
//!
//! The reports are the truth, without the position noise of `LOCAL_POSITION_NED` (that
//! noise is the mission's sensor model and is drawn only for it): latitude and longitude
//! through the map's home ([`mission_computer::Home::to_global`], `--home`), altitude above
//! a home at 0 m above mean sea level, attitude from the airframe
//! ([`super::Airframe::attitude`]). The battery is a model: a 4S LiPo drained linearly over
//! [`ENDURANCE_S`], 16.8 V full to 13.2 V empty.

use super::{stack_of, Vehicle};
use crate::wire;
use mavlink::dialects::common::{
    GpsFixType, MavAutopilot, MavBatteryFunction, MavBatteryType, MavLandedState, MavMessage,
    MavSeverity, MavSysStatusSensor, MavVtolState, ALTITUDE_DATA, ATTITUDE_DATA,
    BATTERY_STATUS_DATA, EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA, GPS_RAW_INT_DATA,
    HOME_POSITION_DATA, SYS_STATUS_DATA, VFR_HUD_DATA,
};
use mission_computer::Autopilot;
use num_traits::FromPrimitive;
use runtime::mission::ALTITUDE_KM;
use runtime::Vec2;

/// The battery model's endurance: full to empty, s.
pub const ENDURANCE_S: f32 = 3600.0;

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

/// Degrees in [0, 360) of a yaw in radians (clockwise from north).
fn compass_deg(yaw: f32) -> f32 {
    yaw.to_degrees().rem_euclid(360.0)
}

/// The sensors a fixed-wing autopilot reports present, enabled and healthy in SYS_STATUS.
fn sensors() -> MavSysStatusSensor {
    use MavSysStatusSensor as S;
    S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
        | S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_BATTERY
}

impl Vehicle {
    /// Battery left at `now_us`, percent, and the pack's voltage, mV.
    fn battery(now_us: u64) -> (i8, u16) {
        let left = (1.0 - now_us as f32 * 1e-6 / ENDURANCE_S).clamp(0.0, 1.0);
        (
            (left * 100.0).round() as i8,
            (13_200.0 + 3_600.0 * left) as u16,
        )
    }

    /// Message `id` of this vehicle's reports at `now_us` in `wind` (see the module docs),
    /// `None` for one it does not send.
    pub(super) fn report_message(&self, id: u32, now_us: u64, wind: Vec2) -> Option<MavMessage> {
        use MavMessage as M;
        let v = self.air.ground_velocity(wind);
        let p = self.air.pos * 1000.0;
        let (lat, lon) = self.home.to_global(p.y, p.x);
        let alt_m = ALTITUDE_KM * 1000.0;
        let alt_mm = (alt_m * 1000.0) as i32;
        let att = self.air.attitude();
        let time_boot_ms = (now_us / 1000) as u32;
        let (remaining, mv) = Vehicle::battery(now_us);
        let cm = |x: f32| (x * 100.0).round() as i16;
        Some(match id {
            1 => M::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: sensors(),
                onboard_control_sensors_enabled: sensors(),
                onboard_control_sensors_health: sensors(),
                load: 250,
                voltage_battery: mv,
                current_battery: -1,
                battery_remaining: remaining,
                ..Default::default()
            }),
            24 => M::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: now_us,
                lat,
                lon,
                alt: alt_mm,
                eph: 80,
                epv: 120,
                vel: (v.norm() * 100.0).round() as u16,
                cog: (compass_deg(std::f32::consts::FRAC_PI_2 - v.heading()) * 100.0) as u16,
                fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
                satellites_visible: 12,
            }),
            30 => M::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms,
                roll: att.roll,
                pitch: att.pitch,
                yaw: att.yaw,
                rollspeed: 0.0,
                pitchspeed: 0.0,
                yawspeed: att.yaw_rate,
            }),
            33 => M::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms,
                lat,
                lon,
                alt: alt_mm,
                relative_alt: alt_mm,
                vx: cm(v.y),
                vy: cm(v.x),
                vz: 0,
                hdg: (compass_deg(att.yaw) * 100.0) as u16,
            }),
            74 => M::VFR_HUD(VFR_HUD_DATA {
                airspeed: self.air.airspeed_mps,
                groundspeed: v.norm(),
                alt: alt_m,
                climb: 0.0,
                heading: compass_deg(att.yaw) as i16,
                throttle: (100.0 * self.air.airspeed_mps / self.params.max_airspeed_mps)
                    .clamp(0.0, 100.0) as u16,
            }),
            141 => M::ALTITUDE(ALTITUDE_DATA {
                time_usec: now_us,
                altitude_monotonic: alt_m,
                altitude_amsl: alt_m,
                altitude_local: alt_m,
                altitude_relative: alt_m,
                altitude_terrain: alt_m,
                bottom_clearance: -1.0,
            }),
            147 => M::BATTERY_STATUS(BATTERY_STATUS_DATA {
                current_consumed: -1,
                energy_consumed: -1,
                temperature: i16::MAX,
                // One pack voltage, no cells: cell 0 holds it, the rest are unused.
                voltages: [
                    mv,
                    u16::MAX,
                    u16::MAX,
                    u16::MAX,
                    u16::MAX,
                    u16::MAX,
                    u16::MAX,
                    u16::MAX,
                    u16::MAX,
                    u16::MAX,
                ],
                current_battery: -1,
                id: 0,
                battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                battery_remaining: remaining,
            }),
            242 => M::HOME_POSITION(HOME_POSITION_DATA {
                latitude: self.home.lat_e7,
                longitude: self.home.lon_e7,
                altitude: 0,
                q: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            }),
            245 => M::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR,
            }),
            _ => return None,
        })
    }

    /// The reports due at `now_us` on this vehicle's schedule, as frames on the mission link
    /// (the mirror copies them).
    pub fn report(&mut self, now_us: u64, wind: Vec2) -> Vec<Outgoing> {
        let due = self.streams.due(now_us);
        let msgs: Vec<MavMessage> = due
            .into_iter()
            .filter_map(|id| self.report_message(id, now_us, wind))
            .collect();
        msgs.iter().map(|m| self.frame(m)).collect()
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
