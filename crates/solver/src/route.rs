//! The shortest route for a point among the scene's obstacles, each inflated by a clearance as
//! the MIQPs inflate it, on their visibility graph: a global guide where a horizon-bounded plan
//! stalls behind an obstacle it would have to go round.

use crate::mpc::Scene;
use crate::obstacles::{Bounds, HalfSpaces, inflate};

/// How far inside an inflated obstacle a route may graze (numerical slack,
/// so that a leg along a side or through a corner counts as outside) [m].
const GRAZE: f64 = 1e-7;

impl Scene {
    /// The shortest polyline from `start` to `goal` that keeps a point
    /// `clearance` from every obstacle and the walls, in the MIQPs' sense:
    /// outside each obstacle's sides pushed out by `clearance`
    /// ([`inflate`]) and inside the walls moved in by it. Its corners are
    /// the inflated obstacles' corners, so it is the exact shortest such
    /// path (Lozano-Pérez's visibility graph). `None` when there is none,
    /// or for a non-finite point or clearance.
    ///
    /// A start (or goal) already inside an inflated obstacle or beyond the
    /// moved-in walls, as a robot that has just let go of an object may be,
    /// may leave (or enter) them on its first (last) leg; every other leg
    /// keeps the clearance.
    pub fn route(&self, start: [f64; 2], goal: [f64; 2], clearance: f64) -> Option<Vec<[f64; 2]>> {
        if !(start.iter().chain(&goal).all(|v| v.is_finite()) && clearance.is_finite() && clearance >= 0.0) {
            return None;
        }
        let regions: Vec<HalfSpaces> = self
            .obstacles
            .iter()
            .map(|o| inflate(o, clearance))
            .collect::<Result<_, _>>()
            .ok()?;
        let walls = Bounds {
            x_lo: self.walls.x_lo + clearance,
            x_hi: self.walls.x_hi - clearance,
            y_lo: self.walls.y_lo + clearance,
            y_hi: self.walls.y_hi - clearance,
        };
        let in_walls = |p: [f64; 2]| walls.inner_distance(p) >= -GRAZE;
        if walls.x_lo > walls.x_hi || walls.y_lo > walls.y_hi {
            return None;
        }
        // Nodes: start, goal, then every inflated corner inside the walls
        // and outside every other inflated obstacle.
        let mut nodes = vec![start, goal];
        for (k, h) in regions.iter().enumerate() {
            for c in corners(h) {
                let free = regions
                    .iter()
                    .enumerate()
                    .all(|(j, other)| j == k || depth(other, c) <= GRAZE);
                if free && in_walls(c) {
                    nodes.push(c);
                }
            }
        }
        // The walls hold along every leg whose ends are inside them (the
        // moved-in walls bound a convex box), so only the obstacles are
        // checked. A leg's end at the start or goal is exempt from the
        // clearance of the regions it stands in, but not from the obstacle
        // itself unless it stands in that too: a start and a goal both in
        // one obstacle's margin must still go round it.
        let bare: Vec<HalfSpaces> = self
            .obstacles
            .iter()
            .map(|o| inflate(o, 0.0))
            .collect::<Result<_, _>>()
            .ok()?;
        let inside = |rs: &[HalfSpaces], p: [f64; 2]| -> Vec<bool> { rs.iter().map(|h| depth(h, p) > GRAZE).collect() };
        let (start_in, goal_in) = (inside(&regions, start), inside(&regions, goal));
        let (start_on, goal_on) = (inside(&bare, start), inside(&bare, goal));
        let exempt = |i: usize, j: usize, on: bool| match (i, on) {
            (0, false) => start_in[j],
            (0, true) => start_on[j],
            (1, false) => goal_in[j],
            (1, true) => goal_on[j],
            _ => false,
        };
        let visible = |a: usize, b: usize| {
            let (p, q) = (nodes[a], nodes[b]);
            (0..regions.len()).all(|j| {
                if exempt(a, j, false) || exempt(b, j, false) {
                    exempt(a, j, true) || exempt(b, j, true) || !crosses(&bare[j], p, q)
                } else {
                    !crosses(&regions[j], p, q)
                }
            })
        };
        // Dijkstra over the complete visibility graph (tens of nodes).
        let n = nodes.len();
        let mut dist = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut done = vec![false; n];
        dist[0] = 0.0;
        while let Some(u) = (0..n)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        {
            done[u] = true;
            if u == 1 {
                break;
            }
            for v in 0..n {
                if done[v] || !visible(u, v) {
                    continue;
                }
                let d = dist[u] + (nodes[u][0] - nodes[v][0]).hypot(nodes[u][1] - nodes[v][1]);
                if d < dist[v] {
                    dist[v] = d;
                    prev[v] = u;
                }
            }
        }
        if !dist[1].is_finite() {
            return None;
        }
        let mut path = vec![goal];
        let mut at = 1;
        while at != 0 {
            at = prev[at];
            path.push(nodes[at]);
        }
        path.reverse();
        Some(path)
    }
}

/// The point at arc length `l` along a polyline such as a route, from its
/// start (its last point when `l` is past its end; `None` when it is empty):
/// a route sampled at a horizon's steps is a position path for
/// [`crate::Built::warm_start_along`].
pub fn along(polyline: &[[f64; 2]], l: f64) -> Option<[f64; 2]> {
    let mut left = l;
    for w in polyline.windows(2) {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if d >= left && d > 0.0 {
            let t = left / d;
            return Some([w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1])]);
        }
        left -= d;
    }
    polyline.last().copied()
}

/// How deep `p` is inside the region: min over sides of b_i − n_i · p
/// (negative outside).
fn depth(h: &HalfSpaces, p: [f64; 2]) -> f64 {
    h.normals
        .iter()
        .zip(&h.offsets)
        .map(|(n, b)| b - (n[0] * p[0] + n[1] * p[1]))
        .fold(f64::INFINITY, f64::min)
}

/// The region's corners: where each side's line meets the next one's,
/// pushed out by a hair along both normals so that a route through a
/// corner is outside.
fn corners(h: &HalfSpaces) -> Vec<[f64; 2]> {
    let m = h.normals.len();
    (0..m)
        .filter_map(|i| {
            let (n1, n2) = (h.normals[i], h.normals[(i + 1) % m]);
            let (b1, b2) = (h.offsets[i] + 2.0 * GRAZE, h.offsets[(i + 1) % m] + 2.0 * GRAZE);
            let det = n1[0] * n2[1] - n1[1] * n2[0];
            (det.abs() > 1e-12).then(|| [(b1 * n2[1] - b2 * n1[1]) / det, (n1[0] * b2 - n2[0] * b1) / det])
        })
        .collect()
}

/// Whether the segment p→q passes more than [`GRAZE`] inside the region:
/// clip t ∈ [0, 1] against every side n · (p + t (q − p)) < b − GRAZE.
fn crosses(h: &HalfSpaces, p: [f64; 2], q: [f64; 2]) -> bool {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for (n, b) in h.normals.iter().zip(&h.offsets) {
        let at_p = n[0] * p[0] + n[1] * p[1] - (b - GRAZE);
        let rate = n[0] * (q[0] - p[0]) + n[1] * (q[1] - p[1]);
        // Inside this side where at_p + t rate < 0.
        if rate.abs() < 1e-15 {
            if at_p >= 0.0 {
                return false;
            }
        } else if rate > 0.0 {
            hi = hi.min(-at_p / rate);
        } else {
            lo = lo.max(-at_p / rate);
        }
        if hi - lo <= 1e-12 {
            return false;
        }
    }
    true
}
