//! The reward of docs/spec.md section 6 (paper section 3.3.2), with its constants in a TOML config.
//!
//! Four terms, each clipped to `[-1, 1]`, weighted by `w1..w4`, plus a terminal bonus or
//! penalty:
//!
//! 1. approach. Paper form (eq. 9-10): `clip(exp(-alpha (d_rt + d_jt)), 0, 1) - c`.
//!    Shaped form: the potential difference `(Phi(s') - Phi(s))` with
//!    `Phi = -(max(d_rt - ring, 0) + max(d_jt - standoff, 0)) / (2 * 0.2 km)`, i.e. +1 when
//!    both UAVs close at full speed, minus the same time cost `c`. Potential-based shaping
//!    leaves the optimal policy unchanged (Ng et al. 1999) and does not reward hovering near
//!    the target the way the paper's absolute form does.
//! 2. radar avoidance (eq. 11): `-clip(exp(-beta d_min), 0, 1)`, `d_min` the recon's smallest
//!    range reading in km (0 inside a threat, so -1 there).
//! 3. loiter (eq. 12): `1 - d_rt / 100 km` inside the ring while unexposed; `-1` while the
//!    recon is inside the SAM's effective radius; 0 elsewhere.
//! 4. collision avoidance (eq. 13): `-clip((d_s - d_r) / d_s, 0, 1)`.
//!
//! Terminal: `+success_bonus` on success, `-failure_penalty` on every other termination;
//! nothing on a timeout (a truncation: the learner bootstraps from the value there).

use runtime::mission::{MissionState, StepEvents, MAP_KM, RING_KM};
use runtime::{Observation, Outcome};
use serde::{Deserialize, Serialize};

/// Which approach term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ApproachForm {
    /// The paper's absolute form, eq. 9-10.
    Paper,
    /// Potential-based progress toward the ring (recon) and the stand-off (jammer).
    Shaped,
}

/// Reward constants. Defaults in [`RewardConfig::default`], each with its reason.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Approach term form: `shaped` (the default, the form that trains) or `paper`.
    pub approach: ApproachForm,
    /// Weight of the approach term.
    pub w1: f32,
    /// Weight of the radar-avoidance term.
    pub w2: f32,
    /// Weight of the loiter term.
    pub w3: f32,
    /// Weight of the collision-avoidance term.
    pub w4: f32,
    /// Paper approach decay per km of `d_rt + d_jt`.
    pub alpha: f32,
    /// Time cost per step (the paper's `r_p = -c`).
    pub c: f32,
    /// Radar-avoidance decay per km of `d_min`.
    pub beta: f32,
    /// Separation at which the collision term starts, km (`d_s`).
    pub safe_separation_km: f32,
    /// Jammer stand-off distance from the target in the shaped form, km.
    pub jammer_standoff_km: f32,
    /// Bonus on success.
    pub success_bonus: f32,
    /// Penalty on any failure (not on timeout).
    pub failure_penalty: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            // The form that trains: the paper's absolute form (`paper`, still selectable)
            // learns to hover safely and completes no mission (0 % MCR on paper-3 in 300k
            // steps, docs/training.md); the potential-shaped form reaches >= 90 %.
            approach: ApproachForm::Shaped,
            // Equal weights: the paper gives no values.
            w1: 1.0,
            w2: 1.0,
            w3: 1.0,
            w4: 1.0,
            // d_rt + d_jt runs from about 160 km at the start to about 40 km on station:
            // exp(-0.02 x) spans 0.04 .. 0.45, a usable gradient over the whole flight.
            alpha: 0.02,
            // Small against the approach term so that waiting is discouraged but not panicked.
            c: 0.1,
            // exp(-0.5 d_min): -0.37 at 2 km from a boundary, -0.08 at 5 km, -1 inside.
            beta: 0.5,
            // SPEC: the collision-avoidance reward starts at 3 km.
            safe_separation_km: 3.0,
            // Within the 25 km jamming range of the SAM, outside its suppressed 10 km.
            jammer_standoff_km: 18.0,
            // Comparable to the dwell reward summed over 90 steps, so success dominates.
            success_bonus: 50.0,
            // Failing must cost more than any shaped gain collected before it.
            failure_penalty: 50.0,
        }
    }
}

/// A reward constant outside its range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("config: `reward.{field}` = {value}: must be finite and in [{lo}, {hi}]")]
pub struct RewardError {
    /// The key.
    pub field: &'static str,
    /// The value given.
    pub value: f32,
    /// Smallest allowed.
    pub lo: f32,
    /// Largest allowed.
    pub hi: f32,
}

impl RewardConfig {
    /// Checks every constant: finite and in a range where the returns stay finite (a
    /// weight of 1e38 would overflow an episode's sum to infinity and train on NaN).
    pub fn validate(&self) -> Result<(), RewardError> {
        for (field, value, lo, hi) in [
            ("w1", self.w1, 0.0, 100.0),
            ("w2", self.w2, 0.0, 100.0),
            ("w3", self.w3, 0.0, 100.0),
            ("w4", self.w4, 0.0, 100.0),
            ("alpha", self.alpha, 0.0, 10.0),
            ("c", self.c, 0.0, 10.0),
            ("beta", self.beta, 0.0, 10.0),
            ("safe_separation_km", self.safe_separation_km, 0.5, 50.0),
            ("jammer_standoff_km", self.jammer_standoff_km, 0.0, 100.0),
            ("success_bonus", self.success_bonus, 0.0, 10_000.0),
            ("failure_penalty", self.failure_penalty, 0.0, 10_000.0),
        ] {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(RewardError {
                    field,
                    value,
                    lo,
                    hi,
                });
            }
        }
        Ok(())
    }
}

fn clip1(x: f32) -> f32 {
    x.clamp(-1.0, 1.0)
}

/// The four terms and the terminal part of one step's reward, before weighting.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// Approach (r1).
    pub approach: f32,
    /// Radar avoidance (r2).
    pub radar: f32,
    /// Loiter (r3).
    pub loiter: f32,
    /// Collision avoidance (r4).
    pub collision: f32,
    /// Terminal bonus or penalty.
    pub terminal: f32,
}

impl RewardConfig {
    /// The reward terms for a step from `before` to `after`.
    pub fn terms(
        &self,
        before: &MissionState,
        after: &MissionState,
        obs: &Observation,
        ev: &StepEvents,
    ) -> RewardTerms {
        let d_rt = after.recon.pos.dist(after.target);
        let d_jt = after.jammer.pos.dist(after.target);
        let approach = match self.approach {
            ApproachForm::Paper => {
                clip1((-self.alpha * (d_rt + d_jt)).exp().clamp(0.0, 1.0) - self.c)
            }
            ApproachForm::Shaped => {
                let phi = |m: &MissionState| {
                    let r = (m.recon.pos.dist(m.target) - RING_KM).max(0.0);
                    let j = (m.jammer.pos.dist(m.target) - self.jammer_standoff_km).max(0.0);
                    -(r + j) / (2.0 * 0.2)
                };
                clip1(phi(after) - phi(before) - self.c)
            }
        };
        let radar = -(-self.beta * obs.recon_min_range_km())
            .exp()
            .clamp(0.0, 1.0);
        let sam = after.threats.sam();
        let in_sam = sam.covers(after.recon.pos, ev.suppression.is(0));
        let loiter = if ev.dwelled {
            1.0 - d_rt / MAP_KM
        } else if in_sam {
            -1.0
        } else {
            0.0
        };
        let d_s = self.safe_separation_km;
        let collision = -((d_s - after.separation_km()) / d_s).clamp(0.0, 1.0);
        let terminal = match ev.outcome {
            Some(Outcome::Success) => self.success_bonus,
            Some(Outcome::Timeout) | None => 0.0,
            Some(_) => -self.failure_penalty,
        };
        RewardTerms {
            approach,
            radar,
            loiter,
            collision,
            terminal,
        }
    }

    /// The weighted sum.
    pub fn total(&self, t: &RewardTerms) -> f32 {
        self.w1 * t.approach
            + self.w2 * t.radar
            + self.w3 * t.loiter
            + self.w4 * t.collision
            + t.terminal
    }
}

/// The largest reward file read. A reward file may be a whole training config, so this is
/// a config's cap (`learn::config::MAX_CONFIG_BYTES`, also 1 MiB; the shipped configs are
/// under 3 KiB).
pub const MAX_REWARD_FILE_BYTES: u64 = 1 << 20;

/// Why a reward file could not be used (every message names the file).
#[derive(Debug, thiserror::Error)]
pub enum RewardFileError {
    /// Not readable, not a regular file, or larger than [`MAX_REWARD_FILE_BYTES`].
    #[error("config {0}")]
    File(#[from] world::files::FileError),
    /// Not UTF-8 TOML.
    #[error("config {path}: {why}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        why: String,
    },
    /// An unknown key or a wrong type in the `[reward]` table.
    #[error("config {path}: [reward]: {why}")]
    Table {
        /// The file.
        path: String,
        /// The parser's message.
        why: String,
    },
    /// A constant out of range (the checks of a training config's `[reward]`).
    #[error("config {path}: {}", bad.to_string().trim_start_matches("config: "))]
    Invalid {
        /// The file.
        path: String,
        /// The constant and its range.
        bad: RewardError,
    },
}

impl RewardConfig {
    /// Reads the reward constants of a TOML file, the `[reward]` table of a training config
    /// (its other tables ignored) or a bare table, and validates them as `trainer train`
    /// does (`trainer eval --config`, `trainer bench --config`, the Python env's `reward=`).
    pub fn from_file(path: &std::path::Path) -> Result<RewardConfig, RewardFileError> {
        let shown = path.display().to_string();
        let parse = |why: String| RewardFileError::Parse {
            path: shown.clone(),
            why,
        };
        let bytes = world::files::read_capped(path, MAX_REWARD_FILE_BYTES)?;
        let text = String::from_utf8(bytes).map_err(|_| parse("not UTF-8 text".into()))?;
        let value: toml::Table = toml::from_str(&text).map_err(|e| parse(e.message().into()))?;
        let table = match value.get("reward") {
            Some(toml::Value::Table(t)) => t.clone(),
            _ => value,
        };
        let cfg = RewardConfig::deserialize(table).map_err(|e| RewardFileError::Table {
            path: shown.clone(),
            why: e.message().to_string(),
        })?;
        cfg.validate().map_err(|bad| RewardFileError::Invalid {
            path: shown.clone(),
            bad,
        })?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_out_of_range_are_refused_by_name() {
        assert_eq!(RewardConfig::default().validate(), Ok(()));
        let huge = RewardConfig {
            w1: 1e38,
            ..RewardConfig::default()
        };
        let e = huge.validate().unwrap_err();
        assert_eq!(e.field, "w1");
        assert_eq!(
            e.to_string(),
            "config: `reward.w1` = 100000000000000000000000000000000000000: must be finite and in [0, 100]"
        );
        let nan = RewardConfig {
            beta: f32::NAN,
            ..RewardConfig::default()
        };
        assert_eq!(nan.validate().unwrap_err().field, "beta");
    }
    use runtime::mission::Uav;
    use runtime::threat::ThreatMap;
    use runtime::Vec2;

    fn state(r: (f32, f32), j: (f32, f32)) -> MissionState {
        let target = Vec2::new(80.0, 80.0);
        let mut t = ThreatMap::new(target, 20.0).unwrap();
        t.push_radar(Vec2::new(35.0, 40.0), 15.0).unwrap();
        let u = |(x, y)| Uav {
            pos: Vec2::new(x, y),
            psi: 0.0,
            speed_mps: 100.0,
        };
        MissionState::new(u(r), u(j), target, t)
    }

    #[test]
    fn paper_terms_golden() {
        let cfg = RewardConfig {
            approach: ApproachForm::Paper,
            ..RewardConfig::default()
        };
        let before = state((23.0, 23.0), (20.0, 20.0));
        let mut after = before.clone();
        let ev = after.after_move();
        let obs = runtime::encode(&after);
        let t = cfg.terms(&before, &after, &obs, &ev);
        let d = 57.0 * 2f32.sqrt() + 60.0 * 2f32.sqrt();
        assert!((t.approach - ((-0.02 * d).exp() - 0.1)).abs() < 1e-5);
        // Separation 3 sqrt 2 > 3 km: no collision term.
        assert_eq!(t.collision, 0.0);
        assert_eq!(t.loiter, 0.0);
        assert_eq!(t.terminal, 0.0);
        let dmin = obs.recon_min_range_km();
        assert!((t.radar + (-0.5 * dmin).exp()).abs() < 1e-6);
    }

    #[test]
    fn collision_and_loiter_terms_golden() {
        let cfg = RewardConfig::default();
        // Recon 15 km south of target, jammer 1.5 km from it and within 25 km of the SAM.
        let before = state((80.0, 65.0), (80.0, 63.5));
        let mut after = before.clone();
        let ev = after.after_move();
        assert!(ev.dwelled);
        let t = cfg.terms(&before, &after, &runtime::encode(&after), &ev);
        assert!((t.collision + 0.5).abs() < 1e-5, "{}", t.collision);
        assert!((t.loiter - (1.0 - 15.0 / 100.0)).abs() < 1e-5);
        // Inside the suppressed SAM radius: loiter -1.
        let before = state((80.0, 75.0), (80.0, 60.0));
        let mut after = before.clone();
        let ev = after.after_move();
        let t = cfg.terms(&before, &after, &runtime::encode(&after), &ev);
        assert_eq!(t.loiter, -1.0);
    }

    #[test]
    fn shaped_approach_rewards_progress() {
        let cfg = RewardConfig {
            approach: ApproachForm::Shaped,
            c: 0.0,
            ..RewardConfig::default()
        };
        let before = state((40.0, 40.0), (38.0, 38.0));
        let mut after = before.clone();
        // Both move 0.2 km straight at the target: full progress, +1.
        let dir = Vec2::new(1.0, 1.0) * (0.2 / 2f32.sqrt());
        after.recon.pos = after.recon.pos + dir;
        after.jammer.pos = after.jammer.pos + dir;
        let ev = after.after_move();
        let t = cfg.terms(&before, &after, &runtime::encode(&after), &ev);
        assert!((t.approach - 1.0).abs() < 1e-3, "{}", t.approach);
    }

    #[test]
    fn config_toml_rejects_unknown_keys_and_fills_defaults() {
        let c: RewardConfig = toml::from_str("w1 = 2.0\napproach = \"shaped\"").unwrap();
        assert_eq!(c.w1, 2.0);
        assert_eq!(c.approach, ApproachForm::Shaped);
        assert_eq!(c.beta, RewardConfig::default().beta);
        assert!(toml::from_str::<RewardConfig>("w9 = 1.0").is_err());
    }

    #[test]
    fn the_default_approach_is_the_shaped_form_and_the_paper_form_stays_selectable() {
        assert_eq!(RewardConfig::default().approach, ApproachForm::Shaped);
        let c: RewardConfig = toml::from_str("approach = \"paper\"").unwrap();
        assert_eq!(c.approach, ApproachForm::Paper);
        let c: RewardConfig = toml::from_str("w1 = 1.0").unwrap();
        assert_eq!(c.approach, ApproachForm::Shaped);
    }

    #[test]
    fn a_reward_file_is_read_from_a_config_or_a_bare_table_and_validated() {
        let dir = std::env::temp_dir().join(format!("trainer-reward-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = |name: &str, text: &str| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let cfg = file("cfg.toml", "[run]\neval_every = 4096\n[reward]\nw1 = 2.5\n");
        assert_eq!(RewardConfig::from_file(&cfg).unwrap().w1, 2.5);
        let bare = file("bare.toml", "w2 = 0.5\n");
        assert_eq!(RewardConfig::from_file(&bare).unwrap().w2, 0.5);
        // `w1 = nan` parses as TOML: refused by the range checks, as `train` refuses it.
        let nan = file("nan.toml", "[reward]\nw1 = nan\n");
        let e = RewardConfig::from_file(&nan).unwrap_err();
        assert!(matches!(e, RewardFileError::Invalid { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(
            msg.contains("nan.toml") && msg.contains("`reward.w1` = NaN"),
            "{msg}"
        );
        let unknown = file("unknown.toml", "[reward]\nw9 = 1\n");
        assert!(matches!(
            RewardConfig::from_file(&unknown),
            Err(RewardFileError::Table { .. })
        ));
        #[cfg(unix)]
        assert!(matches!(
            RewardConfig::from_file(std::path::Path::new("/dev/zero")),
            Err(RewardFileError::File(_))
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
