//! Capturability: how far the DCM (capture point) `ξ = x + ẋ/ω` is inside the region where
//! the feet could hold it.
//!
//! With the CoM at constant height, `ξ̇ = ω (ξ − r)` for the CMP `r`: the DCM stands still
//! only with the CMP on it, and the CMP can only be where the feet can press, inside the
//! support polygon (the convex hull of the soles' support rectangles, those of the feet
//! that are on the ground). A DCM outside the polygon runs away from it whatever the
//! wrenches: the robot must change its support (lift a foot, step) or fall. The margin is
//! the signed distance of the DCM to the polygon's edge, positive inside, in the horizontal
//! plane; computed for both feet together and for each alone, every tick, without
//! allocating (the polygons are fixed arrays).

use nalgebra::Vector2;
use wbc_dynamics::spatial::Placement;

use crate::cwc::SupportRectangle;

/// Vertices a support polygon may have: two soles' corners.
pub const MAX_VERTICES: usize = 8;

/// A convex polygon in the horizontal plane, counter-clockwise, at most [`MAX_VERTICES`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportPolygon {
    vertices: [Vector2<f64>; MAX_VERTICES],
    len: usize,
}

impl SupportPolygon {
    /// The vertices, counter-clockwise.
    pub fn vertices(&self) -> &[Vector2<f64>] {
        &self.vertices[..self.len]
    }

    /// A polygon of `vertices` already convex and counter-clockwise (a sole's rectangle
    /// from [`sole_corners`]); at most [`MAX_VERTICES`] are taken.
    pub fn from_convex(vertices: &[Vector2<f64>]) -> SupportPolygon {
        let len = vertices.len().min(MAX_VERTICES);
        let mut out = SupportPolygon {
            vertices: [Vector2::zeros(); MAX_VERTICES],
            len,
        };
        out.vertices[..len].copy_from_slice(&vertices[..len]);
        out
    }

    /// The convex hull of `points` (at most [`MAX_VERTICES`]; more are ignored), by
    /// Andrew's monotone chain: collinear points are dropped.
    pub fn hull(points: &[Vector2<f64>]) -> SupportPolygon {
        let mut p = [Vector2::zeros(); MAX_VERTICES];
        let n = points.len().min(MAX_VERTICES);
        p[..n].copy_from_slice(&points[..n]);
        let p = &mut p[..n];
        p.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let mut out = SupportPolygon {
            vertices: [Vector2::zeros(); MAX_VERTICES],
            len: 0,
        };
        if n < 3 {
            out.vertices[..n].copy_from_slice(p);
            out.len = n;
            return out;
        }
        // Lower then upper chain into a stack of 2n − 1 at most: 15 for 8 points.
        let mut h = [Vector2::zeros(); 2 * MAX_VERTICES];
        let mut k = 0;
        let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
            (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
        };
        for q in p.iter() {
            while k >= 2 && cross(&h[k - 2], &h[k - 1], q) <= 0.0 {
                k -= 1;
            }
            h[k] = *q;
            k += 1;
        }
        let lower = k + 1;
        for q in p.iter().rev().skip(1) {
            while k >= lower && cross(&h[k - 2], &h[k - 1], q) <= 0.0 {
                k -= 1;
            }
            h[k] = *q;
            k += 1;
        }
        // The last point is the first again.
        let len = (k - 1).min(MAX_VERTICES);
        out.vertices[..len].copy_from_slice(&h[..len]);
        out.len = len;
        out
    }

    /// The signed distance of `p` to the polygon's boundary: positive inside, negative
    /// outside; `-inf` for an empty polygon. A polygon of one or two vertices (a point, a
    /// segment) has no inside: the distance is negative or zero.
    pub fn signed_distance(&self, p: &Vector2<f64>) -> f64 {
        let v = self.vertices();
        match v.len() {
            0 => return f64::NEG_INFINITY,
            1 => return -(p - v[0]).norm(),
            _ => {}
        }
        let mut nearest = f64::INFINITY;
        let mut inside = v.len() >= 3;
        for i in 0..v.len() {
            let (a, b) = (v[i], v[(i + 1) % v.len()]);
            let e = b - a;
            let t = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            nearest = nearest.min((p - (a + e * t)).norm());
            // Counter-clockwise: inside is left of every edge.
            if e.x * (p.y - a.y) - e.y * (p.x - a.x) < 0.0 {
                inside = false;
            }
        }
        if inside {
            nearest
        } else {
            -nearest
        }
    }
}

/// The corners of a sole's support rectangle in the world's horizontal plane (the sole's
/// placement applied, its tilt projected away), counter-clockwise seen from above while the
/// sole faces down less than 90°.
pub fn sole_corners(sole: &Placement, rect: &SupportRectangle) -> [Vector2<f64>; 4] {
    let corner = |x: f64, y: f64| {
        let w = sole.transform_point(&nalgebra::Vector3::new(x, y, 0.0));
        Vector2::new(w.x, w.y)
    };
    [
        corner(rect.x[0], rect.y[0]),
        corner(rect.x[1], rect.y[0]),
        corner(rect.x[1], rect.y[1]),
        corner(rect.x[0], rect.y[1]),
    ]
}

/// The DCM's margins: inside the two soles' hull, inside the left sole's rectangle, inside
/// the right's (m, positive inside). Both feet's whether or not each is on the ground:
/// what the DCM could be held by on that support.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CaptureMargins {
    pub two_feet: f64,
    pub left: f64,
    pub right: f64,
}

/// [`CaptureMargins`] of `dcm` over the soles at `soles` with support rectangles `rects`
/// (left, right).
pub fn capture_margins(
    dcm: &Vector2<f64>,
    soles: &[Placement; 2],
    rects: &[SupportRectangle; 2],
) -> CaptureMargins {
    let l = sole_corners(&soles[0], &rects[0]);
    let r = sole_corners(&soles[1], &rects[1]);
    let mut both = [Vector2::zeros(); MAX_VERTICES];
    both[..4].copy_from_slice(&l);
    both[4..].copy_from_slice(&r);
    CaptureMargins {
        two_feet: SupportPolygon::hull(&both).signed_distance(dcm),
        // A sole's rectangle is its own hull: no sorting.
        left: SupportPolygon::from_convex(&l).signed_distance(dcm),
        right: SupportPolygon::from_convex(&r).signed_distance(dcm),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    fn rect() -> SupportRectangle {
        SupportRectangle {
            x: [-0.05, 0.10],
            y: [-0.03, 0.04],
        }
    }

    #[test]
    fn a_sole_alone_is_its_rectangle() {
        let sole = Placement::new(Matrix3::identity(), Vector3::new(1.0, 2.0, 0.0));
        let hull = SupportPolygon::hull(&sole_corners(&sole, &rect()));
        assert_eq!(hull.vertices().len(), 4);
        // The corners are already their hull, in the same turning order.
        let corners = SupportPolygon::from_convex(&sole_corners(&sole, &rect()));
        for p in [
            Vector2::new(1.02, 2.0),
            Vector2::new(1.2, 2.3),
            Vector2::new(0.9, 1.99),
        ] {
            assert!((corners.signed_distance(&p) - hull.signed_distance(&p)).abs() < 1e-15);
        }
        // The centre of the rectangle is 0.035 m from its nearest (the y) edges.
        let c = Vector2::new(1.025, 2.005);
        assert!((hull.signed_distance(&c) - 0.035).abs() < 1e-12);
        // 1 cm beyond the toe.
        assert!((hull.signed_distance(&Vector2::new(1.11, 2.0)) + 0.01).abs() < 1e-12);
        // Beyond a corner: the distance to the corner.
        let d = hull.signed_distance(&Vector2::new(1.13, 2.08));
        assert!((d + (0.03f64.hypot(0.04))).abs() < 1e-12, "{d}");
    }

    #[test]
    fn two_feet_side_by_side_make_one_hull_of_their_outer_corners() {
        let at = |y: f64| Placement::new(Matrix3::identity(), Vector3::new(0.0, y, 0.0));
        let rects = [
            rect(),
            SupportRectangle {
                x: [-0.05, 0.10],
                y: [-0.04, 0.03],
            },
        ];
        let soles = [at(0.07), at(-0.07)];
        let m = capture_margins(&Vector2::new(0.0, 0.0), &soles, &rects);
        // Between the feet: inside the hull (0.05 from heel), outside each sole (0.04).
        assert!((m.two_feet - 0.05).abs() < 1e-12, "{m:?}");
        assert!(
            (m.left + 0.04).abs() < 1e-12 && (m.right + 0.04).abs() < 1e-12,
            "{m:?}"
        );
        let both: Vec<Vector2<f64>> = [
            sole_corners(&soles[0], &rects[0]),
            sole_corners(&soles[1], &rects[1]),
        ]
        .concat();
        assert_eq!(
            SupportPolygon::hull(&both).vertices().len(),
            4,
            "the inner corners are inside"
        );
    }

    /// Random polygons and points: the hull holds every point (none outside it), its
    /// vertices are points given and turn left; the signed distance is the nearest edge's
    /// distance with the sign of the inside test by winding, checked by brute force.
    #[test]
    fn hulls_and_distances_agree_with_brute_force() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..2000 {
            let n = 3 + ((next() + 0.5) * 6.0) as usize;
            let pts: Vec<Vector2<f64>> = (0..n).map(|_| Vector2::new(next(), next())).collect();
            let hull = SupportPolygon::hull(&pts);
            let v = hull.vertices();
            assert!(v.len() >= 3 || pts.len() < 3, "{pts:?}");
            for (i, a) in v.iter().enumerate() {
                assert!(pts.contains(a));
                let (b, c) = (v[(i + 1) % v.len()], v[(i + 2) % v.len()]);
                assert!((b - a).perp(&(c - b)) > 0.0, "not counter-clockwise: {v:?}");
            }
            for p in &pts {
                assert!(hull.signed_distance(p) >= -1e-12, "{p:?} outside its hull {v:?}");
            }
            let q = Vector2::new(next(), next());
            let d = hull.signed_distance(&q);
            // Brute force: inside iff a ray to +x crosses the boundary an odd number of times.
            let mut crossings = 0;
            let mut nearest = f64::INFINITY;
            for i in 0..v.len() {
                let (a, b) = (v[i], v[(i + 1) % v.len()]);
                if (a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) / (b.y - a.y) * (b.x - a.x) {
                    crossings += 1;
                }
                for k in 0..=1000 {
                    let s = a + (b - a) * (k as f64 / 1000.0);
                    nearest = nearest.min((q - s).norm());
                }
            }
            let inside = crossings % 2 == 1;
            assert_eq!(d > 0.0, inside, "{q:?} in {v:?}: {d}");
            assert!((d.abs() - nearest).abs() < 2e-3, "{d} against {nearest}");
        }
    }
}
