//! Plane geometry for the synthetic garments: points, affine maps, half-plane
//! clipping, reflection across a fold line and a few polygon measures.

/// A point (or vector) in some 2-D frame; which frame is stated by each user.
pub type Pt = [f64; 2];

/// An affine map `p -> (a*x + b*y + c, d*x + e*y + f)` stored as `[a, b, c, d, e, f]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine(pub [f64; 6]);

impl Affine {
    /// The identity map.
    pub const IDENTITY: Affine = Affine([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);

    /// Maps `p` to `translate + scale * R(angle) * (mirror_x ? (-x, y) : (x, y))`.
    pub fn pose(angle_rad: f64, scale: f64, mirror_x: bool, translate: Pt) -> Affine {
        let (s, c) = angle_rad.sin_cos();
        let m = if mirror_x { -1.0 } else { 1.0 };
        Affine([
            scale * c * m,
            -scale * s,
            translate[0],
            scale * s * m,
            scale * c,
            translate[1],
        ])
    }

    /// The reflection across the line through `p0` with unit normal `n`.
    pub fn reflection(p0: Pt, n: Pt) -> Affine {
        // p' = p - 2 ((p - p0) . n) n
        let (nx, ny) = (n[0], n[1]);
        let k = p0[0] * nx + p0[1] * ny;
        Affine([
            1.0 - 2.0 * nx * nx,
            -2.0 * nx * ny,
            2.0 * k * nx,
            -2.0 * nx * ny,
            1.0 - 2.0 * ny * ny,
            2.0 * k * ny,
        ])
    }

    /// Applies the map to a point.
    pub fn apply(&self, p: Pt) -> Pt {
        let m = &self.0;
        [
            m[0] * p[0] + m[1] * p[1] + m[2],
            m[3] * p[0] + m[4] * p[1] + m[5],
        ]
    }

    /// `self ∘ other`: applies `other` first, then `self`.
    pub fn compose(&self, other: &Affine) -> Affine {
        let a = &self.0;
        let b = &other.0;
        Affine([
            a[0] * b[0] + a[1] * b[3],
            a[0] * b[1] + a[1] * b[4],
            a[0] * b[2] + a[1] * b[5] + a[2],
            a[3] * b[0] + a[4] * b[3],
            a[3] * b[1] + a[4] * b[4],
            a[3] * b[2] + a[4] * b[5] + a[5],
        ])
    }

    /// The inverse map; `None` when the linear part is singular.
    pub fn inverse(&self) -> Option<Affine> {
        let m = &self.0;
        let det = m[0] * m[4] - m[1] * m[3];
        if det.abs() < 1e-300 {
            return None;
        }
        let (a, b, d, e) = (m[4] / det, -m[1] / det, -m[3] / det, m[0] / det);
        Some(Affine([
            a,
            b,
            -(a * m[2] + b * m[5]),
            d,
            e,
            -(d * m[2] + e * m[5]),
        ]))
    }

    /// Determinant of the linear part (negative for a map that mirrors).
    pub fn det(&self) -> f64 {
        self.0[0] * self.0[4] - self.0[1] * self.0[3]
    }
}

/// Signed area (shoelace); positive for a polygon that turns clockwise on screen
/// (x right, y down), the orientation of a front-facing CTU annotation.
pub fn signed_area(poly: &[Pt]) -> f64 {
    let n = poly.len();
    let mut acc = 0.0;
    for i in 0..n {
        let p = poly[i];
        let q = poly[(i + 1) % n];
        acc += p[0] * q[1] - q[0] * p[1];
    }
    acc * 0.5
}

/// Signed distance of `p` from the line through `p0` with unit normal `n`.
pub fn side(p: Pt, p0: Pt, n: Pt) -> f64 {
    (p[0] - p0[0]) * n[0] + (p[1] - p0[1]) * n[1]
}

/// The point where segment `a`-`b` meets the line `(p0, n)`; requires the two ends
/// on different sides.
pub fn crossing(a: Pt, b: Pt, p0: Pt, n: Pt) -> Pt {
    let da = side(a, p0, n);
    let db = side(b, p0, n);
    let t = da / (da - db);
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// Sutherland-Hodgman clip of a polygon to the half plane `sign * side(p) <= 0`
/// (`sign = 1.0` keeps the near side, `-1.0` the far side). Works for non-convex
/// polygons too; the result may then contain zero-width bridges, which have no area.
pub fn clip_half_plane(poly: &[Pt], p0: Pt, n: Pt, sign: f64) -> Vec<Pt> {
    let n_pts = poly.len();
    let mut out = Vec::with_capacity(n_pts + 4);
    for i in 0..n_pts {
        let a = poly[i];
        let b = poly[(i + 1) % n_pts];
        let da = sign * side(a, p0, n);
        let db = sign * side(b, p0, n);
        if da <= 0.0 {
            out.push(a);
        }
        if (da <= 0.0) != (db <= 0.0) {
            out.push(crossing(a, b, p0, n));
        }
    }
    out
}

/// Axis-aligned bounds `[min_x, min_y, max_x, max_y]` of a point set.
pub fn bounds(points: impl IntoIterator<Item = Pt>) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in points {
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    b
}

/// Linear interpolation between two points.
pub fn lerp(a: Pt, b: Pt, t: f64) -> Pt {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// Euclidean distance.
pub fn dist(a: Pt, b: Pt) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Distance from `p` to the segment `a`-`b`.
pub fn dist_to_segment(p: Pt, a: Pt, b: Pt) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, [a[0] + t * ab[0], a[1] + t * ab[1]])
}

/// Whether the closed polygon has two non-adjacent edges that cross.
pub fn self_intersects(poly: &[Pt]) -> bool {
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        for j in (i + 2)..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            let c = poly[j];
            let d = poly[(j + 1) % n];
            if segments_cross(a, b, c, d) {
                return true;
            }
        }
    }
    false
}

fn orient(a: Pt, b: Pt, c: Pt) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Proper crossing of two segments (touching at an end does not count).
pub fn segments_cross(a: Pt, b: Pt, c: Pt, d: Pt) -> bool {
    let o1 = orient(a, b, c);
    let o2 = orient(a, b, d);
    let o3 = orient(c, d, a);
    let o4 = orient(c, d, b);
    (o1 > 0.0) != (o2 > 0.0) && (o3 > 0.0) != (o4 > 0.0) && o1 != 0.0 && o2 != 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Pt, b: Pt) -> bool {
        dist(a, b) < 1e-9
    }

    #[test]
    fn pose_then_inverse_is_identity() {
        let t = Affine::pose(0.7, 3.0, true, [10.0, -4.0]);
        let inv = t.inverse().unwrap();
        let p = [1.5, -2.25];
        assert!(close(inv.apply(t.apply(p)), p));
        // A mirrored pose has a negative determinant: -scale^2 = -9.
        assert!((t.det() + 9.0).abs() < 1e-9);
    }

    #[test]
    fn reflection_fixes_the_line_and_swaps_sides() {
        // Line x = 2 (normal (1, 0)): (5, 1) -> (-1, 1), (2, 7) stays.
        let r = Affine::reflection([2.0, 0.0], [1.0, 0.0]);
        assert!(close(r.apply([5.0, 1.0]), [-1.0, 1.0]));
        assert!(close(r.apply([2.0, 7.0]), [2.0, 7.0]));
        assert!(close(r.compose(&r).apply([3.3, 4.4]), [3.3, 4.4]));
    }

    #[test]
    fn clipping_a_square_halves_its_area() {
        // Unit square clipped at x = 0.25 keeps 0.25 (near) and 0.75 (far).
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let near = clip_half_plane(&sq, [0.25, 0.0], [1.0, 0.0], 1.0);
        let far = clip_half_plane(&sq, [0.25, 0.0], [1.0, 0.0], -1.0);
        assert!((signed_area(&near).abs() - 0.25).abs() < 1e-12);
        assert!((signed_area(&far).abs() - 0.75).abs() < 1e-12);
    }

    #[test]
    fn self_intersection_is_detected() {
        let bow = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(self_intersects(&bow));
        assert!(!self_intersects(&sq));
    }
}
