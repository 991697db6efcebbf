//! Threats that change during the flight, on the world's side: the scenario-file fields of
//! [`runtime::threat::ThreatRules`] (docs/spec.md section 8) and the two families that use
//! them, `popup-N` and `mobile-N` (docs/mission.md).
//!
//! # Pop-up radars (`popup-N`)
//!
//! `N` briefed radars drawn exactly as `dense-N` draws its belt, then (from the same
//! stream) one or two unbriefed radars in the same belt, each placed where the escorted
//! route of the briefed layout (`Scenario::escorted_route_km`'s path) passes inside its
//! nominal disc, at least [`crate::scenario::DENSE_MIN_SPACING_KM`] from every other radar
//! and farther from the starts than its activation distance plus
//! [`crate::scenario::START_CLEARANCE_KM`]. Each switches on when a UAV first comes within
//! [`POPUP_WITHIN_KM`] of it (drawn per radar, before its centre), so it is heard (the sensor's range is twice
//! its radius, 30 km) as the UAVs approach. The whole layout must pass the dense-belt
//! acceptance (`Scenario::layout_acceptable` and an escorted route of at most
//! [`crate::scenario::DENSE_MAX_ROUTE_KM`]) and a reactive route (the briefed route until
//! the first pop-up switches on, then around everything) of at most
//! [`POPUP_MAX_REACTIVE_ROUTE_KM`]; otherwise the layout is drawn again.
//!
//! # A mobile SAM site (`mobile-N`)
//!
//! `N` briefed radars drawn as `dense-N`, then one relocation of the SAM site (and so of
//! the target and its reconnaissance ring): [`MOBILE_SHIFT_KM`] away in a uniform
//! direction, either a jump at a time in [`MOBILE_JUMP_S`] or a drive at a speed in
//! [`MOBILE_SPEED_MPS`] from a time in [`MOBILE_DRIVE_START_S`]. The layout must pass the
//! acceptance for the moved target too.
//!
//! It does not model sensing (`runtime::sensor`) or judge (`runtime::mission`).

use crate::path::{shortest_path_to_ring, Disc};
use crate::scenario::{
    Radar, Scenario, ScenarioError, DENSE_ALONG_KM, DENSE_CANDIDATES, DENSE_ESCORT_MARGIN_KM,
    DENSE_HALF_WIDTH_KM, DENSE_MIN_SPACING_KM, RADAR_RADIUS_KM, START_CLEARANCE_KM,
};
use crate::threat_fields::Changes;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use runtime::mission::{MAP_KM, RING_KM};
use runtime::threat::{Activation, Relocation, ThreatRules, SUPPRESSED_FACTOR};
use runtime::Vec2;

/// Pop-up radars switch on when a UAV first comes within a distance drawn from this range, km.
pub const POPUP_WITHIN_KM: (f32, f32) = (22.0, 28.0);
/// Pop-up layouts: the longest reactive route accepted, km: the briefed escorted route up
/// to where the first pop-up switches on, then the escorted route from there around every
/// radar (what a pilot that learns of the pop-up only then can fly; at 200 m/s 76 km take
/// 380 of the 500 steps, leaving the 90 s dwell).
pub const POPUP_MAX_REACTIVE_ROUTE_KM: f32 = 76.0;
/// A mobile SAM site moves this far, km (drawn uniformly).
pub const MOBILE_SHIFT_KM: (f32, f32) = (5.0, 9.0);
/// A jumping SAM site jumps at a time drawn from this range, s.
pub const MOBILE_JUMP_S: (f32, f32) = (60.0, 240.0);
/// A driving SAM site drives at a speed drawn from this range, m/s.
pub const MOBILE_SPEED_MPS: (f32, f32) = (15.0, 30.0);
/// A driving SAM site sets off at a time drawn from this range, s.
pub const MOBILE_DRIVE_START_S: (f32, f32) = (0.0, 150.0);
const MAX_DRAWS: usize = 10_000;

/// Rounded to whole metres (or milliseconds), so a file's three decimals read back exactly.
fn milli(v: f32) -> f32 {
    (v * 1000.0).round() / 1000.0
}

/// The pop-up layout of `popup-{count}` drawn from `rng` (see the module docs).
impl Scenario {
    /// The pop-up layout of `popup-{count}` drawn from `rng` (see the module docs).
    pub fn popup_threats(
        &self,
        count: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Vec<Radar>, Changes), ScenarioError> {
        let s = self;
        let (o, u, across) = s.belt_frame();
        for _ in 0..MAX_DRAWS {
            let briefed = s.dense_radars(count, rng)?;
            let discs = Self::escorted_discs(&briefed);
            let Some(route) = shortest_path_to_ring(s.recon_start, &discs, s.target, RING_KM)
            else {
                continue;
            };
            let popups = 1 + rng.gen_range(0..2usize);
            let mut all = briefed.clone();
            let mut rules = vec![ThreatRules::STATIC; count];
            for _ in 0..popups {
                let km = milli(rng.gen_range(POPUP_WITHIN_KM.0..=POPUP_WITHIN_KM.1));
                for _ in 0..DENSE_CANDIDATES {
                    let along = rng.gen_range(DENSE_ALONG_KM.0..=DENSE_ALONG_KM.1);
                    let off = rng.gen_range(-DENSE_HALF_WIDTH_KM..=DENSE_HALF_WIDTH_KM);
                    let p = o + u * along + across * off;
                    let centre = Vec2::new(milli(p.x), milli(p.y));
                    let on_map =
                        (0.0..=MAP_KM).contains(&centre.x) && (0.0..=MAP_KM).contains(&centre.y);
                    let spaced = all
                        .iter()
                        .all(|r| r.centre.dist(centre) >= DENSE_MIN_SPACING_KM);
                    let clear = [s.recon_start, s.jammer_start]
                        .iter()
                        .all(|st| st.dist(centre) >= km + START_CLEARANCE_KM);
                    let on_route = route.at(route.project(centre)).0.dist(centre) < RADAR_RADIUS_KM;
                    if on_map && spaced && clear && on_route {
                        all.push(Radar {
                            centre,
                            radius_km: RADAR_RADIUS_KM,
                        });
                        rules.push(ThreatRules {
                            briefed: false,
                            activation: Activation::Within { km },
                            relocation: Relocation::Fixed,
                        });
                        break;
                    }
                }
            }
            if all.len() == count + popups
                && s.layout_acceptable(&all)
                && s.escorted_route_km(&all)
                    .is_some_and(|l| l <= crate::scenario::DENSE_MAX_ROUTE_KM)
                && Self::reactive_route_km(s, &route, &all[count..], &rules[count..], &all)
                    .is_some_and(|l| l <= POPUP_MAX_REACTIVE_ROUTE_KM)
            {
                return Ok((
                    all,
                    Changes {
                        sam: ThreatRules::STATIC,
                        radars: rules,
                    },
                ));
            }
        }
        Err(ScenarioError::NoLayout(s.name.clone()))
    }

    /// The discs an escorted route keeps out of: each radar's suppressed disc plus the
    /// planner's margin.
    fn escorted_discs(radars: &[Radar]) -> Vec<Disc> {
        radars
            .iter()
            .map(|r| Disc {
                centre: r.centre,
                radius_km: r.radius_km * SUPPRESSED_FACTOR + DENSE_ESCORT_MARGIN_KM,
            })
            .collect()
    }

    /// The reactive route of a pop-up layout, km (see [`POPUP_MAX_REACTIVE_ROUTE_KM`]): along
    /// `briefed_route` to its first point within activation range of one of `popups`, then the
    /// escorted route from there around every one of `all`.
    fn reactive_route_km(
        s: &Scenario,
        briefed_route: &crate::path::SafePath,
        popups: &[Radar],
        rules: &[ThreatRules],
        all: &[Radar],
    ) -> Option<f32> {
        let within = |p: Vec2| {
            popups
                .iter()
                .zip(rules)
                .any(|(r, rule)| match rule.activation {
                    Activation::Within { km } => p.dist(r.centre) <= km,
                    _ => false,
                })
        };
        let mut along = 0.0;
        while along < briefed_route.length_km && !within(briefed_route.at(along).0) {
            along += 0.5;
        }
        let from = briefed_route.at(along).0;
        shortest_path_to_ring(from, &Self::escorted_discs(all), s.target, RING_KM)
            .map(|p| along + p.length_km)
    }

    /// The layout of `mobile-{count}` drawn from `rng` (see the module docs).
    /// The layout of `mobile-{count}` drawn from `rng` (see the module docs).
    pub fn mobile_threats(
        &self,
        count: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Vec<Radar>, Changes), ScenarioError> {
        let s = self;
        for _ in 0..MAX_DRAWS {
            let radars = s.dense_radars(count, rng)?;
            let dir = Vec2::from_heading(rng.gen_range(0.0..core::f32::consts::TAU));
            let shift = rng.gen_range(MOBILE_SHIFT_KM.0..=MOBILE_SHIFT_KM.1);
            let p = s.target + dir * shift;
            let to = Vec2::new(milli(p.x), milli(p.y));
            let relocation = if rng.gen_bool(0.5) {
                Relocation::Jump {
                    to,
                    at_s: milli(rng.gen_range(MOBILE_JUMP_S.0..=MOBILE_JUMP_S.1)),
                }
            } else {
                Relocation::Path {
                    to,
                    speed_mps: milli(rng.gen_range(MOBILE_SPEED_MPS.0..=MOBILE_SPEED_MPS.1)),
                    start_s: milli(rng.gen_range(MOBILE_DRIVE_START_S.0..=MOBILE_DRIVE_START_S.1)),
                }
            };
            let moved = Scenario {
                target: to,
                ..s.clone()
            };
            let on_map = (0.0..=MAP_KM).contains(&to.x) && (0.0..=MAP_KM).contains(&to.y);
            if on_map
                && moved.layout_acceptable(&radars)
                && moved
                    .escorted_route_km(&radars)
                    .is_some_and(|l| l <= crate::scenario::DENSE_MAX_ROUTE_KM)
            {
                return Ok((
                    radars,
                    Changes {
                        sam: ThreatRules {
                            relocation,
                            ..ThreatRules::STATIC
                        },
                        radars: vec![ThreatRules::STATIC; count],
                    },
                ));
            }
        }
        Err(ScenarioError::NoLayout(s.name.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Layout;

    fn err(text: &str) -> String {
        Scenario::from_toml_str(text, "bad.toml", "bad")
            .unwrap_err()
            .to_string()
    }

    const RADAR: &str = "[[radar]]\nx_km = 50.0\ny_km = 50.0\n";

    #[test]
    fn file_fields_give_the_rules_and_bad_ones_name_the_field() {
        let text = format!(
            "{RADAR}briefed = false\nactive_within_km = 25.0\n[radar.relocate]\nto_x_km = 55.0\n\
             to_y_km = 50.0\nspeed_mps = 20.0\nstart_s = 30.0\n\
             [target.relocate]\nto_x_km = 85.0\nto_y_km = 80.0\nat_s = 100.0\n"
        );
        let s = Scenario::from_toml_str(&text, "ok.toml", "ok").unwrap();
        let r = s.changes.radars[0];
        assert!(!r.briefed);
        assert_eq!(r.activation, Activation::Within { km: 25.0 });
        assert_eq!(
            r.relocation,
            Relocation::Path {
                to: Vec2::new(55.0, 50.0),
                speed_mps: 20.0,
                start_s: 30.0
            }
        );
        assert_eq!(
            s.changes.sam.relocation,
            Relocation::Jump {
                to: Vec2::new(85.0, 80.0),
                at_s: 100.0
            }
        );
        let e = err(&format!(
            "{RADAR}[radar.relocate]\nto_x_km = 1.0\nto_y_km = 1.0\nspeed_mps = 31.0\n"
        ));
        assert!(
            e.contains("bad.toml") && e.contains("radar[0].relocate.speed_mps") && e.contains("31"),
            "{e}"
        );
        let e = err(&format!("{RADAR}active_from_s = -2.0\n"));
        assert!(e.contains("radar[0].active_from_s"), "{e}");
        let e = err(&format!(
            "{RADAR}active_from_s = 2.0\nactive_within_km = 3.0\n"
        ));
        assert!(e.contains("not both"), "{e}");
        let e = err("[target.relocate]\nto_x_km = 120.0\nto_y_km = 1.0\nat_s = 1.0\n");
        assert!(
            e.contains("target.relocate.to_x_km") && e.contains("120"),
            "{e}"
        );
        let e = err("[target.relocate]\nto_x_km = 10.0\nto_y_km = 1.0\n");
        assert!(
            e.contains("target.relocate") && e.contains("speed_mps"),
            "{e}"
        );
        let e =
            err("[target.relocate]\nto_x_km = 10.0\nto_y_km = 1.0\nat_s = 5.0\nstart_s = 1.0\n");
        assert!(e.contains("target.relocate.start_s"), "{e}");
        let e = err(&format!("{RADAR}briefed = 3\n"));
        assert!(e.contains("bad.toml") && e.contains("briefed"), "{e}");
        // A file without any of them changes nothing.
        let s = Scenario::from_toml_str(RADAR, "ok.toml", "ok").unwrap();
        assert_eq!(s.changes, Changes::default());
    }

    #[test]
    fn popup_layouts_add_unbriefed_radars_on_the_briefed_route_and_are_seeded() {
        for n in [1, 3, 6] {
            let s = Scenario::by_name(&format!("popup-{n}")).unwrap();
            assert_eq!(s.layout, Layout::Popup { count: n });
            for seed in 0..6 {
                let e = s.episode(seed).unwrap();
                let hidden: Vec<_> = e.changes.radars.iter().filter(|r| !r.briefed).collect();
                assert!((1..=2).contains(&hidden.len()), "{}", hidden.len());
                assert_eq!(e.radars.len(), n + hidden.len());
                assert!(e.changes.radars[..n].iter().all(|r| r.is_static()));
                for r in &hidden {
                    let Activation::Within { km } = r.activation else {
                        panic!("{r:?}")
                    };
                    assert!((POPUP_WITHIN_KM.0..=POPUP_WITHIN_KM.1).contains(&km));
                }
                // Off at the start: the truth holds the SAM and the briefed radars only.
                assert_eq!(e.state.threats.all().len(), n + 1);
                assert!(e.scene.changes());
                assert!(s.layout_acceptable(&e.radars));
                assert_eq!(e.radars, s.episode(seed).unwrap().radars);
            }
        }
        assert!(Scenario::by_name("popup-7").is_err());
    }

    #[test]
    fn mobile_layouts_move_the_sam_once_within_the_limits() {
        let s = Scenario::by_name("mobile-4").unwrap();
        let (mut jumps, mut drives) = (0, 0);
        for seed in 0..12 {
            let e = s.episode(seed).unwrap();
            assert_eq!(e.radars.len(), 4);
            let (to, ok) = match e.changes.sam.relocation {
                Relocation::Jump { to, at_s } => {
                    jumps += 1;
                    (to, (MOBILE_JUMP_S.0..=MOBILE_JUMP_S.1).contains(&at_s))
                }
                Relocation::Path {
                    to,
                    speed_mps,
                    start_s,
                } => {
                    drives += 1;
                    (
                        to,
                        speed_mps <= 30.0
                            && (MOBILE_DRIVE_START_S.0..=MOBILE_DRIVE_START_S.1).contains(&start_s),
                    )
                }
                Relocation::Fixed => panic!("the SAM must move"),
            };
            assert!(ok);
            let shift = to.dist(s.target);
            assert!((MOBILE_SHIFT_KM.0 - 1e-3..=MOBILE_SHIFT_KM.1 + 1e-3).contains(&shift));
            assert_eq!(e.scene.centre_at(0, 1000.0), to);
        }
        assert!(jumps > 0 && drives > 0, "{jumps} {drives}");
    }
}
