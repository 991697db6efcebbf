//! Ground threats (early-warning radars and the SAM site) and their suppression by the jammer.
//!
//! A threat has a centre and a nominal radius. While the jammer is within
//! [`JAM_RANGE_KM`] of the centre the threat is *suppressed* and its effective radius is
//! [`SUPPRESSED_FACTOR`] times the nominal one (docs/spec.md section 3).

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
