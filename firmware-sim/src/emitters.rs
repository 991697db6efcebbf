//! The vehicles' radar-warning receivers: the runtime's one emitter sensor
//! (`runtime::sensor`, [`Knowledge::listen`]) run against the true threat scene after every
//! decision the judge scores (and once at the start, as the training world does), each of
//! its reports said as an EMITTER_REPORT (the mission's dialect,
//! `mission_computer::dialect`) by the vehicle that heard it (the nearer one, the sensor's
//! rule).
//!
//! - A report is made when `listen` makes one: an emitter first heard, heard in a better
//!   range class, or moved farther than the sensor's move threshold. The sensor never
//!   reports an emitter switching off (no threat of the scene does), so every report says
//!   `ACTIVE`.
//! - The emitter id is the threat's index in the mission's threat list as the mission
//!   computer is briefed with it: the briefed threats first in scene order (the briefing's
//!   order, the SAM site 0), then the unbriefed ones in scene order.
//! - A scene that does not change has no receivers ([`Receivers::of`] is `None`): fixed
//!   missions send nothing new.
//!
//! What it does not do: judge (the judge), frame or sign (the vehicles), decide what a
//! report means (the mission computer's `emitters`).

use mission_computer::dialect::{EmitterKind, EmitterState, EMITTER_REPORT_DATA};
use runtime::mission::MissionState;
use runtime::threat::MAX_THREATS;
use runtime::{Knowledge, ThreatKind, ThreatScene};

/// One report to send: by which vehicle (0 recon, 1 jammer) and what.
#[derive(Clone, Debug, PartialEq)]
pub struct Heard {
    /// The hearing vehicle's slot.
    pub slot: usize,
    /// The message.
    pub report: EMITTER_REPORT_DATA,
}

/// The receivers of both vehicles over one scene (see the module docs).
#[derive(Clone, Debug)]
pub struct Receivers {
    scene: ThreatScene,
    knowledge: Knowledge,
    ids: [u8; MAX_THREATS],
}

/// Emitter ids of `scene`'s threats: briefed first, then unbriefed, each in scene order.
pub fn emitter_ids(scene: &ThreatScene) -> [u8; MAX_THREATS] {
    let n = scene.start().all().len();
    let mut ids = [0u8; MAX_THREATS];
    let mut next = 0u8;
    for briefed in [true, false] {
        for (i, id) in ids.iter_mut().enumerate().take(n) {
            if scene.rules(i).briefed == briefed {
                *id = next;
                next += 1;
            }
        }
    }
    ids
}

impl Receivers {
    /// The receivers of episode `seed` over `scene` (briefed as the sensor briefs it), or
    /// `None` for a scene that does not change.
    pub fn of(scene: &ThreatScene, seed: u64) -> Option<Receivers> {
        scene.changes().then(|| Receivers {
            knowledge: Knowledge::briefed(scene, seed),
            ids: emitter_ids(scene),
            scene: scene.clone(),
        })
    }

    /// Listens once on the true mission `m` (after a decision, or at the start) and returns
    /// the reports made, stamped `time_boot_ms`.
    pub fn listen(&mut self, m: &MissionState, time_boot_ms: u32) -> Vec<Heard> {
        let before = self.knowledge.clone();
        if self.knowledge.listen(&self.scene, m).is_none() {
            return Vec::new();
        }
        let t = m.time_s();
        let mut out = Vec::new();
        for i in 0..self.scene.start().all().len() {
            let Some(k) = self.knowledge.get(i) else {
                continue;
            };
            if before.get(i) == Some(k) {
                continue;
            }
            // The sensor's rule: the nearer UAV hears it (the recon on a tie).
            let truth = self.scene.centre_at(i, t);
            let slot = usize::from(m.jammer.pos.dist(truth) < m.recon.pos.dist(truth));
            out.push(Heard {
                slot,
                report: EMITTER_REPORT_DATA {
                    time_boot_ms,
                    north: k.centre.y * 1000.0,
                    east: k.centre.x * 1000.0,
                    radius: k.radius_km * 1000.0,
                    position_error: k.error_km * 1000.0,
                    emitter_id: self.ids[i],
                    kind: match k.kind {
                        ThreatKind::Sam => EmitterKind::EMITTER_KIND_SAM,
                        ThreatKind::Radar => EmitterKind::EMITTER_KIND_RADAR,
                    },
                    state: EmitterState::EMITTER_STATE_ACTIVE,
                },
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::threat::{Activation, Relocation, ThreatRules};
    use runtime::{ThreatMap, Uav, Vec2};

    /// The mission of `s` with the recon and the jammer at these positions (km).
    fn start(s: &ThreatScene, recon: (f32, f32), jammer: (f32, f32)) -> MissionState {
        let at = |(x, y)| Uav {
            pos: Vec2::new(x, y),
            psi: 0.5,
            speed_mps: 120.0,
        };
        MissionState::start_in(at(recon), at(jammer), s)
    }

    /// SAM at (75, 75) jumping to (85, 70) at 5 s; an unbriefed radar at (30, 60) before a
    /// briefed one at (55, 45).
    fn scene() -> ThreatScene {
        let mut map = ThreatMap::new(Vec2::new(75.0, 75.0), 18.0).unwrap();
        for (x, y) in [(30.0, 60.0), (55.0, 45.0)] {
            map.push_radar(Vec2::new(x, y), 15.0).unwrap();
        }
        let hidden = ThreatRules {
            briefed: false,
            activation: Activation::Always,
            ..ThreatRules::STATIC
        };
        let jumping = ThreatRules {
            relocation: Relocation::Jump {
                to: Vec2::new(85.0, 70.0),
                at_s: 5.0,
            },
            ..ThreatRules::STATIC
        };
        ThreatScene::new(map, &[jumping, hidden, ThreatRules::STATIC]).unwrap()
    }

    #[test]
    fn briefed_threats_take_the_first_ids_and_each_report_is_said_by_the_nearer_vehicle() {
        let s = scene();
        assert_eq!(&emitter_ids(&s)[..3], &[0, 2, 1]);
        let mut rx = Receivers::of(&s, 7).unwrap();
        // The jammer is 25 km from the hidden radar, the recon farther: the jammer hears it.
        let mut m = start(&s, (0.0, 0.0), (5.0, 60.0));
        let heard = rx.listen(&m, 0);
        assert_eq!(heard.len(), 1);
        let h = &heard[0];
        assert_eq!((h.slot, h.report.emitter_id), (1, 2));
        assert_eq!(h.report.kind, EmitterKind::EMITTER_KIND_RADAR);
        assert_eq!(h.report.position_error, 2000.0);
        let at = Vec2::new(h.report.east / 1000.0, h.report.north / 1000.0);
        assert!(at.dist(Vec2::new(30.0, 60.0)) <= 2.0);
        assert!(rx.listen(&m, 50).is_empty(), "nothing new");
        // The SAM site moves at 5 s, heard by the recon flying near it.
        m.step = 5;
        m.recon.pos = Vec2::new(70.0, 60.0);
        let heard = rx.listen(&m, 5000);
        let sam: Vec<_> = heard.iter().filter(|h| h.report.emitter_id == 0).collect();
        assert_eq!(sam.len(), 1);
        assert_eq!(
            (sam[0].slot, sam[0].report.kind),
            (0, EmitterKind::EMITTER_KIND_SAM)
        );
        assert_eq!(sam[0].report.time_boot_ms, 5000);
    }

    #[test]
    fn a_fixed_scene_has_no_receivers() {
        let map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        assert!(Receivers::of(&ThreatScene::fixed(map), 1).is_none());
    }
}
