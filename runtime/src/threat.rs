//! Ground threats (early-warning radars and the SAM site) and their suppression by the jammer.
//!
//! A threat has a centre and a nominal radius. While the jammer is within
//! [`JAM_RANGE_KM`] of the centre the threat is *suppressed* and its effective radius is
//! [`SUPPRESSED_FACTOR`] times the nominal one (docs/spec.md section 3).
//!
//! Threats may change during the flight (docs/spec.md section 3a): each has
//! [`ThreatRules`] (briefed or not, when it switches on, whether it relocates), and a
//! [`ThreatScene`] is the start map with the rules of every threat. The truth at time `t`
//! ([`ThreatScene::truth`]) is a pure function of the scene, `t` and which proximity
//! activations have happened (latched by the mission, [`ThreatScene::latch`]). This module
//! does not sense threats (that is `sensor`) and does not judge (that is `mission`).

use crate::geometry::Vec2;

/// Maximum number of early-warning radars in one mission (the paper uses 1 to 4).
pub const MAX_RADARS: usize = 8;
/// Maximum number of threats: the radars plus the SAM site.
pub const MAX_THREATS: usize = MAX_RADARS + 1;
/// A threat is suppressed while the jammer is within this distance of its centre (km).
/// "Within" is inclusive: at exactly this distance the threat is suppressed.
pub const JAM_RANGE_KM: f32 = 25.0;
/// Effective radius of a suppressed threat, as a fraction of its nominal radius.
pub const SUPPRESSED_FACTOR: f32 = 0.5;

/// What a threat is: radars only see, the SAM site also shoots (it can down the jammer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThreatKind {
    /// An early-warning radar.
    Radar,
    /// The surface-to-air missile site defending the target.
    Sam,
}

/// One ground threat.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Threat {
    /// Centre, km.
    pub centre: Vec2,
    /// Nominal (unjammed) detection radius, km.
    pub radius_km: f32,
    /// Radar or SAM.
    pub kind: ThreatKind,
}

impl Threat {
    /// Whether a jammer at `jammer` suppresses this threat.
    pub fn suppressed_by(&self, jammer: Vec2) -> bool {
        (self.centre - jammer).norm2() <= JAM_RANGE_KM * JAM_RANGE_KM
    }

    /// Effective radius given the suppression state.
    pub fn effective_radius(&self, suppressed: bool) -> f32 {
        if suppressed {
            self.radius_km * SUPPRESSED_FACTOR
        } else {
            self.radius_km
        }
    }

    /// Whether `p` is strictly inside the effective radius.
    pub fn covers(&self, p: Vec2, suppressed: bool) -> bool {
        let r = self.effective_radius(suppressed);
        (p - self.centre).norm2() < r * r
    }
}

/// Which threats of a [`ThreatMap`] are suppressed, one bit per threat index.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Suppression(pub u16);

impl Suppression {
    /// Whether threat `i` is suppressed.
    pub fn is(&self, i: usize) -> bool {
        self.0 & (1 << i) != 0
    }
}

/// Relocation speeds above this are refused, m/s (a towed or self-propelled site).
pub const MAX_RELOCATION_SPEED_MPS: f32 = 30.0;

/// When a threat switches on (emits, detects, shoots).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    /// From the start.
    Always,
    /// From this mission time on, s.
    From {
        /// Mission time, s.
        t_s: f32,
    },
    /// From the first decision at which a UAV is within this distance of its centre, km
    /// (latched: it stays on).
    Within {
        /// Distance, km.
        km: f32,
    },
}

/// Whether and how a threat moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Relocation {
    /// It stays where it starts.
    Fixed,
    /// From `start_s` on it drives in a straight line to `to` at `speed_mps`, then stays.
    Path {
        /// Where it ends, km.
        to: Vec2,
        /// Ground speed, m/s (at most [`MAX_RELOCATION_SPEED_MPS`]).
        speed_mps: f32,
        /// When it sets off, s.
        start_s: f32,
    },
    /// At `at_s` it is at `to` (a relocation between two looks).
    Jump {
        /// Where it is from `at_s` on, km.
        to: Vec2,
        /// When, s.
        at_s: f32,
    },
}

/// The rules of one threat: what the crews are told before take-off and how it changes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThreatRules {
    /// Known before take-off (in the briefing). An unbriefed threat is known only once sensed.
    pub briefed: bool,
    /// When it switches on.
    pub activation: Activation,
    /// How it moves.
    pub relocation: Relocation,
}

impl ThreatRules {
    /// Briefed, on from the start, never moves: every threat before changing threats existed.
    pub const STATIC: ThreatRules = ThreatRules {
        briefed: true,
        activation: Activation::Always,
        relocation: Relocation::Fixed,
    };

    /// Whether these are [`ThreatRules::STATIC`].
    pub fn is_static(&self) -> bool {
        *self == Self::STATIC
    }

    /// The centre at mission time `t_s` of a threat that starts at `start`.
    pub fn centre_at(&self, start: Vec2, t_s: f32) -> Vec2 {
        match self.relocation {
            Relocation::Fixed => start,
            Relocation::Jump { to, at_s } => {
                if t_s >= at_s {
                    to
                } else {
                    start
                }
            }
            Relocation::Path {
                to,
                speed_mps,
                start_s,
            } => {
                let leg = to - start;
                let len = leg.norm();
                let driven = (t_s - start_s).max(0.0) * speed_mps / 1000.0;
                if len <= 0.0 || driven >= len {
                    to
                } else {
                    start + leg * (driven / len)
                }
            }
        }
    }

    /// Checks the numbers (finite, non-negative times and distances, a speed in
    /// `(0, MAX_RELOCATION_SPEED_MPS]`); `sam` refuses what the SAM site may not do (be
    /// unbriefed or switch on late: it defends the target from the start).
    pub fn check(&self, sam: bool) -> Result<(), RulesError> {
        let time = |t: f32| t.is_finite() && t >= 0.0;
        match self.activation {
            Activation::Always => {}
            Activation::From { t_s } if time(t_s) && !sam => {}
            Activation::Within { km } if km.is_finite() && km > 0.0 && !sam => {}
            _ if sam => return Err(RulesError::SamAlwaysOn),
            Activation::From { .. } => return Err(RulesError::Time),
            Activation::Within { .. } => return Err(RulesError::Distance),
        }
        if sam && !self.briefed {
            return Err(RulesError::SamAlwaysOn);
        }
        let on_map = |p: Vec2| p.x.is_finite() && p.y.is_finite();
        match self.relocation {
            Relocation::Fixed => Ok(()),
            Relocation::Jump { to, at_s } => match (on_map(to), time(at_s)) {
                (false, _) => Err(RulesError::Position),
                (_, false) => Err(RulesError::Time),
                _ => Ok(()),
            },
            Relocation::Path {
                to,
                speed_mps,
                start_s,
            } => {
                if !on_map(to) {
                    Err(RulesError::Position)
                } else if !time(start_s) {
                    Err(RulesError::Time)
                } else if !(speed_mps > 0.0 && speed_mps <= MAX_RELOCATION_SPEED_MPS) {
                    Err(RulesError::Speed)
                } else {
                    Ok(())
                }
            }
        }
    }
}

/// Why a threat's rules were refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RulesError {
    /// A time is negative or not finite.
    Time,
    /// An activation distance is not positive and finite.
    Distance,
    /// A relocation's end is not finite.
    Position,
    /// A relocation speed is outside `(0, MAX_RELOCATION_SPEED_MPS]`.
    Speed,
    /// The SAM site was given a late activation or no briefing.
    SamAlwaysOn,
}

impl core::fmt::Display for RulesError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RulesError::Time => write!(f, "a time must be a finite number of seconds >= 0"),
            RulesError::Distance => write!(f, "an activation distance must be positive km"),
            RulesError::Position => write!(f, "a relocation's end must be a finite position"),
            RulesError::Speed => write!(
                f,
                "a relocation speed must be above 0 and at most {MAX_RELOCATION_SPEED_MPS} m/s"
            ),
            RulesError::SamAlwaysOn => write!(
                f,
                "the SAM site is briefed and on from the start (it may only relocate)"
            ),
        }
    }
}

/// The threats of a mission with their rules: the start map (every threat, active or not,
/// at its start centre; the SAM first) and one [`ThreatRules`] per threat (same index).
#[derive(Clone, Debug, PartialEq)]
pub struct ThreatScene {
    start: ThreatMap,
    rules: [ThreatRules; MAX_THREATS],
    changing: bool,
}

impl ThreatScene {
    /// Every threat of `map` briefed and static: the scene of every fixed mission.
    pub fn fixed(map: ThreatMap) -> ThreatScene {
        ThreatScene {
            start: map,
            rules: [ThreatRules::STATIC; MAX_THREATS],
            changing: false,
        }
    }

    /// `map` with `rules[i]` for threat `i` (threats past the end of `rules` are static).
    pub fn new(map: ThreatMap, rules: &[ThreatRules]) -> Result<ThreatScene, RulesError> {
        let mut all = [ThreatRules::STATIC; MAX_THREATS];
        for (i, (slot, r)) in all.iter_mut().zip(rules).enumerate() {
            if i < map.all().len() {
                r.check(i == 0)?;
                *slot = *r;
            }
        }
        let changing = all.iter().any(|r| !r.is_static());
        Ok(ThreatScene {
            start: map,
            rules: all,
            changing,
        })
    }

    /// The start map: every threat at its start centre.
    pub fn start(&self) -> &ThreatMap {
        &self.start
    }

    /// The rules of threat `i` (of [`ThreatScene::start`]).
    pub fn rules(&self, i: usize) -> ThreatRules {
        self.rules[i]
    }

    /// Whether any threat is unbriefed, switches on late or moves. A scene that does not
    /// change is judged and observed exactly as its start map.
    pub fn changes(&self) -> bool {
        self.changing
    }

    /// Where threat `i` is at mission time `t_s`.
    pub fn centre_at(&self, i: usize, t_s: f32) -> Vec2 {
        self.rules[i].centre_at(self.start.all()[i].centre, t_s)
    }

    /// Whether threat `i` is on at `t_s`, given the latched proximity activations.
    pub fn is_active(&self, i: usize, t_s: f32, latched: u16) -> bool {
        match self.rules[i].activation {
            Activation::Always => true,
            Activation::From { t_s: from } => t_s >= from,
            Activation::Within { .. } => latched & (1 << i) != 0,
        }
    }

    /// `latched` plus the proximity activations of threats that a UAV at one of `uavs` is
    /// within range of at `t_s` (a bit per threat index, never cleared).
    pub fn latch(&self, latched: u16, t_s: f32, uavs: [Vec2; 2]) -> u16 {
        let mut bits = latched;
        for i in 0..self.start.all().len() {
            if let Activation::Within { km } = self.rules[i].activation {
                let c = self.centre_at(i, t_s);
                if uavs.iter().any(|u| (*u - c).norm2() <= km * km) {
                    bits |= 1 << i;
                }
            }
        }
        bits
    }

    /// The truth at `t_s`: every active threat at its centre, in scene order (the SAM, which
    /// is always on, first).
    pub fn truth(&self, t_s: f32, latched: u16) -> ThreatMap {
        let mut threats = heapless::Vec::new();
        for (i, t) in self.start.all().iter().enumerate() {
            if self.is_active(i, t_s, latched) {
                // At most as many as the start map holds: cannot fail.
                let _ = threats.push(Threat {
                    centre: self.centre_at(i, t_s),
                    ..*t
                });
            }
        }
        ThreatMap { threats }
    }
}

/// Why a threat map could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThreatMapError {
    /// More radars than [`MAX_RADARS`].
    TooManyRadars,
    /// A centre or radius is not finite, or a radius is not positive.
    Invalid,
}

impl core::fmt::Display for ThreatMapError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ThreatMapError::TooManyRadars => write!(f, "more than {MAX_RADARS} radars"),
            ThreatMapError::Invalid => write!(f, "threat centre or radius not finite and positive"),
        }
    }
}

/// The SAM site (index 0) and up to [`MAX_RADARS`] radars (indices 1..).
#[derive(Clone, Debug, PartialEq)]
pub struct ThreatMap {
    threats: heapless::Vec<Threat, MAX_THREATS>,
}

impl ThreatMap {
    /// A map with the SAM at `target` (radius `sam_radius_km`) and no radars yet.
    pub fn new(target: Vec2, sam_radius_km: f32) -> Result<Self, ThreatMapError> {
        let mut threats = heapless::Vec::new();
        let sam = Threat {
            centre: target,
            radius_km: sam_radius_km,
            kind: ThreatKind::Sam,
        };
        check(&sam)?;
        // Capacity is at least one: cannot fail.
        let _ = threats.push(sam);
        Ok(Self { threats })
    }

    /// Adds a radar; fails (without changing the map) when full or invalid.
    pub fn push_radar(&mut self, centre: Vec2, radius_km: f32) -> Result<(), ThreatMapError> {
        let radar = Threat {
            centre,
            radius_km,
            kind: ThreatKind::Radar,
        };
        check(&radar)?;
        self.threats
            .push(radar)
            .map_err(|_| ThreatMapError::TooManyRadars)
    }

    /// All threats, the SAM first.
    pub fn all(&self) -> &[Threat] {
        &self.threats
    }

    /// The SAM site.
    pub fn sam(&self) -> &Threat {
        &self.threats[0]
    }

    /// The radars.
    pub fn radars(&self) -> &[Threat] {
        &self.threats[1..]
    }

    /// Which threats a jammer at `jammer` suppresses.
    pub fn suppression(&self, jammer: Vec2) -> Suppression {
        let mut bits = 0u16;
        for (i, t) in self.threats.iter().enumerate() {
            if t.suppressed_by(jammer) {
                bits |= 1 << i;
            }
        }
        Suppression(bits)
    }

    /// Whether `p` is strictly inside the effective radius of any threat.
    pub fn exposes(&self, p: Vec2, s: Suppression) -> bool {
        self.threats
            .iter()
            .enumerate()
            .any(|(i, t)| t.covers(p, s.is(i)))
    }
}

fn check(t: &Threat) -> Result<(), ThreatMapError> {
    let ok = t.centre.x.is_finite()
        && t.centre.y.is_finite()
        && t.radius_km.is_finite()
        && t.radius_km > 0.0;
    if ok {
        Ok(())
    } else {
        Err(ThreatMapError::Invalid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(rules: &[ThreatRules]) -> ThreatScene {
        let mut map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        map.push_radar(Vec2::new(50.0, 50.0), 15.0).unwrap();
        map.push_radar(Vec2::new(30.0, 60.0), 15.0).unwrap();
        ThreatScene::new(map, rules).unwrap()
    }

    #[test]
    fn activation_by_time_and_by_latched_proximity() {
        let late = ThreatRules {
            briefed: false,
            activation: Activation::From { t_s: 100.0 },
            ..ThreatRules::STATIC
        };
        let near = ThreatRules {
            activation: Activation::Within { km: 30.0 },
            ..late
        };
        let s = scene(&[ThreatRules::STATIC, late, near]);
        assert!(s.changes());
        assert_eq!(s.truth(99.0, 0).all().len(), 1);
        assert_eq!(s.truth(100.0, 0).all().len(), 2);
        // A UAV 30 km from (30, 60) latches it, inclusive; moving away keeps it on.
        let l = s.latch(0, 0.0, [Vec2::new(0.0, 60.0), Vec2::new(5.0, 5.0)]);
        assert_eq!(l, 0b100);
        assert_eq!(
            s.latch(0, 0.0, [Vec2::new(-0.01, 60.0), Vec2::new(5.0, 5.0)]),
            0
        );
        let t = s.truth(0.0, l);
        assert_eq!(t.all().len(), 2);
        assert_eq!(t.radars()[0].centre, Vec2::new(30.0, 60.0));
        assert_eq!(s.truth(200.0, l).all().len(), 3);
        assert!(!ThreatScene::fixed(s.start().clone()).changes());
    }

    #[test]
    fn a_path_relocation_drives_at_its_speed_and_a_jump_happens_at_its_time() {
        let drive = ThreatRules {
            relocation: Relocation::Path {
                to: Vec2::new(80.0, 90.0),
                speed_mps: 20.0,
                start_s: 100.0,
            },
            ..ThreatRules::STATIC
        };
        let jump = ThreatRules {
            relocation: Relocation::Jump {
                to: Vec2::new(40.0, 40.0),
                at_s: 50.0,
            },
            ..ThreatRules::STATIC
        };
        let s = scene(&[drive, jump]);
        // 10 km at 20 m/s: 500 s; half way at 350 s.
        assert_eq!(s.centre_at(0, 100.0), Vec2::new(80.0, 80.0));
        assert!((s.centre_at(0, 350.0).y - 85.0).abs() < 1e-4);
        assert_eq!(s.centre_at(0, 600.0), Vec2::new(80.0, 90.0));
        assert_eq!(s.centre_at(1, 49.9), Vec2::new(50.0, 50.0));
        assert_eq!(s.centre_at(1, 50.0), Vec2::new(40.0, 40.0));
        assert_eq!(s.truth(350.0, 0).sam().centre, s.centre_at(0, 350.0));
    }

    #[test]
    fn rules_out_of_range_are_refused_with_what_is_wrong() {
        let mut map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        map.push_radar(Vec2::new(50.0, 50.0), 15.0).unwrap();
        let fast = ThreatRules {
            relocation: Relocation::Path {
                to: Vec2::new(0.0, 0.0),
                speed_mps: 30.5,
                start_s: 0.0,
            },
            ..ThreatRules::STATIC
        };
        let hidden_sam = ThreatRules {
            briefed: false,
            ..ThreatRules::STATIC
        };
        let late_sam = ThreatRules {
            activation: Activation::From { t_s: 5.0 },
            ..ThreatRules::STATIC
        };
        let bad_time = ThreatRules {
            activation: Activation::From { t_s: -1.0 },
            ..ThreatRules::STATIC
        };
        let e = |r: &[ThreatRules]| ThreatScene::new(map.clone(), r).unwrap_err();
        assert_eq!(e(&[ThreatRules::STATIC, fast]), RulesError::Speed);
        assert_eq!(e(&[hidden_sam]), RulesError::SamAlwaysOn);
        assert_eq!(e(&[late_sam]), RulesError::SamAlwaysOn);
        assert_eq!(e(&[ThreatRules::STATIC, bad_time]), RulesError::Time);
        // 30 m/s exactly is allowed.
        let ok = ThreatRules {
            relocation: Relocation::Path {
                to: Vec2::new(0.0, 0.0),
                speed_mps: 30.0,
                start_s: 0.0,
            },
            ..ThreatRules::STATIC
        };
        assert!(ThreatScene::new(map.clone(), &[ok, ok]).is_ok());
    }

    #[test]
    fn paper_sam_shrinks_from_20_to_10_km_when_jammed() {
        let map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        let sam = map.sam();
        // Jammer exactly 25 km away (a 15-20-25 triangle): within range, inclusive.
        let s = map.suppression(Vec2::new(65.0, 60.0));
        assert!(s.is(0));
        assert_eq!(sam.effective_radius(s.is(0)), 10.0);
        // 25.01 km away: not suppressed.
        let s = map.suppression(Vec2::new(80.0, 80.0 - 25.01));
        assert!(!s.is(0));
        assert_eq!(sam.effective_radius(s.is(0)), 20.0);
    }

    #[test]
    fn exposure_is_strict_inside_effective_radius() {
        let mut map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        map.push_radar(Vec2::new(35.0, 40.0), 15.0).unwrap();
        let far = Suppression(0);
        let jammed = map.suppression(Vec2::new(35.0, 40.0));
        // 14.9 km from the radar: exposed unjammed, safe jammed (7.5 km).
        assert!(map.exposes(Vec2::new(35.0 + 14.9, 40.0), far));
        assert!(!map.exposes(Vec2::new(35.0 + 14.9, 40.0), jammed));
        // Exactly on the nominal boundary is not inside.
        assert!(!map.exposes(Vec2::new(35.0 + 15.0, 40.0), far));
        assert!(map.exposes(Vec2::new(35.0 + 7.4, 40.0), jammed));
    }

    #[test]
    fn capacity_overflow_is_an_error_not_a_panic() {
        let mut map = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
        for i in 0..MAX_RADARS {
            map.push_radar(Vec2::new(i as f32, 0.0), 1.0).unwrap();
        }
        assert_eq!(
            map.push_radar(Vec2::new(0.0, 0.0), 1.0),
            Err(ThreatMapError::TooManyRadars)
        );
        assert_eq!(map.radars().len(), MAX_RADARS);
        assert_eq!(
            map.push_radar(Vec2::new(f32::NAN, 0.0), 1.0),
            Err(ThreatMapError::Invalid)
        );
        assert_eq!(
            map.push_radar(Vec2::new(0.0, 0.0), -1.0),
            Err(ThreatMapError::Invalid)
        );
    }
}
