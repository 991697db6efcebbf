//! Plane geometry in kilometres: vectors, angles, and rays against circles and the map edge.
//!
//! Frame (docs/spec.md): x east, y north, origin at the map's south-west corner; headings are
//! measured from +x counter-clockwise.

use core::f32::consts::PI;
use core::ops::{Add, Mul, Sub};

/// A point or displacement in the mission plane, in kilometres.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec2 {
    /// East, km.
    pub x: f32,
    /// North, km.
    pub y: f32,
}

impl Vec2 {
    /// A vector from its components.
    pub const fn new(x: f32, y: f32) -> Self {
        Self { x, y }
    }

    /// The unit vector at heading `psi` (radians from +x, counter-clockwise).
    pub fn from_heading(psi: f32) -> Self {
        Self::new(libm::cosf(psi), libm::sinf(psi))
    }

    /// Dot product.
    pub fn dot(self, o: Vec2) -> f32 {
        self.x * o.x + self.y * o.y
    }

    /// z component of the cross product (positive when `o` is counter-clockwise of `self`).
    pub fn cross(self, o: Vec2) -> f32 {
        self.x * o.y - self.y * o.x
    }

    /// Squared length.
    pub fn norm2(self) -> f32 {
        self.dot(self)
    }

    /// Length.
    pub fn norm(self) -> f32 {
        libm::sqrtf(self.norm2())
    }

    /// Distance to another point.
    pub fn dist(self, o: Vec2) -> f32 {
        (self - o).norm()
    }

    /// Rotates by an angle whose cosine and sine are given (cheaper than calling trig).
    pub fn rotate_cs(self, c: f32, s: f32) -> Vec2 {
        Vec2::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }

    /// Heading of this vector (radians in (-pi, pi]).
    pub fn heading(self) -> f32 {
        libm::atan2f(self.y, self.x)
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f32> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f32) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

/// Wraps an angle into `(-pi, pi]`.
pub fn wrap_angle(a: f32) -> f32 {
    if !a.is_finite() {
        return 0.0;
    }
    let mut a = libm::remainderf(a, 2.0 * PI);
    if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Distance along a ray from `origin` in unit direction `dir` to the first crossing of the
/// circle (`centre`, `radius`), or `None` when the ray misses it or points away.
///
/// An origin inside the circle (strictly) gives `Some(0.0)`: the caller is already inside.
pub fn ray_circle(origin: Vec2, dir: Vec2, centre: Vec2, radius: f32) -> Option<f32> {
    let w = centre - origin;
    let r2 = radius * radius;
    let w2 = w.norm2();
    if w2 < r2 {
        return Some(0.0);
    }
    let along = w.dot(dir);
    if along <= 0.0 {
        return None;
    }
    let perp2 = w2 - along * along;
    if perp2 >= r2 {
        return None;
    }
    Some((along - libm::sqrtf(r2 - perp2)).max(0.0))
}

/// Distance along a ray from `origin` in unit direction `dir` to the edge of the square
/// `[0, side] x [0, side]`; 0 when the origin is outside the square.
pub fn ray_square(origin: Vec2, dir: Vec2, side: f32) -> f32 {
    if origin.x < 0.0 || origin.y < 0.0 || origin.x > side || origin.y > side {
        return 0.0;
    }
    let tx = if dir.x > 0.0 {
        (side - origin.x) / dir.x
    } else if dir.x < 0.0 {
        -origin.x / dir.x
    } else {
        f32::INFINITY
    };
    let ty = if dir.y > 0.0 {
        (side - origin.y) / dir.y
    } else if dir.y < 0.0 {
        -origin.y / dir.y
    } else {
        f32::INFINITY
    };
    tx.min(ty)
}

/// Whether the segment `a`-`b` passes strictly inside the circle (`centre`, `radius`).
pub fn segment_hits_circle(a: Vec2, b: Vec2, centre: Vec2, radius: f32) -> bool {
    let ab = b - a;
    let len2 = ab.norm2();
    let t = if len2 > 0.0 {
        ((centre - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let closest = a + ab * t;
    (closest - centre).norm2() < radius * radius
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn ray_hits_circle_ahead_at_hand_computed_distance() {
        // Circle at (10, 3) radius 5; ray from the origin along +x.
        // Perpendicular offset 3, half chord sqrt(25 - 9) = 4, first hit at 10 - 4 = 6.
        let d = ray_circle(
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(10.0, 3.0),
            5.0,
        );
        assert_eq!(d, Some(6.0));
    }

    #[test]
    fn ray_misses_circle_behind_or_aside() {
        let o = Vec2::new(0.0, 0.0);
        assert_eq!(
            ray_circle(o, Vec2::new(-1.0, 0.0), Vec2::new(10.0, 0.0), 5.0),
            None
        );
        assert_eq!(
            ray_circle(o, Vec2::new(1.0, 0.0), Vec2::new(10.0, 5.0), 5.0),
            None
        );
        assert_eq!(
            ray_circle(o, Vec2::new(1.0, 0.0), Vec2::new(10.0, 5.1), 5.0),
            None
        );
    }

    #[test]
    fn ray_from_inside_circle_reads_zero() {
        let d = ray_circle(
            Vec2::new(9.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(10.0, 0.0),
            5.0,
        );
        assert_eq!(d, Some(0.0));
    }

    #[test]
    fn ray_square_hand_values() {
        let side = 100.0;
        assert_eq!(
            ray_square(Vec2::new(20.0, 30.0), Vec2::new(1.0, 0.0), side),
            80.0
        );
        assert_eq!(
            ray_square(Vec2::new(20.0, 30.0), Vec2::new(0.0, -1.0), side),
            30.0
        );
        let diag = Vec2::new(
            core::f32::consts::FRAC_1_SQRT_2,
            core::f32::consts::FRAC_1_SQRT_2,
        );
        let d = ray_square(Vec2::new(90.0, 50.0), diag, side);
        assert!((d - 10.0 * core::f32::consts::SQRT_2).abs() < 1e-4);
        assert_eq!(ray_square(Vec2::new(-1.0, 50.0), diag, side), 0.0);
    }

    #[test]
    fn wrap_angle_golden() {
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-6);
        assert!((wrap_angle(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-6);
        assert_eq!(wrap_angle(0.25), 0.25);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-6);
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }

    #[test]
    fn segment_circle_golden() {
        let c = Vec2::new(5.0, 1.0);
        assert!(segment_hits_circle(
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            c,
            1.5
        ));
        assert!(!segment_hits_circle(
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            c,
            1.0
        ));
        assert!(!segment_hits_circle(
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            c,
            1.5
        ));
    }

    proptest! {
        #[test]
        fn ray_distance_is_never_negative_and_lands_on_the_circle(
            ox in -50.0f32..50.0, oy in -50.0f32..50.0, psi in -4.0f32..4.0,
            cx in -50.0f32..50.0, cy in -50.0f32..50.0, r in 0.1f32..30.0,
        ) {
            let o = Vec2::new(ox, oy);
            let dir = Vec2::from_heading(psi);
            let c = Vec2::new(cx, cy);
            if let Some(t) = ray_circle(o, dir, c, r) {
                prop_assert!(t >= 0.0);
                if o.dist(c) >= r {
                    let hit = o + dir * t;
                    prop_assert!((hit.dist(c) - r).abs() < 1e-2 * r.max(1.0));
                }
            }
        }

        #[test]
        fn wrapped_angles_stay_in_range(a in -1000.0f32..1000.0) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI - 1e-6 && w <= PI + 1e-6);
            prop_assert!(libm::cosf(w - a).abs() > 0.999);
        }
    }
}
