//! [`Observation`], the encoded vector, and named reads of its features through the
//! layout table ([`super::layout`]), so that no reader indexes it by hand. It does not
//! encode (that is [`super::encoder`]).

use super::layout::{
    Group, Slot, JAMMER, OBS_DIM, RANGE_CAP_KM, RECON, UAV_HEADING, UAV_RANGES, UAV_TARGET_BEARING,
    UAV_TARGET_DISTANCE,
};

/// An encoded observation (layout [`super::LAYOUT`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation(pub [f32; OBS_DIM]);

impl Default for Observation {
    fn default() -> Self {
        Observation([0.0; OBS_DIM])
    }
}

/// Which UAV a per-UAV feature belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The reconnaissance UAV.
    Recon,
    /// The escort jammer.
    Jammer,
}

impl Role {
    /// Its group of the layout.
    pub const fn group(self) -> &'static Group {
        match self {
            Role::Recon => &RECON,
            Role::Jammer => &JAMMER,
        }
    }
}

impl Observation {
    /// The values at `slot` (a slot of [`super::LAYOUT`]).
    pub fn get(&self, slot: Slot) -> &[f32] {
        &self.0[slot.start..slot.end()]
    }

    fn pair(&self, slot: Slot) -> (f32, f32) {
        let v = self.get(slot);
        (v[0], v[1])
    }

    /// A UAV's range readings, normalised (0 inside a threat).
    pub fn ranges(&self, who: Role) -> &[f32] {
        self.get(who.group().slot(0, &UAV_RANGES))
    }

    /// A UAV's heading, (sin, cos).
    pub fn heading(&self, who: Role) -> (f32, f32) {
        self.pair(who.group().slot(0, &UAV_HEADING))
    }

    /// A UAV's bearing to the target relative to its heading, (sin, cos).
    pub fn target_bearing(&self, who: Role) -> (f32, f32) {
        self.pair(who.group().slot(0, &UAV_TARGET_BEARING))
    }

    /// A UAV's distance to the target, normalised (`/ TARGET_DIST_SCALE_KM`).
    pub fn target_distance(&self, who: Role) -> f32 {
        self.get(who.group().slot(0, &UAV_TARGET_DISTANCE))[0]
    }

    /// The recon's smallest range reading, km (0 when inside a threat).
    pub fn recon_min_range_km(&self) -> f32 {
        self.ranges(Role::Recon)
            .iter()
            .fold(1.0f32, |m, &r| m.min(r))
            * RANGE_CAP_KM
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accessors_read_the_documented_indices() {
        // Version 1's indices as docs/spec.md tabulates them: recon 0..20, jammer 20..40.
        let mut v = [0.0f32; OBS_DIM];
        for (i, x) in v.iter_mut().enumerate() {
            *x = i as f32;
        }
        let o = Observation(v);
        assert_eq!(o.ranges(Role::Recon), &v[0..12]);
        assert_eq!(o.ranges(Role::Jammer), &v[20..32]);
        assert_eq!(o.heading(Role::Recon), (12.0, 13.0));
        assert_eq!(o.target_bearing(Role::Recon), (14.0, 15.0));
        assert_eq!(o.target_bearing(Role::Jammer), (34.0, 35.0));
        assert_eq!(o.target_distance(Role::Recon), 16.0);
        assert_eq!(o.target_distance(Role::Jammer), 36.0);
        assert_eq!(o.recon_min_range_km(), 0.0);
    }
}
