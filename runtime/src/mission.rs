//! The mission rules (docs/spec.md sections 1, 3 and 4) as pure functions over a [`MissionState`].
//!
//! The trainer's environment and the firmware mission computer both advance a
//! `MissionState` through [`MissionState::after_move`], so exposure, track, dwell and the
//! episode-end order are defined once.
//!
//! Threats that change during the flight ([`ThreatScene`]) are judged by their truth:
//! [`MissionState::after_move_in`] latches proximity activations, sets the map to the
//! scene's truth at the new time and moves the target with the SAM site before applying
//! the same rules. A scene that does not change is never consulted, so fixed missions are
//! judged exactly as before.

use crate::geometry::Vec2;
use crate::kinematics::Command;
use crate::threat::{Suppression, ThreatMap, ThreatScene};

// The flight model lives in `kinematics` (the action decoder needs it too); re-exported
// here so that `runtime::mission::{Uav, ALTITUDE_KM, ..}` keep naming it.
pub use crate::kinematics::{Uav, ALTITUDE_KM, DECISION_PERIOD_S};

/// Side of the square map, km.
pub const MAP_KM: f32 = 100.0;
/// Episode limit in decisions.
pub const MAX_STEPS: u32 = 500;
/// The reconnaissance ring: recon within this distance of the target, km.
pub const RING_KM: f32 = 20.0;
/// Consecutive exposed steps after which a UAV is tracked (detected or shot down).
pub const TRACK_STEPS: u16 = 5;
/// Steps inside the ring, unexposed, that complete the mission (accumulated, not consecutive).
pub const DWELL_STEPS: u16 = 90;
/// Separation below which the two UAVs collide, km.
pub const COLLISION_KM: f32 = 0.5;
/// Recon farther from the target than its start distance plus this has strayed, km.
pub const STRAY_MARGIN_KM: f32 = 5.0;

// The map edge is a mission rule, so this half of `Uav` lives with the rules rather than
// with the kinematics.
impl Uav {
    /// Whether the UAV is outside the map (on the edge counts as inside).
    pub fn out_of_map(&self) -> bool {
        let p = self.pos;
        !(p.x >= 0.0 && p.y >= 0.0 && p.x <= MAP_KM && p.y <= MAP_KM)
    }
}

/// How an episode ended (docs/spec.md section 4). Only [`Outcome::Success`] completes the mission.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Outcome {
    /// A UAV left the map.
    OutOfBounds,
    /// The UAVs came closer than [`COLLISION_KM`].
    Collision,
    /// The recon was exposed for [`TRACK_STEPS`] consecutive steps.
    ReconDetected,
    /// The jammer was inside the SAM's effective radius for [`TRACK_STEPS`] consecutive steps.
    JammerLost,
    /// The recon went farther from the target than its start distance + [`STRAY_MARGIN_KM`].
    Strayed,
    /// The recon accumulated [`DWELL_STEPS`] unexposed steps inside the ring.
    Success,
    /// [`MAX_STEPS`] decisions done: a truncation, not a termination.
    Timeout,
}

impl Outcome {
    /// Every outcome, in the order they are checked.
    pub const ALL: [Outcome; 7] = [
        Outcome::OutOfBounds,
        Outcome::Collision,
        Outcome::ReconDetected,
        Outcome::JammerLost,
        Outcome::Strayed,
        Outcome::Success,
        Outcome::Timeout,
    ];

    /// The SPEC name (`out_of_bounds`, `success`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::OutOfBounds => "out_of_bounds",
            Outcome::Collision => "collision",
            Outcome::ReconDetected => "recon_detected",
            Outcome::JammerLost => "jammer_lost",
            Outcome::Strayed => "strayed",
            Outcome::Success => "success",
            Outcome::Timeout => "timeout",
        }
    }

    /// Whether the episode ended by the time limit (bootstrap from the last value) rather
    /// than by a terminal state of the mission.
    pub fn is_truncation(self) -> bool {
        self == Outcome::Timeout
    }
}

/// What happened in one step, as judged after the move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepEvents {
    /// Recon strictly inside some threat's effective radius.
    pub recon_exposed: bool,
    /// Jammer strictly inside the SAM's effective radius.
    pub jammer_exposed: bool,
    /// Recon inside the ring and not exposed: this step counted as dwell.
    pub dwelled: bool,
    /// Which threats were suppressed.
    pub suppression: Suppression,
    /// The episode's end, if this step ended it.
    pub outcome: Option<Outcome>,
}

/// Everything the rules and the encoder need about a mission in progress.
#[derive(Clone, Debug, PartialEq)]
pub struct MissionState {
    /// The reconnaissance UAV.
    pub recon: Uav,
    /// The escort jammer.
    pub jammer: Uav,
    /// The high-value target (the SAM site stands on it).
    pub target: Vec2,
    /// The SAM site and the radars.
    pub threats: ThreatMap,
    /// Decisions done so far.
    pub step: u32,
    /// Steps accumulated inside the ring while unexposed.
    pub dwell: u16,
    /// Consecutive steps the recon has been exposed.
    pub recon_track: u16,
    /// Consecutive steps the jammer has been inside the SAM's effective radius.
    pub jammer_track: u16,
    /// The recon's distance to the target at the start, km (for the stray rule).
    pub recon_start_dist_km: f32,
    /// Suppression after the last move (or at the start).
    pub suppression: Suppression,
    /// Which threats of the scene a UAV has come within activation range of, one bit per
    /// scene index (latched; 0 for fixed missions).
    pub activated: u16,
    /// Bank angles of (recon, jammer), rad, positive turning left: from the airframe in
    /// training, from the vehicles' attitude in flight. The rules do not read them; the
    /// observation does (encoder version 4).
    pub bank_rad: [f32; 2],
}

impl MissionState {
    /// A mission at its start.
    pub fn new(recon: Uav, jammer: Uav, target: Vec2, threats: ThreatMap) -> Self {
        let suppression = threats.suppression(jammer.pos);
        Self {
            recon_start_dist_km: recon.pos.dist(target),
            recon,
            jammer,
            target,
            threats,
            step: 0,
            dwell: 0,
            recon_track: 0,
            jammer_track: 0,
            suppression,
            activated: 0,
            bank_rad: [0.0; 2],
        }
    }

    /// The mission of `scene` at its start: the proximity activations of the start
    /// positions latched, the map its truth at time 0, the target where the SAM stands.
    pub fn start_in(recon: Uav, jammer: Uav, scene: &ThreatScene) -> Self {
        let activated = scene.latch(0, 0.0, [recon.pos, jammer.pos]);
        let truth = scene.truth(0.0, activated);
        let mut m = Self::new(recon, jammer, truth.sam().centre, truth);
        m.activated = activated;
        m
    }

    /// Mission time after `self.step` decisions, s.
    pub fn time_s(&self) -> f32 {
        self.step as f32 * DECISION_PERIOD_S
    }

    /// [`MissionState::after_move`] with the threats of `scene`: their truth at the new
    /// time is what the rules judge (see the module docs).
    pub fn after_move_in(&mut self, scene: &ThreatScene) -> StepEvents {
        self.step += 1;
        if scene.changes() {
            let t = self.time_s();
            self.activated = scene.latch(self.activated, t, [self.recon.pos, self.jammer.pos]);
            self.threats = scene.truth(t, self.activated);
            let target = self.threats.sam().centre;
            if target != self.target {
                // The stray rule keeps its meaning: the recon may be as far from the moved
                // target as from the old one plus the distance it moved.
                self.recon_start_dist_km += target.dist(self.target);
                self.target = target;
            }
        }
        self.judge()
    }

    /// Flies one decision with the two commands, then applies the rules.
    pub fn apply(&mut self, recon: Command, jammer: Command) -> StepEvents {
        self.recon.advance(recon);
        self.jammer.advance(jammer);
        self.after_move()
    }

    /// Applies the rules to the positions as they are now (after a move: from the
    /// kinematics in training, from telemetry in flight) and counts one decision.
    ///
    /// Counters update first, then the outcomes are checked in SPEC order: out of bounds,
    /// collision, recon detected, jammer lost, strayed, success, timeout.
    pub fn after_move(&mut self) -> StepEvents {
        self.step += 1;
        self.judge()
    }

    /// The rules over the positions and threats as they are now, the step counted.
    fn judge(&mut self) -> StepEvents {
        let s = self.threats.suppression(self.jammer.pos);
        self.suppression = s;
        let recon_exposed = self.threats.exposes(self.recon.pos, s);
        let jammer_exposed = self.threats.sam().covers(self.jammer.pos, s.is(0));
        self.recon_track = if recon_exposed {
            self.recon_track.saturating_add(1)
        } else {
            0
        };
        self.jammer_track = if jammer_exposed {
            self.jammer_track.saturating_add(1)
        } else {
            0
        };
        let d_rt = self.recon.pos.dist(self.target);
        let dwelled = !recon_exposed && d_rt <= RING_KM;
        if dwelled {
            self.dwell = self.dwell.saturating_add(1);
        }
        let separation = self.recon.pos.dist(self.jammer.pos);
        let outcome = if self.recon.out_of_map() || self.jammer.out_of_map() {
            Some(Outcome::OutOfBounds)
        } else if separation < COLLISION_KM {
            Some(Outcome::Collision)
        } else if self.recon_track >= TRACK_STEPS {
            Some(Outcome::ReconDetected)
        } else if self.jammer_track >= TRACK_STEPS {
            Some(Outcome::JammerLost)
        } else if d_rt > self.recon_start_dist_km + STRAY_MARGIN_KM {
            Some(Outcome::Strayed)
        } else if self.dwell >= DWELL_STEPS {
            Some(Outcome::Success)
        } else if self.step >= MAX_STEPS {
            Some(Outcome::Timeout)
        } else {
            None
        };
        StepEvents {
            recon_exposed,
            jammer_exposed,
            dwelled,
            suppression: s,
            outcome,
        }
    }

    /// Recon-to-jammer distance, km.
    pub fn separation_km(&self) -> f32 {
        self.recon.pos.dist(self.jammer.pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uav(x: f32, y: f32, psi: f32) -> Uav {
        Uav {
            pos: Vec2::new(x, y),
            psi,
            speed_mps: 100.0,
        }
    }

    fn mission_with_radar(radar: Option<(f32, f32)>) -> MissionState {
        let target = Vec2::new(80.0, 80.0);
        let mut threats = ThreatMap::new(target, 20.0).unwrap();
        if let Some((x, y)) = radar {
            threats.push_radar(Vec2::new(x, y), 15.0).unwrap();
        }
        MissionState::new(uav(23.0, 23.0, 0.0), uav(5.0, 5.0, 0.0), target, threats)
    }

    const HOLD: Command = Command {
        dpsi: 0.0,
        speed_mps: 0.0,
    };

    #[test]
    fn advance_turns_then_moves_one_period() {
        let mut u = uav(10.0, 10.0, 0.0);
        u.advance(Command {
            dpsi: core::f32::consts::FRAC_PI_2,
            speed_mps: 200.0,
        });
        assert!((u.pos.x - 10.0).abs() < 1e-5);
        assert!((u.pos.y - 10.2).abs() < 1e-5);
        assert!((u.psi - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
    }

    #[test]
    fn five_exposed_steps_detect_the_recon_on_the_fifth() {
        // A radar 10 km from the recon, the jammer 30 km away from it: exposed every step.
        let mut m = mission_with_radar(Some((33.0, 23.0)));
        for step in 1..=4 {
            let e = m.apply(HOLD, HOLD);
            assert!(e.recon_exposed);
            assert_eq!(m.recon_track, step);
            assert_eq!(e.outcome, None);
        }
        assert_eq!(m.apply(HOLD, HOLD).outcome, Some(Outcome::ReconDetected));
    }

    #[test]
    fn a_break_in_exposure_resets_the_track() {
        let mut m = mission_with_radar(Some((33.0, 23.0)));
        for _ in 0..4 {
            m.apply(HOLD, HOLD);
        }
        // Jammer jumps next to the radar: suppressed radius 7.5 < 10, exposure ends.
        m.jammer.pos = Vec2::new(33.0, 30.0);
        let e = m.apply(HOLD, HOLD);
        assert!(!e.recon_exposed);
        assert_eq!(m.recon_track, 0);
        assert_eq!(e.outcome, None);
    }

    #[test]
    fn outcome_precedence_follows_the_spec_order() {
        // Out of bounds beats collision: both UAVs at the same point outside the map.
        let mut m = mission_with_radar(None);
        m.recon.pos = Vec2::new(-1.0, 50.0);
        m.jammer.pos = Vec2::new(-1.0, 50.2);
        assert_eq!(m.after_move().outcome, Some(Outcome::OutOfBounds));

        // Collision beats detection: colliding while on the fifth exposed step.
        let mut m = mission_with_radar(Some((33.0, 23.0)));
        m.recon_track = 4;
        m.jammer.pos = Vec2::new(23.0, 23.3);
        // The jammer is now within 25 km of the radar, so move the radar's effect aside:
        // put the recon inside the half radius too (3 km from the centre).
        m.recon.pos = Vec2::new(30.0, 23.0);
        m.jammer.pos = Vec2::new(30.0, 23.3);
        assert_eq!(m.after_move().outcome, Some(Outcome::Collision));

        // Detection beats jammer lost: both tracks complete on the same step.
        let mut m = mission_with_radar(None);
        m.recon.pos = Vec2::new(80.0, 75.0); // 5 km from the SAM, inside 10 km
        m.jammer.pos = Vec2::new(80.0, 85.0); // suppresses, and is inside 10 km
        m.recon_track = 4;
        m.jammer_track = 4;
        assert_eq!(m.after_move().outcome, Some(Outcome::ReconDetected));

        // Jammer lost beats strayed and success.
        let mut m = mission_with_radar(None);
        m.jammer.pos = Vec2::new(80.0, 85.0);
        m.recon.pos = Vec2::new(80.0, 65.0); // 15 km: in the ring, safe (SAM jammed to 10)
        m.jammer_track = 4;
        m.dwell = DWELL_STEPS - 1;
        assert_eq!(m.after_move().outcome, Some(Outcome::JammerLost));

        // Strayed beats success.
        let mut m = mission_with_radar(None);
        m.recon_start_dist_km = 1.0;
        m.jammer.pos = Vec2::new(80.0, 55.0);
        m.recon.pos = Vec2::new(80.0, 65.0);
        m.dwell = DWELL_STEPS - 1;
        assert_eq!(m.after_move().outcome, Some(Outcome::Strayed));

        // Success beats timeout.
        let mut m = mission_with_radar(None);
        m.jammer.pos = Vec2::new(80.0, 55.0);
        m.recon.pos = Vec2::new(80.0, 65.0);
        m.dwell = DWELL_STEPS - 1;
        m.step = MAX_STEPS - 1;
        let e = m.after_move();
        assert!(e.dwelled);
        assert_eq!(e.outcome, Some(Outcome::Success));

        // Timeout last, after exactly MAX_STEPS decisions.
        let mut m = mission_with_radar(None);
        m.step = MAX_STEPS - 2;
        assert_eq!(m.after_move().outcome, None);
        assert_eq!(m.after_move().outcome, Some(Outcome::Timeout));
        assert!(Outcome::Timeout.is_truncation());
    }

    #[test]
    fn dwell_needs_the_ring_and_no_exposure() {
        let mut m = mission_with_radar(None);
        // 15 km from the target, SAM unjammed (20 km): exposed, no dwell.
        m.recon.pos = Vec2::new(80.0, 65.0);
        m.jammer.pos = Vec2::new(20.0, 20.0);
        let e = m.after_move();
        assert!(e.recon_exposed && !e.dwelled);
        assert_eq!(m.dwell, 0);
        // Jammer within 25 km: SAM at 10 km, recon at 15 km is safe and dwells.
        m.jammer.pos = Vec2::new(80.0, 57.0);
        let e = m.after_move();
        assert!(!e.recon_exposed && e.dwelled);
        assert_eq!(m.dwell, 1);
    }

    #[test]
    fn the_rules_judge_the_truth_of_a_changing_scene() {
        use crate::threat::{Activation, Relocation, ThreatRules};
        // An unbriefed radar 10 km east of the recon switches on at t = 3 s: exposure
        // counts from step 3, detection at step 7.
        let target = Vec2::new(80.0, 80.0);
        let mut map = ThreatMap::new(target, 20.0).unwrap();
        map.push_radar(Vec2::new(33.0, 23.0), 15.0).unwrap();
        let popup = ThreatRules {
            briefed: false,
            activation: Activation::From { t_s: 3.0 },
            ..ThreatRules::STATIC
        };
        let scene = ThreatScene::new(map, &[ThreatRules::STATIC, popup]).unwrap();
        let mut m = MissionState::start_in(uav(23.0, 23.0, 0.0), uav(5.0, 5.0, 0.0), &scene);
        assert_eq!(m.threats.all().len(), 1);
        let mut outcome = None;
        let mut first = None;
        while outcome.is_none() {
            m.recon.pos = Vec2::new(23.0, 23.0);
            m.jammer.pos = Vec2::new(5.0, 5.0);
            let e = m.after_move_in(&scene);
            if e.recon_exposed && first.is_none() {
                first = Some(m.step);
            }
            outcome = e.outcome;
        }
        assert_eq!((first, m.step), (Some(3), 7));
        assert_eq!(outcome, Some(Outcome::ReconDetected));

        // The SAM jumps 10 km north at t = 2 s: the target moves with it and the stray
        // baseline grows by the same 10 km.
        let jump = ThreatRules {
            relocation: Relocation::Jump {
                to: Vec2::new(80.0, 90.0),
                at_s: 2.0,
            },
            ..ThreatRules::STATIC
        };
        let map = ThreatMap::new(target, 20.0).unwrap();
        let scene = ThreatScene::new(map, &[jump]).unwrap();
        let mut m = MissionState::start_in(uav(23.0, 23.0, 0.0), uav(5.0, 5.0, 0.0), &scene);
        let d0 = m.recon_start_dist_km;
        m.after_move_in(&scene);
        assert_eq!(m.target, target);
        m.after_move_in(&scene);
        assert_eq!(m.target, Vec2::new(80.0, 90.0));
        assert!((m.recon_start_dist_km - d0 - 10.0).abs() < 1e-4);
        // A fixed scene is judged exactly as after_move.
        let mut a = mission_with_radar(Some((33.0, 23.0)));
        let mut b = a.clone();
        let fixed = ThreatScene::fixed(a.threats.clone());
        for _ in 0..6 {
            assert_eq!(a.after_move(), b.after_move_in(&fixed));
            assert_eq!(a, b);
        }
    }
}
