//! Scenarios: the named layouts of docs/spec.md section 1 (`paper-1` .. `paper-4`,
//! `random-N`) and scenario files (section 8), and drawing one episode's start from a seed.
//!
//! Threats that change in flight (`popup-N`, `mobile-N`, a file's `briefed`,
//! `active_from_s`, `active_within_km` and `relocate` fields) are [`crate::changing`]'s.
//!
//! # Random layouts (`random-N`)
//!
//! Each episode draws its own layout from its seed (ChaCha8, the episode's one stream, drawn
//! before the start jitter): every radar centre is uniform in `[25, 75] x [25, 75]` km with
//! the nominal 15 km radius. A layout is drawn again (from the same stream) when
//! - a radar disc comes within 3 km of either nominal start (so no jittered start, at most
//!   2 * sqrt 2 km away, can begin inside a disc);
//! - no point of the ring between the suppressed SAM radius and the ring radius lies
//!   outside every radar disc (the recon would have nowhere to dwell); or
//! - the recon has no path from its start to the ring that stays outside every nominal
//!   radar disc (checked with [`crate::path::ring_reachable`]: the answer of
//!   [`crate::path::shortest_path_to_ring`], usually without its search).

use crate::airframe::{AirframeError, AirframeTable};
use crate::files::{read_capped, FileError};
use crate::path::{ring_reachable, shortest_path_to_ring, Disc};
use crate::threat_fields::{rules_of, Changes, RelocateFile};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::mission::{Uav, MAP_KM, RING_KM};
use runtime::threat::{ThreatMap, ThreatScene, MAX_RADARS, SUPPRESSED_FACTOR};
use runtime::{Airframe, MissionState, Vec2};
use serde::Deserialize;
use std::path::Path;

/// Nominal radar radius, km.
pub const RADAR_RADIUS_KM: f32 = 15.0;
/// Random radar centres are drawn uniformly in `[RANDOM_MIN_KM, RANDOM_MAX_KM]^2`.
pub const RANDOM_MIN_KM: f32 = 25.0;
/// See [`RANDOM_MIN_KM`].
pub const RANDOM_MAX_KM: f32 = 75.0;
/// Random radar discs keep this clearance from the nominal starts, km.
pub const START_CLEARANCE_KM: f32 = 3.0;
/// Jittered starts closer than this are drawn again, km.
pub const MIN_START_SEPARATION_KM: f32 = 2.0;
/// Initial speed of both UAVs, m/s.
pub const INITIAL_SPEED_MPS: f32 = 125.0;
const MAX_LAYOUT_DRAWS: usize = 10_000;
/// Dense belts: centres lie this far along the axis from the recon's nominal start to the
/// target, km (from just clear of the starts to the reconnaissance ring's near edge).
pub const DENSE_ALONG_KM: (f32, f32) = (18.0, 60.0);
/// Dense belts: centres lie at most this far across the axis, either side, km.
pub const DENSE_HALF_WIDTH_KM: f32 = 25.0;
/// Dense belts: no two centres are closer than this, km.
pub const DENSE_MIN_SPACING_KM: f32 = 12.0;
/// Dense belts: the clearance the escorted route keeps outside each suppressed disc, km (the
/// classical planner's margin, `trainer::planner::MARGIN_KM`).
pub const DENSE_ESCORT_MARGIN_KM: f32 = 1.0;
/// Dense belts: the longest escorted route to the ring accepted, km (the straight line is
/// 60.6 km; at 200 m/s 70 km take 350 of the 500 steps, leaving time for the 90 s dwell,
/// the hold point 5 km inside the ring and waiting for the jammer).
pub const DENSE_MAX_ROUTE_KM: f32 = 70.0;
/// Dense belts: candidates drawn for one radar before the whole layout is drawn again.
pub const DENSE_CANDIDATES: usize = 1_000;
/// Scenario files larger than this are refused, bytes (1 MiB), from their size; at most
/// one byte past the cap is read (see [`read_capped`], which also refuses what is not a
/// regular file). The spec's example
/// is under 400 B and even [`MAX_RADARS`] radars with comments fit in a few KiB, so the cap
/// only ever stops mistakes and hostile inputs (`/dev/zero`, a pipe, a wrong multi-GB file)
/// from exhausting memory before the TOML parser sees them.
pub const MAX_SCENARIO_FILE_BYTES: u64 = 1 << 20;

/// One radar of a fixed layout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Radar {
    /// Centre, km.
    pub centre: Vec2,
    /// Nominal radius, km.
    pub radius_km: f32,
}

/// Where the radars stand.
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    /// The same radars every episode.
    Fixed(Vec<Radar>),
    /// `count` radars drawn per episode (see the module docs).
    Random {
        /// Number of radars.
        count: usize,
    },
    /// `count` radars packed into the belt, drawn per episode (see the module docs).
    Dense {
        /// Number of radars.
        count: usize,
    },
    /// `count` briefed belt radars and one or two unbriefed pop-ups, drawn per episode
    /// ([`crate::changing`]).
    Popup {
        /// Number of briefed radars.
        count: usize,
    },
    /// `count` belt radars and a SAM site that relocates once, drawn per episode
    /// ([`crate::changing`]).
    Mobile {
        /// Number of radars.
        count: usize,
    },
}

/// A mission scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Name used in reports (`paper-3`, `random-2`, or the file's `name`).
    pub name: String,
    /// The target, where the SAM site stands.
    pub target: Vec2,
    /// Nominal SAM radius, km.
    pub sam_radius_km: f32,
    /// Reconnaissance UAV start before jitter.
    pub recon_start: Vec2,
    /// Jammer start before jitter.
    pub jammer_start: Vec2,
    /// Start positions are jittered uniformly by up to this in x and in y, km.
    pub jitter_km: f32,
    /// Initial headings are jittered uniformly by up to this around the bearing to target, deg.
    pub jitter_heading_deg: f32,
    /// Radar layout.
    pub layout: Layout,
    /// How the UAVs fly (the file's `[airframe]` table; `paper` without one). A command's
    /// `--airframe` or a training config's `[airframe]` replaces it.
    pub airframe: Airframe,
    /// The rules of threats that change in flight (of a fixed layout; the `popup-N` and
    /// `mobile-N` families draw theirs per episode). The default changes nothing.
    pub changes: Changes,
}

/// Why a scenario could not be had.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Not a known name and not a `.toml` path.
    #[error("unknown scenario `{0}`: expected paper-1..paper-4, random-N, dense-N, mobile-N (N = 1..{MAX_RADARS}) or popup-N (N = 1..6), or a path ending in .toml")]
    UnknownName(String),
    /// The file could not be read.
    #[error("scenario file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file holds more than [`MAX_SCENARIO_FILE_BYTES`]; it was not read further.
    #[error("scenario file {path}: larger than the cap of {max_bytes} bytes, refused")]
    TooLarge {
        /// The file.
        path: String,
        /// The cap, bytes.
        max_bytes: u64,
    },
    /// The file is not UTF-8 text.
    #[error("scenario file {path}: not UTF-8 text: {source}")]
    NotText {
        /// The file.
        path: String,
        /// Where the first invalid byte is.
        source: std::string::FromUtf8Error,
    },
    /// The file is not valid TOML for a scenario (unknown key, wrong type, missing field).
    #[error("scenario file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What the TOML parser said, with the field and line.
        message: String,
    },
    /// The `[airframe]` table names no airframe or describes an envelope out of range.
    #[error("scenario file {path}: {source}")]
    Airframe {
        /// The file.
        path: String,
        /// What is wrong with the table.
        source: AirframeError,
    },
    /// A field has a value outside what the mission allows.
    #[error("scenario file {path}: field `{field}` = {value}: {why}")]
    Invalid {
        /// The file.
        path: String,
        /// The field, e.g. `radar[2].radius_km`.
        field: String,
        /// The value given.
        value: String,
        /// What is allowed.
        why: &'static str,
    },
    /// No acceptable random layout was found.
    #[error("scenario {0}: no acceptable random layout in {MAX_LAYOUT_DRAWS} draws")]
    NoLayout(String),
}

impl Scenario {
    fn paper(name: &str, radars: &[(f32, f32)]) -> Scenario {
        Scenario {
            name: name.to_string(),
            layout: Layout::Fixed(
                radars
                    .iter()
                    .map(|&(x, y)| Radar {
                        centre: Vec2::new(x, y),
                        radius_km: RADAR_RADIUS_KM,
                    })
                    .collect(),
            ),
            ..Scenario::default()
        }
    }

    /// A named scenario (`paper-1` .. `paper-4`, `random-N`, `dense-N`).
    pub fn by_name(name: &str) -> Result<Scenario, ScenarioError> {
        const P3: [(f32, f32); 3] = [(35.0, 40.0), (60.0, 30.0), (50.0, 65.0)];
        match name {
            "paper-1" => Ok(Self::paper(name, &[(50.0, 50.0)])),
            "paper-2" => Ok(Self::paper(name, &[(35.0, 40.0), (50.0, 65.0)])),
            "paper-3" => Ok(Self::paper(name, &P3)),
            "paper-4" => Ok(Self::paper(name, &[P3[0], P3[1], P3[2], (68.0, 52.0)])),
            _ => {
                let count = |prefix: &str| {
                    name.strip_prefix(prefix)
                        .filter(|n| n.bytes().all(|b| b.is_ascii_digit()))
                        .and_then(|n| n.parse::<usize>().ok())
                        .filter(|n| (1..=MAX_RADARS).contains(n))
                };
                let layout = if let Some(count) = count("random-") {
                    Layout::Random { count }
                } else if let Some(count) = count("dense-") {
                    Layout::Dense { count }
                } else if let Some(count) = count("popup-").filter(|n| *n + 2 <= MAX_RADARS) {
                    // Room for two pop-ups.
                    Layout::Popup { count }
                } else if let Some(count) = count("mobile-") {
                    Layout::Mobile { count }
                } else {
                    return Err(ScenarioError::UnknownName(name.to_string()));
                };
                Ok(Scenario {
                    name: name.to_string(),
                    layout,
                    ..Scenario::default()
                })
            }
        }
    }

    /// A name or a path ending in `.toml`, as every `--scenario` argument takes.
    pub fn resolve(arg: &str) -> Result<Scenario, ScenarioError> {
        if arg.ends_with(".toml") {
            Self::from_file(Path::new(arg))
        } else {
            Self::by_name(arg)
        }
    }

    /// Several scenarios: `mix:random-1..4` (a name with a count range), `mix:a,b,c`, or one
    /// name or file.
    pub fn resolve_set(arg: &str) -> Result<Vec<Scenario>, ScenarioError> {
        let Some(rest) = arg.strip_prefix("mix:") else {
            return Ok(vec![Self::resolve(arg)?]);
        };
        let mut out = Vec::new();
        for part in rest.split(',') {
            if let Some((stem, range)) = part.rsplit_once('-') {
                if let Some((lo, hi)) = range.split_once("..") {
                    let (lo, hi): (usize, usize) = match (lo.parse(), hi.parse()) {
                        (Ok(l), Ok(h)) if l <= h => (l, h),
                        _ => return Err(ScenarioError::UnknownName(part.to_string())),
                    };
                    for n in lo..=hi {
                        out.push(Self::by_name(&format!("{stem}-{n}"))?);
                    }
                    continue;
                }
            }
            out.push(Self::resolve(part)?);
        }
        if out.is_empty() {
            return Err(ScenarioError::UnknownName(arg.to_string()));
        }
        Ok(out)
    }

    /// Reads a scenario file (docs/spec.md section 8), at most
    /// [`MAX_SCENARIO_FILE_BYTES`] of it (larger files are refused, see [`read_capped`]).
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let shown = path.display().to_string();
        let bytes = read_capped(path, MAX_SCENARIO_FILE_BYTES).map_err(|e| match e {
            FileError::Read { source, .. } => ScenarioError::Read {
                path: shown.clone(),
                source,
            },
            FileError::TooLarge { max_bytes, .. } => ScenarioError::TooLarge {
                path: shown.clone(),
                max_bytes,
            },
        })?;
        let text = String::from_utf8(bytes).map_err(|source| ScenarioError::NotText {
            path: shown.clone(),
            source,
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::from_toml_str(&text, &shown, &stem)
    }

    /// Parses scenario TOML; `path` names the source in errors, `default_name` is used when
    /// the file gives no `name`.
    pub fn from_toml_str(
        text: &str,
        path: &str,
        default_name: &str,
    ) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.to_string(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })?;
        let d = Scenario::default();
        let invalid = |field: String, value: f32, why| ScenarioError::Invalid {
            path: path.to_string(),
            field,
            value: value.to_string(),
            why,
        };
        let in_map = |field: &str, v: f32| {
            if v.is_finite() && (0.0..=MAP_KM).contains(&v) {
                Ok(v)
            } else {
                Err(invalid(
                    field.to_string(),
                    v,
                    "must lie on the map, 0..=100 km",
                ))
            }
        };
        let positive = |field: &str, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(invalid(
                    field.to_string(),
                    v,
                    "must be a positive number of km",
                ))
            }
        };
        let target = file.target.unwrap_or_default();
        let recon = file.recon.unwrap_or_default();
        let jammer = file.jammer.unwrap_or_default();
        let start = file.start.unwrap_or_default();
        let point = |name: &str,
                     x: Option<f32>,
                     y: Option<f32>,
                     def: Vec2|
         -> Result<Vec2, ScenarioError> {
            Ok(Vec2::new(
                in_map(&format!("{name}.x_km"), x.unwrap_or(def.x))?,
                in_map(&format!("{name}.y_km"), y.unwrap_or(def.y))?,
            ))
        };
        let jitter_km = start.jitter_km.unwrap_or(d.jitter_km);
        if !(jitter_km.is_finite() && (0.0..=10.0).contains(&jitter_km)) {
            return Err(invalid(
                "start.jitter_km".into(),
                jitter_km,
                "must be between 0 and 10 km",
            ));
        }
        let jitter_heading_deg = start.jitter_heading_deg.unwrap_or(d.jitter_heading_deg);
        if !(jitter_heading_deg.is_finite() && (0.0..=180.0).contains(&jitter_heading_deg)) {
            return Err(invalid(
                "start.jitter_heading_deg".into(),
                jitter_heading_deg,
                "must be between 0 and 180 degrees",
            ));
        }
        if file.radar.len() > MAX_RADARS {
            return Err(invalid(
                "radar".into(),
                file.radar.len() as f32,
                "too many radars (at most 8)",
            ));
        }
        let mut radars = Vec::with_capacity(file.radar.len());
        let field =
            |(field, value, why): crate::threat_fields::FieldError| ScenarioError::Invalid {
                path: path.to_string(),
                field,
                value,
                why,
            };
        let mut changes = Changes {
            sam: rules_of("target", None, None, None, target.relocate.as_ref()).map_err(field)?,
            radars: Vec::new(),
        };
        for (i, r) in file.radar.iter().enumerate() {
            changes.radars.push(
                rules_of(
                    &format!("radar[{i}]"),
                    r.briefed,
                    r.active_from_s,
                    r.active_within_km,
                    r.relocate.as_ref(),
                )
                .map_err(field)?,
            );
            radars.push(Radar {
                centre: Vec2::new(
                    in_map(&format!("radar[{i}].x_km"), r.x_km)?,
                    in_map(&format!("radar[{i}].y_km"), r.y_km)?,
                ),
                radius_km: positive(
                    &format!("radar[{i}].radius_km"),
                    r.radius_km.unwrap_or(RADAR_RADIUS_KM),
                )?,
            });
        }
        Ok(Scenario {
            name: file.name.unwrap_or_else(|| default_name.to_string()),
            target: point("target", target.x_km, target.y_km, d.target)?,
            sam_radius_km: positive(
                "target.sam_radius_km",
                target.sam_radius_km.unwrap_or(d.sam_radius_km),
            )?,
            recon_start: point("recon", recon.x_km, recon.y_km, d.recon_start)?,
            jammer_start: point("jammer", jammer.x_km, jammer.y_km, d.jammer_start)?,
            jitter_km,
            jitter_heading_deg,
            layout: Layout::Fixed(radars),
            airframe: match &file.airframe {
                Some(t) => t.resolve().map_err(|source| ScenarioError::Airframe {
                    path: path.to_string(),
                    source,
                })?,
                None => Airframe::default(),
            },
            changes: if changes.any() {
                changes
            } else {
                Changes::default()
            },
        })
    }

    /// Flies every one of `scenarios` with `airframe`, when one is given (the command
    /// line's or a config's choice over the scenario files').
    pub fn fly_all_with<'a>(
        scenarios: impl IntoIterator<Item = &'a mut Scenario>,
        airframe: Option<Airframe>,
    ) {
        if let Some(a) = airframe {
            for s in scenarios {
                s.airframe = a;
            }
        }
    }

    /// The radars of an episode and their rules (the scenario's own, or the family's draw).
    pub fn threats_for(
        &self,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Vec<Radar>, Changes), ScenarioError> {
        match &self.layout {
            Layout::Popup { count } => self.popup_threats(*count, rng),
            Layout::Mobile { count } => self.mobile_threats(*count, rng),
            _ => Ok((self.radars_for(rng)?, self.changes.clone())),
        }
    }

    /// The radars of episode `seed` (fixed ones, or the seeded random draw; the briefed
    /// belt of `popup-N`, the belt of `mobile-N`).
    pub fn radars_for(&self, rng: &mut ChaCha8Rng) -> Result<Vec<Radar>, ScenarioError> {
        match &self.layout {
            Layout::Popup { count } | Layout::Mobile { count } => self.dense_radars(*count, rng),
            Layout::Fixed(r) => Ok(r.clone()),
            Layout::Random { count } => {
                for _ in 0..MAX_LAYOUT_DRAWS {
                    let radars: Vec<Radar> = (0..*count)
                        .map(|_| Radar {
                            centre: Vec2::new(
                                rng.gen_range(RANDOM_MIN_KM..=RANDOM_MAX_KM),
                                rng.gen_range(RANDOM_MIN_KM..=RANDOM_MAX_KM),
                            ),
                            radius_km: RADAR_RADIUS_KM,
                        })
                        .collect();
                    if self.layout_acceptable(&radars) {
                        return Ok(radars);
                    }
                }
                Err(ScenarioError::NoLayout(self.name.clone()))
            }
            Layout::Dense { count } => self.dense_radars(*count, rng),
        }
    }

    /// The frame of dense belts: origin the recon's nominal start, unit vectors along the
    /// axis to the target and across it (left of it).
    pub(crate) fn belt_frame(&self) -> (Vec2, Vec2, Vec2) {
        let axis = self.target - self.recon_start;
        let len = axis.norm();
        let u = if len > 0.0 {
            axis * (1.0 / len)
        } else {
            Vec2::new(1.0, 0.0)
        };
        (self.recon_start, u, Vec2::new(-u.y, u.x))
    }

    /// Where `p` lies in the belt frame: `(along, across)`, km.
    pub fn belt_coordinates(&self, p: Vec2) -> (f32, f32) {
        let (o, u, n) = self.belt_frame();
        let d = p - o;
        (d.dot(u), d.dot(n))
    }

    /// `count` radars of a dense belt drawn from `rng` (see the module docs).
    pub fn dense_radars(
        &self,
        count: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Radar>, ScenarioError> {
        let (o, u, n) = self.belt_frame();
        let metre = |v: f32| (v * 1000.0).round() / 1000.0;
        'layout: for _ in 0..MAX_LAYOUT_DRAWS {
            let mut radars: Vec<Radar> = Vec::with_capacity(count);
            for _ in 0..count {
                let mut placed = false;
                for _ in 0..DENSE_CANDIDATES {
                    let s = rng.gen_range(DENSE_ALONG_KM.0..=DENSE_ALONG_KM.1);
                    let c = rng.gen_range(-DENSE_HALF_WIDTH_KM..=DENSE_HALF_WIDTH_KM);
                    let p = o + u * s + n * c;
                    let centre = Vec2::new(metre(p.x), metre(p.y));
                    let on_map =
                        (0.0..=MAP_KM).contains(&centre.x) && (0.0..=MAP_KM).contains(&centre.y);
                    let spaced = radars
                        .iter()
                        .all(|r| r.centre.dist(centre) >= DENSE_MIN_SPACING_KM);
                    let clear = [self.recon_start, self.jammer_start]
                        .iter()
                        .all(|st| st.dist(centre) >= RADAR_RADIUS_KM + START_CLEARANCE_KM);
                    if on_map && spaced && clear {
                        radars.push(Radar {
                            centre,
                            radius_km: RADAR_RADIUS_KM,
                        });
                        placed = true;
                        break;
                    }
                }
                if !placed {
                    continue 'layout;
                }
            }
            if self.layout_acceptable(&radars) && self.escorted_route_fits(&radars) {
                return Ok(radars);
            }
        }
        Err(ScenarioError::NoLayout(self.name.clone()))
    }

    /// The length of the escorted route (see the module docs), km, if there is one.
    pub fn escorted_route_km(&self, radars: &[Radar]) -> Option<f32> {
        let discs: Vec<Disc> = radars
            .iter()
            .map(|r| Disc {
                centre: r.centre,
                radius_km: r.radius_km * SUPPRESSED_FACTOR + DENSE_ESCORT_MARGIN_KM,
            })
            .collect();
        shortest_path_to_ring(self.recon_start, &discs, self.target, RING_KM).map(|p| p.length_km)
    }

    fn escorted_route_fits(&self, radars: &[Radar]) -> bool {
        self.escorted_route_km(radars)
            .is_some_and(|l| l <= DENSE_MAX_ROUTE_KM)
    }

    /// Whether `radars` is a layout the dense-belt generator can give: every centre in the
    /// belt (within rounding to 1 m), no two closer than [`DENSE_MIN_SPACING_KM`],
    /// [`Scenario::layout_acceptable`] and an escorted route of at most
    /// [`DENSE_MAX_ROUTE_KM`].
    pub fn dense_acceptable(&self, radars: &[Radar]) -> bool {
        let tol = 1e-3;
        let in_belt = radars.iter().all(|r| {
            let (s, c) = self.belt_coordinates(r.centre);
            r.radius_km == RADAR_RADIUS_KM
                && s >= DENSE_ALONG_KM.0 - tol
                && s <= DENSE_ALONG_KM.1 + tol
                && c.abs() <= DENSE_HALF_WIDTH_KM + tol
        });
        let spaced = radars.iter().enumerate().all(|(i, a)| {
            radars[i + 1..]
                .iter()
                .all(|b| a.centre.dist(b.centre) >= DENSE_MIN_SPACING_KM)
        });
        in_belt && spaced && self.layout_acceptable(radars) && self.escorted_route_fits(radars)
    }

    /// The acceptance test of random layouts (see the module docs).
    pub fn layout_acceptable(&self, radars: &[Radar]) -> bool {
        let clear_of_starts = radars.iter().all(|r| {
            [self.recon_start, self.jammer_start]
                .iter()
                .all(|s| s.dist(r.centre) >= r.radius_km + START_CLEARANCE_KM)
        });
        if !clear_of_starts {
            return false;
        }
        let inner = self.sam_radius_km * SUPPRESSED_FACTOR;
        let dwell_point_exists = (0..72).any(|k| {
            let dir = Vec2::from_heading(k as f32 * 5f32.to_radians());
            [0.25f32, 0.5, 0.75].iter().any(|f| {
                let p = self.target + dir * (inner + f * (RING_KM - inner));
                radars.iter().all(|r| p.dist(r.centre) >= r.radius_km)
            })
        });
        if !dwell_point_exists {
            return false;
        }
        let discs: Vec<Disc> = radars
            .iter()
            .map(|r| Disc {
                centre: r.centre,
                radius_km: r.radius_km,
            })
            .collect();
        ring_reachable(self.recon_start, &discs, self.target, RING_KM)
    }

    /// Draws episode `seed`: the layout (if random), then the jittered starts and headings.
    pub fn episode(&self, seed: u64) -> Result<Episode, ScenarioError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (radars, changes) = self.threats_for(&mut rng)?;
        let jitter = |rng: &mut ChaCha8Rng, p: Vec2| {
            if self.jitter_km > 0.0 {
                let j = self.jitter_km;
                Vec2::new(p.x + rng.gen_range(-j..=j), p.y + rng.gen_range(-j..=j))
            } else {
                p
            }
        };
        let (mut recon, mut jammer);
        let mut draws = 0;
        loop {
            recon = jitter(&mut rng, self.recon_start);
            jammer = jitter(&mut rng, self.jammer_start);
            draws += 1;
            if recon.dist(jammer) >= MIN_START_SEPARATION_KM
                || self.jitter_km == 0.0
                || draws > 1000
            {
                break;
            }
        }
        let heading = |rng: &mut ChaCha8Rng, p: Vec2| {
            let base = (self.target - p).heading();
            if self.jitter_heading_deg > 0.0 {
                let j = self.jitter_heading_deg.to_radians();
                runtime::geometry::wrap_angle(base + rng.gen_range(-j..=j))
            } else {
                base
            }
        };
        let recon_psi = heading(&mut rng, recon);
        let jammer_psi = heading(&mut rng, jammer);
        let mut threats = ThreatMap::new(self.target, self.sam_radius_km)
            .map_err(|_| ScenarioError::UnknownName(self.name.clone()))?;
        for r in &radars {
            threats
                .push_radar(r.centre, r.radius_km)
                .map_err(|_| ScenarioError::UnknownName(self.name.clone()))?;
        }
        let (recon, jammer) = (
            Uav {
                pos: recon,
                psi: recon_psi,
                speed_mps: INITIAL_SPEED_MPS,
            },
            Uav {
                pos: jammer,
                psi: jammer_psi,
                speed_mps: INITIAL_SPEED_MPS,
            },
        );
        let (scene, state) = if changes.any() {
            let scene = ThreatScene::new(threats, &changes.scene_rules(radars.len()))
                .map_err(|_| ScenarioError::UnknownName(self.name.clone()))?;
            let state = MissionState::start_in(recon, jammer, &scene);
            (scene, state)
        } else {
            let state = MissionState::new(recon, jammer, self.target, threats.clone());
            (ThreatScene::fixed(threats), state)
        };
        Ok(Episode {
            seed,
            radars,
            changes,
            scene,
            state,
        })
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "default".into(),
            target: Vec2::new(80.0, 80.0),
            sam_radius_km: 20.0,
            recon_start: Vec2::new(23.0, 23.0),
            jammer_start: Vec2::new(20.0, 20.0),
            jitter_km: 2.0,
            jitter_heading_deg: 30.0,
            layout: Layout::Fixed(Vec::new()),
            airframe: Airframe::default(),
            changes: Changes::default(),
        }
    }
}

/// One drawn episode: its seed, its radars and its start state.
#[derive(Clone, Debug)]
pub struct Episode {
    /// The seed it was drawn from.
    pub seed: u64,
    /// The radars of this episode (every one, briefed or not, at its start centre).
    pub radars: Vec<Radar>,
    /// Their rules (and the SAM site's).
    pub changes: Changes,
    /// The threats with their rules: what the judge flies (the truth).
    pub scene: ThreatScene,
    /// The mission at its start.
    pub state: MissionState,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Option<String>,
    target: Option<TargetFile>,
    recon: Option<PointFile>,
    jammer: Option<PointFile>,
    start: Option<StartFile>,
    #[serde(default)]
    radar: Vec<RadarFile>,
    airframe: Option<AirframeTable>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct TargetFile {
    x_km: Option<f32>,
    y_km: Option<f32>,
    sam_radius_km: Option<f32>,
    relocate: Option<RelocateFile>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct PointFile {
    x_km: Option<f32>,
    y_km: Option<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct StartFile {
    jitter_km: Option<f32>,
    jitter_heading_deg: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RadarFile {
    x_km: f32,
    y_km: f32,
    radius_km: Option<f32>,
    briefed: Option<bool>,
    active_from_s: Option<f32>,
    active_within_km: Option<f32>,
    relocate: Option<RelocateFile>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC_EXAMPLE: &str = r#"
name = "my-layout"
[target]
x_km = 80.0
y_km = 80.0
sam_radius_km = 20.0
[recon]
x_km = 23.0
y_km = 23.0
[jammer]
x_km = 20.0
y_km = 20.0
[start]
jitter_km = 2.0
jitter_heading_deg = 30.0
[[radar]]
x_km = 35.0
y_km = 40.0
radius_km = 15.0
[[radar]]
x_km = 60.0
y_km = 30.0
radius_km = 15.0
"#;

    #[test]
    fn spec_example_file_parses_to_the_paper_geometry() {
        let s = Scenario::from_toml_str(SPEC_EXAMPLE, "x.toml", "x").unwrap();
        assert_eq!(s.name, "my-layout");
        let Layout::Fixed(r) = &s.layout else {
            panic!()
        };
        assert_eq!(r.len(), 2);
        assert_eq!(r[1].centre, Vec2::new(60.0, 30.0));
        assert_eq!(s.target, Vec2::new(80.0, 80.0));
    }

    #[test]
    fn empty_file_takes_every_default() {
        let s = Scenario::from_toml_str("", "e.toml", "e").unwrap();
        assert_eq!(
            s,
            Scenario {
                name: "e".into(),
                ..Scenario::default()
            }
        );
    }

    #[test]
    fn an_airframe_table_selects_the_envelope() {
        let s =
            Scenario::from_toml_str("[airframe]\nname = \"fixed-wing\"", "a.toml", "a").unwrap();
        assert_eq!(s.airframe, Airframe::FIXED_WING);
        let s = Scenario::from_toml_str("[airframe]\nbank_max_deg = 30.0", "a.toml", "a").unwrap();
        assert_eq!(s.airframe.name(), "custom");
        assert_eq!(
            Scenario::by_name("paper-3").unwrap().airframe,
            Airframe::FIXED_WING
        );
        let e = err("[airframe]\nname = \"glider\"");
        assert!(e.contains("bad.toml") && e.contains("glider"), "{e}");
        let e = err("[airframe]\nroll_tau_s = 0.0");
        assert!(e.contains("roll_tau_s"), "{e}");
    }

    fn err(text: &str) -> String {
        Scenario::from_toml_str(text, "bad.toml", "bad")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_files_give_errors_naming_file_and_field() {
        let e = err("[target]\nx_km = 80.0\ncolour = 3\n");
        assert!(e.contains("bad.toml") && e.contains("colour"), "{e}");
        let e = err("[[radar]]\nx_km = 35.0\n");
        assert!(e.contains("bad.toml") && e.contains("y_km"), "{e}");
        let e = err("[[radar]]\nx_km = 35.0\ny_km = 40.0\nradius_km = -3.0\n");
        assert!(e.contains("radar[0].radius_km") && e.contains("-3"), "{e}");
        let e = err("[recon]\nx_km = 123.0\n");
        assert!(e.contains("recon.x_km") && e.contains("123"), "{e}");
        let e = err("[target]\nx_km = \"east\"\n");
        assert!(e.contains("bad.toml") && e.contains("x_km"), "{e}");
        let e = err("[start]\njitter_km = nan\n");
        assert!(e.contains("start.jitter_km"), "{e}");
        let e = err("this is not toml");
        assert!(e.contains("bad.toml"), "{e}");
    }

    #[test]
    fn names_resolve_and_unknown_names_are_errors() {
        for n in [
            "paper-1", "paper-2", "paper-3", "paper-4", "random-1", "random-8",
        ] {
            assert_eq!(Scenario::resolve(n).unwrap().name, n);
        }
        for n in ["dense-1", "dense-8"] {
            assert_eq!(Scenario::resolve(n).unwrap().name, n);
        }
        for n in [
            "paper-5",
            "random-0",
            "random-9",
            "random-x",
            "",
            "dense-0",
            "dense-9",
            "dense-+3",
            "dense-",
            "dense-03x",
        ] {
            assert!(Scenario::resolve(n).is_err(), "{n}");
        }
        let dense = Scenario::resolve_set("mix:dense-1..8").unwrap();
        assert_eq!(dense.len(), 8);
        assert!(dense
            .iter()
            .enumerate()
            .all(|(i, s)| s.layout == Layout::Dense { count: i + 1 }));
        let e = Scenario::resolve("dense-9").unwrap_err().to_string();
        assert!(e.contains("dense-N"), "{e}");
        let set = Scenario::resolve_set("mix:random-1..4").unwrap();
        assert_eq!(
            set.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
            ["random-1", "random-2", "random-3", "random-4"]
        );
        assert_eq!(
            Scenario::resolve_set("mix:paper-1,paper-3").unwrap().len(),
            2
        );
        assert!(Scenario::resolve_set("mix:random-4..1").is_err());
    }

    #[test]
    fn jitter_stays_in_bounds_and_is_seeded() {
        let s = Scenario::by_name("paper-3").unwrap();
        for seed in 0..500 {
            let e = s.episode(seed).unwrap();
            let (r, j) = (e.state.recon, e.state.jammer);
            assert!((r.pos.x - 23.0).abs() <= 2.0 && (r.pos.y - 23.0).abs() <= 2.0);
            assert!((j.pos.x - 20.0).abs() <= 2.0 && (j.pos.y - 20.0).abs() <= 2.0);
            assert!(r.pos.dist(j.pos) >= MIN_START_SEPARATION_KM);
            let off = runtime::geometry::wrap_angle(r.psi - (s.target - r.pos).heading());
            assert!(off.abs() <= 30f32.to_radians() + 1e-5);
            assert_eq!(e.state, s.episode(seed).unwrap().state);
        }
        assert_ne!(s.episode(1).unwrap().state, s.episode(2).unwrap().state);
    }

    #[test]
    fn zero_jitter_gives_exact_starts() {
        let s = Scenario {
            jitter_km: 0.0,
            jitter_heading_deg: 0.0,
            ..Scenario::by_name("paper-3").unwrap()
        };
        let e = s.episode(7).unwrap();
        assert_eq!(e.state.recon.pos, Vec2::new(23.0, 23.0));
        assert!((e.state.recon.psi - core::f32::consts::FRAC_PI_4).abs() < 1e-6);
    }

    /// FNV-1a over the bits of every drawn episode's radars and start state.
    fn episode_hash(names: &[&str], seeds: core::ops::Range<u64>) -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        let mut eat = |v: f32| {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
            }
        };
        for name in names {
            let s = Scenario::by_name(name).unwrap();
            for seed in seeds.clone() {
                let e = s.episode(seed).unwrap();
                for r in &e.radars {
                    eat(r.centre.x);
                    eat(r.centre.y);
                    eat(r.radius_km);
                }
                for u in [&e.state.recon, &e.state.jammer] {
                    eat(u.pos.x);
                    eat(u.pos.y);
                    eat(u.psi);
                }
            }
        }
        h
    }

    #[test]
    fn drawn_episodes_are_the_recorded_ones() {
        // Hashes recorded before the solvability pre-check existed: the layouts (and the
        // starts drawn after them from the same stream) of these seeds must never change.
        let random = [
            "random-1", "random-2", "random-3", "random-4", "random-6", "random-8",
        ];
        let dense = ["dense-2", "dense-4", "dense-8"];
        let (r, d) = (episode_hash(&random, 0..300), episode_hash(&dense, 0..40));
        assert_eq!((r, d), (0xfeaf_0b32_4d37_66c8, 0xcb60_7786_19c1_1fee));
    }

    #[test]
    fn random_layouts_are_acceptable_and_seeded() {
        for n in 1..=4 {
            let s = Scenario::by_name(&format!("random-{n}")).unwrap();
            for seed in 0..50 {
                let e = s.episode(seed).unwrap();
                assert_eq!(e.radars.len(), n);
                assert!(s.layout_acceptable(&e.radars));
                for r in &e.radars {
                    assert!((RANDOM_MIN_KM..=RANDOM_MAX_KM).contains(&r.centre.x));
                    assert!(r.centre.dist(e.state.recon.pos) > r.radius_km);
                    assert!(r.centre.dist(e.state.jammer.pos) > r.radius_km);
                }
                assert_eq!(e.radars, s.episode(seed).unwrap().radars);
            }
        }
    }

    /// The smallest distance between two radars' centres (infinity for fewer than two).
    fn min_spacing(radars: &[Radar]) -> f32 {
        let mut m = f32::INFINITY;
        for (i, a) in radars.iter().enumerate() {
            for b in &radars[i + 1..] {
                m = m.min(a.centre.dist(b.centre));
            }
        }
        m
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        #[test]
        fn dense_layouts_are_spaced_in_the_belt_solvable_and_seeded(
            count in 1usize..=MAX_RADARS, seed in proptest::num::u64::ANY,
        ) {
            let s = Scenario::by_name(&format!("dense-{count}")).unwrap();
            let e = s.episode(seed).unwrap();
            proptest::prop_assert_eq!(e.radars.len(), count);
            proptest::prop_assert!(min_spacing(&e.radars) >= DENSE_MIN_SPACING_KM);
            for r in &e.radars {
                let (along, across) = s.belt_coordinates(r.centre);
                proptest::prop_assert!(
                    (DENSE_ALONG_KM.0 - 1e-3..=DENSE_ALONG_KM.1 + 1e-3).contains(&along),
                    "along {along}"
                );
                proptest::prop_assert!(across.abs() <= DENSE_HALF_WIDTH_KM + 1e-3, "across {across}");
                // On whole metres.
                for v in [r.centre.x, r.centre.y] {
                    proptest::prop_assert_eq!((v * 1000.0).round() / 1000.0, v);
                }
                proptest::prop_assert!(r.centre.dist(e.state.recon.pos) > r.radius_km);
                proptest::prop_assert!(r.centre.dist(e.state.jammer.pos) > r.radius_km);
            }
            // Solvable: the recon has a path to the ring outside every nominal disc (so the
            // planner, which keeps 1 km outside the suppressed discs, has one too).
            let discs: Vec<Disc> = e.radars.iter().map(|r| Disc { centre: r.centre, radius_km: r.radius_km }).collect();
            proptest::prop_assert!(shortest_path_to_ring(s.recon_start, &discs, s.target, RING_KM).is_some());
            let route = s.escorted_route_km(&e.radars);
            proptest::prop_assert!(route.is_some_and(|l| l <= DENSE_MAX_ROUTE_KM), "{route:?}");
            proptest::prop_assert!(s.dense_acceptable(&e.radars));
            // Seeded: the same seed, the same episode; the layout is drawn first, like random-N.
            let again = s.episode(seed).unwrap();
            proptest::prop_assert_eq!(&e.radars, &again.radars);
            proptest::prop_assert_eq!(e.state, again.state);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            proptest::prop_assert_eq!(s.radars_for(&mut rng).unwrap(), e.radars);
        }

        #[test]
        fn arbitrary_text_never_panics_the_parser(text in ".{0,200}") {
            let _ = Scenario::from_toml_str(&text, "fuzz.toml", "fuzz");
        }

        #[test]
        fn arbitrary_numbers_are_accepted_only_when_valid(
            x in proptest::num::f32::ANY, y in proptest::num::f32::ANY, r in proptest::num::f32::ANY,
        ) {
            let text = format!("[[radar]]\nx_km = {x:?}\ny_km = {y:?}\nradius_km = {r:?}\n");
            if let Ok(s) = Scenario::from_toml_str(&text, "p.toml", "p") {
                let Layout::Fixed(radars) = s.layout else { panic!("file layouts are fixed") };
                let radar = radars[0];
                proptest::prop_assert!((0.0..=100.0).contains(&radar.centre.x));
                proptest::prop_assert!(radar.radius_km > 0.0 && radar.radius_km.is_finite());
            }
        }
    }

    #[test]
    fn dense_belts_are_denser_than_random_layouts_and_leave_narrow_gaps() {
        // What the family is for: at 6 radars most layouts have two radars whose suppressed
        // discs (7.5 km) leave a gap of at most 2 km, and random-6 has overlapping discs that
        // dense-6 never has.
        let (dense, random) = (
            Scenario::by_name("dense-6").unwrap(),
            Scenario::by_name("random-6").unwrap(),
        );
        let mut narrow = 0;
        let mut random_close = 0;
        for seed in 0..40 {
            let d = dense.episode(seed).unwrap().radars;
            let gaps = d.iter().enumerate().any(|(i, a)| {
                d[i + 1..]
                    .iter()
                    .any(|b| (15.0..=17.0).contains(&a.centre.dist(b.centre)))
            });
            narrow += gaps as u32;
            random_close +=
                (min_spacing(&random.episode(seed).unwrap().radars) < DENSE_MIN_SPACING_KM) as u32;
            assert!(min_spacing(&d) >= DENSE_MIN_SPACING_KM);
        }
        assert!(
            narrow >= 10,
            "{narrow} of 40 dense-6 layouts have a 0-2 km gap"
        );
        assert!(random_close >= 10, "{random_close}");
        // dense-N and random-N are different families from the same seed.
        assert_ne!(
            Scenario::by_name("dense-3")
                .unwrap()
                .episode(5)
                .unwrap()
                .radars,
            Scenario::by_name("random-3")
                .unwrap()
                .episode(5)
                .unwrap()
                .radars
        );
    }

    #[test]
    fn layouts_that_wall_off_the_ring_are_rejected() {
        let s = Scenario::default();
        // A wall of overlapping discs across the whole map between start and target.
        let wall: Vec<Radar> = (0..8)
            .map(|i| Radar {
                centre: Vec2::new(100.0 - i as f32 * 14.0, i as f32 * 14.0),
                radius_km: 15.0,
            })
            .collect();
        assert!(!s.layout_acceptable(&wall));
        // A disc over a start.
        assert!(!s.layout_acceptable(&[Radar {
            centre: Vec2::new(30.0, 30.0),
            radius_km: 15.0
        }]));
        assert!(s.layout_acceptable(&[Radar {
            centre: Vec2::new(50.0, 50.0),
            radius_km: 15.0
        }]));
    }

    #[test]
    fn scenario_files_over_the_cap_are_refused_with_file_and_cap() {
        let dir = std::env::temp_dir().join(format!("world-scenario-{}", std::process::id()));
        let p = dir.join("huge.toml");
        // Valid TOML (comment lines), one byte over the cap.
        let mut text = vec![b'#'; MAX_SCENARIO_FILE_BYTES as usize];
        text.push(b'\n');
        crate::files::write_atomic(&p, &text).unwrap();
        let e = Scenario::from_file(&p).unwrap_err();
        assert!(matches!(e, ScenarioError::TooLarge { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(
            msg.contains("huge.toml") && msg.contains("1048576"),
            "{msg}"
        );
        // At the cap exactly it is read (and, being all comment, gives the defaults).
        text.pop();
        crate::files::write_atomic(&p, &text).unwrap();
        assert_eq!(Scenario::from_file(&p).unwrap().name, "huge");
        // Not UTF-8: named as such.
        crate::files::write_atomic(&p, b"name = \"\xff\"").unwrap();
        let e = Scenario::from_file(&p).unwrap_err();
        assert!(matches!(e, ScenarioError::NotText { .. }), "{e:?}");
        std::fs::remove_file(&p).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn dev_zero_as_a_scenario_file_is_refused_not_read_forever() {
        // Refused before any read: a device is not a scenario file (world::files).
        let e = Scenario::from_file(Path::new("/dev/zero")).unwrap_err();
        assert!(
            matches!(&e, ScenarioError::Read { source, .. } if source.kind() == std::io::ErrorKind::InvalidInput),
            "{e:?}"
        );
        assert!(e.to_string().contains("not a regular file"), "{e}");
    }
}
