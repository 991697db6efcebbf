//! The one observation encoder: mission state in, a fixed vector of bounded features out.
//!
//! The trainer's environment and the mission computer both call [`encode`]. The layout is
//! versioned by [`ENCODER_VERSION`], which every model blob records. Each version extends
//! the one before: version 3's first [`V2_DIM`] features are version 2's and its first
//! [`V1_DIM`] version 1's, bit for bit, so a blob trained against an earlier version reads
//! the prefix of the same vector that is its version's ([`input_dim`] gives each
//! version's width); any other version is refused.
//!
//! # Layout, version 1 (features 0..50, all bounded)
//!
//! | index | feature | range |
//! | --- | --- | --- |
//! | 0..12 | recon range readings at `psi + k*30deg`, k = 0..11, to the nearest effective threat boundary or map edge, capped at 30 km, divided by 30 km; all 0 when inside a threat | [0, 1] |
//! | 12, 13 | recon heading, (sin, cos) | [-1, 1] |
//! | 14, 15 | bearing to target relative to recon heading, (sin, cos) | [-1, 1] |
//! | 16 | recon distance to target / (100 km * sqrt 2) | [0, 1] |
//! | 17, 18 | recon position (x, y) / 100 km | [0, 1] |
//! | 19 | recon speed / 200 m/s | [0, 1] |
//! | 20..40 | the same 20 features for the jammer | as above |
//! | 40 | separation / 30 km, capped | [0, 1] |
//! | 41, 42 | bearing to the jammer relative to recon heading, (sin, cos) | [-1, 1] |
//! | 43, 44 | bearing to the recon relative to jammer heading, (sin, cos) | [-1, 1] |
//! | 45 | SAM suppressed | {0, 1} |
//! | 46 | dwell progress, dwell / 90 | [0, 1] |
//! | 47 | time remaining, 1 - step / 500 | [0, 1] |
//! | 48 | recon track progress, consecutive exposed steps / 5 | [0, 1] |
//! | 49 | jammer track progress, consecutive steps inside the SAM / 5 | [0, 1] |
//!
//! # Layout, version 2 (`OBS_DIM` = 122): version 1, then the threats as entities
//!
//! Version 1's twelve readings 30 degrees apart cannot resolve a 1-2 km gap between two
//! suppressed discs until the recon is in it (issue 12). Version 2 adds every threat as
//! an entity: [`ENTITY_SLOTS`] slots of [`ENTITY_DIM`] features from index 50, the threats
//! sorted by the recon's distance to their effective boundary (nearest first, ties by
//! map index), empty slots all 0. Slot `k` starts at `50 + 8k`:
//!
//! | offset | feature | range |
//! | --- | --- | --- |
//! | 0 | present (1 for a threat, 0 for an empty slot) | {0, 1} |
//! | 1 | is the SAM site | {0, 1} |
//! | 2, 3 | centre relative to the recon in its heading frame, (ahead, left) / 60 km, clamped | [-1, 1] |
//! | 4 | recon distance to the effective boundary / 30 km, clamped (0 inside) | [0, 1] |
//! | 5 | effective radius / 30 km, clamped | [0, 1] |
//! | 6 | suppressed | {0, 1} |
//! | 7 | jammer distance to the centre / 50 km (0.5 at the jamming range), clamped | [0, 1] |
//!
//! # Layout, version 3 (`OBS_DIM` = 158): version 2, then the passages between threats
//!
//! Which corridor through a dense belt leads somewhere depends on the gaps between discs,
//! a function of pairs of entities that a small network does not compute from centres and
//! radii (issue 12: the version-2 policy flew into pockets closed by three discs). Version
//! 3 adds, for the threat in each entity slot (same order, from index 122, slot `k` at
//! `122 + 4k`), its two narrowest clearances to another threat with both discs at their
//! *suppressed* radius (what an escorted recon can fly between: the planner plans against
//! the same discs), and where the narrowest one is. `n - 1` pairs per threat, whatever
//! the layout; empty slots all 0.
//!
//! | offset | feature | range |
//! | --- | --- | --- |
//! | 0 | narrowest clearance, centre distance minus both suppressed radii, / 10 km, clamped (0: the discs touch or overlap; 1 when the threat is alone) | [0, 1] |
//! | 1, 2 | unit vector from the threat's centre toward that neighbour's, in the recon's heading frame (ahead, left); (0, 0) when alone | [-1, 1] |
//! | 3 | second narrowest clearance, the same scale | [0, 1] |
//!
//! A bearing to a point at zero distance reads (0, 1) (dead ahead). Positions outside the
//! map (only possible on a terminal step) are clamped into the range. Non-finite inputs
//! give non-finite features; the policy sanitises its input (see the model docs).

use crate::geometry::{ray_square, Vec2};
use crate::kinematics::Uav;
use crate::mission::{MissionState, DWELL_STEPS, MAP_KM, MAX_STEPS, TRACK_STEPS};
use crate::threat::{Suppression, Threat, ThreatKind, ThreatMap, MAX_THREATS};

/// Version of the feature layout above; bump on any change to it.
pub const ENCODER_VERSION: u16 = 3;
/// Number of features (version 3).
pub const OBS_DIM: usize = V2_DIM + ENTITY_SLOTS * PASSAGE_DIM;
/// Number of features of version 1, the prefix of versions 2 and 3.
pub const V1_DIM: usize = 50;
/// Number of features of version 2, the prefix of version 3.
pub const V2_DIM: usize = V1_DIM + ENTITY_SLOTS * ENTITY_DIM;
/// Passage features per threat entity (version 3).
pub const PASSAGE_DIM: usize = 4;
/// Passage clearances are divided by this, km, and clamped to [0, 1].
pub const PASSAGE_SCALE_KM: f32 = 10.0;
/// Threat entity slots (every threat of the largest map).
pub const ENTITY_SLOTS: usize = MAX_THREATS;
/// Features per threat entity.
pub const ENTITY_DIM: usize = 8;
/// Entity centres are divided by this, km, and clamped to [-1, 1].
pub const ENTITY_POS_SCALE_KM: f32 = 60.0;
/// The jammer's distance to an entity is divided by this, km (twice the jamming range).
pub const ENTITY_JAM_SCALE_KM: f32 = 2.0 * crate::threat::JAM_RANGE_KM;
/// Range readings per UAV.
pub const RAYS: usize = 12;
/// Range readings are capped at this distance, km.
pub const RANGE_CAP_KM: f32 = 30.0;
/// Features per UAV block.
pub const UAV_BLOCK: usize = 20;
/// Index of the first shared feature.
pub const SHARED: usize = 2 * UAV_BLOCK;
/// Separation is divided by this, km, and capped at 1.
pub const SEPARATION_SCALE_KM: f32 = 30.0;
/// Distance to target is divided by this (the map diagonal), km.
pub const TARGET_DIST_SCALE_KM: f32 = MAP_KM * core::f32::consts::SQRT_2;
/// Speeds are divided by this, m/s.
pub const SPEED_SCALE_MPS: f32 = 200.0;

/// The input width of a policy trained against observation encoder `version`: the
/// length of the prefix of [`encode`]'s vector it reads; `None` for an unknown version.
pub const fn input_dim(version: u16) -> Option<usize> {
    match version {
        1 => Some(V1_DIM),
        2 => Some(V2_DIM),
        3 => Some(OBS_DIM),
        _ => None,
    }
}

/// An encoded observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation(pub [f32; OBS_DIM]);

impl Default for Observation {
    fn default() -> Self {
        Observation([0.0; OBS_DIM])
    }
}

impl Observation {
    /// The recon's smallest range reading, km (0 when inside a threat).
    pub fn recon_min_range_km(&self) -> f32 {
        self.0[..RAYS].iter().fold(1.0f32, |m, &r| m.min(r)) * RANGE_CAP_KM
    }
}

/// (cos, sin) of k * 30 degrees, k = 0..11: the ray offsets from the heading.
const RAY_OFFSETS: [(f32, f32); RAYS] = {
    const C: f32 = 0.866_025_4; // cos 30
    const S: f32 = 0.5; // sin 30
    [
        (1.0, 0.0),
        (C, S),
        (S, C),
        (0.0, 1.0),
        (-S, C),
        (-C, S),
        (-1.0, 0.0),
        (-C, -S),
        (-S, -C),
        (0.0, -1.0),
        (S, -C),
        (C, -S),
    ]
};

/// The 12 range readings (km, capped, not yet normalised) of a UAV at `pos` heading along
/// the unit vector `heading`.
pub fn range_readings_km(
    threats: &ThreatMap,
    s: Suppression,
    pos: Vec2,
    heading: Vec2,
) -> [f32; RAYS] {
    // Per-threat terms computed once, reused by every ray.
    let mut rel = [(Vec2::default(), 0.0f32, 0.0f32); crate::threat::MAX_THREATS];
    let mut n = 0;
    for (i, t) in threats.all().iter().enumerate() {
        let w = t.centre - pos;
        let r = t.effective_radius(s.is(i));
        let (w2, r2) = (w.norm2(), r * r);
        if w2 < r2 {
            return [0.0; RAYS];
        }
        rel[n] = (w, w2, r2);
        n += 1;
    }
    let mut out = [0.0; RAYS];
    for (k, &(c, sn)) in RAY_OFFSETS.iter().enumerate() {
        let dir = heading.rotate_cs(c, sn);
        let mut best = ray_square(pos, dir, MAP_KM).min(RANGE_CAP_KM);
        for &(w, w2, r2) in &rel[..n] {
            let along = w.dot(dir);
            if along <= 0.0 {
                continue;
            }
            let perp2 = w2 - along * along;
            if perp2 < r2 {
                let t = along - libm::sqrtf(r2 - perp2);
                best = best.min(t.max(0.0));
            }
        }
        out[k] = best;
    }
    out
}

/// (sin, cos) of the bearing from `from` (heading along unit `heading`) to `to`, relative
/// to the heading; (0, 1) when the points coincide.
fn relative_bearing(from: Vec2, heading: Vec2, to: Vec2) -> (f32, f32) {
    let d = to - from;
    let n = d.norm();
    if n > 0.0 && n.is_finite() {
        let b = d * (1.0 / n);
        // Two unit vectors' cross and dot products can round to 1 + 1 ulp: clamped so the
        // features stay in their documented [-1, 1] (proptest found 1.0000001).
        (
            heading.cross(b).clamp(-1.0, 1.0),
            heading.dot(b).clamp(-1.0, 1.0),
        )
    } else {
        (0.0, 1.0)
    }
}

fn encode_uav(out: &mut [f32], m: &MissionState, u: &Uav) {
    let h = Vec2::from_heading(u.psi);
    let ranges = range_readings_km(&m.threats, m.suppression, u.pos, h);
    for (o, r) in out[..RAYS].iter_mut().zip(ranges) {
        *o = r / RANGE_CAP_KM;
    }
    out[12] = h.y;
    out[13] = h.x;
    let (bs, bc) = relative_bearing(u.pos, h, m.target);
    out[14] = bs;
    out[15] = bc;
    out[16] = (u.pos.dist(m.target) / TARGET_DIST_SCALE_KM).clamp(0.0, 1.0);
    out[17] = (u.pos.x / MAP_KM).clamp(0.0, 1.0);
    out[18] = (u.pos.y / MAP_KM).clamp(0.0, 1.0);
    out[19] = (u.speed_mps / SPEED_SCALE_MPS).clamp(0.0, 1.0);
}

/// Encodes a mission state (positions after the last move, suppression as recorded in it).
pub fn encode(m: &MissionState) -> Observation {
    let mut o = Observation::default();
    encode_into(m, &mut o);
    o
}

/// [`encode`] into `out` (every feature written), for a caller that keeps the observation
/// out of its stack: on the MCU it is 632 bytes of a 4 KiB stack.
pub fn encode_into(m: &MissionState, out: &mut Observation) {
    let o = &mut out.0;
    o.fill(0.0);
    encode_uav(&mut o[..UAV_BLOCK], m, &m.recon);
    encode_uav(&mut o[UAV_BLOCK..SHARED], m, &m.jammer);
    let (r, j) = (&m.recon, &m.jammer);
    o[SHARED] = (r.pos.dist(j.pos) / SEPARATION_SCALE_KM).clamp(0.0, 1.0);
    let (s, c) = relative_bearing(r.pos, Vec2::new(o[13], o[12]), j.pos);
    o[SHARED + 1] = s;
    o[SHARED + 2] = c;
    let (s, c) = relative_bearing(
        j.pos,
        Vec2::new(o[UAV_BLOCK + 13], o[UAV_BLOCK + 12]),
        r.pos,
    );
    o[SHARED + 3] = s;
    o[SHARED + 4] = c;
    o[SHARED + 5] = if m.suppression.is(0) { 1.0 } else { 0.0 };
    o[SHARED + 6] = (m.dwell as f32 / DWELL_STEPS as f32).clamp(0.0, 1.0);
    o[SHARED + 7] = (1.0 - m.step as f32 / MAX_STEPS as f32).clamp(0.0, 1.0);
    o[SHARED + 8] = (m.recon_track as f32 / TRACK_STEPS as f32).clamp(0.0, 1.0);
    o[SHARED + 9] = (m.jammer_track as f32 / TRACK_STEPS as f32).clamp(0.0, 1.0);
    encode_entities(&mut o[V1_DIM..], m);
}

/// The threat entities of version 2 (see the module docs), written into `out`.
fn encode_entities(out: &mut [f32], m: &MissionState) {
    let (r, j) = (&m.recon, &m.jammer);
    let h = Vec2::from_heading(r.psi);
    let threats = m.threats.all();
    let mut key = [0.0f32; MAX_THREATS];
    for (k, (t, i)) in key.iter_mut().zip(threats.iter().zip(0..)) {
        *k = r.pos.dist(t.centre) - t.effective_radius(m.suppression.is(i));
    }
    // Rank by counting, not a data-dependent sort: the same comparisons for every input.
    // `total_cmp` orders NaN too and ties go by index, so the ranks are a permutation
    // whatever the keys.
    let n = threats.len();
    let (entities, passages) = out.split_at_mut(ENTITY_SLOTS * ENTITY_DIM);
    for i in 0..n {
        let rank = (0..n)
            .filter(|&o| match key[o].total_cmp(&key[i]) {
                core::cmp::Ordering::Less => true,
                core::cmp::Ordering::Equal => o < i,
                core::cmp::Ordering::Greater => false,
            })
            .count();
        let t = &threats[i];
        let s = m.suppression.is(i);
        let w = t.centre - r.pos;
        let e = &mut entities[rank * ENTITY_DIM..(rank + 1) * ENTITY_DIM];
        e[0] = 1.0;
        e[1] = if t.kind == ThreatKind::Sam { 1.0 } else { 0.0 };
        e[2] = (h.dot(w) / ENTITY_POS_SCALE_KM).clamp(-1.0, 1.0);
        e[3] = (h.cross(w) / ENTITY_POS_SCALE_KM).clamp(-1.0, 1.0);
        e[4] = (key[i] / RANGE_CAP_KM).clamp(0.0, 1.0);
        e[5] = (t.effective_radius(s) / RANGE_CAP_KM).clamp(0.0, 1.0);
        e[6] = if s { 1.0 } else { 0.0 };
        e[7] = (j.pos.dist(t.centre) / ENTITY_JAM_SCALE_KM).clamp(0.0, 1.0);
        encode_passages(
            &mut passages[rank * PASSAGE_DIM..(rank + 1) * PASSAGE_DIM],
            threats,
            i,
            h,
        );
    }
}

/// The passage features of version 3 for threat `i` (see the module docs): its two
/// narrowest clearances to another threat, both discs at their suppressed radius (what an
/// escorted recon can fly between), and the heading-frame direction to the narrowest.
/// `n - 1` pairs for every threat, whatever the layout.
fn encode_passages(out: &mut [f32], threats: &[Threat], i: usize, h: Vec2) {
    let t = &threats[i];
    let own = t.effective_radius(true);
    let (mut first, mut second, mut toward) = (f32::INFINITY, f32::INFINITY, None);
    for (o, other) in threats.iter().enumerate() {
        if o == i {
            continue;
        }
        let c = t.centre.dist(other.centre) - own - other.effective_radius(true);
        if c < first {
            second = first;
            first = c;
            toward = Some(other.centre - t.centre);
        } else if c < second {
            second = c;
        }
    }
    out[0] = (first / PASSAGE_SCALE_KM).clamp(0.0, 1.0);
    if let Some(w) = toward {
        let d = w.norm();
        if d > 0.0 {
            out[1] = h.dot(w) / d;
            out[2] = h.cross(w) / d;
        }
    }
    out[3] = (second / PASSAGE_SCALE_KM).clamp(0.0, 1.0);
}

/// Lower and upper bound of every feature (for documentation, tests and the model blob).
pub fn bounds() -> [(f32, f32); OBS_DIM] {
    let mut b = [(0.0, 1.0); OBS_DIM];
    for base in [0, UAV_BLOCK] {
        for i in 12..16 {
            b[base + i] = (-1.0, 1.0);
        }
    }
    for f in &mut b[SHARED + 1..SHARED + 5] {
        *f = (-1.0, 1.0);
    }
    for slot in 0..ENTITY_SLOTS {
        let base = V1_DIM + slot * ENTITY_DIM;
        b[base + 2] = (-1.0, 1.0);
        b[base + 3] = (-1.0, 1.0);
        let base = V2_DIM + slot * PASSAGE_DIM;
        b[base + 1] = (-1.0, 1.0);
        b[base + 2] = (-1.0, 1.0);
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn state(
        recon: (f32, f32, f32),
        jammer: (f32, f32, f32),
        radars: &[(f32, f32)],
    ) -> MissionState {
        let target = Vec2::new(80.0, 80.0);
        let mut t = ThreatMap::new(target, 20.0).unwrap();
        for &(x, y) in radars {
            t.push_radar(Vec2::new(x, y), 15.0).unwrap();
        }
        let u = |(x, y, psi): (f32, f32, f32)| Uav {
            pos: Vec2::new(x, y),
            psi,
            speed_mps: 150.0,
        };
        MissionState::new(u(recon), u(jammer), target, t)
    }

    #[test]
    fn ranges_hit_radar_and_map_edge_at_hand_values() {
        // Recon at (20, 40) heading east; radar at (50, 40) r=15 (jammer far: unsuppressed).
        // Ray 0 (east): 50 - 15 - 20 = 15 km -> 0.5. Ray 3 (north): 60 km to edge, capped -> 1.
        // Ray 6 (west): map edge at 20 km -> 2/3. Ray 9 (south): 40 km, capped -> 1.
        let m = state((20.0, 40.0, 0.0), (90.0, 5.0, 0.0), &[(50.0, 40.0)]);
        let o = encode(&m).0;
        assert!((o[0] - 0.5).abs() < 1e-5, "{}", o[0]);
        assert!((o[3] - 1.0).abs() < 1e-6);
        assert!((o[6] - 20.0 / 30.0).abs() < 1e-5);
        assert!((o[9] - 1.0).abs() < 1e-6);
        // Ray 1 (30 deg left): distance from the radar's centre to the ray is 30 sin 30 = 15:
        // grazing, no hit; the map edge north is 60/sin 30 away -> capped.
        assert!((o[1] - 1.0).abs() < 1e-6);
        assert!((m.threats.all()[1].radius_km - 15.0).abs() < 1e-6);
    }

    #[test]
    fn suppressed_radar_reads_at_half_radius() {
        // Jammer 10 km from the radar: effective radius 7.5, first hit at 30 - 7.5 = 22.5 km.
        let m = state((20.0, 40.0, 0.0), (50.0, 30.0, 0.0), &[(50.0, 40.0)]);
        let o = encode(&m).0;
        assert!((o[0] - 22.5 / 30.0).abs() < 1e-5, "{}", o[0]);
    }

    #[test]
    fn inside_a_threat_all_readings_are_zero() {
        let m = state((45.0, 40.0, 1.0), (90.0, 5.0, 0.0), &[(50.0, 40.0)]);
        let o = encode(&m);
        assert!(o.0[..RAYS].iter().all(|&r| r == 0.0));
        assert_eq!(o.recon_min_range_km(), 0.0);
    }

    #[test]
    fn heading_bearing_and_shared_features_golden() {
        // Recon at (23, 23) heading north, target at (80, 80): bearing 45 deg to the right.
        let m = state(
            (23.0, 23.0, core::f32::consts::FRAC_PI_2),
            (20.0, 20.0, 0.0),
            &[],
        );
        let o = encode(&m).0;
        let h = core::f32::consts::FRAC_1_SQRT_2;
        assert!((o[12] - 1.0).abs() < 1e-6 && o[13].abs() < 1e-6);
        assert!((o[14] + h).abs() < 1e-5 && (o[15] - h).abs() < 1e-5);
        assert!((o[16] - 57.0 * 2f32.sqrt() / TARGET_DIST_SCALE_KM).abs() < 1e-5);
        assert!((o[17] - 0.23).abs() < 1e-6 && (o[19] - 0.75).abs() < 1e-6);
        // Separation 3 sqrt 2 km.
        assert!((o[SHARED] - 18f32.sqrt() / 30.0).abs() < 1e-5);
        // Jammer is south-west of the recon: 135 deg to the left of north-facing recon.
        assert!((o[SHARED + 1] - h).abs() < 1e-5 && (o[SHARED + 2] + h).abs() < 1e-5);
        // The recon is dead ahead-left of the east-facing jammer: 45 deg to the left.
        assert!((o[SHARED + 3] - h).abs() < 1e-5 && (o[SHARED + 4] - h).abs() < 1e-5);
        assert_eq!(o[SHARED + 5], 0.0);
        assert_eq!(o[SHARED + 7], 1.0);
    }

    fn slot(o: &[f32; OBS_DIM], k: usize) -> &[f32] {
        &o[V1_DIM + k * ENTITY_DIM..V1_DIM + (k + 1) * ENTITY_DIM]
    }

    #[test]
    fn entities_golden_nearest_boundary_first() {
        // Recon at (20, 40) heading east, jammer at (90, 5) (suppresses nothing).
        // Radar (50, 40) r 15: 30 km ahead -> 0.5, 0 left; boundary 15 km -> 0.5; r 0.5;
        // jammer sqrt(40^2 + 35^2) = 53.2 km -> 1 (clamped).
        // SAM (80, 80) r 20: 60 ahead, 40 left -> (1, 2/3); boundary sqrt(5200) - 20 = 52.1
        // -> 1; r 2/3; jammer sqrt(10^2 + 75^2) -> 1. The radar's boundary is nearer: slot 0.
        let m = state((20.0, 40.0, 0.0), (90.0, 5.0, 0.0), &[(50.0, 40.0)]);
        let o = encode(&m).0;
        let want0 = [1.0, 0.0, 0.5, 0.0, 0.5, 0.5, 0.0, 1.0];
        let want1 = [1.0, 1.0, 1.0, 2.0 / 3.0, 1.0, 2.0 / 3.0, 0.0, 1.0];
        for (g, w) in slot(&o, 0)
            .iter()
            .zip(want0)
            .chain(slot(&o, 1).iter().zip(want1))
        {
            assert!((g - w).abs() < 1e-5, "{:?} {:?}", slot(&o, 0), slot(&o, 1));
        }
        assert!(o[V1_DIM + 2 * ENTITY_DIM..V2_DIM].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn a_suppressed_radar_reads_half_radius_and_its_jammer_distance() {
        // Heading north from (20, 40): radars at (50, 40) (30 km right) and (20, 75) (35 km
        // ahead), both r 15. Jammer at (20, 60) is 15 km from the second: suppressed, r 7.5,
        // boundary 35 - 7.5 = 27.5 against the first's 30 - 15 = 15. First: ahead 0, left
        // -30/60, jammer sqrt(30^2 + 20^2) / 50; second: ahead 35/60, left 0, jammer 15/50.
        let m = state(
            (20.0, 40.0, core::f32::consts::FRAC_PI_2),
            (20.0, 60.0, 0.0),
            &[(50.0, 40.0), (20.0, 75.0)],
        );
        let o = encode(&m).0;
        let want0 = [1.0, 0.0, 0.0, -0.5, 0.5, 0.5, 0.0, 1300f32.sqrt() / 50.0];
        let want1 = [1.0, 0.0, 35.0 / 60.0, 0.0, 27.5 / 30.0, 0.25, 1.0, 0.3];
        for (g, w) in slot(&o, 0)
            .iter()
            .zip(want0)
            .chain(slot(&o, 1).iter().zip(want1))
        {
            assert!((g - w).abs() < 1e-5, "{:?} {:?}", slot(&o, 0), slot(&o, 1));
        }
        // The SAM is last.
        assert_eq!(slot(&o, 2)[1], 1.0);
    }

    #[test]
    fn equal_keys_go_by_map_index_and_nan_still_fills_every_slot() {
        // Two radars mirror-imaged about the recon's track: the same key; index 1 first.
        let m = state(
            (20.0, 40.0, 0.0),
            (90.0, 5.0, 0.0),
            &[(50.0, 60.0), (50.0, 20.0)],
        );
        let o = encode(&m).0;
        assert!(slot(&o, 0)[3] > 0.0 && slot(&o, 1)[3] < 0.0);
        let mut bad = m.clone();
        bad.recon.pos = Vec2::new(f32::NAN, 40.0);
        let o = encode(&bad).0;
        let present: f32 = (0..ENTITY_SLOTS).map(|k| slot(&o, k)[0]).sum();
        assert_eq!(present, 3.0);
    }

    fn passage(o: &[f32; OBS_DIM], k: usize) -> &[f32] {
        &o[V2_DIM + k * PASSAGE_DIM..V2_DIM + (k + 1) * PASSAGE_DIM]
    }

    #[test]
    fn passages_golden_narrowest_clearances_at_suppressed_radii() {
        // Recon at (20, 40) heading east; radars (r 15, suppressed 7.5) A (40, 40), B (40,
        // 60), C (40, 72); SAM (80, 80) r 20, suppressed 10. Slots by boundary distance: A 5,
        // B sqrt(800) - 15 = 13.3, C sqrt(1424) - 15 = 22.7, SAM 52.1.
        // A: B 20 - 15 = 5 -> 0.5, toward B (0, 1) -> ahead 0, left 1; next C 32 - 15 = 17 -> 1.
        // B: C 12 - 15 < 0 -> 0, toward C: left 1; next A 5 -> 0.5.
        // C: B -> 0, toward B: left -1; next A 17, SAM sqrt(1664) - 17.5 = 23.3 -> 1.
        // SAM: C 23.3 (B sqrt(2000) - 17.5 = 27.2, A 39.1) -> 1, toward C (-40, -8) / 40.79.
        let m = state(
            (20.0, 40.0, 0.0),
            (90.0, 5.0, 0.0),
            &[(40.0, 40.0), (40.0, 60.0), (40.0, 72.0)],
        );
        let o = encode(&m).0;
        let d = 1664f32.sqrt();
        let want = [
            [0.5, 0.0, 1.0, 1.0],
            [0.0, 0.0, 1.0, 0.5],
            [0.0, 0.0, -1.0, 1.0],
            [1.0, -40.0 / d, -8.0 / d, 1.0],
        ];
        for (k, w) in want.iter().enumerate() {
            for (g, w) in passage(&o, k).iter().zip(w) {
                assert!((g - w).abs() < 1e-5, "slot {k}: {:?}", passage(&o, k));
            }
        }
        assert_eq!(slot(&o, 3)[1], 1.0, "the SAM is slot 3");
        assert!(o[V2_DIM + 4 * PASSAGE_DIM..].iter().all(|&x| x == 0.0));
        // Alone (no radar): the SAM's passages are open and point nowhere.
        let o = encode(&state((20.0, 40.0, 0.0), (90.0, 5.0, 0.0), &[])).0;
        assert_eq!(passage(&o, 0), &[1.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn version_1_blobs_read_the_first_50_features() {
        assert_eq!(input_dim(1), Some(50));
        assert_eq!(input_dim(2), Some(122));
        assert_eq!(input_dim(ENCODER_VERSION), Some(OBS_DIM));
        assert_eq!(input_dim(0), None);
        assert_eq!(input_dim(ENCODER_VERSION + 1), None);
    }

    proptest! {
        #[test]
        fn every_feature_stays_in_its_documented_bounds(
            rx in -5.0f32..105.0, ry in -5.0f32..105.0, rpsi in -4.0f32..4.0,
            jx in -5.0f32..105.0, jy in -5.0f32..105.0, jpsi in -4.0f32..4.0,
            ax in 0.0f32..100.0, ay in 0.0f32..100.0, bx in 0.0f32..100.0, by in 0.0f32..100.0,
            step in 0u32..600, dwell in 0u16..100, track in 0u16..8,
        ) {
            let mut m = state((rx, ry, rpsi), (jx, jy, jpsi), &[(ax, ay), (bx, by)]);
            m.step = step;
            m.dwell = dwell;
            m.recon_track = track;
            m.jammer_track = track;
            let o = encode(&m).0;
            for (i, (v, (lo, hi))) in o.iter().zip(bounds()).enumerate() {
                prop_assert!(*v >= lo && *v <= hi, "feature {} = {} outside [{}, {}]", i, v, lo, hi);
            }
            // Every threat in exactly one slot, nearest boundary first, the rest empty.
            let n = m.threats.all().len();
            for k in 0..ENTITY_SLOTS {
                prop_assert_eq!(slot(&o, k)[0], if k < n { 1.0 } else { 0.0 });
                if k >= n {
                    prop_assert!(passage(&o, k).iter().all(|&x| x == 0.0));
                } else {
                    // The direction to the narrowest passage's neighbour is a unit vector.
                    let (a, l) = (passage(&o, k)[1], passage(&o, k)[2]);
                    prop_assert!((a * a + l * l - 1.0).abs() < 1e-4);
                    prop_assert!(passage(&o, k)[0] <= passage(&o, k)[3]);
                }
            }
            let sams = (0..n).filter(|&k| slot(&o, k)[1] == 1.0).count();
            prop_assert_eq!(sams, 1);
            for k in 1..n {
                prop_assert!(slot(&o, k - 1)[4] <= slot(&o, k)[4]);
            }
        }

        #[test]
        fn range_readings_are_capped_nonnegative_and_zero_inside(
            px in 0.0f32..100.0, py in 0.0f32..100.0, psi in -4.0f32..4.0,
            cx in 0.0f32..100.0, cy in 0.0f32..100.0, r in 1.0f32..20.0,
        ) {
            let mut t = ThreatMap::new(Vec2::new(80.0, 80.0), 20.0).unwrap();
            t.push_radar(Vec2::new(cx, cy), r).unwrap();
            let p = Vec2::new(px, py);
            let readings = range_readings_km(&t, Suppression(0), p, Vec2::from_heading(psi));
            let inside = t.exposes(p, Suppression(0));
            for d in readings {
                prop_assert!((0.0..=RANGE_CAP_KM).contains(&d));
                if inside { prop_assert_eq!(d, 0.0); }
            }
        }
    }
}
