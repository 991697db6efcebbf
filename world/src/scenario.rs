//! Scenarios: the named layouts of docs/spec.md section 1 (`paper-1` .. `paper-4`,
//! `random-N`) and scenario files (section 8), and drawing one episode's start from a seed.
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
//!   radar disc (checked with [`crate::path::shortest_path_to_ring`]).

use crate::files::{read_capped, FileError};
use crate::path::{shortest_path_to_ring, Disc};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::mission::{Uav, MAP_KM, RING_KM};
use runtime::threat::{ThreatMap, MAX_RADARS, SUPPRESSED_FACTOR};
use runtime::{MissionState, Vec2};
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
/// Scenario files larger than this are refused, bytes (1 MiB); at most one byte past the
/// cap is read (see [`read_capped`]). The spec's example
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
}

/// Why a scenario could not be had.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Not a known name and not a `.toml` path.
    #[error("unknown scenario `{0}`: expected paper-1..paper-4, random-N (N = 1..{MAX_RADARS}), or a path ending in .toml")]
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

    /// A named scenario (`paper-1` .. `paper-4`, `random-N`).
    pub fn by_name(name: &str) -> Result<Scenario, ScenarioError> {
        const P3: [(f32, f32); 3] = [(35.0, 40.0), (60.0, 30.0), (50.0, 65.0)];
        match name {
            "paper-1" => Ok(Self::paper(name, &[(50.0, 50.0)])),
            "paper-2" => Ok(Self::paper(name, &[(35.0, 40.0), (50.0, 65.0)])),
            "paper-3" => Ok(Self::paper(name, &P3)),
            "paper-4" => Ok(Self::paper(name, &[P3[0], P3[1], P3[2], (68.0, 52.0)])),
            _ => match name
                .strip_prefix("random-")
                .and_then(|n| n.parse::<usize>().ok())
            {
                Some(count) if (1..=MAX_RADARS).contains(&count) => Ok(Scenario {
                    name: name.to_string(),
                    layout: Layout::Random { count },
                    ..Scenario::default()
                }),
                _ => Err(ScenarioError::UnknownName(name.to_string())),
            },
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
        for (i, r) in file.radar.iter().enumerate() {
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
        })
    }

    /// The radars of episode `seed` (fixed ones, or the seeded random draw).
    pub fn radars_for(&self, rng: &mut ChaCha8Rng) -> Result<Vec<Radar>, ScenarioError> {
        match &self.layout {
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
        }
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
        shortest_path_to_ring(self.recon_start, &discs, self.target, RING_KM).is_some()
    }

    /// Draws episode `seed`: the layout (if random), then the jittered starts and headings.
    pub fn episode(&self, seed: u64) -> Result<Episode, ScenarioError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let radars = self.radars_for(&mut rng)?;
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
        let state = MissionState::new(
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
            self.target,
            threats,
        );
        Ok(Episode {
            seed,
            radars,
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
        }
    }
}

/// One drawn episode: its seed, its radars and its start state.
#[derive(Clone, Debug)]
pub struct Episode {
    /// The seed it was drawn from.
    pub seed: u64,
    /// The radars of this episode.
    pub radars: Vec<Radar>,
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
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct TargetFile {
    x_km: Option<f32>,
    y_km: Option<f32>,
    sam_radius_km: Option<f32>,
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
        for n in ["paper-5", "random-0", "random-9", "random-x", ""] {
            assert!(Scenario::resolve(n).is_err(), "{n}");
        }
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

    proptest::proptest! {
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
        let e = Scenario::from_file(Path::new("/dev/zero")).unwrap_err();
        assert!(matches!(e, ScenarioError::TooLarge { .. }), "{e:?}");
    }
}
