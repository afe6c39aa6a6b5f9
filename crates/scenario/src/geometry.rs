//! Planar helpers: convexity checks, pose transforms and parry shapes.

use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::shape::ConvexPolygon;

/// Why a vertex list is not a simple convex counter-clockwise polygon: the
/// offending vertex (if one is to blame) and the reason.
pub(crate) struct PolygonError {
    pub vertex: Option<usize>,
    pub reason: String,
}

/// Checks `points` is a finite, simple, strictly convex, counter-clockwise polygon.
pub(crate) fn check_convex_ccw(points: &[[f64; 2]]) -> Result<(), PolygonError> {
    let n = points.len();
    if n < 3 {
        return Err(PolygonError {
            vertex: None,
            reason: format!("has {n} vertices; a polygon needs at least 3"),
        });
    }
    if let Some(i) = points.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(PolygonError {
            vertex: Some(i),
            reason: format!("({}, {}) is not finite", points[i][0], points[i][1]),
        });
    }
    // Left turns everywhere still admit star polygons that wind twice, hence
    // the total turning check.
    let mut total_turn = 0.0;
    for i in 0..n {
        let (a, b, c) = (points[i], points[(i + 1) % n], points[(i + 2) % n]);
        let (e1, e2) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
        let cross = e1[0] * e2[1] - e1[1] * e2[0];
        if cross <= 0.0 {
            let what = if cross == 0.0 {
                "is collinear with (or repeats) its neighbours"
            } else {
                "turns clockwise"
            };
            return Err(PolygonError {
                vertex: Some((i + 1) % n),
                reason: format!(
                    "({}, {}) {what}; the polygon must be convex and listed counter-clockwise",
                    b[0], b[1]
                ),
            });
        }
        total_turn += cross.atan2(e1[0] * e2[0] + e1[1] * e2[1]);
    }
    if (total_turn - std::f64::consts::TAU).abs() > 1e-6 {
        return Err(PolygonError {
            vertex: None,
            reason: format!(
                "winds {:.2} times around; it must be a simple convex polygon",
                total_turn / std::f64::consts::TAU
            ),
        });
    }
    Ok(())
}

/// The points of `local` placed at world pose `pose` = (x, y, θ).
pub(crate) fn transform(local: &[[f64; 2]], pose: [f64; 3]) -> Vec<[f64; 2]> {
    let (s, c) = pose[2].sin_cos();
    local
        .iter()
        .map(|p| [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]])
        .collect()
}

/// A parry convex polygon from counter-clockwise vertices, `None` if degenerate.
pub(crate) fn convex_shape(points: &[[f64; 2]]) -> Option<ConvexPolygon> {
    ConvexPolygon::from_convex_polyline_unmodified(points.iter().map(|p| Vector::new(p[0], p[1])).collect())
}

/// The parry pose of a planar pose (x, y, θ).
pub(crate) fn parry_pose(pose: [f64; 3]) -> Pose {
    Pose::new(Vector::new(pose[0], pose[1]), pose[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_is_convex_ccw() {
        assert!(check_convex_ccw(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).is_ok());
    }

    #[test]
    fn clockwise_and_degenerate_rejected() {
        let e = check_convex_ccw(&[[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]).err();
        assert!(e.is_some_and(|e| e.reason.contains("clockwise")));
        let e = check_convex_ccw(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]).err();
        assert!(e.is_some_and(|e| e.reason.contains("collinear")));
        assert!(check_convex_ccw(&[[0.0, 0.0], [1.0, 0.0]]).is_err());
        assert!(check_convex_ccw(&[[0.0, 0.0], [1.0, f64::NAN], [0.0, 1.0]]).is_err());
    }

    #[test]
    fn transform_rotates_then_translates() {
        let out = transform(&[[1.0, 0.0]], [2.0, 3.0, std::f64::consts::FRAC_PI_2]);
        assert!((out[0][0] - 2.0).abs() < 1e-12 && (out[0][1] - 4.0).abs() < 1e-12);
    }
}
