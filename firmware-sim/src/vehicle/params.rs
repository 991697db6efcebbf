//! The simulated autopilot's parameters: the values the vehicle flies with, read and set by
//! a ground station with the MAVLink parameter protocol (`PARAM_REQUEST_LIST`,
//! `PARAM_REQUEST_READ`, `PARAM_SET`) under the names of the vehicle's autopilot. This file
//! is the mechanism (values, lookup, range checks); each autopilot's table of names, units
//! and ranges is in that autopilot's file (`super::px4::PARAMS`, `super::arduplane::PARAMS`;
//! docs/firmware-sim.md and docs/autopilots.md have the tables). Every parameter is used by
//! the vehicle; the defaults are the constants the vehicles flew with before the table
//! existed, so a run that sets nothing flies exactly as before.
//!
//! Values are `MAV_PARAM_TYPE_REAL32` on the wire, in the unit of the autopilot's parameter
//! (seconds, m/s, deg/s, deg); they are stored in SI units (the turn rate in rad/s, the roll
//! limit in rad) so that the defaults are bit-identical to the former constants. A
//! parameter whose default differs between autopilots (the roll limit: PX4 50 degrees,
//! ArduPlane 45) carries its own default in its table ([`ParamDef::defaulting`]).
//!
//! Which parameters a vehicle flies with depends on its airframe: the paper-era vehicle
//! uses the turn-rate limit (`FW_Y_RMAX`, kept for it alone: no fixed-wing autopilot
//! limits its turns that way), the fixed-wing vehicle the roll limit and the guidance
//! period and damping instead.

/// Which value of [`Params`] a parameter is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Setpoint-stream loss time, s.
    FailsafeS,
    /// Slowest airspeed, m/s.
    MinAirspeed,
    /// Fastest airspeed, m/s.
    MaxAirspeed,
    /// Turn-rate limit (wire unit deg/s, stored rad/s).
    MaxTurnRate,
    /// Cruise airspeed, m/s (ArduPlane: what GUIDED and CRUISE fly; DO_CHANGE_SPEED sets it).
    CruiseAirspeed,
    /// L1 period, s.
    L1Period,
    /// L1 damping ratio.
    L1Damping,
    /// Loiter radius, m.
    LoiterRadius,
    /// Roll (bank) limit (wire unit deg, stored rad): `FW_R_LIM`, `ROLL_LIMIT_DEG`.
    RollLimit,
    /// NPFG period, s (PX4's lateral guidance).
    NpfgPeriod,
    /// NPFG damping ratio.
    NpfgDamping,
}

/// One parameter of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamDef {
    /// MAVLink `param_id` (at most 16 characters).
    pub name: &'static str,
    /// Unit on the wire.
    pub unit: &'static str,
    /// Smallest accepted value (wire unit).
    pub min: f32,
    /// Largest accepted value (wire unit).
    pub max: f32,
    /// What it does in the simulated vehicle.
    pub meaning: &'static str,
    /// The value it is.
    pub field: Field,
    /// Its default in this table (wire unit), where it differs from [`DEFAULTS`].
    pub default: Option<f32>,
}

impl ParamDef {
    /// A parameter `name` (wire `unit`, accepted `min..=max`) that is `field`.
    pub const fn new(
        name: &'static str,
        unit: &'static str,
        min: f32,
        max: f32,
        field: Field,
        meaning: &'static str,
    ) -> ParamDef {
        ParamDef {
            name,
            unit,
            min,
            max,
            meaning,
            field,
            default: None,
        }
    }

    /// The same parameter with its own default `value` (wire unit) in this table.
    pub const fn defaulting(self, value: f32) -> ParamDef {
        ParamDef {
            default: Some(value),
            ..self
        }
    }
}

/// Why a `PARAM_SET` was refused.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// No parameter of that name.
    #[error("unknown parameter")]
    Unknown,
    /// Not a finite number, or outside the parameter's range.
    #[error("{value} outside {min}..{max}")]
    OutOfRange {
        /// The value asked for.
        value: f32,
        /// Range, wire unit.
        min: f32,
        /// Range, wire unit.
        max: f32,
    },
    /// The minimum airspeed would not be below the maximum.
    #[error("the minimum airspeed must stay below the maximum")]
    MinNotBelowMax,
}

/// The values the vehicle flies with (SI units), and the table that names them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// The names, units and ranges a ground station sees: the vehicle's autopilot's.
    table: &'static [ParamDef],
    /// COM_OF_LOSS_T, s (PX4 only).
    pub failsafe_s: f32,
    /// FW_AIRSPD_MIN / AIRSPEED_MIN, m/s.
    pub min_airspeed_mps: f32,
    /// FW_AIRSPD_MAX / AIRSPEED_MAX, m/s.
    pub max_airspeed_mps: f32,
    /// FW_Y_RMAX, rad/s (ArduPlane: the airframe's, fixed).
    pub max_turn_rate: f32,
    /// AIRSPEED_CRUISE, m/s (ArduPlane only).
    pub cruise_airspeed_mps: f32,
    /// NAVL1_PERIOD, s (ArduPlane only).
    pub l1_period_s: f32,
    /// NAVL1_DAMPING (ArduPlane only).
    pub l1_damping: f32,
    /// WP_LOITER_RAD, m (ArduPlane only).
    pub loiter_radius_m: f32,
    /// FW_R_LIM / ROLL_LIMIT_DEG, rad (fixed-wing vehicles only).
    pub roll_limit_rad: f32,
    /// NPFG_PERIOD, s (PX4 fixed-wing only).
    pub npfg_period_s: f32,
    /// NPFG_DAMPING (PX4 fixed-wing only).
    pub npfg_damping: f32,
}

/// The defaults: the values the vehicles flew with before the table existed (the
/// `crate::vehicle` constants are these); ArduPlane's cruise speed is the mission's start
/// speed, its L1 period and damping ArduPlane's defaults (17 s, 0.75), its loiter radius
/// ArduPlane's default 60 m, the roll limit ArduPlane's 45 degrees (PX4's table says 50),
/// NPFG's period and damping PX4's defaults (10 s, 0.7). Under no names: a vehicle names them with its autopilot's
/// table ([`Params::named`]).
pub const DEFAULTS: Params = Params {
    table: &[],
    failsafe_s: 3.0,
    min_airspeed_mps: 50.0,
    max_airspeed_mps: 200.0,
    max_turn_rate: 0.6,
    cruise_airspeed_mps: 125.0,
    l1_period_s: 17.0,
    l1_damping: 0.75,
    loiter_radius_m: 60.0,
    roll_limit_rad: 45.0 * std::f32::consts::PI / 180.0,
    npfg_period_s: 10.0,
    npfg_damping: 0.7,
};

impl Default for Params {
    fn default() -> Self {
        DEFAULTS
    }
}

impl Params {
    /// The defaults under the names of `table` (an autopilot's), with the table's own
    /// defaults where it has them.
    pub fn named(table: &'static [ParamDef]) -> Params {
        let mut p = Params { table, ..DEFAULTS };
        for d in table {
            if let Some(v) = d.default {
                p.put(d.field, v);
            }
        }
        p
    }

    /// The table a ground station sees.
    pub fn table(&self) -> &'static [ParamDef] {
        self.table
    }

    /// `param_count`.
    pub fn count(&self) -> u16 {
        self.table().len() as u16
    }

    /// The index of `name` in this table, if it is one of ours.
    pub fn index_of(&self, name: &str) -> Option<u16> {
        self.table()
            .iter()
            .position(|p| p.name == name)
            .map(|i| i as u16)
    }

    fn value(&self, f: Field) -> f32 {
        match f {
            Field::FailsafeS => self.failsafe_s,
            Field::MinAirspeed => self.min_airspeed_mps,
            Field::MaxAirspeed => self.max_airspeed_mps,
            Field::MaxTurnRate => self.max_turn_rate.to_degrees(),
            Field::CruiseAirspeed => self.cruise_airspeed_mps,
            Field::L1Period => self.l1_period_s,
            Field::L1Damping => self.l1_damping,
            Field::LoiterRadius => self.loiter_radius_m,
            Field::RollLimit => self.roll_limit_rad.to_degrees(),
            Field::NpfgPeriod => self.npfg_period_s,
            Field::NpfgDamping => self.npfg_damping,
        }
    }

    /// Stores `value` (wire unit) as field `f`, unchecked.
    fn put(&mut self, f: Field, value: f32) {
        match f {
            Field::FailsafeS => self.failsafe_s = value,
            Field::MinAirspeed => self.min_airspeed_mps = value,
            Field::MaxAirspeed => self.max_airspeed_mps = value,
            Field::MaxTurnRate => self.max_turn_rate = value.to_radians(),
            Field::CruiseAirspeed => self.cruise_airspeed_mps = value,
            Field::L1Period => self.l1_period_s = value,
            Field::L1Damping => self.l1_damping = value,
            Field::LoiterRadius => self.loiter_radius_m = value,
            Field::RollLimit => self.roll_limit_rad = value.to_radians(),
            Field::NpfgPeriod => self.npfg_period_s = value,
            Field::NpfgDamping => self.npfg_damping = value,
        }
    }

    /// The value of parameter `index` in its wire unit.
    pub fn get(&self, index: u16) -> Option<f32> {
        let d = self.table().get(usize::from(index))?;
        Some(self.value(d.field))
    }

    /// Sets parameter `name` to `value` (wire unit) if it is known, finite, in range and
    /// consistent with the others; otherwise nothing changes.
    pub fn set(&mut self, name: &str, value: f32) -> Result<u16, ParamError> {
        let i = self.index_of(name).ok_or(ParamError::Unknown)?;
        let def = self.table()[usize::from(i)];
        if !(value.is_finite() && (def.min..=def.max).contains(&value)) {
            return Err(ParamError::OutOfRange {
                value,
                min: def.min,
                max: def.max,
            });
        }
        let mut next = *self;
        next.put(def.field, value);
        if next.min_airspeed_mps >= next.max_airspeed_mps {
            return Err(ParamError::MinNotBelowMax);
        }
        *self = next;
        Ok(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{arduplane, px4, stack_of};
    use mission_computer::Autopilot;

    #[test]
    fn defaults_are_the_former_constants_and_in_range() {
        let p = Params::default();
        assert_eq!(p.failsafe_s, 3.0);
        assert_eq!((p.min_airspeed_mps, p.max_airspeed_mps), (50.0, 200.0));
        assert_eq!(p.max_turn_rate, 0.6);
        for &a in Autopilot::ALL {
            let p = Params::named(stack_of(a).params());
            for (i, d) in p.table().iter().enumerate() {
                let v = p.get(i as u16).unwrap();
                assert!((d.min..=d.max).contains(&v), "{} = {v}", d.name);
                assert!(d.name.len() <= 16);
            }
            assert_eq!(p.get(p.count()), None);
        }
        let ap = Params::named(&arduplane::PARAMS);
        assert_eq!(ap.index_of("NAVL1_PERIOD"), Some(3));
        assert_eq!(
            ap.index_of("FW_AIRSPD_MAX"),
            None,
            "PX4 names are not ArduPlane's"
        );
        assert!(
            p.table().is_empty() && p.get(0).is_none(),
            "the defaults name nothing"
        );
    }

    #[test]
    fn set_checks_range_name_and_consistency() {
        let mut p = Params::named(&px4::PARAMS);
        assert_eq!(p.set("FW_AIRSPD_MAX", 180.0), Ok(2));
        assert_eq!(p.max_airspeed_mps, 180.0);
        assert_eq!(p.set("FW_Y_RMAX", 20.0), Ok(3));
        assert!((p.max_turn_rate - 20f32.to_radians()).abs() < 1e-7);
        let before = p;
        assert_eq!(p.set("NOPE", 1.0), Err(ParamError::Unknown));
        assert!(matches!(
            p.set("COM_OF_LOSS_T", 100.0),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            p.set("COM_OF_LOSS_T", f32::NAN),
            Err(ParamError::OutOfRange { .. })
        ));
        assert_eq!(
            p.set("FW_AIRSPD_MIN", 190.0),
            Err(ParamError::MinNotBelowMax)
        );
        assert_eq!(p, before, "a refused set changes nothing");
    }
}
