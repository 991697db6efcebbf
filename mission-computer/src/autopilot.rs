//! Autopilot profiles: how one policy decision is said to each kind of autopilot.
//!
//! The policy decides a turn and a speed per vehicle once per decision period; what goes on
//! the wire depends on the autopilot flying that vehicle (docs/autopilots.md has the
//! sources each profile follows):
//!
//! - [`Autopilot::Px4`] (PX4 fixed-wing offboard, `docs/en/flight_modes/offboard.md`):
//!   `SET_POSITION_TARGET_LOCAL_NED` position + velocity at 20 Hz (velocity is the path
//!   tangent), and, once the stream has run for [`PX4_STREAM_BEFORE_OFFBOARD`] setpoints,
//!   `MAV_CMD_DO_SET_MODE` to OFFBOARD (PX4 refuses OFFBOARD without a live stream). When
//!   the stream is lost for `COM_OF_LOSS_T` the vehicle falls back to `COM_OBL_RC_ACT`
//!   (Position mode by default) and does not come back by itself: the computer asks for
//!   OFFBOARD again once it sees another mode in the HEARTBEAT.
//! - [`Autopilot::ArduPlane`] (ArduPlane GUIDED, `ArduPlane/GCS_Mavlink.cpp`): horizontal
//!   `SET_POSITION_TARGET_*` are ignored there, so per decision it sends
//!   `MAV_CMD_DO_REPOSITION` as `COMMAND_INT` (a point [`REPOSITION_LEAD_M`] ahead along
//!   the commanded heading, latitude/longitude from the [`Home`] of the map origin, the
//!   change-mode flag set) and `MAV_CMD_DO_CHANGE_SPEED` (airspeed). Nothing is streamed;
//!   without commands ArduPlane keeps flying to the last point and loiters there.
//!
//! Mode numbers are the autopilots' own `HEARTBEAT.custom_mode` encodings ([`px4`],
//! [`arduplane`]).

use libm::cosf;

/// Which autopilot flies a vehicle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Autopilot {
    /// PX4 fixed-wing in OFFBOARD: local position + velocity setpoints (today's stream).
    #[default]
    Px4,
    /// ArduPlane in GUIDED: a reposition point per decision plus speed changes.
    ArduPlane,
}

impl Autopilot {
    /// The name the command lines take (`px4`, `ardupilot`).
    pub const fn name(self) -> &'static str {
        match self {
            Autopilot::Px4 => "px4",
            Autopilot::ArduPlane => "ardupilot",
        }
    }

    /// Parses [`Autopilot::name`].
    pub fn from_name(s: &str) -> Option<Autopilot> {
        match s {
            "px4" => Some(Autopilot::Px4),
            "ardupilot" | "arduplane" => Some(Autopilot::ArduPlane),
            _ => None,
        }
    }

    /// `HEARTBEAT.autopilot` (`MAV_AUTOPILOT_PX4` = 12, `MAV_AUTOPILOT_ARDUPILOTMEGA` = 3).
    pub const fn mav_autopilot(self) -> u8 {
        match self {
            Autopilot::Px4 => 12,
            Autopilot::ArduPlane => 3,
        }
    }

    /// The `custom_mode` the mission computer flies the vehicle in.
    pub const fn flight_mode(self) -> u32 {
        match self {
            Autopilot::Px4 => px4::OFFBOARD,
            Autopilot::ArduPlane => arduplane::GUIDED,
        }
    }

    /// Whether the profile streams `SET_POSITION_TARGET_LOCAL_NED`.
    pub const fn streams_setpoints(self) -> bool {
        matches!(self, Autopilot::Px4)
    }
}

/// PX4's `custom_mode` (`src/modules/commander/px4_custom_mode.h`): main mode in bits
/// 16..24, sub mode in bits 24..32.
pub mod px4 {
    /// `PX4_CUSTOM_MAIN_MODE_POSCTL`.
    pub const MAIN_POSCTL: u8 = 3;
    /// `PX4_CUSTOM_MAIN_MODE_AUTO`.
    pub const MAIN_AUTO: u8 = 4;
    /// `PX4_CUSTOM_MAIN_MODE_OFFBOARD`.
    pub const MAIN_OFFBOARD: u8 = 6;
    /// `PX4_CUSTOM_SUB_MODE_AUTO_LOITER` (Hold).
    pub const SUB_AUTO_LOITER: u8 = 3;

    /// `custom_mode` of a main and sub mode.
    pub const fn custom_mode(main: u8, sub: u8) -> u32 {
        (main as u32) << 16 | (sub as u32) << 24
    }

    /// The main and sub mode of a `custom_mode`.
    pub const fn split(custom_mode: u32) -> (u8, u8) {
        ((custom_mode >> 16) as u8, (custom_mode >> 24) as u8)
    }

    /// Position mode: with centred sticks a fixed-wing holds course and altitude (the
    /// simulated vehicle's start mode and its offboard-loss fallback, `COM_OBL_RC_ACT` 0).
    pub const POSCTL: u32 = custom_mode(MAIN_POSCTL, 0);
    /// Hold (AUTO_LOITER): orbit the current position.
    pub const HOLD: u32 = custom_mode(MAIN_AUTO, SUB_AUTO_LOITER);
    /// Offboard: 6 << 16 = 393216.
    pub const OFFBOARD: u32 = custom_mode(MAIN_OFFBOARD, 0);
}

/// ArduPlane's `custom_mode` is its mode number (`ArduPlane/mode.h`, `Mode::Number`).
pub mod arduplane {
    /// MANUAL.
    pub const MANUAL: u32 = 0;
    /// CIRCLE.
    pub const CIRCLE: u32 = 1;
    /// CRUISE: holds course, altitude and `AIRSPEED_CRUISE` (the simulated start mode).
    pub const CRUISE: u32 = 7;
    /// AUTO.
    pub const AUTO: u32 = 10;
    /// RTL.
    pub const RTL: u32 = 11;
    /// LOITER: orbit the current position at `WP_LOITER_RAD`.
    pub const LOITER: u32 = 12;
    /// GUIDED: fly to the guided point and loiter there.
    pub const GUIDED: u32 = 15;
    /// The highest fixed-wing mode number of `Mode::Number` this project knows (THERMAL);
    /// 17..=25 are QuadPlane modes.
    pub const HIGHEST: u32 = 24;
}

/// PX4 setpoints streamed before the computer asks for OFFBOARD (0.5 s at 20 Hz; PX4 wants
/// the stream running, at more than 2 Hz, before the switch).
pub const PX4_STREAM_BEFORE_OFFBOARD: u32 = 10;

/// How far ahead along the commanded heading the ArduPlane reposition point lies, m.
///
/// ArduPlane's L1 controller tracks the line from where the command arrived to the point
/// (`set_guided_WP` makes the current location the previous waypoint), so a point on the
/// new heading makes it fly that heading. It must stay farther than the L1 distance
/// (about 0.75 * period * speed / pi: 0.8 km at 200 m/s with a 17 s period) and than one
/// decision's flight (at most 200 m), so the vehicle never reaches it between decisions
/// and starts to loiter. 3 km is both with margin; after a lost link the vehicle flies at
/// most 3 km on before it circles.
pub const REPOSITION_LEAD_M: f32 = 3_000.0;

/// The geodetic position of the map origin (south-west corner), the local frame's origin.
///
/// Default: ArduPilot SITL's default location (CMAC, Canberra: -35.363261, 149.165230),
/// where a SITL ArduPlane starts without `--home`. The conversion is ArduPilot's own
/// equirectangular one (`Location::get_distance_NE`, `Location::offset`: 1e-7 degree of
/// latitude = 0.011131884502 m, longitude scaled by the cosine of the mean latitude), so a
/// point converted here lands where ArduPilot's LOCAL_POSITION_NED would put it. Against a
/// WGS-84 geodesic the flat-earth error over the 100 km map stays below 0.5 % of the
/// distance from the origin (the sphere against the ellipsoid), at most about 0.7 km at
/// the far corner; both ends use the same convention, so it does not move the vehicles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Home {
    /// Latitude, 1e-7 degree.
    pub lat_e7: i32,
    /// Longitude, 1e-7 degree.
    pub lon_e7: i32,
}

impl Default for Home {
    fn default() -> Self {
        Home {
            lat_e7: -353_632_610,
            lon_e7: 1_491_652_300,
        }
    }
}

/// Why a home position was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HomeError {
    /// Not finite, or the 100 km map would reach past latitude +-80 degrees or across the
    /// +-180 degree meridian (the flat-earth conversion does not hold there).
    OutOfRange,
}

impl core::fmt::Display for HomeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "home must be finite, latitude in [-80, 79], longitude in [-180, 178] degrees"
        )
    }
}

/// Metres per 1e-7 degree of latitude (ArduPilot's `LOCATION_SCALING_FACTOR`).
pub const METRES_PER_E7: f32 = 0.011_131_884_5;

impl Home {
    /// A home position in degrees, checked (see [`HomeError`]).
    pub fn from_deg(lat: f64, lon: f64) -> Result<Home, HomeError> {
        let ok = lat.is_finite()
            && lon.is_finite()
            && (-80.0..=79.0).contains(&lat)
            && (-180.0..=178.0).contains(&lon);
        if !ok {
            return Err(HomeError::OutOfRange);
        }
        Ok(Home {
            lat_e7: libm::round(lat * 1e7) as i32,
            lon_e7: libm::round(lon * 1e7) as i32,
        })
    }

    fn lon_scale(&self, lat_e7: i32) -> f32 {
        // The mean latitude, as ArduPilot's get_distance_NE takes it.
        let mean_deg = (self.lat_e7 as f32 + (lat_e7 - self.lat_e7) as f32 * 0.5) * 1e-7;
        cosf(mean_deg.to_radians()).max(0.01)
    }

    /// Latitude and longitude (1e-7 degree) of a local point `north_m`, `east_m` from the
    /// origin. Offsets are computed in f32 and added to the integer origin, so the result
    /// keeps centimetre resolution without f64 (none on a Cortex-M4F).
    pub fn to_global(&self, north_m: f32, east_m: f32) -> (i32, i32) {
        let lat_e7 = self.lat_e7 + libm::roundf(north_m / METRES_PER_E7) as i32;
        let dlon = libm::roundf(east_m / (METRES_PER_E7 * self.lon_scale(lat_e7))) as i32;
        (lat_e7, self.lon_e7 + dlon)
    }

    /// The local point (north, east, m) of a latitude and longitude (1e-7 degree): the
    /// inverse of [`Home::to_global`].
    pub fn to_local(&self, lat_e7: i32, lon_e7: i32) -> (f32, f32) {
        let north = (lat_e7.wrapping_sub(self.lat_e7)) as f32 * METRES_PER_E7;
        let east =
            (lon_e7.wrapping_sub(self.lon_e7)) as f32 * METRES_PER_E7 * self.lon_scale(lat_e7);
        (north, east)
    }
}

/// Who flies each vehicle, and where the map is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Profile {
    /// Recon (system 1) and jammer (system 2).
    pub autopilots: [Autopilot; 2],
    /// The map origin's geodetic position (used by profiles that send latitude/longitude).
    pub home: Home,
}

impl Profile {
    /// Both vehicles flown by `a`, default home.
    pub const fn both(a: Autopilot) -> Profile {
        Profile {
            autopilots: [a, a],
            home: Home {
                lat_e7: -353_632_610,
                lon_e7: 1_491_652_300,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn custom_modes_are_the_autopilots_encodings() {
        assert_eq!(px4::OFFBOARD, 393_216);
        assert_eq!(px4::POSCTL, 196_608);
        assert_eq!(px4::HOLD, 4 << 16 | 3 << 24);
        assert_eq!(px4::split(px4::HOLD), (4, 3));
        assert_eq!(Autopilot::ArduPlane.flight_mode(), 15);
        assert_eq!(Profile::both(Autopilot::Px4).home, Home::default());
    }

    #[test]
    fn home_round_trips_across_the_map() {
        let h = Home::default();
        for (n, e) in [
            (0.0, 0.0),
            (100_000.0, 0.0),
            (0.0, 100_000.0),
            (73_210.5, 12_345.6),
        ] {
            let (lat, lon) = h.to_global(n, e);
            let (n2, e2) = h.to_local(lat, lon);
            assert!(
                (n - n2).abs() < 0.05 && (e - e2).abs() < 0.05,
                "{n},{e} -> {n2},{e2}"
            );
        }
        // 100 km north is 0.8983 degree (ArduPilot's scaling factor).
        assert_eq!(h.to_global(100_000.0, 0.0).0 - h.lat_e7, 8_983_205);
        assert!(Home::from_deg(85.0, 0.0).is_err());
        assert!(Home::from_deg(f64::NAN, 0.0).is_err());
        assert_eq!(Home::from_deg(-35.363261, 149.16523), Ok(h));
    }
}
