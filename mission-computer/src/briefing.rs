//! The briefing: what the mission computer is told before take-off (the target and the
//! threats), and its record for a link that has no MAVLink message for it (the PIL
//! bridge's clock line), written and validated here.
//!
//! What it does not do: decide or fly anything ([`crate::computer`]).

use runtime::{ThreatMap, Vec2};

/// What the mission computer is told before take-off.
#[derive(Clone, Debug, PartialEq)]
pub struct Briefing {
    /// The target (SAM site), km.
    pub target: Vec2,
    /// The SAM and the radars.
    pub threats: ThreatMap,
}

/// Why a briefing record was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BriefingError {
    /// Shorter than its header says, or than the header itself.
    Truncated,
    /// A number is not finite, a radius not positive, or too many radars.
    Invalid,
}

impl core::fmt::Display for BriefingError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BriefingError::Truncated => write!(f, "briefing record truncated"),
            BriefingError::Invalid => write!(f, "briefing holds an invalid threat or target"),
        }
    }
}

/// Bytes of a briefing record with `radars` radars.
pub const fn briefing_len(radars: usize) -> usize {
    13 + 12 * radars
}

impl Briefing {
    /// The largest briefing record.
    pub const MAX_LEN: usize = briefing_len(runtime::threat::MAX_RADARS);

    /// The briefing as a record for a link that has no MAVLink message for it (the PIL
    /// bridge's clock line): target x, y (km), SAM radius (km) as little-endian f32, the
    /// radar count (u8), then x, y, radius per radar. Returns the bytes written.
    pub fn to_bytes(&self, out: &mut [u8; Self::MAX_LEN]) -> usize {
        let put = |out: &mut [u8; Self::MAX_LEN], at: usize, v: f32| {
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
        };
        put(out, 0, self.target.x);
        put(out, 4, self.target.y);
        put(out, 8, self.threats.sam().radius_km);
        let radars = self.threats.radars();
        out[12] = radars.len() as u8;
        for (k, r) in radars.iter().enumerate() {
            let at = 13 + 12 * k;
            put(out, at, r.centre.x);
            put(out, at + 4, r.centre.y);
            put(out, at + 8, r.radius_km);
        }
        briefing_len(radars.len())
    }

    /// Reads and validates a record written by [`Briefing::to_bytes`].
    pub fn from_bytes(b: &[u8]) -> Result<Briefing, BriefingError> {
        let f = |i: usize| -> Result<f32, BriefingError> {
            let c = b.get(i..i + 4).ok_or(BriefingError::Truncated)?;
            Ok(f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        };
        let target = Vec2::new(f(0)?, f(4)?);
        if !(target.x.is_finite() && target.y.is_finite()) {
            return Err(BriefingError::Invalid);
        }
        let mut threats = ThreatMap::new(target, f(8)?).map_err(|_| BriefingError::Invalid)?;
        let radars = usize::from(*b.get(12).ok_or(BriefingError::Truncated)?);
        if b.len() < briefing_len(radars) {
            return Err(BriefingError::Truncated);
        }
        for k in 0..radars {
            let at = 13 + 12 * k;
            threats
                .push_radar(Vec2::new(f(at)?, f(at + 4)?), f(at + 8)?)
                .map_err(|_| BriefingError::Invalid)?;
        }
        Ok(Briefing { target, threats })
    }
}
