//! The onboard emitter sensor (a radar warning receiver on each UAV) and what the crew
//! knows of the threats: the briefing plus what the sensor has reported (docs/spec.md
//! section 3b).
//!
//! - An *active* threat (radar or the SAM's fire-control radar) is heard by a UAV within
//!   [`DETECTION_FACTOR`] times its nominal radius: farther than it sees the UAV, so a
//!   threat is heard before it can detect.
//! - A report gives the emitter's bearing from the hearing UAV, a [`RangeClass`] and, from
//!   the two, a position estimate within [`RangeClass::error_km`] of the truth. The error
//!   is drawn from the episode's seed (a counter-based generator keyed by the seed, the
//!   threat and the report number), so the same seed gives the same reports.
//! - A new report is made when a threat is first heard, when its range class improves
//!   (`Far` to `Near`), and when it has moved more than [`MOVE_REPORT_KM`] from where it
//!   was at its last report (or its briefing). A briefed threat that has not moved keeps
//!   its briefed position (no error).
//! - [`Knowledge`] holds one entry per threat of the scene: none until briefed or heard.
//!   [`Knowledge::view`] is the mission as the crew knows it (the known threats at their
//!   known positions, the target where the SAM is known to be): what the observation is
//!   built from, never the truth.
//!
//! This module does not judge (the rules judge the truth, `mission`) and does not encode
//! (`observation`).

use crate::geometry::Vec2;
use crate::mission::MissionState;
use crate::threat::{ThreatKind, ThreatMap, ThreatScene, MAX_THREATS};

/// A UAV hears an active threat within this many times its nominal radius.
pub const DETECTION_FACTOR: f32 = 2.0;
/// Within this many times the nominal radius a report is of [`RangeClass::Near`].
pub const NEAR_FACTOR: f32 = 1.5;
/// A threat is reported again once it is this far from its last reported truth, km.
pub const MOVE_REPORT_KM: f32 = 1.0;

/// How far the emitter is, as a receiver can tell from its signal strength.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum RangeClass {
    /// Beyond [`NEAR_FACTOR`] times the nominal radius (and within detection).
    Far,
    /// Within [`NEAR_FACTOR`] times the nominal radius.
    Near,
}

impl RangeClass {
    /// The largest position error of a report of this class, km.
    pub const fn error_km(self) -> f32 {
        match self {
            RangeClass::Far => 2.0,
            RangeClass::Near => 0.5,
        }
    }
}

/// One report of the sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// The threat's index in the scene.
    pub threat: usize,
    /// Radar or SAM.
    pub kind: ThreatKind,
    /// Bearing from the hearing UAV (the nearer one), rad, from +x counter-clockwise.
    pub bearing_rad: f32,
    /// Range class.
    pub class: RangeClass,
    /// Estimated centre, km (within `class.error_km()` of the truth).
    pub estimate: Vec2,
    /// Decision at which it was made.
    pub step: u32,
}

/// What is known of one threat.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Known {
    /// Known centre, km.
    pub centre: Vec2,
    /// Nominal radius, km (a receiver identifies the emitter type, hence its radius).
    pub radius_km: f32,
    /// Radar or SAM.
    pub kind: ThreatKind,
    /// From the briefing (and not reported since).
    pub briefed: bool,
    /// The largest error of `centre`, km (0 for a briefing).
    pub error_km: f32,
    /// Decision of the last report (0 for a briefing).
    pub step: u32,
    /// Its last report's class (`None` for a briefing).
    class: Option<RangeClass>,
    /// The truth at the last report: the sensor's own memory, not knowledge.
    heard_at: Vec2,
}

/// Briefed plus sensed threats, one entry per scene index (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Knowledge {
    known: [Option<Known>; MAX_THREATS],
    seed: u64,
    reports: u32,
}

/// SplitMix64: the counter-based generator of report errors.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Knowledge {
    /// The briefing of `scene` for the episode of `seed`: every briefed threat at its start
    /// centre, nothing else.
    pub fn briefed(scene: &ThreatScene, seed: u64) -> Knowledge {
        let mut known = [None; MAX_THREATS];
        for (i, (k, t)) in known.iter_mut().zip(scene.start().all()).enumerate() {
            if scene.rules(i).briefed {
                *k = Some(Known {
                    centre: t.centre,
                    radius_km: t.radius_km,
                    kind: t.kind,
                    briefed: true,
                    error_km: 0.0,
                    step: 0,
                    class: None,
                    heard_at: t.centre,
                });
            }
        }
        Knowledge {
            known,
            seed,
            reports: 0,
        }
    }

    /// What is known of scene threat `i`.
    pub fn get(&self, i: usize) -> Option<&Known> {
        self.known.get(i).and_then(|k| k.as_ref())
    }

    /// Reports made so far: changes exactly when the knowledge does.
    pub fn reports(&self) -> u32 {
        self.reports
    }

    /// Listens once, after a move of `m` in `scene`: updates the knowledge with any new
    /// report and returns the last one made (`None`: nothing new).
    pub fn listen(&mut self, scene: &ThreatScene, m: &MissionState) -> Option<Report> {
        let t = m.time_s();
        let mut last = None;
        for (i, threat) in scene.start().all().iter().enumerate() {
            if !scene.is_active(i, t, m.activated) {
                continue;
            }
            let truth = scene.centre_at(i, t);
            let (by, d) = [m.recon.pos, m.jammer.pos]
                .iter()
                .map(|u| (*u, u.dist(truth)))
                .fold(
                    (m.recon.pos, f32::INFINITY),
                    |a, b| if b.1 < a.1 { b } else { a },
                );
            if d > DETECTION_FACTOR * threat.radius_km {
                continue;
            }
            let class = if d <= NEAR_FACTOR * threat.radius_km {
                RangeClass::Near
            } else {
                RangeClass::Far
            };
            let due = match &self.known[i] {
                None => true,
                Some(k) => {
                    k.heard_at.dist(truth) > MOVE_REPORT_KM || k.class.is_some_and(|c| class > c)
                }
            };
            if !due {
                continue;
            }
            self.reports += 1;
            let z = mix(self.seed ^ mix(((i as u64) << 32) | self.reports as u64));
            let u1 = (z >> 40) as f32 / (1u64 << 24) as f32;
            let u2 = ((z >> 16) & 0xff_ffff) as f32 / (1u64 << 24) as f32;
            let r = class.error_km() * libm::sqrtf(u1);
            let estimate = truth + Vec2::from_heading(u2 * core::f32::consts::TAU) * r;
            self.known[i] = Some(Known {
                centre: estimate,
                radius_km: threat.radius_km,
                kind: threat.kind,
                briefed: false,
                error_km: class.error_km(),
                step: m.step,
                class: Some(class),
                heard_at: truth,
            });
            last = Some(Report {
                threat: i,
                kind: threat.kind,
                bearing_rad: (truth - by).heading(),
                class,
                estimate,
                step: m.step,
            });
        }
        last
    }

    /// The known threats as a map, in scene order (the SAM, always briefed, first), with
    /// the scene index of each.
    pub fn map(&self) -> (ThreatMap, [usize; MAX_THREATS]) {
        let mut ids = [0; MAX_THREATS];
        let sam = self.known[0].expect("the SAM site is always briefed");
        // Checked when the scene was built: cannot fail.
        let mut map = ThreatMap::new(sam.centre, sam.radius_km).expect("a valid SAM");
        let mut n = 1;
        for (i, k) in self.known.iter().enumerate().skip(1) {
            if let Some(k) = k {
                if map.push_radar(k.centre, k.radius_km).is_ok() {
                    ids[n] = i;
                    n += 1;
                }
            }
        }
        (map, ids)
    }

    /// `m` as the crew knows it: the known threats, the target where the SAM is known to
    /// be, their suppression by the jammer; positions, counters and clock are `m`'s.
    pub fn view(&self, m: &MissionState) -> MissionState {
        let (threats, _) = self.map();
        let mut v = m.clone();
        v.target = threats.sam().centre;
        v.suppression = threats.suppression(m.jammer.pos);
        v.threats = threats;
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Uav;
    use crate::threat::{Activation, Relocation, ThreatRules};

    fn uav(x: f32, y: f32) -> Uav {
        Uav {
            pos: Vec2::new(x, y),
            psi: 0.0,
            speed_mps: 100.0,
        }
    }

    /// SAM at (80, 80); a briefed radar at (50, 50); an unbriefed one at (30, 60).
    fn scene() -> ThreatScene {
        let mut map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        map.push_radar(Vec2::new(50.0, 50.0), 15.0).unwrap();
        map.push_radar(Vec2::new(30.0, 60.0), 15.0).unwrap();
        let hidden = ThreatRules {
            briefed: false,
            ..ThreatRules::STATIC
        };
        ThreatScene::new(map, &[ThreatRules::STATIC, ThreatRules::STATIC, hidden]).unwrap()
    }

    #[test]
    fn an_unbriefed_threat_is_unknown_until_heard_then_known_within_its_class_error() {
        let s = scene();
        let mut k = Knowledge::briefed(&s, 7);
        assert_eq!(k.map().0.all().len(), 2);
        // 31 km from the hidden radar: not heard (30 km detection range).
        let mut m = MissionState::start_in(uav(-1.0, 60.0), uav(0.0, 0.0), &s);
        assert_eq!(k.listen(&s, &m), None);
        assert!(k.get(2).is_none());
        // 25 km: heard, far class.
        m.recon.pos = Vec2::new(5.0, 60.0);
        let r = k.listen(&s, &m).unwrap();
        assert_eq!((r.threat, r.class), (2, RangeClass::Far));
        assert!(r.estimate.dist(Vec2::new(30.0, 60.0)) <= 2.0);
        assert!(r.bearing_rad.abs() < 1e-6, "due east");
        assert_eq!(k.map().0.all().len(), 3);
        // Nothing new at the same class.
        m.recon.pos = Vec2::new(6.0, 60.0);
        assert_eq!(k.listen(&s, &m), None);
        // Near: a better report.
        m.recon.pos = Vec2::new(10.0, 60.0);
        let r = k.listen(&s, &m).unwrap();
        assert_eq!(r.class, RangeClass::Near);
        assert!(r.estimate.dist(Vec2::new(30.0, 60.0)) <= 0.5);
        assert_eq!(k.reports(), 2);
        // The briefed radar is heard too but keeps its exact briefed position.
        assert_eq!(k.get(1).unwrap().centre, Vec2::new(50.0, 50.0));
        assert!(k.get(1).unwrap().briefed);
        // The same seed gives the same reports; another seed other errors.
        let again = |seed| {
            let mut k = Knowledge::briefed(&s, seed);
            k.listen(&s, &m).unwrap().estimate
        };
        assert_eq!(again(7), again(7));
        assert_ne!(again(7), again(8));
    }

    #[test]
    fn an_inactive_threat_is_silent_and_a_moved_one_is_reported_again() {
        let mut map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        map.push_radar(Vec2::new(50.0, 50.0), 15.0).unwrap();
        let late = ThreatRules {
            briefed: false,
            activation: Activation::From { t_s: 10.0 },
            ..ThreatRules::STATIC
        };
        let jumping_sam = ThreatRules {
            relocation: Relocation::Jump {
                to: Vec2::new(85.0, 70.0),
                at_s: 5.0,
            },
            ..ThreatRules::STATIC
        };
        let s = ThreatScene::new(map, &[jumping_sam, late]).unwrap();
        let mut k = Knowledge::briefed(&s, 1);
        let mut m = MissionState::start_in(uav(50.0, 40.0), uav(70.0, 60.0), &s);
        assert_eq!(k.listen(&s, &m), None, "radar off, SAM where briefed");
        m.step = 5;
        let r = k.listen(&s, &m).unwrap();
        assert_eq!((r.threat, r.kind), (0, ThreatKind::Sam));
        let view = k.view(&m);
        assert!(view.target.dist(Vec2::new(85.0, 70.0)) <= r.class.error_km());
        assert_eq!(view.threats.all().len(), 1);
        m.step = 10;
        assert_eq!(k.listen(&s, &m).unwrap().threat, 1);
        assert_eq!(k.view(&m).threats.all().len(), 2);
    }

    #[test]
    fn the_view_of_a_fixed_scene_is_the_mission_itself() {
        let mut map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        map.push_radar(Vec2::new(50.0, 50.0), 15.0).unwrap();
        let s = ThreatScene::fixed(map);
        let mut k = Knowledge::briefed(&s, 3);
        let m = MissionState::start_in(uav(40.0, 40.0), uav(70.0, 60.0), &s);
        assert_eq!(k.listen(&s, &m), None);
        assert_eq!(k.view(&m), m);
    }
}
