//! The observation layout: where each feature lies, its range and its unit, per encoder
//! version, as one `const` table.
//!
//! The table is a list of [`Group`]s (the recon, the jammer, the shared features, the
//! threat entity slots, their passages), each a list of named [`Feature`]s repeated
//! [`Group::count`] times. Each group records the encoder version that introduced it, and
//! the groups are in version order, so each version's [`Layout`] is a prefix of the next
//! one's ([`LAYOUTS`]): a blob trained against an older version reads the prefix of the
//! current vector that is its version's ([`input_dim`]).
//!
//! Everything that depends on where a feature is follows this table: the encoder writes
//! through its [`Slot`]s, [`bounds`] are its ranges, the accessors of
//! [`super::Observation`] read through it, the Python binding exposes it, and the layout
//! tables of `docs/spec.md` and `docs/model-format.md` are rendered from it (a runtime
//! test fails when they disagree). It does not compute any feature: that is
//! [`super::encoder`].

use crate::mission::{DWELL_STEPS, MAP_KM, MAX_STEPS, TRACK_STEPS};
use crate::threat::{JAM_RANGE_KM, MAX_THREATS};

/// Version of the feature layout; bump on any change to it (a new version appends groups).
pub const ENCODER_VERSION: u16 = 4;

/// Range readings per UAV, `psi + k * 30 deg` for k = 0..11.
pub const RAYS: usize = 12;
/// Range readings are capped at this distance, km (and divided by it).
pub const RANGE_CAP_KM: f32 = 30.0;
/// Distance to target is divided by this (the map diagonal), km.
pub const TARGET_DIST_SCALE_KM: f32 = MAP_KM * core::f32::consts::SQRT_2;
/// Speeds are divided by this, m/s.
pub const SPEED_SCALE_MPS: f32 = 200.0;
/// Separation is divided by this, km, and capped at 1.
pub const SEPARATION_SCALE_KM: f32 = 30.0;
/// Threat entity slots (every threat of the largest map).
pub const ENTITY_SLOTS: usize = MAX_THREATS;
/// Entity centres are divided by this, km, and clamped to [-1, 1].
pub const ENTITY_POS_SCALE_KM: f32 = 60.0;
/// The jammer's distance to an entity is divided by this, km (twice the jamming range).
pub const ENTITY_JAM_SCALE_KM: f32 = 2.0 * JAM_RANGE_KM;
/// Passage clearances are divided by this, km, and clamped to [0, 1].
pub const PASSAGE_SCALE_KM: f32 = 10.0;

/// What one unit of a feature's [`Feature::scale`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    /// Kilometres.
    Km,
    /// Metres per second.
    MetresPerSecond,
    /// Decisions (steps).
    Steps,
    /// A pure number: a sine, a cosine, a component of a unit vector.
    Number,
    /// 0 or 1.
    Flag,
}

impl Unit {
    /// The unit's symbol (`""` for a pure number).
    pub const fn symbol(self) -> &'static str {
        match self {
            Unit::Km => "km",
            Unit::MetresPerSecond => "m/s",
            Unit::Steps => "steps",
            Unit::Number => "",
            Unit::Flag => "flag",
        }
    }
}

/// One named feature: `width` consecutive values of one meaning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feature {
    /// Name, unique within its group (`snake_case`).
    pub name: &'static str,
    /// First index within one repetition of its group.
    pub offset: usize,
    /// Number of values.
    pub width: usize,
    /// Lower and upper bound of every value (inclusive).
    pub range: (f32, f32),
    /// The physical quantity is divided by this (1 for flags and pure numbers).
    pub scale: f32,
    /// The unit of `scale`.
    pub unit: Unit,
    /// What the values are, one line.
    pub meaning: &'static str,
}

impl Feature {
    /// One past its last index within its group's repetition.
    pub const fn end(&self) -> usize {
        self.offset + self.width
    }

    /// `x / scale`, clamped into the range: the normalisation of every feature that is a
    /// scaled physical quantity.
    #[inline]
    pub fn normalised(&self, x: f32) -> f32 {
        (x / self.scale).clamp(self.range.0, self.range.1)
    }
}

/// A run of features repeated `count` times back to back (once for a UAV, once per threat
/// entity slot for the entities).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Group {
    /// Name (`recon`, `entity`, ...).
    pub name: &'static str,
    /// Index of its first feature in the observation.
    pub offset: usize,
    /// Repetitions.
    pub count: usize,
    /// The features of one repetition, contiguous from offset 0.
    pub features: &'static [Feature],
    /// The encoder version that introduced it.
    pub since: u16,
    /// What it describes, one line.
    pub meaning: &'static str,
}

impl Group {
    /// Width of one repetition.
    pub const fn stride(&self) -> usize {
        self.features[self.features.len() - 1].end()
    }

    /// One past its last index in the observation.
    pub const fn end(&self) -> usize {
        self.offset + self.count * self.stride()
    }

    /// Where feature `f` (one of this group's) of repetition `k` lies in the observation.
    pub const fn slot(&self, k: usize, f: &Feature) -> Slot {
        Slot {
            start: self.offset + k * self.stride() + f.offset,
            width: f.width,
        }
    }

    /// Repetition `k` of the group in the observation vector `v`.
    pub fn block<'a>(&self, v: &'a [f32], k: usize) -> &'a [f32] {
        let start = self.offset + k * self.stride();
        &v[start..start + self.stride()]
    }

    /// Repetition `k` of the group in `v`, to write.
    pub fn block_mut<'a>(&self, v: &'a mut [f32], k: usize) -> &'a mut [f32] {
        let start = self.offset + k * self.stride();
        &mut v[start..start + self.stride()]
    }
}

/// Where one feature of one group repetition lies: `start..start + width`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slot {
    /// First index in the observation.
    pub start: usize,
    /// Number of values.
    pub width: usize,
}

impl Slot {
    /// One past its last index.
    pub const fn end(&self) -> usize {
        self.start + self.width
    }
}

const UNIT: (f32, f32) = (0.0, 1.0);
const SIGNED: (f32, f32) = (-1.0, 1.0);

/// Range readings to the nearest effective threat boundary or map edge.
pub const UAV_RANGES: Feature = Feature {
    name: "ranges",
    offset: 0,
    width: RAYS,
    range: UNIT,
    scale: RANGE_CAP_KM,
    unit: Unit::Km,
    meaning: "range readings at psi + k * 30 deg, k = 0..11, to the nearest effective threat \
              boundary or map edge, capped at the scale; all 0 inside a threat",
};
/// Heading, (sin, cos).
pub const UAV_HEADING: Feature = Feature {
    name: "heading",
    offset: UAV_RANGES.end(),
    width: 2,
    range: SIGNED,
    scale: 1.0,
    unit: Unit::Number,
    meaning: "heading, (sin, cos)",
};
/// Bearing to the target relative to the heading, (sin, cos).
pub const UAV_TARGET_BEARING: Feature = Feature {
    name: "target_bearing",
    offset: UAV_HEADING.end(),
    width: 2,
    range: SIGNED,
    scale: 1.0,
    unit: Unit::Number,
    meaning: "bearing to the target relative to the heading, (sin, cos)",
};
/// Distance to the target.
pub const UAV_TARGET_DISTANCE: Feature = Feature {
    name: "target_distance",
    offset: UAV_TARGET_BEARING.end(),
    width: 1,
    range: UNIT,
    scale: TARGET_DIST_SCALE_KM,
    unit: Unit::Km,
    meaning: "distance to the target (the scale is the map diagonal)",
};
/// Position on the map, (x, y).
pub const UAV_POSITION: Feature = Feature {
    name: "position",
    offset: UAV_TARGET_DISTANCE.end(),
    width: 2,
    range: UNIT,
    scale: MAP_KM,
    unit: Unit::Km,
    meaning: "position (x, y), clamped into the map",
};
/// Speed.
pub const UAV_SPEED: Feature = Feature {
    name: "speed",
    offset: UAV_POSITION.end(),
    width: 1,
    range: UNIT,
    scale: SPEED_SCALE_MPS,
    unit: Unit::MetresPerSecond,
    meaning: "speed",
};
/// The features of one UAV, the same for the recon and the jammer.
pub const UAV_FEATURES: &[Feature] = &[
    UAV_RANGES,
    UAV_HEADING,
    UAV_TARGET_BEARING,
    UAV_TARGET_DISTANCE,
    UAV_POSITION,
    UAV_SPEED,
];

/// Recon-jammer separation.
pub const SEPARATION: Feature = Feature {
    name: "separation",
    offset: 0,
    width: 1,
    range: UNIT,
    scale: SEPARATION_SCALE_KM,
    unit: Unit::Km,
    meaning: "recon-jammer separation, capped",
};
/// Bearing to the jammer relative to the recon's heading, (sin, cos).
pub const JAMMER_BEARING: Feature = Feature {
    name: "jammer_bearing",
    offset: SEPARATION.end(),
    width: 2,
    range: SIGNED,
    scale: 1.0,
    unit: Unit::Number,
    meaning: "bearing to the jammer relative to the recon's heading, (sin, cos)",
};
/// Bearing to the recon relative to the jammer's heading, (sin, cos).
pub const RECON_BEARING: Feature = Feature {
    name: "recon_bearing",
    offset: JAMMER_BEARING.end(),
    width: 2,
    range: SIGNED,
    scale: 1.0,
    unit: Unit::Number,
    meaning: "bearing to the recon relative to the jammer's heading, (sin, cos)",
};
/// Whether the SAM site is suppressed.
pub const SAM_SUPPRESSED: Feature = Feature {
    name: "sam_suppressed",
    offset: RECON_BEARING.end(),
    width: 1,
    range: UNIT,
    scale: 1.0,
    unit: Unit::Flag,
    meaning: "the SAM site is suppressed",
};
/// Dwell progress.
pub const DWELL: Feature = Feature {
    name: "dwell",
    offset: SAM_SUPPRESSED.end(),
    width: 1,
    range: UNIT,
    scale: DWELL_STEPS as f32,
    unit: Unit::Steps,
    meaning: "dwell progress, steps dwelled",
};
/// Time remaining.
pub const TIME_REMAINING: Feature = Feature {
    name: "time_remaining",
    offset: DWELL.end(),
    width: 1,
    range: UNIT,
    scale: MAX_STEPS as f32,
    unit: Unit::Steps,
    meaning: "time remaining, 1 - steps done / the scale",
};
/// The recon's track progress.
pub const RECON_TRACK: Feature = Feature {
    name: "recon_track",
    offset: TIME_REMAINING.end(),
    width: 1,
    range: UNIT,
    scale: TRACK_STEPS as f32,
    unit: Unit::Steps,
    meaning: "recon track progress, consecutive exposed steps",
};
/// The jammer's track progress.
pub const JAMMER_TRACK: Feature = Feature {
    name: "jammer_track",
    offset: RECON_TRACK.end(),
    width: 1,
    range: UNIT,
    scale: TRACK_STEPS as f32,
    unit: Unit::Steps,
    meaning: "jammer track progress, consecutive steps inside the SAM",
};
/// The features both UAVs share.
pub const SHARED_FEATURES: &[Feature] = &[
    SEPARATION,
    JAMMER_BEARING,
    RECON_BEARING,
    SAM_SUPPRESSED,
    DWELL,
    TIME_REMAINING,
    RECON_TRACK,
    JAMMER_TRACK,
];

/// 1 for a threat, 0 for an empty slot.
pub const ENTITY_PRESENT: Feature = Feature {
    name: "present",
    offset: 0,
    width: 1,
    range: UNIT,
    scale: 1.0,
    unit: Unit::Flag,
    meaning: "1 for a threat, 0 for an empty slot",
};
/// Whether the threat is the SAM site.
pub const ENTITY_IS_SAM: Feature = Feature {
    name: "is_sam",
    offset: ENTITY_PRESENT.end(),
    width: 1,
    range: UNIT,
    scale: 1.0,
    unit: Unit::Flag,
    meaning: "the threat is the SAM site",
};
/// The threat's centre relative to the recon in its heading frame, (ahead, left).
pub const ENTITY_CENTRE: Feature = Feature {
    name: "centre",
    offset: ENTITY_IS_SAM.end(),
    width: 2,
    range: SIGNED,
    scale: ENTITY_POS_SCALE_KM,
    unit: Unit::Km,
    meaning: "centre relative to the recon in its heading frame, (ahead, left), clamped",
};
/// The recon's distance to the threat's effective boundary.
pub const ENTITY_BOUNDARY: Feature = Feature {
    name: "boundary_distance",
    offset: ENTITY_CENTRE.end(),
    width: 1,
    range: UNIT,
    scale: RANGE_CAP_KM,
    unit: Unit::Km,
    meaning: "recon distance to the effective boundary, clamped (0 inside)",
};
/// The threat's effective radius.
pub const ENTITY_RADIUS: Feature = Feature {
    name: "radius",
    offset: ENTITY_BOUNDARY.end(),
    width: 1,
    range: UNIT,
    scale: RANGE_CAP_KM,
    unit: Unit::Km,
    meaning: "effective radius, clamped",
};
/// Whether the threat is suppressed.
pub const ENTITY_SUPPRESSED: Feature = Feature {
    name: "suppressed",
    offset: ENTITY_RADIUS.end(),
    width: 1,
    range: UNIT,
    scale: 1.0,
    unit: Unit::Flag,
    meaning: "the threat is suppressed",
};
/// The jammer's distance to the threat's centre.
pub const ENTITY_JAMMER_DISTANCE: Feature = Feature {
    name: "jammer_distance",
    offset: ENTITY_SUPPRESSED.end(),
    width: 1,
    range: UNIT,
    scale: ENTITY_JAM_SCALE_KM,
    unit: Unit::Km,
    meaning: "jammer distance to the centre (0.5 at the jamming range), clamped",
};
/// The features of one threat entity slot.
pub const ENTITY_FEATURES: &[Feature] = &[
    ENTITY_PRESENT,
    ENTITY_IS_SAM,
    ENTITY_CENTRE,
    ENTITY_BOUNDARY,
    ENTITY_RADIUS,
    ENTITY_SUPPRESSED,
    ENTITY_JAMMER_DISTANCE,
];

/// The threat's narrowest clearance to another, both discs at their suppressed radius.
pub const PASSAGE_CLEARANCE: Feature = Feature {
    name: "clearance",
    offset: 0,
    width: 1,
    range: UNIT,
    scale: PASSAGE_SCALE_KM,
    unit: Unit::Km,
    meaning: "narrowest clearance to another threat, centre distance minus both suppressed \
              radii, clamped (0: the discs touch or overlap; 1 when the threat is alone)",
};
/// Unit vector toward the neighbour of the narrowest clearance, (ahead, left).
pub const PASSAGE_TOWARD: Feature = Feature {
    name: "toward",
    offset: PASSAGE_CLEARANCE.end(),
    width: 2,
    range: SIGNED,
    scale: 1.0,
    unit: Unit::Number,
    meaning: "unit vector from the threat's centre toward that neighbour's, in the recon's \
              heading frame (ahead, left); (0, 0) when alone",
};
/// The threat's second narrowest clearance.
pub const PASSAGE_SECOND: Feature = Feature {
    name: "second_clearance",
    offset: PASSAGE_TOWARD.end(),
    width: 1,
    range: UNIT,
    scale: PASSAGE_SCALE_KM,
    unit: Unit::Km,
    meaning: "second narrowest clearance, the same rule",
};
/// The passage features of one threat entity slot.
pub const PASSAGE_FEATURES: &[Feature] = &[PASSAGE_CLEARANCE, PASSAGE_TOWARD, PASSAGE_SECOND];

/// The recon's features.
pub const RECON: Group = Group {
    name: "recon",
    offset: 0,
    count: 1,
    features: UAV_FEATURES,
    since: 1,
    meaning: "the reconnaissance UAV",
};
/// The jammer's features (the same as the recon's).
pub const JAMMER: Group = Group {
    name: "jammer",
    offset: RECON.end(),
    count: 1,
    features: UAV_FEATURES,
    since: 1,
    meaning: "the escort jammer, the same features",
};
/// The shared features.
pub const SHARED: Group = Group {
    name: "shared",
    offset: JAMMER.end(),
    count: 1,
    features: SHARED_FEATURES,
    since: 1,
    meaning: "the pair and the mission clock",
};
/// The threats as entities, one slot per threat, nearest effective boundary first.
pub const ENTITIES: Group = Group {
    name: "entity",
    offset: SHARED.end(),
    count: ENTITY_SLOTS,
    features: ENTITY_FEATURES,
    since: 2,
    meaning: "every threat, sorted by the recon's distance to its effective boundary \
              (nearest first, ties by map index); empty slots all 0",
};
/// The passages between threats, one slot per entity slot (same order).
pub const PASSAGES: Group = Group {
    name: "passage",
    offset: ENTITIES.end(),
    count: ENTITY_SLOTS,
    features: PASSAGE_FEATURES,
    since: 3,
    meaning: "for the threat in the same entity slot, its two narrowest clearances to another \
              threat and where the narrowest is; empty slots all 0",
};

/// The bank angle of a UAV (version 4), as its sine.
pub const FLIGHT_BANK: Feature = Feature {
    name: "bank",
    offset: 0,
    width: 1,
    range: SIGNED,
    scale: 1.0,
    unit: Unit::Number,
    meaning: "sine of the bank angle, positive turning left (0 wings level; under `paper` the \
              bank of the coordinated turn that the last heading change implies)",
};
/// The flight features of one UAV (version 4).
pub const FLIGHT_FEATURES: &[Feature] = &[FLIGHT_BANK];
/// The UAVs' flight state, the recon then the jammer (version 4).
pub const FLIGHT: Group = Group {
    name: "flight",
    offset: PASSAGES.end(),
    count: 2,
    features: FLIGHT_FEATURES,
    since: 4,
    meaning: "the recon's then the jammer's bank: under an envelope a turn starts from the \
              bank the UAV already has, and how tight it can turn is read from it with its speed",
};

/// Every group, in version order: the table each [`Layout`] is a prefix of.
pub const GROUPS: &[Group] = &[RECON, JAMMER, SHARED, ENTITIES, PASSAGES, FLIGHT];

/// The layout of one encoder version: a prefix of [`GROUPS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// The encoder version.
    pub version: u16,
    /// Its groups, the first of [`GROUPS`].
    pub groups: &'static [Group],
}

impl Layout {
    const fn of(version: u16) -> Layout {
        let mut n = 0;
        while n < GROUPS.len() && GROUPS[n].since <= version {
            n += 1;
        }
        Layout {
            version,
            groups: GROUPS.split_at(n).0,
        }
    }

    /// Number of features: the input width of a policy trained against this version.
    pub const fn width(&self) -> usize {
        match self.groups.last() {
            Some(g) => g.end(),
            None => 0,
        }
    }

    /// Every feature of every group repetition, in index order.
    pub fn slots(&self) -> Slots {
        Slots {
            groups: self.groups,
            group: 0,
            k: 0,
            feature: 0,
        }
    }
}

/// The layout of every encoder version this build reads, oldest first.
pub const LAYOUTS: &[Layout] = &[Layout::of(1), Layout::of(2), Layout::of(3), Layout::of(4)];
const _: () = assert!(LAYOUTS.len() == ENCODER_VERSION as usize);

/// The layout [`super::encode`] writes (version [`ENCODER_VERSION`]).
pub const LAYOUT: Layout = LAYOUTS[LAYOUTS.len() - 1];

/// The layout of encoder `version`; `None` for a version this build does not read.
pub const fn layout(version: u16) -> Option<&'static Layout> {
    if version == 0 || version > ENCODER_VERSION {
        return None;
    }
    Some(&LAYOUTS[version as usize - 1])
}

/// The input width of a policy trained against observation encoder `version`: the
/// length of the prefix of [`super::encode`]'s vector it reads; `None` for an unknown
/// version.
pub const fn input_dim(version: u16) -> Option<usize> {
    match layout(version) {
        Some(l) => Some(l.width()),
        None => None,
    }
}

/// Number of features (version [`ENCODER_VERSION`]).
pub const OBS_DIM: usize = LAYOUT.width();
/// Number of features of version 1, the prefix of the later versions.
pub const V1_DIM: usize = LAYOUTS[0].width();
/// Number of features of version 2, the prefix of version 3.
pub const V2_DIM: usize = LAYOUTS[1].width();
/// Number of features of version 3, the prefix of version 4.
pub const V3_DIM: usize = LAYOUTS[2].width();
/// Features per UAV group.
pub const UAV_BLOCK: usize = RECON.stride();
/// Features per threat entity.
pub const ENTITY_DIM: usize = ENTITIES.stride();
/// Passage features per threat entity (version 3).
pub const PASSAGE_DIM: usize = PASSAGES.stride();

/// One feature of one group repetition, as [`Layout::slots`] lists them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placed {
    /// Its group.
    pub group: &'static Group,
    /// The repetition (0 for a group that is not repeated).
    pub k: usize,
    /// The feature.
    pub feature: &'static Feature,
    /// Where it lies.
    pub slot: Slot,
}

/// The iterator of [`Layout::slots`].
#[derive(Clone, Debug)]
pub struct Slots {
    groups: &'static [Group],
    group: usize,
    k: usize,
    feature: usize,
}

impl Iterator for Slots {
    type Item = Placed;

    fn next(&mut self) -> Option<Placed> {
        let g = self.groups.get(self.group)?;
        let f = &g.features[self.feature];
        let placed = Placed {
            group: g,
            k: self.k,
            feature: f,
            slot: g.slot(self.k, f),
        };
        self.feature += 1;
        if self.feature == g.features.len() {
            self.feature = 0;
            self.k += 1;
            if self.k == g.count {
                self.k = 0;
                self.group += 1;
            }
        }
        Some(placed)
    }
}

/// Lower and upper bound of every feature (for documentation, tests and the model blob):
/// the ranges of [`LAYOUT`].
pub fn bounds() -> [(f32, f32); OBS_DIM] {
    let mut b = [(0.0, 0.0); OBS_DIM];
    for p in LAYOUT.slots() {
        b[p.slot.start..p.slot.end()].fill(p.feature.range);
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_version_covers_its_width_once_in_index_order() {
        for l in LAYOUTS {
            let mut next = 0;
            for p in l.slots() {
                assert_eq!(
                    p.slot.start, next,
                    "{}[{}].{}",
                    p.group.name, p.k, p.feature.name
                );
                assert!(p.slot.width > 0);
                next = p.slot.end();
            }
            assert_eq!(next, l.width(), "version {}", l.version);
            assert_eq!(input_dim(l.version), Some(next));
        }
        assert_eq!(
            LAYOUT.slots().count(),
            GROUPS
                .iter()
                .map(|g| g.count * g.features.len())
                .sum::<usize>()
        );
    }

    #[test]
    fn features_are_contiguous_and_named_once_per_group() {
        for g in GROUPS {
            let mut next = 0;
            for (i, f) in g.features.iter().enumerate() {
                assert_eq!(f.offset, next, "{}.{}", g.name, f.name);
                next = f.end();
                assert!(g.features[..i].iter().all(|o| o.name != f.name));
                assert!(
                    f.range.0 < f.range.1 && f.scale > 0.0,
                    "{}.{}",
                    g.name,
                    f.name
                );
                assert!(f.unit != Unit::Flag || (f.range == UNIT && f.scale == 1.0));
            }
            assert_eq!(g.stride(), next);
            assert!(GROUPS.iter().filter(|o| o.name == g.name).count() == 1);
        }
    }

    #[test]
    fn versions_are_prefixes_in_version_order() {
        for (i, l) in LAYOUTS.iter().enumerate() {
            assert_eq!(l.version as usize, i + 1);
            assert_eq!(layout(l.version), Some(l));
            assert!(l.groups.iter().all(|g| g.since <= l.version));
            if let Some(next) = LAYOUTS.get(i + 1) {
                assert_eq!(&next.groups[..l.groups.len()], l.groups);
                assert!(next.width() > l.width());
            }
        }
        // Each version introduces a group; the last is the current one.
        assert!(GROUPS.windows(2).all(|w| w[0].since <= w[1].since));
        assert_eq!(GROUPS[GROUPS.len() - 1].since, ENCODER_VERSION);
        assert_eq!((layout(0), layout(ENCODER_VERSION + 1)), (None, None));
    }

    #[test]
    fn named_widths_follow_the_table() {
        assert_eq!((V1_DIM, V2_DIM, V3_DIM, OBS_DIM), (50, 122, 158, 160));
        assert_eq!(FLIGHT.offset, V3_DIM);
        assert_eq!((UAV_BLOCK, ENTITY_DIM, PASSAGE_DIM), (20, 8, 4));
        assert_eq!(SHARED.offset, 2 * UAV_BLOCK);
        assert_eq!(ENTITIES.offset, V1_DIM);
        assert_eq!(PASSAGES.offset, V2_DIM);
        assert_eq!(
            ENTITIES.slot(2, &ENTITY_RADIUS),
            Slot {
                start: V1_DIM + 2 * ENTITY_DIM + 5,
                width: 1
            }
        );
    }

    #[test]
    fn bounds_are_the_ranges_of_the_table() {
        let b = bounds();
        // The sin/cos pairs of both UAVs, the two bearings of the shared group, the entity
        // centres and the passage directions are signed; everything else is in [0, 1].
        let signed = |i: usize| {
            let uav = i < SHARED.offset && (12..16).contains(&(i % UAV_BLOCK));
            let shared = (SHARED.offset + 1..SHARED.offset + 5).contains(&i);
            let entity = (V1_DIM..V2_DIM).contains(&i) && (2..4).contains(&((i - V1_DIM) % 8));
            let passage = (V2_DIM..V3_DIM).contains(&i) && (1..3).contains(&((i - V2_DIM) % 4));
            let bank = i >= V3_DIM;
            uav || shared || entity || passage || bank
        };
        for (i, &r) in b.iter().enumerate() {
            assert_eq!(r, if signed(i) { SIGNED } else { UNIT }, "feature {i}");
        }
    }
}
