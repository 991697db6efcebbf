//! The `[airframe]` table of scenario and training-config files, and `--airframe` names:
//! from text to a validated [`runtime::Airframe`] (docs/spec.md section 2a).
//!
//! A table names a base airframe (`name = "paper"` or `"fixed-wing"`, default
//! `fixed-wing`) and may override any envelope value of a fixed-wing base, in the units a
//! person writes (degrees, seconds, m/s, m/s^2). The result is checked once
//! ([`runtime::Envelope::validate`]); afterwards the flight model trusts it.
//!
//! It does not fly anything ([`runtime::airframe`] does) nor choose between the CLI, the
//! config and the scenario (the trainer's commands do: CLI > config > scenario > `paper`).

use runtime::airframe::{Airframe, Envelope, EnvelopeError};
use serde::{Deserialize, Serialize};

/// Why an airframe could not be had.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AirframeError {
    /// Not `paper` or `fixed-wing`.
    #[error("unknown airframe `{0}`: expected paper or fixed-wing")]
    UnknownName(String),
    /// Envelope values given for `paper`, which has no envelope.
    #[error("[airframe]: name = \"paper\" takes no envelope values (eq. 1 has none)")]
    ValuesOnPaper,
    /// A custom envelope outside what the flight model accepts.
    #[error("[airframe]: {0}")]
    Envelope(EnvelopeError),
}

/// A named airframe (`paper`, `fixed-wing`), as `--airframe` takes it.
pub fn by_name(name: &str) -> Result<Airframe, AirframeError> {
    Airframe::from_name(name).ok_or_else(|| AirframeError::UnknownName(name.to_string()))
}

/// The `[airframe]` table (every field optional; see the module docs).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirframeTable {
    /// Base airframe: `paper` or `fixed-wing` (the default when the table is present).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Largest bank angle, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bank_max_deg: Option<f32>,
    /// Roll time constant, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_tau_s: Option<f32>,
    /// Largest roll rate, degrees per second.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_rate_max_deg_s: Option<f32>,
    /// Slowest airspeed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_min_mps: Option<f32>,
    /// Fastest airspeed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_max_mps: Option<f32>,
    /// Largest acceleration, m/s^2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_max_mps2: Option<f32>,
    /// Largest deceleration (positive), m/s^2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decel_max_mps2: Option<f32>,
}

impl AirframeTable {
    /// The table that names `name` and nothing else.
    pub fn named(name: &str) -> AirframeTable {
        AirframeTable {
            name: Some(name.to_string()),
            ..AirframeTable::default()
        }
    }

    /// The validated airframe the table describes.
    pub fn resolve(&self) -> Result<Airframe, AirframeError> {
        let base = by_name(self.name.as_deref().unwrap_or("fixed-wing"))?;
        let values = [
            self.bank_max_deg,
            self.roll_tau_s,
            self.roll_rate_max_deg_s,
            self.speed_min_mps,
            self.speed_max_mps,
            self.accel_max_mps2,
            self.decel_max_mps2,
        ];
        let Some(e) = base.envelope() else {
            return if values.iter().all(Option::is_none) {
                Ok(base)
            } else {
                Err(AirframeError::ValuesOnPaper)
            };
        };
        let e = Envelope {
            bank_max_rad: self.bank_max_deg.map_or(e.bank_max_rad, f32::to_radians),
            roll_tau_s: self.roll_tau_s.unwrap_or(e.roll_tau_s),
            roll_rate_max_rad_s: self
                .roll_rate_max_deg_s
                .map_or(e.roll_rate_max_rad_s, f32::to_radians),
            speed_min_mps: self.speed_min_mps.unwrap_or(e.speed_min_mps),
            speed_max_mps: self.speed_max_mps.unwrap_or(e.speed_max_mps),
            accel_max_mps2: self.accel_max_mps2.unwrap_or(e.accel_max_mps2),
            decel_max_mps2: self.decel_max_mps2.unwrap_or(e.decel_max_mps2),
        };
        e.validate().map_err(AirframeError::Envelope)?;
        Ok(Airframe::Envelope(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> AirframeTable {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn names_and_tables_resolve() {
        assert_eq!(by_name("paper"), Ok(Airframe::Paper));
        assert_eq!(by_name("fixed-wing"), Ok(Airframe::FIXED_WING));
        assert!(by_name("glider")
            .unwrap_err()
            .to_string()
            .contains("glider"));
        assert_eq!(table("").resolve(), Ok(Airframe::FIXED_WING));
        assert_eq!(table("name = \"paper\"").resolve(), Ok(Airframe::Paper));
        let a = table("bank_max_deg = 30.0\nspeed_min_mps = 60.0")
            .resolve()
            .unwrap();
        let e = a.envelope().unwrap();
        assert!((e.bank_max_rad - 30f32.to_radians()).abs() < 1e-7);
        assert_eq!(e.speed_min_mps, 60.0);
        assert_eq!(e.roll_tau_s, Envelope::FIXED_WING.roll_tau_s);
        assert_eq!(a.name(), "custom");
    }

    #[test]
    fn bad_tables_are_refused_with_the_reason() {
        assert_eq!(
            table("name = \"paper\"\nbank_max_deg = 30.0").resolve(),
            Err(AirframeError::ValuesOnPaper)
        );
        assert_eq!(
            table("bank_max_deg = 85.0").resolve(),
            Err(AirframeError::Envelope(EnvelopeError::BankMax))
        );
        assert!(toml::from_str::<AirframeTable>("bank = 1.0").is_err());
    }

    #[test]
    fn a_named_table_serialises_to_its_name_only() {
        let t = toml::to_string(&AirframeTable::named("fixed-wing")).unwrap();
        assert_eq!(t.trim(), "name = \"fixed-wing\"");
    }
}
