//! Polygon obstacles as half-spaces, inflated by the planned body's clearance, and the Big-M
//! "outside at least one side" rows with presolve.

use crate::error::SolverError;
use crate::miqp::{Miqp, Sense};
use parry2d_f64::math::Vector;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::ConvexPolygon;

/// A convex obstacle in the world frame.
#[derive(Clone, Debug)]
pub struct Obstacle {
    /// Name, for rows and messages.
    pub name: String,
    /// The polygon.
    pub shape: ConvexPolygon,
}

impl Obstacle {
    /// An obstacle from counter-clockwise vertices of a strictly convex polygon.
    /// Anything else is refused: the Big-M rows read each side's outward normal
    /// from the winding, so a clockwise list would keep plans inside it.
    pub fn from_points(name: impl Into<String>, points: &[[f64; 2]]) -> Result<Self, SolverError> {
        let name = name.into();
        caster_model::check_convex_ccw(points).map_err(|e| SolverError::Mpc {
            field: "obstacles",
            reason: match e.vertex {
                Some(v) => format!("obstacle `{name}`, vertex {v}: {}", e.reason),
                None => format!("obstacle `{name}`: {}", e.reason),
            },
        })?;
        let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p[0], p[1])).collect();
        let shape = ConvexPolygon::from_convex_polyline_unmodified(pts).ok_or_else(|| SolverError::Mpc {
            field: "obstacles",
            reason: format!("obstacle `{name}` is not a convex counter-clockwise polygon"),
        })?;
        Ok(Obstacle { name, shape })
    }

    /// The largest clearance `c` for which `p` lies outside [`inflate`]`(self, c)`:
    /// max over sides of n_i · p − b_i. Not the Euclidean distance: the
    /// inflated polygon keeps square corners, so near a corner this is smaller.
    /// Negative inside the obstacle.
    pub fn separation(&self, p: [f64; 2]) -> f64 {
        self.faces(p).map(|(_, d)| d).fold(f64::NEG_INFINITY, f64::max)
    }

    /// Each side's outward unit normal n_i and how far `p` is outside its
    /// line, n_i · p − b_i.
    pub(crate) fn faces(&self, p: [f64; 2]) -> impl Iterator<Item = ([f64; 2], f64)> + '_ {
        self.shape
            .normals()
            .iter()
            .zip(self.shape.points())
            .map(move |(n, q)| ([n.x, n.y], n.x * (p[0] - q.x) + n.y * (p[1] - q.y)))
    }

    /// The Euclidean distance from `p` to the polygon, negative inside (then
    /// the [`separation`](Self::separation), which inside is the distance to
    /// the nearest side's line, the nearest boundary point).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let inside = self.separation(p);
        if inside <= 0.0 {
            return inside;
        }
        self.shape.distance_to_local_point(Vector::new(p[0], p[1]), true)
    }
}

/// The inside of an inflated obstacle: n_i · p ≤ b_i for every side i.
#[derive(Clone, Debug, PartialEq)]
pub struct HalfSpaces {
    /// Name of the obstacle.
    pub name: String,
    /// Outward unit normals.
    pub normals: Vec<[f64; 2]>,
    /// Offsets.
    pub offsets: Vec<f64>,
}

/// The obstacle grown by `clearance` with parry's `offsetted` (each side
/// pushed out by the clearance, which contains the Minkowski sum with a disk
/// of that radius), as half-spaces.
pub fn inflate(obstacle: &Obstacle, clearance: f64) -> Result<HalfSpaces, SolverError> {
    if !(clearance.is_finite() && clearance >= 0.0) {
        return Err(SolverError::Mpc {
            field: "clearance",
            reason: format!("{clearance} must be finite and ≥ 0"),
        });
    }
    let grown = obstacle.shape.offsetted(clearance);
    let points = grown.points();
    let normals: Vec<[f64; 2]> = grown.normals().iter().map(|n| [n.x, n.y]).collect();
    let offsets = normals
        .iter()
        .zip(points)
        .map(|(n, p)| n[0] * p.x + n[1] * p.y)
        .collect();
    Ok(HalfSpaces {
        name: obstacle.name.clone(),
        normals,
        offsets,
    })
}

/// The normals of a box's faces x_lo, x_hi, y_lo and y_hi, pointing into
/// the box: the outward normals of the walls as obstacles.
pub(crate) const WALL_NORMALS: [[f64; 2]; 4] = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]];

/// An axis-aligned box [x_lo, x_hi] × [y_lo, y_hi].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Smallest x.
    pub x_lo: f64,
    /// Largest x.
    pub x_hi: f64,
    /// Smallest y.
    pub y_lo: f64,
    /// Largest y.
    pub y_hi: f64,
}

impl Bounds {
    /// How far `p` is inside the box (negative outside it).
    pub fn inner_distance(&self, p: [f64; 2]) -> f64 {
        self.face_distances(p).into_iter().fold(f64::INFINITY, f64::min)
    }

    /// How far `p` is inside each face, in the order of [`WALL_NORMALS`].
    pub(crate) fn face_distances(&self, p: [f64; 2]) -> [f64; 4] {
        [p[0] - self.x_lo, self.x_hi - p[0], p[1] - self.y_lo, self.y_hi - p[1]]
    }

    /// min and max of n · p over the box.
    fn range(&self, n: [f64; 2]) -> (f64, f64) {
        let xs = [n[0] * self.x_lo, n[0] * self.x_hi];
        let ys = [n[1] * self.y_lo, n[1] * self.y_hi];
        (xs[0].min(xs[1]) + ys[0].min(ys[1]), xs[0].max(xs[1]) + ys[0].max(ys[1]))
    }
}

impl Bounds {
    /// The part of the box where n·p ≤ b for every given (n, b), as the
    /// vertices of a convex polygon (empty when there is none): the box
    /// clipped by each half-plane in turn.
    pub(crate) fn clipped(&self, halves: impl IntoIterator<Item = ([f64; 2], f64)>) -> Vec<[f64; 2]> {
        let mut poly = vec![
            [self.x_lo, self.y_lo],
            [self.x_hi, self.y_lo],
            [self.x_hi, self.y_hi],
            [self.x_lo, self.y_hi],
        ];
        for (n, b) in halves {
            if poly.is_empty() {
                break;
            }
            let over = |p: &[f64; 2]| n[0] * p[0] + n[1] * p[1] - b;
            let mut next = Vec::with_capacity(poly.len() + 1);
            for i in 0..poly.len() {
                let (a, c) = (poly[i], poly[(i + 1) % poly.len()]);
                let (da, dc) = (over(&a), over(&c));
                if da <= 0.0 {
                    next.push(a);
                }
                if (da < 0.0 && dc > 0.0) || (da > 0.0 && dc < 0.0) {
                    let t = da / (da - dc);
                    next.push([a[0] + t * (c[0] - a[0]), a[1] + t * (c[1] - a[1])]);
                }
            }
            poly = next;
        }
        poly
    }
}

/// What presolve did to one (step, obstacle) pair, summed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Presolve {
    /// Pairs dropped because some side holds everywhere in the reachable box.
    pub pairs_dropped: usize,
    /// Sides whose binary was fixed to 0: unreachable within the box, or
    /// one of the footprint's own faces that adds no position in it.
    pub sides_fixed: usize,
    /// Pairs left with a single side: a plain linear row, no binary.
    pub pairs_linear: usize,
    /// Binaries created.
    pub binaries: usize,
}

/// A binary's meaning, so a solution can be shifted into the next MPC step's warm start.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SideKey {
    /// Horizon step.
    pub step: usize,
    /// Obstacle index.
    pub obstacle: usize,
    /// Side index: the obstacle's faces in order, then, with
    /// `Footprint::own_faces`, the footprint's own faces in order.
    pub side: usize,
}

/// Adds "(px, py) is outside `h`" at one step. The Big-M of each side is the
/// tightest valid one for the box: M_i = b_i − min_box n_i·p. With `slack`,
/// a variable s ∈ [0, max] and its bound, every side may fall short by s:
/// n_i·p + s ≥ b_i (the M stays valid, since s ≥ 0). Returns the binaries
/// created, with their keys.
pub fn add_outside(
    miqp: &mut Miqp,
    presolve: &mut Presolve,
    h: &HalfSpaces,
    obstacle: usize,
    step: usize,
    (px, py): (usize, usize),
    bounds: &Bounds,
    slack: Option<(usize, f64)>,
) -> Vec<(SideKey, usize)> {
    let give = slack.map_or(0.0, |(_, max)| max);
    let with_slack = |mut terms: Vec<(usize, f64)>| {
        if let Some((s, _)) = slack {
            terms.push((s, 1.0));
        }
        terms
    };
    let ranges: Vec<(f64, f64)> = h.normals.iter().map(|n| bounds.range(*n)).collect();
    if ranges.iter().zip(&h.offsets).any(|((lo, _), b)| lo >= b) {
        presolve.pairs_dropped += 1;
        return Vec::new();
    }
    let mut live = Vec::new();
    for (i, ((lo, hi), (n, b))) in ranges.iter().zip(h.normals.iter().zip(&h.offsets)).enumerate() {
        if hi + give < *b {
            presolve.sides_fixed += 1;
        } else {
            live.push((i, *n, *b, *b - lo));
        }
    }
    match live.len() {
        0 => {
            miqp.infeasible.get_or_insert_with(|| {
                format!(
                    "at step {step} every reachable position is inside obstacle `{}`",
                    h.name
                )
            });
            Vec::new()
        }
        1 => {
            let (i, n, b, _) = live[0];
            presolve.pairs_linear += 1;
            miqp.add_row(
                format!("out_{}_{step}_{i}", h.name),
                &with_slack(vec![(px, n[0]), (py, n[1])]),
                Sense::Ge,
                b,
            );
            Vec::new()
        }
        _ => {
            let mut created = Vec::new();
            let mut sum = Vec::new();
            for (i, n, b, m) in live {
                let v = miqp.add_var(format!("v_{}_{step}_{i}", h.name), 0.0, 1.0, true);
                // n·p ≥ b − M (1 − v)  ⇔  n·p − M v ≥ b − M
                miqp.add_row(
                    format!("out_{}_{step}_{i}", h.name),
                    &with_slack(vec![(px, n[0]), (py, n[1]), (v, -m)]),
                    Sense::Ge,
                    b - m,
                );
                sum.push((v, 1.0));
                created.push((
                    SideKey {
                        step,
                        obstacle,
                        side: i,
                    },
                    v,
                ));
                presolve.binaries += 1;
            }
            miqp.add_row(format!("any_{}_{step}", h.name), &sum, Sense::Ge, 1.0);
            created
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_1_SQRT_2;

    /// The clipped polygon against a grid of points: a point of the box
    /// keeps every half-plane iff it lies in the polygon (its convex hull
    /// of vertices), up to rounding at the edges.
    #[test]
    fn a_clipped_box_holds_exactly_the_points_that_keep_every_half_plane() {
        let b = Bounds {
            x_lo: -1.0,
            x_hi: 2.0,
            y_lo: 0.5,
            y_hi: 1.5,
        };
        let cases: [&[([f64; 2], f64)]; 4] = [
            &[([1.0, 0.0], 1.0)],
            &[([0.6, 0.8], 1.2), ([-1.0, 0.0], 0.5), ([0.0, -1.0], -0.7)],
            &[([1.0, 0.0], -2.0)],
            &[([FRAC_1_SQRT_2, -FRAC_1_SQRT_2], 0.0), ([-0.8, -0.6], -0.2)],
        ];
        for halves in cases {
            let poly = b.clipped(halves.iter().copied());
            let inside_poly = |p: [f64; 2]| {
                poly.len() >= 3
                    && (0..poly.len()).all(|i| {
                        let (a, c) = (poly[i], poly[(i + 1) % poly.len()]);
                        (c[0] - a[0]) * (p[1] - a[1]) - (c[1] - a[1]) * (p[0] - a[0]) >= -1e-9
                    })
            };
            let mut kept = 0;
            for i in 0..=60 {
                for j in 0..=40 {
                    let p = [b.x_lo + 3.0 * f64::from(i) / 60.0, b.y_lo + f64::from(j) / 40.0];
                    let keeps = halves.iter().map(|(n, c)| n[0] * p[0] + n[1] * p[1] - c);
                    let worst = keeps.fold(f64::NEG_INFINITY, f64::max);
                    if worst.abs() < 1e-6 {
                        continue;
                    }
                    assert_eq!(worst < 0.0, inside_poly(p), "{halves:?} at {p:?}: {poly:?}");
                    kept += usize::from(worst < 0.0);
                }
            }
            assert_eq!(kept == 0, poly.len() < 3, "{halves:?}: {poly:?}");
        }
    }
}
