//! Planar helpers: pose transforms and parry shapes (the convexity check is
//! `caster_model::check_convex_ccw`).

use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::shape::ConvexPolygon;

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
    fn transform_rotates_then_translates() {
        let out = transform(&[[1.0, 0.0]], [2.0, 3.0, std::f64::consts::FRAC_PI_2]);
        assert!((out[0][0] - 2.0).abs() < 1e-12 && (out[0][1] - 4.0).abs() < 1e-12);
    }
}
