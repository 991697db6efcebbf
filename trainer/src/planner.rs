//! The classical cooperative planner: the non-learning anchor every learned policy is
//! compared against. It knows the map.
//!
//! - The recon plans, once per episode, the shortest path from its start to a hold point
//!   [`HOLD_KM`] from the target that stays [`MARGIN_KM`] outside every radar's
//!   *suppressed* radius ([`world::path`]). It flies it at full speed with a pure-pursuit
//!   lookahead, then circles on the spot (minimum speed, full turn) to accumulate dwell.
//! - The jammer escorts: it flies the same path [`TRAIL_KM`] behind the recon. Any radar
//!   the recon could see at nominal radius (within 15 km) is then within
//!   `15 + TRAIL_KM` < 25 km of the jammer, so it is suppressed, which is what lets the recon
//!   pass at half radius. When the recon enters the ring the jammer, 3 km behind, is within
//!   25 km of the SAM, so the SAM is suppressed too (10 km); the jammer holds 3 km short of
//!   the recon's hold point, outside the SAM's suppressed radius.
//! - The recon slows to wait when the jammer falls more than [`WAIT_SEPARATION_KM`] behind,
//!   and circles before entering the ring until the SAM is suppressed.
//!
//! Threats that change in flight: the planner is not clairvoyant. It plans against what
//! the crews know ([`Env::known_state`]: the briefing plus the emitter sensor's reports, at
//! their reported centres; a near report's error, 0.5 km, is inside [`MARGIN_KM`], and a
//! threat is always reported near, within 1.5 radii, before a UAV can reach its disc, so
//! a far report's 2 km is not planned around) and plans again, from where the UAVs
//! are, on every new report (a threat heard for the first time, a better fix, a threat
//! that has moved, the SAM and so the target included). [`Sight::Clairvoyant`]
//! (`--policy planner-clairvoyant`) is the upper reference: it knows every threat from
//! the start, switched on or not, and where each is at every moment. On threats that do not
//! change both are the planner as it always was.
//!
//! Under `paper` it turns by heading jumps (eq. 1). Under an airframe envelope it flies
//! curves ([`CurveFlying`]): the turn component is a bank demand from the heading error to
//! a lookahead point (the L1 law `a = 2 v^2 sin(eta) / L`), and the speed is capped so
//! that the turns ahead fit the envelope (`v <= sqrt(R g tan(bank_max))` for the radius a
//! corner leaves, slower to turn tight); the jammer holds its escort point by speed, not by
//! circling around it.

use crate::env::Env;
use crate::pilot::{speed_unit, steer_toward, Pilot};
use runtime::action::{SPEED_MAX_MPS, SPEED_MIN_MPS};
use runtime::airframe::{Envelope, G_MPS2};
use runtime::geometry::Vec2;
use runtime::mission::RING_KM;
use runtime::sensor::MOVE_REPORT_KM;
use runtime::threat::SUPPRESSED_FACTOR;
use runtime::{Action, MissionState, Uav};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use world::path::{shortest_path_to_ring, Disc, SafePath};

/// Distance from the target at which the recon holds, km (inside the 20 km ring, outside
/// the SAM's suppressed 10 km).
pub const HOLD_KM: f32 = 15.0;
/// Clearance kept outside each radar's suppressed radius, km (the dense-belt generator's
/// route check uses the same, `world::scenario::DENSE_ESCORT_MARGIN_KM`).
pub const MARGIN_KM: f32 = world::scenario::DENSE_ESCORT_MARGIN_KM;
/// How far behind the recon, along its path, the jammer flies, km.
pub const TRAIL_KM: f32 = 3.0;
/// The recon waits (minimum speed) when the jammer is farther than this, km.
pub const WAIT_SEPARATION_KM: f32 = 7.0;
/// Pure-pursuit lookahead along the path, km.
const LOOKAHEAD_KM: f32 = 1.0;

/// A [`Planner`] as a training state saves it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerState {
    /// The path's waypoints, km (none: no plan).
    pub points: Option<Vec<[f32; 2]>>,
    /// The path's length, km.
    pub length_km: f32,
    /// Progress along it, km.
    pub progress_km: f32,
}

/// What a planner knows of threats that change in flight.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sight {
    /// The briefing and the sensor's reports (the planner).
    #[default]
    Sensed,
    /// Every threat and where it is, from the start (the upper reference).
    Clairvoyant,
}

/// What a plan was made against: the number of sensor reports and the threats' centres
/// (the SAM first).
#[derive(Clone, Debug, PartialEq)]
struct Basis {
    reports: u32,
    centres: Vec<Vec2>,
}

impl Basis {
    /// Whether a plan made against `self` is out of date against `now`.
    fn stale(&self, now: &Basis) -> bool {
        self.reports != now.reports
            || self.centres.len() != now.centres.len()
            || self
                .centres
                .iter()
                .zip(&now.centres)
                .any(|(a, b)| a.dist(*b) > MOVE_REPORT_KM)
    }
}

/// The cooperative planner (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct Planner {
    path: Option<SafePath>,
    progress_km: f32,
    sight: Sight,
    /// What the current plan was made against (`None`: not yet known, e.g. after a
    /// restore, when the picture of the next decision is adopted as it is).
    basis: Option<Basis>,
}

impl Planner {
    /// A planner with `sight`.
    pub fn with_sight(sight: Sight) -> Planner {
        Planner {
            sight,
            ..Planner::default()
        }
    }

    /// The mission as this planner sees it: the truth when the threats do not change (or
    /// when clairvoyant), else what the crews know.
    fn seen<'a>(&self, env: &'a Env) -> Cow<'a, MissionState> {
        if env.scene().changes() && self.sight == Sight::Sensed {
            Cow::Owned(env.known_state())
        } else {
            Cow::Borrowed(env.state())
        }
    }

    /// The radar discs a plan keeps `margin` outside of (suppressed radius + margin).
    fn discs(&self, env: &Env, margin: f32) -> Vec<Disc> {
        let scene = env.scene();
        if !scene.changes() {
            return env
                .radars()
                .iter()
                .map(|r| Disc {
                    centre: r.centre,
                    radius_km: r.radius_km * SUPPRESSED_FACTOR + margin,
                })
                .collect();
        }
        let t = env.state().time_s();
        match self.sight {
            Sight::Clairvoyant => (1..scene.start().all().len())
                .map(|i| Disc {
                    centre: scene.centre_at(i, t),
                    radius_km: scene.start().all()[i].radius_km * SUPPRESSED_FACTOR + margin,
                })
                .collect(),
            Sight::Sensed => (1..scene.start().all().len())
                .filter_map(|i| env.knowledge().get(i))
                .map(|k| Disc {
                    centre: k.centre,
                    radius_km: k.radius_km * SUPPRESSED_FACTOR + margin,
                })
                .collect(),
        }
    }

    /// What a plan made now is made against.
    fn basis_now(&self, env: &Env) -> Basis {
        let scene = env.scene();
        let t = env.state().time_s();
        match self.sight {
            Sight::Clairvoyant => Basis {
                reports: 0,
                centres: (0..scene.start().all().len())
                    .map(|i| scene.centre_at(i, t))
                    .collect(),
            },
            Sight::Sensed => Basis {
                reports: env.knowledge().reports(),
                centres: (0..scene.start().all().len())
                    .filter_map(|i| env.knowledge().get(i).map(|k| k.centre))
                    .collect(),
            },
        }
    }

    /// Plans again when the picture has changed since the last plan (changing threats only).
    fn follow_the_picture(&mut self, env: &Env) {
        if !env.scene().changes() {
            return;
        }
        let now = self.basis_now(env);
        match &self.basis {
            None => self.basis = Some(now),
            Some(b) if b.stale(&now) => {
                if env.state().step == 0 {
                    self.reset(env);
                } else {
                    self.replan(env);
                }
            }
            Some(_) => {}
        }
    }

    /// The recon's planned path for the current episode.
    pub fn path(&self) -> Option<&SafePath> {
        self.path.as_ref()
    }

    /// How far the recon is from where its plan says it should be, km (infinite without a
    /// plan).
    pub fn off_path_km(&self, env: &Env) -> f32 {
        self.path.as_ref().map_or(f32::INFINITY, |p| {
            p.at(self.progress_km).0.dist(env.state().recon.pos)
        })
    }

    /// Plans again from the current state, mid-episode: the recon's new path is prefixed with
    /// the leg from the jammer to the recon, and progress starts at the recon, so that the
    /// jammer's escort point stays behind it (a path starting at the recon would put the
    /// escort point on the recon itself and teach the jammer to ram it).
    pub fn replan(&mut self, env: &Env) {
        self.reset(env);
        let s = env.state();
        if let Some(p) = &mut self.path {
            let lead = s.jammer.pos.dist(s.recon.pos);
            p.points.insert(0, s.jammer.pos);
            p.length_km += lead;
            self.progress_km = lead;
        }
    }

    /// The planner's whole state, to be saved.
    pub fn state(&self) -> PlannerState {
        PlannerState {
            points: self
                .path
                .as_ref()
                .map(|p| p.points.iter().map(|v| [v.x, v.y]).collect()),
            length_km: self.path.as_ref().map_or(0.0, |p| p.length_km),
            progress_km: self.progress_km,
        }
    }

    /// The planner a saved [`PlannerState`] describes.
    pub fn from_state(s: &PlannerState) -> Planner {
        Planner {
            sight: Sight::Sensed,
            basis: None,
            path: s.points.as_ref().map(|pts| SafePath {
                points: pts.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
                length_km: s.length_km,
            }),
            progress_km: s.progress_km,
        }
    }
}

impl Pilot for Planner {
    fn reset(&mut self, env: &Env) {
        let seen = self.seen(env);
        let s: &MissionState = &seen;
        let mut margin = MARGIN_KM;
        self.path = None;
        // A start within the margin of a disc (only possible in hand-made scenarios) gets a
        // thinner margin rather than no plan.
        while self.path.is_none() && margin >= 0.0 {
            let discs = self.discs(env, margin);
            self.path = shortest_path_to_ring(s.recon.pos, &discs, s.target, HOLD_KM);
            margin -= 0.5;
        }
        self.progress_km = 0.0;
        self.basis = env.scene().changes().then(|| self.basis_now(env));
    }

    fn act(&mut self, env: &Env) -> Action {
        self.follow_the_picture(env);
        if let Some(e) = env.airframe().envelope() {
            return self.act_curving(env, *e);
        }
        let seen = self.seen(env);
        let s: &MissionState = &seen;
        let Some(path) = &self.path else {
            // No plan: fly at the target and hope (counts against the planner in the metrics).
            return Action([
                steer_toward(&s.recon, s.target),
                1.0,
                steer_toward(&s.jammer, s.target),
                1.0,
            ]);
        };
        let Situation {
            arrived,
            separation,
            must_wait_for_sam,
            ..
        } = Situation::of(path, &mut self.progress_km, s);
        let (recon_turn, recon_speed) = if arrived || must_wait_for_sam {
            (1.0, SPEED_MIN_MPS)
        } else {
            let (aim, _) = path.at(self.progress_km + LOOKAHEAD_KM);
            let speed = if separation > WAIT_SEPARATION_KM {
                SPEED_MIN_MPS
            } else {
                SPEED_MAX_MPS
            };
            (steer_toward(&s.recon, aim), speed)
        };
        let escort_s = (self.progress_km - TRAIL_KM).max(0.0);
        let (escort, _) = path.at(escort_s);
        let to_escort = s.jammer.pos.dist(escort);
        let (jammer_turn, jammer_speed) = if to_escort < 0.3 && (arrived || must_wait_for_sam) {
            (-1.0, SPEED_MIN_MPS)
        } else if to_escort < 0.3 {
            (
                steer_toward(&s.jammer, path.at(escort_s + LOOKAHEAD_KM).0),
                recon_speed,
            )
        } else {
            let aim = if to_escort < LOOKAHEAD_KM {
                path.at(escort_s + LOOKAHEAD_KM).0
            } else {
                escort
            };
            (steer_toward(&s.jammer, aim), SPEED_MAX_MPS)
        };
        Action([
            recon_turn,
            speed_unit(recon_speed),
            jammer_turn,
            speed_unit(jammer_speed),
        ])
    }
}

/// Where the mission stands for the planner at a decision.
struct Situation {
    /// The recon is at the end of its path (the hold point).
    arrived: bool,
    /// Recon-to-jammer distance, km.
    separation: f32,
    /// Recon-to-target distance, km.
    d_rt: f32,
    /// The SAM is suppressed.
    sam_suppressed: bool,
    /// The recon is about to enter the ring with the SAM not suppressed.
    must_wait_for_sam: bool,
}

impl Situation {
    /// Moves the recon's `progress_km` along `path` and reads the situation of `s`.
    fn of(path: &SafePath, progress_km: &mut f32, s: &runtime::MissionState) -> Situation {
        // Progress only moves forward (a path may pass near itself).
        let near = path.project(s.recon.pos);
        if (near - *progress_km).abs() < 5.0 {
            *progress_km = progress_km.max(near);
        }
        let d_rt = s.recon.pos.dist(s.target);
        let sam_suppressed = s.suppression.is(0);
        Situation {
            arrived: *progress_km >= path.length_km - 0.3,
            separation: s.separation_km(),
            d_rt,
            sam_suppressed,
            must_wait_for_sam: !sam_suppressed && d_rt < RING_KM + 1.5,
        }
    }
}

/// How the planner flies curves under an [`Envelope`] (see the module docs).
pub struct CurveFlying;

impl CurveFlying {
    /// Preview distances along the path for the corner-speed cap, km.
    pub const PREVIEW_KM: [f32; 6] = [0.5, 1.0, 2.0, 3.0, 4.5, 6.0];

    /// The L1 lookahead at `speed_mps`, km: 5 s of flight, at least [`LOOKAHEAD_KM`].
    pub fn lookahead_km(speed_mps: f32) -> f32 {
        (speed_mps * 5.0 / 1000.0).max(LOOKAHEAD_KM)
    }

    /// The unit turn (bank demand / bank_max) that steers `uav` toward `aim` by the L1 law.
    pub fn bank_toward(e: &Envelope, uav: &Uav, aim: Vec2) -> f32 {
        let to = aim - uav.pos;
        let l_m = (to.norm() * 1000.0).max(1.0);
        let eta = runtime::geometry::wrap_angle(to.heading() - uav.psi);
        let v = uav.speed_mps;
        // Beyond 90 degrees off the aim, turn as hard as the envelope allows.
        let a = if eta.abs() > core::f32::consts::FRAC_PI_2 {
            f32::INFINITY.copysign(eta)
        } else {
            2.0 * v * v * eta.sin() / l_m
        };
        ((a / G_MPS2).atan() / e.bank_max_rad).clamp(-1.0, 1.0)
    }

    /// The fastest speed at which a coordinated turn of radius `r_m` stays inside the
    /// envelope: `sqrt(r g tan(bank_max))`.
    pub fn speed_for_radius(e: &Envelope, r_m: f32) -> f32 {
        (r_m * G_MPS2 * e.bank_max_rad.tan()).sqrt()
    }

    /// The speed cap for flying `path` from `s_km` with `uav`: each previewed point of the
    /// path, whose direction differs from the heading by `theta`, leaves a tangent arc of
    /// radius `d / tan(theta / 2)` from here (`d` its distance along the path).
    pub fn corner_speed(e: &Envelope, uav: &Uav, path: &SafePath, s_km: f32) -> f32 {
        let mut cap = e.speed_max_mps;
        for d in Self::PREVIEW_KM {
            let (_, dir) = path.at(s_km + d);
            let theta = runtime::geometry::wrap_angle(dir.heading() - uav.psi).abs();
            let half = (0.5 * theta).min(1.5).tan();
            if half > 1e-3 {
                cap = cap.min(Self::speed_for_radius(e, 1000.0 * d / half));
            }
        }
        cap.clamp(e.speed_min_mps, e.speed_max_mps)
    }

    /// The speed from which the envelope's deceleration still reaches `v_end` within
    /// `dist_km`.
    pub fn braking_speed(e: &Envelope, v_end: f32, dist_km: f32) -> f32 {
        (v_end * v_end + 2.0 * e.decel_max_mps2 * 1000.0 * dist_km.max(0.0)).sqrt()
    }
}

impl Planner {
    /// [`Pilot::act`] under an envelope: the same plan, flown in curves.
    fn act_curving(&mut self, env: &Env, e: Envelope) -> Action {
        let seen = self.seen(env);
        let s: &MissionState = &seen;
        let unit = |v: f32| e.speed_unit(v);
        let Some(path) = &self.path else {
            return Action([
                CurveFlying::bank_toward(&e, &s.recon, s.target),
                1.0,
                CurveFlying::bank_toward(&e, &s.jammer, s.target),
                1.0,
            ]);
        };
        let Situation {
            arrived,
            separation,
            d_rt,
            sam_suppressed,
            must_wait_for_sam,
        } = Situation::of(path, &mut self.progress_km, s);
        let holding = arrived || must_wait_for_sam;
        let (recon_turn, recon_speed) = if holding {
            (1.0, e.speed_min_mps)
        } else {
            let l = CurveFlying::lookahead_km(s.recon.speed_mps);
            let (aim, _) = path.at(self.progress_km + l);
            let mut v = if separation > WAIT_SEPARATION_KM {
                e.speed_min_mps
            } else {
                e.speed_max_mps
            };
            v = v.min(CurveFlying::corner_speed(
                &e,
                &s.recon,
                path,
                self.progress_km,
            ));
            // Slow down in time for the hold circle, and for the ring while the SAM is up.
            let to_end = path.length_km - self.progress_km;
            v = v.min(CurveFlying::braking_speed(
                &e,
                e.speed_min_mps,
                to_end - 0.3,
            ));
            if !sam_suppressed {
                let to_wait = d_rt - (RING_KM + 1.5);
                v = v.min(CurveFlying::braking_speed(&e, e.speed_min_mps, to_wait));
            }
            (CurveFlying::bank_toward(&e, &s.recon, aim), v)
        };
        let escort_s = (self.progress_km - TRAIL_KM).max(0.0);
        let (escort, _) = path.at(escort_s);
        let to_escort = s.jammer.pos.dist(escort);
        let jp = path.project(s.jammer.pos);
        let on_path = path.at(jp).0.dist(s.jammer.pos) < 1.0 && jp <= escort_s + 1.0;
        let (jammer_turn, jammer_speed) = if holding && to_escort < 1.0 {
            (-1.0, e.speed_min_mps)
        } else if on_path {
            // Along the path behind the recon: hold the escort point by speed.
            let l = CurveFlying::lookahead_km(s.jammer.speed_mps);
            let gap_km = escort_s - jp;
            let v = (s.recon.speed_mps + 40.0 * gap_km)
                .min(CurveFlying::corner_speed(&e, &s.jammer, path, jp))
                .min(CurveFlying::braking_speed(
                    &e,
                    e.speed_min_mps,
                    gap_km.max(0.0) + 0.2,
                ))
                .clamp(e.speed_min_mps, e.speed_max_mps);
            (
                CurveFlying::bank_toward(&e, &s.jammer, path.at(jp + l).0),
                v,
            )
        } else {
            let l = CurveFlying::lookahead_km(s.jammer.speed_mps);
            let aim = if to_escort < l {
                path.at(escort_s + l).0
            } else {
                escort
            };
            (
                CurveFlying::bank_toward(&e, &s.jammer, aim),
                e.speed_max_mps,
            )
        };
        // Never close on the recon: slowest when within 1.5 km.
        let jammer_speed = if separation < 1.5 {
            e.speed_min_mps
        } else {
            jammer_speed
        };
        Action([
            recon_turn,
            unit(recon_speed),
            jammer_turn,
            unit(jammer_speed),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reward::RewardConfig;
    use world::scenario::Scenario;

    fn env(name: &str, seed: u64) -> Env {
        Env::new(
            Scenario::by_name(name).unwrap(),
            RewardConfig::default(),
            seed,
        )
        .unwrap()
    }

    #[test]
    fn under_fixed_wing_the_planner_flies_curves_inside_the_envelope_and_succeeds() {
        let sc = Scenario {
            airframe: runtime::Airframe::FIXED_WING,
            ..Scenario::by_name("dense-5").unwrap()
        };
        for seed in 0..4 {
            let mut e = Env::new(sc.clone(), RewardConfig::default(), seed).unwrap();
            let mut p = Planner::default();
            p.reset(&e);
            let mut n_max: f32 = 0.0;
            while !e.done() {
                let a = p.act(&e);
                e.step(a);
                n_max = n_max.max(e.load_factor()[0]).max(e.load_factor()[1]);
            }
            assert_eq!(e.outcome(), Some(runtime::Outcome::Success), "seed {seed}");
            assert!(n_max <= 1.4143, "{n_max}");
        }
    }

    #[test]
    fn the_corner_speed_is_slower_for_a_tighter_turn() {
        let e = runtime::Envelope::FIXED_WING;
        // 45-degree bank: v = sqrt(r g) for r = 255 m is 50 m/s.
        assert!((CurveFlying::speed_for_radius(&e, 254.93) - 50.0).abs() < 0.01);
        let path = SafePath {
            points: vec![
                Vec2::new(10.0, 10.0),
                Vec2::new(12.0, 10.0),
                Vec2::new(12.0, 20.0),
            ],
            length_km: 12.0,
        };
        let uav = |x: f32| Uav {
            pos: Vec2::new(x, 10.0),
            psi: 0.0,
            speed_mps: 200.0,
        };
        // The corner at 2 km along the path is first previewed 3 km ahead from the start
        // and 2 km ahead from 1 km along (a preview landing on the corner itself still reads
        // the first leg): a 90-degree turn, tan(45 deg) = 1, leaves arcs of 3 and 2 km, so
        // the caps are sqrt(r g tan 45) = sqrt(3000 g) and sqrt(2000 g).
        let far = CurveFlying::corner_speed(&e, &uav(10.0), &path, 0.0);
        let near = CurveFlying::corner_speed(&e, &uav(11.0), &path, 1.0);
        assert!((far - (3000.0 * G_MPS2).sqrt()).abs() < 0.05, "{far}");
        assert!((near - (2000.0 * G_MPS2).sqrt()).abs() < 0.05, "{near}");
    }

    #[test]
    fn a_saved_planner_acts_as_the_original() {
        let mut e = env("dense-5", 7);
        let mut a = Planner::default();
        a.reset(&e);
        for _ in 0..120 {
            let act = a.act(&e);
            e.step(act);
        }
        let mut b = Planner::from_state(&a.state());
        assert_eq!(b.state(), a.state());
        for _ in 0..120 {
            let (x, y) = (a.act(&e), b.act(&e));
            assert_eq!(x.0, y.0);
            e.step(x);
        }
        assert!(a.state().progress_km > 10.0, "the recon made progress");
    }

    #[test]
    fn a_replan_starts_at_the_jammer_and_puts_the_recon_ahead_of_its_escort_point() {
        let mut e = env("dense-3", 2);
        let mut p = Planner::default();
        p.reset(&e);
        // Fly off the plan: a gentle left arc.
        for _ in 0..60 {
            e.step(Action([0.05, 1.0, 0.0, 1.0]));
        }
        assert_eq!(e.outcome(), None);
        assert!(p.off_path_km(&e) > 2.0, "{}", p.off_path_km(&e));
        p.replan(&e);
        let s = e.state();
        let path = p.path().unwrap();
        assert_eq!(path.points[0], s.jammer.pos);
        let lead = s.jammer.pos.dist(s.recon.pos);
        let progress = p.state().progress_km;
        assert!((progress - lead).abs() < 1e-4);
        assert!(path.at(progress).0.dist(s.recon.pos) < 1e-3);
        assert!(p.off_path_km(&e) < 1e-3);
        // The escort point (TRAIL_KM behind) is on the leg from the jammer, not on the recon.
        let escort = path.at((progress - TRAIL_KM).max(0.0)).0;
        assert!(escort.dist(s.recon.pos) >= TRAIL_KM.min(lead) - 1e-3);
    }
}
