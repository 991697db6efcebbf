//! The one observation encoder: mission state in, the vector of [`super::LAYOUT`] out.
//!
//! The trainer's environment and the mission computer both call [`encode`]. Every value
//! is written through a [`Slot`] of the layout table and normalised by its feature's
//! scale and range; where each feature lies, its range and its unit are the table's
//! ([`super::layout`]), not this file's. This file holds how each value is computed:
//!
//! - the range readings: rays from the heading against the effective threat discs and
//!   the map edge ([`range_readings_km`]);
//! - bearings as (sin, cos) relative to a heading; a bearing to a point at zero distance
//!   reads (0, 1) (dead ahead);
//! - version 2's threat entities: twelve readings 30 degrees apart cannot resolve a 1-2
//!   km gap between two suppressed discs until the recon is in it, so every threat is
//!   also an entity, ranked by the recon's distance to its effective boundary (nearest
//!   first, ties by map index) by counting, not by a data-dependent sort;
//! - version 3's passages: which corridor through a dense belt leads somewhere depends on
//!   the gaps between discs, a function of pairs of entities that a small network does
//!   not compute from centres and radii (a version-2 policy flew into pockets closed by
//!   three discs). So each entity also carries its two narrowest clearances to another
//!   threat with both discs at their *suppressed* radius (what an escorted recon can fly
//!   between: the planner plans against the same discs) and where the narrowest is,
//!   `n - 1` pairs per threat whatever the layout.
//!
//! - version 4's flight state: under an envelope a UAV turns from the bank it has (the
//!   roll lags the demand) and how tight it can turn depends on its speed, so each UAV's
//!   bank is read as its sine.
//!
//! Positions outside the map (only possible on a terminal step) are clamped into the
//! range. Non-finite inputs give non-finite features; the policy sanitises its input (see
//! the model docs).

use super::layout::{
    Feature, DWELL, ENTITIES, ENTITY_BOUNDARY, ENTITY_CENTRE, ENTITY_IS_SAM,
    ENTITY_JAMMER_DISTANCE, ENTITY_PRESENT, ENTITY_RADIUS, ENTITY_SUPPRESSED, FLIGHT, FLIGHT_BANK,
    JAMMER_BEARING, JAMMER_TRACK, PASSAGES, PASSAGE_CLEARANCE, PASSAGE_SECOND, PASSAGE_TOWARD,
    RANGE_CAP_KM, RAYS, RECON_BEARING, RECON_TRACK, SAM_SUPPRESSED, SEPARATION, SHARED,
    TIME_REMAINING, UAV_HEADING, UAV_POSITION, UAV_RANGES, UAV_SPEED, UAV_TARGET_BEARING,
    UAV_TARGET_DISTANCE,
};
use super::vector::{Observation, Role};
use crate::geometry::{ray_square, Vec2};
use crate::kinematics::Uav;
use crate::mission::{MissionState, MAP_KM};
use crate::threat::{Suppression, Threat, ThreatKind, ThreatMap, MAX_THREATS};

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
    let mut rel = [(Vec2::default(), 0.0f32, 0.0f32); MAX_THREATS];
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

/// Writes `values` into feature `f` of `block` (one repetition of `f`'s group).
#[inline]
fn put<const N: usize>(block: &mut [f32], f: &Feature, values: [f32; N]) {
    debug_assert_eq!(f.width, N, "{}", f.name);
    for (o, v) in block[f.offset..f.offset + N].iter_mut().zip(values) {
        *o = v;
    }
}

/// Flag value of a condition.
fn flag(b: bool) -> f32 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// One UAV's group (see [`super::layout::UAV_FEATURES`]), written into its `block`.
fn encode_uav(block: &mut [f32], m: &MissionState, u: &Uav) {
    let h = Vec2::from_heading(u.psi);
    let ranges = range_readings_km(&m.threats, m.suppression, u.pos, h);
    let readings = &mut block[UAV_RANGES.offset..UAV_RANGES.end()];
    for (o, r) in readings.iter_mut().zip(ranges) {
        *o = r / UAV_RANGES.scale;
    }
    put(block, &UAV_HEADING, [h.y, h.x]);
    let (bs, bc) = relative_bearing(u.pos, h, m.target);
    put(block, &UAV_TARGET_BEARING, [bs, bc]);
    let d = UAV_TARGET_DISTANCE.normalised(u.pos.dist(m.target));
    put(block, &UAV_TARGET_DISTANCE, [d]);
    let p = UAV_POSITION;
    put(block, &p, [p.normalised(u.pos.x), p.normalised(u.pos.y)]);
    put(block, &UAV_SPEED, [UAV_SPEED.normalised(u.speed_mps)]);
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
    out.0.fill(0.0);
    encode_uav(Role::Recon.group().block_mut(&mut out.0, 0), m, &m.recon);
    encode_uav(Role::Jammer.group().block_mut(&mut out.0, 0), m, &m.jammer);
    // The bearings between the pair are relative to the headings just encoded.
    let heading_of = |who| {
        let (s, c) = out.heading(who);
        Vec2::new(c, s)
    };
    let (hr, hj) = (heading_of(Role::Recon), heading_of(Role::Jammer));
    let (r, j) = (&m.recon, &m.jammer);
    let block = SHARED.block_mut(&mut out.0, 0);
    put(
        block,
        &SEPARATION,
        [SEPARATION.normalised(r.pos.dist(j.pos))],
    );
    let (s, c) = relative_bearing(r.pos, hr, j.pos);
    put(block, &JAMMER_BEARING, [s, c]);
    let (s, c) = relative_bearing(j.pos, hj, r.pos);
    put(block, &RECON_BEARING, [s, c]);
    put(block, &SAM_SUPPRESSED, [flag(m.suppression.is(0))]);
    put(block, &DWELL, [DWELL.normalised(m.dwell as f32)]);
    let t = TIME_REMAINING;
    put(
        block,
        &t,
        [(1.0 - m.step as f32 / t.scale).clamp(t.range.0, t.range.1)],
    );
    put(
        block,
        &RECON_TRACK,
        [RECON_TRACK.normalised(m.recon_track as f32)],
    );
    put(
        block,
        &JAMMER_TRACK,
        [JAMMER_TRACK.normalised(m.jammer_track as f32)],
    );
    encode_entities(&mut out.0, m);
    for (k, bank) in m.bank_rad.into_iter().enumerate() {
        put(
            FLIGHT.block_mut(&mut out.0, k),
            &FLIGHT_BANK,
            [libm::sinf(bank)],
        );
    }
}

/// The threat entities of version 2 and their passages of version 3 (see the module
/// docs), written into the observation vector `o`.
fn encode_entities(o: &mut [f32], m: &MissionState) {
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
        let e = ENTITIES.block_mut(o, rank);
        put(e, &ENTITY_PRESENT, [1.0]);
        put(e, &ENTITY_IS_SAM, [flag(t.kind == ThreatKind::Sam)]);
        let c = ENTITY_CENTRE;
        put(e, &c, [c.normalised(h.dot(w)), c.normalised(h.cross(w))]);
        put(e, &ENTITY_BOUNDARY, [ENTITY_BOUNDARY.normalised(key[i])]);
        let radius = t.effective_radius(s);
        put(e, &ENTITY_RADIUS, [ENTITY_RADIUS.normalised(radius)]);
        put(e, &ENTITY_SUPPRESSED, [flag(s)]);
        let jd = ENTITY_JAMMER_DISTANCE.normalised(j.pos.dist(t.centre));
        put(e, &ENTITY_JAMMER_DISTANCE, [jd]);
        encode_passages(PASSAGES.block_mut(o, rank), threats, i, h);
    }
}

/// The passage features of version 3 for threat `i`, written into its `block`: its two
/// narrowest clearances to another threat, both discs at their suppressed radius (what an
/// escorted recon can fly between), and the heading-frame direction to the narrowest.
/// `n - 1` pairs for every threat, whatever the layout.
fn encode_passages(block: &mut [f32], threats: &[Threat], i: usize, h: Vec2) {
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
    put(
        block,
        &PASSAGE_CLEARANCE,
        [PASSAGE_CLEARANCE.normalised(first)],
    );
    if let Some(w) = toward {
        let d = w.norm();
        if d > 0.0 {
            // Clamped as in `relative_bearing`: the quotient can round to 1 + 1 ulp
            // (proptest found 1.0000001 here too).
            let unit = |x: f32| (x / d).clamp(-1.0, 1.0);
            put(block, &PASSAGE_TOWARD, [unit(h.dot(w)), unit(h.cross(w))]);
        }
    }
    put(block, &PASSAGE_SECOND, [PASSAGE_SECOND.normalised(second)]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::layout::{
        bounds, input_dim, ENCODER_VERSION, ENTITY_DIM, ENTITY_SLOTS, OBS_DIM, PASSAGE_DIM,
        TARGET_DIST_SCALE_KM, V1_DIM, V2_DIM,
    };
    use proptest::prelude::*;

    /// Index of the first shared feature.
    const SHARED_AT: usize = SHARED.offset;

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
        assert!((o[SHARED_AT] - 18f32.sqrt() / 30.0).abs() < 1e-5);
        // Jammer is south-west of the recon: 135 deg to the left of north-facing recon.
        assert!((o[SHARED_AT + 1] - h).abs() < 1e-5 && (o[SHARED_AT + 2] + h).abs() < 1e-5);
        // The recon is dead ahead-left of the east-facing jammer: 45 deg to the left.
        assert!((o[SHARED_AT + 3] - h).abs() < 1e-5 && (o[SHARED_AT + 4] - h).abs() < 1e-5);
        assert_eq!(o[SHARED_AT + 5], 0.0);
        assert_eq!(o[SHARED_AT + 7], 1.0);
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
