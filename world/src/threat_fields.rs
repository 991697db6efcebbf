//! The scenario-file fields of threats that change in flight (docs/spec.md section 8):
//! `briefed`, `active_from_s`, `active_within_km` and the `relocate` table, read into
//! [`runtime::threat::ThreatRules`] with errors that name the field. It does not draw
//! layouts (that is [`crate::changing`]) and does not judge (`runtime::mission`).

use runtime::mission::MAP_KM;
use runtime::threat::{Activation, Relocation, ThreatRules};
use runtime::Vec2;
use serde::Deserialize;

/// The rules of a scenario's threats: the SAM site's, and the radars' by index (radars past
/// the end are briefed and static). The default changes nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct Changes {
    /// The SAM site's rules (it may only relocate).
    pub sam: ThreatRules,
    /// Per radar of the layout, in order.
    pub radars: Vec<ThreatRules>,
}

impl Default for Changes {
    fn default() -> Self {
        Changes {
            sam: ThreatRules::STATIC,
            radars: Vec::new(),
        }
    }
}

impl Changes {
    /// The rules of every threat in scene order (the SAM first), for `radars` radars.
    pub fn scene_rules(&self, radars: usize) -> Vec<ThreatRules> {
        let mut out = vec![self.sam];
        out.extend((0..radars).map(|i| self.radars.get(i).copied().unwrap_or(ThreatRules::STATIC)));
        out
    }

    /// Whether any threat changes.
    pub fn any(&self) -> bool {
        !self.sam.is_static() || self.radars.iter().any(|r| !r.is_static())
    }
}

/// A `relocate` table of a scenario file: a drive (`speed_mps`, optional `start_s`) or a
/// jump (`at_s`) to `(to_x_km, to_y_km)`.
#[derive(Deserialize, Clone, Copy, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RelocateFile {
    to_x_km: f32,
    to_y_km: f32,
    speed_mps: Option<f32>,
    start_s: Option<f32>,
    at_s: Option<f32>,
}

/// What is wrong with a field: its name, its value, what is allowed.
pub(crate) type FieldError = (String, String, &'static str);

/// The rules given by a threat's fields in a scenario file; `at` is its table's name
/// (`radar[2]`, `target`) for errors.
pub(crate) fn rules_of(
    at: &str,
    briefed: Option<bool>,
    active_from_s: Option<f32>,
    active_within_km: Option<f32>,
    relocate: Option<&RelocateFile>,
) -> Result<ThreatRules, FieldError> {
    let bad = |f: &str, v: f32, why| Err((format!("{at}.{f}"), v.to_string(), why));
    let activation = match (active_from_s, active_within_km) {
        (None, None) => Activation::Always,
        (Some(t), None) if t.is_finite() && t >= 0.0 => Activation::From { t_s: t },
        (Some(t), None) => return bad("active_from_s", t, "must be a time >= 0 s"),
        (None, Some(d)) if d.is_finite() && d > 0.0 => Activation::Within { km: d },
        (None, Some(d)) => return bad("active_within_km", d, "must be a positive number of km"),
        (Some(t), Some(_)) => {
            return bad(
                "active_from_s",
                t,
                "give active_from_s or active_within_km, not both",
            )
        }
    };
    let relocation = match relocate {
        None => Relocation::Fixed,
        Some(r) => {
            let to = Vec2::new(r.to_x_km, r.to_y_km);
            for (f, v) in [("to_x_km", r.to_x_km), ("to_y_km", r.to_y_km)] {
                if !(v.is_finite() && (0.0..=MAP_KM).contains(&v)) {
                    return bad(
                        &format!("relocate.{f}"),
                        v,
                        "must lie on the map, 0..=100 km",
                    );
                }
            }
            match (r.speed_mps, r.at_s) {
                (Some(v), None) => {
                    let start_s = r.start_s.unwrap_or(0.0);
                    if !(start_s.is_finite() && start_s >= 0.0) {
                        return bad("relocate.start_s", start_s, "must be a time >= 0 s");
                    }
                    Relocation::Path {
                        to,
                        speed_mps: v,
                        start_s,
                    }
                }
                (None, Some(t)) => {
                    if let Some(s) = r.start_s {
                        return bad(
                            "relocate.start_s",
                            s,
                            "belongs to a drive (speed_mps), not a jump (at_s)",
                        );
                    }
                    if !(t.is_finite() && t >= 0.0) {
                        return bad("relocate.at_s", t, "must be a time >= 0 s");
                    }
                    Relocation::Jump { to, at_s: t }
                }
                (Some(v), Some(_)) => {
                    return bad(
                        "relocate.speed_mps",
                        v,
                        "give speed_mps (a drive) or at_s (a jump), not both",
                    )
                }
                (None, None) => {
                    return bad(
                        "relocate.to_x_km",
                        r.to_x_km,
                        "needs speed_mps (a drive) or at_s (a jump)",
                    )
                }
            }
        }
    };
    let rules = ThreatRules {
        briefed: briefed.unwrap_or(true),
        activation,
        relocation,
    };
    if let Relocation::Path { speed_mps, .. } = relocation {
        if rules.check(false) == Err(runtime::threat::RulesError::Speed) {
            return bad(
                "relocate.speed_mps",
                speed_mps,
                "must be above 0 and at most 30 m/s",
            );
        }
    }
    Ok(rules)
}
