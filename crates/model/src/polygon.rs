//! The one check that a vertex list is a simple, strictly convex, counter-clockwise
//! polygon, shared by object footprints, room obstacles and the solver's obstacles,
//! and the test of a point against such a polygon.

/// Why a vertex list is not a simple convex counter-clockwise polygon: the
/// offending vertex (if one is to blame) and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct PolygonError {
    /// The vertex at fault, when one is.
    pub vertex: Option<usize>,
    /// Why, in words.
    pub reason: String,
}

/// The largest coordinate a point of a room or object may have [m]. Rooms are
/// metres across; far beyond this the geometry's rounding is larger than the
/// clearances it decides (walls at ±1e9 m made a pose 0.475 m clear of an
/// obstacle intersect it).
pub const MAX_COORDINATE: f64 = 1e4;

/// Checks that `points` is a finite, simple, strictly convex, counter-clockwise
/// polygon within [`MAX_COORDINATE`] of the origin.
pub fn check_convex_ccw(points: &[[f64; 2]]) -> Result<(), PolygonError> {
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
    if let Some(i) = points.iter().position(|p| p[0].abs().max(p[1].abs()) > MAX_COORDINATE) {
        return Err(PolygonError {
            vertex: Some(i),
            reason: format!(
                "({}, {}) is more than {MAX_COORDINATE} m from the origin; coordinates are metres",
                points[i][0], points[i][1]
            ),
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

/// Whether `p` lies in the closed convex counter-clockwise polygon (one that
/// [`check_convex_ccw`] accepts), its boundary included to rounding; a
/// clockwise or degenerate one contains nothing off its boundary.
pub fn inside_convex_ccw<P: Copy + Into<[f64; 2]>>(polygon: &[P], p: [f64; 2]) -> bool {
    let n = polygon.len();
    n >= 3
        && (0..n).all(|i| {
            let (a, b): ([f64; 2], [f64; 2]) = (polygon[i].into(), polygon[(i + 1) % n].into());
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            // Signed distance of p from the edge line, positive inside.
            let turn = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
            turn >= -1e-12 * len.max(1.0)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_is_inside_a_convex_polygon_by_every_edge_and_on_its_boundary() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(inside_convex_ccw(&square, [0.5, 0.5]));
        assert!(inside_convex_ccw(&square, [1.0, 0.3]) && inside_convex_ccw(&square, [0.0, 0.0]));
        assert!(!inside_convex_ccw(&square, [1.0 + 1e-9, 0.3]) && !inside_convex_ccw(&square, [0.5, -0.1]));
        let mut clockwise = square;
        clockwise.reverse();
        assert!(!inside_convex_ccw(&clockwise, [0.5, 0.5]));
        assert!(!inside_convex_ccw(&square[..2], [0.5, 0.0]));
    }

    #[test]
    fn a_square_listed_counter_clockwise_is_convex() {
        assert!(check_convex_ccw(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).is_ok());
    }

    #[test]
    fn clockwise_collinear_short_non_finite_and_twice_wound_lists_are_refused() {
        let e = check_convex_ccw(&[[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]).unwrap_err();
        assert!(e.reason.contains("clockwise"), "{e:?}");
        let e = check_convex_ccw(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]).unwrap_err();
        assert!(e.reason.contains("collinear"), "{e:?}");
        assert!(check_convex_ccw(&[[0.0, 0.0], [1.0, 0.0]]).is_err());
        let e = check_convex_ccw(&[[0.0, 0.0], [f64::NAN, 0.0], [1.0, 1.0]]).unwrap_err();
        assert_eq!(e.vertex, Some(1));
        // A pentagram: every corner turns left, but it winds twice.
        let star: Vec<[f64; 2]> = (0..5)
            .map(|k| {
                let a = std::f64::consts::FRAC_PI_2 + 2.0 * k as f64 * std::f64::consts::TAU / 5.0;
                [a.cos(), a.sin()]
            })
            .collect();
        let e = check_convex_ccw(&star).unwrap_err();
        assert!(e.reason.contains("winds 2.00"), "{e:?}");
    }
}
