//! Shortest paths around circular no-fly discs to the reconnaissance ring.
//!
//! Used for the FL ratio metric (docs/spec.md section 7: the shortest path from the start to the
//! ring that stays outside every nominal radar disc), for the solvability check of random
//! layouts, and by the classical planner.
//!
//! # Method and error bound
//!
//! Each disc of radius `r` is replaced by the regular polygon with [`POLYGON_SIDES`] sides
//! circumscribed about it (vertex radius `r / cos(pi / n)`, plus 1e-4 relative so that a
//! path along an edge never grazes the disc in floating point). The shortest path then runs
//! along segments between the start and polygon vertices (a visibility graph), searched
//! with Dijkstra; the goal is reached where a segment first crosses the ring, or along the
//! straight radial leg from a vertex to the ring. Every returned path stays outside every
//! disc and inside the map. Its length is an upper bound on the exact tangent-and-arc
//! length, and exceeds it by at most the polygon's excess over the arcs it replaces:
//! a factor `(tan(pi/n) / (pi/n))` on arc portions, 0.08 % for n = 64. The test
//! `single_disc_matches_the_hand_computed_tangent_arc_length` checks this against a case
//! solved by hand.
//!
//! # Whether a path exists, cheaply
//!
//! [`ring_reachable`] answers `shortest_path_to_ring(..).is_some()` without the search in
//! the common case: it first tries evidence the search itself would find (the radial leg
//! from the start, or from a vertex the start sees), computed by the same functions on the
//! same nodes, and runs the search only when there is none. It never answers differently
//! (the argument is at the function; a test compares the two on thousands of layouts).

use runtime::geometry::segment_hits_circle;
use runtime::mission::MAP_KM;
use runtime::Vec2;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Sides of the polygon that stands in for each disc.
pub const POLYGON_SIDES: usize = 64;

/// A circular region the path must stay out of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disc {
    /// Centre, km.
    pub centre: Vec2,
    /// Radius, km.
    pub radius_km: f32,
}

/// A path from the start to the ring.
#[derive(Clone, Debug, PartialEq)]
pub struct SafePath {
    /// Waypoints, the start first and the ring entry point last.
    pub points: Vec<Vec2>,
    /// Total length, km.
    pub length_km: f32,
}

impl SafePath {
    /// The point `s` km along the path (clamped to its ends), and the unit direction there.
    pub fn at(&self, s: f32) -> (Vec2, Vec2) {
        let mut left = s.max(0.0);
        for w in self.points.windows(2) {
            let seg = w[1] - w[0];
            let len = seg.norm();
            if len <= 0.0 {
                continue;
            }
            if left <= len {
                return (w[0] + seg * (left / len), seg * (1.0 / len));
            }
            left -= len;
        }
        let n = self.points.len();
        let dir = if n >= 2 {
            let seg = self.points[n - 1] - self.points[n - 2];
            let len = seg.norm();
            if len > 0.0 {
                seg * (1.0 / len)
            } else {
                Vec2::new(1.0, 0.0)
            }
        } else {
            Vec2::new(1.0, 0.0)
        };
        (self.points[n - 1], dir)
    }

    /// Arc length of the point on the path closest to `p` (searching segment by segment).
    pub fn project(&self, p: Vec2) -> f32 {
        let (mut best_d2, mut best_s, mut acc) = (f32::INFINITY, 0.0, 0.0);
        for w in self.points.windows(2) {
            let seg = w[1] - w[0];
            let len2 = seg.norm2();
            let t = if len2 > 0.0 {
                ((p - w[0]).dot(seg) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = w[0] + seg * t;
            let d2 = (p - q).norm2();
            let len = len2.sqrt();
            if d2 < best_d2 {
                best_d2 = d2;
                best_s = acc + t * len;
            }
            acc += len;
        }
        best_s
    }
}

fn clear(a: Vec2, b: Vec2, discs: &[Disc]) -> bool {
    discs
        .iter()
        .all(|d| !segment_hits_circle(a, b, d.centre, d.radius_km))
}

fn in_map(p: Vec2) -> bool {
    p.x >= 0.0 && p.y >= 0.0 && p.x <= MAP_KM && p.y <= MAP_KM
}

/// Where the segment `a`-`b` first comes within `ring` of `target`, as a fraction of its
/// length, if it does.
fn ring_entry(a: Vec2, b: Vec2, target: Vec2, ring: f32) -> Option<f32> {
    let d = b - a;
    let f = a - target;
    let (qa, qb, qc) = (d.norm2(), 2.0 * f.dot(d), f.norm2() - ring * ring);
    if qc <= 0.0 {
        return Some(0.0);
    }
    if qa == 0.0 {
        return None;
    }
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let t = (-qb - disc.sqrt()) / (2.0 * qa);
    (0.0..=1.0).contains(&t).then_some(t)
}

#[derive(PartialEq)]
struct Item(f32, usize);
impl Eq for Item {}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.partial_cmp(&self.0)
            .unwrap_or(Ordering::Equal)
            .then(o.1.cmp(&self.1))
    }
}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// The nodes of the visibility graph: `start` first, then every polygon vertex that lies in
/// the map and outside every disc.
fn graph_nodes(start: Vec2, discs: &[Disc]) -> Vec<Vec2> {
    let step = 2.0 * core::f32::consts::PI / POLYGON_SIDES as f32;
    let grow = 1.0 / (core::f32::consts::PI / POLYGON_SIDES as f32).cos() * (1.0 + 1e-4);
    let mut nodes = vec![start];
    for d in discs {
        for k in 0..POLYGON_SIDES {
            let p = d.centre + Vec2::from_heading(k as f32 * step) * (d.radius_km * grow);
            if in_map(p) && discs.iter().all(|o| p.dist(o.centre) >= o.radius_km) {
                nodes.push(p);
            }
        }
    }
    nodes
}

/// The radial leg from `p` straight to the ring: where it enters the ring, and `p`'s
/// distance to the target.
fn radial_leg(p: Vec2, target: Vec2, ring_km: f32) -> (Vec2, f32) {
    let to_t = target - p;
    let dt = to_t.norm();
    (p + to_t * ((dt - ring_km) / dt), dt)
}

/// Whether [`shortest_path_to_ring`] finds a path, i.e. exactly
/// `shortest_path_to_ring(start, discs, target, ring_km).is_some()`, usually without its
/// search.
///
/// Why the answers agree: the search starts at `start` and, until it has found a goal,
/// settles every node reachable from `start` over clear segments that do not enter the
/// ring (it relaxes such a segment from each settled node to every unsettled one, and a
/// node settled already is reached). It checks the radial leg of every node it settles and
/// takes a clear segment that enters the ring as a goal. So either evidence below, computed
/// with the search's own functions on its own nodes and segments in the same direction,
/// means it finds a goal: (1) a clear segment from the start that enters the ring (at the
/// start nothing is settled, so the search examines it); (2) a node reached from the start
/// over such segments whose radial leg is clear; (3) a segment between such a node and
/// any node that is clear and enters the ring in both directions (the search examines it
/// from whichever end it settles first, the other end not settled yet). This walks those
/// segments greedily, the node nearest the target first, and stops at the first evidence
/// (a node's radial leg is tried when the node is first reached); only when it runs out of
/// nodes (an unsolvable layout) does the search itself decide.
pub fn ring_reachable(start: Vec2, discs: &[Disc], target: Vec2, ring_km: f32) -> bool {
    if discs.iter().any(|d| start.dist(d.centre) < d.radius_km) {
        return false;
    }
    if start.dist(target) <= ring_km {
        return true;
    }
    let radial_clear = |p: Vec2| clear(p, radial_leg(p, target, ring_km).0, discs);
    if radial_clear(start) {
        return true;
    }
    let nodes = graph_nodes(start, discs);
    let mut reached = vec![false; nodes.len()];
    reached[0] = true;
    let mut open = BinaryHeap::new();
    open.push(Item(nodes[0].dist(target), 0));
    while let Some(Item(_, u)) = open.pop() {
        let pu = nodes[u];
        for (v, &pv) in nodes.iter().enumerate() {
            if reached[v] || !clear(pu, pv, discs) {
                continue;
            }
            if ring_entry(pu, pv, target, ring_km).is_some() {
                // From the start, or clear and entering the ring both ways (the search
                // examines this segment from whichever end it settles first).
                if u == 0 || (clear(pv, pu, discs) && ring_entry(pv, pu, target, ring_km).is_some())
                {
                    return true;
                }
                continue;
            }
            if radial_clear(pv) {
                return true;
            }
            reached[v] = true;
            open.push(Item(pv.dist(target), v));
        }
    }
    shortest_path_to_ring(start, discs, target, ring_km).is_some()
}

/// The shortest path from `start` to the ring of radius `ring_km` around `target` that stays
/// outside every disc and inside the map, or `None` when there is none. A start inside a disc
/// has no path; a start already inside the ring has a path of length 0.
pub fn shortest_path_to_ring(
    start: Vec2,
    discs: &[Disc],
    target: Vec2,
    ring_km: f32,
) -> Option<SafePath> {
    if discs.iter().any(|d| start.dist(d.centre) < d.radius_km) {
        return None;
    }
    if start.dist(target) <= ring_km {
        return Some(SafePath {
            points: vec![start],
            length_km: 0.0,
        });
    }
    let nodes = graph_nodes(start, discs);
    let n = nodes.len();
    let mut dist = vec![f32::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    // Best goal found: (length, node it leaves from, entry point).
    let mut goal: Option<(f32, usize, Vec2)> = None;
    let mut heap = BinaryHeap::new();
    dist[0] = 0.0;
    heap.push(Item(0.0, 0));
    while let Some(Item(du, u)) = heap.pop() {
        if done[u] {
            continue;
        }
        if let Some((g, _, _)) = goal {
            if du >= g {
                break;
            }
        }
        done[u] = true;
        let pu = nodes[u];
        // Radial leg straight to the ring.
        let (entry, dt) = radial_leg(pu, target, ring_km);
        if clear(pu, entry, discs) {
            let g = du + dt - ring_km;
            if goal.is_none_or(|(best, _, _)| g < best) {
                goal = Some((g, u, entry));
            }
        }
        for v in 0..n {
            if done[v] {
                continue;
            }
            let pv = nodes[v];
            let len = pu.dist(pv);
            let entry = ring_entry(pu, pv, target, ring_km);
            if du + len >= dist[v] && entry.is_none() {
                continue;
            }
            if !clear(pu, pv, discs) {
                continue;
            }
            if let Some(t) = entry {
                let g = du + t * len;
                if goal.is_none_or(|(best, _, _)| g < best) {
                    goal = Some((g, u, pu + (pv - pu) * t));
                }
                continue;
            }
            if du + len < dist[v] {
                dist[v] = du + len;
                prev[v] = u;
                heap.push(Item(dist[v], v));
            }
        }
    }
    let (length_km, last, entry) = goal?;
    let mut points = vec![entry];
    let mut k = last;
    while k != usize::MAX {
        points.push(nodes[k]);
        k = prev[k];
    }
    points.reverse();
    Some(SafePath { points, length_km })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn straight_when_nothing_is_in_the_way() {
        let p =
            shortest_path_to_ring(Vec2::new(23.0, 23.0), &[], Vec2::new(80.0, 80.0), 20.0).unwrap();
        let expect = 57.0 * 2f32.sqrt() - 20.0;
        assert!(
            (p.length_km - expect).abs() < 1e-3,
            "{} vs {expect}",
            p.length_km
        );
    }

    #[test]
    fn single_disc_matches_the_hand_computed_tangent_arc_length() {
        // Start (0,0), target (40,0), ring 10, disc at (20,0) r = 5.
        // Tangent from the start: sqrt(20^2 - 5^2) = 19.3649; the path leaves the disc along
        // the tangent from the target and runs radially 19.3649 - 10 = 9.3649 to the ring;
        // the arc between the two tangent points spans 2 * (90 deg - asin(5/20)) - 180 deg
        // ... = 2 * asin(5/20) = 0.50536 rad, 2.5268 km. Total 31.2566 km.
        let disc = Disc {
            centre: Vec2::new(20.0, 0.0),
            radius_km: 5.0,
        };
        let p = shortest_path_to_ring(Vec2::new(0.0, 0.0), &[disc], Vec2::new(40.0, 0.0), 10.0)
            .unwrap();
        let exact = 2.0 * 375f32.sqrt() - 10.0 + 5.0 * 2.0 * (0.25f32).asin();
        assert!((exact - 31.2566).abs() < 1e-3);
        assert!(
            p.length_km >= exact - 1e-3,
            "{} < exact {exact}",
            p.length_km
        );
        assert!(
            p.length_km <= exact * 1.002,
            "{} vs exact {exact}",
            p.length_km
        );
    }

    #[test]
    fn walled_off_target_has_no_path() {
        let wall: Vec<Disc> = (0..9)
            .map(|i| Disc {
                centre: Vec2::new(100.0 - i as f32 * 12.5, i as f32 * 12.5),
                radius_km: 10.0,
            })
            .collect();
        assert!(
            shortest_path_to_ring(Vec2::new(20.0, 20.0), &wall, Vec2::new(80.0, 80.0), 20.0)
                .is_none()
        );
    }

    #[test]
    fn start_inside_a_disc_has_no_path_and_start_in_ring_has_zero() {
        let d = Disc {
            centre: Vec2::new(20.0, 20.0),
            radius_km: 5.0,
        };
        assert!(
            shortest_path_to_ring(Vec2::new(21.0, 20.0), &[d], Vec2::new(80.0, 80.0), 20.0)
                .is_none()
        );
        let p = shortest_path_to_ring(Vec2::new(75.0, 75.0), &[d], Vec2::new(80.0, 80.0), 20.0)
            .unwrap();
        assert_eq!(p.length_km, 0.0);
    }

    #[test]
    fn ring_reachable_answers_as_the_search_does() {
        // Random layouts of 1 to 8 discs of radius 15 in the random-N box, solvable or not,
        // plus radius 25 ones that often wall the ring off: the cheap answer is the search's.
        let mut st = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            (st >> 40) as f32 / (1u64 << 24) as f32
        };
        let (start, target) = (Vec2::new(23.0, 23.0), Vec2::new(80.0, 80.0));
        let (mut yes, mut no) = (0, 0);
        for i in 0..3000 {
            let r = if i % 3 == 0 { 25.0 } else { 15.0 };
            let discs: Vec<Disc> = (0..1 + i % 8)
                .map(|_| Disc {
                    centre: Vec2::new(25.0 + 50.0 * next(), 25.0 + 50.0 * next()),
                    radius_km: r,
                })
                .collect();
            let want = shortest_path_to_ring(start, &discs, target, 30.0).is_some();
            assert_eq!(
                ring_reachable(start, &discs, target, 30.0),
                want,
                "{discs:?}"
            );
            if want {
                yes += 1;
            } else {
                no += 1;
            }
        }
        assert!(yes > 500 && no > 500, "{yes} reachable, {no} not");
    }

    #[test]
    fn at_and_project_walk_the_polyline() {
        let p = SafePath {
            points: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(10.0, 0.0),
                Vec2::new(10.0, 5.0),
            ],
            length_km: 15.0,
        };
        let (q, d) = p.at(12.0);
        assert!((q.x - 10.0).abs() < 1e-6 && (q.y - 2.0).abs() < 1e-6 && (d.y - 1.0).abs() < 1e-6);
        assert!((p.project(Vec2::new(4.0, 3.0)) - 4.0).abs() < 1e-6);
        assert_eq!(p.at(99.0).0, Vec2::new(10.0, 5.0));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn paths_stay_outside_every_disc_and_are_no_shorter_than_straight(
            c in proptest::collection::vec((30.0f32..70.0, 30.0f32..70.0, 3.0f32..15.0), 1..5)
        ) {
            let discs: Vec<Disc> = c.iter().map(|&(x, y, r)| Disc { centre: Vec2::new(x, y), radius_km: r }).collect();
            let start = Vec2::new(10.0, 10.0);
            let target = Vec2::new(85.0, 85.0);
            if let Some(p) = shortest_path_to_ring(start, &discs, target, 20.0) {
                let lower = start.dist(target) - 20.0;
                prop_assert!(p.length_km >= lower - 1e-3);
                let mut sum = 0.0;
                for w in p.points.windows(2) {
                    prop_assert!(clear(w[0], w[1], &discs));
                    sum += w[0].dist(w[1]);
                }
                prop_assert!((sum - p.length_km).abs() < 1e-2);
                prop_assert!((p.points.last().unwrap().dist(target) - 20.0).abs() < 1e-2);
            }
        }
    }
}
