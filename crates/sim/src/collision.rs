//! Exact collision checks with parry2d-f64: the object's footprint and the robot's body against
//! the room, and the robot's body against the object's legs.

use caster_model::Vec2;
use caster_scenario::Room;
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query;
use parry2d_f64::shape::{Ball, ConvexPolygon};

/// Something that can touch something else.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Body {
    /// The manipulated object's footprint.
    Object,
    /// The robot's round body.
    Robot,
    /// One leg of the object, by index.
    Leg(usize),
    /// A room obstacle, by name.
    Obstacle(String),
    /// The room's walls.
    Wall,
}

/// The room, as parry shapes, built once.
pub struct RoomShapes {
    walls: caster_scenario::Rect,
    obstacles: Vec<(String, ConvexPolygon)>,
    /// Each obstacle's bounding box, `[x_min, y_min, x_max, y_max]`.
    boxes: Vec<[f64; 4]>,
}

/// The bounding box `[x_min, y_min, x_max, y_max]` of some points.
fn bounds(points: impl Iterator<Item = Vector>) -> [f64; 4] {
    points.fold(
        [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY],
        |b, p| [b[0].min(p.x), b[1].min(p.y), b[2].max(p.x), b[3].max(p.y)],
    )
}

/// Whether two boxes come within `CONTACT_TOL` of each other. Shapes whose
/// boxes do not are farther apart than that, so the exact distance query,
/// run every physics substep, is needed only when they do (it was a sixth
/// of the simulation trials' time).
fn boxes_near(a: &[f64; 4], b: &[f64; 4]) -> bool {
    a[0] <= b[2] + CONTACT_TOL && b[0] <= a[2] + CONTACT_TOL && a[1] <= b[3] + CONTACT_TOL && b[1] <= a[3] + CONTACT_TOL
}

fn pv(v: Vec2<f64>) -> Vector {
    Vector::new(v.x, v.y)
}

/// A parry pose from a planar pose (x, y, θ).
pub fn pose(p: [f64; 3]) -> Pose {
    Pose::new(Vector::new(p[0], p[1]), p[2])
}

/// A parry convex polygon from counter-clockwise vertices.
pub fn polygon(points: &[[f64; 2]]) -> Option<ConvexPolygon> {
    ConvexPolygon::from_convex_polyline_unmodified(points.iter().map(|p| Vector::new(p[0], p[1])).collect())
}

impl RoomShapes {
    /// The room's parry shapes; `None` if an obstacle polygon is degenerate
    /// (a validated room never is).
    pub fn new(room: &Room) -> Option<Self> {
        let obstacles = room
            .obstacles
            .iter()
            .map(|o| polygon(&o.polygon).map(|p| (o.name.clone(), p)))
            .collect::<Option<Vec<_>>>()?;
        let boxes = obstacles
            .iter()
            .map(|(_, o)| bounds(o.points().iter().copied()))
            .collect();
        Some(RoomShapes {
            walls: room.walls,
            obstacles,
            boxes,
        })
    }

    /// Everything in the room the polygon `shape` at `at` touches (or overlaps).
    pub fn polygon_hits(&self, shape: &ConvexPolygon, at: [f64; 3]) -> Vec<Body> {
        let p = pose(at);
        let mut hits = Vec::new();
        if shape.points().iter().any(|v| {
            let w = p * *v;
            let m = CONTACT_TOL;
            !(self.walls.x_min + m < w.x
                && w.x < self.walls.x_max - m
                && self.walls.y_min + m < w.y
                && w.y < self.walls.y_max - m)
        }) {
            hits.push(Body::Wall);
        }
        let here = bounds(shape.points().iter().map(|v| p * *v));
        for ((name, obstacle), near) in self.obstacles.iter().zip(&self.boxes) {
            if boxes_near(&here, near) && polygons_touch(&p, shape, obstacle) {
                hits.push(Body::Obstacle(name.clone()));
            }
        }
        hits
    }

    /// Everything in the room a disk of `radius` centred at `centre` touches.
    pub fn disk_hits(&self, centre: Vec2<f64>, radius: f64) -> Vec<Body> {
        let mut hits = Vec::new();
        let w = &self.walls;
        let r = radius + CONTACT_TOL;
        if centre.x - r <= w.x_min || centre.x + r >= w.x_max || centre.y - r <= w.y_min || centre.y + r >= w.y_max {
            hits.push(Body::Wall);
        }
        let here = [
            centre.x - radius,
            centre.y - radius,
            centre.x + radius,
            centre.y + radius,
        ];
        for ((name, obstacle), near) in self.obstacles.iter().zip(&self.boxes) {
            if boxes_near(&here, near) && disk_touches(centre, radius, obstacle) {
                hits.push(Body::Obstacle(name.clone()));
            }
        }
        hits
    }
}

/// Separations up to this count as touching, as in scenario validation [m].
const CONTACT_TOL: f64 = 1e-9;

/// Whether two shapes touch or overlap, by parry's exact distance.
fn touches(p1: &Pose, s1: &dyn parry2d_f64::shape::Shape, s2: &dyn parry2d_f64::shape::Shape) -> bool {
    query::distance(p1, s1, &Pose::IDENTITY, s2).is_ok_and(|d| d.distance <= CONTACT_TOL)
}

/// Whether the convex polygon `shape` at `p` touches `obstacle`, as
/// [`touches`] says, by separating axes first.
///
/// The widest gap between the two along either polygon's side normals is a
/// lower bound on their distance, and no gap (≤ 0) means they overlap. Only
/// a gap in (0, `CONTACT_TOL`] is left to parry's distance.
fn polygons_touch(p: &Pose, shape: &ConvexPolygon, obstacle: &ConvexPolygon) -> bool {
    let a: Vec<Vector> = shape.points().iter().map(|v| p * *v).collect();
    let b = obstacle.points();
    // How far the other polygon lies beyond the side through `q` with outward normal `n`.
    let beyond =
        |n: Vector, q: Vector, other: &[Vector]| other.iter().map(|v| n.dot(*v - q)).fold(f64::INFINITY, f64::min);
    let gap_a = shape
        .normals()
        .iter()
        .zip(&a)
        .map(|(n, q)| beyond(p.rotation * *n, *q, b))
        .fold(f64::NEG_INFINITY, f64::max);
    let gap_b = obstacle
        .normals()
        .iter()
        .zip(b)
        .map(|(n, q)| beyond(*n, *q, &a))
        .fold(f64::NEG_INFINITY, f64::max);
    let gap = gap_a.max(gap_b);
    if gap > CONTACT_TOL {
        false
    } else if gap <= 0.0 {
        true
    } else {
        touches(p, shape, obstacle)
    }
}

/// Whether a disk touches `obstacle`, as [`touches`] says: its centre's
/// Euclidean distance to the polygon (zero inside) against the radius.
fn disk_touches(centre: Vec2<f64>, radius: f64, obstacle: &ConvexPolygon) -> bool {
    let c = pv(centre);
    let points = obstacle.points();
    let inside = obstacle.normals().iter().zip(points).all(|(n, q)| n.dot(c - *q) <= 0.0);
    if inside {
        return true;
    }
    let nearest = (0..points.len())
        .map(|i| {
            let (q, r) = (points[i], points[(i + 1) % points.len()]);
            let edge = r - q;
            let t = ((c - q).dot(edge) / edge.length_squared()).clamp(0.0, 1.0);
            (c - (q + edge * t)).length()
        })
        .fold(f64::INFINITY, f64::min);
    nearest - radius <= CONTACT_TOL
}

/// Penetration of two disks: the unit normal from `a` to `b` and the depth,
/// or `None` if they do not overlap. Parry's ball–ball contact.
pub fn disk_contact(a: Vec2<f64>, ra: f64, b: Vec2<f64>, rb: f64) -> Option<(Vec2<f64>, f64)> {
    // Every physics substep asks this of every leg, and the disks are almost always
    // apart: a margin wider than any rounding of parry's own test answers those
    // without its dispatch, and leaves every other answer to it.
    if (b - a).norm_squared() > (ra + rb).powi(2) * (1.0 + 1e-9) {
        return None;
    }
    parry_disk_contact(a, ra, b, rb)
}

/// [`disk_contact`] by parry's ball–ball contact alone.
fn parry_disk_contact(a: Vec2<f64>, ra: f64, b: Vec2<f64>, rb: f64) -> Option<(Vec2<f64>, f64)> {
    let contact = query::contact(
        &Pose::new(pv(a), 0.0),
        &Ball::new(ra),
        &Pose::new(pv(b), 0.0),
        &Ball::new(rb),
        0.0,
    )
    .ok()
    .flatten()?;
    (contact.dist < 0.0).then(|| (Vec2::new(contact.normal1.x, contact.normal1.y), -contact.dist))
}

#[cfg(test)]
mod tests {
    use super::*;
    use caster_scenario::{Obstacle, Rect};

    fn room() -> RoomShapes {
        let r = Room {
            name: "t".into(),
            walls: Rect {
                x_min: 0.0,
                x_max: 5.0,
                y_min: 0.0,
                y_max: 4.0,
            },
            obstacles: vec![
                Obstacle {
                    name: "box".into(),
                    polygon: vec![[2.0, 1.0], [3.0, 1.0], [3.0, 2.0], [2.0, 2.0]],
                },
                Obstacle {
                    name: "wedge".into(),
                    polygon: vec![[3.5, 2.5], [4.5, 2.8], [3.8, 3.6]],
                },
            ],
        };
        RoomShapes::new(&r).expect("convex")
    }

    #[test]
    fn touching_separated_and_overlapping_by_hand() {
        let room = room();
        let square = polygon(&[[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]).expect("convex");
        // Touching: right face at x = 2.0 exactly, the obstacle's left face.
        assert_eq!(
            room.polygon_hits(&square, [1.5, 1.5, 0.0]),
            vec![Body::Obstacle("box".into())]
        );
        // Separated by 1 mm.
        assert!(room.polygon_hits(&square, [1.499, 1.5, 0.0]).is_empty());
        // Overlapping by 1 cm.
        assert_eq!(
            room.polygon_hits(&square, [1.51, 1.5, 0.0]),
            vec![Body::Obstacle("box".into())]
        );
        // Rotated 45°: the corner reaches 0.5·√2 ≈ 0.7071 from the centre.
        let q = std::f64::consts::FRAC_PI_4;
        assert!(room.polygon_hits(&square, [2.0 - 0.7081, 1.5, q]).is_empty());
        assert!(!room.polygon_hits(&square, [2.0 - 0.7061, 1.5, q]).is_empty());
        // Walls: 1 mm inside is clear, touching x = 0 is a hit.
        assert!(room.polygon_hits(&square, [0.501, 3.0, 0.0]).is_empty());
        assert_eq!(room.polygon_hits(&square, [0.5, 3.0, 0.0]), vec![Body::Wall]);
        // The robot disk.
        assert!(room.disk_hits(Vec2::new(1.829, 1.5), 0.17).is_empty());
        assert_eq!(
            room.disk_hits(Vec2::new(1.83, 1.5), 0.17),
            vec![Body::Obstacle("box".into())]
        );
        assert_eq!(room.disk_hits(Vec2::new(0.17, 3.0), 0.17), vec![Body::Wall]);
    }

    #[test]
    fn the_fast_checks_give_the_exact_querys_answer() {
        use rand::{Rng, SeedableRng};
        let room = room();
        let shapes = [
            polygon(&[[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]).expect("convex"),
            polygon(&[[-0.3, -0.2], [0.4, -0.1], [0.0, 0.35]]).expect("convex"),
        ];
        let ball = Ball::new(0.17);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut touching, mut clear) = ([0; 2], [0; 2]);
        for _ in 0..40_000 {
            // Over the room, often within a few millimetres of an obstacle.
            let at = [
                rng.random_range(0.6..4.9),
                rng.random_range(0.1..3.9),
                rng.random_range(-3.2..3.2),
            ];
            for (name, obstacle) in &room.obstacles {
                let body = Body::Obstacle(name.clone());
                for (k, shape) in shapes.iter().enumerate() {
                    let exact = touches(&pose(at), shape, obstacle);
                    assert_eq!(
                        room.polygon_hits(shape, at).contains(&body),
                        exact,
                        "{name}, shape {k} at {at:?}"
                    );
                    if exact { touching[0] += 1 } else { clear[0] += 1 }
                }
                let c = Vec2::new(at[0], at[1]);
                let exact = touches(&Pose::new(pv(c), 0.0), &ball, obstacle);
                assert_eq!(room.disk_hits(c, 0.17).contains(&body), exact, "{name}, disk at {c:?}");
                if exact { touching[1] += 1 } else { clear[1] += 1 }
            }
        }
        // Both answers occur often for polygons and disks alike.
        assert!(
            touching.iter().chain(&clear).all(|&n| n > 1000),
            "{touching:?} touching, {clear:?} clear"
        );
    }

    #[test]
    fn disk_contact_depth_and_normal() {
        assert!(disk_contact(Vec2::new(0.0, 0.0), 0.17, Vec2::new(0.2, 0.0), 0.02).is_none());
        let (n, depth) = disk_contact(Vec2::new(0.0, 0.0), 0.17, Vec2::new(0.18, 0.0), 0.02).expect("overlap");
        assert!((n - Vec2::new(1.0, 0.0)).norm() < 1e-12 && (depth - 0.01).abs() < 1e-12);
    }

    /// The early answer for disks apart is parry's own answer, at every separation
    /// from a clear gap down to rounding either side of touching.
    #[test]
    fn disk_contact_agrees_with_parry_at_the_edge() {
        let a = Vec2::new(1.3, -0.7);
        let (ra, rb) = (0.17, 0.02);
        let mut overlapping = 0;
        for gap in [1e-2, 1e-6, 1e-9, 1e-12, 1e-15, 0.0, -1e-15, -1e-12, -1e-9, -1e-6, -1e-2] {
            for k in 0..16 {
                let angle = f64::from(k) * 0.4;
                let b = a + Vec2::new(angle.cos(), angle.sin()) * (ra + rb + gap);
                let ours = disk_contact(a, ra, b, rb);
                assert_eq!(ours, parry_disk_contact(a, ra, b, rb), "gap {gap}, angle {angle}");
                overlapping += usize::from(ours.is_some());
            }
        }
        assert!(overlapping >= 4 * 16, "{overlapping} overlaps");
    }
}
