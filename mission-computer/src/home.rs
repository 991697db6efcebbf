//! The map's place on the earth: [`Home`], the latitude and longitude of the local frame's
//! origin (the map's south-west corner), and ArduPilot's flat-earth conversion between local
//! metres and 1e-7 degree.
//!
//! Profiles whose commands carry latitude/longitude (ArduPlane's `DO_REPOSITION`) use it;
//! it knows no autopilot and does no geodesy beyond that one conversion.

use libm::cosf;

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

impl Home {
    /// ArduPilot SITL's default location, CMAC (the default home).
    pub const CMAC: Home = Home {
        lat_e7: -353_632_610,
        lon_e7: 1_491_652_300,
    };
}

impl Default for Home {
    fn default() -> Self {
        Home::CMAC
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

#[cfg(test)]
mod tests {
    use super::*;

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
